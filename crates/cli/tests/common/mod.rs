//! What the tests of the real `relight` binary share (as ripgrep's tests/util.rs): running it in
//! a folder, reading what it said, and the photos they start from. The child inherits this
//! process's environment, `RELIGHT_SHARED` and `RELIGHT_REQUIRE_SHARED` included.
#![allow(dead_code)] // each test file uses part of it

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The `relight` binary, to be run in `dir`, without backtraces.
pub fn relight_cmd(dir: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_relight"));
    c.current_dir(dir).env("RUST_BACKTRACE", "0");
    c
}

/// Runs `relight ARGS` in `dir` to its end.
pub fn relight(dir: &Path, args: &[&str]) -> Output {
    relight_cmd(dir)
        .args(args)
        .output()
        .expect("the relight binary runs")
}

/// What the run wrote on stderr.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Exit code 0.
#[track_caller]
pub fn assert_ok(o: &Output) {
    assert_eq!(o.status.code(), Some(0), "stderr: {}", stderr(o));
}

/// The committed astronaut.png (the same bytes as the reference data's): always there.
pub fn astronaut() -> PathBuf {
    relight_testdata::repo("data/astronaut.png")
}

/// A uniform grey PNG (a photo without a face) of `w`×`h` as `dir/name`.
pub fn blank_png(dir: &Path, name: &str, w: u32, h: u32) {
    image::RgbImage::from_pixel(w, h, image::Rgb([128, 128, 128]))
        .save(dir.join(name))
        .unwrap();
}
