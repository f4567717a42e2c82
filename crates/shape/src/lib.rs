//! # relight-shape: each face's own geometry, from its photo
//!
//! A stage between the first estimate of the light and the relit photo (photo → face geometry →
//! radiance environment map → **shape** → the map again → relit photo). The face mesh gives
//! every person the same smooth face; here the photo refines it:
//!
//! * [`refine`]: shape from shading — the mesh's normals moved so that the photo's skin is
//!   explained by `ρ · E(n)` (eq. 16) with a slowly varying albedo `ρ`, a height correction
//!   solved by least squares on a grid with a Laplacian prior on the difference to the mesh;
//! * [`shadow`]: what the face's depth hides of the sky at each pixel, as order-2 transfer
//!   vectors (Sloan et al. 2002), and of one distant light (its horizons), so that a side
//!   light's nose and brow shadows are in the estimate (eq. 16) and the ratio image (eq. 8, 13).
//!
//! This crate does no file, network or terminal IO.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod refine;
pub mod shadow;

pub use refine::{refine_normals, RefineError, RefineOptions, Shading};
pub use shadow::{occlusion, LightVisibility, Occlusion, ShadowError, ShadowOptions};
