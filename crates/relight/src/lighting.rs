//! Lighting files and HDR environments resolved to radiance-map coefficients (the `I_sphere` of
//! Wen, Liu & Huang eq. 16, albedo 1): the IO half of `relight_sh::json` and
//! `relight_sh::project`.
//!
//! A path ending in `.hdr` or `.exr` is read as a lat-long environment (`relight_photo::hdr`) and
//! projected; anything else is read as a JSON lighting file (docs/lighting.md), whose environment
//! paths are taken relative to the lighting file's own folder.

use relight_photo::hdr::{read_hdr, HdrError, HdrFormat};
use relight_sh::json::{EnvironmentRef, LightingFileError};
use relight_sh::project::{latlong_to_radiance, ProjectError};
use relight_sh::ShRgb;
use std::path::{Path, PathBuf};

/// Why a lighting could not be loaded. `Display` is one line naming the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LightingError {
    /// Reading the lighting file failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
    /// The lighting file is larger than `relight_sh::json::MAX_FILE_BYTES`.
    #[error("{}: lighting file of {bytes} bytes is larger than the limit of {} bytes", path.display(), relight_sh::json::MAX_FILE_BYTES)]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Its size.
        bytes: u64,
    },
    /// The lighting file is not valid (the message names the field).
    #[error("{}: {source}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// Which field and why.
        #[source]
        source: LightingFileError,
    },
    /// An HDR map could not be read.
    #[error(transparent)]
    Hdr(#[from] HdrError),
    /// An HDR map could not be projected.
    #[error("{}: {source}", path.display())]
    Project {
        /// The HDR file.
        path: PathBuf,
        /// Why.
        #[source]
        source: ProjectError,
    },
}

/// The coefficients of `path`: a JSON lighting file, or an `.hdr` / `.exr` environment
/// (yaw 0, intensity 1).
pub fn load_lighting(path: &Path) -> Result<ShRgb, LightingError> {
    if HdrFormat::from_path(path).is_some() {
        return environment_coefficients(path, 0.0, 1.0);
    }
    let meta = std::fs::metadata(path).map_err(|source| LightingError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    if meta.len() > relight_sh::json::MAX_FILE_BYTES as u64 {
        return Err(LightingError::TooLarge {
            path: path.to_path_buf(),
            bytes: meta.len(),
        });
    }
    let text = std::fs::read_to_string(path).map_err(|source| LightingError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let file = relight_sh::json::parse(&text).map_err(|source| LightingError::File {
        path: path.to_path_buf(),
        source,
    })?;
    let base = path.parent().unwrap_or(Path::new("."));
    file.resolve(|env: &EnvironmentRef| {
        let p = base.join(&env.path);
        environment_coefficients(&p, env.yaw_deg as f64, env.intensity)
    })
}

/// The radiance-map coefficients of a lat-long HDR environment, turned by `yaw_deg` about the
/// camera's +y axis and multiplied by `intensity`.
pub fn environment_coefficients(
    path: &Path,
    yaw_deg: f64,
    intensity: f32,
) -> Result<ShRgb, LightingError> {
    let map = read_hdr(path)?;
    latlong_to_radiance(map.width, map.height, &map.pixels, yaw_deg, intensity).map_err(|source| {
        LightingError::Project {
            path: path.to_path_buf(),
            source,
        }
    })
}
