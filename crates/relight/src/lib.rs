//! # relight: relight the faces in photographs
//!
//! An implementation of Wen, Liu & Huang, *Face Relighting with Radiance Environment Maps*
//! (MSR-TR-2002-111). For each face in a photo relight finds its geometry, estimates the
//! face's **radiance environment map** — 9 spherical-harmonic coefficients per colour channel,
//! albedo and the Lambert kernel folded in (the paper's eq. 16) — and re-renders the face under
//! a new map by the **ratio image** I′ = I · E′(n) / E(n) (eq. 8 and 13), blended into the photo
//! through a soft face mask. Pixels outside the faces are not touched.
//!
//! This crate is the API for programs that embed relight; the `relight` command-line tool is a
//! thin layer over it. Every call is stateless per photo: a [`Relighter`] only holds the face
//! models (loaded once, on first use), so one can serve many photos, from many threads.
//!
//! ## 1. Load a photo
//!
//! [`LoadedPhoto::load`] decodes a file (JPEG, PNG 8/16-bit, WebP, TIFF, PNM; EXIF orientation
//! applied; sizes checked before allocating) and converts it to **linear** intensity, because
//! the ratio image is only right in linear light. `None` picks the default transfer: sRGB for
//! 8-bit photos, linear for 16-bit and float ones; pass [`Transfer::Linear`] for linear data
//! such as the Yale B crops, or [`Transfer::Gamma`].
//!
//! ```no_run
//! use relight::{LoadedPhoto, Transfer};
//! let photo = LoadedPhoto::load("portrait.jpg".as_ref(), None)?;
//! assert_eq!(photo.linear.width, photo.photo.width());
//! # Ok::<(), relight::Error>(())
//! ```
//!
//! ## 2. Find the faces and estimate their light
//!
//! [`Relighter::analyze`] finds every face (or reads the geometry from a landmark file, the
//! paper's manual route), rasterizes per-pixel normals, mask and skin regions, and fits each
//! face's radiance environment map by robust least squares over skin pixels (eq. 16). Behind the
//! face the photo says nothing; [`BackMode`] picks the paper's §6 assumption.
//!
//! ```no_run
//! # use relight::*;
//! # let photo = LoadedPhoto::load("portrait.jpg".as_ref(), None)?;
//! let relighter = Relighter::new();
//! let faces = relighter.analyze(&photo, &AnalyzeOptions::default())?;
//! for f in &faces {
//!     println!("face {} at {:?}: light from {:?}, residual {:.4}",
//!         f.index, f.face.bbox, f.estimate.light_direction, f.estimate.residual);
//! }
//! # Ok::<(), relight::Error>(())
//! ```
//!
//! ## 3. Choose the new light and relight
//!
//! The [`target`] module turns what you want into a target map for each face: a rotation of the
//! estimated environment ([`target::rotated`], eq. 8), the light of another face
//! ([`target::transferred`], eq. 13), a lighting file or HDR environment ([`target::applied`],
//! see [`lighting`]), or edits a person can think in ([`target::edited`]). [`relight_faces()`] then
//! applies the ratio image to every face at once and, where the ratio would amplify
//! quantization noise or clipping, repairs the face by constrained texture synthesis (§5.1).
//!
//! ```no_run
//! # use relight::*;
//! # let photo = LoadedPhoto::load("portrait.jpg".as_ref(), None)?;
//! # let faces = Relighter::new().analyze(&photo, &AnalyzeOptions::default())?;
//! let turn = Rotation::new(30.0, 0.0, 0.0)?; // the light swings 30° to the image's right
//! let jobs: Vec<RelightJob> = faces
//!     .iter()
//!     .map(|f| RelightJob { analysis: f, target: target::rotated(&f.estimate, turn) })
//!     .collect();
//! let relit = relight_faces(&photo, &jobs, &RelightOptions::default())?;
//! # Ok::<(), relight::Error>(())
//! ```
//!
//! ## 4. Save
//!
//! [`save_like`] encodes the relit linear image back into the input's own format, bit depth,
//! EXIF and ICC profile, writes it atomically, never over an input, and only over an existing
//! file with `force` (`-` writes to stdout).
//!
//! ```no_run
//! # use relight::*;
//! # let photo = LoadedPhoto::load("portrait.jpg".as_ref(), None)?;
//! # let relit: Relit = unimplemented!();
//! save_like(&photo, &relit, "portrait-relit.jpg".as_ref(), false)?;
//! # Ok::<(), relight::Error>(())
//! ```
//!
//! The whole chain runs in `examples/relight_photo.rs`
//! (`cargo run --release -p relight --example relight_photo -- IN OUT`).
//!
//! ## Conventions
//! Coefficients follow `relight_sh`: real SH l ≤ 2 in the order (0,0), (1,−1), (1,0), (1,1),
//! (2,−2), (2,−1), (2,0), (2,1), (2,2); camera frame x → image right, y up, z toward the viewer;
//! linear intensity, 1.0 = the photo's white.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

mod analyze;
pub mod augment;
pub mod brush;
mod error;
mod geometry_files;
mod io;
pub mod lighting;
pub mod profile;
mod render;
pub mod report;
pub mod sphere;
pub mod target;

pub use analyze::{
    estimate_face, estimate_face_with, AnalyzeOptions, FaceAnalysis, FaceSelect, FaceShadows,
    FaceShape, Geometry, LandmarkInput, LightShares, NormalsMode, RelightRegion, Relighter,
    ShadowsMode, PENUMBRA,
};
pub use error::{error_line, one_line, Error, Result};
pub use geometry_files::{geometry_files, GeometryFiles};
pub use io::{
    check_output, save_image, save_like, save_png, save_text, Encoded, LoadedPhoto, PartialPhoto,
};
pub use render::{
    albedo_bounded, albedo_reference, fold_guide, highlight_amounts, relight_faces,
    relight_faces_into, shadow_planes, RelightJob, RelightOptions, Relit, RelitFace, ShadowPlanes,
};
pub use sphere::sphere_sheet;
pub use target::{AddLight, Edit, Intensity, Keep, Rotation};

pub use relight_envmap::{BackMode, Estimate, EstimateError, EstimateOptions};
pub use relight_face::{Face, FaceError, FaceMaps, Region, Window};
pub use relight_photo::{
    decode, load, sum_runs, AnimWriter, Encoder8, Limits, LinearImage, Photo, PhotoError, Transfer,
};
pub use relight_ratio::{FoldGuide, RatioOptions, MAX_ALBEDO_QUANTILE, MAX_SPECULAR_RATIO, SPIKE};
pub use relight_repair::RepairMode;
pub use relight_sh::{ShRgb, SH_COUNT};
