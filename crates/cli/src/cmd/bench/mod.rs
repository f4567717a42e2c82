//! `relight bench`: the benchmarks, one module each; the protocols and their measures are in
//! `relight_bench`, this module parses the flags and prints.
//!
//! * [`yale`]: ground truth anyone can run, on the Extended Yale Face Database B (cropped;
//!   Georghiades, Belhumeur & Kriegman, PAMI 2001; Lee, Ho & Kriegman, PAMI 2005): T1 transfer
//!   (eq. 13), T2 rotation (eq. 8, the paper's Fig. 6), T3 light direction.
//! * `batch` (below): the throughput of `relight batch` on ~1-megapixel JPEGs against decoding and
//!   re-encoding the same photos, and the time of each stage (decode, detect, mesh, raster,
//!   estimate (eq. 16), ratio (eq. 8), repair (§5.1), encode).

pub mod yale;

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context as _;
use relight::{
    estimate_face, BackMode, EstimateOptions, Geometry, LoadedPhoto, RelightJob, RelightOptions,
    Relighter, RepairMode, Rotation,
};
use serde::Serialize;

use crate::common::{AlbedoBound, RepairArg};
pub use yale::YaleArgs;

/// Flags of `relight bench`.
#[derive(clap::Args)]
#[command(after_help = "Examples:
  relight bench yale --data ../shared/data/yale-b --json yale.json
  relight bench batch --faces ../shared/data/faces --photos 64")]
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
    /// Throughput of `relight batch` on ~1-megapixel JPEGs against decoding and re-encoding alone.
    #[command(after_help = "Example:
  relight bench batch --faces ../shared/data/faces --photos 64 --json batch.json

Makes ~1 MP JPEGs from the face photos, then per round times (a) decoding and re-encoding them
(same loader, encoder, atomic save and threads as the batch) and (b) `relight batch --yaw DEG`
over them, and prints photos/s and the ratio b/a; then times each stage on one thread.")]
    Batch(BatchBenchArgs),
}

/// Runs `relight bench`.
pub fn run(args: Args) -> anyhow::Result<()> {
    match args.bench {
        Bench::Yale(a) => yale::run(a),
        Bench::Batch(a) => batch_bench(a),
    }
}

// ---------------------------------------------------------------------------------------------
// `relight bench batch`: throughput of `relight batch` against decoding and re-encoding alone.
// ---------------------------------------------------------------------------------------------

/// The photos of `../shared/data/faces` the batch bench is made from: those with a face the
/// detector finds (einstein.jpg has none; takeo.ppm is 150×225 and would be mostly upscaling).
const BATCH_SOURCES: &[&str] = &[
    "astronaut.png",
    "obama.jpg",
    "obama2.jpg",
    "obama3.jpg",
    "biden.jpg",
    "kodim04.png",
    "kodim15.png",
    "kodim18.png",
];

/// Flags of `relight bench batch`.
#[derive(clap::Args)]
pub struct BatchBenchArgs {
    /// The folder of face photos the test photos are made from (../shared/data/faces).
    #[arg(long, value_name = "DIR", default_value = "../shared/data/faces")]
    pub faces: PathBuf,
    /// How many photos each timed pass processes (the sources are repeated).
    #[arg(long, value_name = "N", default_value_t = 64)]
    pub photos: usize,
    /// Size of the test photos in megapixels (aspect ratio kept; 1 MP is e.g. 1155×866).
    #[arg(long, value_name = "MP", default_value_t = 1.0)]
    pub megapixels: f64,
    /// Timed rounds; each runs the decode+encode pass, then the batch pass.
    #[arg(long, value_name = "R", default_value_t = 2)]
    pub rounds: usize,
    /// Threads (default: the number of cores), as `relight batch --jobs`.
    #[arg(long, value_name = "N")]
    pub jobs: Option<usize>,
    /// The batch relights by turning each estimated environment by this many degrees (eq. 8).
    #[arg(
        long,
        value_name = "DEG",
        default_value_t = 30.0,
        allow_hyphen_values = true
    )]
    pub yaw: f32,
    /// The §5.1 repair, as `relight batch --repair`.
    #[arg(long, value_enum, default_value_t = RepairArg::Auto, value_name = "MODE")]
    pub repair: RepairArg,
    /// Photos in the one-thread stage profile (0: no profile).
    #[arg(long, value_name = "N", default_value_t = 16)]
    pub profile: usize,
    /// Work folder (must not exist; kept). Default: a fresh folder in the system's temporary
    /// folder, removed at the end.
    #[arg(long, value_name = "DIR")]
    pub work: Option<PathBuf>,
    /// Write the results as JSON.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Overwrite --json if it exists.
    #[arg(long)]
    pub force: bool,
}

/// The work folder: removed on drop unless the user named it.
struct WorkDir {
    path: PathBuf,
    keep: bool,
}

impl Drop for WorkDir {
    fn drop(&mut self) {
        if !self.keep {
            let _ = std::fs::remove_dir_all(&self.path);
        }
    }
}

#[derive(Serialize)]
struct Round {
    decode_encode_s: f64,
    decode_encode_per_s: f64,
    batch_s: f64,
    batch_per_s: f64,
    /// batch_per_s / decode_encode_per_s.
    ratio: f64,
    /// CPU seconds of the process (all threads) during each pass; on a shared machine the
    /// photos per CPU second say what the code costs, apart from the other users' load.
    decode_encode_cpu_s: Option<f64>,
    batch_cpu_s: Option<f64>,
}

/// The stages of the per-photo work, in order (see [`stage_profile`]).
const STAGES: [&str; 12] = [
    "decode (JPEG)",
    "to linear",
    "to RGB8 copy",
    "detect",
    "mesh (+ refinement)",
    "raster",
    "estimate (eq. 16)",
    "relight, ratio (eq. 8)",
    "relight, repair (§5.1)",
    "from linear",
    "encode (JPEG)",
    "write + fsync",
];

/// One stage's mean cost per photo on one thread: wall time and the thread's CPU time (the
/// build machine is shared, so wall time includes waiting for a core; CPU time does not).
#[derive(Serialize, Clone)]
struct Stage {
    stage: &'static str,
    wall_ms: f64,
    cpu_ms: Option<f64>,
}

#[derive(Serialize, Clone)]
struct Stages {
    photos: usize,
    faces: usize,
    stages: Vec<Stage>,
}

/// CPU time of the calling thread in ms (Linux: /proc/thread-self/schedstat), if known.
fn thread_cpu_ms() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = text.split_whitespace().next()?.parse().ok()?;
    Some(ns / 1e6)
}

/// CPU time of the whole process (all threads, user + system) in seconds (Linux: /proc/self/stat,
/// in clock ticks of 1/100 s), if known.
fn process_cpu_s() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the command name, which is in parentheses and may hold spaces: the 3rd field
    // (state) comes first, so utime (14th) and stime (15th) are at 11 and 12.
    let rest = &text[text.rfind(')')? + 1..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

/// Wall and thread-CPU clocks started together.
struct Clock {
    wall: Instant,
    cpu: Option<f64>,
}

impl Clock {
    fn start() -> Clock {
        Clock {
            cpu: thread_cpu_ms(),
            wall: Instant::now(),
        }
    }
    /// (wall ms, CPU ms) since the start; CPU NaN when unknown.
    fn ms(&self) -> [f64; 2] {
        let wall = self.wall.elapsed().as_secs_f64() * 1e3;
        let cpu = match (self.cpu, thread_cpu_ms()) {
            (Some(a), Some(b)) => b - a,
            _ => f64::NAN,
        };
        [wall, cpu]
    }
}

fn batch_bench(args: BatchBenchArgs) -> anyhow::Result<()> {
    use std::sync::atomic::AtomicBool;
    if let Some(j) = &args.json {
        relight::check_output(j, &[], args.force)?;
    }
    if args.photos == 0 || args.rounds == 0 {
        anyhow::bail!("--photos and --rounds must be at least 1");
    }
    if !(0.01..=50.0).contains(&args.megapixels) {
        anyhow::bail!("--megapixels must be between 0.01 and 50");
    }
    let jobs = args.jobs.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    let work = match &args.work {
        Some(w) => {
            std::fs::create_dir(w).with_context(|| {
                format!("creating work folder {} (must not exist)", w.display())
            })?;
            WorkDir {
                path: w.clone(),
                keep: true,
            }
        }
        None => {
            let stamp = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_nanos())
                .unwrap_or(0);
            let p = std::env::temp_dir().join(format!(
                "relight-bench-batch-{}-{stamp}",
                std::process::id()
            ));
            std::fs::create_dir(&p).with_context(|| format!("creating {}", p.display()))?;
            WorkDir {
                path: p,
                keep: false,
            }
        }
    };

    // The test photos: each source resized to about `megapixels` and written as a JPEG
    // (quality 90, like a camera's), then copied to fill `photos`.
    let input = work.path.join("in");
    std::fs::create_dir(&input)?;
    let mut made = Vec::new();
    for name in BATCH_SOURCES {
        let src = args.faces.join(name);
        let photo = relight_photo::load(&src, &relight::Limits::default())
            .with_context(|| format!("the bench needs {} (see --faces)", src.display()))?;
        let rgb = photo.to_rgb8();
        let (w, h) = rgb.dimensions();
        let s = (args.megapixels * 1e6 / (f64::from(w) * f64::from(h))).sqrt();
        let (nw, nh) = (
            ((f64::from(w) * s).round() as u32).max(1),
            ((f64::from(h) * s).round() as u32).max(1),
        );
        let resized = image::imageops::resize(&rgb, nw, nh, image::imageops::FilterType::Triangle);
        let opts = relight_photo::SaveOptions {
            jpeg_quality: 90,
            ..relight_photo::SaveOptions::default()
        };
        let bytes = relight_photo::encode_to_vec(
            &relight_photo::DynamicImage::ImageRgb8(resized),
            relight_photo::ImageFormat::Jpeg,
            &opts,
        )?;
        made.push((name.rsplit_once('.').map_or(*name, |p| p.0), nw, nh, bytes));
    }
    let mut files = Vec::new();
    for i in 0..args.photos {
        let (stem, _, _, bytes) = &made[i % made.len()];
        let p = input.join(format!("{i:04}-{stem}.jpg"));
        std::fs::write(&p, bytes).with_context(|| format!("writing {}", p.display()))?;
        files.push(p);
    }
    let mean_mp = made
        .iter()
        .map(|m| f64::from(m.1) * f64::from(m.2))
        .sum::<f64>()
        / made.len() as f64
        / 1e6;
    let sizes: Vec<String> = made
        .iter()
        .map(|m| format!("{} {}×{}", m.0, m.1, m.2))
        .collect();

    let t = Instant::now();
    let relighter = Relighter::with_models()?;
    let model_load_s = t.elapsed().as_secs_f64();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.max(1))
        .build()
        .context("starting worker threads")?;

    let mut rounds = Vec::new();
    for r in 0..args.rounds {
        // (a) Decode and re-encode only: the same loader, the same encoder and quality, the
        // same atomic save and the same thread count as the batch.
        let out_a = work.path.join(format!("copy-{r}"));
        std::fs::create_dir(&out_a)?;
        let cpu0 = process_cpu_s();
        let t = Instant::now();
        pool.install(|| {
            use rayon::prelude::*;
            files
                .par_iter()
                .with_max_len(1)
                .try_for_each(|f| -> anyhow::Result<()> {
                    let photo = relight_photo::load(f, &relight::Limits::default())?;
                    let out = out_a.join(f.file_name().expect("a file name"));
                    relight_photo::save(
                        &photo.image,
                        &out,
                        &relight_photo::SaveOptions::like(&photo),
                    )?;
                    Ok(())
                })
        })?;
        let a = t.elapsed().as_secs_f64();
        let cpu_a = process_cpu_s().zip(cpu0).map(|(x, y)| x - y);

        // (b) The batch itself: `relight batch IN --yaw DEG -o OUT --jobs N -q`.
        let out_b = work.path.join(format!("relit-{r}"));
        let bargs = crate::cmd::batch::Args {
            inputs: vec![input.display().to_string()],
            manifest: None,
            light: None,
            from: None,
            yaw: Some(args.yaw),
            augment: None,
            seed: 0,
            env_dir: None,
            output: out_b.clone(),
            report: Some(work.path.join(format!("report-{r}.jsonl"))),
            skip_existing: false,
            force: false,
            shard: None,
            jobs: Some(jobs),
            back: Some(crate::common::BackArg::Dark),
            repair: args.repair,
            albedo_bound: AlbedoBound(Some(relight::MAX_ALBEDO_QUANTILE)),
            quiet: true,
        };
        let cpu0 = process_cpu_s();
        let t = Instant::now();
        let summary = crate::cmd::batch::execute(&bargs, &relighter, &AtomicBool::new(false))?;
        let b = t.elapsed().as_secs_f64();
        let cpu_b = process_cpu_s().zip(cpu0).map(|(x, y)| x - y);
        if summary.failed > 0 || summary.written != files.len() {
            anyhow::bail!(
                "{} of {} photos failed in the batch pass (report: {}); the rate would not be comparable",
                summary.failed,
                files.len(),
                summary.report.display()
            );
        }
        let n = files.len() as f64;
        let round = Round {
            decode_encode_s: a,
            decode_encode_per_s: n / a,
            batch_s: b,
            batch_per_s: n / b,
            ratio: a / b,
            decode_encode_cpu_s: cpu_a,
            batch_cpu_s: cpu_b,
        };
        let per_cpu = |c: Option<f64>| c.map_or(f64::NAN, |c| n / c);
        println!(
            "round {}: decode+encode {:.2} s ({:.1} photos/s; CPU {:.2} s, {:.1} photos/CPU-s), batch {:.2} s ({:.1} photos/s; CPU {:.2} s, {:.1} photos/CPU-s), ratio {:.3}",
            r + 1,
            a,
            round.decode_encode_per_s,
            cpu_a.unwrap_or(f64::NAN),
            per_cpu(cpu_a),
            b,
            round.batch_per_s,
            cpu_b.unwrap_or(f64::NAN),
            per_cpu(cpu_b),
            round.ratio
        );
        rounds.push(round);
        // Keep the disk use of long runs flat.
        let _ = std::fs::remove_dir_all(&out_a);
        let _ = std::fs::remove_dir_all(&out_b);
    }

    let stages = if args.profile > 0 {
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .context("starting the profile thread")?;
        let n = args.profile.min(files.len());
        let out = work.path.join("profile");
        std::fs::create_dir(&out)?;
        Some(one.install(|| stage_profile(&files[..n], &out, args.yaw, args.repair))?)
    } else {
        None
    };

    let best_a = rounds
        .iter()
        .map(|r| r.decode_encode_per_s)
        .fold(0.0, f64::max);
    let best_b = rounds.iter().map(|r| r.batch_per_s).fold(0.0, f64::max);
    let mut ratios: Vec<f64> = rounds.iter().map(|r| r.ratio).collect();
    ratios.sort_by(f64::total_cmp);
    let median_ratio = ratios[ratios.len() / 2];
    println!(
        "relight bench batch: {} photos a pass, {:.2} MP mean ({}), JPEG, {} thread(s) on {} core(s), --yaw {}, repair {:?}; models loaded in {:.2} s",
        files.len(),
        mean_mp,
        sizes.join(", "),
        jobs,
        std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
        args.yaw,
        args.repair,
        model_load_s
    );
    println!(
        "best of {} round(s): decode+encode {:.1} photos/s, batch {:.1} photos/s; batch/decode+encode: best-to-best {:.3}, median per round {:.3}",
        rounds.len(),
        best_a,
        best_b,
        best_b / best_a,
        median_ratio
    );
    let mut cpu_ratios: Vec<f64> = rounds
        .iter()
        .filter_map(|r| Some(r.decode_encode_cpu_s? / r.batch_cpu_s?))
        .collect();
    cpu_ratios.sort_by(f64::total_cmp);
    let cpu_ratio = cpu_ratios.get(cpu_ratios.len() / 2).copied();
    let batch_per_cpu_s = rounds
        .iter()
        .filter_map(|r| Some(files.len() as f64 / r.batch_cpu_s?))
        .fold(f64::NAN, f64::max);
    if let Some(cr) = cpu_ratio {
        println!(
            "by CPU time (other users' load left out): batch {:.2} photos per CPU second, {:.3} of decode+encode's (median per round)",
            batch_per_cpu_s, cr
        );
    }
    println!(
        "targets (issue 6): batch >= 10 photos/s: {}; >= 50% of decode+encode: {}",
        if best_b >= 10.0 { "met" } else { "MISSED" },
        if median_ratio >= 0.5 { "met" } else { "MISSED" }
    );
    if let Some(s) = &stages {
        println!(
            "stage profile, one thread, mean per photo over {} photos ({} faces):",
            s.photos, s.faces
        );
        let wall: f64 = s.stages.iter().map(|x| x.wall_ms).sum();
        let cpu: Option<f64> = s.stages.iter().map(|x| x.cpu_ms).sum();
        println!(
            "  {:<24} {:>9} {:>9} {:>6}",
            "stage", "wall ms", "CPU ms", "CPU %"
        );
        for x in &s.stages {
            let c = x.cpu_ms.unwrap_or(f64::NAN);
            println!(
                "  {:<24} {:>9.2} {:>9.2} {:>5.1}%",
                x.stage,
                x.wall_ms,
                c,
                100.0 * c / cpu.unwrap_or(f64::NAN)
            );
        }
        println!(
            "  {:<24} {wall:>9.2} {:>9.2}  (one core, by CPU time: {:.1} photos/s)",
            "total",
            cpu.unwrap_or(f64::NAN),
            1e3 / cpu.unwrap_or(f64::NAN)
        );
    }

    if let Some(j) = &args.json {
        let report = serde_json::json!({
            "photos": files.len(),
            "megapixels_mean": mean_mp,
            "sources": sizes,
            "jobs": jobs,
            "cores": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
            "yaw": args.yaw,
            "repair": format!("{:?}", args.repair).to_lowercase(),
            "model_load_s": model_load_s,
            "rounds": rounds,
            "best_decode_encode_per_s": best_a,
            "best_batch_per_s": best_b,
            "ratio_best_to_best": best_b / best_a,
            "ratio_median_per_round": median_ratio,
            "batch_photos_per_cpu_s": batch_per_cpu_s,
            "ratio_by_cpu_median_per_round": cpu_ratio,
            "targets": {"batch_per_s": 10.0, "ratio": 0.5},
            "stages_ms_per_photo_one_thread": stages,
        });
        let text = serde_json::to_string_pretty(&report)? + "\n";
        relight::save_text(&text, j, &[], args.force)?;
    }
    Ok(())
}

/// Each stage of the batch's per-photo work, timed on its own (run on a one-thread pool so the
/// stages' inner parallelism stays on this thread and its CPU clock sees all of it). Mirrors
/// `batch::process` step by step: load, analyze (detect, mesh, raster, estimate), relight (ratio,
/// then repair), save. Detection is run once more on its own to split it from the mesh.
fn stage_profile(
    files: &[PathBuf],
    out: &Path,
    yaw: f32,
    repair: RepairArg,
) -> anyhow::Result<Stages> {
    let finder = relight_face::FaceFinder::new()?;
    let mut acc = [[0.0f64; 2]; STAGES.len()];
    let add = |acc: &mut [[f64; 2]; STAGES.len()], k: usize, v: [f64; 2]| {
        acc[k][0] += v[0];
        acc[k][1] += v[1];
    };
    let rotation = Rotation::new(yaw, 0.0, 0.0)?;
    let mut n_faces = 0;
    for f in files {
        let c = Clock::start();
        let photo = relight_photo::load(f, &relight::Limits::default())?;
        add(&mut acc, 0, c.ms());
        let c = Clock::start();
        let lp = LoadedPhoto::from_photo(photo, None);
        add(&mut acc, 1, c.ms());
        let c = Clock::start();
        let rgb = lp.photo.to_rgb8();
        add(&mut acc, 2, c.ms());
        let c = Clock::start();
        let _ = finder.detect(&rgb)?;
        let detect = c.ms();
        let c = Clock::start();
        let faces = finder.find_faces(&rgb)?;
        let find = c.ms();
        // find_faces = detection + mesh + refinement (+ the padded retries of tight crops).
        add(&mut acc, 3, detect);
        add(
            &mut acc,
            4,
            [
                (find[0] - detect[0]).max(0.0),
                (find[1] - detect[1]).max(0.0),
            ],
        );
        let (w, h) = (lp.photo.width(), lp.photo.height());
        let mut analyses = Vec::new();
        for face in faces {
            let c = Clock::start();
            let maps = relight_face::raster::rasterize(
                &face,
                w,
                h,
                &relight_face::raster::RasterOptions::default(),
            );
            add(&mut acc, 5, c.ms());
            let c = Clock::start();
            let eopts = EstimateOptions {
                back: BackMode::Dark,
                ..EstimateOptions::default()
            };
            analyses.push(estimate_face(&lp, &Geometry { face, maps }, &eopts)?);
            add(&mut acc, 6, c.ms());
        }
        n_faces += analyses.len();
        let jobs: Vec<RelightJob> = analyses
            .iter()
            .map(|a| RelightJob {
                analysis: a,
                target: relight::target::rotated(&a.estimate, rotation),
            })
            .collect();
        let c = Clock::start();
        let _ = relight::relight(
            &lp,
            &jobs,
            &RelightOptions {
                repair: RepairMode::Off,
                ..RelightOptions::default()
            },
        )?;
        let ratio = c.ms();
        let c = Clock::start();
        let relit = relight::relight(
            &lp,
            &jobs,
            &RelightOptions {
                repair: RepairMode::from(repair),
                ..RelightOptions::default()
            },
        )?;
        let full = c.ms();
        // The repair's share: the full relight minus the ratio-only one.
        add(&mut acc, 7, ratio);
        add(
            &mut acc,
            8,
            [(full[0] - ratio[0]).max(0.0), (full[1] - ratio[1]).max(0.0)],
        );
        let c = Clock::start();
        let img = lp.encode(&relit)?;
        add(&mut acc, 9, c.ms());
        let c = Clock::start();
        let bytes = relight_photo::encode_to_vec(
            &img,
            relight_photo::ImageFormat::Jpeg,
            &relight_photo::SaveOptions::like(&lp.photo),
        )?;
        add(&mut acc, 10, c.ms());
        let c = Clock::start();
        let p = out.join(f.file_name().expect("a file name"));
        let mut file = std::fs::File::create(&p)?;
        std::io::Write::write_all(&mut file, &bytes)?;
        file.sync_all()?;
        add(&mut acc, 11, c.ms());
    }
    let n = files.len().max(1) as f64;
    Ok(Stages {
        photos: files.len(),
        faces: n_faces,
        stages: STAGES
            .iter()
            .zip(acc)
            .map(|(name, [wall, cpu])| Stage {
                stage: name,
                wall_ms: wall / n,
                cpu_ms: cpu.is_finite().then_some(cpu / n),
            })
            .collect(),
    })
}
