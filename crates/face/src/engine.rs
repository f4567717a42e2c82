//! Loading and running the three embedded ONNX models (the two BlazeFace detectors and the face
//! mesh) with tract-onnx, each model loaded only when a photo first needs it. No equation of the
//! paper: this is the machinery under the face-geometry stage that gives n(v) of eq. 16.
//!
//! Loading is most of a one-photo command's wall time, so a model is parsed and prepared on its
//! first use ([`LazyPlan`]): a photo whose face the short-range detector finds never loads the
//! full-range detector (docs/notes/face-detect.md, session 10).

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

/// A runnable tract model (optimized once, run many times).
pub(crate) type Plan = Arc<TypedRunnableModel>;

/// Loads an embedded ONNX model with a fixed NHWC input shape and prepares it for tract.
pub(crate) fn load_plan(
    name: &'static str,
    bytes: &[u8],
    shape: [usize; 4],
    loading: ModelLoading,
) -> Result<Plan, FaceError> {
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
pub(crate) type Output = (Vec<usize>, Vec<f32>);

/// Runs a plan on one NHWC f32 tensor and returns every output as a flat vector with its shape.
pub(crate) fn run_plan(
    name: &'static str,
    plan: &Plan,
    shape: [usize; 4],
    data: Vec<f32>,
) -> Result<Vec<Output>, FaceError> {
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
    plan: OnceLock<Result<Plan, FaceError>>,
}

impl LazyPlan {
    /// A model that loads when first run.
    pub(crate) fn new(
        name: &'static str,
        bytes: &'static [u8],
        shape: [usize; 4],
        loading: ModelLoading,
    ) -> Self {
        LazyPlan {
            name,
            bytes,
            shape,
            loading,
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
            .get_or_init(|| load_plan(self.name, self.bytes, self.shape, self.loading))
            .as_ref()
            .map_err(Clone::clone)
    }

    /// Whether the model has been loaded (successfully or not).
    pub(crate) fn is_loaded(&self) -> bool {
        self.plan.get().is_some()
    }

    /// Runs the model (loading it first if needed) on one NHWC tensor of its input shape.
    pub(crate) fn run(&self, data: Vec<f32>) -> Result<Vec<Output>, FaceError> {
        run_plan(self.name, self.load()?, self.shape, data)
    }
}
