//! The Yale B protocol on one subject: the cases of T1 transfer (the paper's eq. 13), T2
//! rotation (eq. 8, Fig. 6) and T3 light direction, each scored against the real photo.
//!
//! Geometry is found once per subject on its frontal-light photo `A+000E+00` and reused for the
//! subject's other photos (the pose is fixed), as a user would. The crops are decoded as
//! **linear** data: a photometric-stereo fit left less error with linear than with sRGB
//! decoding, and the camera's response was linear. Every relit photo is compared with the real
//! one inside the face mask, next to two baselines: the input as is (identity) and the input
//! scaled by one global gain. T1 and T2 run under every back assumption of §6 ([`BACKS`]).

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::Context as _;
use relight::{
    estimate_face, estimate_face_with, BackMode, EstimateOptions, FaceAnalysis, FaceSelect,
    FaceShape, Geometry, LinearImage, LoadedPhoto, NormalsMode, RelightJob, RelightOptions,
    RelightRegion, Relighter, Rotation, ShRgb, ShadowsMode, Transfer,
};
use serde::Serialize;

use super::{is_nearly_black, rotation_pairs, yaw_between, Shot};
use crate::metrics::{self, Metrics};

/// The back assumptions (§6) every T1 and T2 case runs under; the first is the default of
/// every command.
pub const BACKS: [BackMode; 5] = [
    BackMode::Auto,
    BackMode::Dark,
    BackMode::Symmetric,
    BackMode::None,
    BackMode::Light,
];

/// One comparison's numbers, as written to the JSON report.
#[derive(Serialize, Clone, Debug)]
pub struct Scores {
    /// PSNR in dB on linear values, peak 1.
    pub psnr: f64,
    /// Mean SSIM inside the mask.
    pub ssim: f64,
    /// Scale-invariant MSE.
    pub si_mse: f64,
}

impl From<Metrics> for Scores {
    fn from(m: Metrics) -> Scores {
        Scores {
            psnr: m.psnr,
            ssim: m.ssim,
            si_mse: m.si_mse,
        }
    }
}

/// A T1 or T2 case: one photo relit toward another of the same subject, scored against it.
#[derive(Serialize, Clone, Debug)]
pub struct Case {
    /// Subject id.
    pub subject: String,
    /// The photo relit (manifest path).
    pub from: String,
    /// The photo it is compared with.
    pub to: String,
    /// T2 only: the azimuth step.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub delta: Option<i32>,
    /// The back assumption asked for, and the one applied.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub back: Option<String>,
    /// The back assumption the estimate applied (auto resolves to one of the others).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub back_applied: Option<String>,
    /// The relit photo against the real one.
    pub relit: Scores,
    /// The input as is against the real one.
    pub identity: Scores,
    /// The input scaled by one global gain against the real one.
    pub gain: Scores,
    /// PSNR of the relit photo over the whole crop, not only the face mask: what the mask's
    /// edge and the pixels beyond it (forehead, hair, ears, background) add.
    pub relit_crop_psnr: f64,
    /// PSNR of the input as is over the whole crop.
    pub identity_crop_psnr: f64,
}

/// A T3 case: the estimated light direction of one photo against the manifest's.
#[derive(Serialize, Clone, Debug)]
pub struct DirectionCase {
    /// Subject id.
    pub subject: String,
    /// The photo (manifest path).
    pub photo: String,
    /// The manifest's unit light vector.
    pub truth: [f32; 3],
    /// The dominant direction of the clamped-cosine fit.
    pub estimated: [f32; 3],
    /// From the l = 1 band of the 9-term map, for comparison.
    pub map_direction: [f32; 3],
    /// Angle between `estimated` and `truth`, degrees.
    pub error_deg: f64,
    /// Angle between `map_direction` and `truth`, degrees.
    pub map_error_deg: f64,
}

/// What one subject gave.
#[derive(Clone, Debug, Default)]
pub struct SubjectResult {
    /// T1 transfer cases.
    pub t1: Vec<Case>,
    /// T2 rotation cases.
    pub t2: Vec<Case>,
    /// T3 light-direction cases.
    pub t3: Vec<DirectionCase>,
    /// The photos left out as nearly black.
    pub black: Vec<String>,
    /// How many photos took part.
    pub used: usize,
}

/// Runs the protocol on one subject's shots (photos read from `data`). Photos that cannot be
/// used are left out with a line to `warn`; an error means the subject as a whole could not be
/// benchmarked (no frontal photo, no face on it, the frontal photo nearly black).
pub fn bench_subject(
    relighter: &Relighter,
    data: &Path,
    id: &str,
    shots: &[Shot],
    ropts: &RelightOptions,
    (region, shape): (RelightRegion, FaceShape),
    warn: &mut dyn FnMut(&str),
) -> anyhow::Result<SubjectResult> {
    let subject = Subject::load(relighter, data, id, shots, ropts, (region, shape), warn)?;
    Ok(SubjectResult {
        t1: subject.transfer_cases()?,
        t2: subject.rotation_cases()?,
        t3: subject.direction_cases(),
        used: subject.photos.len(),
        black: subject.black,
    })
}

/// One photo of the subject, loaded.
struct Loaded {
    shot: Shot,
    photo: LoadedPhoto,
}

/// A subject ready to be scored: its usable photos, the frontal photo's geometry and every
/// photo's estimate under every back assumption.
struct Subject<'a> {
    id: &'a str,
    ropts: &'a RelightOptions,
    geometry: Geometry,
    photos: Vec<Loaded>,
    black: Vec<String>,
    /// Index of the frontal photo in `photos`.
    frontal: usize,
    /// Each photo's face-window pixels, the ground truth of the photos relit toward it.
    truth: Vec<Vec<[f32; 3]>>,
    /// Estimates by (photo, back assumption); the fit itself differs per assumption (symmetric
    /// fits the z-even terms only).
    estimates: BTreeMap<(usize, &'static str), FaceAnalysis>,
}

impl<'a> Subject<'a> {
    fn load(
        relighter: &Relighter,
        data: &Path,
        id: &'a str,
        shots: &[Shot],
        ropts: &'a RelightOptions,
        (region, shape): (RelightRegion, FaceShape),
        warn: &mut dyn FnMut(&str),
    ) -> anyhow::Result<Subject<'a>> {
        let frontal_shot = shots
            .iter()
            .find(|s| s.is_frontal())
            .with_context(|| format!("no A+000E+00 photo for subject {id}"))?;
        let (frontal_photo, geometry) = frontal_geometry(relighter, data, frontal_shot)?;
        let (photos, black) = load_usable(data, shots, &frontal_photo, &geometry, warn);
        let frontal = photos
            .iter()
            .position(|p| p.shot.is_frontal())
            .with_context(|| format!("{} is nearly black", frontal_shot.file))?;
        // Each photo's geometry: the frontal photo's mesh, its normals refined from that
        // photo's own shading with `--normals refined` (under the default back's first estimate;
        // every back is then estimated on them), and the region's maps from it.
        let mut own = Vec::with_capacity(photos.len());
        for p in &photos {
            own.push(match shape.normals {
                NormalsMode::Mesh => None,
                NormalsMode::Refined => {
                    let refined = FaceShape {
                        normals: NormalsMode::Refined,
                        shadows: ShadowsMode::Off,
                    };
                    let a = estimate_face_with(
                        &p.photo,
                        &geometry,
                        &EstimateOptions::default(),
                        refined,
                    )?;
                    Some(Geometry {
                        face: a.face,
                        maps: a.maps,
                    })
                }
            });
        }
        let shared_maps = region_maps(relighter, &photos[frontal].photo, &geometry, region)?;
        let mut estimates = estimate_all(&photos, &geometry, &own, shape.shadows, warn);
        for ((i, _), a) in estimates.iter_mut() {
            match &own[*i] {
                None => a.region_maps.clone_from(&shared_maps),
                Some(g) => {
                    a.region_maps = region_maps(relighter, &photos[frontal].photo, g, region)?
                }
            }
        }
        let truth = photos
            .iter()
            .map(|p| window_pixels(&p.photo.linear, &geometry))
            .collect();
        Ok(Subject {
            id,
            ropts,
            geometry,
            photos,
            black,
            frontal,
            truth,
            estimates,
        })
    }

    /// T1: the frontal photo relit to the map estimated on each other photo (eq. 13).
    fn transfer_cases(&self) -> anyhow::Result<Vec<Case>> {
        let mut t1 = Vec::new();
        for back in BACKS {
            let Some(src) = self.estimates.get(&(self.frontal, back.name())) else {
                continue;
            };
            for j in (0..self.photos.len()).filter(|&j| j != self.frontal) {
                let Some(tgt) = self.estimates.get(&(j, back.name())) else {
                    continue;
                };
                let out = self.relit_pixels(self.frontal, src, tgt.estimate.sh)?;
                let mut case = self.case(self.frontal, j, &out)?;
                case.back = Some(back.name().to_string());
                case.back_applied = Some(tgt.estimate.back.name().to_string());
                t1.push(case);
            }
        }
        Ok(t1)
    }

    /// T2: each photo's estimate turned by the yaw between its light and another photo's at the
    /// same elevation (eq. 8), the relit photo compared with that other photo.
    fn rotation_cases(&self) -> anyhow::Result<Vec<Case>> {
        let shots: Vec<Shot> = self.photos.iter().map(|p| p.shot.clone()).collect();
        let mut t2 = Vec::new();
        for pair in rotation_pairs(&shots, &vec![true; shots.len()]) {
            let yaw = yaw_between(shots[pair.from].light, shots[pair.to].light);
            let rotation = Rotation::new(yaw, 0.0, 0.0)?;
            for back in BACKS {
                let Some(src) = self.estimates.get(&(pair.from, back.name())) else {
                    continue;
                };
                let target = relight::target::rotated(&src.estimate, rotation);
                let out = self.relit_pixels(pair.from, src, target)?;
                let mut case = self.case(pair.from, pair.to, &out)?;
                case.delta = Some(pair.delta);
                case.back = Some(back.name().to_string());
                case.back_applied = Some(src.estimate.back.name().to_string());
                t2.push(case);
            }
        }
        Ok(t2)
    }

    /// T3: each photo's estimated light direction (under the default back assumption) against
    /// the manifest's light vector.
    fn direction_cases(&self) -> Vec<DirectionCase> {
        let auto = BackMode::Auto.name();
        let mut t3 = Vec::new();
        for (i, p) in self.photos.iter().enumerate() {
            let Some(a) = self.estimates.get(&(i, auto)) else {
                continue;
            };
            t3.push(DirectionCase {
                subject: self.id.to_string(),
                photo: p.shot.file.clone(),
                truth: p.shot.light,
                estimated: a.estimate.light_direction,
                map_direction: a.estimate.map_direction,
                error_deg: metrics::angle_deg(a.estimate.light_direction, p.shot.light),
                map_error_deg: metrics::angle_deg(a.estimate.map_direction, p.shot.light),
            });
        }
        t3
    }

    /// Photo `from` relit to `target` with its estimate `a` (over the region of its maps).
    fn relit_pixels(
        &self,
        from: usize,
        a: &FaceAnalysis,
        target: ShRgb,
    ) -> anyhow::Result<LinearImage> {
        let job = RelightJob {
            analysis: a,
            target,
        };
        let r = relight::relight_faces(&self.photos[from].photo, &[job], self.ropts)?;
        Ok(r.image)
    }

    /// The case of photo `from` relit to `relit`, scored against photo `to` with both baselines
    /// (no delta or back yet), inside the face mask and over the whole crop.
    fn case(&self, from: usize, to: usize, relit: &LinearImage) -> anyhow::Result<Case> {
        let (input, truth) = (&self.truth[from], &self.truth[to]);
        let out = window_pixels(relit, &self.geometry);
        let out = &out;
        let gain = metrics::global_gain(input, truth, &self.geometry.maps.mask);
        let truth_crop = &self.photos[to].photo.linear;
        let crop = |img: &LinearImage| -> anyhow::Result<f64> {
            let (w, h) = (img.width as usize, img.height as usize);
            metrics::compare(&img.data, &truth_crop.data, &vec![1.0; w * h], w, h)
                .map(|m| m.psnr)
                .context("the photos differ in size")
        };
        Ok(Case {
            subject: self.id.to_string(),
            from: self.photos[from].shot.file.clone(),
            to: self.photos[to].shot.file.clone(),
            delta: None,
            back: None,
            back_applied: None,
            relit: self.score(out, truth)?,
            identity: self.score(input, truth)?,
            gain: self.score(&gain, truth)?,
            relit_crop_psnr: crop(relit)?,
            identity_crop_psnr: crop(&self.photos[from].photo.linear)?,
        })
    }

    fn score(&self, out: &[[f32; 3]], truth: &[[f32; 3]]) -> anyhow::Result<Scores> {
        let maps = &self.geometry.maps;
        let (w, h) = (maps.window.width as usize, maps.window.height as usize);
        metrics::compare(out, truth, &maps.mask, w, h)
            .map(Scores::from)
            .context("the face mask has no pixel inside")
    }
}

/// A photo of the data set, decoded as linear.
fn load_shot(data: &Path, shot: &Shot) -> anyhow::Result<LoadedPhoto> {
    let p = data.join(&shot.file);
    LoadedPhoto::load(&p, Some(Transfer::Linear))
        .with_context(|| format!("loading {}", p.display()))
}

/// The frontal photo and the geometry of its first face, found once for the subject.
fn frontal_geometry(
    relighter: &Relighter,
    data: &Path,
    frontal: &Shot,
) -> anyhow::Result<(LoadedPhoto, Geometry)> {
    let photo = load_shot(data, frontal)?;
    let (_, mut geo) = match relighter.geometry(&photo, None, FaceSelect::Index(0)) {
        Ok(g) => g,
        Err(relight::Error::NoFace(_)) => anyhow::bail!("no face found on {}", frontal.file),
        Err(e) => return Err(e.into()),
    };
    Ok((photo, geo.remove(0).1))
}

/// Every photo in range that loads, has the frontal photo's size and is not nearly black; and
/// the files of those left out as nearly black.
fn load_usable(
    data: &Path,
    shots: &[Shot],
    frontal: &LoadedPhoto,
    geometry: &Geometry,
    warn: &mut dyn FnMut(&str),
) -> (Vec<Loaded>, Vec<String>) {
    let inside: Vec<bool> = geometry
        .maps
        .mask
        .iter()
        .map(|&m| m >= metrics::INSIDE)
        .collect();
    let size = |p: &LoadedPhoto| (p.photo.width(), p.photo.height());
    let (mut photos, mut black) = (Vec::new(), Vec::new());
    for s in shots.iter().filter(|s| s.in_range()) {
        let photo = match load_shot(data, s) {
            Ok(p) => p,
            Err(e) => {
                warn(&format!("{e:#}; left out"));
                continue;
            }
        };
        if size(&photo) != size(frontal) {
            warn(&format!(
                "{} differs in size from the frontal photo; left out",
                s.file
            ));
        } else if is_nearly_black(&window_pixels(&photo.linear, geometry), &inside) {
            black.push(s.file.clone());
        } else {
            photos.push(Loaded {
                shot: s.clone(),
                photo,
            });
        }
    }
    (photos, black)
}

/// Each photo's estimate under each back assumption; a failed fit is left out with a warning.
fn estimate_all(
    photos: &[Loaded],
    geometry: &Geometry,
    own: &[Option<Geometry>],
    shadows: ShadowsMode,
    warn: &mut dyn FnMut(&str),
) -> BTreeMap<(usize, &'static str), FaceAnalysis> {
    // Each photo's own geometry is refined already where asked: only the shadows here.
    let shape = FaceShape {
        normals: NormalsMode::Mesh,
        shadows,
    };
    let mut est = BTreeMap::new();
    for (i, p) in photos.iter().enumerate() {
        let g = own[i].as_ref().unwrap_or(geometry);
        for back in BACKS {
            let opts = EstimateOptions {
                back,
                ..EstimateOptions::default()
            };
            match estimate_face_with(&p.photo, g, &opts, shape) {
                Ok(a) => {
                    est.insert((i, back.name()), a);
                }
                Err(e) => warn(&format!("{}: {e}", p.shot.file)),
            }
        }
    }
    est
}

/// The maps of `region` for the subject's geometry, from its frontal photo (`None` for the
/// face: its own maps), reused for every photo like the geometry (the pose does not change).
fn region_maps(
    relighter: &Relighter,
    frontal: &LoadedPhoto,
    geometry: &Geometry,
    region: RelightRegion,
) -> anyhow::Result<Option<relight::FaceMaps>> {
    if region == RelightRegion::Face {
        return Ok(None);
    }
    let mut a = [estimate_face(
        frontal,
        geometry,
        &EstimateOptions::default(),
    )?];
    relighter.add_region_maps(frontal, region, &mut a)?;
    let [a] = a;
    Ok(a.region_maps)
}

/// The linear pixels of `img` over the face window of `geometry`, row by row.
fn window_pixels(img: &LinearImage, geometry: &Geometry) -> Vec<[f32; 3]> {
    let win = geometry.maps.window;
    let (x0, width, stride) = (win.x0 as usize, win.width as usize, img.width as usize);
    (win.y0 as usize..(win.y0 + win.height) as usize)
        .flat_map(|y| &img.data[y * stride + x0..y * stride + x0 + width])
        .copied()
        .collect()
}
