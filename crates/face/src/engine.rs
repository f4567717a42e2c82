//! Loading and running the three embedded ONNX models (the two BlazeFace detectors and the face
//! mesh), each model loaded only when a photo first needs it, with one of two engines
//! ([`Backend`]): tract-onnx (the default, pure Rust, always built) or, with the cargo feature
//! `ort`, ONNX Runtime loaded at run time from a `libonnxruntime` shared library the user has
//! (`RELIGHT_ORT_DYLIB`). No equation of the paper: this is the machinery under the
//! face-geometry stage that gives n(v) of eq. 16.
//!
//! Loading is most of a one-photo command's wall time, so a model is parsed and prepared on its
//! first use ([`LazyPlan`]): a photo whose face the short-range detector finds never loads the
//! full-range detector (docs/notes/face-detect.md, session 10).

use std::sync::atomic::{AtomicU8, Ordering};
use std::sync::{Arc, OnceLock};

use tract_onnx::prelude::*;

use crate::error::FaceError;

/// How thoroughly tract prepares the models when they load.
///
/// Measured on the three embedded models (release, 2-core AMD EPYC, docs/notes/face-detect.md,
/// session 4): tract's decluttering passes are most of the loading time (short range 55 → 23 ms,
/// full range 140 → 73 ms, mesh 87 → 34 ms without them) and change no output (every output
/// tensor bit for bit the same), but the detectors run about 13–15 % slower without them.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum ModelLoading {
    /// Decluttering and code generation (tract's `into_optimized`): the fastest inference, for
    /// programs that analyze many photos (batch, the studio).
    #[default]
    Optimized,
    /// Code generation only: half the loading time, for a command that analyzes one or two
    /// photos, where loading is most of the wall time.
    Quick,
}

/// The engine that runs the models.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Backend {
    /// tract-onnx, built in (the default).
    #[default]
    Tract,
    /// ONNX Runtime, loaded at run time from the shared library `$RELIGHT_ORT_DYLIB` (else
    /// `libonnxruntime.so` on the library path); needs the cargo feature `ort`.
    OnnxRuntime,
}

impl std::str::FromStr for Backend {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "tract" => Ok(Backend::Tract),
            "onnxruntime" | "ort" => Ok(Backend::OnnxRuntime),
            _ => Err(format!("unknown backend `{s}` (tract or onnxruntime)")),
        }
    }
}

impl std::fmt::Display for Backend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Backend::Tract => "tract",
            Backend::OnnxRuntime => "onnxruntime",
        })
    }
}

static DEFAULT_BACKEND: AtomicU8 = AtomicU8::new(0);

/// Sets the engine that [`crate::FaceFinder::new`] and [`crate::FaceFinder::load`] use from now on
/// in this process (a command-line program sets it once from its `--backend` flag).
pub fn set_default_backend(backend: Backend) {
    DEFAULT_BACKEND.store(backend as u8, Ordering::Relaxed);
}

/// The engine set by [`set_default_backend`] ([`Backend::Tract`] unless set).
pub fn default_backend() -> Backend {
    match DEFAULT_BACKEND.load(Ordering::Relaxed) {
        0 => Backend::Tract,
        _ => Backend::OnnxRuntime,
    }
}

/// A model ready to run, on either engine.
pub(crate) enum Plan {
    /// tract's runnable model (optimized once, run many times).
    Tract(Arc<TypedRunnableModel>),
    /// An ONNX Runtime session (running takes it mutably).
    #[cfg(feature = "ort")]
    Ort(std::sync::Mutex<ort::session::Session>),
}

/// Loads an embedded ONNX model with a fixed NHWC input shape and prepares it for `backend`.
pub(crate) fn load_plan(
    name: &'static str,
    bytes: &[u8],
    shape: [usize; 4],
    loading: ModelLoading,
    backend: Backend,
) -> Result<Plan, FaceError> {
    match backend {
        Backend::Tract => load_tract(name, bytes, shape, loading).map(Plan::Tract),
        #[cfg(feature = "ort")]
        Backend::OnnxRuntime => onnxruntime::load(name, bytes).map(Plan::Ort),
        #[cfg(not(feature = "ort"))]
        Backend::OnnxRuntime => Err(FaceError::Backend(
            "this build has no ONNX Runtime backend (build with the cargo feature `ort`)".into(),
        )),
    }
}

/// Loads an embedded ONNX model with a fixed NHWC input shape and prepares it for tract.
fn load_tract(
    name: &'static str,
    bytes: &[u8],
    shape: [usize; 4],
    loading: ModelLoading,
) -> Result<Arc<TypedRunnableModel>, FaceError> {
    let err = |e: TractError| FaceError::model(name, e);
    let mut typed = tract_onnx::onnx()
        .model_for_read(&mut std::io::Cursor::new(bytes))
        .map_err(err)?
        .with_input_fact(0, f32::fact(shape).into())
        .map_err(err)?
        .into_typed()
        .map_err(err)?;
    match loading {
        ModelLoading::Optimized => typed.declutter().map_err(err)?,
        ModelLoading::Quick => {}
    }
    typed.optimize().map_err(err)?;
    typed.into_runnable().map_err(err)
}

/// A model output: its shape and its values, flattened.
pub type ModelOutput = (Vec<usize>, Vec<f32>);

/// Runs a plan on one NHWC f32 tensor and returns every output as a flat vector with its shape.
pub(crate) fn run_plan(
    name: &'static str,
    plan: &Plan,
    shape: [usize; 4],
    data: Vec<f32>,
) -> Result<Vec<ModelOutput>, FaceError> {
    match plan {
        Plan::Tract(plan) => run_tract(name, plan, shape, data),
        #[cfg(feature = "ort")]
        Plan::Ort(session) => onnxruntime::run(name, session, shape, data),
    }
}

fn run_tract(
    name: &'static str,
    plan: &Arc<TypedRunnableModel>,
    shape: [usize; 4],
    data: Vec<f32>,
) -> Result<Vec<ModelOutput>, FaceError> {
    let err = |e: TractError| FaceError::model(name, e);
    let input = Tensor::from_shape(&shape, &data).map_err(err)?;
    let outputs = plan.run(tvec!(input.into())).map_err(err)?;
    outputs
        .iter()
        .map(|t| {
            let view = t.to_plain_array_view::<f32>().map_err(err)?;
            Ok((t.shape().to_vec(), view.iter().copied().collect()))
        })
        .collect()
}

/// One embedded model, loaded on its first use and kept (thread-safe: two threads that need it
/// at once load it once).
pub(crate) struct LazyPlan {
    name: &'static str,
    bytes: &'static [u8],
    shape: [usize; 4],
    loading: ModelLoading,
    backend: Backend,
    plan: OnceLock<Result<Plan, FaceError>>,
}

impl LazyPlan {
    /// A model that loads when first run.
    pub(crate) fn new(
        name: &'static str,
        bytes: &'static [u8],
        shape: [usize; 4],
        loading: ModelLoading,
        backend: Backend,
    ) -> Self {
        LazyPlan {
            name,
            bytes,
            shape,
            loading,
            backend,
            plan: OnceLock::new(),
        }
    }

    /// The model's name (for errors).
    pub(crate) fn name(&self) -> &'static str {
        self.name
    }

    /// Loads the model now if it is not loaded yet.
    pub(crate) fn load(&self) -> Result<&Plan, FaceError> {
        self.plan
            .get_or_init(|| {
                load_plan(
                    self.name,
                    self.bytes,
                    self.shape,
                    self.loading,
                    self.backend,
                )
            })
            .as_ref()
            .map_err(Clone::clone)
    }

    /// Whether the model has been loaded (successfully or not).
    pub(crate) fn is_loaded(&self) -> bool {
        self.plan.get().is_some()
    }

    /// Runs the model (loading it first if needed) on one NHWC tensor of its input shape.
    pub(crate) fn run(&self, data: Vec<f32>) -> Result<Vec<ModelOutput>, FaceError> {
        run_plan(self.name, self.load()?, self.shape, data)
    }
}

/// An embedded ONNX model with one fixed NHWC input, loaded on its first run by the engine it
/// was made for: the face models' machinery ([`Backend`], tract's preparation, ONNX Runtime's
/// library and sessions) for another stage's model (the person matte's, under ONNX Runtime).
pub struct OnnxModel(LazyPlan);

impl OnnxModel {
    /// The model `bytes`, called `name` in its errors, whose one input has the NHWC `shape`.
    pub fn new(
        name: &'static str,
        bytes: &'static [u8],
        shape: [usize; 4],
        backend: Backend,
    ) -> Self {
        OnnxModel(LazyPlan::new(
            name,
            bytes,
            shape,
            ModelLoading::Optimized,
            backend,
        ))
    }

    /// Loads the model now, if not yet loaded.
    ///
    /// # Errors
    /// [`FaceError::Model`] when the engine cannot read or prepare it, [`FaceError::Backend`]
    /// when ONNX Runtime is chosen and its library cannot be loaded (or this build has none).
    pub fn load(&self) -> Result<(), FaceError> {
        self.0.load().map(|_| ())
    }

    /// Runs the model on its input's values (row-major, as many as the shape has): each
    /// output's shape and values.
    ///
    /// # Errors
    /// As [`OnnxModel::load`], and [`FaceError::Model`] when the run fails.
    pub fn run(&self, data: Vec<f32>) -> Result<Vec<ModelOutput>, FaceError> {
        self.0.run(data)
    }
}

/// ONNX Runtime through the `ort` crate, the library loaded at run time (`load-dynamic`).
#[cfg(feature = "ort")]
mod onnxruntime {
    use std::sync::{Mutex, OnceLock};

    use ort::session::Session;
    use ort::value::Tensor;

    use super::ModelOutput;
    use crate::error::FaceError;

    /// The environment variable naming the `libonnxruntime` shared library.
    pub(super) const DYLIB_VAR: &str = "RELIGHT_ORT_DYLIB";

    /// The ONNX Runtime environment, created once per process from the library.
    static ENVIRONMENT: OnceLock<Result<ort::environment::Environment, FaceError>> =
        OnceLock::new();

    fn environment() -> Result<&'static ort::environment::Environment, FaceError> {
        ENVIRONMENT
            .get_or_init(|| {
                let path = std::env::var_os(DYLIB_VAR)
                    .map(std::path::PathBuf::from)
                    .unwrap_or_else(|| "libonnxruntime.so".into());
                // Checked here: a missing file gives one clear line, not the loader's message.
                if path.components().count() > 1 && !path.is_file() {
                    return Err(FaceError::Backend(format!(
                        "ONNX Runtime library {} not found (set {DYLIB_VAR} to libonnxruntime's path, e.g. \
                         onnxruntime/capi/libonnxruntime.so.* of the PyPI onnxruntime wheel)",
                        path.display()
                    )));
                }
                let fail = |e: &dyn std::fmt::Display| {
                    FaceError::Backend(format!(
                        "cannot load ONNX Runtime from {} ({}; set {DYLIB_VAR} to libonnxruntime's path)",
                        path.display(),
                        e.to_string().replace('\n', " ")
                    ))
                };
                let builder = ort::init_from(&path).map_err(|e| fail(&e))?;
                builder.build().map_err(|e| fail(&e))
            })
            .as_ref()
            .map_err(Clone::clone)
    }

    /// A session on one embedded model, one intra-op thread (the callers parallelize over photos).
    pub(super) fn load(name: &'static str, bytes: &[u8]) -> Result<Mutex<Session>, FaceError> {
        let env = environment()?;
        let err = |e: &dyn std::fmt::Display| FaceError::model(name, e);
        let session = Session::builder(env)
            .map_err(|e| err(&e))?
            .with_intra_threads(1)
            .map_err(|e| err(&e))?
            .commit_from_memory(bytes)
            .map_err(|e| err(&e))?;
        Ok(Mutex::new(session))
    }

    /// Runs a session on one NHWC f32 tensor: every output flattened, with its shape.
    pub(super) fn run(
        name: &'static str,
        session: &Mutex<Session>,
        shape: [usize; 4],
        data: Vec<f32>,
    ) -> Result<Vec<ModelOutput>, FaceError> {
        let err = |e: &dyn std::fmt::Display| FaceError::model(name, e);
        let input = Tensor::from_array((shape, data)).map_err(|e| err(&e))?;
        let mut session = session
            .lock()
            .map_err(|_| FaceError::model(name, "a thread panicked while running the model"))?;
        let outputs = session.run(ort::inputs![input]).map_err(|e| err(&e))?;
        outputs
            .iter()
            .map(|(_, v)| {
                let (shape, values) = v.try_extract_tensor::<f32>().map_err(|e| err(&e))?;
                let shape = shape.iter().map(|&d| d.max(0) as usize).collect();
                Ok((shape, values.to_vec()))
            })
            .collect()
    }
}
