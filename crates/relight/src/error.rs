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

/// Joins an error and its causes with ": ", leaving out what is already said: many library
/// errors print their source in their own message (`{path}: {source}`) and also return it as
/// their `source()`, and a context often names the same path as the error it wraps. A cause
/// already contained in the line is dropped, and a cause that starts with the words the line
/// ends with (`… /a.json` + `/a.json: bad`) keeps only its new part.
pub fn one_line(causes: &[String]) -> String {
    let mut line = String::new();
    for cause in causes {
        let mut c = cause.as_str();
        if line.is_empty() {
            line.push_str(c);
            continue;
        }
        if let Some(i) = c.find(": ") {
            if line.ends_with(&c[..i]) {
                c = &c[i + 2..];
            }
        }
        if c.is_empty() || line.contains(c) {
            continue;
        }
        line.push_str(": ");
        line.push_str(c);
    }
    line
}

/// `error` and its chain of sources joined by [`one_line`]: the message the CLI prints after
/// `relight: `, for callers that show one line (the Python module's exceptions).
pub fn error_line(error: &(dyn std::error::Error + 'static)) -> String {
    let mut causes = vec![error.to_string()];
    let mut next = error.source();
    while let Some(c) = next {
        causes.push(c.to_string());
        next = c.source();
    }
    one_line(&causes)
}

#[cfg(test)]
mod tests {
    use super::one_line;

    fn join(parts: &[&str]) -> String {
        one_line(&parts.iter().map(|s| s.to_string()).collect::<Vec<_>>())
    }

    #[test]
    fn a_plain_chain_is_joined() {
        assert_eq!(
            join(&["writing out.png", "permission denied"]),
            "writing out.png: permission denied"
        );
    }

    #[test]
    fn a_source_repeated_in_its_parent_is_said_once() {
        assert_eq!(
            join(&[
                "reading lighting /t/l.json",
                "/t/l.json: sh[0]: invalid length 2",
                "sh[0]: invalid length 2",
            ]),
            "reading lighting /t/l.json: sh[0]: invalid length 2"
        );
    }

    #[test]
    fn different_causes_that_share_words_are_kept() {
        assert_eq!(
            join(&["decoding a.jpg", "a.jpg is truncated", "unexpected end"]),
            "decoding a.jpg: a.jpg is truncated: unexpected end"
        );
    }
}
