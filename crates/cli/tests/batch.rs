//! `relight batch` run as the real binary in a temporary folder, on real photos from
//! ../shared/data/faces (astronaut.png, obama.jpg) plus a broken file and a photo without a
//! face: folder, glob and @manifest inputs; one JSON-lines report line per input with the stable
//! keys; per-photo errors reported while the others are written, and a non-zero exit;
//! `--skip-existing`; `--shard I/N`; inputs never overwritten; `--augment N --seed S`
//! deterministic. astronaut.png is the committed data/astronaut.png; the tests that need more
//! (obama.jpg, the bench's photos) read ../shared (or $RELIGHT_SHARED) and are skipped without it.

mod common;

use common::{assert_ok, astronaut, blank_png, relight, relight_cmd, stderr};
use relight_testdata::face_photo;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use serde_json::Value;

/// The keys every report line has, in every case (success, error, skipped).
const KEYS: [&str; 8] = [
    "input",
    "outputs",
    "faces",
    "coefficients",
    "repair_share",
    "time_ms",
    "skipped",
    "error",
];

/// The report's lines, each checked for the stable schema.
#[track_caller]
fn report(path: &Path) -> Vec<Value> {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("reading report {}: {e}", path.display()));
    text.lines()
        .map(|l| {
            let v: Value = serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: line {l:?}"));
            let obj = v.as_object().expect("a JSON object per line");
            let keys: BTreeSet<&str> = obj.keys().map(String::as_str).collect();
            assert_eq!(keys, KEYS.into_iter().collect(), "keys of {l}");
            assert!(v["input"].is_string() && v["outputs"].is_array(), "{l}");
            assert!(v["faces"].is_u64() && v["time_ms"].is_number(), "{l}");
            assert!(v["skipped"].is_boolean(), "{l}");
            assert!(v["error"].is_null() || v["error"].is_string(), "{l}");
            v
        })
        .collect()
}

/// The inputs of a report's lines, in its order.
fn inputs(lines: &[Value]) -> Vec<String> {
    lines
        .iter()
        .map(|l| l["input"].as_str().unwrap().to_string())
        .collect()
}

/// The line whose input ends with `name`.
#[track_caller]
fn line_for<'a>(lines: &'a [Value], name: &str) -> &'a Value {
    let found: Vec<&Value> = lines
        .iter()
        .filter(|l| l["input"].as_str().unwrap().ends_with(name))
        .collect();
    assert_eq!(found.len(), 1, "one report line for {name}: {lines:?}");
    found[0]
}

/// A successful line: no error, at least one face, 9 RGB coefficients per face, finite, a
/// repair share per face in [0, 1], and its outputs exist.
#[track_caller]
fn assert_relit(line: &Value, dir: &Path, n_outputs: usize) {
    assert!(line["error"].is_null(), "{line}");
    assert_eq!(line["skipped"], false, "{line}");
    let faces = line["faces"].as_u64().unwrap() as usize;
    assert!(faces >= 1, "{line}");
    let coef = line["coefficients"].as_array().unwrap();
    assert_eq!(coef.len(), faces, "{line}");
    for c in coef {
        let rows = c.as_array().unwrap();
        assert_eq!(rows.len(), 9, "{line}");
        for rgb in rows {
            let rgb = rgb.as_array().unwrap();
            assert_eq!(rgb.len(), 3);
            assert!(
                rgb.iter().all(|v| v.as_f64().unwrap().is_finite()),
                "{line}"
            );
        }
        // The constant term is the face's mean light: positive on a lit photo.
        assert!(rows[0][1].as_f64().unwrap() > 0.0, "{line}");
    }
    let shares = line["repair_share"].as_array().unwrap();
    assert_eq!(shares.len(), faces, "{line}");
    assert!(shares
        .iter()
        .all(|s| (0.0..=1.0).contains(&s.as_f64().unwrap())));
    assert!(line["time_ms"].as_f64().unwrap() > 0.0, "{line}");
    let outs = line["outputs"].as_array().unwrap();
    assert_eq!(outs.len(), n_outputs, "{line}");
    for o in outs {
        let p = dir.join(o.as_str().unwrap());
        assert!(p.is_file(), "output {} of {line} exists", p.display());
    }
}

#[track_caller]
fn assert_failed(line: &Value, needle: &str) {
    let e = line["error"]
        .as_str()
        .unwrap_or_else(|| panic!("an error in {line}"));
    assert!(e.contains(needle), "error {e:?} should mention {needle:?}");
    assert_eq!(line["outputs"].as_array().unwrap().len(), 0, "{line}");
    assert_eq!(line["faces"], 0, "{line}");
}

/// `t/in/`: astronaut.png, sub/obama.jpg, broken.jpg (not a JPEG), blank.png (no face), and a
/// manifest list.txt naming the two photos. `None` (skipped) without the reference data's
/// obama.jpg.
fn setup(t: &Path) -> Option<PathBuf> {
    let obama = face_photo("obama.jpg")?;
    let input = t.join("in");
    std::fs::create_dir_all(input.join("sub")).unwrap();
    std::fs::copy(astronaut(), input.join("astronaut.png")).unwrap();
    std::fs::copy(obama, input.join("sub/obama.jpg")).unwrap();
    std::fs::write(
        input.join("broken.jpg"),
        b"\xff\xd8\xff\xe0 not a jpeg at all",
    )
    .unwrap();
    blank_png(&input, "blank.png", 160, 120);
    std::fs::write(
        input.join("list.txt"),
        "# the two photos\nastronaut.png\n\nsub/obama.jpg  # a comment\n",
    )
    .unwrap();
    Some(input)
}

/// Every file under `dir` with its bytes.
fn snapshot(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut v = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let bytes = std::fs::read(&p).unwrap();
                v.push((p, bytes));
            }
        }
    }
    v.sort();
    v
}

#[test]
fn folder_batch_writes_the_photos_and_reports_the_bad_ones() {
    let t = tempfile::tempdir().unwrap();
    let Some(input) = setup(t.path()) else { return };
    let before = snapshot(&input);
    let o = relight(t.path(), &["batch", "in", "--yaw", "30", "-o", "out", "-q"]);
    let e = stderr(&o);
    // Some photos failed: the exit code says so, the others are written anyway.
    assert_eq!(o.status.code(), Some(1), "stderr: {e}");
    assert!(e.contains("2 of 4 photos failed"), "stderr: {e}");
    assert!(e.contains("broken.jpg") && e.contains("blank.png"), "{e}");
    assert!(!e.contains("panicked"), "{e}");

    let lines = report(&t.path().join("out/report.jsonl"));
    assert_eq!(lines.len(), 4, "one line per input: {lines:?}");
    assert_relit(line_for(&lines, "astronaut.png"), t.path(), 1);
    assert_relit(line_for(&lines, "obama.jpg"), t.path(), 1);
    assert_failed(line_for(&lines, "broken.jpg"), "broken.jpg");
    assert_failed(line_for(&lines, "blank.png"), "no face");

    // Outputs mirror the folder and keep each photo's format and size; they are relit.
    for rel in ["astronaut.png", "sub/obama.jpg"] {
        let out = t.path().join("out").join(rel);
        let a = image::open(&out).unwrap().to_rgb8();
        let b = image::open(input.join(rel)).unwrap().to_rgb8();
        assert_eq!(a.dimensions(), b.dimensions(), "{rel}");
        let changed = a.pixels().zip(b.pixels()).filter(|(x, y)| x != y).count();
        assert!(
            changed > 1000,
            "{rel}: only {changed} pixels changed by a 30° turn of the light"
        );
    }
    assert_eq!(
        image::ImageFormat::from_path(t.path().join("out/sub/obama.jpg")).unwrap(),
        image::ImageFormat::Jpeg
    );
    assert!(!t.path().join("out/broken.jpg").exists());
    assert!(!t.path().join("out/blank.png").exists());
    // No temporary or partial file is left, and the inputs are untouched.
    let left: Vec<String> = snapshot(&t.path().join("out"))
        .into_iter()
        .map(|(p, _)| p.strip_prefix(t.path()).unwrap().display().to_string())
        .collect();
    assert_eq!(
        left,
        vec!["out/astronaut.png", "out/report.jsonl", "out/sub/obama.jpg"]
    );
    assert!(snapshot(&input) == before, "the inputs changed");
}

#[test]
fn glob_and_manifest_inputs() {
    let t = tempfile::tempdir().unwrap();
    let Some(_) = setup(t.path()) else { return };
    // A glob: only the PNGs (astronaut, blank).
    let o = relight(
        t.path(),
        &["batch", "in/*.png", "--yaw", "-20", "-o", "g", "-q"],
    );
    assert_eq!(o.status.code(), Some(1), "stderr: {}", stderr(&o));
    let lines = report(&t.path().join("g/report.jsonl"));
    assert_eq!(lines.len(), 2, "{lines:?}");
    assert_relit(line_for(&lines, "astronaut.png"), t.path(), 1);
    assert_failed(line_for(&lines, "blank.png"), "no face");
    assert!(t.path().join("g/in/astronaut.png").is_file());

    // A manifest: paths relative to its folder, comments and blank lines ignored; all good.
    let o = relight(
        t.path(),
        &["batch", "@in/list.txt", "--yaw", "-20", "-o", "m", "-q"],
    );
    assert_ok(&o);
    let lines = report(&t.path().join("m/report.jsonl"));
    assert_eq!(lines.len(), 2, "{lines:?}");
    assert_relit(line_for(&lines, "astronaut.png"), t.path(), 1);
    assert_relit(line_for(&lines, "obama.jpg"), t.path(), 1);
    assert!(t.path().join("m/astronaut.png").is_file());
    assert!(t.path().join("m/sub/obama.jpg").is_file());
    // The same photo through the glob and through the manifest gets the same estimate.
    let g = report(&t.path().join("g/report.jsonl"));
    assert_eq!(
        line_for(&g, "astronaut.png")["coefficients"],
        line_for(&lines, "astronaut.png")["coefficients"]
    );

    // A manifest naming a missing file, and a glob matching nothing: one clear error, nothing
    // processed.
    std::fs::write(t.path().join("in/bad.txt"), "astronaut.png\nnope.jpg\n").unwrap();
    let o = relight(t.path(), &["batch", "@in/bad.txt", "--yaw", "5", "-o", "x"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("line 2") && stderr(&o).contains("nope.jpg"));
    assert!(!t.path().join("x").exists());
    let o = relight(t.path(), &["batch", "in/*.webp", "--yaw", "5", "-o", "x"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("matches no file"), "{}", stderr(&o));
    assert!(!t.path().join("x").exists());
}

#[test]
fn skip_existing_resumes_and_existing_outputs_are_kept() {
    let t = tempfile::tempdir().unwrap();
    let Some(_) = setup(t.path()) else { return };
    let args = ["batch", "@in/list.txt", "--yaw", "25", "-o", "out", "-q"];
    assert_ok(&relight(t.path(), &args));
    let kept = t.path().join("out/astronaut.png");
    let redo = t.path().join("out/sub/obama.jpg");
    let kept_bytes = std::fs::read(&kept).unwrap();
    let kept_mtime = std::fs::metadata(&kept).unwrap().modified().unwrap();
    let redo_bytes = std::fs::read(&redo).unwrap();
    std::fs::remove_file(&redo).unwrap();

    // Without --skip-existing or --force an existing output is an error, and is left alone.
    let o = relight(
        t.path(),
        &[&args[..], &["--report", "again.jsonl"]].concat(),
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let lines = report(&t.path().join("again.jsonl"));
    assert_failed(line_for(&lines, "astronaut.png"), "exists");
    assert_relit(line_for(&lines, "obama.jpg"), t.path(), 1);
    assert_eq!(std::fs::read(&kept).unwrap(), kept_bytes);
    std::fs::remove_file(&redo).unwrap();

    // --skip-existing: the photo whose output exists is skipped (not rewritten), the other redone
    // identically (the pipeline is deterministic).
    let o = relight(
        t.path(),
        &[&args[..], &["--skip-existing", "--report", "resume.jsonl"]].concat(),
    );
    assert_ok(&o);
    assert!(stderr(&o).contains("1 skipped"), "{}", stderr(&o));
    let lines = report(&t.path().join("resume.jsonl"));
    assert_eq!(lines.len(), 2);
    let skipped = line_for(&lines, "astronaut.png");
    assert_eq!(skipped["skipped"], true, "{skipped}");
    assert!(skipped["error"].is_null());
    assert_relit(line_for(&lines, "obama.jpg"), t.path(), 1);
    assert_eq!(
        std::fs::metadata(&kept).unwrap().modified().unwrap(),
        kept_mtime,
        "a skipped output was rewritten"
    );
    assert_eq!(std::fs::read(&kept).unwrap(), kept_bytes);
    assert_eq!(std::fs::read(&redo).unwrap(), redo_bytes);
    // The default report was appended to by the runs that used it: 2 lines so far.
    assert_eq!(report(&t.path().join("out/report.jsonl")).len(), 2);
}

#[test]
fn shards_cover_every_input_exactly_once() {
    let t = tempfile::tempdir().unwrap();
    let input = t.path().join("in");
    std::fs::create_dir(&input).unwrap();
    std::fs::copy(astronaut(), input.join("astronaut.png")).unwrap();
    // Broken files are inputs like any other for the split, and cost nothing to "process".
    for i in 0..9 {
        std::fs::write(input.join(format!("broken{i}.jpg")), b"not a photo").unwrap();
    }
    // One shard's run, reporting to `report_name`.
    let run = |shard: &str, report_name: &str, extra: &[&str]| {
        let args = [
            "batch", "in", "--yaw", "10", "-o", "out", "-q", "--shard", shard,
        ];
        relight(
            t.path(),
            &[&args[..], &["--report", report_name], extra].concat(),
        )
    };
    let mut seen: Vec<Vec<String>> = Vec::new();
    for shard in ["0/2", "1/2"] {
        let report_name = format!("r{}.jsonl", &shard[..1]);
        let o = run(shard, &report_name, &[]);
        assert!(matches!(o.status.code(), Some(0 | 1)), "{}", stderr(&o));
        assert!(!stderr(&o).contains("panicked"));
        seen.push(inputs(&report(&t.path().join(&report_name))));
    }
    let all: Vec<String> = seen.concat();
    let unique: BTreeSet<&String> = all.iter().collect();
    assert_eq!(all.len(), 10, "every input once in total: {seen:?}");
    assert_eq!(unique.len(), 10, "no input in both shards: {seen:?}");
    assert!(
        seen.iter().all(|s| !s.is_empty()),
        "both shards get work: {seen:?}"
    );
    // The same shard again selects the same photos (the split is a stable hash).
    let o = run("0/2", "again.jsonl", &["--skip-existing"]);
    assert!(matches!(o.status.code(), Some(0 | 1)));
    let again = inputs(&report(&t.path().join("again.jsonl")));
    assert_eq!(
        again.iter().collect::<BTreeSet<_>>(),
        seen[0].iter().collect::<BTreeSet<_>>()
    );
    // A bad shard is a usage error.
    let o = relight(
        t.path(),
        &["batch", "in", "--yaw", "1", "-o", "o", "--shard", "2/2"],
    );
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn inputs_are_never_overwritten() {
    let t = tempfile::tempdir().unwrap();
    let Some(input) = setup(t.path()) else { return };
    let before = snapshot(&input);
    for extra in [&[][..], &["--force"], &["--skip-existing"]] {
        let o = relight(
            t.path(),
            &[&["batch", "in", "--yaw", "30", "-o", "in", "-q"][..], extra].concat(),
        );
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{extra:?}: {e}");
        assert_eq!(e.lines().count(), 1, "one line: {e}");
        assert!(e.contains("would overwrite the input"), "{e}");
        assert!(
            snapshot(&input) == before,
            "{extra:?} changed the input folder"
        );
    }
    // The report is appended to: it may not be an input either.
    let o = relight(
        t.path(),
        &[
            "batch",
            "in",
            "--yaw",
            "30",
            "-o",
            "out",
            "--report",
            "in/astronaut.png",
        ],
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("is one of the inputs"),
        "{}",
        stderr(&o)
    );
    assert!(snapshot(&input) == before);
    // The same folder spelled differently is still the input folder.
    let o = relight(
        t.path(),
        &["batch", "@in/list.txt", "--yaw", "30", "-o", "./in/../in/"],
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("would overwrite the input"));
    assert!(snapshot(&input) == before);

    // An output folder inside the input folder is fine, and a later run over the input folder
    // does not take the outputs for inputs.
    let args = ["batch", "in", "--yaw", "30", "-o", "in/relit", "-q"];
    let o = relight(t.path(), &args);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o)); // broken.jpg, blank.png
    assert!(t.path().join("in/relit/astronaut.png").is_file());
    let o = relight(
        t.path(),
        &[&args[..], &["--skip-existing", "--report", "second.jsonl"]].concat(),
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let lines = report(&t.path().join("second.jsonl"));
    assert_eq!(
        lines.len(),
        4,
        "the outputs were taken for inputs: {lines:?}"
    );
    assert!(lines
        .iter()
        .all(|l| !l["input"].as_str().unwrap().contains("relit")));
    assert_eq!(line_for(&lines, "astronaut.png")["skipped"], true);
}

#[test]
fn augment_writes_n_variants_deterministically() {
    let t = tempfile::tempdir().unwrap();
    std::fs::create_dir(t.path().join("in")).unwrap();
    std::fs::copy(astronaut(), t.path().join("in/astronaut.png")).unwrap();
    let run = |seed: &str, out: &str| {
        let o = relight(
            t.path(),
            &[
                "batch",
                "in/astronaut.png",
                "--augment",
                "2",
                "--seed",
                seed,
                "-o",
                out,
                "-q",
            ],
        );
        assert_ok(&o);
        let lines = report(&t.path().join(out).join("report.jsonl"));
        assert_eq!(lines.len(), 1);
        assert_relit(&lines[0], t.path(), 2);
        let names: Vec<String> = lines[0]["outputs"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_str().unwrap().to_string())
            .collect();
        assert_eq!(
            names,
            vec![
                format!("{out}/in/astronaut-aug00.png"),
                format!("{out}/in/astronaut-aug01.png")
            ]
        );
        names
            .iter()
            .map(|n| std::fs::read(t.path().join(n)).unwrap())
            .collect::<Vec<_>>()
    };
    let a = run("1", "a");
    let b = run("1", "b");
    let c = run("2", "c");
    assert!(a == b, "the same seed gave different variants");
    assert!(a[0] != a[1], "the two variants are the same photo");
    assert!(
        a[0] != c[0] && a[1] != c[1],
        "another seed gave the same variants"
    );
    let original = std::fs::read(astronaut()).unwrap();
    assert!(a.iter().all(|v| *v != original));
}

/// `relight bench batch` runs the batch code on small photos and reports what it measured; it
/// judges no timing (speed is measured by running it in release, see docs/notes/batch.md).
#[test]
fn bench_batch_reports_rates_and_stages() {
    let Some(faces) = relight_testdata::shared("data/faces") else {
        return;
    };
    let t = tempfile::tempdir().unwrap();
    let tmp = t.path().join("tmp");
    std::fs::create_dir(&tmp).unwrap();
    let o = relight_cmd(t.path())
        .args(["bench", "batch", "--photos", "4", "--rounds", "1"])
        .args(["--profile", "1", "--megapixels", "0.1", "--json", "b.json"])
        .arg("--faces")
        .arg(&faces)
        .env("TMPDIR", &tmp)
        .output()
        .unwrap();
    assert_ok(&o);
    let v: Value =
        serde_json::from_str(&std::fs::read_to_string(t.path().join("b.json")).unwrap()).unwrap();
    assert_eq!(v["photos"], 4);
    let mp = v["megapixels_mean"].as_f64().unwrap();
    assert!((0.09..0.11).contains(&mp), "{mp}");
    let (a, b) = (
        v["best_decode_encode_per_s"].as_f64().unwrap(),
        v["best_batch_per_s"].as_f64().unwrap(),
    );
    assert!(a > 0.0 && b > 0.0, "{v}");
    assert!((v["ratio_best_to_best"].as_f64().unwrap() - b / a).abs() < 1e-9);
    let stages = v["stages_ms_per_photo_one_thread"]["stages"]
        .as_array()
        .unwrap();
    // The stages the library recorded while the batch ran (`relight::profile`).
    let names: Vec<&str> = stages
        .iter()
        .map(|s| s["stage"].as_str().unwrap())
        .collect();
    for stage in [
        "decode",
        "to linear",
        "faces (detect + mesh)",
        "estimate (eq. 16)",
        "person matte",
        "head geometry",
        "ratio (eq. 8 / 13)",
        "encode + write",
    ] {
        assert!(names.contains(&stage), "no {stage:?} in {names:?}");
    }
    assert!(stages.iter().all(|s| s["wall_ms"].as_f64().unwrap() >= 0.0));
    let total = v["stages_ms_per_photo_one_thread"]["total_ms"]
        .as_f64()
        .unwrap();
    assert!(total > 0.0, "{v}");
    // The work folder in the temporary folder is removed.
    assert_eq!(
        std::fs::read_dir(&tmp).unwrap().count(),
        0,
        "left in TMPDIR"
    );
}

/// `relight bench batch` without its source photos: one clear line naming the missing one.
#[test]
fn bench_batch_without_its_photos_names_the_missing_one() {
    let t = tempfile::tempdir().unwrap();
    let o = relight(
        t.path(),
        &["bench", "batch", "--photos", "1", "--faces", "nowhere"],
    );
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert_eq!(e.lines().count(), 1, "{e}");
    assert!(e.contains("nowhere/astronaut.png"), "{e}");
}

/// A photo relit by the batch is the photo the single-photo command writes, byte for byte: the
/// batch adds no processing of its own.
#[test]
fn batch_output_equals_the_single_photo_command() {
    let t = tempfile::tempdir().unwrap();
    let Some(_) = setup(t.path()) else { return };
    assert_ok(&relight(
        t.path(),
        &[
            "rotate",
            "in/sub/obama.jpg",
            "--yaw",
            "-35",
            "-o",
            "one.jpg",
        ],
    ));
    assert_ok(&relight(
        t.path(),
        &[
            "batch",
            "in/sub/obama.jpg",
            "--yaw",
            "-35",
            "-o",
            "many",
            "-q",
        ],
    ));
    let one = std::fs::read(t.path().join("one.jpg")).unwrap();
    let many = std::fs::read(t.path().join("many/in/sub/obama.jpg")).unwrap();
    assert!(one == many, "batch and rotate wrote different photos");
}

/// Ctrl-C (SIGINT) stops the batch from starting new photos; the photos in flight are finished,
/// so every output is a whole photo, no temporary file is left, every report line is whole, and
/// the exit code is 130.
#[cfg(unix)]
#[test]
fn ctrl_c_leaves_only_whole_files() {
    use std::time::{Duration, Instant};
    let Some(obama) = face_photo("obama.jpg") else {
        return;
    };
    let t = tempfile::tempdir().unwrap();
    let input = t.path().join("in");
    std::fs::create_dir(&input).unwrap();
    for i in 0..16 {
        std::fs::copy(&obama, input.join(format!("p{i:02}.jpg"))).unwrap();
    }
    let mut child = relight_cmd(t.path())
        .args([
            "batch", "in", "--yaw", "20", "-o", "out", "-q", "--jobs", "2",
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Interrupt once the first photo is done (its report line is written).
    let report_path = t.path().join("out/report.jsonl");
    let start = Instant::now();
    loop {
        let lines = std::fs::read_to_string(&report_path)
            .map(|s| s.lines().count())
            .unwrap_or(0);
        if lines >= 1 {
            break;
        }
        assert!(
            child.try_wait().unwrap().is_none(),
            "the batch ended before the first report line"
        );
        assert!(start.elapsed() < Duration::from_secs(120), "no progress");
        std::thread::sleep(Duration::from_millis(20));
    }
    let killed = std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let out = child.wait_with_output().unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "stderr: {e}");
    assert!(e.contains("interrupted"), "{e}");
    let lines = report(&report_path);
    assert!(lines.len() < 16, "the interrupt stopped nothing: {lines:?}");
    let files: Vec<PathBuf> = snapshot(&t.path().join("out"))
        .into_iter()
        .map(|(p, _)| p)
        .collect();
    for p in &files {
        let name = p.file_name().unwrap().to_string_lossy();
        assert!(
            !name.starts_with(".relight-"),
            "temporary file left: {name}"
        );
        if name.ends_with(".jpg") {
            image::open(p).unwrap_or_else(|err| panic!("{name} is not whole: {err}"));
        }
    }
    // Every photo written is in the report, and vice versa.
    assert_eq!(files.len(), lines.len() + 1, "{files:?} vs {lines:?}");
}
