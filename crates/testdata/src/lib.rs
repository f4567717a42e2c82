//! # relight-testdata: the tests' one way to the reference data
//!
//! Tests, benchmarks and examples read two kinds of data:
//!
//! - data committed to this repository (`data/astronaut.png`, the CC0 maps, models): always there,
//!   found with [`repo`];
//! - the reference data in `../shared` beside the repository, or in `$RELIGHT_SHARED` (Extended
//!   Yale B, the head scan, photos that may not be redistributed), found with [`shared`]. Someone
//!   who clones the repository from its public home has no such folder: a test that needs it then
//!   prints one line saying it was skipped and why, and returns. Where `RELIGHT_REQUIRE_SHARED` is
//!   set (CI sets it), a missing file is an error instead, so that a run can never pass by skipping.
//!
//! No equation of the paper here: this is plumbing.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod headscan;

use std::path::{Path, PathBuf};

/// The repository's root folder.
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A file committed to this repository, by its path from the repository's root. Panics, naming
/// the path, when it is missing (a committed file is always there).
pub fn repo(rel: &str) -> PathBuf {
    let p = repo_root().join(rel);
    assert!(p.exists(), "missing committed test data {}", p.display());
    p
}

/// The reference-data folder: `$RELIGHT_SHARED`, else `../shared` beside the repository. It may
/// not exist; [`shared`] decides what a missing file means.
pub fn shared_root() -> PathBuf {
    std::env::var_os("RELIGHT_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo_root().join("../shared"))
}

/// Whether a missing reference file is an error (`RELIGHT_REQUIRE_SHARED` set to anything but
/// `0` or the empty string) rather than a reason to skip.
pub fn shared_required() -> bool {
    std::env::var("RELIGHT_REQUIRE_SHARED").is_ok_and(|v| !v.is_empty() && v != "0")
}

/// Whether the tests of the ONNX Runtime backend can run: `RELIGHT_ORT_DYLIB` (the path of
/// `libonnxruntime.so`) is set. When it is not: with `RELIGHT_REQUIRE_SHARED` set (CI, whose
/// scripts/ci-ort.sh installs the PyPI `onnxruntime` wheel for it) this panics; otherwise it
/// prints one line on stderr saying the test is skipped and returns `false`.
pub fn ort_library_given() -> bool {
    if std::env::var_os("RELIGHT_ORT_DYLIB").is_some() {
        return true;
    }
    assert!(
        !shared_required(),
        "RELIGHT_ORT_DYLIB is not set (CI runs this test with the onnxruntime wheel's library)"
    );
    eprintln!("skipped: set RELIGHT_ORT_DYLIB to libonnxruntime's path to run it");
    false
}

/// A file or folder of the reference data, by its path inside `shared/` (e.g.
/// `"data/yale-b"`). `Some(path)` when it is there. When it is not: with
/// `RELIGHT_REQUIRE_SHARED` set this panics, naming the path; otherwise it prints one line on
/// stderr saying the test is skipped and returns `None`, and the test returns early:
///
/// ```no_run
/// let Some(yale) = relight_testdata::shared("data/yale-b") else { return };
/// ```
pub fn shared(rel: &str) -> Option<PathBuf> {
    let p = shared_root().join(rel);
    if p.exists() {
        return Some(p);
    }
    if shared_required() {
        panic!(
            "missing reference data {} (RELIGHT_REQUIRE_SHARED is set; set RELIGHT_SHARED to the shared/ folder)",
            p.display()
        );
    }
    eprintln!(
        "skipped: needs the reference data {} (set RELIGHT_SHARED to the shared/ folder to run it)",
        p.display()
    );
    None
}

/// A portrait of the reference data's `data/faces` by its file name (e.g. `"obama.jpg"`), as
/// [`shared`] finds it. `astronaut.png` is committed as `data/astronaut.png` (the same bytes), so
/// that one is always there and comes from the repository.
pub fn face_photo(name: &str) -> Option<PathBuf> {
    if name == "astronaut.png" {
        return Some(repo("data/astronaut.png"));
    }
    shared(&format!("data/faces/{name}"))
}

/// The bytes of a reference file, as [`shared`] finds it (`None`: skipped). Panics when the
/// file exists but cannot be read.
pub fn shared_bytes(rel: &str) -> Option<Vec<u8>> {
    let p = shared(rel)?;
    Some(std::fs::read(&p).unwrap_or_else(|e| panic!("cannot read {}: {e}", p.display())))
}
