//! Errors of the radiance environment map estimation (eq. 16).

use thiserror::Error;

/// Why an estimate could not be made. Every message is one line.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum EstimateError {
    /// The pixel, normal and weight slices do not have one entry per pixel.
    #[error("estimate: {rgb} pixels, {normals} normals and {weights} weights: they must be the same length")]
    LengthMismatch {
        /// Length of the pixel slice.
        rgb: usize,
        /// Length of the normal slice.
        normals: usize,
        /// Length of the weight slice.
        weights: usize,
    },
    /// Too few pixels survived the skin mask and the black/saturation limits for a fit of 9 terms.
    #[error("estimate: only {usable} usable face pixels (need at least {required}); the face is too small, too dark or saturated")]
    TooFewPixels {
        /// Pixels that were usable.
        usable: usize,
        /// The minimum ([`crate::EstimateOptions::min_pixels`]).
        required: usize,
    },
    /// An option is out of its range.
    #[error("estimate: invalid option: {0}")]
    InvalidOption(&'static str),
    /// The normal equations stayed singular even after regularization (all weights zero, say).
    #[error("estimate: the least-squares system is singular (no usable variation in the normals)")]
    Singular,
}
