//! `relight bench batch [--photos N] [--json FILE]`: the throughput of `relight batch` on
//! ~1-megapixel JPEGs (each photo analyzed (eq. 16), turned (eq. 8), repaired (§5.1)) against
//! decoding and re-encoding the same photos in the same run, and where a photo's time goes in
//! the batch on one thread (`relight::profile`, what `relight --timings` prints). The protocol is `relight_bench::batch`; the batch pass is this tool's own
//! `relight batch`; this module parses the flags and prints.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use anyhow::Context as _;
use relight::Relighter;
use relight_bench::batch::{self, Corpus, Rates, Report, Round, Stages, WorkDir};

use crate::cmd::batch as batch_cmd;
use crate::common::{AlbedoBound, FoldsArg, HighlightsArg, RepairArg};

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
    /// Photos in the stage profile, a pass of the batch on one thread (0: no profile).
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

/// Runs `relight bench batch`.
pub fn run(args: BatchBenchArgs) -> anyhow::Result<()> {
    if let Some(j) = &args.json {
        relight::check_output(j, &[], args.force)?;
    }
    if args.photos == 0 || args.rounds == 0 {
        anyhow::bail!("--photos and --rounds must be at least 1");
    }
    if !(0.01..=50.0).contains(&args.megapixels) {
        anyhow::bail!("--megapixels must be between 0.01 and 50");
    }
    let jobs = args.jobs.unwrap_or_else(batch::cores);
    let work = WorkDir::new(args.work.as_deref())?;
    let input = work.path().join("in");
    std::fs::create_dir(&input)?;
    let corpus = Corpus::make(&args.faces, args.megapixels, args.photos, &input)?;

    let t = Instant::now();
    let relighter = Relighter::with_models()?;
    let model_load_s = t.elapsed().as_secs_f64();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.max(1))
        .build()
        .context("starting worker threads")?;
    let mut rounds = Vec::new();
    for r in 0..args.rounds {
        let pass = |out: &Path, report: &Path| {
            batch_pass(
                &args,
                jobs,
                &relighter,
                &input,
                out,
                report,
                corpus.files.len(),
            )
        };
        let round = batch::round(work.path(), r, &pool, &corpus.files, pass)?;
        print_round(r, &round, corpus.files.len());
        rounds.push(round);
    }
    let stages = if args.profile > 0 {
        stage_profile(&args, &relighter, &corpus, work.path())?
    } else {
        None
    };

    let rates = Rates::of(&rounds, corpus.files.len());
    print_summary(&args, &corpus, jobs, model_load_s, &rounds, &rates);
    if let Some(s) = &stages {
        print_stages(s);
    }
    if let Some(j) = &args.json {
        let report = Report {
            corpus: &corpus,
            jobs,
            yaw: args.yaw,
            repair: format!("{:?}", args.repair).to_lowercase(),
            model_load_s,
            rounds: &rounds,
            rates,
            stages: stages.as_ref(),
        };
        let text = serde_json::to_string_pretty(&report.to_json())? + "\n";
        relight::save_text(&text, j, &[], args.force)?;
    }
    Ok(())
}

/// Where a photo's time goes: the batch pass over the first `--profile` photos on one thread,
/// with the library's stages recorded (`relight::profile`). `None` (and a line saying so) under
/// `relight --timings`, which is taking the process's one profile.
fn stage_profile(
    args: &BatchBenchArgs,
    relighter: &Relighter,
    corpus: &Corpus,
    work: &Path,
) -> anyhow::Result<Option<Stages>> {
    let n = args.profile.min(corpus.files.len());
    let input = work.join("profile-in");
    std::fs::create_dir(&input)?;
    for f in &corpus.files[..n] {
        let name = f.file_name().context("a test photo without a name")?;
        std::fs::copy(f, input.join(name)).with_context(|| format!("copying {}", f.display()))?;
    }
    let (out, report) = (work.join("profile-out"), work.join("profile.jsonl"));
    let Some(profile) = relight::profile::Profile::start() else {
        println!("stage profile: not taken (relight --timings is taking the profile)");
        return Ok(None);
    };
    let cpu0 = batch::profile::process_cpu_s();
    let pass = batch_pass(args, 1, relighter, &input, &out, &report, n);
    let taken = profile.finish();
    pass?;
    let cpu = batch::profile::process_cpu_s()
        .zip(cpu0)
        .map(|(a, b)| a - b);
    Ok(Some(Stages::of(&taken, n, cpu)))
}

/// The batch pass of a round: `relight batch IN --yaw DEG -o OUT --jobs N -q`, which must
/// write every one of the `photos` photos for the rate to be comparable.
fn batch_pass(
    args: &BatchBenchArgs,
    jobs: usize,
    relighter: &Relighter,
    input: &Path,
    out: &Path,
    report: &Path,
    photos: usize,
) -> anyhow::Result<()> {
    let bargs = batch_cmd::Args {
        inputs: vec![input.display().to_string()],
        manifest: None,
        light: None,
        from: None,
        yaw: Some(args.yaw),
        augment: None,
        seed: 0,
        env_dir: None,
        output: out.to_path_buf(),
        report: Some(report.to_path_buf()),
        skip_existing: false,
        force: false,
        shard: None,
        jobs: Some(jobs),
        back: Some(relight::BackMode::Dark),
        region: relight::RelightRegion::default(),
        repair: args.repair,
        albedo_bound: AlbedoBound(Some(relight::MAX_ALBEDO_QUANTILE)),
        highlights: HighlightsArg::Relight,
        folds: FoldsArg::Bound,
        normals: relight::NormalsMode::Mesh,
        shadows: relight::ShadowsMode::Off,
        quiet: true,
    };
    let summary = batch_cmd::execute(&bargs, relighter, &AtomicBool::new(false))?;
    if summary.failed > 0 || summary.written != photos {
        anyhow::bail!(
            "{} of {} photos failed in the batch pass (report: {}); the rate would not be comparable",
            summary.failed,
            photos,
            summary.report.display()
        );
    }
    Ok(())
}

fn print_round(r: usize, round: &Round, photos: usize) {
    let n = photos as f64;
    let per_cpu = |c: Option<f64>| c.map_or(f64::NAN, |c| n / c);
    println!(
        "round {}: decode+encode {:.2} s ({:.1} photos/s; CPU {:.2} s, {:.1} photos/CPU-s), batch {:.2} s ({:.1} photos/s; CPU {:.2} s, {:.1} photos/CPU-s), ratio {:.3}",
        r + 1,
        round.decode_encode_s,
        round.decode_encode_per_s,
        round.decode_encode_cpu_s.unwrap_or(f64::NAN),
        per_cpu(round.decode_encode_cpu_s),
        round.batch_s,
        round.batch_per_s,
        round.batch_cpu_s.unwrap_or(f64::NAN),
        per_cpu(round.batch_cpu_s),
        round.ratio
    );
}

fn print_summary(
    args: &BatchBenchArgs,
    corpus: &Corpus,
    jobs: usize,
    model_load_s: f64,
    rounds: &[Round],
    rates: &Rates,
) {
    println!(
        "relight bench batch: {} photos a pass, {:.2} MP mean ({}), JPEG, {} thread(s) on {} core(s), --yaw {}, repair {:?}; models loaded in {:.2} s",
        corpus.files.len(),
        corpus.megapixels_mean,
        corpus.sources.join(", "),
        jobs,
        batch::cores(),
        args.yaw,
        args.repair,
        model_load_s
    );
    println!(
        "best of {} round(s): decode+encode {:.1} photos/s, batch {:.1} photos/s; batch/decode+encode: best-to-best {:.3}, median per round {:.3}",
        rounds.len(),
        rates.best_decode_encode_per_s,
        rates.best_batch_per_s,
        rates.best_to_best(),
        rates.median_ratio
    );
    if let Some(cr) = rates.cpu_ratio {
        println!(
            "by CPU time (other users' load left out): batch {:.2} photos per CPU second, {:.3} of decode+encode's (median per round)",
            rates.batch_per_cpu_s, cr
        );
    }
    let met = |ok: bool| if ok { "met" } else { "MISSED" };
    println!(
        "targets (issue 6): batch >= 10 photos/s: {}; >= 50% of decode+encode: {}",
        met(rates.best_batch_per_s >= batch::TARGET_PER_S),
        met(rates.median_ratio >= batch::TARGET_RATIO)
    );
}

fn print_stages(s: &Stages) {
    println!(
        "stage profile, the batch on one thread, mean per photo over {} photos (wall ms):",
        s.photos
    );
    let width = s.stages.iter().map(|x| x.stage.chars().count()).max();
    let width = width.unwrap_or(0).max("total".len());
    for x in &s.stages {
        println!(
            "  {:<width$}  {:>8.2}  ({} runs)",
            x.stage, x.wall_ms, x.runs
        );
    }
    match s.cpu_ms {
        Some(c) => println!(
            "  {:<width$}  {:>8.2}  (CPU {c:.1} ms a photo: {:.1} photos/s on one core)",
            "total",
            s.total_ms,
            1e3 / c
        ),
        None => println!("  {:<width$}  {:>8.2}", "total", s.total_ms),
    }
}
