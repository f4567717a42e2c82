//! Ground truth for the ratio image (eq. 8 and 13): a synthetic face with exact normals and an
//! albedo without low-frequency variation (eq. 17–18), rendered under known lighting; the maps are
//! estimated from the renders (eq. 16) and the relit render is compared with the target render.
#![allow(clippy::needless_range_loop)] // index loops mirror the math

#[path = "../../envmap/tests/common/mod.rs"]
mod common;

use common::*;
use relight_envmap::{estimate, BackMode, EstimateOptions};
use relight_ratio::{apply_ratio, ratio_image, relight_window, Ratio, RatioError, RatioOptions};
use relight_sh::rotate::{rotate, Rotation};
use relight_sh::ShRgb;

fn skin(face: &Face) -> Vec<f32> {
    face.mask
        .iter()
        .map(|&m| if m > 0.5 { 1.0 } else { 0.0 })
        .collect()
}

fn est(face: &Face, img: &[[f32; 3]], back: BackMode) -> relight_envmap::Estimate {
    let o = EstimateOptions {
        back,
        ..EstimateOptions::default()
    };
    estimate(img, &face.normals, &skin(face), &o).unwrap()
}

/// Relights (eq. 13) the window of `face` at `(x0, y0)` in `img`, `width` pixels wide, from `old`
/// to `new`, with the default options.
fn relight_face(
    img: &mut [[f32; 3]],
    width: usize,
    (x0, y0): (usize, usize),
    face: &Face,
    old: &ShRgb,
    new: &ShRgb,
) {
    let win = (x0, y0, face.n, face.n);
    let o = RatioOptions::default();
    relight_window(img, width, win, &face.normals, &face.mask, old, new, &o).unwrap();
}

/// PSNR over the pixels fully inside the mask (m = 1), where the output is the pure ratio image.
fn psnr_inside(a: &[[f32; 3]], b: &[[f32; 3]], mask: &[f32]) -> f64 {
    let inner: Vec<f32> = mask
        .iter()
        .map(|&m| if m >= 1.0 { 1.0 } else { 0.0 })
        .collect();
    psnr(a, b, &inner)
}

fn light_a() -> ShRgb {
    ambient([0.12, 0.12, 0.13]).add(&directional(unit([0.45, 0.4, 0.8]), [0.46, 0.45, 0.42]))
}

fn light_b() -> ShRgb {
    ambient([0.1, 0.09, 0.08]).add(&directional(unit([-0.6, 0.1, 0.75]), [0.55, 0.42, 0.3]))
}

#[test]
fn transfer_reproduces_the_target_render() {
    let face = face(256, 0.25);
    let (a, b) = (render_sh(&face, &light_a()), render_sh(&face, &light_b()));
    let (ea, eb) = (
        est(&face, &a, BackMode::None),
        est(&face, &b, BackMode::None),
    );
    let mut out = a.clone();
    relight_face(&mut out, face.n, (0, 0), &face, &ea.sh, &eb.sh);
    let p = psnr_inside(&out, &b, &face.mask);
    let id = psnr_inside(&a, &b, &face.mask);
    eprintln!("transfer (eq. 13): {p:.1} dB (identity {id:.1} dB)");
    assert!(p >= 45.0, "transfer PSNR {p}");
}

#[test]
fn rotation_reproduces_the_target_render() {
    let face = face(256, 0.25);
    let irr = light_a();
    let a = render_sh(&face, &irr);
    let ea = est(&face, &a, BackMode::None);
    for yaw in [-50.0, -20.0, 10.0, 35.0] {
        let r = Rotation::yaw(yaw);
        let inv = r.inverse();
        // The rotated environment, rendered directly: E'(n) = E(Mᵀ n).
        let target: Vec<[f32; 3]> = face
            .normals
            .iter()
            .zip(&face.albedo)
            .map(|(&n, al)| {
                let e = irr.eval(inv.apply(n));
                [al[0] * e[0], al[1] * e[1], al[2] * e[2]]
            })
            .collect();
        let mut out = a.clone();
        relight_face(&mut out, face.n, (0, 0), &face, &ea.sh, &rotate(&ea.sh, &r));
        let p = psnr_inside(&out, &target, &face.mask);
        eprintln!(
            "rotation (eq. 8) yaw {yaw}°: {p:.1} dB (identity {:.1} dB)",
            psnr_inside(&a, &target, &face.mask)
        );
        assert!(p >= 45.0, "yaw {yaw}: PSNR {p}");
    }
}

#[test]
fn outside_the_mask_and_window_nothing_changes() {
    let face = face(64, 0.25);
    let (w, h) = (100usize, 80usize);
    let (x0, y0) = (20usize, 9usize);
    let mut img: Vec<[f32; 3]> = (0..w * h)
        .map(|i| [(i % 97) as f32 / 97.0, 0.3, (i % 13) as f32 / 13.0])
        .collect();
    let orig = img.clone();
    let old = light_a();
    let new = light_b();
    relight_face(&mut img, w, (x0, y0), &face, &old, &new);
    let mut changed = 0;
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let inside = x >= x0 && x < x0 + face.n && y >= y0 && y < y0 + face.n;
            let m = if inside {
                face.mask[(y - y0) * face.n + (x - x0)]
            } else {
                0.0
            };
            if m <= 0.0 {
                assert_eq!(
                    img[i].map(f32::to_bits),
                    orig[i].map(f32::to_bits),
                    "pixel {x},{y}"
                );
            } else if img[i] != orig[i] {
                changed += 1;
            }
        }
    }
    assert!(changed > 1000, "the face must change: {changed}");
    // The same map before and after: bit-for-bit unchanged everywhere.
    let mut same = orig.clone();
    relight_face(&mut same, w, (x0, y0), &face, &old, &old);
    assert_eq!(same, orig);
}

#[test]
fn ratio_image_then_apply_equals_relight() {
    let face = face(96, 0.25);
    let a = render_sh(&face, &light_a());
    let (old, new) = (light_a(), light_b());
    let mut direct = a.clone();
    let win = (0, 0, face.n, face.n);
    relight_face(&mut direct, face.n, (0, 0), &face, &old, &new);
    let ratio = ratio_image(
        (face.n, face.n),
        &face.normals,
        &old,
        &new,
        &RatioOptions::default(),
    )
    .unwrap();
    let mut two = a.clone();
    apply_ratio(&mut two, face.n, win, &ratio, &face.mask).unwrap();
    assert_eq!(direct, two);
    let r = Ratio::new(&old, &new, &RatioOptions::default()).unwrap();
    for (k, n) in face.normals.iter().enumerate().step_by(37) {
        let one = r.at(*n);
        for ch in 0..3 {
            assert!((one[ch] - ratio[k][ch]).abs() <= 1e-6 * ratio[k][ch].abs().max(1.0));
            let exact = new.eval(*n)[ch].max(0.0) / old.eval(*n)[ch];
            assert!(
                (one[ch] - exact).abs() < 1e-4 * exact.max(1.0),
                "{one:?} vs {exact}"
            );
        }
    }
}

#[test]
fn tiny_or_negative_old_map_is_guarded() {
    // An old map that goes through zero and below (a strong light from +x, minus ambient).
    let mut old = directional([1.0, 0.0, 0.0], [1.0; 3]);
    old.0[0] = [0.2; 3];
    let new = ambient([0.3; 3]);
    let opts = RatioOptions::default();
    let r = Ratio::new(&old, &new, &opts).unwrap();
    let front_mean = relight_sh::basis::C00 * 0.2 + 0.5 * relight_sh::basis::C1 * old.0[2][0];
    let bound = new.eval([0.0, 0.0, 1.0])[0] / (opts.guard * front_mean.max(1e-6 / opts.guard));
    for n in [
        [-1.0, 0.0, 0.0],
        [-0.7, 0.0, 0.714],
        [0.0, 0.0, 1.0],
        [f32::NAN, 0.0, 1.0],
    ] {
        let v = r.at(n);
        assert!(
            v.iter()
                .all(|x| x.is_finite() && *x >= 0.0 && *x <= bound * 1.001),
            "{n:?}: {v:?} bound {bound}"
        );
    }
    assert_eq!(r.at([f32::NAN, 0.0, 1.0]), [1.0; 3]);
    let capped = Ratio::new(
        &old,
        &new,
        &RatioOptions {
            max_ratio: 4.0,
            ..opts
        },
    )
    .unwrap();
    assert!(capped.at([-1.0, 0.0, 0.0]).iter().all(|&x| x <= 4.0));
}

#[test]
fn bad_inputs_are_errors_and_change_nothing() {
    let mut img = vec![[0.5f32; 3]; 100];
    let n = vec![[0.0f32, 0.0, 1.0]; 16];
    let m = vec![1.0f32; 16];
    let (a, b) = (light_a(), light_b());
    let o = RatioOptions::default();
    assert!(matches!(
        relight_window(&mut img, 10, (8, 0, 4, 4), &n, &m, &a, &b, &o),
        Err(RatioError::WindowOutOfBounds { .. })
    ));
    assert!(matches!(
        relight_window(&mut img, 10, (0, 8, 4, 4), &n, &m, &a, &b, &o),
        Err(RatioError::WindowOutOfBounds { .. })
    ));
    assert!(matches!(
        relight_window(&mut img, 10, (0, 0, 4, 4), &n[..15], &m, &a, &b, &o),
        Err(RatioError::LengthMismatch { .. })
    ));
    assert!(matches!(
        relight_window(&mut img, 7, (0, 0, 4, 4), &n, &m, &a, &b, &o),
        Err(RatioError::LengthMismatch { .. })
    ));
    assert!(matches!(
        relight_window(&mut img, 10, (usize::MAX, 0, 4, 4), &n, &m, &a, &b, &o),
        Err(RatioError::WindowOutOfBounds { .. })
    ));
    let mut nan = a;
    nan.0[3][1] = f32::NAN;
    assert!(matches!(
        relight_window(&mut img, 10, (0, 0, 4, 4), &n, &m, &nan, &b, &o),
        Err(RatioError::Invalid(_))
    ));
    assert!(matches!(
        relight_window(
            &mut img,
            10,
            (0, 0, 4, 4),
            &n,
            &m,
            &a,
            &b,
            &RatioOptions {
                guard: 0.0,
                ..o.clone()
            }
        ),
        Err(RatioError::Invalid(_))
    ));
    assert_eq!(img, vec![[0.5f32; 3]; 100]);
    assert!(ratio_image((4, 5), &n, &a, &b, &o).is_err());
}

/// The ratio of `new` over `old` with the steady colour on (the default) and off.
fn steadied_and_plain(old: &ShRgb, new: &ShRgb) -> (Ratio, Ratio) {
    let plain = RatioOptions {
        steady_colour: false,
        ..RatioOptions::default()
    };
    (
        Ratio::new(old, new, &RatioOptions::default()).unwrap(),
        Ratio::new(old, new, &plain).unwrap(),
    )
}

/// A map lit from above: `a + b·y` per channel, white in front; below, where it is weak, its
/// green falls by `green_dip` relative to red and blue (`green_dip` = 0: a grey light).
fn lit_from_above(green_dip: f32) -> ShRgb {
    let mut s = ShRgb::ZERO;
    // E(n) = C00·c00 + C1·c(1,−1)·y: 0.55 in front, 0.075 at y = −0.95.
    for ch in 0..3 {
        s.0[0][ch] = 0.55 / relight_sh::basis::C00;
        s.0[1][ch] = 0.5 / relight_sh::basis::C1;
    }
    // Green gets more of its light from above: relative to red and blue it is lower below.
    s.0[1][1] += green_dip / relight_sh::basis::C1;
    s
}

/// `relight_ratio::RatioOptions::steady_colour`: where the photo's light is weak and its green
/// out of line with red and blue (the per-channel fit's noise), the ratio's colour follows the
/// maps' colours; the same lighting still gives exactly 1; a grey light or the option off is
/// eq. 13 as is.
#[test]
fn steady_colour_keeps_a_weak_light_s_odd_green_out_of_the_ratio() {
    let below = [0.0, -0.95, (1.0f32 - 0.95 * 0.95).sqrt()]; // weak: about 0.11 of the front
    let front = [0.0, 0.0, 1.0];
    let odd = lit_from_above(0.04);
    let mut target = ShRgb::ZERO;
    target.0[0] = [1.0 / relight_sh::basis::C00; 3]; // a grey, even light
    let (on, off) = steadied_and_plain(&odd, &target);
    let (r_on, r_off) = (on.at(below), off.at(below));
    let spread = |r: [f32; 3]| {
        r.iter().cloned().fold(0.0, f32::max) / r.iter().cloned().fold(f32::INFINITY, f32::min)
    };
    eprintln!(
        "below: ratio {r_off:?} as is, {r_on:?} steadied; in front {:?} / {:?}",
        off.at(front),
        on.at(front)
    );
    // As is, green's ratio stands out (its E is the lowest there); steadied, the three agree.
    assert!(spread(r_off) > 1.3, "{r_off:?}");
    assert!(spread(r_on) < 1.05, "{r_on:?}");
    // In front, where the light is strong, nothing changes.
    assert_eq!(on.at(front), off.at(front));
    // The same lighting gives exactly 1, steadied or not.
    let same = Ratio::new(&odd, &odd, &RatioOptions::default()).unwrap();
    assert_eq!(same.at(below), [1.0; 3]);
    // A grey light has no odd green: the option changes nothing.
    let grey = lit_from_above(0.0);
    let (g_on, g_off) = steadied_and_plain(&grey, &target);
    assert_eq!(g_on.at(below), g_off.at(below));
}

/// `relight_ratio::RatioOptions::steady_colour`, the channels in line: where a map's fit goes
/// through zero in one channel at a normal the photo never showed (obama2.jpg's ear lobe at yaw
/// −55: blue below 0, red not), that channel is lifted to [`relight_ratio::OUT_OF_LINE`] of the
/// largest (relative to the map's colour) instead of turning the pixel one colour; a map in
/// line is left as it is, and the same lighting still gives exactly 1.
#[test]
fn steady_colour_keeps_a_channel_that_goes_through_zero_in_line_with_the_others() {
    let c00 = relight_sh::basis::C00;
    let c1 = relight_sh::basis::C1;
    let mut old = ShRgb::ZERO;
    old.0[0] = [1.0 / c00; 3]; // grey, even: E = 1 everywhere
                               // The new light comes from the right, white but for blue, whose fit falls through zero on
                               // the left: at n = (−0.8, 0, 0.6) red and green are 0.2, blue −0.12.
    let mut new = ShRgb::ZERO;
    new.0[0] = [0.6 / c00, 0.6 / c00, 0.36 / c00];
    new.0[3] = [0.5 / c1, 0.5 / c1, 0.6 / c1];
    let n = [-0.8, 0.0, 0.6];
    let (on, off) = steadied_and_plain(&old, &new);
    let (r_on, r_off) = (on.at(n), off.at(n));
    eprintln!("through zero: ratio {r_off:?} as is, {r_on:?} steadied");
    assert_eq!(r_off[2], 0.0, "{r_off:?}");
    assert!(r_on[2] > 0.05 * r_on[0], "{r_on:?}");
    // Where the channels are in line (the lit side), nothing changes.
    let lit = [0.8, 0.0, 0.6];
    assert_eq!(on.at(lit), off.at(lit));
    let same = Ratio::new(&new, &new, &RatioOptions::default()).unwrap();
    assert_eq!(same.at(n), [1.0; 3]);
}

/// A plain fit's constant term can be negative in a channel that is lit in front (a reference
/// estimated with back none, as `relight transfer` does: kodim04.png's map had green and blue
/// constants below 0). Its colour is the light's mean where the map is above 0, so in front,
/// where its channels are in line, the ratio is eq. 13 as is (with the constant term as the
/// colour, green and blue were lifted everywhere: obama2.jpg transferred to kodim04.png's light
/// came out red).
#[test]
fn a_map_whose_constant_term_is_negative_keeps_its_colour_in_front() {
    let c00 = relight_sh::basis::C00;
    let c1 = relight_sh::basis::C1;
    let mut old = ShRgb::ZERO;
    old.0[0] = [1.0 / c00; 3];
    let mut new = ShRgb::ZERO;
    new.0[0] = [0.3 / c00, -0.05 / c00, -0.1 / c00];
    new.0[2] = [0.5 / c1, 0.6 / c1, 0.65 / c1]; // lit from the front in every channel
    let (steadied, plain) = steadied_and_plain(&old, &new);
    for n in [[0.0, 0.0, 1.0], [0.3, 0.2, 0.93], [-0.4, -0.3, 0.866]] {
        let (a, b) = (steadied.at(n), plain.at(n));
        for ch in 0..3 {
            assert!(
                (a[ch] - b[ch]).abs() <= 1e-6 * b[ch].abs(),
                "{n:?}: {a:?} vs {b:?}"
            );
        }
    }
}
