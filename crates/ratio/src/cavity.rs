//! Creases and cavities keep their place in the light: a bound on the ratio image (eq. 13) for
//! pixels darker than the skin around them.
//!
//! The face mesh is smooth where the face folds: at the closed lips' line, the nostrils' wings,
//! the eyelids' creases its normals turn sharply (down under the upper lip, sideways into the
//! nostril), and the pixels there are dark because the fold shadows them, which the ratio
//! `E′(n)/E(n)` of two smooth irradiances cannot know. A light from below or the side then makes
//! the ratio there many times the ratio of the surface around, and the dark line comes out as a
//! bright, often coloured, line (biden.jpg's lips and nostrils under Poly Haven's sunset: an
//! orange-white line). A crease is lit no more than the surface around it: a pixel darker than
//! its neighbourhood in the photo (luminance below [`DARKER`] × the neighbourhood's mean) takes
//! a ratio whose luminance is at most the mean ratio of the surface around it (the
//! neighbourhood's pixels that are not creases themselves), its colour kept (the three
//! channels scaled alike). The fold's other side, the lower lip's top edge under the crease, is
//! not dark but its normals face up into the mouth: no pixel's ratio may exceed [`SPIKE`] × the
//! mean ratio around it (over a few pixels, a smooth surface's irradiance ratio changes little;
//! measured on biden.jpg under sunset.exr: 6.5 at the lower lip's edge against 0.9 around). The
//! bound only ever lowers a ratio, and only where it spikes above its surroundings: on smooth
//! skin the mean ratio around a pixel is its own.

/// A pixel counts as a crease when its luminance is below this share of its neighbourhood's.
pub const DARKER: f32 = 0.9;
/// From this share of its neighbourhood's luminance down, a pixel is a crease in full.
pub const FULLY_DARK: f32 = 0.7;
/// The most any other pixel's ratio may exceed the mean ratio of the surface around it.
pub const SPIKE: f32 = 1.5;
/// A feature pixel brighter than this many times the skin around (a tooth) is left alone.
pub const BRIGHTER: f32 = 2.0;
/// Rounds of the bound: each lowers the spikes, and with them the mean the next compares with.
const ROUNDS: usize = 4;

/// Rec. 709 luminance weights.
const LUMA: [f32; 3] = [0.2126, 0.7152, 0.0722];

fn lum(p: &[f32; 3]) -> f32 {
    LUMA[0] * p[0] + LUMA[1] * p[1] + LUMA[2] * p[2]
}

/// Bounds the ratio of the creases among the pixels `keep` marks (the face's own: skin, lips,
/// nostrils, brows) of a `w × h` window: `original` its linear pixels, `ratio` the ratio image,
/// the neighbourhood a square of `radius` pixels around each pixel over the `keep` pixels.
/// Returns how many ratios were lowered.
///
/// # Panics
/// When the buffers are not `w × h` long.
pub fn bound_creases(
    ratio: &mut [[f32; 3]],
    original: &[[f32; 3]],
    keep: &[bool],
    w: usize,
    h: usize,
    radius: usize,
) -> usize {
    let n = w * h;
    assert!(ratio.len() == n && original.len() == n && keep.len() == n);
    if n == 0 {
        return 0;
    }
    // Pass 1: which kept pixels are creases (darker than the mean of the kept pixels around).
    let valid: Vec<bool> = (0..n)
        .map(|i| keep[i] && original[i].iter().chain(&ratio[i]).all(|v| v.is_finite()))
        .collect();
    let lums: Vec<f32> = original.iter().map(|p| lum(p).max(0.0)).collect();
    let (s_i, c_i) = integral(w, h, |i| valid[i].then_some(lums[i]));
    // How much of a crease each pixel is: 0 at DARKER × the mean around, 1 from FULLY_DARK ×
    // it (a soft step, so the noise of the photo does not turn the bound on and off from one
    // pixel to the next).
    let depth: Vec<f32> = (0..n)
        .map(|i| {
            let (x, y) = (i % w, i / w);
            if !valid[i] {
                return 0.0;
            }
            box_mean(&s_i, &c_i, w, h, x, y, radius).map_or(0.0, |m| {
                ((DARKER * m - lums[i]) / ((DARKER - FULLY_DARK) * m).max(1e-12)).clamp(0.0, 1.0)
            })
        })
        .collect();
    let crease: Vec<bool> = depth.iter().map(|&d| d > 0.0).collect();
    // Pass 2: the mean ratio of the surface around, creases left out (a crease is a line a few
    // pixels wide: its own ratios would raise the mean), and a spike's own ratio lowered
    // before the next round's mean (a spike is a few pixels wide too).
    let mut lowered = vec![false; n];
    for _ in 0..ROUNDS {
        let rl: Vec<f32> = ratio.iter().map(|r| lum(r).max(0.0)).collect();
        let (s_r, c_r) = integral(w, h, |i| (valid[i] && !crease[i]).then_some(rl[i]));
        let mut changed = false;
        for i in 0..n {
            if !valid[i] {
                continue;
            }
            let (x, y) = (i % w, i / w);
            let Some(around) = box_mean(&s_r, &c_r, w, h, x, y, radius) else {
                continue;
            };
            // SPIKE × the mean for any pixel, down to the mean itself for a full crease.
            let cap = around * (SPIKE - (SPIKE - 1.0) * depth[i]);
            if rl[i] > cap * (1.0 + 1e-4) && rl[i] > 0.0 {
                let k = cap / rl[i];
                for v in ratio[i].iter_mut() {
                    *v *= k;
                }
                lowered[i] = true;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    lowered.iter().filter(|&&l| l).count()
}

/// The face's folded features (the lips, the nostrils) and what bounds their ratio.
pub struct Features<'a> {
    /// The feature pixels of the window.
    pub feature: &'a [bool],
    /// The face's pixels (skin and features) whose normals make the smooth surface.
    pub face: &'a [bool],
    /// The window's unit normals.
    pub normals: &'a [[f32; 3]],
    /// The skin pixels (their luminance tells a tooth from a fold).
    pub skin: &'a [bool],
}

/// Bounds the ratio of the face's folded features by the ratio of the smooth surface there: at
/// most [`SPIKE`] × `ratio_of` at the normal averaged over the face's pixels within `radius`
/// (the fold's turn smoothed out, the face's broad shape kept), the colour kept. The lips'
/// whole inner band has the fold's normals (turned up and down into the mouth), too wide for
/// [`bound_creases`]' neighbourhood to see it as a spike. Feature pixels far brighter than the
/// skin around (from [`BRIGHTER`] / 1.5 to [`BRIGHTER`] × its luminance in `original`, a soft
/// step: teeth) are left alone. Returns how many ratios were lowered.
///
/// # Panics
/// When the buffers are not `w × h` long.
pub fn bound_features(
    ratio: &mut [[f32; 3]],
    original: &[[f32; 3]],
    f: &Features<'_>,
    ratio_of: &crate::Ratio,
    (w, h): (usize, usize),
    radius: usize,
) -> usize {
    let n = w * h;
    assert!(
        ratio.len() == n
            && original.len() == n
            && f.feature.len() == n
            && f.face.len() == n
            && f.normals.len() == n
            && f.skin.len() == n
    );
    let il: Vec<f32> = original.iter().map(lum).collect();
    let finite = |i: usize| il[i].is_finite() && f.normals[i].iter().all(|v| v.is_finite());
    let (si, ci) = integral(w, h, |i| (f.skin[i] && finite(i)).then_some(il[i].max(0.0)));
    let comp = |k: usize| {
        integral(w, h, |i| {
            (f.face[i] && finite(i)).then_some(f.normals[i][k])
        })
    };
    let (nx, cn) = comp(0);
    let (ny, _) = comp(1);
    let (nz, _) = comp(2);
    let mut lowered = 0;
    for i in 0..n {
        if !f.feature[i] {
            continue;
        }
        let rl = lum(&ratio[i]);
        let (x, y) = (i % w, i / w);
        let (Some(skin_lum), Some(mx), Some(my), Some(mz)) = (
            box_mean(&si, &ci, w, h, x, y, radius),
            box_mean(&nx, &cn, w, h, x, y, radius),
            box_mean(&ny, &cn, w, h, x, y, radius),
            box_mean(&nz, &cn, w, h, x, y, radius),
        ) else {
            continue;
        };
        let len = (mx * mx + my * my + mz * mz).sqrt();
        if !(rl > 0.0 && len > 1e-3) {
            continue;
        }
        let smooth = lum(&ratio_of.at([mx / len, my / len, mz / len]));
        let t = ((BRIGHTER * skin_lum - il[i])
            / ((BRIGHTER - BRIGHTER / 1.5) * skin_lum).max(1e-12))
        .clamp(0.0, 1.0);
        let cap = SPIKE * smooth.max(0.0);
        if t > 0.0 && rl > cap {
            let k = 1.0 - t * (1.0 - cap / rl);
            for v in ratio[i].iter_mut() {
                *v *= k;
            }
            lowered += 1;
        }
    }
    lowered
}

/// Integral images (sum, count) of `value(i)` over a `w × h` window, `None` left out.
fn integral(w: usize, h: usize, value: impl Fn(usize) -> Option<f32>) -> (Vec<f64>, Vec<u32>) {
    let iw = w + 1;
    let mut sum = vec![0.0f64; iw * (h + 1)];
    let mut cnt = vec![0u32; iw * (h + 1)];
    for y in 0..h {
        let (mut rs, mut rc) = (0.0f64, 0u32);
        for x in 0..w {
            if let Some(v) = value(y * w + x) {
                rs += f64::from(v);
                rc += 1;
            }
            let o = (y + 1) * iw + x + 1;
            sum[o] = sum[o - iw] + rs;
            cnt[o] = cnt[o - iw] + rc;
        }
    }
    (sum, cnt)
}

/// Mean of the integral images over the square of `radius` around (x, y); `None` with fewer
/// than 2 values.
fn box_mean(
    sum: &[f64],
    cnt: &[u32],
    w: usize,
    h: usize,
    x: usize,
    y: usize,
    radius: usize,
) -> Option<f32> {
    let iw = w + 1;
    let (x0, x1) = (x.saturating_sub(radius), (x + radius + 1).min(w));
    let (y0, y1) = (y.saturating_sub(radius), (y + radius + 1).min(h));
    let at = |yy: usize, xx: usize| yy * iw + xx;
    let c = cnt[at(y1, x1)] + cnt[at(y0, x0)] - cnt[at(y0, x1)] - cnt[at(y1, x0)];
    if c < 2 {
        return None;
    }
    let s = sum[at(y1, x1)] + sum[at(y0, x0)] - sum[at(y0, x1)] - sum[at(y1, x0)];
    Some((s / f64::from(c)) as f32)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_dark_crease_takes_no_more_than_the_ratio_around_it() {
        // Skin at 0.4 with ratio 1.5, one crease pixel at 0.1 with ratio 8 (its fold's normal).
        let (w, h) = (5, 5);
        let mut px = vec![[0.4f32; 3]; w * h];
        let mut r = vec![[1.5f32; 3]; w * h];
        px[12] = [0.1; 3];
        r[12] = [8.0, 6.0, 4.0];
        let keep = vec![true; w * h];
        assert_eq!(bound_creases(&mut r, &px, &keep, w, h, 2), 1);
        let want = 1.5;
        assert!((lum(&r[12]) - want).abs() < 1e-4, "{:?}", r[12]);
        // The colour of its ratio is kept.
        assert!((r[12][0] / r[12][2] - 2.0).abs() < 1e-5);
        assert!(r.iter().enumerate().all(|(i, v)| i == 12 || *v == [1.5; 3]));
    }

    #[test]
    fn a_fold_takes_no_more_than_half_again_the_smooth_surface() {
        use relight_sh::ShRgb;
        // A flat face toward the camera with a band of lips whose normals fold down (0, −0.8,
        // 0.6); the light from below makes the fold's ratio large.
        let (w, h) = (9, 9);
        let mut old = ShRgb::ZERO;
        old.0[0] = [1.0; 3];
        let mut new = old;
        new.0[1] = [-0.8; 3]; // (1, −1): light toward −y
        let ratio_of = crate::Ratio::new(&old, &new, &crate::RatioOptions::default()).unwrap();
        let mut normals = vec![[0.0f32, 0.0, 1.0]; w * h];
        let mut lips = vec![false; w * h];
        for x in 2..7 {
            lips[4 * w + x] = true;
            normals[4 * w + x] = [0.0, -0.8, 0.6];
        }
        let mut r: Vec<[f32; 3]> = normals.iter().map(|&n| ratio_of.at(n)).collect();
        let px = vec![[0.3f32; 3]; w * h];
        let skin: Vec<bool> = lips.iter().map(|l| !l).collect();
        let face = vec![true; w * h];
        let f = Features {
            feature: &lips,
            face: &face,
            normals: &normals,
            skin: &skin,
        };
        let before = r[4 * w + 4];
        assert_eq!(bound_features(&mut r, &px, &f, &ratio_of, (w, h), 3), 5);
        assert!(lum(&r[4 * w + 4]) < lum(&before));
        // A tooth (far brighter than the skin) keeps its ratio.
        let mut r2: Vec<[f32; 3]> = normals.iter().map(|&n| ratio_of.at(n)).collect();
        let mut px2 = px.clone();
        px2[4 * w + 4] = [0.9; 3];
        bound_features(&mut r2, &px2, &f, &ratio_of, (w, h), 3);
        assert_eq!(r2[4 * w + 4], before);
    }

    #[test]
    fn smooth_skin_and_bright_pixels_are_left_alone() {
        let (w, h) = (6, 1);
        let px: Vec<[f32; 3]> = (0..w).map(|x| [0.2 + 0.1 * x as f32; 3]).collect();
        let mut r: Vec<[f32; 3]> = (0..w).map(|x| [1.0 + 0.2 * x as f32; 3]).collect();
        let before = r.clone();
        let keep = vec![true; w];
        // The darkest pixel is darker than its neighbourhood, but its ratio is below the mean.
        bound_creases(&mut r, &px, &keep, w, h, 1);
        assert_eq!(r, before);
    }
}
