//! The batch benchmark: the throughput of the batch (each photo analyzed (eq. 16), relit by a
//! turn of its estimated environment (eq. 8), repaired where needed (§5.1) and written) on
//! ~1-megapixel JPEGs, against decoding and re-encoding the same photos in the same run with
//! the same loader, encoder, atomic save and threads; and, in [`profile`], where a photo's time
//! goes in the batch on one thread.
//!
//! The batch itself is the command-line tool's (`relight batch`), so [`round`] takes it as a
//! closure; everything else is here: the test photos ([`Corpus`]), the timed passes
//! ([`Pass`], [`Round`]), their summary ([`Rates`]) and the report ([`Report`]).

pub mod profile;

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context as _;
use relight::Limits;
use serde::Serialize;

pub use profile::{Stage, Stages};

/// The photos of `../shared/data/faces` the batch bench is made from: those with a face the
/// detector finds (einstein.jpg has none; takeo.ppm is 150×225 and would be mostly upscaling).
pub const SOURCES: &[&str] = &[
    "astronaut.png",
    "obama.jpg",
    "obama2.jpg",
    "obama3.jpg",
    "biden.jpg",
    "kodim04.png",
    "kodim15.png",
    "kodim18.png",
];

/// The targets of issue 6: photos per second of the batch, and its rate against decode+encode.
pub const TARGET_PER_S: f64 = 10.0;
/// See [`TARGET_PER_S`].
pub const TARGET_RATIO: f64 = 0.5;

/// The cores of this machine (1 when unknown).
pub fn cores() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}

/// The work folder: removed on drop unless the user named it.
pub struct WorkDir {
    path: PathBuf,
    keep: bool,
}

impl WorkDir {
    /// `named` (which must not exist; kept), or a fresh folder in the system's temporary folder,
    /// removed on drop.
    pub fn new(named: Option<&Path>) -> anyhow::Result<WorkDir> {
        if let Some(w) = named {
            std::fs::create_dir(w).with_context(|| {
                format!("creating work folder {} (must not exist)", w.display())
            })?;
            return Ok(WorkDir {
                path: w.to_path_buf(),
                keep: true,
            });
        }
        let stamp = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0);
        let p = std::env::temp_dir().join(format!(
            "relight-bench-batch-{}-{stamp}",
            std::process::id()
        ));
        std::fs::create_dir(&p).with_context(|| format!("creating {}", p.display()))?;
        Ok(WorkDir {
            path: p,
            keep: false,
        })
    }

    /// The folder.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for WorkDir {
    fn drop(&mut self) {
        if !self.keep {
            let _ = std::fs::remove_dir_all(&self.path);
        }
    }
}

/// The test photos: each source resized to about the megapixels asked for and written as a
/// JPEG (quality 90, like a camera's), then copied to fill the count asked for.
pub struct Corpus {
    /// The photos, `NNNN-STEM.jpg`.
    pub files: Vec<PathBuf>,
    /// The mean size of the sources as made, megapixels.
    pub megapixels_mean: f64,
    /// Each source as made: `STEM W×H`.
    pub sources: Vec<String>,
}

impl Corpus {
    /// Makes `photos` test photos of about `megapixels` in `dir` from [`SOURCES`] in `faces`.
    pub fn make(
        faces: &Path,
        megapixels: f64,
        photos: usize,
        dir: &Path,
    ) -> anyhow::Result<Corpus> {
        let mut made = Vec::new();
        for name in SOURCES {
            let (w, h, bytes) = source_jpeg(&faces.join(name), megapixels)?;
            made.push((name.rsplit_once('.').map_or(*name, |p| p.0), w, h, bytes));
        }
        let mut files = Vec::new();
        for i in 0..photos {
            let (stem, _, _, bytes) = &made[i % made.len()];
            let p = dir.join(format!("{i:04}-{stem}.jpg"));
            std::fs::write(&p, bytes).with_context(|| format!("writing {}", p.display()))?;
            files.push(p);
        }
        let megapixels_mean = made
            .iter()
            .map(|m| f64::from(m.1) * f64::from(m.2))
            .sum::<f64>()
            / made.len() as f64
            / 1e6;
        let sources = made
            .iter()
            .map(|m| format!("{} {}×{}", m.0, m.1, m.2))
            .collect();
        Ok(Corpus {
            files,
            megapixels_mean,
            sources,
        })
    }
}

/// One source photo resized to about `megapixels` (aspect ratio kept), as JPEG bytes of
/// quality 90, with its new width and height.
fn source_jpeg(src: &Path, megapixels: f64) -> anyhow::Result<(u32, u32, Vec<u8>)> {
    let photo = relight_photo::load(src, &Limits::default())
        .with_context(|| format!("the bench needs {} (see --faces)", src.display()))?;
    let rgb = photo.to_rgb8();
    let (w, h) = rgb.dimensions();
    let s = (megapixels * 1e6 / (f64::from(w) * f64::from(h))).sqrt();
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
    Ok((nw, nh, bytes))
}

/// One timed pass: wall seconds and the process's CPU seconds (all threads), if known.
#[derive(Clone, Copy, Debug)]
pub struct Pass {
    /// Wall-clock seconds.
    pub wall_s: f64,
    /// CPU seconds of the whole process during the pass.
    pub cpu_s: Option<f64>,
}

impl Pass {
    /// Runs `f` and times it.
    pub fn time(f: impl FnOnce() -> anyhow::Result<()>) -> anyhow::Result<Pass> {
        let cpu0 = profile::process_cpu_s();
        let t = Instant::now();
        f()?;
        let wall_s = t.elapsed().as_secs_f64();
        let cpu_s = profile::process_cpu_s().zip(cpu0).map(|(x, y)| x - y);
        Ok(Pass { wall_s, cpu_s })
    }
}

/// Decodes every file and re-encodes it into `out` (the same loader, encoder and quality and
/// the same atomic save as the batch), on the threads of `pool`.
pub fn decode_encode(
    pool: &rayon::ThreadPool,
    files: &[PathBuf],
    out: &Path,
) -> anyhow::Result<()> {
    pool.install(|| {
        use rayon::prelude::*;
        files
            .par_iter()
            .with_max_len(1)
            .try_for_each(|f| -> anyhow::Result<()> {
                let photo = relight_photo::load(f, &Limits::default())?;
                let out = out.join(f.file_name().expect("a file name"));
                relight_photo::save(
                    &photo.image,
                    &out,
                    &relight_photo::SaveOptions::like(&photo),
                )?;
                Ok(())
            })
    })
}

/// One round: the decode+encode pass, then the batch pass, over the same photos.
#[derive(Serialize, Clone, Debug)]
pub struct Round {
    /// Seconds of the decode+encode pass.
    pub decode_encode_s: f64,
    /// Its photos per second.
    pub decode_encode_per_s: f64,
    /// Seconds of the batch pass.
    pub batch_s: f64,
    /// Its photos per second.
    pub batch_per_s: f64,
    /// batch_per_s / decode_encode_per_s.
    pub ratio: f64,
    /// CPU seconds of the process (all threads) during each pass; on a shared machine the
    /// photos per CPU second say what the code costs, apart from the other users' load.
    pub decode_encode_cpu_s: Option<f64>,
    /// See `decode_encode_cpu_s`.
    pub batch_cpu_s: Option<f64>,
}

/// Runs round `r` in `work` over `files`: (a) [`decode_encode`] on `pool`, then (b) `batch`,
/// called with the folder to write into and the report file to write; removes both outputs
/// after (to keep the disk use of long runs flat).
pub fn round(
    work: &Path,
    r: usize,
    pool: &rayon::ThreadPool,
    files: &[PathBuf],
    batch: impl FnOnce(&Path, &Path) -> anyhow::Result<()>,
) -> anyhow::Result<Round> {
    let out_a = work.join(format!("copy-{r}"));
    std::fs::create_dir(&out_a)?;
    let a = Pass::time(|| decode_encode(pool, files, &out_a))?;
    let out_b = work.join(format!("relit-{r}"));
    let report = work.join(format!("report-{r}.jsonl"));
    let b = Pass::time(|| batch(&out_b, &report))?;
    let _ = std::fs::remove_dir_all(&out_a);
    let _ = std::fs::remove_dir_all(&out_b);
    let n = files.len() as f64;
    Ok(Round {
        decode_encode_s: a.wall_s,
        decode_encode_per_s: n / a.wall_s,
        batch_s: b.wall_s,
        batch_per_s: n / b.wall_s,
        ratio: a.wall_s / b.wall_s,
        decode_encode_cpu_s: a.cpu_s,
        batch_cpu_s: b.cpu_s,
    })
}

/// The rounds together.
#[derive(Clone, Copy, Debug)]
pub struct Rates {
    /// The best decode+encode photos per second of any round.
    pub best_decode_encode_per_s: f64,
    /// The best batch photos per second of any round.
    pub best_batch_per_s: f64,
    /// The median of the rounds' batch / decode+encode rate ratios.
    pub median_ratio: f64,
    /// The median of the rounds' ratios by CPU time, if known.
    pub cpu_ratio: Option<f64>,
    /// The best batch photos per CPU second of any round (NaN when unknown).
    pub batch_per_cpu_s: f64,
}

impl Rates {
    /// The summary of `rounds` (at least one) of `photos` photos each.
    pub fn of(rounds: &[Round], photos: usize) -> Rates {
        let best_decode_encode_per_s = rounds
            .iter()
            .map(|r| r.decode_encode_per_s)
            .fold(0.0, f64::max);
        let best_batch_per_s = rounds.iter().map(|r| r.batch_per_s).fold(0.0, f64::max);
        let mut ratios: Vec<f64> = rounds.iter().map(|r| r.ratio).collect();
        ratios.sort_by(f64::total_cmp);
        let mut cpu_ratios: Vec<f64> = rounds
            .iter()
            .filter_map(|r| Some(r.decode_encode_cpu_s? / r.batch_cpu_s?))
            .collect();
        cpu_ratios.sort_by(f64::total_cmp);
        Rates {
            best_decode_encode_per_s,
            best_batch_per_s,
            median_ratio: ratios[ratios.len() / 2],
            cpu_ratio: cpu_ratios.get(cpu_ratios.len() / 2).copied(),
            batch_per_cpu_s: rounds
                .iter()
                .filter_map(|r| Some(photos as f64 / r.batch_cpu_s?))
                .fold(f64::NAN, f64::max),
        }
    }

    /// The best batch rate over the best decode+encode rate.
    pub fn best_to_best(&self) -> f64 {
        self.best_batch_per_s / self.best_decode_encode_per_s
    }
}

/// What `relight bench batch --json` writes.
pub struct Report<'a> {
    /// The test photos.
    pub corpus: &'a Corpus,
    /// Threads of the passes.
    pub jobs: usize,
    /// The batch's turn, degrees.
    pub yaw: f32,
    /// The §5.1 repair mode (`auto`, `on`, `off`).
    pub repair: String,
    /// Seconds to load the face models.
    pub model_load_s: f64,
    /// Every round.
    pub rounds: &'a [Round],
    /// Their summary.
    pub rates: Rates,
    /// The one-thread stage profile, if run.
    pub stages: Option<&'a Stages>,
}

impl Report<'_> {
    /// The report as JSON (keys in alphabetical order, nested ones too).
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "photos": self.corpus.files.len(),
            "megapixels_mean": self.corpus.megapixels_mean,
            "sources": self.corpus.sources,
            "jobs": self.jobs,
            "cores": cores(),
            "yaw": self.yaw,
            "repair": self.repair,
            "model_load_s": self.model_load_s,
            "rounds": self.rounds,
            "best_decode_encode_per_s": self.rates.best_decode_encode_per_s,
            "best_batch_per_s": self.rates.best_batch_per_s,
            "ratio_best_to_best": self.rates.best_to_best(),
            "ratio_median_per_round": self.rates.median_ratio,
            "batch_photos_per_cpu_s": self.rates.batch_per_cpu_s,
            "ratio_by_cpu_median_per_round": self.rates.cpu_ratio,
            "targets": {"batch_per_s": TARGET_PER_S, "ratio": TARGET_RATIO},
            "stages_ms_per_photo_one_thread": self.stages,
        })
    }
}
