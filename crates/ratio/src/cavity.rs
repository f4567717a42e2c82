//! Creases and cavities keep their place in the light: a bound on the ratio image (eq. 13) for
//! pixels darker than the skin around them, and for the face's folded features.
//!
//! The face mesh is smooth where the face folds: at the closed lips' line, the nostrils' wings,
//! the eyelids' creases its normals turn sharply (down under the upper lip, sideways into the
//! nostril), and the pixels there are dark because the fold shadows them, which the ratio
//! `E′(n)/E(n)` of two smooth irradiances cannot know. A light from below or the side then makes
//! the ratio there many times the ratio of the surface around, and the dark line comes out as a
//! bright, often coloured, line (biden.jpg's lips and nostrils under Poly Haven's sunset: an
//! orange-white line). A crease is lit no more than the surface around it: a pixel darker than
//! its neighbourhood in the photo (luminance below [`DARKER`] × the neighbourhood's mean) takes
//! a ratio whose luminance is at most the ratio of the smooth surface around it — the ratio at
//! the normal averaged over the neighbourhood's pixels that are not creases themselves — its
//! colour kept (the three channels scaled alike). The fold's other side, the lower lip's top
//! edge under the crease, is not dark but its normals face up into the mouth: no face pixel's
//! ratio may exceed [`SPIKE`] × that of the surface around it (over a few pixels, a smooth
//! surface's irradiance ratio changes little; measured on biden.jpg under sunset.exr: 6.5 at the
//! lower lip's edge against 0.9 around). The lips' whole inner band has the fold's normals, too
//! wide for a crease: a feature pixel's ratio is at most [`SPIKE`] × the ratio at the normal
//! averaged over a wider neighbourhood of the face (the fold's turn smoothed out, the face's
//! broad shape kept), teeth left alone. The bound only ever lowers a ratio, and only where it
//! spikes above its surroundings: on smooth skin the averaged normal is the pixel's own.
//!
//! Everything but the new light's ratio is computed once ([`fold_guide`]: per pixel, the
//! smooth surface's normal and how much of a crease or a feature the pixel is), and the bound
//! then works one pixel at a time ([`bound_folds`]), so the studio's shader applies it as the
//! CLI does.

use rayon::prelude::*;
use relight_sh::ShRgb;

use crate::{RatioError, RatioOptions};

/// A pixel counts as a crease when its luminance is below this share of its neighbourhood's.
pub const DARKER: f32 = 0.9;
/// From this share of its neighbourhood's luminance down, a pixel is a crease in full.
pub const FULLY_DARK: f32 = 0.7;
/// The most any other pixel's ratio may exceed the mean ratio of the surface around it.
pub const SPIKE: f32 = 1.5;
/// A feature pixel brighter than this many times the skin around (a tooth) is left alone.
pub const BRIGHTER: f32 = 2.0;

/// Rec. 709 luminance weights.
const LUMA: [f32; 3] = [0.2126, 0.7152, 0.0722];

fn lum(p: &[f32; 3]) -> f32 {
    LUMA[0] * p[0] + LUMA[1] * p[1] + LUMA[2] * p[2]
}

/// The pixels of a `w × h` window the fold bounds look at.
pub struct FoldPixels<'a> {
    /// The window's linear pixels.
    pub original: &'a [[f32; 3]],
    /// Its unit normals.
    pub normals: &'a [[f32; 3]],
    /// The face's own pixels (skin, lips, nostrils, brows): the creases are looked for among
    /// them, and their normals make the smooth surface.
    pub face: &'a [bool],
    /// The folded features (the lips, the nostrils).
    pub feature: &'a [bool],
    /// The skin (its luminance tells a tooth from a fold).
    pub skin: &'a [bool],
}

/// What the fold bounds need of a window that does not depend on the new light, per pixel
/// ([`fold_guide`]): computed once for a photo, applied for any light by [`bound_folds`] (the
/// CLI does both at once; the studio's shader applies it per pixel).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FoldGuide {
    /// Per pixel: the unit normal of the smooth surface around a crease (the face's non-crease
    /// pixels' normals averaged within the crease radius; zero where the pixel is not bounded)
    /// and how much of a crease the pixel is (0 at [`DARKER`] × the luminance around, 1 from
    /// [`FULLY_DARK`] × it).
    pub crease: Vec<[f32; 4]>,
    /// Per feature pixel: the unit normal of the smooth surface (the face's normals averaged
    /// within the feature radius; zero elsewhere) and how much the bound applies (1, down to 0
    /// for a pixel brighter than the skin around: a tooth).
    pub feature: Vec<[f32; 4]>,
}

/// The [`FoldGuide`] of a `w × h` window: creases looked for within `crease_radius` pixels,
/// the features' smooth surface averaged within `feature_radius`.
///
/// # Panics
/// When the buffers are not `w × h` long.
pub fn fold_guide(
    p: &FoldPixels<'_>,
    (w, h): (usize, usize),
    crease_radius: usize,
    feature_radius: usize,
) -> FoldGuide {
    let n = w * h;
    assert!(
        p.original.len() == n
            && p.normals.len() == n
            && p.face.len() == n
            && p.feature.len() == n
            && p.skin.len() == n
    );
    let finite = |i: usize| {
        p.original[i].iter().all(|v| v.is_finite()) && p.normals[i].iter().all(|v| v.is_finite())
    };
    // Every pass is per pixel or one integral image, so the two halves below (the creases; the
    // features) run side by side and each pass over the pixels in parallel (a 12-megapixel
    // photo's face is a few million pixels).
    let valid: Vec<bool> = (0..n)
        .into_par_iter()
        .map(|i| p.face[i] && finite(i))
        .collect();
    let lums: Vec<f32> = p.original.par_iter().map(|v| lum(v).max(0.0)).collect();
    // The smooth surface around: normals averaged, over the non-crease face pixels for the
    // creases (a crease is a line a few pixels wide, its folded normals left out), over all
    // the face's pixels for the features (a fold's normals turned up and down average out);
    // each only at the pixels whose guide keeps it (every valid face pixel for the creases,
    // the features' own pixels for the features).
    let mean_normal = |sums: &[Vec<f64>; 3], cn: &[u32], i: usize, radius: usize| -> [f32; 3] {
        let (x, y) = (i % w, i / w);
        match (
            box_mean(&sums[0], cn, w, h, x, y, radius),
            box_mean(&sums[1], cn, w, h, x, y, radius),
            box_mean(&sums[2], cn, w, h, x, y, radius),
        ) {
            (Some(a), Some(b), Some(c)) => {
                let l = (a * a + b * b + c * c).sqrt();
                if l > 1e-3 {
                    [a / l, b / l, c / l]
                } else {
                    [0.0; 3]
                }
            }
            _ => [0.0; 3],
        }
    };
    let creases = || {
        // Which face pixels are creases: darker than the mean of the face's pixels around (a
        // soft step, so the photo's noise does not turn the bound on and off from pixel to
        // pixel).
        let (s_l, c_l) = integral(w, h, |i| valid[i].then_some(lums[i]));
        let depth: Vec<f32> = (0..n)
            .into_par_iter()
            .map(|i| {
                if !valid[i] {
                    return 0.0;
                }
                box_mean(&s_l, &c_l, w, h, i % w, i / w, crease_radius).map_or(0.0, |m| {
                    ((DARKER * m - lums[i]) / ((DARKER - FULLY_DARK) * m).max(1e-12))
                        .clamp(0.0, 1.0)
                })
            })
            .collect();
        let (sums, cn) = integral3(w, h, |i| {
            (valid[i] && depth[i] <= 0.0).then(|| p.normals[i])
        });
        (0..n)
            .into_par_iter()
            .map(|i| {
                if !valid[i] {
                    return [0.0, 0.0, 0.0, depth[i]];
                }
                let a = mean_normal(&sums, &cn, i, crease_radius);
                [a[0], a[1], a[2], depth[i]]
            })
            .collect::<Vec<[f32; 4]>>()
    };
    let features = || {
        let (sums, cn) = integral3(w, h, |i| valid[i].then(|| p.normals[i]));
        let (s_s, c_s) = integral(w, h, |i| (p.skin[i] && finite(i)).then_some(lums[i]));
        (0..n)
            .into_par_iter()
            .map(|i| {
                if !(p.feature[i] && finite(i)) {
                    return [0.0; 4];
                }
                let Some(skin_lum) = box_mean(&s_s, &c_s, w, h, i % w, i / w, feature_radius)
                else {
                    return [0.0; 4];
                };
                let t = ((BRIGHTER * skin_lum - lum(&p.original[i]))
                    / ((BRIGHTER - BRIGHTER / 1.5) * skin_lum).max(1e-12))
                .clamp(0.0, 1.0);
                let m = mean_normal(&sums, &cn, i, feature_radius);
                if m == [0.0; 3] {
                    return [0.0; 4];
                }
                [m[0], m[1], m[2], t]
            })
            .collect::<Vec<[f32; 4]>>()
    };
    let (crease, feature) = rayon::join(creases, features);
    FoldGuide { crease, feature }
}

/// Bounds the ratio at the face's creases and folds for the new map `new` (the ratio of
/// [`crate::ratio_image`] from `old`, with `opts`), one pixel at a time from its [`FoldGuide`]
/// entry: a crease pixel's ratio is at most the ratio of the smooth surface around it (at the
/// guide's normal), × [`SPIKE`] for a pixel that is no crease, down to × 1 for a full one; then
/// a feature pixel's is at most [`SPIKE`] × the ratio of the smooth surface there, by its share
/// `t` (a tooth keeps its own). Colours are kept (the three channels scaled alike); a ratio is
/// only ever lowered. Returns how many ratios were lowered (creases, features).
///
/// # Errors
/// As [`crate::ratio_image`]; [`RatioError::LengthMismatch`] when `ratio` and the guide differ
/// in length.
pub fn bound_folds(
    ratio: &mut [[f32; 3]],
    guide: &FoldGuide,
    (old, new, opts): (&ShRgb, &ShRgb, &RatioOptions),
) -> Result<(usize, usize), RatioError> {
    let n = ratio.len();
    for (what, got) in [
        ("crease guide", guide.crease.len()),
        ("feature guide", guide.feature.len()),
    ] {
        if got != n {
            return Err(RatioError::LengthMismatch {
                what,
                got,
                expected: n,
            });
        }
    }
    // The smooth surfaces' ratios at the pixels the guide bounds, all at once (the SIMD kernel
    // of the ratio image; a pixel's ratio does not depend on its place in the run).
    let gather =
        |keep: &dyn Fn(&[f32; 4]) -> bool, g: &[[f32; 4]]| -> (Vec<usize>, Vec<[f32; 3]>) {
            g.iter()
                .enumerate()
                .filter(|(_, v)| keep(v))
                .map(|(i, v)| (i, [v[0], v[1], v[2]]))
                .unzip()
        };
    let (at_c, n_c) = gather(
        &|c| c[0] != 0.0 || c[1] != 0.0 || c[2] != 0.0,
        &guide.crease,
    );
    let (at_f, n_f) = gather(&|f| f[3] > 0.0, &guide.feature);
    let around = crate::ratio_image((n_c.len(), 1), &n_c, old, new, opts)?;
    let smooth = crate::ratio_image((n_f.len(), 1), &n_f, old, new, opts)?;
    // Where each pixel's entry is in `around` / `smooth` (indices ascend, so one cursor each).
    let (mut kc, mut kf) = (0, 0);
    let (mut creases, mut features) = (0, 0);
    for (i, r) in ratio.iter_mut().enumerate() {
        let crease_at = (at_c.get(kc) == Some(&i)).then(|| {
            kc += 1;
            around[kc - 1]
        });
        let feature_at = (at_f.get(kf) == Some(&i)).then(|| {
            kf += 1;
            smooth[kf - 1]
        });
        if !r.iter().all(|v| v.is_finite()) {
            continue;
        }
        let c = guide.crease[i];
        if let Some(around) = crease_at {
            let rl = lum(r);
            // SPIKE × the surface's ratio for any face pixel, down to it for a full crease.
            let cap = lum(&around).max(0.0) * (SPIKE - (SPIKE - 1.0) * c[3]);
            if rl > cap * (1.0 + 1e-4) && rl > 0.0 {
                let k = cap / rl;
                for v in r.iter_mut() {
                    *v *= k;
                }
                creases += 1;
            }
        }
        let f = guide.feature[i];
        if let Some(smooth) = feature_at {
            let rl = lum(r);
            let cap = SPIKE * lum(&smooth).max(0.0);
            if rl > 0.0 && rl > cap {
                let k = 1.0 - f[3] * (1.0 - cap / rl);
                for v in r.iter_mut() {
                    *v *= k;
                }
                features += 1;
            }
        }
    }
    Ok((creases, features))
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

/// [`integral`] of three values at once (one pass; the same sums as three calls).
fn integral3(
    w: usize,
    h: usize,
    value: impl Fn(usize) -> Option<[f32; 3]>,
) -> ([Vec<f64>; 3], Vec<u32>) {
    let iw = w + 1;
    let mut sum = [0, 1, 2].map(|_| vec![0.0f64; iw * (h + 1)]);
    let mut cnt = vec![0u32; iw * (h + 1)];
    for y in 0..h {
        let (mut rs, mut rc) = ([0.0f64; 3], 0u32);
        for x in 0..w {
            if let Some(v) = value(y * w + x) {
                for k in 0..3 {
                    rs[k] += f64::from(v[k]);
                }
                rc += 1;
            }
            let o = (y + 1) * iw + x + 1;
            for k in 0..3 {
                sum[k][o] = sum[k][o - iw] + rs[k];
            }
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
    /// A flat face toward the camera; light from below (the ratio grows as a normal turns down):
    /// the maps and the ratio of one to the other.
    fn below() -> (ShRgb, ShRgb, crate::Ratio) {
        let mut old = ShRgb::ZERO;
        old.0[0] = [1.0; 3];
        let mut new = old;
        new.0[1] = [-0.8; 3]; // (1, −1): light toward −y
        let r = crate::Ratio::new(&old, &new, &RatioOptions::default()).unwrap();
        (old, new, r)
    }

    #[test]
    fn a_dark_crease_takes_no_more_than_the_ratio_around_it() {
        // Skin at 0.4 facing the camera, one crease pixel at 0.1 whose normal folds down.
        let (w, h) = (5, 5);
        let (old, new, ratio_of) = below();
        let maps = (&old, &new, &RatioOptions::default());
        let mut normals = vec![[0.0f32, 0.0, 1.0]; w * h];
        normals[12] = [0.0, -0.8, 0.6];
        let mut px = vec![[0.4f32; 3]; w * h];
        px[12] = [0.1; 3];
        let all = vec![true; w * h];
        let none = vec![false; w * h];
        let p = FoldPixels {
            original: &px,
            normals: &normals,
            face: &all,
            feature: &none,
            skin: &all,
        };
        let guide = fold_guide(&p, (w, h), 2, 2);
        let mut r: Vec<[f32; 3]> = normals.iter().map(|&n| ratio_of.at(n)).collect();
        let skin = r[0];
        assert!(lum(&r[12]) > 1.5 * lum(&skin), "the fold's ratio is large");
        assert_eq!(bound_folds(&mut r, &guide, maps).unwrap(), (1, 0));
        assert!(
            (lum(&r[12]) - lum(&skin)).abs() < 1e-4,
            "{:?} vs {skin:?}",
            r[12]
        );
        assert!(r.iter().enumerate().all(|(i, v)| i == 12 || *v == skin));
    }

    #[test]
    fn a_fold_takes_no_more_than_half_again_the_smooth_surface() {
        // A band of lips whose normals fold down (0, −0.8, 0.6).
        let (w, h) = (9, 9);
        let (old, new, ratio_of) = below();
        let maps = (&old, &new, &RatioOptions::default());
        let mut normals = vec![[0.0f32, 0.0, 1.0]; w * h];
        let mut lips = vec![false; w * h];
        for x in 2..7 {
            lips[4 * w + x] = true;
            normals[4 * w + x] = [0.0, -0.8, 0.6];
        }
        let px = vec![[0.3f32; 3]; w * h];
        let skin: Vec<bool> = lips.iter().map(|l| !l).collect();
        let face = vec![true; w * h];
        let p = FoldPixels {
            original: &px,
            normals: &normals,
            face: &face,
            feature: &lips,
            skin: &skin,
        };
        let guide = fold_guide(&p, (w, h), 1, 3);
        let mut r: Vec<[f32; 3]> = normals.iter().map(|&n| ratio_of.at(n)).collect();
        let before = r[4 * w + 4];
        let (_, features) = bound_folds(&mut r, &guide, maps).unwrap();
        assert_eq!(features, 5);
        assert!(lum(&r[4 * w + 4]) < lum(&before));
        // A tooth (far brighter than the skin) keeps its ratio.
        let mut px2 = px.clone();
        px2[4 * w + 4] = [0.9; 3];
        let p2 = FoldPixels {
            original: &px2,
            ..p
        };
        let guide2 = fold_guide(&p2, (w, h), 1, 3);
        let mut r2: Vec<[f32; 3]> = normals.iter().map(|&n| ratio_of.at(n)).collect();
        bound_folds(&mut r2, &guide2, maps).unwrap();
        assert_eq!(r2[4 * w + 4], before);
    }

    #[test]
    fn smooth_skin_is_left_alone() {
        // A curved strip of skin under a side light, darker to one side: nothing spikes.
        let (w, h) = (16, 1);
        let (old, new, ratio_of) = below();
        let maps = (&old, &new, &RatioOptions::default());
        let normals: Vec<[f32; 3]> = (0..w)
            .map(|x| {
                let a = (x as f32 / w as f32 - 0.5) * 1.2;
                [0.0, a.sin(), a.cos()]
            })
            .collect();
        let px: Vec<[f32; 3]> = (0..w).map(|x| [0.2 + 0.02 * x as f32; 3]).collect();
        let all = vec![true; w];
        let none = vec![false; w];
        let p = FoldPixels {
            original: &px,
            normals: &normals,
            face: &all,
            feature: &none,
            skin: &all,
        };
        let guide = fold_guide(&p, (w, h), 2, 2);
        let mut r: Vec<[f32; 3]> = normals.iter().map(|&n| ratio_of.at(n)).collect();
        let before = r.clone();
        bound_folds(&mut r, &guide, maps).unwrap();
        assert_eq!(r, before);
    }
}
