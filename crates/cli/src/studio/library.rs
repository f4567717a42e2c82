//! The [`Engine`] of the program: the relight library. The analysis is one call
//! ([`Relighter::analyze`]: faces, maps, eq. 16); the export is [`relight::relight_faces`], the code
//! `relight apply` runs (ratio image, eq. 8 / 13, with the §5.1 repair), encoded like the input;
//! HDR targets and copied light are `relight::target::applied` / `transferred`, as in
//! `relight apply` and `relight transfer`.

use std::sync::{Arc, OnceLock};

use rayon::prelude::*;

use relight::{
    target, BackMode, FaceAnalysis, Intensity, Keep, Limits, LoadedPhoto, NormalsMode,
    PartialPhoto, RelightJob, RelightOptions, RelightRegion, Relighter, ShRgb,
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
    photo: KeptPhoto,
    faces: Vec<FaceAnalysis>,
}

/// The photo of a kept analysis.
enum KeptPhoto {
    /// Converted whole to linear light (a complete analysis).
    Whole(Arc<LoadedPhoto>),
    /// A quick analysis's: converted over the faces' windows only ([`Relighter::first_look`]);
    /// converted whole when first needed (the region's maps, an export), once.
    Partial(Box<PartialPhoto>, OnceLock<Arc<LoadedPhoto>>),
}

impl Kept {
    /// The photo converted whole (for a quick analysis: converted now, once). Called from the
    /// server's blocking threads, never from inside a rayon task (the conversion runs on the
    /// pool while the `OnceLock` is held: a task stolen meanwhile that asked again would wait
    /// on itself).
    fn photo(&self) -> &Arc<LoadedPhoto> {
        match &self.photo {
            KeptPhoto::Whole(p) => p,
            KeptPhoto::Partial(p, whole) => whole.get_or_init(|| Arc::new(p.to_loaded())),
        }
    }

    /// A quick analysis's photo while it is not converted whole.
    fn partial(&self) -> Option<&PartialPhoto> {
        match &self.photo {
            KeptPhoto::Partial(p, whole) if whole.get().is_none() => Some(p),
            _ => None,
        }
    }

    /// The linear pixels the faces' own windows need: the whole photo's, or a quick
    /// analysis's over those windows.
    fn face_linear(&self) -> &relight::LinearImage {
        match &self.photo {
            KeptPhoto::Whole(p) => &p.linear,
            KeptPhoto::Partial(p, _) => p.linear_within(),
        }
    }
}

impl Pixels for Kept {
    fn span<'a>(
        &'a self,
        start: usize,
        len: usize,
        scratch: &'a mut Vec<[f32; 3]>,
    ) -> &'a [[f32; 3]] {
        match self.partial() {
            Some(p) => {
                scratch.resize(len, [0.0; 3]);
                p.linear_span(start, scratch);
                scratch
            }
            None => &self.photo().linear.data[start..start + len],
        }
    }

    fn add_runs(
        &self,
        start: usize,
        len: usize,
        k: usize,
        sums: &mut [[f32; 3]],
        scratch: &mut Vec<[f32; 3]>,
    ) {
        match self.partial() {
            Some(p) => p.add_linear_runs((start, len, k), sums, scratch),
            None => relight::sum_runs(self.span(start, len, scratch), k, sums),
        }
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
    r.load_and_analyze(decoded(bytes, o)?, None, &relight_options(o, normals))
        .map_err(map_err)
}

/// Decodes an upload and takes a first look at it: the faces and their estimates, the photo
/// converted to linear light over the faces' windows only ([`Relighter::first_look`]).
fn first_look_at(
    r: &Relighter,
    bytes: &[u8],
    o: &AnalyzeOptions,
    normals: NormalsMode,
) -> Result<(PartialPhoto, Vec<FaceAnalysis>), StudioError> {
    r.first_look(decoded(bytes, o)?, None, &relight_options(o, normals))
        .map_err(map_err)
}

/// An upload decoded within the analysis's limits.
fn decoded(bytes: &[u8], o: &AnalyzeOptions) -> Result<relight::Photo, StudioError> {
    relight::decode(bytes, &limits(o)).map_err(|e| map_err(e.into()))
}

fn relight_options(o: &AnalyzeOptions, normals: NormalsMode) -> relight::AnalyzeOptions {
    relight::AnalyzeOptions {
        normals,
        back: o.back,
        shadows: o.shadows,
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
    keep: Kept,
    region: RelightRegion,
    shadows: relight::ShadowsMode,
    complete: bool,
) -> Analysis {
    let linear = keep.face_linear();
    let results = keep
        .faces
        .par_iter()
        .map(|f| {
            // Nothing to re-render when they cannot be computed (the export's own check then
            // fails the same way).
            let ((highlights, folds), local) = if complete {
                rayon::join(
                    || {
                        rayon::join(
                            || relight::highlight_amounts(linear, f).unwrap_or_default(),
                            || relight::fold_guide(linear, f).unwrap_or_default(),
                        )
                    },
                    || relight::albedo_reference(linear, f).unwrap_or_default(),
                )
            } else {
                Default::default()
            };
            let (((tint, level), max_albedo), planes) = rayon::join(
                || {
                    rayon::join(
                        || tint_and_level(f),
                        || {
                            let guard = relight::RatioOptions::default().guard;
                            f.max_albedo(linear, guard, relight::MAX_ALBEDO_QUANTILE)
                        },
                    )
                },
                || relight::shadow_planes(f),
            );
            FaceResult {
                bbox: f.face.bbox,
                highlights,
                folds,
                local,
                face_window: f.maps.window,
                beyond_face: f.region_maps.is_some(),
                sh: f.estimate.sh,
                pixels: f.estimate.pixels,
                residual: f.estimate.residual,
                back: f.estimate.back.name().to_string(),
                light_direction: f.estimate.light_direction,
                tint,
                level,
                max_albedo,
                shadows: planes,
            }
        })
        .collect();
    let (width, height) = (linear.width, linear.height);
    let keep = Arc::new(keep);
    Analysis {
        width,
        height,
        linear: keep.clone(),
        maps: keep.clone(),
        faces: results,
        region,
        shadows,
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
        if o.quick {
            let (partial, faces) = first_look_at(&self.relighter, bytes, o, self.normals)?;
            let keep = Kept {
                photo: KeptPhoto::Partial(Box::new(partial), OnceLock::new()),
                faces,
            };
            return Ok(analysis_of(keep, RelightRegion::Face, o.shadows, false));
        }
        let (photo, faces) = analyze_bytes(&self.relighter, bytes, o, self.normals)?;
        Ok(analysis_of(
            Kept {
                photo: KeptPhoto::Whole(Arc::new(photo)),
                faces,
            },
            o.region,
            o.shadows,
            true,
        ))
    }

    fn with_region(&self, a: &Analysis, region: RelightRegion) -> Result<Analysis, StudioError> {
        let k = kept(a)?;
        let mut faces = k.faces.clone();
        for f in &mut faces {
            f.region_maps = None;
        }
        let photo = k.photo().clone();
        self.relighter
            .add_region_maps(&photo, region, &mut faces)
            .map_err(map_err)?;
        let keep = Kept {
            photo: KeptPhoto::Whole(photo),
            faces,
        };
        Ok(analysis_of(keep, region, a.shadows, true))
    }

    fn reestimate(
        &self,
        a: &Analysis,
        back: BackMode,
        shadows: relight::ShadowsMode,
    ) -> Result<Analysis, StudioError> {
        let k = kept(a)?;
        let photo = k.photo().clone();
        let opts = relight::AnalyzeOptions {
            normals: self.normals,
            back,
            shadows,
            region: a.region,
            ..relight::AnalyzeOptions::default()
        };
        let faces = self.relighter.analyze(&photo, &opts).map_err(map_err)?;
        let keep = Kept {
            photo: KeptPhoto::Whole(photo),
            faces,
        };
        Ok(analysis_of(keep, a.region, shadows, true))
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
        let photo = k.photo();
        let relit = relight::relight_faces(photo, &jobs, &opts).map_err(map_err)?;
        let e = photo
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
        // Only the reference's estimate is needed: a first look (the same estimate).
        let (_, faces) = first_look_at(&self.relighter, bytes, o, self.normals)?;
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

#[cfg(test)]
mod tests {
    use super::super::preview;
    use super::*;

    fn options(quick: bool, region: RelightRegion) -> AnalyzeOptions {
        AnalyzeOptions {
            max_pixels: 50_000_000,
            max_side: 20_000,
            back: relight::BackMode::Dark,
            region,
            shadows: relight::ShadowsMode::Off,
            quick,
        }
    }

    /// A quick analysis (the photo converted over the faces' windows only) shows the same
    /// preview, estimates and bounds as a complete one of the face; completed, it has the whole
    /// head's maps of a complete analysis of the head; its export is the complete one's. On the
    /// committed astronaut.png, as grey and as 16-bit PNGs too, and, where ../shared is,
    /// obama2.jpg (a JPEG, EXIF-oriented).
    #[test]
    fn a_quick_analysis_shows_and_exports_what_a_complete_one_does() {
        let astronaut = relight_testdata::repo("data/astronaut.png");
        let mut photos = vec![(
            astronaut.display().to_string(),
            std::fs::read(&astronaut).unwrap(),
        )];
        if let Some(p) = relight_testdata::shared("data/faces/obama2.jpg") {
            photos.push((p.display().to_string(), std::fs::read(&p).unwrap()));
        }
        // The other layouts the span converter handles: grey, and 16 bits a sample.
        let img = image::open(&astronaut).unwrap();
        for (label, other) in [
            ("grey", image::DynamicImage::ImageLuma8(img.to_luma8())),
            ("16-bit", image::DynamicImage::ImageRgb16(img.to_rgb16())),
        ] {
            let mut bytes = Vec::new();
            other
                .write_to(
                    &mut std::io::Cursor::new(&mut bytes),
                    image::ImageFormat::Png,
                )
                .unwrap();
            photos.push((format!("astronaut, {label}"), bytes));
        }
        let engine = LibraryEngine::default();
        for (name, bytes) in photos {
            let quick = engine
                .analyze(&bytes, &options(true, RelightRegion::Head))
                .unwrap();
            let face = engine
                .analyze(&bytes, &options(false, RelightRegion::Face))
                .unwrap();
            assert!(!quick.complete && face.complete);
            assert_eq!(quick.faces.len(), face.faces.len(), "{name}");
            assert_eq!(quick.region, RelightRegion::Face);
            for (a, b) in quick.faces.iter().zip(&face.faces) {
                assert_eq!(a.sh, b.sh, "{name}");
                assert_eq!(a.max_albedo, b.max_albedo, "{name}");
                assert_eq!((a.tint, a.level), (b.tint, b.level), "{name}");
            }
            for side in [256, 980] {
                let (p, q) = (preview::build(&quick, side), preview::build(&face, side));
                assert!(p.rgba == q.rgba, "{name}: previews at {side} differ");
            }
            // A view at 100 % over the face and beyond it.
            let rect = [20, 30, 400, 300];
            let (p, q) = (
                preview::build_rect(&quick, 1, rect),
                preview::build_rect(&face, 1, rect),
            );
            assert!(
                p.rgba == q.rgba && !p.rgba.is_empty(),
                "{name}: views differ"
            );
            let head = engine
                .analyze(&bytes, &options(false, RelightRegion::Head))
                .unwrap();
            let completed = engine.with_region(&quick, RelightRegion::Head).unwrap();
            assert!(completed.complete && completed.region == RelightRegion::Head);
            for i in 0..head.faces.len() {
                let (a, b) = (completed.maps.face_maps(i), head.maps.face_maps(i));
                assert!(
                    a.window == b.window && a.normals == b.normals && a.mask == b.mask,
                    "{name}: head maps differ"
                );
                assert_eq!(completed.faces[i].highlights, head.faces[i].highlights);
            }
            // An export straight from the quick analysis converts the photo then.
            // A light from the image's right (the (1,1) coefficient raised).
            let mut target = face.faces[0].sh;
            for c in 0..3 {
                target.0[3][c] += 0.5 * target.0[0][c];
            }
            let jobs = [(0, target)];
            let o = ExportOptions {
                repair: relight::RepairMode::Off,
                highlights: true,
                folds: true,
            };
            let (e, f) = (
                engine.export(&quick, &jobs, o).unwrap(),
                engine.export(&face, &jobs, o).unwrap(),
            );
            assert!(e.bytes == f.bytes, "{name}: exports differ");
        }
    }

    /// The shadows menu on an open photo: its faces estimated again with their own shadows give
    /// what an upload with them gives (the estimates, the shadows' planes, the export), and the
    /// planes are the library's for the face (`relight::shadow_planes`). astronaut.png.
    #[test]
    fn shadows_on_an_open_photo_are_an_upload_with_them() {
        let engine = LibraryEngine::default();
        let bytes = std::fs::read(relight_testdata::repo("data/astronaut.png")).unwrap();
        let region = RelightRegion::Head;
        let first = engine.analyze(&bytes, &options(false, region)).unwrap();
        assert!(first.faces[0].shadows.is_none());
        for shadows in [relight::ShadowsMode::Hard, relight::ShadowsMode::Soft] {
            let want = engine
                .analyze(
                    &bytes,
                    &AnalyzeOptions {
                        shadows,
                        ..options(false, region)
                    },
                )
                .unwrap();
            let got = engine.reestimate(&first, BackMode::Dark, shadows).unwrap();
            assert_eq!(got.shadows, shadows);
            let (g, w) = (&got.faces[0], &want.faces[0]);
            assert_eq!(g.sh, w.sh, "{shadows:?}");
            let planes = g.shadows.as_ref().expect("planes");
            assert_eq!(Some(planes), w.shadows.as_ref());
            assert_eq!(planes.mode, shadows);
            // Over the head's window: the face's pixels with their share (her light, 17° off the
            // front, casts next to no shadow on her face) and a place on the grid.
            let maps = got.maps.face_maps(0);
            assert_eq!(planes.pixels.len(), maps.normals.len());
            let (cols, rows) = planes.cells;
            let faded: Vec<_> = planes.pixels.iter().filter(|p| p[0] > 0.0).collect();
            assert!(faded.len() > 1000 && faded.len() < planes.pixels.len());
            assert!(faded.iter().all(|p| p[0] <= 1.0
                && p[1] > 0.0
                && p[1] <= 1.0
                && (0.0..=(cols - 1) as f32).contains(&p[2])
                && (0.0..=(rows - 1) as f32).contains(&p[3])));
            let mut target = w.sh;
            for c in 0..3 {
                target.0[3][c] += 0.8 * target.0[0][c];
            }
            let o = ExportOptions {
                repair: relight::RepairMode::Off,
                highlights: true,
                folds: true,
            };
            let (a, b) = (
                engine.export(&got, &[(0, target)], o).unwrap(),
                engine.export(&want, &[(0, target)], o).unwrap(),
            );
            assert!(a.bytes == b.bytes, "{shadows:?}: exports differ");
        }
    }

    /// The back menu on an open photo: its faces estimated again under another assumption give
    /// what an upload with that assumption gives (the estimates, the highlights and the export),
    /// from a quick analysis as from a complete one. astronaut.png.
    #[test]
    fn another_back_on_an_open_photo_is_an_upload_with_it() {
        let engine = LibraryEngine::default();
        let bytes = std::fs::read(relight_testdata::repo("data/astronaut.png")).unwrap();
        let region = RelightRegion::Head;
        let want = engine
            .analyze(
                &bytes,
                &AnalyzeOptions {
                    back: BackMode::Light,
                    ..options(false, region)
                },
            )
            .unwrap();
        for quick in [true, false] {
            let mut first = engine.analyze(&bytes, &options(quick, region)).unwrap();
            if quick {
                first = engine.with_region(&first, region).unwrap();
            }
            assert_eq!(first.faces[0].back, "dark");
            let got = engine
                .reestimate(&first, BackMode::Light, relight::ShadowsMode::Off)
                .unwrap();
            assert!(got.complete && got.region == region);
            assert_eq!(got.faces.len(), want.faces.len());
            for (g, w) in got.faces.iter().zip(&want.faces) {
                assert_eq!(g.back, "light");
                assert_eq!(g.sh, w.sh, "quick {quick}");
                assert_ne!(g.sh, first.faces[0].sh);
                assert_eq!(g.highlights, w.highlights);
                assert_eq!(g.max_albedo, w.max_albedo);
            }
            let jobs = [(0, want.faces[0].sh)];
            let o = ExportOptions {
                repair: relight::RepairMode::Auto,
                highlights: true,
                folds: true,
            };
            let (a, b) = (
                engine.export(&got, &jobs, o).unwrap(),
                engine.export(&want, &jobs, o).unwrap(),
            );
            assert!(a.bytes == b.bytes, "quick {quick}: exports differ");
        }
    }
}
