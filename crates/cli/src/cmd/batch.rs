//! `relight batch`: relight many photos — folders, globs and manifest files — in parallel, with
//! bounded memory, a progress bar, a JSON-lines report, resumption (`--skip-existing`), sharding
//! for clusters (`--shard I/N`) and lighting augmentation for training data (`--augment N`).
//!
//! Each photo goes through the same library calls as the single-photo commands (estimate, eq. 16;
//! relight by the ratio image, eq. 8/13). Glue only: the work is in the `relight` crate.

use std::collections::BTreeMap;
use std::fs::OpenOptions;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use anyhow::{bail, Context as _};
use rayon::prelude::*;
use relight::{
    target, AnalyzeOptions, BackMode, FaceAnalysis, Intensity, Keep, LoadedPhoto, RelightJob,
    RelightOptions, Relighter, Rotation, ShRgb,
};
use serde::Serialize;

use crate::common::{
    back_parser, normals_parser, region_parser, shadows_parser, AlbedoBound, FoldsArg,
    HighlightsArg, RepairArg,
};

/// Flags of `relight batch`.
#[derive(clap::Args)]
#[command(after_help = "Examples:
  relight batch photos/ --light studio.json -o relit/
  relight batch 'shoot/**/*.jpg' --yaw 30 -o turned/ --skip-existing
  relight batch @inputs.txt --from reference.jpg -o matched/ --jobs 2
  relight batch photos/ --augment 8 --seed 7 --env-dir hdr/ -o train/ --shard 3/16

Inputs are files, folders (searched recursively for photos), glob patterns, or @FILE / --manifest FILE
(one path per line, relative to the manifest's folder; '#' starts a comment). Outputs mirror the inputs'
relative paths under OUTDIR and keep each photo's format. A JSON-lines report (default OUTDIR/report.jsonl)
gets one line per photo as it finishes, always with the keys input, outputs, faces, coefficients (per face,
9 x RGB), repair_share (per face), time_ms, skipped and error (null on success). Photos that fail are
reported there and on stderr while the batch goes on; the exit code is 1 when any failed.

--augment N writes N relit variants per photo (NAME-aug00.EXT, ...), each lit by a lighting drawn from this
distribution, reproducible from --seed, the photo's relative path and the variant number:
  * with --env-dir DIR, half of the variants use a random .hdr/.exr from DIR, turned by a yaw drawn
    uniformly in [0, 360) degrees;
  * the others (all without --env-dir) use a key light from azimuth U(-80, 80) and elevation U(-15, 60)
    degrees, a disc of radius U(5, 40) degrees with colour temperature U(2700, 7500) K, a fill light from
    the other side at U(0, 0.5) of the key, and ambient U(0.05, 0.35) of the key;
  * every variant keeps the face's mean brightness (intensity auto), times a gain exp(U(-0.35, 0.35)).")]
pub struct Args {
    /// Photos: files, folders, glob patterns or @MANIFEST.
    #[arg(required = true, value_name = "INPUT")]
    pub inputs: Vec<String>,
    /// A manifest file: one input path per line.
    #[arg(long, value_name = "FILE")]
    pub manifest: Option<PathBuf>,
    /// Light every photo with this lighting file or HDR environment.
    #[arg(long, value_name = "FILE", group = "mode")]
    pub light: Option<PathBuf>,
    /// Copy the lighting of this face photo onto every photo (eq. 13).
    #[arg(long, value_name = "REF", group = "mode")]
    pub from: Option<PathBuf>,
    /// Turn the estimated environment of every photo by this many degrees (eq. 8).
    #[arg(long, value_name = "DEG", group = "mode", allow_hyphen_values = true)]
    pub yaw: Option<f32>,
    /// Write N relit variants per photo with random lighting (see below).
    #[arg(long, value_name = "N", group = "mode")]
    pub augment: Option<u32>,
    /// Seed of --augment.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// HDR environments (.hdr, .exr) that --augment draws from.
    #[arg(long, value_name = "DIR")]
    pub env_dir: Option<PathBuf>,
    /// The output folder.
    #[arg(short = 'o', long = "output", value_name = "OUTDIR")]
    pub output: PathBuf,
    /// The JSON-lines report (default OUTDIR/report.jsonl); appended to.
    #[arg(long, value_name = "FILE")]
    pub report: Option<PathBuf>,
    /// Skip photos whose outputs all exist already (resume an interrupted run).
    #[arg(long)]
    pub skip_existing: bool,
    /// Overwrite existing outputs. Inputs are never overwritten.
    #[arg(long, conflicts_with = "skip_existing")]
    pub force: bool,
    /// Process only shard I of N (0-based): a photo belongs to shard hash(relative path) mod N,
    /// so N machines given the same inputs split them without talking to each other.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<Shard>,
    /// Photos processed at once (default: the number of cores). Memory grows with this.
    #[arg(long, value_name = "N")]
    pub jobs: Option<usize>,
    /// What the environment does behind the face (§6). Default: none with --from (as
    /// `relight transfer`), dark otherwise (as `relight apply` and `rotate`).
    #[arg(long, value_parser = back_parser(), value_name = "MODE")]
    pub back: Option<BackMode>,
    /// What is relit around each face, as for the relighting commands: face, head or person.
    #[arg(long, value_parser = region_parser(), default_value = "head", value_name = "REGION")]
    pub region: relight::RelightRegion,
    /// The §5.1 repair.
    #[arg(long, value_enum, default_value_t = RepairArg::Auto, value_name = "MODE")]
    pub repair: RepairArg,
    /// The bound on implausible brightening, as for the relighting commands.
    #[arg(long, default_value = "0.99", value_name = "Q|off")]
    pub albedo_bound: AlbedoBound,
    /// The skin's specular highlights, as for the relighting commands.
    #[arg(long, value_enum, default_value_t = HighlightsArg::Relight, value_name = "MODE")]
    pub highlights: HighlightsArg,
    /// The face's creases and folds, as for the relighting commands.
    #[arg(long, value_enum, default_value_t = FoldsArg::Bound, value_name = "MODE")]
    pub folds: FoldsArg,
    /// The face's normals, as for the relighting commands.
    #[arg(long, value_parser = normals_parser(), default_value = "mesh", value_name = "MODE")]
    pub normals: relight::NormalsMode,
    /// The face's own shadows, as for the relighting commands.
    #[arg(long, value_parser = shadows_parser(), default_value = "off", value_name = "MODE")]
    pub shadows: relight::ShadowsMode,
    /// No progress bar.
    #[arg(long, short = 'q')]
    pub quiet: bool,
}

/// `--shard I/N`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    index: u64,
    count: u64,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Shard, String> {
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| format!("`{s}`: expected I/N, e.g. 0/4"))?;
        let index: u64 = i
            .trim()
            .parse()
            .map_err(|_| format!("`{i}` is not a shard number"))?;
        let count: u64 = n
            .trim()
            .parse()
            .map_err(|_| format!("`{n}` is not a shard count"))?;
        if count == 0 || index >= count {
            return Err(format!("`{s}`: need 0 <= I < N"));
        }
        Ok(Shard { index, count })
    }
}

impl Shard {
    fn contains(&self, rel: &Path) -> bool {
        relight::augment::fnv1a(rel.to_string_lossy().as_bytes()) % self.count == self.index
    }
}

/// File extensions that batch picks up in folders.
const PHOTO_EXTENSIONS: &[&str] = &[
    "jpg", "jpeg", "png", "webp", "tif", "tiff", "pnm", "pgm", "ppm", "pbm", "gif",
];

/// One photo to process: where it is and its path relative to its input root (mirrored under OUTDIR).
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
struct Item {
    rel: PathBuf,
    path: PathBuf,
}

fn is_photo(p: &Path) -> bool {
    p.extension()
        .and_then(|e| e.to_str())
        .map(|e| PHOTO_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
        .unwrap_or(false)
}

fn has_glob_chars(s: &str) -> bool {
    s.contains(['*', '?', '['])
}

/// Expands the inputs into a sorted, de-duplicated list of photos. A folder walk leaves out the
/// output folder `exclude` when it lies inside (`relight batch photos/ -o photos/relit/` must not
/// pick up its own outputs on the next run).
fn collect(
    inputs: &[String],
    manifest: Option<&Path>,
    exclude: Option<&Path>,
) -> anyhow::Result<Vec<Item>> {
    let mut items: BTreeMap<PathBuf, Item> = BTreeMap::new();
    let mut add = |path: PathBuf, rel: PathBuf| {
        let key = std::fs::canonicalize(&path).unwrap_or_else(|_| path.clone());
        items.entry(key).or_insert(Item { rel, path });
    };
    let mut manifests: Vec<PathBuf> = manifest.map(Path::to_path_buf).into_iter().collect();
    for input in inputs {
        if let Some(m) = input.strip_prefix('@') {
            manifests.push(PathBuf::from(m));
        } else if has_glob_chars(input) {
            let mut n = 0;
            for entry in glob::glob(input).with_context(|| format!("bad glob pattern `{input}`"))? {
                let path = entry.with_context(|| format!("reading a match of `{input}`"))?;
                if path.is_file() {
                    add(path.clone(), relative_name(&path));
                    n += 1;
                }
            }
            if n == 0 {
                bail!("`{input}` matches no file");
            }
        } else {
            let path = PathBuf::from(input);
            if path.is_dir() {
                let walk = walkdir::WalkDir::new(&path)
                    .follow_links(true)
                    .sort_by_file_name()
                    .into_iter()
                    .filter_entry(|e| {
                        // Only sub-folders are compared (few, unlike files); the root itself is
                        // kept so that OUTDIR = the input folder meets the overwrite check.
                        e.depth() == 0
                            || !e.file_type().is_dir()
                            || exclude.is_none()
                            || std::fs::canonicalize(e.path()).ok().as_deref() != exclude
                    });
                for entry in walk {
                    let entry =
                        entry.with_context(|| format!("reading folder {}", path.display()))?;
                    if entry.file_type().is_file() && is_photo(entry.path()) {
                        let rel = entry.path().strip_prefix(&path).unwrap_or(entry.path());
                        add(entry.path().to_path_buf(), rel.to_path_buf());
                    }
                }
            } else if path.is_file() {
                add(path.clone(), relative_name(&path));
            } else {
                bail!("{}: no such file or folder", path.display());
            }
        }
    }
    for m in manifests {
        let text = std::fs::read_to_string(&m)
            .with_context(|| format!("reading manifest {}", m.display()))?;
        let base = m.parent().unwrap_or(Path::new("."));
        for (lineno, line) in text.lines().enumerate() {
            let line = line.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            let p = PathBuf::from(line);
            let path = if p.is_absolute() {
                p.clone()
            } else {
                base.join(&p)
            };
            if !path.is_file() {
                bail!(
                    "{} line {}: {}: no such file",
                    m.display(),
                    lineno + 1,
                    path.display()
                );
            }
            // `relative_name` keeps `../x.jpg` (and absolute paths) from being mirrored outside OUTDIR.
            add(path, relative_name(&p));
        }
    }
    let mut v: Vec<Item> = items.into_values().collect();
    v.sort();
    // Two inputs with the same relative name (a/x.jpg given as a file and b/x.jpg) would write
    // the same output: refuse rather than overwrite one with the other.
    for w in v.windows(2) {
        if w[0].rel == w[1].rel {
            bail!(
                "{} and {} would both be written as {}: give their folders instead",
                w[0].path.display(),
                w[1].path.display(),
                w[0].rel.display()
            );
        }
    }
    Ok(v)
}

/// The name under OUTDIR of a photo given directly: its file name (absolute or `..` paths are
/// never mirrored outside OUTDIR).
fn relative_name(p: &Path) -> PathBuf {
    let safe = p.components().all(|c| {
        matches!(
            c,
            std::path::Component::Normal(_) | std::path::Component::CurDir
        )
    });
    if safe {
        p.to_path_buf()
    } else {
        PathBuf::from(p.file_name().unwrap_or(p.as_os_str()))
    }
}

/// What to do to every photo, resolved once.
enum Mode {
    Light(ShRgb),
    From(ShRgb),
    Yaw(f32),
    Augment {
        n: u32,
        augment: relight::augment::Augment,
    },
}

impl Mode {
    /// The `--back` of a batch that names none: that of the single-photo command it mirrors
    /// (`transfer` for --from, `apply` for --light, `rotate` for --yaw and --augment).
    fn default_back(&self) -> BackMode {
        match self {
            Mode::From(_) => BackMode::None,
            Mode::Light(_) | Mode::Yaw(_) | Mode::Augment { .. } => BackMode::Dark,
        }
    }
}

/// One line of the JSON-lines report. Every key is present on every line (`error` is `null` on
/// success), so a reader can rely on the schema: `input`, `outputs` (the files written, one per
/// `--augment` variant), `faces`, `coefficients` (per face, the estimated map: 9 × RGB, eq. 16),
/// `repair_share` (per face, the share of its skin pixels the §5.1 repair re-synthesized, the
/// largest over the variants; 0 where it did not run), `time_ms`, `skipped`, `error`.
#[derive(Serialize)]
struct ReportLine {
    input: String,
    outputs: Vec<String>,
    faces: usize,
    coefficients: Vec<[[f32; 3]; 9]>,
    repair_share: Vec<f32>,
    time_ms: f64,
    skipped: bool,
    error: Option<String>,
}

/// What a batch run did (the counts of [`execute`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Summary {
    /// Photos selected (after `--shard`).
    pub total: usize,
    /// Photos relit and written.
    pub written: usize,
    /// Photos that failed (reported in the report with their error).
    pub failed: usize,
    /// Photos skipped by `--skip-existing`.
    pub skipped: usize,
    /// Whether Ctrl-C stopped the run early.
    pub interrupted: bool,
    /// Where the report went.
    pub report: PathBuf,
}

/// Runs `relight batch`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let cancel = Arc::new(AtomicBool::new(false));
    {
        let cancel = cancel.clone();
        // Ctrl-C stops starting new photos; those in flight finish and are written whole
        // (each output is written to a temporary file and renamed).
        let _ = ctrlc::set_handler(move || {
            if cancel.swap(true, Ordering::SeqCst) {
                eprintln!("relight: still finishing the photos in flight");
            } else {
                eprintln!(
                    "relight: interrupted: finishing the photos in flight, starting no new ones"
                );
            }
        });
    }
    let s = execute(&args, &Relighter::new(), &cancel)?;
    eprintln!(
        "relight: {} of {} photos processed ({} failed, {} skipped){}; report in {}",
        s.written,
        s.total,
        s.failed,
        s.skipped,
        if s.interrupted { ", interrupted" } else { "" },
        s.report.display()
    );
    if s.interrupted {
        std::process::exit(130);
    }
    if s.failed > 0 {
        bail!("{} of {} photos failed (see the report)", s.failed, s.total);
    }
    Ok(())
}

/// The whole batch: collect the inputs, relight them in parallel on `args.jobs` threads (at most
/// that many photos in memory at once), append one report line per photo. Per-photo errors are
/// counted and reported, not returned; an `Err` means the batch could not start. `cancel` set
/// (by Ctrl-C) stops new photos from starting. `relight bench batch` times this same function.
pub fn execute(args: &Args, relighter: &Relighter, cancel: &AtomicBool) -> anyhow::Result<Summary> {
    let out_canon = std::fs::canonicalize(&args.output).ok();
    let mut items = collect(&args.inputs, args.manifest.as_deref(), out_canon.as_deref())?;
    if let Some(shard) = args.shard {
        items.retain(|it| shard.contains(&it.rel));
    }
    if items.is_empty() {
        bail!("no photos to process");
    }
    let mode = resolve_mode(args, relighter)?;
    let n_variants = match &mode {
        Mode::Augment { n, .. } => *n as usize,
        _ => 1,
    };
    if n_variants == 0 {
        bail!("--augment needs N >= 1");
    }
    std::fs::create_dir_all(&args.output)
        .with_context(|| format!("creating output folder {}", args.output.display()))?;
    let out_canon = std::fs::canonicalize(&args.output)
        .with_context(|| format!("resolving output folder {}", args.output.display()))?;
    let augment = matches!(mode, Mode::Augment { .. });
    let outputs_in = |dir: &Path, item: &Item| -> Vec<PathBuf> {
        (0..n_variants)
            .map(|k| output_path(dir, &item.rel, augment.then_some(k)))
            .collect()
    };
    let report_path = args
        .report
        .clone()
        .unwrap_or_else(|| args.output.join("report.jsonl"));
    refuse_overwriting_inputs(&items, &|it| outputs_in(&out_canon, it), &report_path)?;
    let report = OpenOptions::new()
        .create(true)
        .append(true)
        .open(&report_path)
        .with_context(|| format!("opening report {}", report_path.display()))?;
    let report = Mutex::new(std::io::BufWriter::new(report));

    let bar = if args.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        let b = indicatif::ProgressBar::new(items.len() as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:40} {pos}/{len} photos  {per_sec}  ETA {eta}  {msg}",
            )
            .expect("valid template"),
        );
        b
    };

    let jobs = args.jobs.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.max(1))
        .build()
        .context("starting worker threads")?;
    let failed = AtomicUsize::new(0);
    let skipped = AtomicUsize::new(0);
    let written = AtomicUsize::new(0);
    let analyze = AnalyzeOptions {
        back: args.back.unwrap_or(mode.default_back()),
        region: args.region,
        normals: args.normals,
        shadows: args.shadows,
        ..AnalyzeOptions::default()
    };
    let relight_opts = RelightOptions {
        repair: args.repair.into(),
        albedo_bound: args.albedo_bound.0,
        highlights: args.highlights == HighlightsArg::Relight,
        folds: args.folds == FoldsArg::Bound,
        ..RelightOptions::default()
    };
    let names = |v: &[PathBuf]| v.iter().map(|o| o.display().to_string()).collect();

    pool.install(|| {
        // One photo per task (`with_max_len(1)`): photos differ a lot in cost (faces, repair),
        // and a thread that finishes early takes the next one instead of idling.
        items.par_iter().with_max_len(1).for_each(|item| {
            if cancel.load(Ordering::SeqCst) {
                return;
            }
            let outputs = outputs_in(&args.output, item);
            let start = Instant::now();
            let mut line = ReportLine {
                input: item.path.display().to_string(),
                outputs: vec![],
                faces: 0,
                coefficients: vec![],
                repair_share: vec![],
                time_ms: 0.0,
                skipped: false,
                error: None,
            };
            if args.skip_existing && outputs.iter().all(|o| o.exists()) {
                skipped.fetch_add(1, Ordering::Relaxed);
                line.outputs = names(&outputs);
                line.skipped = true;
            } else {
                let mut done = Vec::new();
                let r = process(
                    relighter,
                    item,
                    &outputs,
                    &mode,
                    &analyze,
                    &relight_opts,
                    args,
                    &mut done,
                );
                line.time_ms = start.elapsed().as_secs_f64() * 1e3;
                line.outputs = names(&done);
                match r {
                    Ok(o) => {
                        written.fetch_add(1, Ordering::Relaxed);
                        line.faces = o.faces;
                        line.coefficients = o.coefficients;
                        line.repair_share = o.repair_share;
                    }
                    Err(e) => {
                        failed.fetch_add(1, Ordering::Relaxed);
                        let msg = e
                            .chain()
                            .map(|c| c.to_string())
                            .collect::<Vec<_>>()
                            .join(": ");
                        let text = format!("relight: {}: {msg}", item.path.display());
                        // A hidden bar (-q, or stderr not a terminal) drops `println`.
                        if bar.is_hidden() {
                            eprintln!("{text}");
                        } else {
                            bar.println(text);
                        }
                        line.error = Some(msg);
                    }
                }
            }
            if let Ok(json) = serde_json::to_string(&line) {
                let mut r = report.lock().unwrap_or_else(|p| p.into_inner());
                // One write and a flush per line: an interrupted run leaves whole lines only.
                let _ = writeln!(r, "{json}").and_then(|_| r.flush());
            }
            bar.inc(1);
        });
    });
    bar.finish_and_clear();
    Ok(Summary {
        total: items.len(),
        written: written.into_inner(),
        failed: failed.into_inner(),
        skipped: skipped.into_inner(),
        interrupted: cancel.load(Ordering::SeqCst),
        report: report_path,
    })
}

/// Refuses, before any work, a run whose outputs would land on one of its inputs (OUTDIR = the
/// input folder without `--augment`): the per-photo save refuses that too, but one clear error
/// beats a report full of them, and `--skip-existing` would otherwise "skip" every input.
fn refuse_overwriting_inputs(
    items: &[Item],
    canonical_outputs: &dyn Fn(&Item) -> Vec<PathBuf>,
    report: &Path,
) -> anyhow::Result<()> {
    let inputs: std::collections::HashSet<PathBuf> = items
        .iter()
        .filter_map(|it| std::fs::canonicalize(&it.path).ok())
        .collect();
    // The report is appended to: it must not be a photo of the batch either.
    if let Ok(r) = std::fs::canonicalize(report) {
        if inputs.contains(&r) {
            bail!(
                "the report {} is one of the inputs: choose another --report",
                report.display()
            );
        }
    }
    for item in items {
        // The outputs under the canonical OUTDIR (`rel` has no `..`); an existing output is
        // resolved again in case it is a symlink. The save's own check still catches hard links.
        for out in canonical_outputs(item) {
            let resolved = std::fs::canonicalize(&out).unwrap_or(out);
            if inputs.contains(&resolved) {
                bail!(
                    "the output {} would overwrite the input {}: choose another output folder",
                    resolved.display(),
                    item.path.display()
                );
            }
        }
    }
    Ok(())
}

/// OUTDIR/rel, with `-augKK` before the extension for augmentation variants.
fn output_path(outdir: &Path, rel: &Path, variant: Option<usize>) -> PathBuf {
    let out = outdir.join(rel);
    match variant {
        None => out,
        Some(k) => {
            let stem = out
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            let name = match out.extension() {
                Some(e) => format!("{stem}-aug{k:02}.{}", e.to_string_lossy()),
                None => format!("{stem}-aug{k:02}"),
            };
            out.with_file_name(name)
        }
    }
}

fn resolve_mode(args: &Args, relighter: &Relighter) -> anyhow::Result<Mode> {
    if let Some(light) = &args.light {
        let sh = relight::lighting::load_lighting(light)
            .with_context(|| format!("reading lighting {}", light.display()))?;
        return Ok(Mode::Light(sh));
    }
    if let Some(reference) = &args.from {
        let photo = LoadedPhoto::load(reference, None)?;
        let faces = relighter.analyze(
            &photo,
            &AnalyzeOptions {
                back: args.back.unwrap_or(BackMode::None),
                normals: args.normals,
                shadows: args.shadows,
                ..Default::default()
            },
        )?;
        let first = faces
            .first()
            .ok_or_else(|| relight::Error::NoFace(reference.display().to_string()))?;
        if faces.len() > 1 {
            eprintln!(
                "relight: {} has {} faces; copying the light of face 0 (the largest)",
                reference.display(),
                faces.len()
            );
        }
        return Ok(Mode::From(first.estimate.sh));
    }
    if let Some(yaw) = args.yaw {
        if !yaw.is_finite() {
            bail!("--yaw must be a finite number of degrees");
        }
        return Ok(Mode::Yaw(yaw));
    }
    if let Some(n) = args.augment {
        let mut envs = Vec::new();
        if let Some(dir) = &args.env_dir {
            for e in std::fs::read_dir(dir).with_context(|| format!("reading {}", dir.display()))? {
                let p = e?.path();
                let ext = p
                    .extension()
                    .and_then(|e| e.to_str())
                    .map(str::to_ascii_lowercase);
                if matches!(ext.as_deref(), Some("hdr") | Some("exr")) {
                    envs.push(p);
                }
            }
            envs.sort();
            if envs.is_empty() {
                bail!("{} holds no .hdr or .exr environment", dir.display());
            }
        }
        return Ok(Mode::Augment {
            n,
            augment: relight::augment::Augment {
                seed: args.seed,
                environments: envs,
            },
        });
    }
    bail!("say what to do: --light FILE, --from REF, --yaw DEG or --augment N")
}

/// What one photo gave, for its report line.
struct Outcome {
    faces: usize,
    coefficients: Vec<[[f32; 3]; 9]>,
    repair_share: Vec<f32>,
}

/// Loads, analyzes (eq. 16) and relights (eq. 8/13) one photo into its outputs; `written`
/// collects the outputs written (also when a later variant fails). With `--skip-existing` a
/// variant whose output exists is not redone (an interrupted `--augment` run resumes).
#[allow(clippy::too_many_arguments)]
fn process(
    relighter: &Relighter,
    item: &Item,
    outputs: &[PathBuf],
    mode: &Mode,
    analyze: &AnalyzeOptions,
    opts: &RelightOptions,
    args: &Args,
    written: &mut Vec<PathBuf>,
) -> anyhow::Result<Outcome> {
    let photo = LoadedPhoto::load(&item.path, None)?;
    let faces = relighter.analyze(&photo, analyze)?;
    if faces.is_empty() {
        return Err(relight::Error::NoFace(item.path.display().to_string()).into());
    }
    let coefficients: Vec<[[f32; 3]; 9]> = faces.iter().map(|f| f.estimate.sh.0).collect();
    let mut repair_share = vec![0.0f32; faces.len()];
    for (k, out) in outputs.iter().enumerate() {
        if args.skip_existing && out.exists() {
            written.push(out.clone());
            continue;
        }
        let targets: Vec<ShRgb> = faces
            .iter()
            .map(|f| target_for(f, mode, &item.rel, k))
            .collect::<anyhow::Result<_>>()?;
        let jobs = RelightJob::pairs(&faces, &targets);
        let relit = relight::relight_faces(&photo, &jobs, opts)?;
        for (share, f) in repair_share.iter_mut().zip(&relit.faces) {
            *share = share.max(f.repair.share_repaired);
        }
        if let Some(dir) = out.parent() {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        relight::save_like(&photo, &relit, out, args.force)?;
        written.push(out.clone());
    }
    Ok(Outcome {
        faces: faces.len(),
        coefficients,
        repair_share,
    })
}

fn target_for(
    face: &FaceAnalysis,
    mode: &Mode,
    rel: &Path,
    variant: usize,
) -> anyhow::Result<ShRgb> {
    Ok(match mode {
        Mode::Light(sh) => target::applied(face, sh, Intensity::Auto),
        Mode::From(sh) => target::transferred(face, sh, Keep::default()),
        Mode::Yaw(yaw) => target::rotated(&face.estimate, Rotation::new(*yaw, 0.0, 0.0)?),
        Mode::Augment { augment, .. } => {
            augment.target(face, rel.to_string_lossy().as_bytes(), variant)?
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_partition_the_inputs() {
        let names: Vec<PathBuf> = (0..500)
            .map(|i| PathBuf::from(format!("dir/photo{i}.jpg")))
            .collect();
        let n = 7;
        let mut counts = vec![0usize; n];
        for name in &names {
            let owners: Vec<u64> = (0..n as u64)
                .filter(|&i| {
                    Shard {
                        index: i,
                        count: n as u64,
                    }
                    .contains(name)
                })
                .collect();
            assert_eq!(
                owners.len(),
                1,
                "{} must be in exactly one shard",
                name.display()
            );
            counts[owners[0] as usize] += 1;
        }
        // Roughly balanced: every shard gets at least half its fair share.
        assert!(counts.iter().all(|&c| c > 500 / n / 2), "{counts:?}");
    }

    #[test]
    fn shard_flag_is_validated() {
        assert!("3/4".parse::<Shard>().is_ok());
        assert!("4/4".parse::<Shard>().is_err());
        assert!("0/0".parse::<Shard>().is_err());
        assert!("x".parse::<Shard>().is_err());
    }

    #[test]
    fn augment_outputs_are_named_per_variant() {
        let p = output_path(Path::new("out"), Path::new("a/b.jpg"), Some(3));
        assert_eq!(p, PathBuf::from("out/a/b-aug03.jpg"));
        assert_eq!(
            output_path(Path::new("out"), Path::new("a/b.jpg"), None),
            PathBuf::from("out/a/b.jpg")
        );
    }

    #[test]
    fn paths_outside_are_not_mirrored() {
        assert_eq!(
            relative_name(Path::new("/abs/x.png")),
            PathBuf::from("x.png")
        );
        assert_eq!(relative_name(Path::new("../x.png")), PathBuf::from("x.png"));
        assert_eq!(
            relative_name(Path::new("a/x.png")),
            PathBuf::from("a/x.png")
        );
    }
}
