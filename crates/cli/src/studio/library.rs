//! The [`Engine`] of the program: the relight library. The analysis is one call
//! ([`Relighter::analyze`]: faces, maps, eq. 16); the export is [`relight::relight_faces`], the code
//! `relight apply` runs (ratio image, eq. 8 / 13, with the §5.1 repair), encoded like the input;
//! HDR targets and copied light are `relight::target::applied` / `transferred`, as in
//! `relight apply` and `relight transfer`.

use std::sync::Arc;

use rayon::prelude::*;

use relight::{
    target, FaceAnalysis, Intensity, Keep, Limits, LoadedPhoto, NormalsMode, RelightJob,
    RelightOptions, RelightRegion, Relighter, ShRgb,
};

use super::engine::{
    Analysis, AnalyzeOptions, Engine, ExportOptions, Exported, FaceMapsOf, FaceResult, KeepLook,
    Pixels, StudioError,
};

/// The relight library behind the studio. One [`Relighter`] (the face models, loaded on the
/// first photo) serves every request.
#[derive(Default)]
pub struct LibraryEngine {
    relighter: Relighter,
    /// The faces' normals in every analysis (`relight studio --normals`).
    normals: NormalsMode,
}

impl LibraryEngine {
    /// An engine (models are loaded on first use) whose analyses take the faces' normals from `normals` (the preview's maps
    /// and the export alike, so the preview still equals the export).
    pub fn with_normals(normals: NormalsMode) -> LibraryEngine {
        LibraryEngine {
            normals,
            ..LibraryEngine::default()
        }
    }
}

/// What the export needs again: the decoded photo and the library's face analyses.
struct Kept {
    photo: Arc<LoadedPhoto>,
    faces: Vec<FaceAnalysis>,
}

impl Pixels for Kept {
    fn pixels(&self) -> &[[f32; 3]] {
        &self.photo.linear.data
    }
}

impl FaceMapsOf for Kept {
    fn face_maps(&self, face: usize) -> &relight::FaceMaps {
        self.faces[face].relit_maps()
    }
}

fn kept(a: &Analysis) -> Result<&Kept, StudioError> {
    a.keep
        .downcast_ref::<Kept>()
        .ok_or_else(|| StudioError::Internal("analysis from another engine".into()))
}

fn limits(o: &AnalyzeOptions) -> Limits {
    Limits {
        max_width: o.max_side,
        max_height: o.max_side,
        max_pixels: o.max_pixels,
        // The decoded buffer, 16-bit RGBA at most; the linear copy (12 bytes a pixel) is
        // bounded through max_pixels.
        max_alloc_bytes: o.max_pixels.saturating_mul(8),
    }
}

/// The library's errors as the client sees them: one line, the status that fits.
fn map_err(e: relight::Error) -> StudioError {
    use relight::Error as E;
    use relight::PhotoError as P;
    match e {
        E::NoFace(_) => StudioError::NoFace,
        E::Photo(P::Limits { message, .. }) => {
            StudioError::TooLarge(format!("the photo is too large: {message}"))
        }
        E::Photo(p @ (P::Decode { .. } | P::Unsupported { .. })) => {
            StudioError::BadInput(p.to_string())
        }
        E::Estimate(x) => StudioError::BadInput(format!("cannot estimate the light: {x}")),
        other => StudioError::Internal(other.to_string()),
    }
}

/// The skin tint (mean 1) and the mean level of a face under its own map, as
/// `relight::target` computes them for `relight apply` and `relight edit`.
fn tint_and_level(f: &FaceAnalysis) -> ([f32; 3], f32) {
    let m = f.mean_under(&f.estimate.sh);
    let mean = (m[0] + m[1] + m[2]) / 3.0;
    if mean > 1e-8 {
        ([m[0] / mean, m[1] / mean, m[2] / mean], mean)
    } else {
        ([1.0; 3], mean)
    }
}

/// Decodes and analyses an upload (the faces found while it is converted to linear light).
fn analyze_bytes(
    r: &Relighter,
    bytes: &[u8],
    o: &AnalyzeOptions,
    normals: NormalsMode,
) -> Result<(LoadedPhoto, Vec<FaceAnalysis>), StudioError> {
    let photo = relight::decode(bytes, &limits(o)).map_err(|e| map_err(e.into()))?;
    r.load_and_analyze(photo, None, &relight_options(o, normals))
        .map_err(map_err)
}

fn relight_options(o: &AnalyzeOptions, normals: NormalsMode) -> relight::AnalyzeOptions {
    relight::AnalyzeOptions {
        normals,
        back: o.back,
        region: if o.quick {
            RelightRegion::Face
        } else {
            o.region
        },
        ..relight::AnalyzeOptions::default()
    }
}

fn face(k: &Kept, n: usize) -> Result<&FaceAnalysis, StudioError> {
    k.faces
        .get(n)
        .ok_or_else(|| StudioError::NotFound(format!("the photo has no face {n}")))
}

/// The studio's analysis of the library's faces (the maps are the region's, `relit_maps`);
/// with the highlight and fold planes when `complete`.
fn analysis_of(
    photo: Arc<LoadedPhoto>,
    faces: Vec<FaceAnalysis>,
    region: RelightRegion,
    complete: bool,
) -> Analysis {
    let results = faces
        .par_iter()
        .map(|f| {
            // Nothing to re-render when they cannot be computed (the export's own check then
            // fails the same way).
            let (highlights, folds) = if complete {
                rayon::join(
                    || relight::highlight_amounts(&photo.linear, f).unwrap_or_default(),
                    || relight::fold_guide(&photo.linear, f).unwrap_or_default(),
                )
            } else {
                Default::default()
            };
            let (tint, level) = tint_and_level(f);
            FaceResult {
                bbox: f.face.bbox,
                highlights,
                folds,
                face_window: f.maps.window,
                beyond_face: f.region_maps.is_some(),
                sh: f.estimate.sh,
                pixels: f.estimate.pixels,
                residual: f.estimate.residual,
                back: f.estimate.back.name().to_string(),
                light_direction: f.estimate.light_direction,
                tint,
                level,
                max_albedo: f.max_albedo(
                    &photo.linear,
                    relight::RatioOptions::default().guard,
                    relight::MAX_ALBEDO_QUANTILE,
                ),
            }
        })
        .collect();
    let (width, height) = (photo.linear.width, photo.linear.height);
    let keep = Arc::new(Kept { photo, faces });
    Analysis {
        width,
        height,
        linear: keep.clone(),
        maps: keep.clone(),
        faces: results,
        region,
        complete,
        keep,
    }
}

impl Engine for LibraryEngine {
    fn warm_up(&self) {
        // The face models, then the matte's (the default region is the whole head).
        if self.relighter.load_models().is_ok() {
            let _ = self.relighter.load_matte();
        }
    }

    fn analyze(&self, bytes: &[u8], o: &AnalyzeOptions) -> Result<Analysis, StudioError> {
        let (photo, faces) = analyze_bytes(&self.relighter, bytes, o, self.normals)?;
        let (region, complete) = if o.quick {
            (RelightRegion::Face, false)
        } else {
            (o.region, true)
        };
        Ok(analysis_of(Arc::new(photo), faces, region, complete))
    }

    fn with_region(&self, a: &Analysis, region: RelightRegion) -> Result<Analysis, StudioError> {
        let k = kept(a)?;
        let mut faces = k.faces.clone();
        for f in &mut faces {
            f.region_maps = None;
        }
        self.relighter
            .add_region_maps(&k.photo, region, &mut faces)
            .map_err(map_err)?;
        Ok(analysis_of(k.photo.clone(), faces, region, true))
    }

    fn export(
        &self,
        a: &Analysis,
        jobs: &[(usize, ShRgb)],
        o: ExportOptions,
    ) -> Result<Exported, StudioError> {
        let k = kept(a)?;
        let jobs = jobs
            .iter()
            .map(|&(n, target)| {
                Ok(RelightJob {
                    analysis: face(k, n)?,
                    target,
                })
            })
            .collect::<Result<Vec<_>, StudioError>>()?;
        let opts = RelightOptions {
            repair: o.repair,
            // The preview's shader re-renders the highlights and bounds the face's folds as the
            // export does (`relight apply`'s defaults).
            highlights: o.highlights,
            folds: o.folds,
            ..RelightOptions::default()
        };
        let relit = relight::relight_faces(&k.photo, &jobs, &opts).map_err(map_err)?;
        let e = k
            .photo
            .encode_to_vec(&relit)
            .map_err(|e| StudioError::Internal(e.to_string()))?;
        Ok(Exported {
            bytes: e.bytes,
            mime: e.mime,
            ext: e.extension,
        })
    }

    fn hdr_target(
        &self,
        a: &Analysis,
        n: usize,
        bytes: &[u8],
        yaw_deg: f32,
        intensity: Option<f32>,
    ) -> Result<ShRgb, StudioError> {
        let k = kept(a)?;
        let light = relight::lighting::environment_coefficients_from_bytes(
            bytes,
            "the HDR upload",
            f64::from(yaw_deg),
            1.0,
        )
        .map_err(|e| StudioError::BadInput(e.to_string()))?;
        let intensity = match intensity {
            None => Intensity::Auto,
            Some(v) => Intensity::Value(v),
        };
        Ok(target::applied(face(k, n)?, &light, intensity))
    }

    fn reference_target(
        &self,
        a: &Analysis,
        n: usize,
        bytes: &[u8],
        o: &AnalyzeOptions,
        keep: KeepLook,
    ) -> Result<ShRgb, StudioError> {
        let k = kept(a)?;
        let (_, faces) = analyze_bytes(&self.relighter, bytes, o, self.normals)?;
        let first = faces.first().ok_or(StudioError::NoFace)?;
        let keep = match keep {
            KeepLook::Nothing => Keep::default(),
            KeepLook::Brightness => Keep {
                colour: false,
                brightness: true,
            },
            KeepLook::Colour => Keep {
                colour: true,
                brightness: true,
            },
        };
        Ok(target::transferred(face(k, n)?, &first.estimate.sh, keep))
    }
}
