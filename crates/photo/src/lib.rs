//! # relight-photo: every byte in and out of relight
//!
//! The one IO place of the project: decoding photos (EXIF orientation applied, limits checked
//! before allocation), the radiometric transfer (sRGB / gamma / linear, the paper's §6 "mapping
//! from the image pixels to a radiometrically linear space"), HDR environment maps, and atomic
//! encoding of outputs that keep the input's format, bit depth, EXIF and ICC profile.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod hdr;
