//! `relight bench yale --data DIR [--json FILE]`: ground truth anyone can run, on the Extended
//! Yale Face Database B (cropped; Georghiades, Belhumeur & Kriegman, PAMI 2001; Lee, Ho &
//! Kriegman, PAMI 2005). The protocol is in `relight::yale`:
//!
//! * geometry is found once per subject on its frontal-light photo `A+000E+00` and reused for
//!   the subject's other photos (the pose is fixed), as a user would;
//! * the crops are treated as **linear** data (`--linear`): a photometric-stereo fit left less
//!   error with linear than with sRGB decoding, and the camera's response was linear;
//! * T1 transfer (eq. 13), T2 rotation (eq. 8, the paper's Fig. 6), T3 light direction; metrics
//!   inside the face mask (PSNR, SSIM, scale-invariant MSE), with two baselines (identity and
//!   global gain). T2 is run with every back assumption of §6 so the default can be chosen by
//!   measurement.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context as _;
use relight::metrics::{self, Metrics};
use relight::yale::{self, Shot};
use relight::{
    estimate_face, BackMode, EstimateOptions, FaceSelect, Geometry, LoadedPhoto, RelightJob,
    RelightOptions, Relighter, RepairMode, Rotation, ShRgb, Transfer,
};
use serde::Serialize;

use crate::common::RepairArg;

/// Flags of `relight bench`.
#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub bench: Bench,
}

/// The benchmarks.
#[derive(clap::Subcommand)]
pub enum Bench {
    /// Extended Yale B (cropped): transfer, rotation and light-direction ground truth.
    #[command(after_help = "Example:
  relight bench yale --data ../shared/data/yale-b --json yale.json
  relight bench yale --data ../shared/data/yale-b --subjects 01,02 --repair off")]
    Yale(YaleArgs),
}

/// Flags of `relight bench yale`.
#[derive(clap::Args)]
pub struct YaleArgs {
    /// The data folder: `manifest.csv` and `yaleBNN/` subfolders.
    #[arg(long, value_name = "DIR")]
    pub data: PathBuf,
    /// Write the full results (every case) as JSON.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Overwrite --json if it exists.
    #[arg(long)]
    pub force: bool,
    /// Only these subjects (comma-separated ids as in the manifest, e.g. 01,02).
    #[arg(long, value_delimiter = ',', value_name = "IDS")]
    pub subjects: Vec<String>,
    /// The §5.1 repair on the relit photos.
    #[arg(long, value_enum, default_value_t = RepairArg::Auto, value_name = "MODE")]
    pub repair: RepairArg,
}

/// Runs `relight bench`.
pub fn run(args: Args) -> anyhow::Result<()> {
    match args.bench {
        Bench::Yale(a) => yale_bench(a),
    }
}

/// The back assumptions compared on T2; the first is the default of every command.
const BACKS: [BackMode; 4] = [
    BackMode::Auto,
    BackMode::Dark,
    BackMode::Symmetric,
    BackMode::None,
];

#[derive(Serialize, Clone)]
struct Scores {
    psnr: f64,
    ssim: f64,
    si_mse: f64,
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

#[derive(Serialize, Clone)]
struct Case {
    subject: String,
    from: String,
    to: String,
    /// T2 only: the azimuth step.
    #[serde(skip_serializing_if = "Option::is_none")]
    delta: Option<i32>,
    /// T2 only: the back assumption asked for, and the one applied.
    #[serde(skip_serializing_if = "Option::is_none")]
    back: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    back_applied: Option<String>,
    relit: Scores,
    identity: Scores,
    gain: Scores,
}

#[derive(Serialize, Clone)]
struct DirectionCase {
    subject: String,
    photo: String,
    truth: [f32; 3],
    estimated: [f32; 3],
    /// From the l = 1 band of the 9-term map, for comparison.
    map_direction: [f32; 3],
    error_deg: f64,
    map_error_deg: f64,
}

#[derive(Serialize)]
struct Summary {
    n: usize,
    psnr: f64,
    ssim: f64,
    si_mse: f64,
    identity_psnr: f64,
    identity_ssim: f64,
    gain_psnr: f64,
    gain_ssim: f64,
}

fn summarize(cases: &[&Case]) -> Option<Summary> {
    let med =
        |f: &dyn Fn(&Case) -> f64| metrics::median(&cases.iter().map(|c| f(c)).collect::<Vec<_>>());
    Some(Summary {
        n: cases.len(),
        psnr: med(&|c| c.relit.psnr)?,
        ssim: med(&|c| c.relit.ssim)?,
        si_mse: med(&|c| c.relit.si_mse)?,
        identity_psnr: med(&|c| c.identity.psnr)?,
        identity_ssim: med(&|c| c.identity.ssim)?,
        gain_psnr: med(&|c| c.gain.psnr)?,
        gain_ssim: med(&|c| c.gain.ssim)?,
    })
}

/// One subject's photos, loaded and checked against the "nearly black" rule.
struct Loaded {
    shot: Shot,
    photo: LoadedPhoto,
}

fn window_pixels(img: &relight::LinearImage, g: &Geometry) -> Vec<[f32; 3]> {
    let w = g.maps.window;
    let mut out = Vec::with_capacity(w.width as usize * w.height as usize);
    for row in 0..w.height {
        let start = (w.y0 + row) as usize * img.width as usize + w.x0 as usize;
        out.extend_from_slice(&img.data[start..start + w.width as usize]);
    }
    out
}

fn score(out: &[[f32; 3]], truth: &[[f32; 3]], g: &Geometry) -> anyhow::Result<Scores> {
    let w = g.maps.window;
    metrics::compare(
        out,
        truth,
        &g.maps.mask,
        w.width as usize,
        w.height as usize,
    )
    .map(Scores::from)
    .context("the face mask has no pixel inside")
}

fn yale_bench(args: YaleArgs) -> anyhow::Result<()> {
    let start = Instant::now();
    if let Some(j) = &args.json {
        relight::check_output(j, &[], args.force)?;
    }
    let manifest_path = args.data.join("manifest.csv");
    let text = std::fs::read_to_string(&manifest_path)
        .with_context(|| format!("reading {}", manifest_path.display()))?;
    let mut subjects = yale::parse_manifest(&text)?;
    if !args.subjects.is_empty() {
        for s in &args.subjects {
            if !subjects.contains_key(s) {
                anyhow::bail!("subject {s} is not in {}", manifest_path.display());
            }
        }
        subjects.retain(|k, _| args.subjects.contains(k));
    }
    let relighter = Relighter::with_models()?;
    let ropts = RelightOptions {
        repair: RepairMode::from(args.repair),
        ..RelightOptions::default()
    };
    let (mut t1, mut t2, mut t3) = (Vec::new(), Vec::new(), Vec::new());
    let mut skipped: BTreeMap<String, Vec<String>> = BTreeMap::new();
    let mut failed_subjects = Vec::new();
    let mut photos_used = 0usize;
    for (id, shots) in &subjects {
        match bench_subject(&relighter, &args.data, id, shots, &ropts) {
            Ok(r) => {
                t1.extend(r.t1);
                t2.extend(r.t2);
                t3.extend(r.t3);
                photos_used += r.used;
                if !r.black.is_empty() {
                    skipped.insert(id.clone(), r.black);
                }
            }
            Err(e) => {
                eprintln!("relight: bench yale: subject {id}: {e:#}");
                failed_subjects.push(format!("{id}: {e:#}"));
            }
        }
    }
    let elapsed = start.elapsed().as_secs_f64();

    // The table.
    println!(
        "Extended Yale B (cropped), {} subject(s), {} photos used, linear decoding, repair {:?}, {:.1} s",
        subjects.len() - failed_subjects.len(),
        photos_used,
        args.repair,
        elapsed
    );
    println!("medians inside the face mask (PSNR dB on linear values, peak 1)");
    println!(
        "{:<28} {:>5} {:>8} {:>7} {:>9} | {:>9} {:>8} | {:>9} {:>8}",
        "task", "n", "PSNR", "SSIM", "siMSE", "ident.PSNR", "SSIM", "gain PSNR", "SSIM"
    );
    let row = |name: &str, s: &Option<Summary>| {
        if let Some(s) = s {
            println!(
                "{:<28} {:>5} {:>8.2} {:>7.3} {:>9.5} | {:>10.2} {:>8.3} | {:>9.2} {:>8.3}",
                name,
                s.n,
                s.psnr,
                s.ssim,
                s.si_mse,
                s.identity_psnr,
                s.identity_ssim,
                s.gain_psnr,
                s.gain_ssim
            );
        } else {
            println!("{name:<28}     0");
        }
    };
    let t1_sum = summarize(&t1.iter().collect::<Vec<_>>());
    row("T1 transfer", &t1_sum);
    let mut t2_sums = BTreeMap::new();
    for back in BACKS {
        let cases: Vec<&Case> = t2
            .iter()
            .filter(|c| c.back.as_deref() == Some(back.name()))
            .collect();
        let s = summarize(&cases);
        row(&format!("T2 rotation, back {}", back.name()), &s);
        t2_sums.insert(back.name().to_string(), s);
    }
    for delta in yale::ROTATION_STEPS {
        let cases: Vec<&Case> = t2
            .iter()
            .filter(|c| c.back.as_deref() == Some(BackMode::Auto.name()) && c.delta == Some(delta))
            .collect();
        row(&format!("  T2 auto, Δ = {delta:+}°"), &summarize(&cases));
    }
    let errs: Vec<f64> = t3.iter().map(|c: &DirectionCase| c.error_deg).collect();
    let map_errs: Vec<f64> = t3.iter().map(|c| c.map_error_deg).collect();
    let t3_med = metrics::median(&errs);
    let t3_map_med = metrics::median(&map_errs);
    println!(
        "T3 light direction: n {}, median error {:.1}° (4-term fit), {:.1}° (l = 1 band of the 9-term map)",
        t3.len(),
        t3_med.unwrap_or(f64::NAN),
        t3_map_med.unwrap_or(f64::NAN)
    );
    let best_back = t2_sums
        .iter()
        .filter_map(|(k, s)| s.as_ref().map(|s| (k.clone(), s.psnr)))
        .max_by(|a, b| a.1.total_cmp(&b.1));
    if let Some((b, p)) = &best_back {
        println!("T2: best back assumption by median PSNR: {b} ({p:.2} dB)");
    }
    if !skipped.is_empty() {
        let n: usize = skipped.values().map(Vec::len).sum();
        println!(
            "left out as nearly black (fewer than {:.0}% of face pixels at or above {:.1}/255): {n} photo(s)",
            yale::MIN_LIT_SHARE * 100.0,
            yale::DARK_LEVEL * 255.0
        );
    }

    if let Some(j) = &args.json {
        #[derive(Serialize)]
        struct Report<'a> {
            data: String,
            decoding: &'static str,
            repair: String,
            seconds: f64,
            rules: serde_json::Value,
            subjects: Vec<&'a String>,
            failed_subjects: &'a [String],
            nearly_black: &'a BTreeMap<String, Vec<String>>,
            t1: Option<Summary>,
            t2: BTreeMap<String, Option<Summary>>,
            t2_best_back: Option<String>,
            t3_median_deg: Option<f64>,
            t3_map_median_deg: Option<f64>,
            t1_cases: &'a [Case],
            t2_cases: &'a [Case],
            t3_cases: &'a [DirectionCase],
        }
        let report = Report {
            data: args.data.display().to_string(),
            decoding: "linear",
            repair: format!("{:?}", args.repair).to_lowercase(),
            seconds: elapsed,
            rules: serde_json::json!({
                "range": format!("|azimuth| <= {}, |elevation| <= {}", yale::MAX_AZIMUTH, yale::MAX_ELEVATION),
                "nearly_black": format!(
                    "fewer than {}% of the face-mask pixels (mask >= 0.5) have a linear value >= {}/255 in their brightest channel",
                    yale::MIN_LIT_SHARE * 100.0, yale::DARK_LEVEL * 255.0),
                "rotation_steps": yale::ROTATION_STEPS,
                "metrics": "inside the face mask (>= 0.5), relit values clipped to [0, 1], PSNR peak 1",
                "geometry": "found once per subject on A+000E+00, reused for its other photos",
            }),
            subjects: subjects.keys().collect(),
            failed_subjects: &failed_subjects,
            nearly_black: &skipped,
            t1: t1_sum,
            t2: t2_sums,
            t2_best_back: best_back.map(|b| b.0),
            t3_median_deg: t3_med,
            t3_map_median_deg: t3_map_med,
            t1_cases: &t1,
            t2_cases: &t2,
            t3_cases: &t3,
        };
        let text = serde_json::to_string_pretty(&report)? + "\n";
        relight::save_text(&text, j, &[], args.force)?;
    }
    if !failed_subjects.is_empty() && failed_subjects.len() == subjects.len() {
        anyhow::bail!("no subject could be benchmarked");
    }
    Ok(())
}

struct SubjectResult {
    t1: Vec<Case>,
    t2: Vec<Case>,
    t3: Vec<DirectionCase>,
    black: Vec<String>,
    used: usize,
}

fn bench_subject(
    relighter: &Relighter,
    data: &Path,
    id: &str,
    shots: &[Shot],
    ropts: &RelightOptions,
) -> anyhow::Result<SubjectResult> {
    let frontal_shot = shots
        .iter()
        .find(|s| s.is_frontal())
        .with_context(|| format!("no A+000E+00 photo for subject {id}"))?;
    let load = |s: &Shot| -> anyhow::Result<LoadedPhoto> {
        let p = data.join(&s.file);
        LoadedPhoto::load(&p, Some(Transfer::Linear))
            .with_context(|| format!("loading {}", p.display()))
    };
    let frontal = load(frontal_shot)?;
    let (_, mut geo) = match relighter.geometry(&frontal, None, FaceSelect::Index(0)) {
        Ok(g) => g,
        Err(relight::Error::NoFace(_)) => anyhow::bail!("no face found on {}", frontal_shot.file),
        Err(e) => return Err(e.into()),
    };
    let g = geo.remove(0).1;
    let inside: Vec<bool> = g.maps.mask.iter().map(|&m| m >= metrics::INSIDE).collect();

    // Load every photo in range and apply the "nearly black" rule.
    let mut photos: Vec<Loaded> = Vec::new();
    let mut black = Vec::new();
    for s in shots.iter().filter(|s| s.in_range()) {
        let photo = match load(s) {
            Ok(p) => p,
            Err(e) => {
                eprintln!("relight: bench yale: {e:#}; left out");
                continue;
            }
        };
        if (photo.photo.width(), photo.photo.height())
            != (frontal.photo.width(), frontal.photo.height())
        {
            eprintln!(
                "relight: bench yale: {} differs in size from the frontal photo; left out",
                s.file
            );
            continue;
        }
        if yale::is_nearly_black(&window_pixels(&photo.linear, &g), &inside) {
            black.push(s.file.clone());
            continue;
        }
        photos.push(Loaded {
            shot: s.clone(),
            photo,
        });
    }
    let frontal_idx = photos
        .iter()
        .position(|p| p.shot.is_frontal())
        .with_context(|| format!("{} is nearly black", frontal_shot.file))?;

    // Estimates, per back assumption (the fit itself differs: symmetric fits the z-even terms).
    let mut est: BTreeMap<(usize, &'static str), relight::FaceAnalysis> = BTreeMap::new();
    for (i, p) in photos.iter().enumerate() {
        for back in BACKS {
            let opts = EstimateOptions {
                back,
                ..EstimateOptions::default()
            };
            match estimate_face(&p.photo, &g, &opts) {
                Ok(a) => {
                    est.insert((i, back.name()), a);
                }
                Err(e) => eprintln!("relight: bench yale: {}: {e}", p.shot.file),
            }
        }
    }
    let truth_px: Vec<Vec<[f32; 3]>> = photos
        .iter()
        .map(|p| window_pixels(&p.photo.linear, &g))
        .collect();
    let relit_px =
        |from: usize, a: &relight::FaceAnalysis, target: ShRgb| -> anyhow::Result<Vec<[f32; 3]>> {
            let r = relight::relight(
                &photos[from].photo,
                &[RelightJob {
                    analysis: a,
                    target,
                }],
                ropts,
            )?;
            Ok(window_pixels(&r.image, &g))
        };
    let case =
        |from: usize, to: usize, out: &[[f32; 3]]| -> anyhow::Result<(Scores, Scores, Scores)> {
            let input = &truth_px[from];
            let truth = &truth_px[to];
            let gain = metrics::global_gain(input, truth, &g.maps.mask);
            Ok((
                score(out, truth, &g)?,
                score(input, truth, &g)?,
                score(&gain, truth, &g)?,
            ))
        };

    let auto = BackMode::Auto.name();
    let mut t1 = Vec::new();
    if let Some(src) = est.get(&(frontal_idx, auto)) {
        for (j, p) in photos.iter().enumerate() {
            if j == frontal_idx {
                continue;
            }
            let Some(tgt) = est.get(&(j, auto)) else {
                continue;
            };
            let out = relit_px(frontal_idx, src, tgt.estimate.sh)?;
            let (relit, identity, gain) = case(frontal_idx, j, &out)?;
            t1.push(Case {
                subject: id.to_string(),
                from: photos[frontal_idx].shot.file.clone(),
                to: p.shot.file.clone(),
                delta: None,
                back: None,
                back_applied: None,
                relit,
                identity,
                gain,
            });
        }
    }

    let usable = vec![true; photos.len()];
    let loaded_shots: Vec<Shot> = photos.iter().map(|p| p.shot.clone()).collect();
    let mut t2 = Vec::new();
    for pair in yale::rotation_pairs(&loaded_shots, &usable) {
        let yaw = yale::yaw_between(loaded_shots[pair.from].light, loaded_shots[pair.to].light);
        let rotation = Rotation::new(yaw, 0.0, 0.0)?;
        for back in BACKS {
            let Some(src) = est.get(&(pair.from, back.name())) else {
                continue;
            };
            let target = relight::target::rotated(&src.estimate, rotation);
            let out = relit_px(pair.from, src, target)?;
            let (relit, identity, gain) = case(pair.from, pair.to, &out)?;
            t2.push(Case {
                subject: id.to_string(),
                from: loaded_shots[pair.from].file.clone(),
                to: loaded_shots[pair.to].file.clone(),
                delta: Some(pair.delta),
                back: Some(back.name().to_string()),
                back_applied: Some(src.estimate.back.name().to_string()),
                relit,
                identity,
                gain,
            });
        }
    }

    let mut t3 = Vec::new();
    for (i, p) in photos.iter().enumerate() {
        let Some(a) = est.get(&(i, auto)) else {
            continue;
        };
        t3.push(DirectionCase {
            subject: id.to_string(),
            photo: p.shot.file.clone(),
            truth: p.shot.light,
            estimated: a.estimate.light_direction,
            map_direction: a.estimate.map_direction,
            error_deg: metrics::angle_deg(a.estimate.light_direction, p.shot.light),
            map_error_deg: metrics::angle_deg(a.estimate.map_direction, p.shot.light),
        });
    }
    Ok(SubjectResult {
        t1,
        t2,
        t3,
        black,
        used: photos.len(),
    })
}
