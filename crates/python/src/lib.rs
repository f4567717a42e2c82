//! # relight for Python: the extension module `relight._native`
//!
//! The Python package `relight` (`python/relight`) is this module plus docstrings, stubs and the
//! exception classes. Everything here is glue over the `relight` library, the same calls the
//! CLI makes: photos come in as numpy arrays and go out in the dtype and layout they came in;
//! the work runs without the GIL, so threads sharing one `relight.Relighter` run in
//! parallel. The method (eq. 8, 13, 16 of Wen, Liu & Huang) is the library's; no equation lives
//! here.
//!
//! Errors are raised as the classes of `relight._errors` with the CLI's one-line messages.

mod convert;
mod lighting;
mod options;
mod relighter;

use std::path::PathBuf;

use pyo3::prelude::*;
use pyo3::types::PyType;

/// Raises the exception class `name` of `relight._errors` with `msg`.
fn raise(name: &str, msg: String) -> PyErr {
    Python::attach(|py| {
        match py
            .import("relight._errors")
            .and_then(|m| m.getattr(name))
            .and_then(|c| c.cast_into::<PyType>().map_err(PyErr::from))
        {
            Ok(cls) => PyErr::from_type(cls, msg),
            Err(e) => e,
        }
    })
}

/// `relight.InputError`: a bad image, file or argument.
pub(crate) fn input_error(msg: impl Into<String>) -> PyErr {
    raise("InputError", msg.into())
}

/// `relight.LightingError`: a lighting that cannot be read.
pub(crate) fn lighting_error(msg: impl Into<String>) -> PyErr {
    raise("LightingError", msg.into())
}

/// A library error as the exception a Python caller can catch by kind, with the CLI's message
/// (`relight: ` left out; the flag `--force` named as the keyword `force=True`).
pub(crate) fn to_py(e: relight::Error) -> PyErr {
    use relight::Error as E;
    use relight::FaceError as F;
    use relight::PhotoError as P;
    let msg = relight::error_line(&e).replace(
        "(use --force to overwrite)",
        "(pass force=True to overwrite)",
    );
    let name = match &e {
        E::NoFace(_) | E::NoSuchFace { .. } => "NoFaceError",
        E::Photo(P::Exists { .. } | P::WouldOverwriteInput { .. }) => "OutputError",
        E::Photo(P::Io { .. }) => "FileError",
        E::Photo(P::Encode { .. }) => "OutputError",
        E::Photo(_) | E::Landmarks { .. } | E::Invalid(_) | E::SizeMismatch { .. } => "InputError",
        E::Face(F::Model { .. }) | E::Matte(_) => "ModelError",
        E::Face(_) => "InputError",
        E::Lighting(_) => "LightingError",
        _ => "Error",
    };
    raise(name, msg)
}

/// Reads a photo file into a numpy array, upright (EXIF orientation applied), decoded as the
/// CLI decodes it: ``uint8`` for 8-bit files, ``uint16`` for 16-bit ones, ``float32`` for float
/// TIFF, OpenEXR and Radiance HDR; H×W for grey, H×W×2 grey + alpha, H×W×3 RGB, H×W×4 RGBA.
/// Sizes are checked against the limits before anything is allocated.
#[pyfunction]
fn read<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyAny>> {
    let photo = py
        .detach(|| relight_photo::load(&path, &relight::Limits::default()))
        .map_err(|e| to_py(e.into()))?;
    let kind = convert::kind_of(&photo.image);
    convert::to_array(py, photo.image, kind)
}

/// Writes an array to ``path`` atomically (a temporary file renamed into place, so no partial
/// file is ever left), in the format of its extension; never over an existing file unless
/// ``force``, never over ``like``. ``like`` names the photo the array was made from: its ICC
/// profile, EXIF (orientation reset to upright) and format (for a path without extension) are
/// written along, as ``relight`` does for its outputs. ``quality``: JPEG quality 1–100
/// (default 92, the CLI's).
#[pyfunction]
#[pyo3(signature = (path, image, *, like = None, force = false, quality = None))]
fn write(
    py: Python<'_>,
    path: PathBuf,
    image: &Bound<'_, PyAny>,
    like: Option<PathBuf>,
    force: bool,
    quality: Option<u8>,
) -> PyResult<()> {
    let input = convert::to_photo(image, "the image")?;
    if let Some(q) = quality {
        if !(1..=100).contains(&q) {
            return Err(input_error(format!("quality={q}: expected 1 to 100")));
        }
    }
    py.detach(|| -> relight::Result<()> {
        let mut opts = match &like {
            Some(p) => relight_photo::SaveOptions::like_info(&relight_photo::load_info(
                p,
                &relight::Limits::default(),
            )?),
            None => relight_photo::SaveOptions::default(),
        };
        opts.force = force;
        if let Some(q) = quality {
            opts.jpeg_quality = q;
        }
        relight_photo::save(&input.photo.image, &path, &opts)?;
        Ok(())
    })
    .map_err(to_py)
}

/// The lighting drawn as a lit sphere (the insets of the paper's Fig. 5): a white diffuse sphere
/// seen from the camera under ``lighting``, ``size`` pixels wide, as an 8-bit sRGB H×W×3 array
/// (auto exposure). With ``latlong=True`` the environment unrolled as a 2·size × size lat-long
/// picture instead (centre column behind the subject).
#[pyfunction]
#[pyo3(signature = (lighting, size = 256, *, latlong = false))]
fn sphere<'py>(
    py: Python<'py>,
    lighting: &Bound<'py, PyAny>,
    size: u32,
    latlong: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let sh = lighting::resolve(lighting)?;
    if size == 0 || size > relight::sphere::MAX_SIZE {
        return Err(input_error(format!(
            "size={size}: expected 1 to {}",
            relight::sphere::MAX_SIZE
        )));
    }
    let exposure = relight::sphere::Exposure::default();
    let img = if latlong {
        relight::sphere::latlong_image(&sh, size, exposure)
    } else {
        relight::sphere::sphere_image(&sh, size, exposure)
    }
    .map_err(to_py)?;
    let kind = convert::Kind {
        dtype: convert::Dtype::U8,
        channels: 3,
        flat: false,
    };
    convert::to_array(py, image::DynamicImage::ImageRgb8(img), kind)
}

/// The extension module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<relighter::Relighter>()?;
    m.add_class::<relighter::Face>()?;
    m.add_class::<relighter::FaceEstimate>()?;
    m.add_class::<lighting::Lighting>()?;
    m.add_function(wrap_pyfunction!(read, m)?)?;
    m.add_function(wrap_pyfunction!(write, m)?)?;
    m.add_function(wrap_pyfunction!(sphere, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
