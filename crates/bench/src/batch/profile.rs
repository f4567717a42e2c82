//! The stage profile of the batch: where a photo's time goes in `relight batch` itself — the
//! stages `relight::profile` records in the library's code (decode, the conversion to linear
//! light, the face models, eq. 16, the person matte and the head's geometry, the ratio image of
//! eq. 8 with its bounds, the §5.1 repair, the conversion back, encode and write) over a pass of
//! the batch on one thread, per photo; and the process's CPU clock the rounds need.

use serde::Serialize;

/// One stage's mean wall time per photo.
#[derive(Serialize, Clone, Debug)]
pub struct Stage {
    /// Its name, as `relight --timings` prints it.
    pub stage: &'static str,
    /// Mean wall milliseconds per photo.
    pub wall_ms: f64,
    /// How many times it ran over the pass (once per face for the per-face stages).
    pub runs: usize,
}

/// The stage profile: the batch on one thread over `photos` photos.
#[derive(Serialize, Clone, Debug)]
pub struct Stages {
    /// Photos profiled.
    pub photos: usize,
    /// Each stage in the order it first ran.
    pub stages: Vec<Stage>,
    /// Mean wall milliseconds per photo of the whole pass (the stages need not add up to it:
    /// what no stage covers — reading the folder, the report — is in it too).
    pub total_ms: f64,
    /// Mean CPU milliseconds per photo of the process over the pass, if known.
    pub cpu_ms: Option<f64>,
}

impl Stages {
    /// The per-photo means of `report`, a profile of a one-thread pass over `photos` photos
    /// that took `cpu_s` seconds of the process's CPU.
    pub fn of(report: &relight::profile::Report, photos: usize, cpu_s: Option<f64>) -> Stages {
        let n = photos.max(1) as f64;
        Stages {
            photos,
            stages: report
                .stages
                .iter()
                .map(|s| Stage {
                    stage: s.name,
                    wall_ms: s.ms / n,
                    runs: s.runs,
                })
                .collect(),
            total_ms: report.total_ms / n,
            cpu_ms: cpu_s.map(|c| c * 1e3 / n),
        }
    }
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
