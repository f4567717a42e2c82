//! The one error type of the library API (no paper equation: plumbing). Each stage's typed error
//! is kept as the source, so `relight: <context>: <cause>` prints on one line at the CLI.

use std::path::PathBuf;

/// Everything that can go wrong between a photo on disk and a relit photo on disk.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// Reading, decoding, converting or writing a photo.
    #[error(transparent)]
    Photo(#[from] relight_photo::PhotoError),
    /// Loading the face models or running them.
    #[error(transparent)]
    Face(#[from] relight_face::FaceError),
    /// The person matte of the whole-head region could not be made.
    #[error(transparent)]
    Matte(#[from] relight_head::matte::MatteError),
    /// Estimating a radiance environment map.
    #[error(transparent)]
    Estimate(#[from] relight_envmap::EstimateError),
    /// A lighting file or HDR environment could not be loaded.
    #[error(transparent)]
    Lighting(#[from] crate::lighting::LightingError),
    /// A lit sphere could not be drawn.
    #[error(transparent)]
    Sphere(#[from] relight_sh::sphere::PictureError),
    /// No face was found in the photo (or the requested one does not exist).
    #[error("no face found in {0}")]
    NoFace(String),
    /// `--face N` asked for a face the photo does not have.
    #[error("face {index} requested but {name} has {count} face(s) (faces are numbered from 0)")]
    NoSuchFace {
        /// The photo.
        name: String,
        /// The index asked for.
        index: usize,
        /// How many faces were found.
        count: usize,
    },
    /// A landmark file could not be read or does not fit the photo.
    #[error("landmarks {}: {message}", path.display())]
    Landmarks {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// Two photos that must have the same size do not.
    #[error("{what}: {a_width}×{a_height} and {b_width}×{b_height} differ in size")]
    SizeMismatch {
        /// What was compared.
        what: String,
        /// First width.
        a_width: u32,
        /// First height.
        a_height: u32,
        /// Second width.
        b_width: u32,
        /// Second height.
        b_height: u32,
    },
    /// The ratio image (eq. 8, 13) could not be made or applied.
    #[error("relight: {0}")]
    Ratio(#[from] relight_ratio::RatioError),
    /// The §5.1 repair failed.
    #[error("relight: {0}")]
    Repair(#[from] relight_repair::RepairError),
    /// An option is out of its range.
    #[error("invalid option: {0}")]
    Invalid(String),
}

/// `Result` with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
