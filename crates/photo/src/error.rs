//! The one error type of photo IO. Not an equation of the paper: every variant names the file (or
//! "input bytes" for uploads) so that the CLI can print it as one line, and the studio can answer an
//! upload with it.

use std::path::PathBuf;

/// Why a photo could not be read, converted or written.
///
/// Each `Display` is one line that names the file. `name` fields hold a path as the user typed it,
/// or `"input bytes"` when the photo came from memory ([`crate::decode`]).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PhotoError {
    /// Reading or writing a file failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file (or directory) involved.
        path: PathBuf,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
    /// The bytes are not a valid image of their format (truncated, corrupt, garbage).
    #[error("{name}: cannot decode image: {message}")]
    Decode {
        /// The file name or "input bytes".
        name: String,
        /// The decoder's reason.
        message: String,
    },
    /// The image could not be encoded.
    #[error("{name}: cannot encode image: {message}")]
    Encode {
        /// The output file name, or "-" for stdout, or "output bytes".
        name: String,
        /// The encoder's reason.
        message: String,
    },
    /// The image is larger than the [`crate::Limits`] allow; refused before its pixels were allocated.
    #[error("{name}: image too large: {message}")]
    Limits {
        /// The file name or "input bytes".
        name: String,
        /// Which limit and the declared size.
        message: String,
    },
    /// A format, colour type or feature this crate does not handle.
    #[error("{name}: unsupported: {message}")]
    Unsupported {
        /// The file name or "input bytes".
        name: String,
        /// What is not supported.
        message: String,
    },
    /// The output file exists and `force` was not given.
    #[error("{}: file exists (use --force to overwrite)", path.display())]
    Exists {
        /// The output path.
        path: PathBuf,
    },
    /// The output path is one of the inputs; refused even with `force`.
    #[error("{}: refusing to overwrite an input file", path.display())]
    WouldOverwriteInput {
        /// The output path.
        path: PathBuf,
    },
    /// A linear image does not have the size of the photo it is to be encoded like.
    #[error("{name}: image is {got_width}×{got_height}, expected {width}×{height}")]
    SizeMismatch {
        /// What was being converted.
        name: String,
        /// The expected width.
        width: u32,
        /// The expected height.
        height: u32,
        /// The width found.
        got_width: u32,
        /// The height found.
        got_height: u32,
    },
    /// An invalid parameter (a gamma that is not positive and finite, a JPEG quality of 0).
    #[error("invalid parameter: {0}")]
    Parameter(String),
}

impl PhotoError {
    /// Maps an `image` error to ours, keeping its kind.
    pub(crate) fn from_image(name: &str, err: image::ImageError) -> Self {
        use image::ImageError as E;
        let name = name.to_string();
        match err {
            E::Decoding(e) => PhotoError::Decode {
                name,
                message: e.to_string(),
            },
            E::Encoding(e) => PhotoError::Encode {
                name,
                message: e.to_string(),
            },
            E::Limits(e) => PhotoError::Limits {
                name,
                message: e.to_string(),
            },
            E::Unsupported(e) => PhotoError::Unsupported {
                name,
                message: e.to_string(),
            },
            // A parameter error from a decoder means the file asked for something impossible.
            E::Parameter(e) => PhotoError::Decode {
                name,
                message: e.to_string(),
            },
            // IO errors while decoding from memory are truncation: the data ended early.
            E::IoError(e) => PhotoError::Decode {
                name,
                message: e.to_string(),
            },
        }
    }
}
