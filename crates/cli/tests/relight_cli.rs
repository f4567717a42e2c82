//! The real `relight` binary run in a temporary folder: every bad input gets one clear line on
//! stderr, a non-zero exit (3 for "no face", 2 for usage, 1 otherwise) and no output file; a
//! normal run relights only inside the face. On the committed data/astronaut.png: always runs.

mod common;

use common::{assert_ok, astronaut, blank_png, relight, stderr};
use std::path::Path;
use std::process::Output;

/// One line, starting `relight: `, containing `needle`; exit code `code`.
#[track_caller]
fn assert_fails(o: &Output, code: i32, needle: &str) {
    let e = stderr(o);
    assert_eq!(o.status.code(), Some(code), "exit code; stderr: {e}");
    let lines: Vec<&str> = e.lines().collect();
    assert_eq!(lines.len(), 1, "one line on stderr, got: {e:?}");
    assert!(
        lines[0].starts_with("relight: "),
        "message starts with `relight: `: {e:?}"
    );
    assert!(e.contains(needle), "stderr {e:?} should mention {needle:?}");
    assert!(!e.contains("panicked"), "no panic: {e}");
}

fn files_in(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// Writes `bytes` as `dir/name`.
fn put(dir: &Path, name: &str, bytes: &[u8]) {
    std::fs::write(dir.join(name), bytes).unwrap();
}

/// A temporary folder holding a copy of astronaut.png.
fn with_astronaut() -> tempfile::TempDir {
    let t = tempfile::tempdir().unwrap();
    std::fs::copy(astronaut(), t.path().join("astronaut.png")).unwrap();
    t
}

#[test]
fn no_face_exits_3_and_writes_nothing() {
    let t = tempfile::tempdir().unwrap();
    blank_png(t.path(), "blank.png", 200, 160);
    for args in [
        vec!["estimate", "blank.png"],
        vec!["rotate", "blank.png", "--yaw", "20", "-o", "out.png"],
        vec!["edit", "blank.png", "--ambient", "0.2", "-o", "out.png"],
    ] {
        let o = relight(t.path(), &args);
        assert_fails(&o, 3, "no face found in blank.png");
        assert_eq!(
            files_in(t.path()),
            vec!["blank.png"],
            "{args:?} left a file"
        );
        assert!(o.stdout.is_empty(), "{args:?} printed to stdout");
    }
}

#[test]
fn unreadable_and_missing_photos_fail_cleanly() {
    let t = tempfile::tempdir().unwrap();
    put(
        t.path(),
        "broken.jpg",
        b"\xff\xd8\xff\xe0 this is not a jpeg",
    );
    let o = relight(
        t.path(),
        &["rotate", "broken.jpg", "--yaw", "10", "-o", "out.jpg"],
    );
    assert_fails(&o, 1, "broken.jpg");
    let o = relight(t.path(), &["estimate", "missing.png"]);
    assert_fails(&o, 1, "missing.png");
    assert_eq!(files_in(t.path()), vec!["broken.jpg"]);
}

#[test]
fn wrong_lighting_json_fails_cleanly() {
    let t = with_astronaut();
    put(t.path(), "light.json", br#"{"version": 1, "sh": [[1, 2]]}"#);
    let o = relight(
        t.path(),
        &["apply", "astronaut.png", "light.json", "-o", "out.png"],
    );
    assert_fails(&o, 1, "light.json");
    put(t.path(), "nojson.json", b"{ not json");
    let o = relight(
        t.path(),
        &["apply", "astronaut.png", "nojson.json", "-o", "out.png"],
    );
    assert_fails(&o, 1, "nojson.json");
    assert_eq!(
        files_in(t.path()),
        vec!["astronaut.png", "light.json", "nojson.json"]
    );
}

#[test]
fn wrong_landmark_file_fails_cleanly() {
    let t = with_astronaut();
    put(
        t.path(),
        "lm.json",
        br#"{"faces": [{"landmarks": [[1, 2]]}]}"#,
    );
    let o = relight(
        t.path(),
        &[
            "rotate",
            "astronaut.png",
            "--yaw",
            "10",
            "--landmarks",
            "lm.json",
            "-o",
            "o.png",
        ],
    );
    assert_fails(&o, 1, "lm.json");
    assert_eq!(files_in(t.path()), vec!["astronaut.png", "lm.json"]);
}

#[test]
fn transfer_between_different_sizes_needs_landmarks_that_fit() {
    // Reference geometry written for a 512×512 photo does not fit a 64×48 reference.
    let t = with_astronaut();
    blank_png(t.path(), "small.png", 64, 48);
    let o = relight(
        t.path(),
        &["estimate", "astronaut.png", "--json", "est.json"],
    );
    assert_ok(&o);
    // The geometry command's file is the landmark format; make one from the estimate's face via
    // `relight geometry` when available, else skip this part loudly.
    let o = relight(t.path(), &["geometry", "astronaut.png", "-o", "geo"]);
    assert_eq!(o.status.code(), Some(0), "relight geometry: {}", stderr(&o));
    let lm = t.path().join("geo/landmarks.json");
    assert!(lm.is_file(), "relight geometry wrote no landmarks.json");
    let o = relight(
        t.path(),
        &[
            "transfer",
            "astronaut.png",
            "--from",
            "small.png",
            "--ref-landmarks",
            "geo/landmarks.json",
            "-o",
            "out.png",
        ],
    );
    assert_ne!(o.status.code(), Some(0));
    assert_fails(&o, 1, "landmarks");
    assert!(!t.path().join("out.png").exists());
}

#[test]
fn never_overwrites_without_force_and_never_an_input() {
    let t = with_astronaut();
    put(t.path(), "out.png", b"keep me");
    let o = relight(
        t.path(),
        &["rotate", "astronaut.png", "--yaw", "10", "-o", "out.png"],
    );
    assert_fails(&o, 1, "out.png");
    assert_eq!(std::fs::read(t.path().join("out.png")).unwrap(), b"keep me");
    let before = std::fs::read(t.path().join("astronaut.png")).unwrap();
    let o = relight(
        t.path(),
        &[
            "rotate",
            "astronaut.png",
            "--yaw",
            "10",
            "-o",
            "astronaut.png",
            "--force",
        ],
    );
    assert_fails(&o, 1, "input");
    assert_eq!(
        std::fs::read(t.path().join("astronaut.png")).unwrap(),
        before
    );
    assert_eq!(files_in(t.path()), vec!["astronaut.png", "out.png"]);
    let o = relight(
        t.path(),
        &[
            "rotate",
            "astronaut.png",
            "--yaw",
            "10",
            "-o",
            "out.png",
            "--force",
        ],
    );
    assert_ok(&o);
    assert!(image::open(t.path().join("out.png")).is_ok());
}

#[test]
fn usage_errors_exit_2() {
    let t = tempfile::tempdir().unwrap();
    let o = relight(t.path(), &["rotate", "x.png", "-o", "y.png"]); // --yaw missing
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let o = relight(
        t.path(),
        &[
            "apply",
            "x.png",
            "l.json",
            "-o",
            "y.png",
            "--intensity",
            "loud",
        ],
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    for bad in [["--size", "0"], ["--exposure", "nan"]] {
        let mut args = vec!["sphere", "l.json", "-o", "s.png"];
        args.extend_from_slice(&bad);
        let o = relight(t.path(), &args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
    }
    assert!(files_in(t.path()).is_empty());
}

/// `relight --timings` (issue 14) prints where the time went, the stages of the route the command
/// ran (with the whole head's matte and geometry, the ratio and its bounds), without changing
/// the output; without it nothing is printed.
#[test]
fn profile_prints_the_stages_of_the_route_run() {
    let t = with_astronaut();
    let run = |extra: &[&str], out: &str| {
        let mut args = extra.to_vec();
        args.extend_from_slice(&["rotate", "astronaut.png", "--yaw", "45", "-o", out]);
        let o = relight(t.path(), &args);
        assert_ok(&o);
        (stderr(&o), std::fs::read(t.path().join(out)).unwrap())
    };
    let (quiet, plain) = run(&[], "plain.png");
    let (said, profiled) = run(&["--timings"], "profiled.png");
    assert!(!quiet.contains("where the time went"), "{quiet}");
    assert!(plain == profiled, "--timings changed the output");
    for stage in [
        "where the time went",
        "decode",
        "face models (load)",
        "faces (detect + mesh)",
        "to linear",
        "raster",
        "estimate (eq. 16)",
        "person matte",
        "head geometry",
        "ratio (eq. 8 / 13)",
        "highlights",
        "albedo bound",
        "fold bound",
        "from linear",
        "encode + write",
        "total",
    ] {
        assert!(said.contains(stage), "no {stage:?} in:\n{said}");
    }
}

/// `--normals refined`, `--shadows soft` and `--shadows hard` (issue 15) each relight the face
/// differently from the default, and a wrong value is a usage error naming it.
#[test]
fn refined_normals_and_shadows_change_the_relit_face() {
    let t = with_astronaut();
    let run = |extra: &[&str], out: &str| {
        let mut args = vec!["rotate", "astronaut.png", "--yaw", "-55", "-o", out];
        args.extend_from_slice(extra);
        let o = relight(t.path(), &args);
        assert_ok(&o);
        image::open(t.path().join(out)).unwrap().to_rgb8()
    };
    let plain = run(&[], "plain.png");
    for (flag, value, bad) in [
        ("--normals", "refined", "smooth"),
        ("--shadows", "soft", "on"),
        ("--shadows", "hard", "on"),
    ] {
        let img = run(&[flag, value], &format!("{value}.png"));
        let differ = plain
            .pixels()
            .zip(img.pixels())
            .filter(|(a, b)| a != b)
            .count();
        eprintln!("{flag} {value}: {differ} pixels differ from the default");
        assert!(
            differ > 200,
            "{flag} {value}: {differ} pixels differ from the default"
        );
        let o = relight(
            t.path(),
            &[
                "rotate",
                "astronaut.png",
                "--yaw",
                "45",
                flag,
                bad,
                "-o",
                "bad.png",
            ],
        );
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(stderr(&o).contains(bad), "{}", stderr(&o));
        assert!(!t.path().join("bad.png").exists());
    }
}

/// `E(n)` of a JSON map's 9×3 coefficients (`relight estimate`'s `sh`), channel `c`.
fn eval_json_sh(sh: &[serde_json::Value], n: [f32; 3], c: usize) -> f32 {
    let mut m = relight::ShRgb::ZERO;
    for (i, v) in m.0.iter_mut().enumerate() {
        v[c] = sh[i][c].as_f64().unwrap() as f32;
    }
    m.eval(n)[c]
}

#[test]
fn the_light_back_lights_what_is_behind_the_face_as_the_photo_s_ambient_does() {
    let t = with_astronaut();
    let mut maps = Vec::new();
    for back in ["dark", "light"] {
        let o = relight(t.path(), &["estimate", "astronaut.png", "--back", back]);
        assert_ok(&o);
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("stdout is JSON");
        let f = &v["faces"][0];
        assert_eq!(f["back"].as_str(), Some(back));
        maps.push(f["sh"].as_array().unwrap().clone());
    }
    let (dark, light) = (&maps[0], &maps[1]);
    // Straight behind the face: dark is ≈ 0; light keeps the photo's ambient (red-brown room
    // light on the astronaut: most in red), below what the face's front receives.
    let behind = [0.0, 0.0, -1.0];
    let front = [0.0, 0.0, 1.0];
    let (d, l, f) = (
        eval_json_sh(dark, behind, 0),
        eval_json_sh(light, behind, 0),
        eval_json_sh(light, front, 0),
    );
    eprintln!("red E(-z): dark {d:.3}, light {l:.3}; light E(+z) {f:.3}");
    assert!(d.abs() < 0.03, "dark behind {d}");
    assert!(l > 0.1 && l < 0.5 * f, "light behind {l}, front {f}");
    // In front the two agree: the photo decides there.
    for c in 0..3 {
        let (a, b) = (eval_json_sh(dark, front, c), eval_json_sh(light, front, c));
        assert!((a - b).abs() < 0.05 * a, "channel {c}: {a} vs {b}");
    }
}

#[test]
fn estimate_json_has_the_documented_fields() {
    let t = with_astronaut();
    let o = relight(t.path(), &["estimate", "astronaut.png"]);
    assert_ok(&o);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("stdout is JSON");
    let faces = v["faces"].as_array().expect("faces array");
    assert_eq!(faces.len(), 1, "astronaut has one face");
    let f = &faces[0];
    assert_eq!(f["bbox"].as_array().unwrap().len(), 4);
    let sh = f["sh"].as_array().unwrap();
    assert_eq!(sh.len(), 9);
    assert!(sh.iter().all(|c| c.as_array().unwrap().len() == 3));
    assert!(f["pixels"].as_u64().unwrap() > 1000);
    assert!(f["residual"].as_f64().unwrap() > 0.0);
    assert_eq!(f["light_direction"].as_array().unwrap().len(), 3);
    let back = f["back"].as_str().unwrap();
    assert!(back == "dark" || back == "symmetric", "back {back}");
    // --json FILE writes the same, and refuses to overwrite.
    let o = relight(t.path(), &["estimate", "astronaut.png", "--json", "e.json"]);
    assert_ok(&o);
    let w: serde_json::Value =
        serde_json::from_slice(&std::fs::read(t.path().join("e.json")).unwrap()).unwrap();
    assert_eq!(w["faces"], v["faces"]);
    let o = relight(t.path(), &["estimate", "astronaut.png", "--json", "e.json"]);
    assert_fails(&o, 1, "e.json");
}

/// The face's box in astronaut.png in `dir` from `relight estimate`, enlarged by the mask's
/// feather (which may reach a little beyond the landmarks' box): (x0, y0, x1, y1).
fn face_box(dir: &Path) -> (f64, f64, f64, f64) {
    let o = relight(dir, &["estimate", "astronaut.png"]);
    assert_ok(&o);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let b: Vec<f64> = v["faces"][0]["bbox"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let m = 0.15 * b[2].max(b[3]);
    (b[0] - m, b[1] - m, b[0] + b[2] + m, b[1] + b[3] + m)
}

/// Relights astronaut with `args` and `--region face` into `out` and checks that pixels changed
/// inside the face and nowhere else (outside the face's bounding box, enlarged by the mask's
/// feather). The whole head's region (the default) is checked by
/// `region_head_relights_beyond_the_face_and_not_the_background`.
fn check_relit_only_inside_face(args: &[&str], out: &str) {
    let t = with_astronaut();
    let (x0, y0, x1, y1) = face_box(t.path());
    // The command comes first, then the photo, then its flags.
    let mut full = vec![args[0], "astronaut.png"];
    full.extend_from_slice(&args[1..]);
    full.extend_from_slice(&["--region", "face", "-o", out]);
    let o = relight(t.path(), &full);
    assert_eq!(o.status.code(), Some(0), "{full:?}: {}", stderr(&o));
    let a = image::open(t.path().join("astronaut.png"))
        .unwrap()
        .to_rgb8();
    let r = image::open(t.path().join(out)).unwrap().to_rgb8();
    assert_eq!(a.dimensions(), r.dimensions());
    let (mut inside_changed, mut outside_changed) = (0usize, 0usize);
    for (x, y, p) in a.enumerate_pixels() {
        let q = r.get_pixel(x, y);
        if p != q {
            let (fx, fy) = (x as f64, y as f64);
            if fx >= x0 && fx <= x1 && fy >= y0 && fy <= y1 {
                inside_changed += 1;
            } else {
                outside_changed += 1;
            }
        }
    }
    assert_eq!(
        outside_changed, 0,
        "{full:?}: pixels changed outside the face"
    );
    assert!(
        inside_changed > 2000,
        "{full:?}: only {inside_changed} face pixels changed"
    );
}

#[test]
fn rotate_changes_only_the_face() {
    check_relit_only_inside_face(&["rotate", "--yaw", "40", "--sphere", "s.png"], "rot.png");
}

#[test]
fn edit_changes_only_the_face() {
    check_relit_only_inside_face(
        &[
            "edit",
            "--add-light",
            "-1,0.2,0.5:warm:0.8",
            "--ambient",
            "0.1",
        ],
        "edit.png",
    );
}

#[test]
fn output_to_stdout_is_the_photo() {
    let t = with_astronaut();
    let o = relight(
        t.path(),
        &["rotate", "astronaut.png", "--yaw", "-20", "-o", "-"],
    );
    assert_ok(&o);
    let img = image::load_from_memory(&o.stdout).expect("stdout holds an image");
    assert_eq!((img.width(), img.height()), (512, 512));
    assert_eq!(files_in(t.path()), vec!["astronaut.png"]);
}

/// `rotate --sequence` writes an animated GIF with one frame per yaw, the lit side moving from the
/// image's left (yaw −90) to its right (yaw +90), and refuses a bad sequence with exit 2.
#[test]
fn rotate_sequence_writes_an_animation() {
    use image::AnimationDecoder as _;
    let t = with_astronaut();
    let o = relight(
        t.path(),
        &[
            "rotate",
            "astronaut.png",
            "--sequence",
            "-90:90:90",
            "-o",
            "turn.gif",
        ],
    );
    assert_ok(&o);
    let f = std::fs::File::open(t.path().join("turn.gif")).unwrap();
    let frames = image::codecs::gif::GifDecoder::new(std::io::BufReader::new(f))
        .unwrap()
        .into_frames()
        .collect_frames()
        .unwrap();
    assert_eq!(frames.len(), 3);
    // The face of astronaut.png lies around x 180..275, y 70..175 (512²).
    let side = |img: &image::RgbaImage, x0: u32| -> f64 {
        let mut s = 0.0;
        for y in 100..150 {
            for x in x0..x0 + 30 {
                let p = img.get_pixel(x, y);
                s += f64::from(p[0]) + f64::from(p[1]) + f64::from(p[2]);
            }
        }
        s
    };
    let (first, last) = (frames[0].buffer(), frames[2].buffer());
    assert!(
        side(first, 190) > side(first, 240),
        "yaw −90: the image's left is lit"
    );
    assert!(
        side(last, 240) > side(last, 190),
        "yaw +90: the image's right is lit"
    );
    let o = relight(
        t.path(),
        &[
            "rotate",
            "astronaut.png",
            "--sequence",
            "0:90:-5",
            "-o",
            "bad.gif",
        ],
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(!t.path().join("bad.gif").exists());
}

#[test]
fn save_outliers_writes_the_repair_mask_inside_the_face() {
    let t = with_astronaut();
    let (x0, y0, x1, y1) = face_box(t.path());
    // A strong rotation: the shadow side is brightened, so some pixels are too dark for it.
    let args = [
        "rotate",
        "astronaut.png",
        "--yaw",
        "70",
        "--repair",
        "on",
        "--save-outliers",
        "outliers.png",
        "-o",
        "rot.png",
    ];
    let o = relight(t.path(), &args);
    assert_ok(&o);
    let photo = image::open(t.path().join("astronaut.png")).unwrap();
    let mask = image::open(t.path().join("outliers.png")).unwrap();
    assert!(
        matches!(mask, image::DynamicImage::ImageLuma8(_)),
        "an 8-bit grey PNG"
    );
    let mask = mask.to_luma8();
    assert_eq!(mask.dimensions(), (photo.width(), photo.height()));
    let mut outliers = 0usize;
    for (x, y, p) in mask.enumerate_pixels() {
        assert!(p[0] == 0 || p[0] == 255, "values 0 or 255, got {}", p[0]);
        if p[0] == 255 {
            outliers += 1;
            let (fx, fy) = (x as f64, y as f64);
            assert!(
                fx >= x0 && fx <= x1 && fy >= y0 && fy <= y1,
                "outlier at ({x}, {y}) outside the face"
            );
        }
    }
    assert!(outliers > 50, "only {outliers} outlier pixels");

    // With the repair off no outliers are looked for: refused before any work, nothing written.
    let o = relight(
        t.path(),
        &[
            "rotate",
            "astronaut.png",
            "--yaw",
            "70",
            "--repair",
            "off",
            "--save-outliers",
            "o2.png",
            "-o",
            "rot2.png",
        ],
    );
    assert_fails(&o, 1, "--save-outliers needs --repair auto or on");
    assert!(!t.path().join("o2.png").exists() && !t.path().join("rot2.png").exists());
}

/// The pipeline applies the §5.1 repair: on a photo whose blue channel is crushed on one side
/// (the paper's Fig. 2 case) and is brightened there, `--repair on` changes the relit photo at outlier pixels and
/// nowhere else, and `--repair auto` decides to repair it too, at the pixels the ratio cannot
/// carry only (a part of on's outliers). With the face's region: in the
/// whole head's the normals at the face's far edge are limited to the fitted cone, the ratio
/// there is milder and fewer pixels are too dark for it (docs/notes/head.md).
#[test]
fn repair_changes_the_relit_photo_at_its_outliers_only() {
    let t = tempfile::tempdir().unwrap();
    let mut img = image::open(astronaut()).unwrap().to_rgb8();
    let w = img.width();
    for (x, _, p) in img.enumerate_pixels_mut() {
        if x > w / 2 {
            p[2] /= 60; // a nearly empty blue channel on the right half (codes 0-4)
        }
    }
    img.save(t.path().join("crushed.png")).unwrap();
    let run = |repair: &str, out: &str, extra: &[&str]| {
        let mut args = vec![
            "rotate",
            "crushed.png",
            "--yaw",
            "50",
            "--region",
            "face",
            "--repair",
            repair,
            "-o",
            out,
        ];
        args.extend_from_slice(extra);
        let o = relight(t.path(), &args);
        assert_eq!(o.status.code(), Some(0), "{args:?}: {}", stderr(&o));
        image::open(t.path().join(out)).unwrap().to_rgb8()
    };
    let off = run("off", "off.png", &[]);
    let on = run("on", "on.png", &["--save-outliers", "outliers.png"]);
    let auto = run(
        "auto",
        "auto.png",
        &["--save-outliers", "auto-outliers.png"],
    );
    let mask = image::open(t.path().join("outliers.png"))
        .unwrap()
        .to_luma8();
    let auto_mask = image::open(t.path().join("auto-outliers.png"))
        .unwrap()
        .to_luma8();
    let (mut changed_at_outliers, mut changed_elsewhere) = (0usize, 0usize);
    for ((p, q), m) in off.pixels().zip(on.pixels()).zip(mask.pixels()) {
        if p != q {
            if m[0] == 255 {
                changed_at_outliers += 1;
            } else {
                changed_elsewhere += 1;
            }
        }
    }
    assert!(
        changed_at_outliers > 200,
        "the repair changed only {changed_at_outliers} outlier pixels"
    );
    // The soft mask blends the repaired values in, so a changed pixel is an outlier pixel.
    assert_eq!(
        changed_elsewhere, 0,
        "the repair changed non-outlier pixels"
    );
    // Auto repairs the pixels the ratio cannot carry (the crushed blue) and only those: its
    // mask is a part of on's (which also has pixels off the skin's model in all channels), and
    // it changes the photo only there.
    let (mut auto_changed, mut auto_elsewhere, mut not_in_on) = (0usize, 0usize, 0usize);
    for (((p, q), m), a) in off
        .pixels()
        .zip(auto.pixels())
        .zip(mask.pixels())
        .zip(auto_mask.pixels())
    {
        not_in_on += usize::from(a[0] == 255 && m[0] != 255);
        if p != q {
            if a[0] == 255 {
                auto_changed += 1;
            } else {
                auto_elsewhere += 1;
            }
        }
    }
    eprintln!("changed: on {changed_at_outliers}, auto {auto_changed}");
    assert!(
        auto_changed > 200,
        "auto repaired only {auto_changed} pixels of the crushed channel"
    );
    assert_eq!(auto_elsewhere, 0, "auto changed pixels outside its mask");
    assert_eq!(not_in_on, 0, "auto's mask has pixels on's has not");
}

/// `--region head` relights past the face mesh (forehead, hair, ears, neck) and leaves the
/// background alone; `--region face` stops at the mesh (issue 13).
#[test]
fn region_head_relights_beyond_the_face_and_not_the_background() {
    let t = tempfile::tempdir().unwrap();
    let src = astronaut();
    let src_s = src.to_str().unwrap();
    let input = image::open(&src).unwrap().to_rgb8();
    let mut changed = Vec::new();
    for region in ["face", "head"] {
        let out = t.path().join(format!("{region}.png"));
        let o = relight(
            t.path(),
            &[
                "rotate",
                src_s,
                "--yaw",
                "50",
                "--region",
                region,
                "-o",
                out.to_str().unwrap(),
            ],
        );
        assert_ok(&o);
        let img = image::open(&out).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), input.dimensions());
        let differs = |x: u32, y: u32| {
            let (a, b) = (input.get_pixel(x, y).0, img.get_pixel(x, y).0);
            (0..3).any(|c| a[c].abs_diff(b[c]) > 2)
        };
        let n = (0..img.height())
            .flat_map(|y| (0..img.width()).map(move |x| (x, y)))
            .filter(|&(x, y)| differs(x, y))
            .count();
        // The top corners are studio backdrop: never relit.
        let (w, _) = img.dimensions();
        for (x, y) in [(5, 5), (w - 6, 5)] {
            assert!(
                !differs(x, y),
                "{region}: the background at ({x}, {y}) changed"
            );
        }
        changed.push(n);
    }
    eprintln!("pixels changed: face {}, head {}", changed[0], changed[1]);
    // The head relights far more pixels than the face mask.
    assert!(
        changed[1] as f64 > 1.3 * changed[0] as f64,
        "face changed {} pixels, head {}",
        changed[0],
        changed[1]
    );
}

/// `--beside`: one image holding the photo as it was on the left and the relit photo on the
/// right (the same pixels `-o` alone writes), a white gap between.
#[test]
fn beside_puts_the_photo_left_and_the_relit_photo_right() {
    let t = tempfile::tempdir().unwrap();
    let src = astronaut();
    let src_s = src.to_str().unwrap();
    let (alone, beside) = (t.path().join("alone.png"), t.path().join("beside.png"));
    for (out, extra) in [(&alone, None), (&beside, Some("--beside"))] {
        let mut args = vec!["rotate", src_s, "--yaw", "50", "-o", out.to_str().unwrap()];
        args.extend(extra);
        assert_ok(&relight(t.path(), &args));
    }
    let input = image::open(&src).unwrap().to_rgb8();
    let relit = image::open(&alone).unwrap().to_rgb8();
    let both = image::open(&beside).unwrap().to_rgb8();
    let (w, h) = input.dimensions();
    let gap = (w / 64).max(4);
    assert_eq!(both.dimensions(), (2 * w + gap, h));
    assert_ne!(input, relit, "the rotation changed nothing");
    for y in 0..h {
        for x in 0..w {
            assert_eq!(
                both.get_pixel(x, y),
                input.get_pixel(x, y),
                "before at {x},{y}"
            );
            assert_eq!(
                both.get_pixel(w + gap + x, y),
                relit.get_pixel(x, y),
                "after at {x},{y}"
            );
        }
        for x in w..w + gap {
            assert_eq!(both.get_pixel(x, y).0, [255; 3]);
        }
    }
}
