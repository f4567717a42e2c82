//! # relight-sh: the language of light
//!
//! Real spherical harmonics of order l ≤ 2 and everything relight does with them: the 9 basis
//! functions with the constants of Ramamoorthi & Hanrahan (2001), the Lambert kernel
//! (Wen, Liu & Huang eq. 14–16), rotation, lights, environment projection and the lit sphere.
//!
//! ## The convention (used everywhere in relight)
//! * Coefficients are ordered (0,0), (1,−1), (1,0), (1,1), (2,−2), (2,−1), (2,0), (2,1), (2,2).
//! * Directions are in the camera frame: x to the image's right, y up, z toward the viewer.
//! * A [`ShRgb`] holds the coefficients of a **radiance environment map** (albedo and the
//!   Lambert kernel folded in, the paper's eq. 16), in linear intensity where 1.0 is the photo's
//!   white: `I(n) = Σ c_i · Y_i(n)` per channel.
//!
//! This crate does no file, network or terminal IO.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod basis;

pub use basis::{basis, ShRgb, SH_COUNT};
