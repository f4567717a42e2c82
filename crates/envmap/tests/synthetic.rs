//! Ground truth for the estimation of eq. 16: a synthetic face with exact normals and an albedo
//! without low-frequency variation (eq. 17–18) rendered under known coefficients.
#![allow(clippy::needless_range_loop)] // index loops mirror the math

mod common;

use common::*;
use relight_envmap::{estimate, BackMode, EstimateError, EstimateOptions};
use relight_sh::ShRgb;

fn opts(back: BackMode) -> EstimateOptions {
    EstimateOptions {
        back,
        ..EstimateOptions::default()
    }
}

/// Frontal-ish key light plus ambient, scaled to stay below white.
fn key_light() -> ShRgb {
    ambient([0.12, 0.12, 0.13]).add(&directional(unit([0.45, 0.4, 0.8]), [0.46, 0.45, 0.42]))
}

fn skin(face: &Face) -> Vec<f32> {
    face.mask
        .iter()
        .map(|&m| if m > 0.5 { 1.0 } else { 0.0 })
        .collect()
}

#[test]
fn recovers_coefficients_with_textured_albedo() {
    let face = face(256, 0.25);
    let irr = key_light();
    let img = render_sh(&face, &irr);
    let truth = radiance(&irr, BASE_ALBEDO);
    for robust in [false, true] {
        let o = EstimateOptions {
            robust,
            ..opts(BackMode::None)
        };
        let est = estimate(&img, &face.normals, &skin(&face), &o).unwrap();
        let err = coeff_error(&est.sh, &truth);
        eprintln!(
            "robust={robust}: coefficient error {:.3}% ({} pixels, residual {:.4})",
            err * 100.0,
            est.pixels,
            est.residual
        );
        assert!(err < 0.02, "robust={robust}: error {err}");
        assert_eq!(est.back, BackMode::None);
    }
}

#[test]
fn constant_albedo_is_recovered_almost_exactly() {
    let face = face(160, 0.0);
    let irr = key_light();
    let est = estimate(
        &render_sh(&face, &irr),
        &face.normals,
        &skin(&face),
        &opts(BackMode::None),
    )
    .unwrap();
    let err = coeff_error(&est.sh, &radiance(&irr, BASE_ALBEDO));
    assert!(err < 1e-3, "error {err}");
    assert!(est.residual < 1e-4, "residual {}", est.residual);
}

#[test]
fn symmetric_fits_the_z_even_terms_and_auto_chooses_it_for_side_light() {
    let face = face(200, 0.25);
    // Two lights from the sides: the truth is even in z.
    let irr = ambient([0.1; 3])
        .add(&directional(unit([1.0, 0.2, 0.0]), [0.5, 0.45, 0.4]))
        .add(&directional(unit([-1.0, 0.3, 0.0]), [0.25, 0.3, 0.4]));
    let truth = radiance(&irr, BASE_ALBEDO);
    for z in relight_envmap::Z_ODD {
        assert!(truth.0[z].iter().all(|v| v.abs() < 1e-6));
    }
    let img = render_sh(&face, &irr);
    let est = estimate(
        &img,
        &face.normals,
        &skin(&face),
        &opts(BackMode::Symmetric),
    )
    .unwrap();
    let err = coeff_error(&est.sh, &truth);
    eprintln!("symmetric: coefficient error {:.3}%", err * 100.0);
    assert!(err < 0.02, "error {err}");
    for z in relight_envmap::Z_ODD {
        assert_eq!(est.sh.0[z], [0.0; 3]);
    }
    let auto = estimate(&img, &face.normals, &skin(&face), &opts(BackMode::Auto)).unwrap();
    assert_eq!(auto.back, BackMode::Symmetric);
    assert_eq!(auto.sh, est.sh);
}

#[test]
fn dark_back_keeps_the_front_and_darkens_the_back() {
    let face = face(200, 0.25);
    let irr = ambient([0.05; 3]).add(&directional(unit([0.15, 0.25, 0.95]), [0.8, 0.75, 0.7]));
    let img = render_sh(&face, &irr);
    let plain = estimate(&img, &face.normals, &skin(&face), &opts(BackMode::None)).unwrap();
    let auto = estimate(&img, &face.normals, &skin(&face), &opts(BackMode::Auto)).unwrap();
    assert_eq!(
        auto.back,
        BackMode::Dark,
        "a frontal light must select dark"
    );
    let dark = estimate(&img, &face.normals, &skin(&face), &opts(BackMode::Dark)).unwrap();
    assert_eq!(dark.sh, auto.sh);
    // The front: on the face's normals the dark map still matches the data.
    let (mut se, mut sum, mut k) = (0.0f64, 0.0f64, 0usize);
    for (n, w) in face.normals.iter().zip(&dark.weights) {
        if *w > 0.0 {
            let (e, p) = (dark.sh.eval(*n), plain.sh.eval(*n));
            for ch in 0..3 {
                se += f64::from(e[ch] - p[ch]).powi(2);
                sum += f64::from(p[ch]);
            }
            k += 3;
        }
    }
    let front = (se / k as f64).sqrt() / (sum / k as f64);
    eprintln!(
        "dark: RMS change of the map on the face's normals {:.2}% of its mean",
        front * 100.0
    );
    assert!(front < 0.03, "front change {front}");
    // Straight behind: about 0, and nowhere clearly negative.
    let front = dark.sh.eval([0.0, 0.0, 1.0]);
    let back = dark.sh.eval([0.0, 0.0, -1.0]);
    let plain_back = plain.sh.eval([0.0, 0.0, -1.0]);
    eprintln!("E(+z) {front:?}, dark E(−z) {back:?}, plain E(−z) {plain_back:?}");
    for ch in 0..3 {
        assert!(
            back[ch].abs() < 0.05 * front[ch],
            "E(-z) {back:?} vs E(+z) {front:?}"
        );
    }
    let mut min = f32::INFINITY;
    for i in 0..2000 {
        let z = 1.0 - (2.0 * i as f32 + 1.0) / 2000.0;
        let r = (1.0 - z * z).sqrt();
        let phi = 2.399_963 * i as f32;
        let e = dark.sh.eval([r * phi.cos(), r * phi.sin(), z]);
        min = min.min(e[0].min(e[1]).min(e[2]));
    }
    eprintln!("dark: min over the sphere {min:.4}");
    assert!(min > -0.02 * front[1], "min {min}");
}

#[test]
fn robust_fit_ignores_highlights_and_cast_shadows() {
    let face = face(256, 0.25);
    let irr = key_light();
    let mut img = render_sh(&face, &irr);
    let truth = radiance(&irr, BASE_ALBEDO);
    let n = face.n;
    let mut outlier = vec![false; img.len()];
    for r in 0..n {
        for c in 0..n {
            let (u, v) = (c as f32 / n as f32, r as f32 / n as f32);
            let i = r * n + c;
            // A specular highlight on the forehead and a cast shadow beside the nose.
            if (u - 0.55).powi(2) + (v - 0.25).powi(2) < 0.006 {
                for ch in 0..3 {
                    img[i][ch] = (img[i][ch] + 0.35).min(0.95);
                }
                outlier[i] = true;
            }
            if (u - 0.4).abs() < 0.06 && (v - 0.55).abs() < 0.12 {
                for ch in 0..3 {
                    img[i][ch] *= 0.35;
                }
                outlier[i] = true;
            }
        }
    }
    let prior = skin(&face);
    let share = outlier
        .iter()
        .zip(&prior)
        .filter(|(o, p)| **o && **p > 0.0)
        .count() as f32
        / prior.iter().filter(|p| **p > 0.0).count() as f32;
    let plain = estimate(
        &img,
        &face.normals,
        &prior,
        &EstimateOptions {
            robust: false,
            ..opts(BackMode::None)
        },
    )
    .unwrap();
    let robust = estimate(&img, &face.normals, &prior, &opts(BackMode::None)).unwrap();
    let (ep, er) = (
        coeff_error(&plain.sh, &truth),
        coeff_error(&robust.sh, &truth),
    );
    let mean_w = |sel: bool| {
        let (s, k) = outlier
            .iter()
            .zip(&robust.weights)
            .zip(&prior)
            .filter(|((o, _), p)| **o == sel && **p > 0.0)
            .fold((0.0, 0), |(s, k), ((_, w), _)| (s + w, k + 1));
        s / k as f32
    };
    eprintln!(
        "outliers {:.1}% of skin: plain error {:.2}%, robust {:.2}%; mean weight outliers {:.3}, inliers {:.3}",
        share * 100.0, ep * 100.0, er * 100.0, mean_w(true), mean_w(false)
    );
    assert!(er < 0.02, "robust error {er}");
    assert!(
        ep > 3.0 * er,
        "the outliers should bend the plain fit: plain {ep}, robust {er}"
    );
    assert!(mean_w(true) < 0.1);
    assert!(mean_w(false) > 0.8);
    assert!(robust.residual < plain.residual);
}

#[test]
fn excluded_pixels_get_weight_zero() {
    let face = face(128, 0.25);
    let mut img = render_sh(&face, &key_light());
    img[face.n * 64 + 64] = [0.99, 0.5, 0.5]; // saturated red
    img[face.n * 64 + 65] = [0.005, 0.2, 0.2]; // near-black red
    img[face.n * 64 + 66] = [f32::NAN, 0.2, 0.2];
    let prior = skin(&face);
    let est = estimate(&img, &face.normals, &prior, &EstimateOptions::default()).unwrap();
    assert_eq!(est.weights.len(), img.len());
    for k in 64..67 {
        assert_eq!(est.weights[face.n * 64 + k], 0.0);
    }
    for (w, p) in est.weights.iter().zip(&prior) {
        assert!(*w >= 0.0 && *w <= *p);
    }
    assert_eq!(est.pixels, est.weights.iter().filter(|w| **w > 0.0).count());
}

#[test]
fn degenerate_normals_give_finite_maps() {
    // Every normal the same: only E at that normal is known.
    let normals = vec![[0.0f32, 0.0, 1.0]; 1000];
    let rgb = vec![[0.5f32, 0.4, 0.3]; 1000];
    let w = vec![1.0f32; 1000];
    for back in [
        BackMode::Auto,
        BackMode::None,
        BackMode::Dark,
        BackMode::Symmetric,
    ] {
        let est = estimate(&rgb, &normals, &w, &opts(back)).unwrap();
        assert!(est.sh.is_finite());
        let e = est.sh.eval([0.0, 0.0, 1.0]);
        if back != BackMode::Dark {
            for ch in 0..3 {
                assert!((e[ch] - rgb[0][ch]).abs() < 0.01, "{back:?}: {e:?}");
            }
        }
        assert!(est.light_direction.iter().all(|v| v.is_finite()));
    }
    // A narrow cone (5°) of normals: still finite and fits the data.
    let face = face(64, 0.0);
    let cone: Vec<[f32; 3]> = face
        .normals
        .iter()
        .map(|n| unit([n[0] * 0.08, n[1] * 0.08, n[2]]))
        .collect();
    let img = render_sh(
        &Face {
            n: 64,
            normals: cone.clone(),
            albedo: face.albedo.clone(),
            mask: face.mask.clone(),
        },
        &key_light(),
    );
    let est = estimate(&img, &cone, &skin(&face), &opts(BackMode::None)).unwrap();
    assert!(est.sh.is_finite());
    assert!(est.residual < 0.01, "residual {}", est.residual);
}

#[test]
fn bad_inputs_are_errors() {
    let n = vec![[0.0f32, 0.0, 1.0]; 40];
    let c = vec![[0.5f32; 3]; 40];
    let w = vec![1.0f32; 40];
    assert!(matches!(
        estimate(&c, &n, &w, &EstimateOptions::default()),
        Err(EstimateError::TooFewPixels {
            usable: 40,
            required: 50
        })
    ));
    assert!(matches!(
        estimate(&c, &n[..39], &w, &EstimateOptions::default()),
        Err(EstimateError::LengthMismatch { .. })
    ));
    let face = face(64, 0.0);
    let img = render_sh(&face, &key_light());
    let nan_normals = vec![[f32::NAN; 3]; img.len()];
    assert!(matches!(
        estimate(&img, &nan_normals, &face.mask, &EstimateOptions::default()),
        Err(EstimateError::TooFewPixels { usable: 0, .. })
    ));
    let zero = vec![0.0f32; img.len()];
    assert!(matches!(
        estimate(&img, &face.normals, &zero, &EstimateOptions::default()),
        Err(EstimateError::TooFewPixels { usable: 0, .. })
    ));
    let bad = EstimateOptions {
        dark_threshold: 0.9,
        saturation_threshold: 0.5,
        ..EstimateOptions::default()
    };
    assert!(matches!(
        estimate(&img, &face.normals, &face.mask, &bad),
        Err(EstimateError::InvalidOption(_))
    ));
    let msg = EstimateError::TooFewPixels {
        usable: 3,
        required: 50,
    }
    .to_string();
    assert!(!msg.contains('\n'));
}

fn angle_deg(a: [f32; 3], b: [f32; 3]) -> f32 {
    let d = (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]).clamp(-1.0, 1.0);
    d.acos().to_degrees()
}

#[test]
fn light_direction_of_a_point_light() {
    // A real point light (clamped cosine, not band-limited) over the face: the 4-term fit's
    // direction against the l = 1 band of the 9-term map.
    let face = face(200, 0.25);
    let prior = skin(&face);
    let mut e4 = Vec::new();
    let mut e9 = Vec::new();
    for (az, el) in [
        (0.0f32, 0.0f32),
        (20.0, 0.0),
        (-35.0, 10.0),
        (50.0, -15.0),
        (-60.0, 20.0),
        (10.0, 40.0),
        (70.0, 0.0),
        (-25.0, -30.0),
    ] {
        let (a, e) = (az.to_radians(), el.to_radians());
        let d = [a.sin() * e.cos(), e.sin(), a.cos() * e.cos()];
        let img: Vec<[f32; 3]> = face
            .normals
            .iter()
            .zip(&face.albedo)
            .map(|(n, al)| {
                let s = 0.08 + 0.8 * (n[0] * d[0] + n[1] * d[1] + n[2] * d[2]).max(0.0);
                [al[0] * s, al[1] * s, al[2] * s]
            })
            .collect();
        let est = estimate(&img, &face.normals, &prior, &opts(BackMode::None)).unwrap();
        e4.push(angle_deg(est.light_direction, d));
        e9.push(angle_deg(est.map_direction, d));
    }
    let med = |v: &mut Vec<f32>| {
        v.sort_by(f32::total_cmp);
        (v[v.len() / 2 - 1] + v[v.len() / 2]) / 2.0
    };
    eprintln!("direction errors 4-term {e4:?}\n  9-term l=1 {e9:?}");
    let (m4, m9) = (med(&mut e4), med(&mut e9));
    eprintln!("median angular error: 4-term {m4:.1}°, 9-term l=1 band {m9:.1}°");
    assert!(m4 < 10.0, "4-term median {m4}");
}

/// RMS of `a − b` over the sphere's directions with z < −0.2 (behind the face), per channel
/// relative to `scale`.
fn back_error(a: &ShRgb, b: &ShRgb, scale: f32) -> f32 {
    let (mut se, mut k) = (0.0f64, 0usize);
    for i in 0..4000 {
        let z = 1.0 - (2.0 * i as f32 + 1.0) / 4000.0;
        if z > -0.2 {
            continue;
        }
        let r = (1.0 - z * z).sqrt();
        let phi = 2.399_963 * i as f32;
        let n = [r * phi.cos(), r * phi.sin(), z];
        let (ea, eb) = (a.eval(n), b.eval(n));
        for ch in 0..3 {
            se += f64::from(ea[ch] - eb[ch]).powi(2);
            k += 1;
        }
    }
    ((se / k as f64).sqrt() as f32) / scale
}

#[test]
fn light_back_continues_a_side_light_with_ambient_behind_the_face() {
    let face = face(200, 0.25);
    // One distant light from the image's right and a little above, with ambient, rendered with
    // the exact clamped cosine (attached shadow on the far cheek), not a band-limited map.
    let d = unit([0.87, 0.17, 0.47]);
    let (amb, key) = ([0.14f32, 0.13, 0.15], [0.62f32, 0.6, 0.55]);
    let img: Vec<[f32; 3]> = face
        .normals
        .iter()
        .zip(&face.albedo)
        .map(|(n, a)| {
            let c = (n[0] * d[0] + n[1] * d[1] + n[2] * d[2]).max(0.0);
            [0, 1, 2].map(|k| a[k] * (amb[k] + key[k] * c))
        })
        .collect();
    // The truth's map: the order-2 expansion of the same light (eq. 14–16).
    let irr = ambient(amb.map(|v| v / std::f32::consts::PI)).add(&directional(d, key));
    let truth = radiance(&irr, BASE_ALBEDO);
    let scale = truth.eval([0.0, 0.0, 1.0])[1];
    let mut errors = Vec::new();
    for back in [BackMode::Light, BackMode::Dark, BackMode::Symmetric] {
        let est = estimate(&img, &face.normals, &skin(&face), &opts(back)).unwrap();
        assert_eq!(est.back, back);
        let err = back_error(&est.sh, &truth, scale);
        eprintln!(
            "{}: RMS error behind the face {:.1}% of E(+z)",
            back.name(),
            err * 100.0
        );
        errors.push(err);
        if back == BackMode::Light {
            // In front, on the face's own normals, the map still follows the photo.
            let mut worst = 0.0f32;
            for (n, w) in face.normals.iter().zip(&est.weights) {
                if *w > 0.0 {
                    let (e, t) = (est.sh.eval(*n), truth.eval(*n));
                    for ch in 0..3 {
                        worst = worst.max((e[ch] - t[ch]).abs() / scale);
                    }
                }
            }
            eprintln!(
                "light: largest error on the face's normals {:.1}% of E(+z)",
                worst * 100.0
            );
            // (The order-2 map itself is up to ≈ 6 % off the exact clamped cosine.)
            assert!(worst < 0.1, "front error {worst}");
        }
    }
    let (light, dark, symmetric) = (errors[0], errors[1], errors[2]);
    assert!(light < 0.12, "light back error {light}");
    assert!(
        light < 0.25 * dark.min(symmetric),
        "light {light}, dark {dark}, symmetric {symmetric}"
    );
}

/// The estimate does not depend on how many threads run it: the final pass's sums are taken in
/// the input's order, not in the order of rayon's reduction, which follows the work's split and so
/// the threads' timing. (A guard of that property: on this input the reduction gave the same bits
/// too, its f64 sums rounded to f32 coefficients; docs/notes/head.md, session 18, for the
/// run-to-run change of `relight bench head` that prompted it.)
#[test]
fn the_estimate_is_the_same_to_the_bit_on_any_number_of_threads() {
    let face = face(640, 0.25);
    let img = render_sh(&face, &key_light());
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("thread pool")
            .install(|| estimate(&img, &face.normals, &skin(&face), &opts(BackMode::Dark)))
            .expect("estimate")
    };
    let one = run(1);
    for threads in [2, 3, 5, 8] {
        let other = run(threads);
        assert_eq!(other.sh, one.sh, "{threads} threads");
        assert_eq!(other.weights, one.weights, "{threads} threads");
    }
}
