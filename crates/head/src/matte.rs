//! The person matte: MediaPipe's selfie segmentation run with tract (or ONNX Runtime, feature
//! `ort`), upsampled to the photo's full resolution along the photo's own edges with a colour
//! guided filter. This is the region the ratio image (paper eq. 8, 13) is applied over when the
//! whole head or person is relit; no equation of the paper itself (see `docs/notes/matte.md`).
//!
//! Two models (converted by `scripts/models/convert_selfie.py`, checked against MediaPipe's
//! Python `SelfieSegmentation` to 7e-5 at model resolution; embedded as tract's NNEF of the
//! decluttered ONNX graph, [`decluttered_nnef`], which loads in half the time and computes the
//! same probabilities within 2e-5):
//! - [`MatteModel::General`]: input 256×256, RGB in [0, 1], NHWC;
//! - [`MatteModel::Landscape`]: input 256 wide × 144 high, the same otherwise.
//!
//! Both see the whole photo stretched to their input (MediaPipe's `keep_aspect_ratio: false`) and
//! return one channel at the same size: the person's probability (the model ends in a sigmoid;
//! MediaPipe applies no further activation). [`Matting::matte`] then:
//! 1. averages the photo down by an integer factor to a working image whose longer side is at
//!    most [`MatteParams::working_size`] (area average, so a large photo does not alias);
//! 2. resamples the working image bilinearly to the model's input and runs the model;
//! 3. resizes the probability bilinearly to the working size and runs the colour guided filter
//!    there (radius [`MatteParams::radius`] × the working image's longer side, regularization
//!    [`MatteParams::eps`]), giving the linear coefficients ā, b̄ of q = āᵀI + b̄;
//! 4. upsamples ā and b̄ bilinearly to the photo and evaluates q with the full-resolution photo
//!    as I, clamped to [0, 1].

pub mod composite;
pub mod guided;

use image::RgbImage;
use tract_onnx::prelude::*;

use guided::{
    apply_full, apply_full_spans, coefficients, downsample_area, resize_bilinear, Coefficients,
};
use relight_face::Window;
use std::sync::OnceLock;

/// The two models as NNEF archives written by [`decluttered_nnef`] from the committed ONNX files
/// (`cargo run --release -p relight-head --example export_nnef -- models/mediapipe`; a test checks
/// that they compute what the ONNX files do, `tests/matte.rs`).
static GENERAL_NNEF: &[u8] =
    include_bytes!("../../../models/mediapipe/selfie_segmentation.nnef.tar");
static LANDSCAPE_NNEF: &[u8] =
    include_bytes!("../../../models/mediapipe/selfie_segmentation_landscape.nnef.tar");
/// The committed ONNX files themselves, for ONNX Runtime (feature `ort`).
#[cfg(feature = "ort")]
static GENERAL_ONNX: &[u8] = include_bytes!("../../../models/mediapipe/selfie_segmentation.onnx");
#[cfg(feature = "ort")]
static LANDSCAPE_ONNX: &[u8] =
    include_bytes!("../../../models/mediapipe/selfie_segmentation_landscape.onnx");

/// What can go wrong while loading the matte models or matting a photo.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum MatteError {
    /// An embedded model could not be parsed, optimized or run by tract.
    #[error("matte model `{model}`: {message}")]
    Model {
        /// Which model: `selfie_segmentation` or `selfie_segmentation_landscape`.
        model: &'static str,
        /// tract's message (its whole chain on one line).
        message: String,
    },
    /// The image has no pixels.
    #[error("image of {width}×{height} pixels cannot be matted: {reason}")]
    BadImage {
        /// Width in pixels.
        width: u32,
        /// Height in pixels.
        height: u32,
        /// Why.
        reason: &'static str,
    },
    /// A model input of the wrong length was given to [`Matting::run_model`].
    #[error("model `{model}` takes {expected} input values, got {got}")]
    BadInput {
        /// The model.
        model: &'static str,
        /// Values it takes (height × width × 3).
        expected: usize,
        /// Values given.
        got: usize,
    },
    /// Parameters out of range.
    #[error("matte parameters out of range: {0}")]
    BadParams(&'static str),
}

impl MatteError {
    fn model(model: &'static str, e: impl std::fmt::Display) -> Self {
        MatteError::Model {
            model,
            message: format!("{e:#}").replace('\n', " "),
        }
    }
}

/// Which of the two selfie segmentation models.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum MatteModel {
    /// `selfie_segmentation`: 256×256.
    General,
    /// `selfie_segmentation_landscape`: 256 wide × 144 high.
    Landscape,
}

impl MatteModel {
    /// The model's input (and output) size, (width, height).
    pub fn size(self) -> (usize, usize) {
        match self {
            MatteModel::General => (256, 256),
            MatteModel::Landscape => (256, 144),
        }
    }

    /// The model's name (the .tflite/.onnx file stem).
    pub fn name(self) -> &'static str {
        match self {
            MatteModel::General => "selfie_segmentation",
            MatteModel::Landscape => "selfie_segmentation_landscape",
        }
    }
}

/// How the matte is computed; [`Default`] is what `docs/notes/matte.md` measured.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MatteParams {
    /// Longer side, in pixels, of the working image the guided filter runs on (the photo is
    /// averaged down by the smallest integer factor that fits; smaller photos are used as they are).
    pub working_size: u32,
    /// Guided-filter window radius as a fraction of the working image's longer side.
    pub radius: f32,
    /// Guided-filter regularization ε (on variances of colours in [0, 1]): smaller follows the
    /// photo's edges more closely, larger stays closer to the model's soft probability.
    pub eps: f32,
    /// Width / height at and above which the landscape model is used.
    pub landscape_aspect: f32,
}

impl Default for MatteParams {
    fn default() -> Self {
        MatteParams {
            working_size: 512,
            radius: 1.0 / 128.0,
            eps: 1e-4,
            landscape_aspect: 4.0 / 3.0,
        }
    }
}

/// A soft matte at a photo's full resolution.
#[derive(Clone, Debug, PartialEq)]
pub struct Matte {
    /// Width in pixels (the photo's).
    pub width: u32,
    /// Height in pixels (the photo's).
    pub height: u32,
    /// The person's opacity in [0, 1], row-major, `width × height` values.
    pub alpha: Vec<f32>,
    /// The model that was run.
    pub model: MatteModel,
}

impl Matte {
    /// Opacity at pixel (x, y).
    ///
    /// # Panics
    /// If (x, y) is outside the matte.
    pub fn at(&self, x: u32, y: u32) -> f32 {
        assert!(
            x < self.width && y < self.height,
            "({x}, {y}) outside the matte"
        );
        self.alpha[y as usize * self.width as usize + x as usize]
    }
}

/// A runnable tract plan of a matte model.
pub type Plan = Arc<TypedRunnableModel>;

/// The NNEF reader and writer with tract's operators and the ONNX ones tract adds.
fn nnef() -> tract_nnef::framework::Nnef {
    use tract_onnx::WithOnnx as _;
    tract_nnef::nnef().with_onnx()
}

/// The ONNX model `onnx` of `model` with its input's shape fixed, typed and decluttered by tract,
/// written as an NNEF archive (a tar of `graph.nnef` and the tensors; the names tract gives the
/// nodes it adds vary from run to run, so two runs' archives differ in bytes, not in what they
/// compute). Loading that archive and generating code ([`Matting::load`]) skips the declutter
/// passes that are two thirds of tract's whole `into_optimized` on the ONNX model (measured:
/// 134–149 ms → 67–73 ms, and 14.3 against 14.9 ms a run); the probabilities agree with that
/// plan's within 2e-5 (its kernels sum in another order; `tests/matte.rs`).
///
/// # Errors
/// [`MatteError::Model`] when tract cannot read, type, declutter or write the model.
pub fn decluttered_nnef(model: MatteModel, onnx: &[u8]) -> Result<Vec<u8>, MatteError> {
    let err = |e: TractError| MatteError::model(model.name(), e);
    let decluttered = typed_onnx(model, onnx)?.into_decluttered().map_err(err)?;
    nnef()
        .write_to_tar_with_config(&decluttered, Vec::new(), false, true)
        .map_err(err)
}

/// The runnable plan of an archive of [`decluttered_nnef`]: read, then code generation only
/// (the graph is decluttered already).
fn load(model: MatteModel, nnef_tar: &[u8]) -> Result<Plan, MatteError> {
    let err = |e: TractError| MatteError::model(model.name(), e);
    let mut typed = nnef()
        .model_for_read(&mut std::io::Cursor::new(nnef_tar))
        .map_err(err)?;
    typed.optimize().map_err(err)?;
    typed.into_runnable().map_err(err)
}

/// The plan of tract's whole optimization of the ONNX model (parse, type, declutter, generate
/// code): what [`Matting`] ran before the NNEF archives, kept to check them against.
#[doc(hidden)]
pub fn plan_from_onnx(model: MatteModel, onnx: &[u8]) -> Result<Plan, MatteError> {
    let err = |e: TractError| MatteError::model(model.name(), e);
    typed_onnx(model, onnx)?
        .into_optimized()
        .map_err(err)?
        .into_runnable()
        .map_err(err)
}

/// The ONNX model `onnx` of `model` read by tract with its input's shape fixed, typed.
fn typed_onnx(model: MatteModel, onnx: &[u8]) -> Result<TypedModel, MatteError> {
    let err = |e: TractError| MatteError::model(model.name(), e);
    let (w, h) = model.size();
    tract_onnx::onnx()
        .model_for_read(&mut std::io::Cursor::new(onnx))
        .map_err(err)?
        .with_input_fact(0, f32::fact([1, h, w, 3]).into())
        .map_err(err)?
        .into_typed()
        .map_err(err)
}

/// A matte model ready to run.
enum Engine {
    /// tract's plan of the embedded NNEF archive.
    Tract(Plan),
    /// ONNX Runtime's session of the committed ONNX file.
    #[cfg(feature = "ort")]
    Ort(relight_face::OnnxModel),
}

/// The two selfie segmentation models, each loaded and optimized once, on the first photo that
/// needs it (a portrait never pays for the landscape model); `Send + Sync`, so one `Matting` can
/// serve several threads. They run with the engine the face models use
/// ([`relight_face::default_backend`] when made, or the one given): ONNX Runtime with the
/// feature `ort`, else tract.
pub struct Matting {
    general: OnceLock<Result<Engine, MatteError>>,
    landscape: OnceLock<Result<Engine, MatteError>>,
    params: MatteParams,
    backend: relight_face::Backend,
}

impl std::fmt::Debug for Matting {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Matting")
            .field("params", &self.params)
            .finish_non_exhaustive()
    }
}

impl Matting {
    /// The matte with the default parameters; each model is loaded when first needed
    /// ([`Matting::load`] loads them now).
    pub fn new() -> Result<Self, MatteError> {
        Matting::with_params(MatteParams::default())
    }

    /// The matte with the given parameters (checked here); models loaded when first needed.
    pub fn with_params(params: MatteParams) -> Result<Self, MatteError> {
        Matting::with_backend(params, relight_face::default_backend())
    }

    /// [`Matting::with_params`] with the models run by `backend` (ONNX Runtime needs the feature
    /// `ort`; without it, tract runs them).
    pub fn with_backend(
        params: MatteParams,
        backend: relight_face::Backend,
    ) -> Result<Self, MatteError> {
        check_params(&params)?;
        Ok(Matting {
            general: OnceLock::new(),
            landscape: OnceLock::new(),
            params,
            backend,
        })
    }

    /// Loads (parses and optimizes) `model` now, if not yet loaded: for a server that wants its
    /// first request to find it ready.
    pub fn load(&self, model: MatteModel) -> Result<(), MatteError> {
        self.plan(model).map(|_| ())
    }

    fn plan(&self, model: MatteModel) -> Result<&Engine, MatteError> {
        let (cell, bytes) = match model {
            MatteModel::General => (&self.general, GENERAL_NNEF),
            MatteModel::Landscape => (&self.landscape, LANDSCAPE_NNEF),
        };
        cell.get_or_init(|| {
            #[cfg(feature = "ort")]
            if self.backend() == relight_face::Backend::OnnxRuntime {
                let onnx = match model {
                    MatteModel::General => GENERAL_ONNX,
                    MatteModel::Landscape => LANDSCAPE_ONNX,
                };
                let (w, h) = model.size();
                let m =
                    relight_face::OnnxModel::new(model.name(), onnx, [1, h, w, 3], self.backend);
                m.load().map_err(|e| MatteError::model(model.name(), e))?;
                return Ok(Engine::Ort(m));
            }
            load(model, bytes).map(Engine::Tract)
        })
        .as_ref()
        .map_err(Clone::clone)
    }

    /// The parameters in use.
    pub fn params(&self) -> &MatteParams {
        &self.params
    }

    /// The engine the models run with: the one asked for, but tract where this build has no
    /// ONNX Runtime (feature `ort`).
    pub fn backend(&self) -> relight_face::Backend {
        if cfg!(feature = "ort") {
            self.backend
        } else {
            relight_face::Backend::Tract
        }
    }

    /// Which model a photo of this size gets: landscape when width / height ≥
    /// [`MatteParams::landscape_aspect`].
    pub fn model_for(&self, width: u32, height: u32) -> MatteModel {
        if width as f32 >= self.params.landscape_aspect * height as f32 {
            MatteModel::Landscape
        } else {
            MatteModel::General
        }
    }

    /// Runs one model on its input tensor (NHWC, height × width × 3 values, RGB in [0, 1]) and
    /// returns its output: the person's probability, height × width values, row-major.
    pub fn run_model(&self, model: MatteModel, input: &[f32]) -> Result<Vec<f32>, MatteError> {
        let (w, h) = model.size();
        let name = model.name();
        if input.len() != w * h * 3 {
            return Err(MatteError::BadInput {
                model: name,
                expected: w * h * 3,
                got: input.len(),
            });
        }
        let v: Vec<f32> = match self.plan(model)? {
            Engine::Tract(plan) => {
                let err = |e: TractError| MatteError::model(name, e);
                let t = Tensor::from_shape(&[1, h, w, 3], input).map_err(err)?;
                let out = plan.run(tvec!(t.into())).map_err(err)?;
                let view = out[0].to_plain_array_view::<f32>().map_err(err)?;
                view.iter().copied().collect()
            }
            #[cfg(feature = "ort")]
            Engine::Ort(m) => {
                let out = m
                    .run(input.to_vec())
                    .map_err(|e| MatteError::model(name, e))?;
                out.into_iter().next().map(|(_, v)| v).unwrap_or_default()
            }
        };
        if v.len() != w * h {
            return Err(MatteError::model(
                name,
                format!("output of {} values, not {}", v.len(), w * h),
            ));
        }
        Ok(v)
    }

    /// The model's probability at model resolution for a photo: the photo averaged down by the
    /// largest integer factor that keeps it at least the model's size, stretched bilinearly to
    /// the model's input (a photo of exactly that size goes in unchanged), and run.
    pub fn model_mask(&self, img: &RgbImage, model: MatteModel) -> Result<Vec<f32>, MatteError> {
        check_image(img)?;
        let (mw, mh) = model.size();
        let f = (img.width() as usize / mw)
            .min(img.height() as usize / mh)
            .max(1);
        let (planes, w, h) = downsample_area(img, f);
        self.run_model(model, &model_input(&planes, w, h, model))
    }

    /// The soft matte of the person at the photo's full resolution (module docs, steps 1–4).
    pub fn matte(&self, img: &RgbImage) -> Result<Matte, MatteError> {
        self.matte_within(img, None)
    }

    /// [`Matting::matte`] evaluated at full resolution only inside `within` (windows of the
    /// photo; `None` is the whole photo), 0 elsewhere: the model and the guided filter's
    /// coefficients still see the whole photo, so inside the windows every value is bit for bit
    /// the whole matte's. A whole-head relight reads the matte only around each head
    /// (`relight_head::geometry::matte_windows`), and the last, full-resolution step is most of
    /// a large photo's matting time.
    pub fn matte_within(
        &self,
        img: &RgbImage,
        within: Option<&[Window]>,
    ) -> Result<Matte, MatteError> {
        check_image(img)?;
        let (w, h) = (img.width() as usize, img.height() as usize);
        let model = self.model_for(img.width(), img.height());
        let long = w.max(h);
        let f = long.div_ceil(self.params.working_size as usize).max(1);
        let (guide, ww, wh) = downsample_area(img, f);
        let (mw, mh) = model.size();
        let prob = self.run_model(model, &model_input(&guide, ww, wh, model))?;
        let p = resize_bilinear(&prob, mw, mh, ww, wh);
        let r = ((self.params.radius * ww.max(wh) as f32).round() as usize).max(1);
        let c: Coefficients = coefficients(&guide, &p, ww, wh, r, self.params.eps);
        let alpha = match within {
            None => apply_full(&c, img),
            Some(wins) => apply_full_spans(&c, img, |y| row_span(wins, y)),
        };
        Ok(Matte {
            width: img.width(),
            height: img.height(),
            alpha,
            model,
        })
    }
}

/// The pixels of row `y` that any of `wins` covers, as one span from the leftmost to the
/// rightmost (windows that share a row are usually one head's, side by side).
fn row_span(wins: &[Window], y: usize) -> Option<(usize, usize)> {
    let mut span: Option<(usize, usize)> = None;
    for win in wins {
        let (y0, x0) = (win.y0 as usize, win.x0 as usize);
        if win.width == 0 || y < y0 || y >= y0 + win.height as usize {
            continue;
        }
        let (a, b) = (x0, x0 + win.width as usize);
        span = Some(match span {
            Some((s0, s1)) => (s0.min(a), s1.max(b)),
            None => (a, b),
        });
    }
    span
}

fn check_params(p: &MatteParams) -> Result<(), MatteError> {
    if p.working_size < 8 {
        return Err(MatteError::BadParams("working_size below 8"));
    }
    if !(p.radius.is_finite() && p.radius > 0.0 && p.radius <= 0.5) {
        return Err(MatteError::BadParams("radius not in (0, 0.5]"));
    }
    if !(p.eps.is_finite() && p.eps > 0.0) {
        return Err(MatteError::BadParams("eps not positive"));
    }
    if p.landscape_aspect.is_nan() || p.landscape_aspect <= 0.0 {
        return Err(MatteError::BadParams("landscape_aspect not positive"));
    }
    Ok(())
}

fn check_image(img: &RgbImage) -> Result<(), MatteError> {
    if img.width() == 0 || img.height() == 0 {
        return Err(MatteError::BadImage {
            width: img.width(),
            height: img.height(),
            reason: "no pixels",
        });
    }
    Ok(())
}

/// The model's NHWC input from three planes in [0, 1]: bilinear, pixel centres aligned (the
/// identity when the planes already have the model's size).
fn model_input(planes: &[Vec<f32>; 3], w: usize, h: usize, model: MatteModel) -> Vec<f32> {
    let (mw, mh) = model.size();
    let rs: Vec<Vec<f32>> = planes
        .iter()
        .map(|p| resize_bilinear(p, w, h, mw, mh))
        .collect();
    let mut t = vec![0.0f32; mw * mh * 3];
    for (i, px) in t.chunks_exact_mut(3).enumerate() {
        px[0] = rs[0][i];
        px[1] = rs[1][i];
        px[2] = rs[2][i];
    }
    t
}
