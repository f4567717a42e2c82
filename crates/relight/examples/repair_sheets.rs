//! Before/after sheets of the low-dynamic-range repair (the paper's §5.1, issue 4 (b)) on real
//! photos, with the real face geometry: the 468-point mesh found by the face models and its
//! rasterized normals, soft mask and skin regions, the robust estimate of eq. 16 and the ratio
//! image of eq. 13 — all through the library API (`Relighter::geometry`, `estimate_face`,
//! `relight` with `RepairMode::Off` and `On`).
//!
//! ```text
//! cargo build --workspace --examples
//! target/debug/examples/repair_sheets [SHARED_DIR [OUT_DIR [colour|yale|all]]]
//! ```
//! SHARED_DIR defaults to `../shared` beside the repository (or `$RELIGHT_SHARED`; without it
//! the example prints that it is skipped, an error under `RELIGHT_REQUIRE_SHARED`), OUT_DIR
//! to `relight-repair-sheets` in the system's temporary folder, the set to `all`.
//!
//! * **colour** (from `data/faces/astronaut.png`, committable): the photo relit by the ratio
//!   image from its own estimated map E to a map whose chosen channels come from a light at the
//!   image's left (the face's right), `(−0.9, 0.1, 0.42)`, with an ambient of 0.4 % — its
//!   9-term map is about 0 on the far cheek — then encoded to 8-bit sRGB and decoded again. So
//!   the photo's own texture and geometry, the lighting model holds by construction, and the
//!   far side is crushed by quantization. That photo is relit back to E: the untouched photo
//!   is the reference. `astronaut-blue-cast`: blue only (a yellow light: a channel almost empty
//!   on one side, the paper's Fig. 2); `astronaut-dark-side`: all three channels (an
//!   underexposed side).
//! * **yale** (Extended Yale B, research use only, never commit: write OUT_DIR outside the
//!   repository): single-light photos whose far side is in crushed shadow, relit to the
//!   lighting estimated on the same subject's frontal photo (the reference). The geometry is
//!   found once on the frontal photo and reused (the crops are registered: same pose and
//!   camera), as `relight bench yale` does; decoded as linear (`Transfer::Linear`).
//!
//! Each sheet is, left to right, cropped to the face window and enlarged 2× (nearest):
//! input | relit, repair off | relit, repair on (`relight` as it is) | relit, repair on given
//! the new shading E′(n) (`RepairInput::with_new_shading`, on the ratio before the library's bounds) |
//! outliers (blue = too dark for its ratio, red = saturated, green = not Lambertian, grey =
//! dilation) | reference. The example prints the repair's report and PSNR (sRGB-encoded) and
//! mean CIEDE2000 of the three results against the reference over the pixels a repair changed,
//! and over all skin inside the mask.
// Pixel-index loops read clearer than iterator chains over several parallel buffers.
#![allow(clippy::needless_range_loop)]

use std::error::Error;
use std::path::{Path, PathBuf};

use relight::{
    estimate_face, AnalyzeOptions, EstimateOptions, FaceSelect, Geometry, Limits, LinearImage,
    LoadedPhoto, Region, RelightJob, RelightOptions, Relighter, RepairMode, ShRgb, Transfer,
};
use relight_repair::metrics::{mean_delta_e2000, psnr_srgb};
use relight_repair::{srgb_decode, srgb_encode, Quantization, RepairInput};

type Res<T> = Result<T, Box<dyn Error>>;

/// One before/after comparison: `input` relit toward `target`, judged against `reference`.
struct Case<'a> {
    name: &'a str,
    input: &'a LoadedPhoto,
    reference: &'a LoadedPhoto,
    geometry: &'a Geometry,
    target: ShRgb,
    quantization: Quantization,
}

fn main() {
    if let Err(e) = run() {
        eprintln!("repair_sheets: {e}");
        std::process::exit(1);
    }
}

fn run() -> Res<()> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() > 4 || args.get(1).is_some_and(|a| a.starts_with('-')) {
        eprintln!("usage: repair_sheets [SHARED_DIR [OUT_DIR [colour|yale|all]]]");
        std::process::exit(2);
    }
    // Defaults for a run without arguments (CI runs every example so): the reference data
    // beside the repository (or $RELIGHT_SHARED), sheets in the system's temporary folder.
    // Without it the run is skipped (relight_testdata says so), an error under
    // RELIGHT_REQUIRE_SHARED (CI sets it).
    let shared = match args.get(1) {
        Some(a) => PathBuf::from(a),
        None if relight_testdata::shared("data").is_some() => relight_testdata::shared_root(),
        None => return Ok(()),
    };
    if !shared.join("data").is_dir() {
        return Err(format!(
            "no reference data at {} (pass SHARED_DIR)",
            shared.display()
        )
        .into());
    }
    let out = args
        .get(2)
        .map(PathBuf::from)
        .unwrap_or_else(|| std::env::temp_dir().join("relight-repair-sheets"));
    let which = args.get(3).map(String::as_str).unwrap_or("all");
    if !matches!(which, "colour" | "yale" | "all") {
        eprintln!("repair_sheets: unknown set {which:?} (expected colour, yale or all)");
        std::process::exit(2);
    }
    std::fs::create_dir_all(&out)?;
    if which != "colour" {
        // Yale B may not be redistributed: its sheets must not land in the repository.
        let repo = std::fs::canonicalize(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))?;
        if std::fs::canonicalize(&out)?.starts_with(&repo) {
            return Err(format!(
                "{} is inside the repository; Yale B sheets may not be committed, \
                 write them elsewhere (or ask for `colour` only)",
                out.display()
            )
            .into());
        }
    }
    let relighter = Relighter::new();
    let eopts = EstimateOptions {
        back: AnalyzeOptions::default().back,
        ..EstimateOptions::default()
    };

    if which == "colour" || which == "all" {
        let path = shared.join("data/faces/astronaut.png");
        let photo = LoadedPhoto::load(&path, None)?;
        let geometry = largest_face(&relighter, &photo)?;
        let reference = estimate_face(&photo, &geometry, &eopts)?;
        // A light from the image's left (the face's right) whose 9-term map is about 0 on the
        // far cheek; blue only (a yellow light: blue almost empty on one side, the paper's
        // Fig. 2), then all three channels (an underexposed side).
        for (name, channels) in [
            ("astronaut-blue-cast", [false, false, true]),
            ("astronaut-dark-side", [true, true, true]),
        ] {
            let cast = side_light(&reference.estimate.sh, channels)?;
            let input = relit_and_quantized(&photo, &reference, cast)?;
            sheet(
                &Case {
                    name,
                    input: &input,
                    reference: &photo,
                    geometry: &geometry,
                    target: reference.estimate.sh,
                    quantization: Quantization::Srgb8,
                },
                &eopts,
                &out,
            )?;
        }
    }
    if which == "yale" || which == "all" {
        // Far side in attached shadow: lights at ±70° and ±50° azimuth, two subjects each.
        for (subject, light) in [
            ("yaleB01", "A+070E+00"),
            ("yaleB01", "A-050E+00"),
            ("yaleB05", "A-070E+00"),
            ("yaleB05", "A+050E+00"),
        ] {
            let dir = shared.join("data/yale-b").join(subject);
            let load = |tag: &str| {
                let p = dir.join(format!("{subject}_P00{tag}.pgm"));
                LoadedPhoto::load(&p, Some(Transfer::Linear))
                    .map_err(|e| format!("{}: {e}", p.display()))
            };
            let front = load("A+000E+00")?;
            let side = load(light)?;
            let geometry = largest_face(&relighter, &front)?;
            let reference = estimate_face(&front, &geometry, &eopts)?;
            sheet(
                &Case {
                    name: &format!("{subject}-{light}-to-frontal"),
                    input: &side,
                    reference: &front,
                    geometry: &geometry,
                    target: reference.estimate.sh,
                    quantization: Quantization::Linear8,
                },
                &eopts,
                &out,
            )?;
        }
    }
    Ok(())
}

/// The largest face's mesh and maps (the face models' detection).
fn largest_face(relighter: &Relighter, photo: &LoadedPhoto) -> Res<Geometry> {
    let (found, mut geo) = relighter.geometry(photo, None, FaceSelect::Index(0))?;
    let (_, g) = geo.remove(0);
    let w = g.maps.window;
    let skin = g
        .maps
        .region
        .iter()
        .filter(|&&r| r == Region::Skin as u8)
        .count();
    println!(
        "{}: {found} face(s); mesh window {}×{} at ({}, {}), {skin} skin pixels",
        photo.name(),
        w.width,
        w.height,
        w.x0,
        w.y0
    );
    Ok(g)
}

/// `map` with the chosen channels replaced by a directional light from the image's left,
/// `(−0.9, 0.1, 0.42)`, plus an ambient of 0.4 % of it: its 9-term map is about 0 (≤ 0, clamped
/// by the ratio) where the normal turns right. The light's strength per channel is the map's
/// value at the frontal normal, so the lit side keeps about its brightness and colour.
fn side_light(map: &ShRgb, channels: [bool; 3]) -> Res<ShRgb> {
    use relight_sh::lights::Light;
    let front = map.eval([0.0, 0.0, 1.0]);
    let mut out = *map;
    for c in 0..3 {
        if !channels[c] {
            continue;
        }
        let mut color = [0.0f32; 3];
        color[c] = 1.0;
        let key = Light::Directional {
            direction: [-0.9, 0.1, 0.42],
            color,
            intensity: front[c].max(0.0),
        }
        .to_sh()?;
        let fill = Light::Ambient {
            color,
            intensity: 0.004 * front[c].max(0.0),
        }
        .to_sh()?;
        for i in 0..out.0.len() {
            out.0[i][c] = key.0[i][c] + fill.0[i][c];
        }
    }
    Ok(out)
}

/// `photo`'s face relit from its own map to `cast` by the ratio image (eq. 13, no repair),
/// encoded to 8-bit sRGB and decoded again: the photo a camera would have taken under `cast`
/// (texture, albedo and geometry the photo's own, so the 9-term model holds by construction),
/// with the quantization that crushes the dark side.
fn relit_and_quantized(
    photo: &LoadedPhoto,
    analysis: &relight::FaceAnalysis,
    cast: ShRgb,
) -> Res<LoadedPhoto> {
    let job = [RelightJob {
        analysis,
        target: cast,
    }];
    let opts = RelightOptions {
        repair: RepairMode::Off,
        ..RelightOptions::default()
    };
    let lin = relight::relight_faces(photo, &job, &opts)?.image;
    let mut img = image::RgbImage::new(lin.width, lin.height);
    for (dst, src) in img.pixels_mut().zip(&lin.data) {
        *dst = image::Rgb(src.map(|v| (srgb_encode(v) * 255.0).round() as u8));
    }
    let mut png = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)?;
    Ok(LoadedPhoto::decode(&png, &Limits::default(), None)?)
}

/// The face window of a full-size linear image.
fn crop(img: &LinearImage, g: &Geometry) -> Vec<[f32; 3]> {
    let win = g.maps.window;
    let mut out = Vec::with_capacity(win.width as usize * win.height as usize);
    for row in 0..win.height as usize {
        let start = (win.y0 as usize + row) * img.width as usize + win.x0 as usize;
        out.extend_from_slice(&img.data[start..start + win.width as usize]);
    }
    out
}

fn sheet(case: &Case<'_>, eopts: &EstimateOptions, out: &Path) -> Res<()> {
    let g = case.geometry;
    let analysis = estimate_face(case.input, g, eopts)?;
    let job = [RelightJob {
        analysis: &analysis,
        target: case.target,
    }];
    let run = |mode| {
        let opts = RelightOptions {
            repair: mode,
            ..RelightOptions::default()
        };
        relight::relight_faces(case.input, &job, &opts)
    };
    let off = run(RepairMode::Off)?;
    let on = run(RepairMode::On)?;
    let report = &on.faces[0].repair;

    // The inputs of the repair with E′ below: the window's crop, the eq. 13 ratio (not bounded:
    // the library's bounds are its own), old shading, robust weights, the photo's quantization.
    let win = g.maps.window;
    let (w, h) = (win.width as usize, win.height as usize);
    let original = crop(&case.input.linear, g);
    let old = &analysis.estimate.sh;
    let ratio = relight_ratio::ratio_image(
        (w, h),
        &g.maps.normals,
        old,
        &case.target,
        &RelightOptions::default().ratio,
    )?;
    let relit: Vec<[f32; 3]> = original
        .iter()
        .zip(&ratio)
        .map(|(p, r)| [p[0] * r[0], p[1] * r[1], p[2] * r[2]])
        .collect();
    let shading: Vec<[f32; 3]> = g.maps.normals.iter().map(|&n| old.eval(n)).collect();
    let input = RepairInput::new(
        w,
        h,
        &original,
        &relit,
        &ratio,
        &shading,
        &g.maps.mask,
        &g.maps.region,
    )
    .with_robust_weights(&analysis.estimate.weights)
    .with_quantization(case.quantization);
    let ro = RelightOptions::default();
    // The outlier mask for the fourth panel: the one `relight` found (on its bounded ratio).
    let mask = on.faces[0]
        .outliers
        .clone()
        .ok_or_else(|| format!("{}: relight returned no outlier mask", case.name))?;
    if mask.outliers != report.outliers || mask.causes.len() != w * h {
        return Err(format!(
            "{}: relight's outlier mask ({} pixels, {} entries) is not its report's ({}) over \
             the {w}×{h} window",
            case.name,
            mask.outliers,
            mask.causes.len(),
            report.outliers
        )
        .into());
    }

    // The same repair given the new shading E′(n) itself (`RepairInput::with_new_shading`, as
    // `relight` gives it, here on the plain eq. 13 ratio, not the library's bounded one; without
    // it the repair uses `ratio · E(n)`, which is 0 where the old map leaves the face unlit, so
    // those repaired pixels turn black). Blended through the mask as `relight` blends:
    // I + m (I′ − I).
    let new_shading: Vec<[f32; 3]> = g
        .maps
        .normals
        .iter()
        .map(|&n| case.target.eval(n).map(|v| v.max(0.0)))
        .collect();
    let with_e2 = relight_repair::run(
        &input.with_new_shading(&new_shading),
        RepairMode::On,
        &ro.outliers,
        &ro.synthesis,
        &ro.auto_rule,
    )?;
    let mut relit_e2 = relit.clone();
    with_e2.repaired.apply(&mut relit_e2);
    let after_e2: Vec<[f32; 3]> = (0..w * h)
        .map(|i| {
            let (m, o, r) = (g.maps.mask[i], original[i], relit_e2[i]);
            if m <= 0.0 || !r.iter().all(|v| v.is_finite()) {
                return o;
            }
            let m = m.min(1.0);
            std::array::from_fn(|c| o[c] + m * (r[c] - o[c]))
        })
        .collect();

    let before = crop(&off.image, g);
    let after = crop(&on.image, g);
    let reference = crop(&case.reference.linear, g);
    let changed: Vec<usize> = (0..w * h)
        .filter(|&i| before[i] != after[i] || before[i] != after_e2[i])
        .collect();
    let skin: Vec<usize> = (0..w * h)
        .filter(|&i| g.maps.mask[i] >= 0.5 && g.maps.region[i] == Region::Skin as u8)
        .collect();
    // The outliers by what marked them: too dark or saturated (what §5.1 is about), or only
    // not Lambertian (shadows, highlights — and whatever else the model does not explain).
    use relight_repair::{CAUSE_DARK, CAUSE_NON_LAMBERTIAN, CAUSE_SATURATED};
    let ldr: Vec<usize> = (0..w * h)
        .filter(|&i| mask.causes[i] & (CAUSE_DARK | CAUSE_SATURATED) != 0)
        .collect();
    let not_lambertian: Vec<usize> = (0..w * h)
        .filter(|&i| mask.causes[i] & !CAUSE_NON_LAMBERTIAN == 0 && mask.causes[i] != 0)
        .collect();
    // off → on (relight) → on with E′
    let measure = |sel: &[usize]| {
        let f = |x: Option<f64>| x.map_or("n/a".to_string(), |v| format!("{v:.2}"));
        let p = |img: &[[f32; 3]]| f(psnr_srgb(img, &reference, sel));
        let d = |img: &[[f32; 3]]| f(mean_delta_e2000(img, &reference, sel));
        format!(
            "PSNR {} → {} → {} dB, mean ΔE2000 {} → {} → {}",
            p(&before),
            p(&after),
            p(&after_e2),
            d(&before),
            d(&after),
            d(&after_e2),
        )
    };
    println!(
        "{}: {} outliers ({:.1} % of skin; dark {}, saturated {}, not Lambertian {}), {} repaired{}; \
         estimate residual {:.4}\n  off → on → on with E′, over the {} changed pixels: {}\n  \
         over all {} skin pixels (mask ≥ 0.5): {}\n  over the {} dark or saturated outliers: {}\n  \
         over the {} outliers only not Lambertian: {}",
        case.name,
        report.outliers,
        100.0 * report.outlier_share,
        report.counts.dark,
        report.counts.saturated,
        report.counts.non_lambertian,
        report.repaired_pixels,
        report.skipped.map(|s| format!(" (skipped: {s})")).unwrap_or_default(),
        analysis.estimate.residual,
        changed.len(),
        measure(&changed),
        skin.len(),
        measure(&skin),
        ldr.len(),
        measure(&ldr),
        not_lambertian.len(),
        measure(&not_lambertian),
    );
    let causes: Vec<[f32; 3]> = mask
        .to_rgb8()
        .iter()
        .map(|p| p.map(|v| srgb_decode(f32::from(v) / 255.0)))
        .collect();
    let input_crop = original;
    save(
        &out.join(format!("{}.png", case.name)),
        w,
        h,
        &[&input_crop, &before, &after, &after_e2, &causes, &reference],
        2,
    )
}

/// Panels side by side, sRGB-encoded, each enlarged `scale`× (nearest).
fn save(path: &Path, w: usize, h: usize, panels: &[&[[f32; 3]]], scale: usize) -> Res<()> {
    let mut img = image::RgbImage::new((w * panels.len() * scale) as u32, (h * scale) as u32);
    for (k, p) in panels.iter().enumerate() {
        for y in 0..h * scale {
            for x in 0..w * scale {
                let v = p[(y / scale) * w + x / scale];
                let px = v.map(|c| (srgb_encode(c) * 255.0).round() as u8);
                img.put_pixel((k * w * scale + x) as u32, y as u32, image::Rgb(px));
            }
        }
    }
    img.save(path)?;
    println!("  wrote {}", path.display());
    Ok(())
}
