//! The Yale B results of every subject together: the medians of T1 transfer (the paper's
//! eq. 13), T2 rotation (eq. 8, Fig. 6; also per azimuth step) and T3 light direction, by back
//! assumption (§6), and the JSON report.

use std::collections::BTreeMap;
use std::path::Path;

use relight::{BackMode, FaceShape, RelightOptions, RelightRegion, Relighter};
use serde::Serialize;

use super::protocol::{bench_subject, Case, DirectionCase, SubjectResult, BACKS};
use super::{Shot, DARK_LEVEL, MAX_AZIMUTH, MAX_ELEVATION, MIN_LIT_SHARE, ROTATION_STEPS};
use crate::metrics;

/// The medians of a set of T1 or T2 cases: the relit photo and both baselines.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// How many cases.
    pub n: usize,
    /// Median PSNR of the relit photos, dB.
    pub psnr: f64,
    /// Median SSIM of the relit photos.
    pub ssim: f64,
    /// Median scale-invariant MSE of the relit photos.
    pub si_mse: f64,
    /// Median PSNR of the inputs as they are.
    pub identity_psnr: f64,
    /// Median SSIM of the inputs as they are.
    pub identity_ssim: f64,
    /// Median PSNR of the inputs under one global gain.
    pub gain_psnr: f64,
    /// Median SSIM of the inputs under one global gain.
    pub gain_ssim: f64,
    /// Median PSNR of the relit photos over the whole crop, dB.
    pub crop_psnr: f64,
    /// Median PSNR of the inputs as they are over the whole crop, dB.
    pub identity_crop_psnr: f64,
}

impl Summary {
    /// The medians of `cases`; `None` when there is none.
    pub fn of(cases: &[&Case]) -> Option<Summary> {
        let med = |f: &dyn Fn(&Case) -> f64| {
            metrics::median(&cases.iter().map(|c| f(c)).collect::<Vec<_>>())
        };
        Some(Summary {
            n: cases.len(),
            psnr: med(&|c| c.relit.psnr)?,
            ssim: med(&|c| c.relit.ssim)?,
            si_mse: med(&|c| c.relit.si_mse)?,
            identity_psnr: med(&|c| c.identity.psnr)?,
            identity_ssim: med(&|c| c.identity.ssim)?,
            gain_psnr: med(&|c| c.gain.psnr)?,
            gain_ssim: med(&|c| c.gain.ssim)?,
            crop_psnr: med(&|c| c.relit_crop_psnr)?,
            identity_crop_psnr: med(&|c| c.identity_crop_psnr)?,
        })
    }
}

/// Every subject's cases together.
#[derive(Clone, Debug, Default)]
pub struct Run {
    /// The subjects asked for, in order.
    pub subjects: Vec<String>,
    /// What was relit (`face`, `head`, `person`).
    pub region: String,
    /// The face's normals (`mesh` or `refined`).
    pub normals: String,
    /// The face's own shadows (`off` or `on`).
    pub shadows: String,
    /// `"ID: error"` for each subject that could not be benchmarked.
    pub failed_subjects: Vec<String>,
    /// The photos left out as nearly black, by subject.
    pub nearly_black: BTreeMap<String, Vec<String>>,
    /// How many photos took part.
    pub photos_used: usize,
    /// T1 transfer cases.
    pub t1: Vec<Case>,
    /// T2 rotation cases.
    pub t2: Vec<Case>,
    /// T3 light-direction cases.
    pub t3: Vec<DirectionCase>,
}

impl Run {
    /// Runs the protocol on each subject of `subjects` (from [`super::read_manifest`]); a
    /// subject that fails is recorded and reported to `warn`, as are photos left out.
    pub fn subjects(
        relighter: &Relighter,
        data: &Path,
        subjects: &BTreeMap<String, Vec<Shot>>,
        ropts: &RelightOptions,
        (region, shape): (RelightRegion, FaceShape),
        warn: &mut dyn FnMut(&str),
    ) -> Run {
        let mut run = Run {
            subjects: subjects.keys().cloned().collect(),
            region: region.name().to_string(),
            normals: shape.normals.name().to_string(),
            shadows: shape.shadows.name().to_string(),
            ..Run::default()
        };
        for (id, shots) in subjects {
            match bench_subject(relighter, data, id, shots, ropts, (region, shape), warn) {
                Ok(r) => run.add(id, r),
                Err(e) => {
                    warn(&format!("subject {id}: {e:#}"));
                    run.failed_subjects.push(format!("{id}: {e:#}"));
                }
            }
        }
        run
    }

    fn add(&mut self, id: &str, r: SubjectResult) {
        self.t1.extend(r.t1);
        self.t2.extend(r.t2);
        self.t3.extend(r.t3);
        self.photos_used += r.used;
        if !r.black.is_empty() {
            self.nearly_black.insert(id.to_string(), r.black);
        }
    }

    /// How many subjects gave results.
    pub fn subjects_benchmarked(&self) -> usize {
        self.subjects.len() - self.failed_subjects.len()
    }

    /// True when subjects were asked for and none could be benchmarked.
    pub fn all_failed(&self) -> bool {
        !self.failed_subjects.is_empty() && self.failed_subjects.len() == self.subjects.len()
    }
}

/// The medians of a run.
#[derive(Clone, Debug)]
pub struct Summaries {
    /// T1 under the default of `relight transfer`, none (measured best there: transfer
    /// evaluates both maps only at the face's own normals, where a back assumption can only
    /// bend the fit).
    pub t1: Option<Summary>,
    /// T1 by back assumption.
    pub t1_by_back: BTreeMap<String, Option<Summary>>,
    /// T2 by back assumption.
    pub t2_by_back: BTreeMap<String, Option<Summary>>,
    /// T2 under `relight rotate`'s default, dark, per azimuth step of [`ROTATION_STEPS`].
    pub t2_dark_by_step: Vec<(i32, Option<Summary>)>,
    /// The back assumption with the best median T2 PSNR, and that PSNR.
    pub t2_best_back: Option<(String, f64)>,
    /// T3: the median angle of the clamped-cosine fit's direction, degrees.
    pub t3_median_deg: Option<f64>,
    /// T3: the median angle of the l = 1 band's direction, degrees.
    pub t3_map_median_deg: Option<f64>,
}

impl Summaries {
    /// The medians of `run`.
    pub fn of(run: &Run) -> Summaries {
        let t1_by_back = by_back(&run.t1);
        let t2_by_back = by_back(&run.t2);
        let dark = Some(BackMode::Dark.name());
        let t2_dark_by_step = ROTATION_STEPS
            .iter()
            .map(|&delta| {
                let cases: Vec<&Case> = run
                    .t2
                    .iter()
                    .filter(|c| c.back.as_deref() == dark && c.delta == Some(delta))
                    .collect();
                (delta, Summary::of(&cases))
            })
            .collect();
        let t2_best_back = t2_by_back
            .iter()
            .filter_map(|(k, s)| s.as_ref().map(|s| (k.clone(), s.psnr)))
            .max_by(|a, b| a.1.total_cmp(&b.1));
        let errs: Vec<f64> = run.t3.iter().map(|c| c.error_deg).collect();
        let map_errs: Vec<f64> = run.t3.iter().map(|c| c.map_error_deg).collect();
        Summaries {
            t1: t1_by_back.get(BackMode::None.name()).cloned().flatten(),
            t1_by_back,
            t2_by_back,
            t2_dark_by_step,
            t2_best_back,
            t3_median_deg: metrics::median(&errs),
            t3_map_median_deg: metrics::median(&map_errs),
        }
    }
}

/// The medians of `cases` for each back assumption of [`BACKS`], by its name.
fn by_back(cases: &[Case]) -> BTreeMap<String, Option<Summary>> {
    BACKS
        .iter()
        .map(|back| {
            let of: Vec<&Case> = cases
                .iter()
                .filter(|c| c.back.as_deref() == Some(back.name()))
                .collect();
            (back.name().to_string(), Summary::of(&of))
        })
        .collect()
}

/// The JSON report of `relight bench yale --json`: the rules, the medians and every case.
#[derive(Serialize)]
pub struct Report {
    /// The data folder.
    pub data: String,
    /// How the crops were decoded: always `linear`.
    pub decoding: &'static str,
    /// The §5.1 repair mode (`auto`, `on`, `off`).
    pub repair: String,
    /// What was relit (`face`, `head`, `person`).
    pub region: String,
    /// How long the run took.
    pub seconds: f64,
    /// The protocol's rules, in words.
    pub rules: serde_json::Value,
    /// The subjects asked for.
    pub subjects: Vec<String>,
    /// `"ID: error"` for each subject that could not be benchmarked.
    pub failed_subjects: Vec<String>,
    /// The photos left out as nearly black, by subject.
    pub nearly_black: BTreeMap<String, Vec<String>>,
    /// T1 under `relight transfer`'s default back assumption.
    pub t1: Option<Summary>,
    /// T1 by back assumption.
    pub t1_by_back: BTreeMap<String, Option<Summary>>,
    /// T2 by back assumption.
    pub t2: BTreeMap<String, Option<Summary>>,
    /// The back assumption with the best median T2 PSNR.
    pub t2_best_back: Option<String>,
    /// T3 median error of the clamped-cosine fit, degrees.
    pub t3_median_deg: Option<f64>,
    /// T3 median error of the l = 1 band, degrees.
    pub t3_map_median_deg: Option<f64>,
    /// Every T1 case.
    pub t1_cases: Vec<Case>,
    /// Every T2 case.
    pub t2_cases: Vec<Case>,
    /// Every T3 case.
    pub t3_cases: Vec<DirectionCase>,
}

impl Report {
    /// The report of `run`, made from `data` with the repair `repair` in `seconds`.
    pub fn new(run: Run, sums: Summaries, data: &Path, repair: &str, seconds: f64) -> Report {
        Report {
            data: data.display().to_string(),
            decoding: "linear",
            repair: repair.to_string(),
            region: run.region,
            seconds,
            rules: rules(),
            subjects: run.subjects,
            failed_subjects: run.failed_subjects,
            nearly_black: run.nearly_black,
            t1: sums.t1,
            t1_by_back: sums.t1_by_back,
            t2: sums.t2_by_back,
            t2_best_back: sums.t2_best_back.map(|b| b.0),
            t3_median_deg: sums.t3_median_deg,
            t3_map_median_deg: sums.t3_map_median_deg,
            t1_cases: run.t1,
            t2_cases: run.t2,
            t3_cases: run.t3,
        }
    }
}

/// The protocol's rules as the report states them.
fn rules() -> serde_json::Value {
    serde_json::json!({
        "range": format!("|azimuth| <= {MAX_AZIMUTH}, |elevation| <= {MAX_ELEVATION}"),
        "nearly_black": format!(
            "fewer than {}% of the face-mask pixels (mask >= 0.5) have a linear value >= {}/255 in their brightest channel",
            MIN_LIT_SHARE * 100.0, DARK_LEVEL * 255.0),
        "rotation_steps": ROTATION_STEPS,
        "metrics": "inside the face mask (>= 0.5), relit values clipped to [0, 1], PSNR peak 1",
        "crop_metrics": "relit_crop_psnr and identity_crop_psnr: PSNR over every pixel of the crop",
        "geometry": "found once per subject on A+000E+00, reused for its other photos",
    })
}
