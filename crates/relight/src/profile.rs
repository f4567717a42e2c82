//! Where a photo's time goes (issue 14): the wall time of each stage of the pipeline — decode, the
//! face models, the conversion to linear light (§6), eq. 16, the person matte and the head's
//! geometry, the ratio image of eq. 8 / 13 and its bounds, the §5.1 repair, the conversion back,
//! encode and write — recorded by the library's own code while a profile is taken, so the
//! profile is of the route a command runs, not of a copy of it.
//!
//! ```no_run
//! if let Some(profile) = relight::profile::Profile::start() {
//!     // … load, analyse, relight, save …
//!     eprint!("{}", profile.finish());
//! }
//! ```
//!
//! One profile at a time per process (the stages go to one global list: [`Profile::start`] is
//! `None` while another is being taken); stages that run on
//! other threads at the same time (the conversion to linear light beside the face models, the
//! faces of a batch) are recorded too, so their times overlap and need not add up to the total.
//! When no profile is being taken a stage costs one relaxed atomic load.

use std::fmt;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

static TAKING: AtomicBool = AtomicBool::new(false);
static STAGES: Mutex<Vec<(&'static str, Duration)>> = Mutex::new(Vec::new());

/// Runs `f`; while a profile is taken ([`Profile::start`]), records its wall time as stage
/// `name`.
pub fn stage<T>(name: &'static str, f: impl FnOnce() -> T) -> T {
    let _timer = Timer::new(name);
    f()
}

/// A stage timed from its making to its drop, for a stage that is a stretch of a function
/// rather than a call ([`stage`] otherwise): while a profile is taken its wall time is recorded
/// as `name` when it is dropped.
pub struct Timer {
    name: &'static str,
    started: Option<Instant>,
}

impl Timer {
    /// Starts timing stage `name` (nothing when no profile is being taken).
    pub fn new(name: &'static str) -> Timer {
        let started = TAKING.load(Ordering::Relaxed).then(Instant::now);
        Timer { name, started }
    }
}

impl Drop for Timer {
    fn drop(&mut self) {
        if let Some(t) = self.started {
            let took = t.elapsed();
            STAGES
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .push((self.name, took));
        }
    }
}

/// A profile being taken: from [`Profile::start`] to [`Profile::finish`].
pub struct Profile {
    started: Instant,
}

impl Profile {
    /// Starts recording every stage; `None` when a profile is being taken already (its stages
    /// are left alone).
    pub fn start() -> Option<Profile> {
        let mut stages = STAGES.lock().unwrap_or_else(|e| e.into_inner());
        if TAKING.swap(true, Ordering::Relaxed) {
            return None;
        }
        stages.clear();
        Some(Profile {
            started: Instant::now(),
        })
    }

    /// Stops recording; the stages, each name once in the order it first ran.
    pub fn finish(self) -> Report {
        TAKING.store(false, Ordering::Relaxed);
        let total = self.started.elapsed();
        let recorded = std::mem::take(&mut *STAGES.lock().unwrap_or_else(|e| e.into_inner()));
        let mut stages: Vec<StageTime> = Vec::new();
        for (name, took) in recorded {
            let ms = took.as_secs_f64() * 1e3;
            match stages.iter_mut().find(|s| s.name == name) {
                Some(s) => {
                    s.ms += ms;
                    s.runs += 1;
                }
                None => stages.push(StageTime { name, ms, runs: 1 }),
            }
        }
        Report {
            stages,
            total_ms: total.as_secs_f64() * 1e3,
        }
    }
}

/// One stage of a [`Report`].
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct StageTime {
    /// What ran ("decode", "estimate (eq. 16)", …).
    pub name: &'static str,
    /// Its wall milliseconds, summed over its runs.
    pub ms: f64,
    /// How many times it ran (once per face for the per-face stages).
    pub runs: usize,
}

/// A finished profile: each stage's wall time, and the whole's.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Report {
    /// The stages in the order they first ran.
    pub stages: Vec<StageTime>,
    /// Wall milliseconds from [`Profile::start`] to [`Profile::finish`].
    pub total_ms: f64,
}

impl fmt::Display for Report {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "where the time went (wall ms; stages that ran side by side overlap):"
        )?;
        let width = self.stages.iter().map(|s| s.name.chars().count()).max();
        let width = width.unwrap_or(0).max("total".len());
        for s in &self.stages {
            let runs = if s.runs > 1 {
                format!("  ({} runs)", s.runs)
            } else {
                String::new()
            };
            writeln!(f, "  {:<width$}  {:>8.1}{runs}", s.name, s.ms)?;
        }
        writeln!(f, "  {:<width$}  {:>8.1}", "total", self.total_ms)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Stages are recorded only while a profile is taken, summed by name in the order they first
    /// ran, and printed one a line with the total. (The profile is the process's: no other unit
    /// test of this crate runs a staged function; the integration tests are other processes.)
    #[test]
    fn stages_are_recorded_while_a_profile_is_taken() {
        let sleep = || std::thread::sleep(Duration::from_millis(5));
        stage("before", sleep);
        let p = Profile::start().expect("no other profile");
        assert!(
            Profile::start().is_none(),
            "a second profile at the same time"
        );
        stage("first", sleep);
        let v = stage("second", || 7);
        stage("first", sleep);
        let r = p.finish();
        stage("after", sleep);
        assert_eq!(v, 7);
        let names: Vec<_> = r.stages.iter().map(|s| (s.name, s.runs)).collect();
        assert_eq!(names, [("first", 2), ("second", 1)]);
        assert!(r.stages[0].ms >= 10.0 && r.total_ms >= r.stages[0].ms);
        let text = r.to_string();
        assert!(text.contains("first") && text.contains("(2 runs)") && text.contains("total"));
        assert_eq!(text.lines().count(), 4);
    }
}
