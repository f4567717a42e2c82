//! Errors of the detection and face-mesh stage (no paper equation: plumbing).
//!
//! One enum, one line per cause, so the CLI can print `relight: <context>: <cause>`.

/// What can go wrong while loading the models or finding faces.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum FaceError {
    /// An embedded model could not be parsed, optimized or run by tract.
    #[error("face model `{model}`: {message}")]
    Model {
        /// Which model: `face_detection_short_range`, `face_detection_full_range` or `face_landmark`.
        model: &'static str,
        /// tract's message (its whole chain on one line).
        message: String,
    },
    /// The image has no pixels, or is too large to process.
    #[error("image of {width}×{height} pixels cannot be processed: {reason}")]
    BadImage {
        /// Width in pixels.
        width: u32,
        /// Height in pixels.
        height: u32,
        /// Why.
        reason: &'static str,
    },
    /// A face given to refine/track is not a 468-point face inside the image.
    #[error("face to refine is unusable: {0}")]
    BadFace(String),
    /// The inference engine asked for is not available (not built in, or its library not found).
    #[error("{0}")]
    Backend(String),
    /// The mesh model says the region holds no face (presence score below 0.5).
    #[error("no face in the region of interest (presence score {0:.3})")]
    NoFaceInRoi(f32),
}

impl FaceError {
    /// Wraps a tract error with the model's name, flattening its chain onto one line.
    #[cfg(feature = "models")]
    pub(crate) fn model(model: &'static str, e: impl std::fmt::Display) -> Self {
        // tract errors are anyhow errors: `{:#}` joins their causes with ": ".
        FaceError::Model {
            model,
            message: format!("{e:#}").replace('\n', " "),
        }
    }
}
