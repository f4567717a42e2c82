//! # relight-photo: every byte in and out of relight
//!
//! The one IO place of the project: decoding photos (EXIF orientation applied, limits checked
//! before allocation), the radiometric transfer (sRGB / gamma / linear, the paper's §6 "mapping
//! from the image pixels to a radiometrically linear space"), HDR environment maps, and atomic
//! encoding of outputs that keep the input's format, bit depth, EXIF and ICC profile.
//!
//! ## The round trip in four calls
//!
//! 1. [`load`] (a file) or [`decode`] (bytes, e.g. an upload) gives a [`Photo`]: the pixels
//!    **upright**, in the file's own sample type (8-bit, 16-bit or float; grey stays grey; alpha
//!    kept), with its [`format`](Photo::format), ICC profile and EXIF. The size the file declares
//!    is checked against [`Limits`] before anything is allocated.
//! 2. [`Photo::to_linear`] with a [`Transfer`] gives a [`LinearImage`]: `Vec<[f32; 3]>`,
//!    row-major, linear intensity, 1.0 = the photo's white. This is what the method's arithmetic
//!    (eq. 8, 13, 16) works on. [`Transfer::default_for`] is sRGB for 8-bit photos and linear for
//!    16-bit and float ones.
//! 3. [`Photo::image_from_linear`] encodes the result back into the photo's layout (same bit depth,
//!    grey, alpha re-attached), rounding and clamping.
//! 4. [`save`] writes it atomically with [`SaveOptions::like`] the photo: same format as a
//!    fallback, ICC and EXIF embedded where the format allows (the EXIF Orientation reset to 1),
//!    never over an input, never over an existing file without `force`. [`encode_to_vec`] does the
//!    same into memory.
//!
//! [`Photo::rgb8`] (borrowed when the photo is RGB8) and [`Photo::to_rgb8`] give the 8-bit display
//! values the face detector wants. [`Photo::to_linear_into`] reuses a buffer: on a 12 MP photo the
//! page faults of a fresh 144 MB buffer cost more than the conversion.
//!
//! ## Example
//!
//! ```no_run
//! use relight_photo::{load, save, Limits, SaveOptions, Transfer};
//! use std::path::Path;
//!
//! # fn main() -> Result<(), relight_photo::PhotoError> {
//! let photo = load(Path::new("portrait.jpg"), &Limits::default())?;
//! let transfer = Transfer::default_for(&photo); // sRGB: an 8-bit JPEG
//! let mut linear = photo.to_linear(transfer);
//! for px in &mut linear.data {
//!     // Linear arithmetic: a 1-stop exposure change is exactly × 2.
//!     *px = px.map(|v| v * 2.0);
//! }
//! let out = photo.image_from_linear(&linear, transfer)?;
//! save(&out, Path::new("brighter.jpg"), &SaveOptions::like(&photo))?;
//! # Ok(())
//! # }
//! ```
//!
//! ## Limits
//!
//! [`Limits::default`] accepts any camera photo (up to 40 000 px a side, 160 MP, a 1 GiB
//! decoded buffer) and refuses, with a [`PhotoError::Limits`] naming the declared size, a file that
//! declares more: a 60 000 × 60 000 PNG is refused after reading its 33-byte header.
//!
//! ## Tests of other crates
//!
//! [`testing::with_orientation`] writes EXIF-oriented copies of JPEG/PNG bytes (pixels untouched).
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod anim;
mod decode;
mod encode;
mod error;
pub mod hdr;
mod limits;
pub mod testing;
mod transfer;

pub use anim::{AnimFormat, AnimWriter};
pub use decode::{decode, load, load_info, BitDepth, Layout, Photo, PhotoInfo, BYTES_NAME};
pub use encode::{
    encode_to_vec, exif_with_upright_orientation, save, write_atomic, OutputFormat, SaveOptions,
};
pub use error::PhotoError;
pub use image::metadata::Orientation;
pub use image::{DynamicImage, ImageFormat};
pub use limits::Limits;
pub use transfer::{
    encode_linear, srgb_decode, srgb_encode, sum_runs, Encoder8, LinearImage, ToLinear, Transfer,
    PARALLEL_PIXELS,
};
