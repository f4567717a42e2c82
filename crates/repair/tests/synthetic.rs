//! Evidence for the paper's §5.1 on a synthetic face with a known answer: a face-like surface
//! with exact normals and a textured skin albedo, lit with a strong colour cast so that the blue
//! channel is nearly zero on one side (the paper's Fig. 2), quantized to 8-bit sRGB, relit to
//! neutral light with the ratio of eq. 13, and compared with the exact relit render.
// Pixel-index loops read clearer than iterator chains over several parallel buffers.
#![allow(clippy::needless_range_loop)]

mod common;

use common::*;
use relight_repair::{
    detect_outliers, repair, run, AutoRule, Outcome, OutlierOptions, RepairInput, RepairMode,
    RepairOptions,
};

struct Measured {
    psnr_before: f64,
    psnr_after: f64,
    de_before: f64,
    de_after: f64,
    p99_before: f64,
    p99_after: f64,
    affected: usize,
}

/// `--repair auto` with the default options.
fn auto_repair(input: &RepairInput<'_>) -> Outcome {
    run(
        input,
        RepairMode::Auto,
        &OutlierOptions::default(),
        &RepairOptions::default(),
        &AutoRule::default(),
    )
    .unwrap()
}

fn measure(grey: bool, size: usize) -> (Measured, Vec<[f32; 3]>, Experiment, Scene) {
    let scene = face(size, size, grey);
    let old = if grey {
        // A hard side light: the right side of the face in crushed shadow.
        light([-0.9, 0.1, 0.25], [0.9; 3], [0.0015; 3])
    } else {
        // Warm light from the left, almost no blue in the fill: blue nearly zero on the right.
        light([-0.9, 0.1, 0.25], [1.0, 0.75, 0.45], [0.08, 0.05, 0.001])
    };
    let new = light([0.1, 0.3, 0.95], [0.8; 3], [0.25; 3]);
    let fitted = if grey { [0.45; 3] } else { SKIN_ALBEDO };
    let ex = experiment(&scene, &old, &new, fitted);
    let n = scene.w * scene.h;
    let input = repair_input(&scene, &ex).with_new_shading(&ex.new_shading);
    let out = auto_repair(&input);
    assert!(
        out.report.applied,
        "auto must repair this face: {:?}",
        out.report
    );
    let repaired = out.repaired.to_image(&ex.relit);
    if let Ok(dir) = std::env::var("REPAIR_DEBUG_DIR") {
        let mask: Vec<[f32; 3]> = out
            .outliers
            .as_ref()
            .unwrap()
            .to_rgb8()
            .iter()
            .map(|p| p.map(|v| relight_repair::srgb_decode(v as f32 / 255.0)))
            .collect();
        save_sheet(
            &std::path::Path::new(&dir).join(format!(
                "synthetic-{}.png",
                if grey { "grey" } else { "colour" }
            )),
            scene.w,
            scene.h,
            &[&ex.original, &ex.exact_relit, &ex.relit, &repaired, &mask],
        );
    }
    // The affected region, defined from the exact render and independent of the detector: skin
    // whose darkest channel would be below sRGB code 12 before quantization.
    let affected: Vec<usize> = (0..n)
        .filter(|&i| {
            scene.mask[i] >= 0.5
                && scene.region[i] == 1
                && ex.exact[i].iter().cloned().fold(f32::INFINITY, f32::min)
                    < relight_repair::srgb_decode(12.0 / 255.0)
        })
        .collect();
    assert!(
        affected.len() > n / 50,
        "the scene must have a crushed side"
    );
    let m = Measured {
        psnr_before: psnr(&ex.relit, &ex.exact_relit, &affected),
        psnr_after: psnr(&repaired, &ex.exact_relit, &affected),
        de_before: mean_delta_e(&ex.relit, &ex.exact_relit, &affected),
        de_after: mean_delta_e(&repaired, &ex.exact_relit, &affected),
        p99_before: p99_error(&ex.relit, &ex.exact_relit, &affected),
        p99_after: p99_error(&repaired, &ex.exact_relit, &affected),
        affected: affected.len(),
    };
    eprintln!(
        "grey={grey} size={size}: affected {} px, outliers {} ({:.1} % of skin; dark {}, saturated {}, \
         non-Lambertian {}), PSNR {:.2} → {:.2} dB, mean ΔE2000 {:.2} → {:.2}, p99 error {:.1} → {:.1} codes",
        m.affected,
        out.report.outliers,
        100.0 * out.report.outlier_share,
        out.report.counts.dark,
        out.report.counts.saturated,
        out.report.counts.non_lambertian,
        m.psnr_before,
        m.psnr_after,
        m.de_before,
        m.de_after,
        m.p99_before,
        m.p99_after
    );
    (m, repaired, ex, scene)
}

/// The repair must gain at least `min_gain_db` of PSNR and bring the mean ΔE2000 below
/// `max_de_ratio` of what it was, over the affected region.
fn assert_improved(m: &Measured, label: &str, min_gain_db: f64, max_de_ratio: f64) {
    assert!(
        m.psnr_after > m.psnr_before + min_gain_db,
        "{label}PSNR {:.2} → {:.2}",
        m.psnr_before,
        m.psnr_after
    );
    assert!(
        m.de_after < max_de_ratio * m.de_before,
        "{label}ΔE2000 {:.2} → {:.2}",
        m.de_before,
        m.de_after
    );
}

#[test]
fn colour_cast_with_crushed_blue_is_repaired() {
    let (m, repaired, ex, scene) = measure(false, 192);
    // Measured (dev and release alike): PSNR 34.76 → 42.93 dB, mean ΔE2000 3.02 → 1.00 over
    // 8,335 px.
    assert_improved(&m, "", 6.0, 0.5);
    // Nothing outside the skin, or outside the face's mask, is touched (the mask's feathered
    // edge, 0 < m < 0.5, is relit and so may be repaired).
    for i in 0..scene.w * scene.h {
        if scene.region[i] != 1 || scene.mask[i] <= 0.0 {
            assert_eq!(
                repaired[i], ex.relit[i],
                "pixel {i} outside the skin changed"
            );
        }
    }
}

#[test]
fn greyscale_crushed_shadow_is_repaired() {
    // Every channel crushed to sRGB codes 0–3: the photo keeps only the mean there, so the
    // synthesis removes the posterization and specks but cannot recover this texture pixel for
    // pixel. Measured (dev and release alike): PSNR 29.67 → 30.28 dB, mean ΔE2000 2.21 → 2.00.
    let (m, ..) = measure(true, 192);
    assert_improved(&m, "", 0.4, 0.94);
}

/// The same two cases at the bench's scale (1024 × 1024, where the pyramid has all its levels):
/// slow in the dev profile, so run on request,
/// `cargo test --release -p relight-repair --test synthetic -- --ignored --nocapture`.
#[test]
#[ignore]
fn large_windows_are_repaired_too() {
    for grey in [false, true] {
        let (m, ..) = measure(grey, 1024);
        let (db, de) = if grey { (0.4, 0.94) } else { (6.0, 0.5) };
        assert_improved(&m, &format!("grey={grey}: "), db, de);
    }
}

#[test]
fn same_seed_same_result_other_seed_other_result() {
    let scene = face(96, 96, false);
    let old = light([-0.9, 0.1, 0.25], [1.0, 0.75, 0.45], [0.08, 0.05, 0.001]);
    let new = light([0.1, 0.3, 0.95], [0.8; 3], [0.25; 3]);
    let ex = experiment(&scene, &old, &new, SKIN_ALBEDO);
    let input = repair_input(&scene, &ex);
    let mask = detect_outliers(&input, &OutlierOptions::default()).unwrap();
    assert!(!mask.is_empty());
    let a = repair(&input, &mask, &RepairOptions::default()).unwrap();
    let b = repair(&input, &mask, &RepairOptions::default()).unwrap();
    assert_eq!(a, b);
    let c = repair(
        &input,
        &mask,
        &RepairOptions {
            seed: 99,
            ..Default::default()
        },
    )
    .unwrap();
    assert_ne!(a.pixels, c.pixels);
    // On a single thread too.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let d = pool.install(|| repair(&input, &mask, &RepairOptions::default()).unwrap());
    assert_eq!(a, d);
}

#[test]
fn auto_keeps_face_paint_that_on_re_synthesizes() {
    // The colour-cast face (blue nearly zero on its right: auto repairs there), with a patch of
    // yellow paint on its lit left cheek: off the skin's model in every channel, which the
    // ratio relights as the albedo it is. Auto must leave the paint to the ratio; `--repair
    // on`, §5.1's every outlier, re-synthesizes it from the skin around (which erased
    // kodim15.png's painted ring before auto was limited to the pixels it decides on).
    let mut scene = face(192, 192, false);
    let (w, h) = (scene.w, scene.h);
    let paint: Vec<usize> = (h / 2 - 10..h / 2 + 10)
        .flat_map(|y| (w / 4 - 10..w / 4 + 10).map(move |x| y * w + x))
        .filter(|&i| scene.region[i] == 1 && scene.mask[i] >= 1.0)
        .collect();
    assert!(paint.len() > 300, "{} paint pixels", paint.len());
    // Its inside, farther from the skin around than the dilation reaches (the skin beside it
    // has crushed blue pixels whose dilation may take the paint's edge with them).
    let inside: Vec<usize> = paint
        .iter()
        .copied()
        .filter(|&i| {
            let (x, y) = (i % w, i / w);
            (h / 2 - 7..h / 2 + 7).contains(&y) && (w / 4 - 7..w / 4 + 7).contains(&x)
        })
        .collect();
    for &i in &paint {
        scene.albedo[i] = [0.85, 0.75, 0.12];
    }
    let old = light([-0.9, 0.1, 0.25], [1.0, 0.75, 0.45], [0.08, 0.05, 0.001]);
    let new = light([0.1, 0.3, 0.95], [0.8; 3], [0.25; 3]);
    let ex = experiment(&scene, &old, &new, SKIN_ALBEDO);
    let input = repair_input(&scene, &ex).with_new_shading(&ex.new_shading);
    let go = |mode| {
        let out = run(
            &input,
            mode,
            &OutlierOptions::default(),
            &RepairOptions::default(),
            &AutoRule::default(),
        )
        .unwrap();
        assert!(out.report.applied, "{mode:?}: {:?}", out.report);
        let repaired: std::collections::HashSet<usize> =
            out.repaired.pixels.iter().map(|p| p.index).collect();
        let mask = out.outliers.unwrap();
        let on_paint = inside.iter().filter(|i| repaired.contains(i)).count();
        let marked = inside.iter().filter(|&&i| mask.is_outlier(i)).count();
        (on_paint, marked, repaired.len())
    };
    let (auto_paint, auto_marked, auto_all) = go(RepairMode::Auto);
    let (on_paint, on_marked, on_all) = go(RepairMode::On);
    eprintln!(
        "{} pixels inside the paint: auto repairs {auto_paint} of them ({auto_all} in all, {auto_marked} marked), on {on_paint} ({on_all} in all, {on_marked} marked)",
        inside.len()
    );
    assert_eq!(auto_paint, 0, "auto re-synthesized the paint");
    assert_eq!(
        auto_marked, 0,
        "auto's mask (--save-outliers) marks the paint"
    );
    assert!(
        on_paint * 2 > paint.len(),
        "on repaired {on_paint} of the paint"
    );
    assert!(
        auto_all > 1000,
        "auto still repairs the crushed blue ({auto_all})"
    );
}

#[test]
fn no_outliers_no_change() {
    // Neutral, well-exposed light relit to a similar light: nothing to repair.
    let scene = face(64, 64, false);
    let old = light([0.0, 0.2, 1.0], [0.7; 3], [0.2; 3]);
    let new = light([0.2, 0.2, 1.0], [0.7; 3], [0.2; 3]);
    let ex = experiment(&scene, &old, &new, SKIN_ALBEDO);
    let input = repair_input(&scene, &ex);
    let out = auto_repair(&input);
    assert!(!out.report.applied, "{:?}", out.report);
    assert!(out.repaired.pixels.is_empty());
}

/// CIEDE2000 as used by the evidence, checked against Sharma, Wu & Dalal (2005) test data.
#[test]
fn ciede2000_matches_sharma_2005() {
    use palette::color_difference::Ciede2000;
    use palette::Lab;
    let pairs: [([f32; 3], [f32; 3], f32); 10] = [
        ([50.0, 2.6772, -79.7751], [50.0, 0.0, -82.7485], 2.0425),
        ([50.0, 3.1571, -77.2803], [50.0, 0.0, -82.7485], 2.8615),
        ([50.0, 2.8361, -74.0200], [50.0, 0.0, -82.7485], 3.4412),
        ([50.0, 0.0, 0.0], [50.0, -1.0, 2.0], 2.3669),
        ([50.0, 2.5, 0.0], [73.0, 25.0, -18.0], 27.1492),
        ([50.0, 2.5, 0.0], [61.0, -5.0, 29.0], 22.8977),
        ([50.0, 2.5, 0.0], [56.0, -27.0, -3.0], 31.9030),
        ([50.0, 2.5, 0.0], [58.0, 24.0, 15.0], 19.4535),
        (
            [60.2574, -34.0099, 36.2677],
            [60.4626, -34.1751, 39.4387],
            1.2644,
        ),
        (
            [63.0109, -31.0961, -5.8663],
            [62.8187, -29.7946, -4.0864],
            1.2630,
        ),
    ];
    for (a, b, want) in pairs {
        let la = Lab::<palette::white_point::D65, f32>::new(a[0], a[1], a[2]);
        let lb = Lab::<palette::white_point::D65, f32>::new(b[0], b[1], b[2]);
        let got = la.difference(lb);
        assert!((got - want).abs() < 1e-3, "{a:?} {b:?}: {got} vs {want}");
    }
}
