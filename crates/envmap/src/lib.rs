//! # relight-envmap: the radiance environment map of a face (Wen, Liu & Huang §4–§6)
//!
//! From a photo's linear pixels and the camera-frame normals of the face under them, estimate the
//! 9×3 spherical-harmonic coefficients of the face's **radiance environment map**
//! `I(n) = Σ ρ₀₀ Â_l L_lm Y_lm(n)` (the paper's eq. 16, with the average albedo of eq. 17–18 folded in).
//!
//! * [`estimate`] is a weighted least-squares fit of eq. 16 over skin pixels, made robust by
//!   iteratively reweighted least squares (Tukey's biweight, scale from the median absolute
//!   residual), regularized so that normals which do not span the sphere never give NaN.
//! * The photo only sees normals facing the camera; [`BackMode`] chooses what the map does
//!   behind the face (§6): symmetric, dark, or chosen by the paper's rule.
//! * [`Estimate::light_direction`] is the dominant light direction, from a separate robust fit
//!   of one distant light's clamped cosine `max(0, n · b)` to the face's luminance;
//!   [`dominant_direction`] reads the l = 1 band off any map (a poorer estimate on faces).
//!
//! ```
//! use relight_envmap::{estimate, BackMode, EstimateOptions};
//! use relight_sh::ShRgb;
//! // A hemisphere of normals lit by a known map.
//! let mut truth = ShRgb::ZERO;
//! truth.0[0] = [1.2; 3];
//! truth.0[2] = [0.4; 3];
//! let mut normals = Vec::new();
//! for i in 0..40 {
//!     for j in 0..40 {
//!         let (x, y) = (i as f32 / 20.0 - 0.975, j as f32 / 20.0 - 0.975);
//!         if x * x + y * y < 0.9 {
//!             normals.push([x, y, (1.0 - x * x - y * y).sqrt()]);
//!         }
//!     }
//! }
//! let rgb: Vec<[f32; 3]> = normals.iter().map(|&n| truth.eval(n)).collect();
//! let prior = vec![1.0; rgb.len()];
//! let opts = EstimateOptions { back: BackMode::None, ..EstimateOptions::default() };
//! let est = estimate(&rgb, &normals, &prior, &opts).unwrap();
//! assert!((est.sh.0[0][0] - 1.2).abs() < 0.01);
//! assert!((est.sh.0[2][1] - 0.4).abs() < 0.01);
//! ```
//!
//! This crate does no file, network or terminal IO.
#![forbid(unsafe_code)]
#![warn(missing_docs)]
// Index loops over fixed-size arrays mirror the equations (and are what the compiler vectorizes).
#![allow(clippy::needless_range_loop)]

mod back;
mod clamped;
mod direction;
mod error;
mod estimate;
mod normal_eq;

pub use back::{dark_back, Z_EVEN, Z_ODD};
pub use direction::{direction_from_l1, dominant_direction};
pub use error::EstimateError;
pub use estimate::{estimate, BackMode, Estimate, EstimateOptions};
