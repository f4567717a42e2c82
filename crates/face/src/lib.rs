//! # relight-face: face geometry from a photo
//!
//! The second stage of relight (photo → **face geometry** → radiance environment map → relit photo).
//! For each face: a bounding box, a 468-point mesh with depth (MediaPipe's face mesh topology),
//! and, rasterized at full resolution, per-pixel normals in the camera frame (x right, y up,
//! z toward the viewer), depth, a soft mask and region labels. The paper's §6 manual route
//! (user feature points fitted with a generic mesh) produces the same [`Face`] type.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod types;

// Geometry without models: the canonical mesh, regions, rasterization, the manual route, files.
pub mod canonical;
pub mod landmarks_file;
pub mod manual;
pub mod raster;

// Errors of detection and the mesh, and the model-input resampler (no tract needed).
pub mod error;
pub mod sample;
pub use error::FaceError;
pub use sample::Square;

// Detection and the face mesh (tract-onnx).
#[cfg(feature = "models")]
pub mod detect;
#[cfg(feature = "models")]
mod engine;
#[cfg(feature = "models")]
pub mod finder;
#[cfg(feature = "models")]
pub mod mesh;

#[cfg(feature = "models")]
pub use detect::{Detection, ModelLoading};
#[cfg(feature = "models")]
pub use engine::{default_backend, set_default_backend, Backend, ModelOutput, OnnxModel};
#[cfg(feature = "models")]
pub use finder::FaceFinder;

pub use types::{Face, FaceMaps, Region, Window};
