//! Ground truth with a real albedo (issue 7, item 6): the Lee Perry-Smith head scan from
//! ../shared/data/heads, rasterized with its true (interpolated vertex) normals and its albedo map,
//! lit by known maps; estimation (eq. 16) then transfer (eq. 13) and rotation (eq. 8) are compared
//! with the directly rendered target inside the face. Real skin has low-frequency albedo variation
//! (lips, brows, cheeks), which the paper's eq. 17–18 assume away, so the error here is the
//! method's own, not the geometry's.
//!
//! Needs the reference data (../shared or $RELIGHT_SHARED): skipped without it, an error under
//! RELIGHT_REQUIRE_SHARED.
#![allow(clippy::needless_range_loop)] // index loops mirror the math

#[path = "../../envmap/tests/common/mod.rs"]
mod common;

use common::{ambient, directional, psnr, unit};
use relight_envmap::{estimate, BackMode, EstimateOptions};
use relight_ratio::{relight_window, RatioOptions};
use relight_sh::rotate::{rotate, Rotation};
use relight_sh::ShRgb;
use relight_testdata::headscan::{rasterize, Head};

fn light_a() -> ShRgb {
    ambient([0.2, 0.2, 0.21]).add(&directional(unit([0.45, 0.4, 0.8]), [0.75, 0.72, 0.68]))
}

fn light_b() -> ShRgb {
    ambient([0.16, 0.15, 0.14]).add(&directional(unit([-0.6, 0.1, 0.75]), [0.9, 0.7, 0.5]))
}

fn est(img: &[[f32; 3]], head: &Head, mask: &[f32], back: BackMode) -> relight_envmap::Estimate {
    estimate(
        img,
        &head.normals,
        mask,
        &EstimateOptions {
            back,
            ..EstimateOptions::default()
        },
    )
    .unwrap()
}

fn relit(src: &[[f32; 3]], head: &Head, mask: &[f32], old: &ShRgb, new: &ShRgb) -> Vec<[f32; 3]> {
    let mut out = src.to_vec();
    relight_window(
        &mut out,
        head.n,
        (0, 0, head.n, head.n),
        &head.normals,
        mask,
        old,
        new,
        &RatioOptions::default(),
    )
    .unwrap();
    out
}

#[test]
fn head_scan_transfer_and_rotation_with_true_normals() {
    let Some(head) = rasterize(384) else { return };
    let mask = head.mask();
    let px = mask.iter().filter(|m| **m > 0.0).count();
    assert!(
        px > 30_000,
        "the head covers too few pixels ({px}): wrong orientation?"
    );
    let (a, b) = (
        head.render(|n| light_a().eval(n)),
        head.render(|n| light_b().eval(n)),
    );
    let ea = est(&a, &head, &mask, BackMode::None);
    let eb = est(&b, &head, &mask, BackMode::None);
    let t = psnr(&relit(&a, &head, &mask, &ea.sh, &eb.sh), &b, &mask);
    eprintln!(
        "head, {px} face pixels: transfer A→B {t:.1} dB (identity {:.1} dB)",
        psnr(&a, &b, &mask)
    );
    let mut worst = f64::INFINITY;
    for yaw in [-35.0, -20.0, 20.0, 35.0] {
        let r = Rotation::yaw(yaw);
        let inv = r.inverse();
        let target = head.render(|n| light_a().eval(inv.apply(n)));
        let p = psnr(
            &relit(&a, &head, &mask, &ea.sh, &rotate(&ea.sh, &r)),
            &target,
            &mask,
        );
        eprintln!(
            "head: rotation yaw {yaw:+}°: {p:.1} dB (identity {:.1} dB)",
            psnr(&a, &target, &mask)
        );
        worst = worst.min(p);
    }
    // The prototype reached 36–39 dB with true normals. These floors sit just under what this
    // implementation measured (transfer 45.8 dB; rotation 28.8 dB at −35°, 39.2 dB at +20°; see
    // docs/notes/estimation.md), so a regression fails.
    assert!(t >= 44.5, "transfer {t:.1} dB");
    assert!(worst >= 28.0, "rotation worst {worst:.1} dB");
}

/// The back assumptions (§6) on rotations of a light that is not band-limited: a point light
/// (clamped cosine) plus ambient, from the front and from the side.
#[test]
fn back_modes_on_point_light_rotation() {
    let Some(head) = rasterize(256) else { return };
    let mask = head.mask();
    let point = |d: [f32; 3], amb: f32| {
        move |n: [f32; 3]| {
            let s = amb + 0.8 * (n[0] * d[0] + n[1] * d[1] + n[2] * d[2]).max(0.0);
            [s; 3]
        }
    };
    let yaw_dir = |az: f32, el: f32| {
        let (a, e) = (az.to_radians(), el.to_radians());
        [a.sin() * e.cos(), e.sin(), a.cos() * e.cos()]
    };
    let mut table = String::new();
    let mut mean = std::collections::BTreeMap::new();
    for (name, az, el) in [("front", 10.0f32, 15.0f32), ("side", 65.0, 10.0)] {
        let d = yaw_dir(az, el);
        let src = head.render(point(d, 0.1));
        for back in [
            BackMode::None,
            BackMode::Symmetric,
            BackMode::Dark,
            BackMode::Auto,
        ] {
            let e = est(&src, &head, &mask, back);
            let mut row = format!(
                "{name:5} light, back {:9} (applied {:9})",
                back.name(),
                e.back.name()
            );
            for delta in [-50.0f32, -35.0, -20.0, -10.0, 10.0, 20.0, 35.0, 50.0] {
                let r = Rotation::yaw(f64::from(delta));
                let target = head.render(point(r.apply(d), 0.1));
                let p = psnr(
                    &relit(&src, &head, &mask, &e.sh, &rotate(&e.sh, &r)),
                    &target,
                    &mask,
                );
                row += &format!(" {p:5.1}");
                *mean.entry((name, back.name())).or_insert(0.0) += p / 8.0;
            }
            table += &row;
            table += "\n";
        }
    }
    eprintln!("PSNR (dB) for yaw Δ = −50 −35 −20 −10 +10 +20 +35 +50:\n{table}");
    eprintln!("means: {mean:?}");
    // What §6 claims, measured: for a light from the front the dark back beats the symmetric one
    // and the plain fit; for a light from the side the symmetric back beats the dark one; and auto
    // picks the better of the two in both cases.
    let m = |a: &str, b: &str| mean[&(a, b)];
    assert!(m("front", "dark") > m("front", "symmetric") + 1.0);
    assert!(m("front", "dark") > m("front", "none"));
    assert!(m("side", "symmetric") > m("side", "dark") + 1.0);
    assert_eq!(m("front", "auto"), m("front", "dark"));
    assert_eq!(m("side", "auto"), m("side", "symmetric"));
}
