//! `relight.Lighting`: a radiance environment map of 9 spherical-harmonic coefficients per colour
//! channel (the paper's eq. 16, in the project's one convention: Ramamoorthi & Hanrahan's real
//! SH l ≤ 2, camera frame x right, y up, z toward the viewer, linear intensity with 1.0 = the
//! photo's white), from a lighting file, an `.hdr`/`.exr` environment, a dict in the lighting
//! file's format, or a 9×3 array.

use std::path::PathBuf;

use numpy::{PyArray2, PyArrayMethods as _, PyUntypedArrayMethods as _};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use relight::{target, Rotation, ShRgb, SH_COUNT};

use crate::to_py;

/// A lighting: the 9×3 coefficients of a radiance environment map.
///
/// ``Lighting(source, *, yaw=0.0, intensity=1.0)`` reads ``source``: a path to a lighting
/// file (JSON, docs/lighting.md) or to an ``.hdr`` / ``.exr`` lat-long environment (turned by
/// ``yaw`` degrees about the vertical axis and scaled by ``intensity``), a ``dict`` in the
/// lighting file's format (environment paths relative to the current folder), a 9×3 array
/// of coefficients, or another ``Lighting``.
#[pyclass(frozen, module = "relight", name = "Lighting")]
#[derive(Clone)]
pub struct Lighting {
    pub(crate) sh: ShRgb,
}

/// The coefficients of a 9×3 array-like (rows (0,0), (1,−1), …, (2,2); columns R, G, B).
pub fn sh_from_array(obj: &Bound<'_, PyAny>) -> PyResult<ShRgb> {
    let np = obj.py().import("numpy")?;
    let arr = np
        .call_method1("asarray", (obj, "float32"))
        .map_err(|_| crate::input_error("coefficients: expected a 9×3 array of numbers"))?;
    let arr = arr
        .cast::<PyArray2<f32>>()
        .map_err(|_| crate::input_error("coefficients: expected a 9×3 array of numbers"))?;
    if arr.shape() != [SH_COUNT, 3] {
        return Err(crate::input_error(format!(
            "coefficients: expected shape (9, 3), got {:?}",
            arr.shape()
        )));
    }
    let ro = arr.try_readonly()?;
    let view = ro.as_array();
    let mut sh = [[0.0f32; 3]; SH_COUNT];
    for (i, row) in sh.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            *v = view[[i, c]];
            if !v.is_finite() {
                return Err(crate::input_error(
                    "coefficients: NaN or infinite values are not a lighting",
                ));
            }
        }
    }
    Ok(ShRgb(sh))
}

fn lighting_error(e: relight::lighting::LightingError) -> PyErr {
    to_py(relight::Error::Lighting(e))
}

/// Any lighting a method accepts: a `Lighting`, a path, a dict or a 9×3 array.
pub fn resolve(obj: &Bound<'_, PyAny>) -> PyResult<ShRgb> {
    if let Ok(l) = obj.cast::<Lighting>() {
        return Ok(l.get().sh);
    }
    Lighting::read(obj, 0.0, 1.0).map(|l| l.sh)
}

impl Lighting {
    fn read(source: &Bound<'_, PyAny>, yaw: f64, intensity: f32) -> PyResult<Lighting> {
        let py = source.py();
        if let Ok(l) = source.cast::<Lighting>() {
            return Ok(l.get().clone());
        }
        if source.is_instance_of::<PyDict>() {
            let text: String = py
                .import("json")?
                .call_method1("dumps", (source,))
                .map_err(|e| crate::lighting_error(format!("lighting dict: {e}")))?
                .extract()?;
            let file = relight::lighting::parse(&text)
                .map_err(|e| crate::lighting_error(format!("lighting dict: {e}")))?;
            let sh = py
                .detach(|| {
                    file.resolve(|env| {
                        relight::lighting::environment_coefficients(
                            std::path::Path::new(&env.path),
                            env.yaw_deg as f64,
                            env.intensity,
                        )
                    })
                })
                .map_err(lighting_error)?;
            return Ok(Lighting { sh });
        }
        if let Ok(path) = source.extract::<PathBuf>() {
            let is_hdr = relight::lighting::HdrFormat::from_path(&path).is_some();
            let sh = py
                .detach(|| {
                    if is_hdr {
                        relight::lighting::environment_coefficients(&path, yaw, intensity)
                    } else {
                        relight::lighting::load_lighting(&path)
                    }
                })
                .map_err(lighting_error)?;
            if !is_hdr && (yaw != 0.0 || intensity != 1.0) {
                return Ok(Lighting {
                    sh: target::turned(&sh, Rotation::new(yaw as f32, 0.0, 0.0).map_err(to_py)?)
                        .scale(intensity),
                });
            }
            return Ok(Lighting { sh });
        }
        if source.is_instance_of::<PyList>() || source.hasattr("shape")? {
            return Ok(Lighting {
                sh: sh_from_array(source)?,
            });
        }
        Err(crate::input_error(format!(
            "a lighting is a Lighting, a path to a lighting file or .hdr/.exr, a dict or a 9×3 array, not {}",
            source.get_type().name()?
        )))
    }
}

#[pymethods]
impl Lighting {
    #[new]
    #[pyo3(signature = (source, *, yaw = 0.0, intensity = 1.0))]
    fn new(source: &Bound<'_, PyAny>, yaw: f64, intensity: f32) -> PyResult<Lighting> {
        if !yaw.is_finite() || !intensity.is_finite() || intensity < 0.0 {
            return Err(crate::input_error(
                "yaw must be a finite number of degrees and intensity a finite number ≥ 0",
            ));
        }
        Lighting::read(source, yaw, intensity)
    }

    /// The 9×3 coefficients (rows in the order (0,0), (1,−1), (1,0), (1,1), (2,−2), (2,−1),
    /// (2,0), (2,1), (2,2); columns R, G, B), float32, a new array each time.
    #[getter]
    fn sh<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        sh_array(py, &self.sh)
    }

    /// What a person reads off the lighting: ``direction`` (toward the dominant light, or
    /// None), ``color`` (largest channel 1), ``mean``, ``ambient``, ``concentration`` and
    /// ``min_radiance`` (negative: not physical), as ``relight light`` prints them.
    #[getter]
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let text = relight::lighting::canonical_json(&self.sh);
        let full = py.import("json")?.call_method1("loads", (text,))?;
        full.get_item("summary")
    }

    /// The canonical lighting file of this lighting (JSON text; ``relight light --json``).
    fn to_json(&self) -> String {
        relight::lighting::canonical_json(&self.sh)
    }

    /// Writes the lighting file to ``path`` atomically; an existing file only with ``force``.
    #[pyo3(signature = (path, *, force = false))]
    fn save(&self, py: Python<'_>, path: PathBuf, force: bool) -> PyResult<()> {
        let text = relight::lighting::canonical_json(&self.sh);
        py.detach(|| relight::save_text(&text, &path, &[], force))
            .map_err(to_py)
    }

    /// This lighting turned (the rotation of eq. 8): yaw about the camera's vertical axis, pitch
    /// about its horizontal axis, roll about the viewing axis, in degrees.
    #[pyo3(signature = (yaw = 0.0, pitch = 0.0, roll = 0.0))]
    fn rotated(&self, yaw: f32, pitch: f32, roll: f32) -> PyResult<Lighting> {
        let r = Rotation::new(yaw, pitch, roll).map_err(to_py)?;
        Ok(Lighting {
            sh: target::turned(&self.sh, r),
        })
    }

    /// This lighting times ``factor`` (all channels), or times ``(r, g, b)``.
    fn scaled(&self, factor: &Bound<'_, PyAny>) -> PyResult<Lighting> {
        if let Ok(f) = factor.extract::<f32>() {
            return Ok(Lighting {
                sh: self.sh.scale(f),
            });
        }
        let rgb: [f32; 3] = factor
            .extract()
            .map_err(|_| crate::input_error("scaled: expected a number or (r, g, b)"))?;
        Ok(Lighting {
            sh: self.sh.scale_rgb(rgb),
        })
    }

    /// Pickles as its coefficients (to send a lighting to other processes, e.g. Ray actors).
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Reduced<'py>> {
        let rows = slf.get().sh.0.iter().map(|r| r.to_vec()).collect();
        Ok((slf.get_type().into_any(), (rows,)))
    }

    fn __repr__(&self) -> String {
        let s = relight::lighting::summarize(&self.sh);
        let d = match s.direction {
            Some(d) => format!("[{:.2}, {:.2}, {:.2}]", d[0], d[1], d[2]),
            None => "None".to_string(),
        };
        let m = s.mean;
        format!(
            "Lighting(mean=[{:.4}, {:.4}, {:.4}], direction={d})",
            m[0], m[1], m[2]
        )
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<Lighting>()
            .map(|o| o.get().sh == self.sh)
            .unwrap_or(false)
    }
}

/// What `Lighting.__reduce__` returns: the class and its coefficients as nested lists.
type Reduced<'py> = (Bound<'py, PyAny>, (Vec<Vec<f32>>,));

/// Coefficients as a new 9×3 float32 array.
pub fn sh_array<'py>(py: Python<'py>, sh: &ShRgb) -> Bound<'py, PyArray2<f32>> {
    let rows: Vec<Vec<f32>> = sh.0.iter().map(|r| r.to_vec()).collect();
    PyArray2::from_vec2(py, &rows).expect("9 rows of 3")
}
