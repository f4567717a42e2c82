//! The keyword arguments every relighting method shares, read as the CLI reads its flags
//! (`face=`, `region=`, `back=`, `repair=`, `albedo_bound=`, `highlights=`, `folds=`, `normals=`,
//! `shadows=`, `gamma=`, `landmarks=`), and the radiometric transfer of an array (the paper's §6 linearization: integer samples are sRGB
//! unless `gamma=` says otherwise, float32 samples are linear). Plumbing, no equation.

use std::path::PathBuf;

use pyo3::prelude::*;
use relight::{
    AnalyzeOptions, BackMode, FaceSelect, LandmarkInput, NormalsMode, RelightOptions,
    RelightRegion, RepairMode, ShadowsMode, Transfer,
};

use crate::convert::{Dtype, Kind};
use crate::to_py;

/// `gamma=`: None (sRGB for integer arrays, linear for float32), a number (a pure power law),
/// "srgb" or "linear".
pub fn transfer(gamma: Option<&Bound<'_, PyAny>>, kind: Kind) -> PyResult<Transfer> {
    let Some(g) = gamma.filter(|g| !g.is_none()) else {
        return Ok(match kind.dtype {
            Dtype::U8 | Dtype::U16 => Transfer::Srgb,
            Dtype::F32 => Transfer::Linear,
        });
    };
    if let Ok(s) = g.extract::<String>() {
        return match s.to_ascii_lowercase().as_str() {
            "srgb" => Ok(Transfer::Srgb),
            "linear" => Ok(Transfer::Linear),
            _ => Err(crate::input_error(format!(
                "gamma={s:?}: expected a number, \"srgb\" or \"linear\""
            ))),
        };
    }
    let v: f32 = g
        .extract()
        .map_err(|_| crate::input_error("gamma: expected a number, \"srgb\" or \"linear\""))?;
    Transfer::gamma(v).map_err(|e| to_py(e.into()))
}

/// The options of one call, as the CLI's `InputArgs` and `OutputArgs` hold them.
pub struct Common {
    /// How the photo is analyzed.
    pub analyze: AnalyzeOptions,
    /// How it is relit.
    pub relight: RelightOptions,
}

/// `back=`: one of `BackMode`'s names, or None for the command's default.
pub fn back(back: Option<&str>, default: BackMode) -> PyResult<BackMode> {
    match back {
        None => Ok(default),
        Some(b) => one_of("back", b, BackMode::ALL, BackMode::name),
    }
}

/// `landmarks=`: a landmark file's path.
pub fn landmarks(path: Option<PathBuf>) -> PyResult<Option<LandmarkInput>> {
    path.map(|p| LandmarkInput::read(&p).map_err(to_py))
        .transpose()
}

/// The value of keyword `what` named `value` among `all` (the library's mode enums: `ALL`,
/// `name`), or an input error listing them.
fn one_of<T: Copy, const N: usize>(
    what: &str,
    value: &str,
    all: [T; N],
    name: fn(T) -> &'static str,
) -> PyResult<T> {
    all.into_iter().find(|&v| name(v) == value).ok_or_else(|| {
        let names: Vec<&str> = all.iter().map(|&v| name(v)).collect();
        crate::input_error(format!(
            "{what}={value:?}: expected one of {}",
            names.join(", ")
        ))
    })
}

/// A keyword of two values, as the CLI's flag of the same name: `true` for `on`.
fn two_way(name: &str, value: &str, on: &str, off: &str) -> PyResult<bool> {
    if value == on {
        Ok(true)
    } else if value == off {
        Ok(false)
    } else {
        Err(crate::input_error(format!(
            "{name}={value:?}: expected {on:?} or {off:?}"
        )))
    }
}

impl Common {
    /// Reads the shared keyword arguments; `default_back` is the command's default `back=`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        face: Option<usize>,
        region: &str,
        back_name: Option<&str>,
        default_back: BackMode,
        repair: &str,
        albedo_bound: Option<f32>,
        (highlights, folds, normals, shadows): (&str, &str, &str, &str),
        landmark_file: Option<PathBuf>,
    ) -> PyResult<Common> {
        let region = one_of("region", region, RelightRegion::ALL, RelightRegion::name)?;
        let repair: RepairMode = repair.parse().map_err(|_| {
            crate::input_error(format!(
                "repair={repair:?}: expected \"auto\", \"on\" or \"off\""
            ))
        })?;
        if let Some(q) = albedo_bound {
            if !(q > 0.0 && q <= 1.0) {
                return Err(crate::input_error(format!(
                    "albedo_bound={q}: expected a quantile in (0, 1], or None for off"
                )));
            }
        }
        let highlights = two_way("highlights", highlights, "relight", "scale")?;
        let folds = two_way("folds", folds, "bound", "off")?;
        let normals = if two_way("normals", normals, "refined", "mesh")? {
            NormalsMode::Refined
        } else {
            NormalsMode::Mesh
        };
        let shadows = one_of("shadows", shadows, ShadowsMode::ALL, ShadowsMode::name)?;
        Ok(Common {
            analyze: AnalyzeOptions {
                landmarks: landmarks(landmark_file)?,
                face: match face {
                    Some(i) => FaceSelect::Index(i),
                    None => FaceSelect::All,
                },
                back: back(back_name, default_back)?,
                region,
                normals,
                shadows,
            },
            relight: RelightOptions {
                repair,
                albedo_bound,
                highlights,
                folds,
                ..RelightOptions::default()
            },
        })
    }
}
