//! The stage profile of the batch: each stage of the per-photo work timed on its own on one
//! thread — decode, conversion to linear, detection, the mesh, rasterization, the estimate
//! (eq. 16), the ratio image (eq. 8), the repair (§5.1), conversion back, encode, write — in
//! wall time and the thread's CPU time, with the clock helpers both need.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context as _;
use relight::{
    estimate_face, BackMode, EstimateOptions, FaceAnalysis, Geometry, Limits, LoadedPhoto,
    RelightJob, RelightOptions, Relit, RepairMode, Rotation,
};
use relight_face::raster::{rasterize, RasterOptions};
use relight_face::{Face, FaceFinder};
use serde::Serialize;

/// The stages of the per-photo work, in order (see [`stage_profile`]).
pub const STAGES: [&str; 12] = [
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
#[derive(Serialize, Clone, Debug)]
pub struct Stage {
    /// Its name, from [`STAGES`].
    pub stage: &'static str,
    /// Mean wall milliseconds per photo.
    pub wall_ms: f64,
    /// Mean CPU milliseconds per photo of the thread, if known.
    pub cpu_ms: Option<f64>,
}

/// The stage profile.
#[derive(Serialize, Clone, Debug)]
pub struct Stages {
    /// Photos profiled.
    pub photos: usize,
    /// Faces found on them.
    pub faces: usize,
    /// Each stage of [`STAGES`], in order.
    pub stages: Vec<Stage>,
}

/// CPU time of the calling thread in ms (Linux: /proc/thread-self/schedstat), if known.
pub fn thread_cpu_ms() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = text.split_whitespace().next()?.parse().ok()?;
    Some(ns / 1e6)
}

/// CPU time of the whole process (all threads, user + system) in seconds (Linux: /proc/self/stat,
/// in clock ticks of 1/100 s), if known.
pub fn process_cpu_s() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the command name, which is in parentheses and may hold spaces: the 3rd field
    // (state) comes first, so utime (14th) and stime (15th) are at 11 and 12.
    let rest = &text[text.rfind(')')? + 1..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

/// Wall and thread-CPU clocks started together.
pub struct Clock {
    wall: Instant,
    cpu: Option<f64>,
}

impl Clock {
    /// Starts both clocks.
    pub fn start() -> Clock {
        Clock {
            cpu: thread_cpu_ms(),
            wall: Instant::now(),
        }
    }

    /// (wall ms, CPU ms) since the start; CPU NaN when unknown.
    pub fn ms(&self) -> [f64; 2] {
        let wall = self.wall.elapsed().as_secs_f64() * 1e3;
        let cpu = match (self.cpu, thread_cpu_ms()) {
            (Some(a), Some(b)) => b - a,
            _ => f64::NAN,
        };
        [wall, cpu]
    }
}

/// Runs `f` and adds its (wall ms, CPU ms) to `acc`.
fn timed<T>(acc: &mut [f64; 2], f: impl FnOnce() -> T) -> T {
    let c = Clock::start();
    let out = f();
    add(acc, c.ms());
    out
}

fn add(acc: &mut [f64; 2], v: [f64; 2]) {
    acc[0] += v[0];
    acc[1] += v[1];
}

/// The part of `whole` that `part` does not account for, never below 0.
fn beyond(whole: [f64; 2], part: [f64; 2]) -> [f64; 2] {
    [(whole[0] - part[0]).max(0.0), (whole[1] - part[1]).max(0.0)]
}

/// Each stage of the batch's per-photo work, timed on its own on a one-thread pool (so the
/// stages' inner parallelism stays on this thread and its CPU clock sees all of it); the relit
/// photos are written to `out` (created here; it must not exist). Mirrors the batch step by step: load, analyze (detect, mesh,
/// raster, estimate), relight by `yaw` degrees (ratio, then repair), save. Detection is run
/// once more on its own to split it from the mesh.
pub fn stage_profile(
    files: &[PathBuf],
    out: &Path,
    yaw: f32,
    repair: RepairMode,
) -> anyhow::Result<Stages> {
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .context("starting the profile thread")?;
    std::fs::create_dir(out)?;
    one.install(|| -> anyhow::Result<Stages> {
        let mut profile = Profile {
            finder: FaceFinder::new()?,
            rotation: Rotation::new(yaw, 0.0, 0.0)?,
            repair,
            acc: [[0.0; 2]; STAGES.len()],
            faces: 0,
        };
        for f in files {
            profile.photo(f, out)?;
        }
        Ok(profile.finish(files.len()))
    })
}

/// The profile's sums so far, per stage of [`STAGES`].
struct Profile {
    finder: FaceFinder,
    rotation: Rotation,
    repair: RepairMode,
    acc: [[f64; 2]; STAGES.len()],
    faces: usize,
}

impl Profile {
    /// One photo through every stage.
    fn photo(&mut self, file: &Path, out: &Path) -> anyhow::Result<()> {
        let photo = self.decode(file)?;
        let analyses = self.analyze(&photo)?;
        self.faces += analyses.len();
        let relit = self.relight(&photo, &analyses)?;
        self.save(
            &photo,
            &relit,
            &out.join(file.file_name().expect("a file name")),
        )
    }

    /// Stages 0–1: the JPEG decode, then the conversion to linear.
    fn decode(&mut self, file: &Path) -> anyhow::Result<LoadedPhoto> {
        let photo = timed(&mut self.acc[0], || {
            relight_photo::load(file, &Limits::default())
        })?;
        Ok(timed(&mut self.acc[1], || {
            LoadedPhoto::from_photo(photo, None)
        }))
    }

    /// Stages 2–6: the RGB8 copy the detector reads, detection, the mesh, and per face the
    /// rasterized maps and the estimate.
    fn analyze(&mut self, lp: &LoadedPhoto) -> anyhow::Result<Vec<FaceAnalysis>> {
        let rgb = timed(&mut self.acc[2], || lp.photo.to_rgb8());
        let faces = self.find_faces(&rgb)?;
        let (w, h) = (lp.photo.width(), lp.photo.height());
        let eopts = EstimateOptions {
            back: BackMode::Dark,
            ..EstimateOptions::default()
        };
        let mut analyses = Vec::new();
        for face in faces {
            let maps = timed(&mut self.acc[5], || {
                rasterize(&face, w, h, &RasterOptions::default())
            });
            let geometry = Geometry { face, maps };
            analyses.push(timed(&mut self.acc[6], || {
                estimate_face(lp, &geometry, &eopts)
            })?);
        }
        Ok(analyses)
    }

    /// Stages 3–4: detection alone, then `find_faces` (detection + mesh + refinement, + the
    /// padded retries of tight crops), whose excess over detection is the mesh's.
    fn find_faces(&mut self, rgb: &image::RgbImage) -> anyhow::Result<Vec<Face>> {
        let c = Clock::start();
        let _ = self.finder.detect(rgb)?;
        let detect = c.ms();
        let c = Clock::start();
        let faces = self.finder.find_faces(rgb)?;
        let find = c.ms();
        add(&mut self.acc[3], detect);
        add(&mut self.acc[4], beyond(find, detect));
        Ok(faces)
    }

    /// Stages 7–8: the relight without repair (the ratio image), then with it; the repair's
    /// share is the difference.
    fn relight(&mut self, lp: &LoadedPhoto, analyses: &[FaceAnalysis]) -> anyhow::Result<Relit> {
        let jobs: Vec<RelightJob> = analyses
            .iter()
            .map(|a| RelightJob {
                analysis: a,
                target: relight::target::rotated(&a.estimate, self.rotation),
            })
            .collect();
        let with = |repair| RelightOptions {
            repair,
            ..RelightOptions::default()
        };
        let c = Clock::start();
        let _ = relight::relight_faces(lp, &jobs, &with(RepairMode::Off))?;
        let ratio = c.ms();
        let c = Clock::start();
        let relit = relight::relight_faces(lp, &jobs, &with(self.repair))?;
        let full = c.ms();
        add(&mut self.acc[7], ratio);
        add(&mut self.acc[8], beyond(full, ratio));
        Ok(relit)
    }

    /// Stages 9–11: the conversion from linear, the JPEG encode, the write with fsync.
    fn save(&mut self, lp: &LoadedPhoto, relit: &Relit, out: &Path) -> anyhow::Result<()> {
        let img = timed(&mut self.acc[9], || lp.encode(relit))?;
        let bytes = timed(&mut self.acc[10], || {
            relight_photo::encode_to_vec(
                &img,
                relight_photo::ImageFormat::Jpeg,
                &relight_photo::SaveOptions::like(&lp.photo),
            )
        })?;
        timed(&mut self.acc[11], || -> std::io::Result<()> {
            let mut file = std::fs::File::create(out)?;
            std::io::Write::write_all(&mut file, &bytes)?;
            file.sync_all()
        })?;
        Ok(())
    }

    /// The means per photo over `photos` photos.
    fn finish(self, photos: usize) -> Stages {
        let n = photos.max(1) as f64;
        Stages {
            photos,
            faces: self.faces,
            stages: STAGES
                .iter()
                .zip(self.acc)
                .map(|(name, [wall, cpu])| Stage {
                    stage: name,
                    wall_ms: wall / n,
                    cpu_ms: cpu.is_finite().then_some(cpu / n),
                })
                .collect(),
        }
    }
}
