//! Lighting files and HDR environments resolved to radiance-map coefficients (the `I_sphere` of
//! Wen, Liu & Huang eq. 16, albedo 1): the IO half of `relight_sh::json` and
//! `relight_sh::project`.
//!
//! A path ending in `.hdr` or `.exr` is read as a lat-long environment (`relight_photo::hdr`) and
//! projected; anything else is read as a JSON lighting file (docs/lighting.md), whose environment
//! paths are taken relative to the lighting file's own folder.

use relight_photo::hdr::{decode_hdr, read_hdr, HdrError};
use relight_sh::json::EnvironmentRef;
use relight_sh::project::{latlong_to_radiance, ProjectError};
use relight_sh::ShRgb;
use std::path::{Path, PathBuf};

pub use relight_photo::hdr::HdrFormat;
pub use relight_sh::json::{parse, to_json, LightingFile, LightingFileError, MAX_FILE_BYTES};
pub use relight_sh::lights::{summarize, LightSummary};
pub use relight_sh::plausible::{check_nonnegative, IrradianceCheck};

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
    /// Bytes given as an HDR environment are neither Radiance nor OpenEXR.
    #[error("{name}: not an HDR environment: expected a Radiance .hdr or an OpenEXR .exr file")]
    NotHdr {
        /// What the bytes are, for the message.
        name: String,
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

/// The radiance-map coefficients of a lat-long HDR environment held in memory (an upload: the
/// format is read from the bytes' magic number, not from a name), turned by `yaw_deg` about the
/// camera's +y axis and multiplied by `intensity`; `name` is for messages.
pub fn environment_coefficients_from_bytes(
    bytes: &[u8],
    name: &str,
    yaw_deg: f64,
    intensity: f32,
) -> Result<ShRgb, LightingError> {
    let format = if bytes.starts_with(b"#?") {
        HdrFormat::Radiance
    } else if bytes.starts_with(&[0x76, 0x2f, 0x31, 0x01]) {
        HdrFormat::OpenExr
    } else {
        return Err(LightingError::NotHdr {
            name: name.to_string(),
        });
    };
    let map = decode_hdr(bytes, format, name)?;
    latlong_to_radiance(map.width, map.height, &map.pixels, yaw_deg, intensity).map_err(|source| {
        LightingError::Project {
            path: PathBuf::from(name),
            source,
        }
    })
}

/// The canonical lighting file of `sh`: `{"version": 1, "sh": [...], "summary": {...}}`, itself a
/// lighting file (reading it back ignores `summary`). `summary` holds `direction` (toward the
/// dominant light, or null), `color` (largest channel 1), `mean`, `ambient`, `concentration` and
/// `min_radiance` (negative: not physical); see `relight light --help`.
pub fn canonical_json(sh: &ShRgb) -> String {
    let s = summarize(sh);
    let check = check_nonnegative(sh);
    let summary = serde_json::json!({
        "direction": s.direction,
        "color": s.color,
        "mean": s.mean,
        "ambient": s.ambient,
        "concentration": s.concentration,
        "min_radiance": check.min,
    });
    to_json(sh, Some(&summary))
}
