//! What the studio asks of the library: analyse a photo (decode, find every face, rasterize
//! its maps, estimate its radiance environment map by eq. 16 — one call), relight it at full
//! resolution with new coefficients (eq. 8 / 13, the code of `relight apply`) and project an HDR
//! environment onto the 9 coefficients.
//!
//! The server talks to an [`Engine`] so that its security and API tests run on a small
//! stand-in (in `tests.rs`) without models; the program uses `library::LibraryEngine`.

use std::any::Any;
use std::sync::Arc;

use axum::http::StatusCode;
use relight::{BackMode, FaceMaps, RelightRegion, RepairMode, ShRgb, ShadowsMode};

/// Options of one analysis.
#[derive(Clone, Copy, Debug)]
pub struct AnalyzeOptions {
    /// Largest photo in pixels; larger ones are refused before decoding allocates.
    pub max_pixels: u64,
    /// Largest side in pixels.
    pub max_side: u32,
    /// The back-hemisphere assumption of §6.
    pub back: BackMode,
    /// Which pixels around each face are relit (`relight apply --region`).
    pub region: RelightRegion,
    /// The faces' own shadows (`relight apply --shadows`): in the estimate and the ratio.
    pub shadows: ShadowsMode,
    /// A first look: the faces, their estimates and the face's own maps only, whatever
    /// `region` says, without the highlight and fold planes ([`Analysis::complete`] false);
    /// [`Engine::with_region`] completes it. A large photo's preview then comes in a fraction
    /// of the time (the person matte, the heads' geometry and the planes come after).
    pub quick: bool,
}

/// One face of an analysed photo.
#[derive(Clone, Debug)]
pub struct FaceResult {
    /// [x, y, w, h] in full-resolution pixels.
    pub bbox: [f32; 4],
    /// Whether its maps ([`Analysis::maps`]) reach beyond the face (a head or person region): the ratio's albedo bound
    /// then also covers the pixels outside the face ([`relight::albedo_bounded`]).
    pub beyond_face: bool,
    /// The estimated radiance environment map (eq. 16).
    pub sh: ShRgb,
    /// Pixels used by the estimate.
    pub pixels: usize,
    /// Residual of the fit (RMS, linear intensity).
    pub residual: f32,
    /// The back-hemisphere choice that was applied (`symmetric` / `dark`).
    pub back: String,
    /// Dominant light direction (camera frame).
    pub light_direction: [f32; 3],
    /// The face's skin colour as a tint with mean 1 (the face's mean colour under its own
    /// map): a lighting file describes light, the map is light × albedo (eq. 16), and
    /// `relight apply` multiplies a file's light by this tint.
    pub tint: [f32; 3],
    /// The face's mean brightness under its own map (mean over skin and channels): the unit of
    /// the editor's lights and ambient, as in `relight edit`.
    pub level: f32,
    /// The photo's specular highlight at each pixel of the face's own window `face_window`
    /// (linear, 0 where there is none: [`relight::highlight_amounts`]), which the preview
    /// re-renders for the new light as the export does (`RelightOptions::highlights`).
    pub highlights: Vec<f32>,
    /// What the bound at the face's folds needs beyond the new light
    /// ([`relight::fold_guide`]), over `face_window`, which the preview applies per pixel as
    /// the export does (`RelightOptions::folds`). Empty: no bound.
    pub folds: relight::FoldGuide,
    /// The local mean `Ī` the albedo bound judges each pixel by ([`relight::albedo_reference`]),
    /// over the maps' window (the region relit), which the preview bounds by as the export
    /// does. Empty: each pixel by itself (a quick analysis, until it is completed).
    pub local: Vec<[f32; 3]>,
    /// The face's own window (full-resolution pixels, inside `maps`' window), where
    /// `highlights` and `folds` lie.
    pub face_window: relight::Window,
    /// What the preview casts the face's own shadows from ([`relight::shadow_planes`], over
    /// the maps' window), as the export does; `None` with shadows off.
    pub shadows: Option<relight::ShadowPlanes>,
    /// The brightest plausible albedo of the ratio's bound (`relight::RatioOptions`,
    /// `FaceAnalysis::max_albedo`), which the preview applies like the export; `None` = unbounded.
    pub max_albedo: Option<f32>,
}

/// Each face's normals (camera frame), soft mask and regions over a window of the
/// full-resolution photo, held by whoever owns them: the maps the export relights over (the
/// face's, or its head's under a larger region).
pub trait FaceMapsOf: Send + Sync {
    /// The maps of face `face` (an index of [`Analysis::faces`]).
    fn face_maps(&self, face: usize) -> &FaceMaps;
}

impl FaceMapsOf for Vec<FaceMaps> {
    fn face_maps(&self, face: usize) -> &FaceMaps {
        &self[face]
    }
}

/// Linear RGB pixels, row-major, held by whoever owns them: converted already, or converted
/// from the photo when asked (a quick analysis's photo, [`AnalyzeOptions::quick`]).
pub trait Pixels: Send + Sync {
    /// Pixels `start .. start + len`: borrowed when they are held converted, else converted
    /// into `scratch`.
    fn span<'a>(
        &'a self,
        start: usize,
        len: usize,
        scratch: &'a mut Vec<[f32; 3]>,
    ) -> &'a [[f32; 3]];

    /// Adds pixels `start .. start + len`, `k` at a time (the last run cut short), to `sums`,
    /// in order: what adding up [`Pixels::span`] gives, bit for bit (a preview's box filter).
    fn add_runs(
        &self,
        start: usize,
        len: usize,
        k: usize,
        sums: &mut [[f32; 3]],
        scratch: &mut Vec<[f32; 3]>,
    ) {
        relight::sum_runs(self.span(start, len, scratch), k, sums);
    }
}

impl Pixels for Vec<[f32; 3]> {
    fn span<'a>(&'a self, start: usize, len: usize, _: &'a mut Vec<[f32; 3]>) -> &'a [[f32; 3]] {
        &self[start..start + len]
    }
}

/// A decoded, analysed photo.
pub struct Analysis {
    /// Full-resolution width.
    pub width: u32,
    /// Full-resolution height.
    pub height: u32,
    /// The photo in linear intensity, row-major (1.0 = the photo's white). Shared with what
    /// the engine keeps, not copied: a 12-megapixel photo is 150 MB of f32.
    pub linear: Arc<dyn Pixels>,
    /// Every face found, largest first.
    pub faces: Vec<FaceResult>,
    /// Their maps, shared with what the engine keeps (tens of megabytes a face at 12 MP: not
    /// copied).
    pub maps: Arc<dyn FaceMapsOf>,
    /// The region the maps cover.
    pub region: RelightRegion,
    /// The faces' own shadows the estimates and the export model.
    pub shadows: ShadowsMode,
    /// Whether the faces have their highlight and fold planes (a quick analysis has not, and
    /// its preview relights as `--highlights scale --folds off` would until it is completed).
    pub complete: bool,
    /// What the engine needs again for the export (the decoded photo with its format and
    /// metadata); opaque to the server.
    pub keep: Arc<dyn Any + Send + Sync>,
}

/// A relit photo, encoded like its input.
pub struct Exported {
    /// The file's bytes.
    pub bytes: Vec<u8>,
    /// Its media type (`image/png`, `image/jpeg`, ...).
    pub mime: &'static str,
    /// Its usual file extension, without the dot.
    pub ext: &'static str,
}

/// An error a client sees as one line, with the HTTP status that fits it.
#[derive(Debug)]
pub enum StudioError {
    /// The upload is not something we can read (400).
    BadInput(String),
    /// No face in the photo (422).
    NoFace,
    /// Too large: bytes or pixels (413).
    TooLarge(String),
    /// Unknown photo id or face index (404).
    NotFound(String),
    /// Our fault (500).
    Internal(String),
}

impl std::fmt::Display for StudioError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StudioError::BadInput(m) => write!(f, "{m}"),
            StudioError::NoFace => write!(f, "no face found in this photo"),
            StudioError::TooLarge(m) => write!(f, "{m}"),
            StudioError::NotFound(m) => write!(f, "{m}"),
            StudioError::Internal(m) => write!(f, "internal error: {m}"),
        }
    }
}

impl std::error::Error for StudioError {}

impl StudioError {
    /// The HTTP status of this error.
    pub fn status(&self) -> StatusCode {
        match self {
            StudioError::BadInput(_) => StatusCode::BAD_REQUEST,
            StudioError::NoFace => StatusCode::UNPROCESSABLE_ENTITY,
            StudioError::TooLarge(_) => StatusCode::PAYLOAD_TOO_LARGE,
            StudioError::NotFound(_) => StatusCode::NOT_FOUND,
            StudioError::Internal(_) => StatusCode::INTERNAL_SERVER_ERROR,
        }
    }
}

/// What the face should keep of its own look when it takes another photo's light (eq. 13).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum KeepLook {
    /// Nothing: the reference's light as estimated (its skin colour comes along).
    Nothing,
    /// The face's mean brightness.
    Brightness,
    /// The face's mean colour (and so its brightness).
    Colour,
}

/// What an export may choose, as `relight apply` does.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ExportOptions {
    /// The §5.1 repair (`--repair`).
    pub repair: RepairMode,
    /// Whether the photo's highlights are re-rendered for the new light (`--highlights
    /// relight`, the preview's way) or scaled by the diffuse ratio (`scale`).
    pub highlights: bool,
    /// Whether the ratio is bounded at the face's folds (`--folds bound`, the preview's way) or
    /// not (`off`).
    pub folds: bool,
}

/// The library, as the studio uses it. Implementations must be safe to call from many
/// threads at once (requests run concurrently on the blocking pool).
pub trait Engine: Send + Sync + 'static {
    /// Decodes and analyses a photo: every face, its maps and its estimated coefficients.
    fn analyze(&self, bytes: &[u8], opts: &AnalyzeOptions) -> Result<Analysis, StudioError>;
    /// Relights the faces `jobs` names (face index, target map; in this order, the other faces
    /// unchanged) of `analysis` at full resolution and encodes the result like the input photo.
    fn export(
        &self,
        analysis: &Analysis,
        jobs: &[(usize, ShRgb)],
        opts: ExportOptions,
    ) -> Result<Exported, StudioError>;
    /// Loads what the first photo would otherwise wait for (the models), on a thread of its own
    /// at the server's start; errors are left for that photo to report.
    fn warm_up(&self) {}
    /// The same analysis with the maps of another region (the estimates are the face's, so
    /// they do not change; only the pixels relit around each face do), complete.
    fn with_region(
        &self,
        analysis: &Analysis,
        region: RelightRegion,
    ) -> Result<Analysis, StudioError>;
    /// The same photo's faces estimated again under another back assumption (§6) and with or
    /// without their own shadows, with the maps of the analysis's region, complete: what an
    /// upload of the photo with `back` and `shadows` gives.
    fn reestimate(
        &self,
        analysis: &Analysis,
        back: BackMode,
        shadows: ShadowsMode,
    ) -> Result<Analysis, StudioError>;
    /// The target map of `face` for an HDR environment (.hdr / .exr bytes) turned by `yaw_deg`:
    /// as `relight apply` makes it (tinted by the skin; `intensity` `None` = keep the face's mean
    /// brightness, else a factor).
    fn hdr_target(
        &self,
        analysis: &Analysis,
        face: usize,
        bytes: &[u8],
        yaw_deg: f32,
        intensity: Option<f32>,
    ) -> Result<ShRgb, StudioError>;
    /// The target map of `face` with the light of the first face in another photo (eq. 13),
    /// as `relight transfer` makes it.
    fn reference_target(
        &self,
        analysis: &Analysis,
        face: usize,
        bytes: &[u8],
        opts: &AnalyzeOptions,
        keep: KeepLook,
    ) -> Result<ShRgb, StudioError>;
}
