//! `relight.Relighter`: the library's `Relighter` (the face models, loaded once) and the CLI's
//! commands as methods on numpy arrays. Each method is the same chain of library calls as its
//! command: analyze (detection or landmarks, the face mesh, the estimate of eq. 16 under the §6
//! back assumption), a target map per face (rotation, eq. 8; another face's light or a lighting,
//! eq. 13; edits), the ratio image with the §5.1 repair, then the photo encoded back into its own
//! layout — so a result equals the CLI's output for the same photo bit for bit.

use std::path::PathBuf;
use std::time::Instant;

use numpy::PyArray2;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use relight::{
    target, AddLight, AnalyzeOptions, BackMode, Edit, FaceAnalysis, FaceSelect, Intensity, Keep,
    LinearImage, LoadedPhoto, RelightJob, RelightRegion, Rotation, ShRgb, Transfer,
};

use crate::convert::{self, Input};
use crate::lighting::{self, sh_array, Lighting};
use crate::options::{self, Common};
use crate::{input_error, to_py};

/// Loads the face models once and relights photos given as numpy arrays.
///
/// ``Relighter()`` is cheap: the face models load on the first photo that needs them (about
/// 0.3 s), the person matte's on the first photo relit beyond the face. Every method releases
/// the GIL while it works and a Relighter may be shared by any number of threads.
#[pyclass(frozen, module = "relight", name = "Relighter")]
pub struct Relighter {
    inner: relight::Relighter,
}

/// A face found in a photo.
#[pyclass(frozen, get_all, module = "relight", name = "Face")]
pub struct Face {
    /// Its number in the photo (0 = the largest).
    index: usize,
    /// ``(x, y, width, height)`` in pixels.
    bbox: (f32, f32, f32, f32),
    /// Detection score in [0, 1] (1.0 for landmarks given in a file).
    score: f32,
    /// The 468 face-mesh points, a 468×3 float32 array of (x, y, z) in pixels (MediaPipe's order).
    landmarks: Py<PyArray2<f32>>,
}

#[pymethods]
impl Face {
    fn __repr__(&self) -> String {
        let b = self.bbox;
        format!(
            "Face(index={}, bbox=({:.1}, {:.1}, {:.1}, {:.1}), score={:.3})",
            self.index, b.0, b.1, b.2, b.3, self.score
        )
    }
}

/// The radiance environment map estimated for one face (eq. 16), with the summary ``relight
/// estimate`` prints for it.
#[pyclass(frozen, module = "relight", name = "FaceEstimate")]
pub struct FaceEstimate {
    /// The face's number in the photo (0 = the largest).
    #[pyo3(get)]
    index: usize,
    /// How many faces the photo has.
    #[pyo3(get)]
    faces_found: usize,
    /// ``(x, y, width, height)`` in pixels.
    #[pyo3(get)]
    bbox: (f32, f32, f32, f32),
    /// Detection score.
    #[pyo3(get)]
    score: f32,
    /// The estimated map, albedo and the Lambert kernel folded in (as an array: the `sh` getter).
    sh: ShRgb,
    /// Skin pixels the fit used.
    #[pyo3(get)]
    pixels: usize,
    /// RMS residual of the fit, linear intensity.
    #[pyo3(get)]
    residual: f32,
    /// Unit vector toward the dominant light (camera frame).
    #[pyo3(get)]
    light_direction: (f32, f32, f32),
    /// The back assumption used (§6).
    #[pyo3(get)]
    back: String,
    /// Share of the skin pixels the robust fit set aside as outliers.
    #[pyo3(get)]
    outlier_share: f32,
}

#[pymethods]
impl FaceEstimate {
    /// The estimate as a :class:`Lighting` (to relight another photo with, e.g. by
    /// :meth:`Relighter.relight`).
    #[getter]
    fn lighting(&self) -> Lighting {
        Lighting { sh: self.sh }
    }

    /// The 9×3 coefficients (float32), a new array each time.
    #[getter(sh)]
    fn sh_array<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        sh_array(py, &self.sh)
    }

    /// The face's entry of ``relight estimate``'s JSON, as a dict (``sh`` as nested lists).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("index", self.index)?;
        let b = self.bbox;
        d.set_item("bbox", PyList::new(py, [b.0, b.1, b.2, b.3])?)?;
        d.set_item("score", self.score)?;
        d.set_item(
            "sh",
            self.sh.0.iter().map(|r| r.to_vec()).collect::<Vec<_>>(),
        )?;
        d.set_item("pixels", self.pixels)?;
        d.set_item("residual", self.residual)?;
        let l = self.light_direction;
        d.set_item("light_direction", PyList::new(py, [l.0, l.1, l.2])?)?;
        d.set_item("back", &self.back)?;
        d.set_item("outlier_share", self.outlier_share)?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        let l = self.light_direction;
        format!(
            "FaceEstimate(index={}, light_direction=({:.2}, {:.2}, {:.2}), residual={:.4}, back={:?})",
            self.index, l.0, l.1, l.2, self.residual, self.back
        )
    }
}

/// One photo on its way through a method: the array's copy and how to read it.
struct Call {
    input: Input,
    transfer: Transfer,
}

impl Call {
    fn new(
        image: &Bound<'_, PyAny>,
        gamma: Option<&Bound<'_, PyAny>>,
        what: &str,
    ) -> PyResult<Call> {
        let input = convert::to_photo(image, what)?;
        let transfer = options::transfer(gamma, input.kind)?;
        Ok(Call { input, transfer })
    }

    fn loaded(self) -> (LoadedPhoto, convert::Kind) {
        (
            LoadedPhoto::from_photo(self.input.photo, Some(self.transfer)),
            self.input.kind,
        )
    }
}

/// Relights the analyzed faces of `photo` to `targets` and encodes the photo back into its
/// layout, as the CLI's `relight_and_write` does (relit in place: the linear pixels are moved).
fn relight_photo(
    photo: &mut LoadedPhoto,
    faces: &[FaceAnalysis],
    targets: &[ShRgb],
    opts: &relight::RelightOptions,
) -> relight::Result<(image::DynamicImage, Vec<f32>)> {
    let jobs = RelightJob::pairs(faces, targets);
    let linear = std::mem::replace(&mut photo.linear, LinearImage::new(0, 0));
    let relit = relight::relight_faces_into(photo, linear, &jobs, opts)?;
    let shares = relit
        .faces
        .iter()
        .map(|f| f.repair.share_repaired)
        .collect();
    Ok((photo.encode(&relit)?, shares))
}

/// What `report=True` returns beside the image: the keys of a `relight batch` report line that
/// describe the work (`faces`, `coefficients`, `repair_share`) and the faces' numbers and targets.
struct Report {
    faces_found: usize,
    indices: Vec<usize>,
    coefficients: Vec<ShRgb>,
    targets: Vec<ShRgb>,
    repair_share: Vec<f32>,
}

impl Report {
    fn new(faces: &[FaceAnalysis], targets: &[ShRgb], repair_share: Vec<f32>) -> Report {
        Report {
            faces_found: faces.first().map_or(0, |f| f.faces_found),
            indices: faces.iter().map(|f| f.index).collect(),
            coefficients: faces.iter().map(|f| f.estimate.sh).collect(),
            targets: targets.to_vec(),
            repair_share,
        }
    }

    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let lists = |v: &[ShRgb]| -> Vec<Vec<Vec<f32>>> {
            v.iter()
                .map(|sh| sh.0.iter().map(|r| r.to_vec()).collect())
                .collect()
        };
        d.set_item("faces", self.indices.len())?;
        d.set_item("faces_found", self.faces_found)?;
        d.set_item("indices", &self.indices)?;
        d.set_item("coefficients", lists(&self.coefficients))?;
        d.set_item("targets", lists(&self.targets))?;
        d.set_item("repair_share", &self.repair_share)?;
        Ok(d)
    }
}

/// The image, or `(image, report)` with `report=True`.
fn answer(py: Python<'_>, img: Bound<'_, PyAny>, report: Option<Report>) -> PyResult<Py<PyAny>> {
    Ok(match report {
        None => img.unbind(),
        Some(r) => (img, r.to_dict(py)?).into_pyobject(py)?.into_any().unbind(),
    })
}

/// A light of `edit(lights=...)`: ``"x,y,z:COLOR:INTENSITY"`` as the CLI's ``--add-light``, a
/// tuple ``(direction, colour, intensity)`` or a dict with those keys (``color`` also), colour a
/// name, ``#rrggbb`` or linear ``(r, g, b)``.
fn add_light(obj: &Bound<'_, PyAny>) -> PyResult<AddLight> {
    if let Ok(s) = obj.extract::<String>() {
        return s.parse().map_err(input_error);
    }
    let (direction, colour, intensity): (Bound<'_, PyAny>, Bound<'_, PyAny>, f32) = if let Ok(d) =
        obj.cast::<PyDict>()
    {
        let get = |k: &str| d.get_item(k).ok().flatten();
        (
            get("direction").ok_or_else(|| input_error("light: no \"direction\""))?,
            get("colour")
                .or_else(|| get("color"))
                .unwrap_or_else(|| "white".into_pyobject(obj.py()).expect("str").into_any()),
            get("intensity")
                .ok_or_else(|| input_error("light: no \"intensity\""))?
                .extract()?,
        )
    } else {
        obj.extract().map_err(|_| {
                input_error(
                    "light: expected \"x,y,z:COLOR:INTENSITY\", (direction, colour, intensity) or a dict",
                )
            })?
    };
    let direction: [f32; 3] = direction
        .extract()
        .map_err(|_| input_error("light: the direction must be three numbers (x, y, z)"))?;
    let colour: [f32; 3] = match colour.extract::<String>() {
        Ok(s) => AddLight::colour(&s).map_err(input_error)?,
        Err(_) => colour.extract().map_err(|_| {
            input_error("light: the colour must be a name, #rrggbb or three linear numbers")
        })?,
    };
    AddLight::new(direction, colour, intensity).map_err(|e| input_error(format!("light: {e}")))
}

/// `rotate=` of `edit`: a yaw, or (yaw, pitch[, roll]).
fn rotation(obj: &Bound<'_, PyAny>) -> PyResult<Rotation> {
    let v: Vec<f32> = match obj.extract::<f32>() {
        Ok(y) => vec![y],
        Err(_) => obj
            .extract()
            .map_err(|_| input_error("rotate: expected a yaw or (yaw, pitch, roll) in degrees"))?,
    };
    if v.is_empty() || v.len() > 3 {
        return Err(input_error(
            "rotate: expected a yaw or (yaw, pitch, roll) in degrees",
        ));
    }
    Rotation::new(v[0], *v.get(1).unwrap_or(&0.0), *v.get(2).unwrap_or(&0.0)).map_err(to_py)
}

/// `intensity=` of `apply`: "auto" or a number ≥ 0.
fn intensity(obj: &Bound<'_, PyAny>) -> PyResult<Intensity> {
    if let Ok(s) = obj.extract::<String>() {
        return s.parse().map_err(input_error);
    }
    let v: f32 = obj
        .extract()
        .map_err(|_| input_error("intensity: expected \"auto\" or a number ≥ 0"))?;
    Intensity::value(v).map_err(input_error)
}

fn bbox(b: [f32; 4]) -> (f32, f32, f32, f32) {
    (b[0], b[1], b[2], b[3])
}

impl Relighter {
    /// Analyzes the photo of `call` with `common` and relights every face to `target(face)`.
    fn relight_with(
        &self,
        py: Python<'_>,
        call: Call,
        common: &Common,
        report: bool,
        target: impl Fn(usize, &FaceAnalysis) -> relight::Result<ShRgb> + Send + Sync,
    ) -> PyResult<Py<PyAny>> {
        let (mut photo, kind) = call.loaded();
        let (img, rep) = py
            .detach(|| -> relight::Result<_> {
                let faces = self.inner.analyze(&photo, &common.analyze)?;
                let targets: Vec<ShRgb> = faces
                    .iter()
                    .enumerate()
                    .map(|(k, f)| target(k, f))
                    .collect::<relight::Result<_>>()?;
                let (img, shares) = relight_photo(&mut photo, &faces, &targets, &common.relight)?;
                Ok((img, report.then(|| Report::new(&faces, &targets, shares))))
            })
            .map_err(to_py)?;
        answer(py, convert::to_array(py, img, kind)?, rep)
    }
}

#[pymethods]
impl Relighter {
    #[new]
    #[pyo3(signature = (*, quick = false))]
    fn new(quick: bool) -> Relighter {
        Relighter {
            inner: if quick {
                relight::Relighter::for_few_photos()
            } else {
                relight::Relighter::new()
            },
        }
    }

    /// Loads the face models now (they load on first use otherwise), e.g. in an actor's
    /// constructor so that the first photo is not slower than the others.
    fn load_models(&self, py: Python<'_>) -> PyResult<()> {
        py.detach(|| self.inner.load_models()).map_err(to_py)
    }

    /// The faces of ``image``: detected, or read from ``landmarks`` (a 468-point file written
    /// by ``relight geometry`` or a feature-point file). Largest first; empty when there is none.
    #[pyo3(signature = (image, *, landmarks = None, gamma = None))]
    fn faces(
        &self,
        py: Python<'_>,
        image: &Bound<'_, PyAny>,
        landmarks: Option<PathBuf>,
        gamma: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Vec<Face>> {
        let landmarks = options::landmarks(landmarks)?;
        let (photo, _) = Call::new(image, gamma, "the image")?.loaded();
        let faces = py
            .detach(|| self.inner.faces(&photo, landmarks.as_ref()))
            .map_err(to_py)?;
        faces
            .into_iter()
            .enumerate()
            .map(|(index, f)| {
                let rows: Vec<Vec<f32>> = f.landmarks.iter().map(|p| p.to_vec()).collect();
                let landmarks = PyArray2::from_vec2(py, &rows)
                    .map_err(|e| input_error(e.to_string()))?
                    .unbind();
                Ok(Face {
                    index,
                    bbox: bbox(f.bbox),
                    score: f.score,
                    landmarks,
                })
            })
            .collect()
    }

    /// The radiance environment map of each face (eq. 16) with ``relight estimate``'s summary.
    /// ``back`` (default ``"dark"``) is the §6 assumption about the light behind the face.
    #[pyo3(signature = (image, *, face = None, back = None, normals = "mesh", shadows = "off", gamma = None, landmarks = None))]
    #[allow(clippy::too_many_arguments)]
    fn estimate(
        &self,
        py: Python<'_>,
        image: &Bound<'_, PyAny>,
        face: Option<usize>,
        back: Option<&str>,
        normals: &str,
        shadows: &str,
        gamma: Option<&Bound<'_, PyAny>>,
        landmarks: Option<PathBuf>,
    ) -> PyResult<Vec<FaceEstimate>> {
        let common = Common::new(
            face,
            "face",
            back,
            BackMode::Dark,
            "auto",
            None,
            ("relight", "bound", normals, shadows),
            landmarks,
        )?;
        let (photo, _) = Call::new(image, gamma, "the image")?.loaded();
        let report = py
            .detach(|| -> relight::Result<_> {
                let faces = self.inner.analyze(&photo, &common.analyze)?;
                Ok(relight::report::estimate_json(&photo, &faces))
            })
            .map_err(to_py)?;
        Ok(report
            .faces
            .into_iter()
            .map(|f| FaceEstimate {
                index: f.index,
                faces_found: report.faces_found,
                bbox: bbox(f.bbox),
                score: f.score,
                sh: ShRgb(f.sh),
                pixels: f.pixels,
                residual: f.residual,
                light_direction: (
                    f.light_direction[0],
                    f.light_direction[1],
                    f.light_direction[2],
                ),
                back: f.back,
                outlier_share: f.outlier_share,
            })
            .collect())
    }

    /// Turns each face's estimated environment (eq. 8, §6) as ``relight rotate`` does: yaw about
    /// the camera's vertical axis (positive: a frontal light moves toward the image's right),
    /// pitch about its horizontal axis, roll about the viewing axis, in degrees.
    #[pyo3(signature = (image, yaw = 0.0, pitch = 0.0, roll = 0.0, *, face = None, region = "head",
        back = None, repair = "auto", albedo_bound = Some(0.99), highlights = "relight", folds = "bound", normals = "mesh", shadows = "off", gamma = None, landmarks = None, report = false))]
    #[allow(clippy::too_many_arguments)]
    fn rotate(
        &self,
        py: Python<'_>,
        image: &Bound<'_, PyAny>,
        yaw: f32,
        pitch: f32,
        roll: f32,
        face: Option<usize>,
        region: &str,
        back: Option<&str>,
        repair: &str,
        albedo_bound: Option<f32>,
        highlights: &str,
        folds: &str,
        normals: &str,
        shadows: &str,
        gamma: Option<&Bound<'_, PyAny>>,
        landmarks: Option<PathBuf>,
        report: bool,
    ) -> PyResult<Py<PyAny>> {
        let turn = Rotation::new(yaw, pitch, roll).map_err(to_py)?;
        let common = Common::new(
            face,
            region,
            back,
            BackMode::Dark,
            repair,
            albedo_bound,
            (highlights, folds, normals, shadows),
            landmarks,
        )?;
        let call = Call::new(image, gamma, "the image")?;
        self.relight_with(py, call, &common, report, |_, f| {
            Ok(target::rotated(&f.estimate, turn))
        })
    }

    /// Lights each face with ``lighting`` (a :class:`Lighting`, a lighting file or ``.hdr`` /
    /// ``.exr`` path, a dict or a 9×3 array) as ``relight apply`` does: tinted by the face's skin
    /// colour; ``intensity="auto"`` keeps the face's mean brightness, a number scales the
    /// lighting as given.
    #[pyo3(signature = (image, lighting, *, intensity = None, face = None, region = "head",
        back = None, repair = "auto", albedo_bound = Some(0.99), highlights = "relight", folds = "bound", normals = "mesh", shadows = "off", gamma = None, landmarks = None, report = false))]
    #[allow(clippy::too_many_arguments)]
    fn apply(
        &self,
        py: Python<'_>,
        image: &Bound<'_, PyAny>,
        lighting: &Bound<'_, PyAny>,
        intensity: Option<&Bound<'_, PyAny>>,
        face: Option<usize>,
        region: &str,
        back: Option<&str>,
        repair: &str,
        albedo_bound: Option<f32>,
        highlights: &str,
        folds: &str,
        normals: &str,
        shadows: &str,
        gamma: Option<&Bound<'_, PyAny>>,
        landmarks: Option<PathBuf>,
        report: bool,
    ) -> PyResult<Py<PyAny>> {
        let light = lighting::resolve(lighting)?;
        let intensity = match intensity {
            Some(i) => self::intensity(i)?,
            None => Intensity::Auto,
        };
        let common = Common::new(
            face,
            region,
            back,
            BackMode::Dark,
            repair,
            albedo_bound,
            (highlights, folds, normals, shadows),
            landmarks,
        )?;
        let call = Call::new(image, gamma, "the image")?;
        self.relight_with(py, call, &common, report, |_, f| {
            Ok(target::applied(f, &light, intensity))
        })
    }

    /// Copies the light of the face ``ref_face`` of ``reference`` (another photo as an array,
    /// decoded with the same ``gamma``) onto each face of ``image`` (eq. 13), as ``relight
    /// transfer`` does. ``reference`` may also be a :class:`FaceEstimate` (from
    /// :meth:`estimate` of the reference, to estimate it once for many photos) or a
    /// :class:`Lighting` in radiance-map units. ``keep_colour`` / ``keep_brightness`` keep the face's own mean skin
    /// colour / brightness (the paper's albedo caveat). ``back`` defaults to ``"none"``.
    #[pyo3(signature = (image, reference, *, keep_colour = false, keep_brightness = false,
        ref_face = 0, ref_landmarks = None, face = None, region = "head", back = None,
        repair = "auto", albedo_bound = Some(0.99), highlights = "relight", folds = "bound", normals = "mesh", shadows = "off", gamma = None, landmarks = None, report = false))]
    #[allow(clippy::too_many_arguments)]
    fn transfer(
        &self,
        py: Python<'_>,
        image: &Bound<'_, PyAny>,
        reference: &Bound<'_, PyAny>,
        keep_colour: bool,
        keep_brightness: bool,
        ref_face: usize,
        ref_landmarks: Option<PathBuf>,
        face: Option<usize>,
        region: &str,
        back: Option<&str>,
        repair: &str,
        albedo_bound: Option<f32>,
        highlights: &str,
        folds: &str,
        normals: &str,
        shadows: &str,
        gamma: Option<&Bound<'_, PyAny>>,
        landmarks: Option<PathBuf>,
        report: bool,
    ) -> PyResult<Py<PyAny>> {
        let common = Common::new(
            face,
            region,
            back,
            BackMode::None,
            repair,
            albedo_bound,
            (highlights, folds, normals, shadows),
            landmarks,
        )?;
        let ref_opts = AnalyzeOptions {
            landmarks: options::landmarks(ref_landmarks)?,
            face: FaceSelect::Index(ref_face),
            back: common.analyze.back,
            // The reference only gives its light: its face's estimate is all that is used.
            region: RelightRegion::Face,
            normals: common.analyze.normals,
            shadows: common.analyze.shadows,
        };
        let call = Call::new(image, gamma, "the image")?;
        let light = if let Ok(e) = reference.cast::<FaceEstimate>() {
            e.get().sh
        } else if let Ok(l) = reference.cast::<Lighting>() {
            l.get().sh
        } else {
            let (reference, _) = Call::new(reference, gamma, "the reference")?.loaded();
            py.detach(|| self.inner.analyze(&reference, &ref_opts))
                .map_err(to_py)?[0]
                .estimate
                .sh
        };
        let keep = Keep {
            colour: keep_colour,
            brightness: keep_brightness,
        };
        self.relight_with(py, call, &common, report, |_, f| {
            Ok(target::transferred(f, &light, keep))
        })
    }

    /// Edits a person can think in, as ``relight edit`` does, applied in this order: ``rotate``
    /// (a yaw, or (yaw, pitch, roll)), ``warmth`` (> 0 warmer, < 0 cooler, about 1 = strong),
    /// ``ambient`` (uniform light added, in units of the face's mean brightness), then
    /// ``lights``: each ``"x,y,z:COLOR:INTENSITY"``, ``(direction, colour, intensity)`` or a
    /// dict, from the direction the light comes from, intensity 1 adding the face's mean
    /// brightness where it faces the light.
    #[pyo3(signature = (image, *, lights = Vec::new(), ambient = None, warmth = None, rotate = None,
        face = None, region = "head", back = None, repair = "auto", albedo_bound = Some(0.99), highlights = "relight", folds = "bound", normals = "mesh", shadows = "off",
        gamma = None, landmarks = None, report = false))]
    #[allow(clippy::too_many_arguments)]
    fn edit(
        &self,
        py: Python<'_>,
        image: &Bound<'_, PyAny>,
        lights: Vec<Bound<'_, PyAny>>,
        ambient: Option<f32>,
        warmth: Option<f32>,
        rotate: Option<&Bound<'_, PyAny>>,
        face: Option<usize>,
        region: &str,
        back: Option<&str>,
        repair: &str,
        albedo_bound: Option<f32>,
        highlights: &str,
        folds: &str,
        normals: &str,
        shadows: &str,
        gamma: Option<&Bound<'_, PyAny>>,
        landmarks: Option<PathBuf>,
        report: bool,
    ) -> PyResult<Py<PyAny>> {
        for (name, v) in [("ambient", ambient), ("warmth", warmth)] {
            if v.is_some_and(|v| !v.is_finite()) {
                return Err(input_error(format!("{name} must be a finite number")));
            }
        }
        let edit = Edit {
            add_lights: lights.iter().map(add_light).collect::<PyResult<_>>()?,
            ambient,
            warmth,
            rotation: rotate.map(rotation).transpose()?,
        };
        let common = Common::new(
            face,
            region,
            back,
            BackMode::Dark,
            repair,
            albedo_bound,
            (highlights, folds, normals, shadows),
            landmarks,
        )?;
        let call = Call::new(image, gamma, "the image")?;
        self.relight_with(py, call, &common, report, |_, f| {
            Ok(target::edited(f, &edit))
        })
    }

    /// Relights each face to exactly ``sh`` (eq. 13 with E′ = ``sh``): a :class:`Lighting` or
    /// 9×3 array in radiance-map units (albedo included, as :meth:`estimate` gives them), one
    /// for every face, or a list of them, one per face relit.
    #[pyo3(signature = (image, sh, *, face = None, region = "head", back = None, repair = "auto",
        albedo_bound = Some(0.99), highlights = "relight", folds = "bound", normals = "mesh", shadows = "off", gamma = None, landmarks = None, report = false))]
    #[allow(clippy::too_many_arguments)]
    fn relight(
        &self,
        py: Python<'_>,
        image: &Bound<'_, PyAny>,
        sh: &Bound<'_, PyAny>,
        face: Option<usize>,
        region: &str,
        back: Option<&str>,
        repair: &str,
        albedo_bound: Option<f32>,
        highlights: &str,
        folds: &str,
        normals: &str,
        shadows: &str,
        gamma: Option<&Bound<'_, PyAny>>,
        landmarks: Option<PathBuf>,
        report: bool,
    ) -> PyResult<Py<PyAny>> {
        // One lighting, or a list of lightings, one per face (a list of 9 rows of numbers is
        // one 9×3 array).
        let is_one = |x: &Bound<'_, PyAny>| -> bool {
            x.is_instance_of::<Lighting>()
                || x.is_instance_of::<PyDict>()
                || x.hasattr("shape").unwrap_or(false)
                || x.extract::<PathBuf>().is_ok()
        };
        let per_face: Vec<ShRgb> = match sh.cast::<PyList>() {
            Ok(list) if list.iter().next().is_some_and(|x| is_one(&x)) => list
                .iter()
                .map(|x| lighting::resolve(&x))
                .collect::<PyResult<_>>()?,
            _ => vec![lighting::resolve(sh)?],
        };
        let common = Common::new(
            face,
            region,
            back,
            BackMode::Dark,
            repair,
            albedo_bound,
            (highlights, folds, normals, shadows),
            landmarks,
        )?;
        let call = Call::new(image, gamma, "the image")?;
        let n = per_face.len();
        self.relight_with(py, call, &common, report, |k, _| {
            if n == 1 {
                return Ok(per_face[0]);
            }
            per_face.get(k).copied().ok_or_else(|| {
                relight::Error::Invalid(format!(
                    "{n} lightings given for more faces: give one per face relit, or one for all"
                ))
            })
        })
    }

    /// ``n`` relit variants of ``image`` for training data, each under a lighting drawn from
    /// ``relight batch --augment``'s distribution (see the module docs), reproducible from
    /// ``seed``, ``name`` (pass a photo's relative path, as ``relight batch`` keys it, to get
    /// the batch's variants) and the variant number. ``environments``: ``.hdr``/``.exr`` or
    /// lighting files that half of the variants use.
    #[pyo3(signature = (image, n, seed = 0, *, name = "image", environments = Vec::new(),
        face = None, region = "head", back = None, repair = "auto", albedo_bound = Some(0.99), highlights = "relight", folds = "bound", normals = "mesh", shadows = "off",
        gamma = None, landmarks = None, report = false))]
    #[allow(clippy::too_many_arguments)]
    fn augment(
        &self,
        py: Python<'_>,
        image: &Bound<'_, PyAny>,
        n: usize,
        seed: u64,
        name: &str,
        environments: Vec<PathBuf>,
        face: Option<usize>,
        region: &str,
        back: Option<&str>,
        repair: &str,
        albedo_bound: Option<f32>,
        highlights: &str,
        folds: &str,
        normals: &str,
        shadows: &str,
        gamma: Option<&Bound<'_, PyAny>>,
        landmarks: Option<PathBuf>,
        report: bool,
    ) -> PyResult<Py<PyAny>> {
        if n == 0 || n > 10_000 {
            return Err(input_error(format!("n={n}: expected 1 to 10000 variants")));
        }
        let common = Common::new(
            face,
            region,
            back,
            BackMode::Dark,
            repair,
            albedo_bound,
            (highlights, folds, normals, shadows),
            landmarks,
        )?;
        let augment = relight::augment::Augment { seed, environments };
        let (photo, kind) = Call::new(image, gamma, "the image")?.loaded();
        let (images, rep) = py
            .detach(|| -> relight::Result<_> {
                let faces = self.inner.analyze(&photo, &common.analyze)?;
                // The report's repair share of a face is the largest over the variants, as
                // `relight batch --augment` reports it; its targets are the first variant's.
                let mut shares = vec![0.0f32; faces.len()];
                let mut first_targets = Vec::new();
                let images = (0..n)
                    .map(|k| {
                        let targets: Vec<ShRgb> = faces
                            .iter()
                            .map(|f| augment.target(f, name.as_bytes(), k))
                            .collect::<relight::Result<_>>()?;
                        let jobs = RelightJob::pairs(&faces, &targets);
                        let relit = relight::relight_faces(&photo, &jobs, &common.relight)?;
                        for (s, f) in shares.iter_mut().zip(&relit.faces) {
                            *s = s.max(f.repair.share_repaired);
                        }
                        if k == 0 {
                            first_targets = targets.clone();
                        }
                        photo.encode(&relit)
                    })
                    .collect::<relight::Result<Vec<_>>>()?;
                Ok((
                    images,
                    report.then(|| Report::new(&faces, &first_targets, shares)),
                ))
            })
            .map_err(to_py)?;
        let list = PyList::empty(py);
        for img in images {
            list.append(convert::to_array(py, img, kind)?)?;
        }
        answer(py, list.into_any(), rep)
    }

    /// For the overhead benchmark (crates/python/bench/overhead.py): ``rotate(image, yaw)``'s
    /// work run ``repeats`` times in Rust alone, from the photo already in memory to the relit
    /// photo encoded in its layout (what a Rust program calling the library does), returning the
    /// seconds of each run.
    #[pyo3(signature = (image, yaw, repeats))]
    fn _bench_library(
        &self,
        py: Python<'_>,
        image: &Bound<'_, PyAny>,
        yaw: f32,
        repeats: usize,
    ) -> PyResult<Vec<f64>> {
        let call = Call::new(image, None, "the image")?;
        let (photo, transfer) = (call.input.photo, call.transfer);
        let turn = Rotation::new(yaw, 0.0, 0.0).map_err(to_py)?;
        let common = Common::new(
            None,
            "head",
            None,
            BackMode::Dark,
            "auto",
            Some(0.99),
            ("relight", "bound", "mesh", "off"),
            None,
        )?;
        py.detach(|| -> relight::Result<Vec<f64>> {
            (0..repeats)
                .map(|_| {
                    // A Rust caller owns its photo: the copy is not part of the work timed.
                    let own = photo.clone();
                    let start = Instant::now();
                    let mut photo = LoadedPhoto::from_photo(own, Some(transfer));
                    let faces = self.inner.analyze(&photo, &common.analyze)?;
                    let targets: Vec<ShRgb> = faces
                        .iter()
                        .map(|f| target::rotated(&f.estimate, turn))
                        .collect();
                    let (img, _) = relight_photo(&mut photo, &faces, &targets, &common.relight)?;
                    drop(img);
                    Ok(start.elapsed().as_secs_f64())
                })
                .collect()
        })
        .map_err(to_py)
    }
}
