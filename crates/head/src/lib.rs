//! # relight-head: the whole head, not only the face mesh
//!
//! A stage between face geometry and the ratio image (photo → face geometry → **head** → radiance
//! environment map → relit photo): a soft person matte at the photo's full resolution
//! ([`matte`], MediaPipe's selfie segmentation run with tract, upsampled along the photo's edges),
//! and normals for every pixel of each head ([`geometry`]): the face mesh where it is, and outside
//! it a surface that continues the mesh's depth and slope and turns toward the image plane at the
//! silhouette. The estimation (eq. 16) still trusts only face skin; the ratio image (eq. 8, 13) is
//! applied over the whole head with these normals.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod geometry;
pub mod matte;
pub use geometry::{
    head_geometry, head_geometry_in_photo, matte_windows, Extent, GeometryOptions, HeadMaps,
    Surface,
};
