//! A bound on the ratio image of eq. 13 where the model is wrong about a pixel.
//!
//! Eq. 13 relights `I = ρ E(n)` as `I′ = I · E′(n)/E(n) = ρ̂ E′(n)` with the pixel's implied
//! albedo `ρ̂ = I / E(n)` (relative to the face's mean albedo, which the map folds in, eq. 16).
//! Where the map is right about the pixel, `ρ̂` is the skin's own texture, close to 1. Where it
//! is wrong — the face mesh's normal points away from the light while the real surface faces it
//! (the orbital hollow over an eyelid, the underside of the nose), light scattered into a shadow
//! — `E(n)` is far too small, `ρ̂` several times any skin's, and a new light from that side
//! multiplies the pixel by a ratio no skin would see: glowing eyelids and nose tips in false
//! colour (measured: an implied green albedo of 7.6 on an eyelid of ../shared/data/faces/biden.jpg
//! against 2.75 for the brightest 1% of the face's well-fitted skin).
//!
//! The bound: a brightening ratio (`r > 1`) may not make the skin around a pixel brighter than
//! the brightest plausible albedo under the new map, nor than it already is:
//!
//! `r ← min(r, max(1, ρ_max E′(n) / Ī))`,
//!
//! per channel, where `ρ_max` is a high quantile of `ρ̂` over the skin the estimation trusted
//! ([`max_albedo`]; one number for the three channels) and `Ī` what the pixel is judged by,
//! from the mean `M` of the bounded pixels of its kind around it ([`LocalMean`], a few pixels
//! across; [`bound_ratio_local`]): `Ī = M` for a pixel darker than `M` (a pore, a freckle, a
//! crease), which then keeps its texture `I / M`; `Ī = √(I M)` for one brighter (the skin's
//! sheen, an ear's highlight), which keeps `√(I / M)`: its texture at half its contrast in log.
//! A first version judged each pixel by itself (`Ī = I`): every pixel of a bounded region then
//! took the same value `ρ_max E′(n)`, dark texture lifted to it, flat patches where the texture
//! was (obama2.jpg's ear and cheek at yaw +55, biden.jpg's eyelids under kodim04's light). The
//! next, `Ī = max(I, M)`, kept the dark texture but still capped every brighter pixel at
//! `ρ_max E′(n)`: a brightened ear a flat orange plateau with darker blotches. Judging by the
//! local mean alone (`Ī = M`) kept all the bright texture but let the bright pixels of a
//! wrong-normal region past the plausible: on the rendered head scan (`relight bench head`)
//! transfer of the whole head fell 26.37 → 25.86 dB (the geometric mean: 26.30 → 26.14). The
//! caller says which pixels are bounded:
//! those whose albedo is never above the skin's (the library bounds skin, the nostrils and the
//! brows). The map folds in the skin's albedo, so for teeth and the whites of the eyes a large
//! `ρ̂` is their own albedo, not a wrong normal (bounded, the teeth on the lit side of a rotated
//! face stayed grey).
//! Darkening ratios and pixels the model explains are unchanged, and `E′ = E` still gives
//! `I′ = I` (so a highlight stays as it is when the light does not change).

use rayon::prelude::*;
use relight_sh::grid::{blur3, taps};
use relight_sh::ShRgb;

use crate::RatioError;

/// The quantile of the implied albedo `ρ̂ = I / E(n)` [`max_albedo`] uses by default: the
/// brightest 1% of the trusted skin is where the bound starts.
pub const MAX_ALBEDO_QUANTILE: f32 = 0.99;

/// The `quantile` of the implied albedo over the pixels with `trust` (the skin the estimation
/// gave a high weight): of `ΣI / ΣE(n)` over the channels, with `E` floored at `floor` (its
/// guard). One number for all channels, so a bounded pixel takes the new map's colour (a
/// bound per channel would give the bounded pixels a cast of their own: the channel whose
/// implied albedo spreads most would be allowed the most). `None` when no pixel is trusted or
/// the quantile is not in (0, 1].
pub fn max_albedo(
    pixels: &[[f32; 3]],
    normals: &[[f32; 3]],
    trust: &[bool],
    old: &ShRgb,
    floor: [f32; 3],
    quantile: f32,
) -> Option<f32> {
    if !(quantile > 0.0 && quantile <= 1.0) {
        return None;
    }
    let mut v: Vec<f32> = pixels
        .iter()
        .zip(normals)
        .zip(trust)
        .filter(|(_, &t)| t)
        .map(|((p, &n), _)| {
            let e = old.eval(n);
            let den: f32 = (0..3).map(|ch| e[ch].max(floor[ch])).sum();
            (p[0] + p[1] + p[2]) / den
        })
        .filter(|a| a.is_finite())
        .collect();
    if v.is_empty() {
        return None;
    }
    let k = ((v.len() - 1) as f32 * quantile).round() as usize;
    let (_, q, _) = v.select_nth_unstable_by(k, f32::total_cmp);
    Some(*q)
}

/// Applies the bound to a ratio image in place (see the module doc): `ratio`, `local` (`Ī`
/// per pixel, [`LocalMean::reference`]; the photo's values themselves bound each pixel by
/// itself), `normals` and `skin` (the pixels it applies to) cover the same window, `new` is `E′`,
/// `max_albedo` is `ρ_max` ([`max_albedo`]; `f32::INFINITY` leaves the ratio unbounded).
/// [`bound_ratio_local`] does the same without a buffer of `Ī`.
///
/// # Errors
/// [`RatioError::LengthMismatch`] for buffers of different lengths, [`RatioError::Invalid`]
/// for a NaN or non-positive `max_albedo`.
pub fn bound_ratio(
    ratio: &mut [[f32; 3]],
    local: &[[f32; 3]],
    normals: &[[f32; 3]],
    skin: &[bool],
    new: &ShRgb,
    max_albedo: f32,
) -> Result<(), RatioError> {
    lengths(
        ratio.len(),
        &[
            ("local", local.len()),
            ("normals", normals.len()),
            ("skin", skin.len()),
        ],
    )?;
    check_albedo(max_albedo)?;
    let poly = relight_sh::eval::Polynomial::new(new);
    ratio
        .par_chunks_mut(4096)
        .zip(local.par_chunks(4096).zip(normals.par_chunks(4096)))
        .zip(skin.par_chunks(4096))
        .for_each(|((r, (l, n)), s)| bound_run(r, l, n, s.iter().copied(), &poly, max_albedo));
    Ok(())
}

/// [`bound_ratio`] with `Ī` from `local` ([`LocalMean::reference`]) row by row, never held
/// whole (a 12-megapixel head's window is 40 MB of it, most of the time being its page faults):
/// `pixels` and `class` are what `local` was made from, the pixels of class > 0 are bounded.
///
/// # Errors
/// As [`bound_ratio`].
pub fn bound_ratio_local(
    ratio: &mut [[f32; 3]],
    pixels: &[[f32; 3]],
    class: &[u8],
    local: &LocalMean,
    normals: &[[f32; 3]],
    new: &ShRgb,
    max_albedo: f32,
) -> Result<(), RatioError> {
    let w = local.w;
    lengths(
        ratio.len(),
        &[
            ("pixels", pixels.len()),
            ("class", class.len()),
            ("normals", normals.len()),
            ("local", w * local.h),
        ],
    )?;
    check_albedo(max_albedo)?;
    if w == 0 {
        return Ok(());
    }
    let poly = relight_sh::eval::Polynomial::new(new);
    ratio.par_chunks_mut(w).enumerate().for_each_init(
        || (vec![[0.0f32; 4]; local.row_len()], vec![[0.0f32; 3]; w]),
        |(scratch, row), (y, r)| {
            let span = y * w..(y + 1) * w;
            local.reference_row(y, &pixels[span.clone()], &class[span.clone()], row, scratch);
            let skin = class[span.clone()].iter().map(|&c| c > 0);
            bound_run(r, row, &normals[span], skin, &poly, max_albedo);
        },
    );
    Ok(())
}

fn lengths(expected: usize, of: &[(&'static str, usize)]) -> Result<(), RatioError> {
    for &(what, got) in of {
        if got != expected {
            return Err(RatioError::LengthMismatch {
                what,
                got,
                expected,
            });
        }
    }
    Ok(())
}

fn check_albedo(max_albedo: f32) -> Result<(), RatioError> {
    if max_albedo.is_nan() || max_albedo <= 0.0 {
        return Err(RatioError::Invalid("max_albedo must be > 0"));
    }
    Ok(())
}

/// The bound over a run of pixels: `r ← max(1, ρ_max E′ / Ī)` where `Ī r` would pass
/// `max(Ī, ρ_max E′)`, on the pixels `skin` says. Branch-free (selects), so the loop vectorizes:
/// every pixel gets the same arithmetic. The polynomial form of E′ (relight_sh::eval): 6
/// products and 9 multiply-adds per channel.
#[inline]
fn bound_run(
    r: &mut [[f32; 3]],
    local: &[[f32; 3]],
    normals: &[[f32; 3]],
    skin: impl Iterator<Item = bool>,
    poly: &relight_sh::eval::Polynomial,
    max_albedo: f32,
) {
    for (((r, p), &n), s) in r.iter_mut().zip(local).zip(normals).zip(skin) {
        let e2 = poly.eval(n);
        for ch in 0..3 {
            // Ī·r > max(Ī, ρ_max E′) ⇔ r > max(1, ρ_max E′ / Ī) for Ī > 0.
            let lit = p[ch] * r[ch];
            let cap = p[ch].max(max_albedo * e2[ch].max(0.0));
            let bounded = (cap / p[ch].max(f32::MIN_POSITIVE)).max(1.0);
            let apply = s & (lit > cap) & (p[ch] > 0.0);
            r[ch] = if apply { bounded } else { r[ch] };
        }
    }
}

/// `Ī` of a pixel `i` whose class's mean around it is `mean`: the mean for a pixel darker than
/// it (which keeps its texture `i / mean` under the cap), the geometric mean `√(i · mean)` for
/// one brighter (which, capped, keeps `√(i / mean)` of its texture: bright texture at half its
/// contrast in log), the pixel itself where the mean is no light.
#[inline(always)]
fn judged_by(i: f32, mean: f32) -> f32 {
    if mean > 0.0 && i > mean {
        (i * mean).sqrt()
    } else {
        i.max(mean)
    }
}

/// Share of a pixel's neighbourhood that must be of its class for [`LocalMean`] to be their mean
/// there (less, and it fades toward the pixel itself).
const LOCAL_SHARE: f32 = 0.25;

/// The mean colour of each class of pixels around every pixel of a `w × h` window, within about
/// `cell` pixels. Class 0 is not bounded; the others are materials pooled apart (skin, nostrils,
/// brows, beyond the face), so that dark brows do not lower the skin's mean beside them. The
/// means are taken on a grid of `cell`-pixel cells, smoothed twice by a 3 × 3 mean and
/// interpolated bilinearly, so they are smooth from pixel to pixel.
#[derive(Clone, Debug)]
pub struct LocalMean {
    w: usize,
    h: usize,
    cs: usize,
    gw: usize,
    gh: usize,
    /// Per class 1, 2, …: its grid of [r, g, b sums, count], each over the cells' pixel counts.
    cells: Vec<Vec<[f32; 4]>>,
    /// Per column: its bilinear taps along the row.
    xs: Vec<(usize, usize, f32)>,
}

impl LocalMean {
    /// The means of `pixels` by `class` (both `w × h`, row-major).
    ///
    /// # Panics
    /// When `pixels` or `class` is not `w × h` long.
    pub fn new(pixels: &[[f32; 3]], class: &[u8], w: usize, h: usize, cell: usize) -> LocalMean {
        assert_eq!(pixels.len(), w * h, "pixels");
        assert_eq!(class.len(), w * h, "class");
        let classes = class.iter().copied().max().unwrap_or(0) as usize;
        let cs = cell.max(1);
        let (gw, gh) = (w.div_ceil(cs), h.div_ceil(cs));
        if w == 0 || h == 0 || classes == 0 {
            return LocalMean {
                w,
                h,
                cs,
                gw,
                gh,
                cells: Vec::new(),
                xs: Vec::new(),
            };
        }
        // Per row of cells, per class and cell: the class's colour sum and count over the
        // cell's pixel count (one pass over the pixels, every class at once).
        let mut rows = vec![[0.0f32; 4]; gh * classes * gw];
        rows.par_chunks_mut(classes * gw)
            .enumerate()
            .for_each(|(cy, crow)| {
                let (y0, y1) = (cy * cs, ((cy + 1) * cs).min(h));
                for y in y0..y1 {
                    let (prow, krow) = (&pixels[y * w..(y + 1) * w], &class[y * w..(y + 1) * w]);
                    for cx in 0..gw {
                        let span = cx * cs..((cx + 1) * cs).min(w);
                        for (p, &c) in prow[span.clone()].iter().zip(&krow[span]) {
                            if c > 0 {
                                let a = &mut crow[(c as usize - 1) * gw + cx];
                                a[0] += p[0];
                                a[1] += p[1];
                                a[2] += p[2];
                                a[3] += 1.0;
                            }
                        }
                    }
                }
                for (i, c) in crow.iter_mut().enumerate() {
                    let cx = i % gw;
                    let n = ((y1 - y0) * (((cx + 1) * cs).min(w) - cx * cs)) as f32;
                    *c = c.map(|v| v / n);
                }
            });
        // One grid per class, smoothed.
        let cells = (0..classes)
            .into_par_iter()
            .map(|k| {
                let mut c: Vec<[f32; 4]> = (0..gh)
                    .flat_map(|cy| {
                        let o = (cy * classes + k) * gw;
                        rows[o..o + gw].iter().copied()
                    })
                    .collect();
                for _ in 0..2 {
                    c = blur3(&c, gw, gh);
                }
                c
            })
            .collect();
        let xs = (0..w).map(|x| taps(x, cs, gw)).collect();
        LocalMean {
            w,
            h,
            cs,
            gw,
            gh,
            cells,
            xs,
        }
    }

    /// Scratch [`LocalMean::reference_row`] needs.
    fn row_len(&self) -> usize {
        self.cells.len() * self.gw
    }

    /// `Ī` of the bound (module doc) over row `y` into `out`: for a pixel of class > 0, per
    /// channel, its class's mean `M` around it where the pixel is darker, `√(I M)` where it is
    /// brighter (`M` fades to the pixel itself where too few of its class are near); the pixel
    /// itself for class 0.
    fn reference_row(
        &self,
        y: usize,
        pixels: &[[f32; 3]],
        class: &[u8],
        out: &mut [[f32; 3]],
        scratch: &mut [[f32; 4]],
    ) {
        out.copy_from_slice(pixels);
        if self.cells.is_empty() {
            return;
        }
        let gw = self.gw;
        // Between the two rows of nodes first (every class), then along the row.
        let (y0, y1, fy) = taps(y, self.cs, self.gh);
        for (k, g) in self.cells.iter().enumerate() {
            for gx in 0..gw {
                let (a, b) = (&g[y0 * gw + gx], &g[y1 * gw + gx]);
                scratch[k * gw + gx] = std::array::from_fn(|i| a[i] + fy * (b[i] - a[i]));
            }
        }
        for ((o, &k), &(x0, x1, fx)) in out.iter_mut().zip(class).zip(&self.xs) {
            if k == 0 {
                continue;
            }
            let base = (k as usize - 1) * gw;
            let (a, b) = (&scratch[base + x0], &scratch[base + x1]);
            let q: [f32; 4] = std::array::from_fn(|i| a[i] + fx * (b[i] - a[i]));
            if q[3] > 0.0 {
                let t = (q[3] / LOCAL_SHARE).min(1.0);
                let inv = t / q[3];
                for ch in 0..3 {
                    let mean = q[ch] * inv + (1.0 - t) * o[ch];
                    o[ch] = judged_by(o[ch], mean);
                }
            }
        }
    }

    /// `Ī` of the bound (module doc) at every pixel, row-major: for a pixel of class > 0, per
    /// channel, its class's mean `M` around it where the pixel is darker, `√(I M)` where it is
    /// brighter (`M` fades to the pixel itself where too few of its class are near), the pixel
    /// itself for class 0. What
    /// [`bound_ratio_local`] bounds by, for a caller that bounds per pixel elsewhere (the
    /// studio's shader).
    ///
    /// # Panics
    /// When `pixels` or `class` is not the window's size.
    pub fn reference(&self, pixels: &[[f32; 3]], class: &[u8]) -> Vec<[f32; 3]> {
        let w = self.w;
        assert_eq!(pixels.len(), w * self.h, "pixels");
        assert_eq!(class.len(), w * self.h, "class");
        let mut out = vec![[0.0f32; 3]; w * self.h];
        if w == 0 {
            return out;
        }
        out.par_chunks_mut(w).enumerate().for_each_init(
            || vec![[0.0f32; 4]; self.row_len()],
            |scratch, (y, o)| {
                let span = y * w..(y + 1) * w;
                self.reference_row(y, &pixels[span.clone()], &class[span], o, scratch)
            },
        );
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map(c: [f32; 3]) -> ShRgb {
        let mut s = ShRgb::ZERO;
        s.0[0] = c;
        s
    }

    #[test]
    fn bound_caps_only_implausible_brightening() {
        // Uniform maps: E = 0.5, E′ = 1.0 everywhere, ratio 2.
        let new = map([1.0 / 0.282_094_8; 3]);
        let n = [[0.0, 0.0, 1.0]; 4];
        // Implied albedos (I / E): 0.4 and 1.0 stay; 1.6 → capped at 1.5·E′ = 1.5 (ratio
        // 1.5/0.8); 3.0 (I = 1.5, already above ρ_max E′ = 1.5) keeps its value (ratio 1).
        let pixels = [[0.2; 3], [0.5; 3], [0.8; 3], [1.5; 3]];
        let skin = [true; 4];
        let mut r = [[2.0f32; 3]; 4];
        bound_ratio(&mut r, &pixels, &n, &skin, &new, 1.5).unwrap();
        assert_eq!(r[0], [2.0; 3]);
        assert_eq!(r[1], [2.0; 3]);
        assert!((r[2][0] - 1.5 / 0.8).abs() < 1e-5, "{:?}", r[2]);
        assert_eq!(r[3], [1.0; 3]);
        // Darkening is never touched.
        let mut d = [[0.5f32; 3]; 4];
        bound_ratio(&mut d, &pixels, &n, &skin, &new, 1.5).unwrap();
        assert_eq!(d, [[0.5; 3]; 4]);
        // Unbounded, nothing changes.
        let mut u = [[2.0f32; 3]; 4];
        bound_ratio(&mut u, &pixels, &n, &skin, &new, f32::INFINITY).unwrap();
        assert_eq!(u, [[2.0; 3]; 4]);
        assert!(bound_ratio(&mut u, &pixels, &n, &skin, &new, f32::NAN).is_err());
        // Not skin: not bounded.
        let mut t = [[2.0f32; 3]; 4];
        bound_ratio(&mut t, &pixels, &n, &[false; 4], &new, 1.5).unwrap();
        assert_eq!(t, [[2.0; 3]; 4]);
        assert!(bound_ratio(&mut u, &pixels[..3], &n, &skin, &new, 1.0).is_err());
    }

    #[test]
    fn a_bounded_region_keeps_its_dark_texture() {
        // A 40 × 40 patch of skin whose map is wrong about it (E = 0.2, E′ = 2, ratio 10), I = 0.8
        // with a dark pore (0.4) every fourth pixel each way, ρ_max 1.5: the implied albedo is
        // 4 on the skin and 2 on a pore, both past ρ_max. The skin is bounded to ρ_max E′ = 3 and
        // the pores stay as much darker.
        let (w, h) = (40usize, 40usize);
        let new = map([2.0 / 0.282_094_8; 3]);
        let n = vec![[0.0, 0.0, 1.0]; w * h];
        let pore = |i: usize| (i % w).is_multiple_of(4) && (i / w).is_multiple_of(4);
        let pixels: Vec<[f32; 3]> = (0..w * h)
            .map(|i| [if pore(i) { 0.4 } else { 0.8 }; 3])
            .collect();
        let class = vec![1u8; w * h];
        let local = LocalMean::new(&pixels, &class, w, h, 4);
        let mut r = vec![[10.0f32; 3]; w * h];
        bound_ratio_local(&mut r, &pixels, &class, &local, &n, &new, 1.5).unwrap();
        // The same through the materialized Ī.
        let mut r2 = vec![[10.0f32; 3]; w * h];
        let skin = vec![true; w * h];
        let reference = local.reference(&pixels, &class);
        bound_ratio(&mut r2, &reference, &n, &skin, &new, 1.5).unwrap();
        assert_eq!(r, r2);
        // Mean 0.775: the skin (0.8, brighter) is judged by √(0.8 · 0.775), capped at
        // ρ_max E′ √(0.8 / 0.775) = 3.05; a pore by the mean: r = 3 / 0.775, 1.55 against the
        // skin's 3.05 (the photo's 0.5).
        let skin_lit = 3.0 * (0.8f32 / 0.775).sqrt();
        for y in 8..32 {
            for x in 8..32 {
                let i = y * w + x;
                let lit = pixels[i][0] * r[i][0];
                if pore(i) {
                    assert!(
                        (lit / 3.0 - 0.4 / 0.775).abs() < 0.02,
                        "pore {lit} at ({x}, {y})"
                    );
                } else {
                    assert!(
                        (lit / skin_lit - 1.0).abs() < 2e-3,
                        "skin {lit} at ({x}, {y})"
                    );
                }
            }
        }
        // Judged by itself, a pore was lifted to ρ_max E′ too: the texture gone.
        let mut flat = vec![[10.0f32; 3]; w * h];
        bound_ratio(&mut flat, &pixels, &n, &skin, &new, 1.5).unwrap();
        for (p, r) in pixels.iter().zip(&flat) {
            assert!((p[0] * r[0] - 3.0).abs() < 1e-4);
        }
    }

    #[test]
    fn a_bounded_region_keeps_its_bright_texture_at_half_its_contrast() {
        // As above, but the texture is bright: skin 0.8 with a sheen of 1.6 every fourth pixel
        // each way (mean 0.85), all of it past ρ_max. Capped by itself, every sheen pixel was
        // ρ_max E′, as bright as the skin's cap beside it (a flat plateau, 1.06× the skin); judged
        // by √(I M) it keeps √(1.6 / 0.85) of the mean's cap: 1.46× the skin.
        let (w, h) = (40usize, 40usize);
        let new = map([2.0 / 0.282_094_8; 3]);
        let n = vec![[0.0, 0.0, 1.0]; w * h];
        let sheen = |i: usize| (i % w).is_multiple_of(4) && (i / w).is_multiple_of(4);
        let pixels: Vec<[f32; 3]> = (0..w * h)
            .map(|i| [if sheen(i) { 1.6 } else { 0.8 }; 3])
            .collect();
        let class = vec![1u8; w * h];
        let local = LocalMean::new(&pixels, &class, w, h, 4);
        let mut r = vec![[10.0f32; 3]; w * h];
        bound_ratio_local(&mut r, &pixels, &class, &local, &n, &new, 1.5).unwrap();
        let m = 0.85f32;
        for y in 8..32 {
            for x in 8..32 {
                let i = y * w + x;
                let lit = pixels[i][0] * r[i][0];
                let want = if sheen(i) {
                    3.0 * (1.6 / m).sqrt()
                } else {
                    3.0 * 0.8 / m
                };
                assert!(
                    (lit / want - 1.0).abs() < 0.02,
                    "{lit} at ({x}, {y}), {want}"
                );
            }
        }
        let (s, k) = (
            pixels[16 * w + 16][0] * r[16 * w + 16][0],
            pixels[16 * w + 17][0] * r[16 * w + 17][0],
        );
        assert!(s / k > 1.4, "sheen {s} against the skin's {k}");
    }

    #[test]
    fn the_reference_is_the_pixel_itself_where_nothing_is_bounded() {
        let (w, h) = (9usize, 5usize);
        let pixels: Vec<[f32; 3]> = (0..w * h).map(|i| [i as f32, 1.0, 2.0]).collect();
        let mut class = vec![0u8; w * h];
        let m = LocalMean::new(&pixels, &class, w, h, 2);
        assert_eq!(m.reference(&pixels, &class), pixels);
        // One bounded pixel far from the others: its own mean, the rest untouched.
        class[0] = 1;
        let m = LocalMean::new(&pixels, &class, w, h, 2);
        let r = m.reference(&pixels, &class);
        assert_eq!(r[1..], pixels[1..]);
        assert!((r[0][0] - pixels[0][0]).abs() < 1e-6 && (r[0][1] - 1.0).abs() < 1e-6);
    }

    #[test]
    fn each_class_is_pooled_apart() {
        // Left half skin (0.6), right half brows (0.1), a darker skin pixel (0.3) beside the
        // brows: judged by the skin's mean (≈ 0.6), not a mix with the brows'.
        let (w, h) = (24usize, 8usize);
        let mut pixels: Vec<[f32; 3]> = (0..w * h)
            .map(|i| [if i % w < 12 { 0.6 } else { 0.1 }; 3])
            .collect();
        let class: Vec<u8> = (0..w * h).map(|i| if i % w < 12 { 1 } else { 3 }).collect();
        pixels[4 * w + 11] = [0.3; 3];
        let m = LocalMean::new(&pixels, &class, w, h, 2);
        let r = m.reference(&pixels, &class);
        assert!(r[4 * w + 11][0] > 0.55, "{:?}", r[4 * w + 11]);
        assert!((r[4 * w + 12][0] - 0.1).abs() < 1e-5, "{:?}", r[4 * w + 12]);
    }

    #[test]
    fn max_albedo_is_the_quantile_of_the_trusted_pixels() {
        let old = map([1.0 / 0.282_094_8; 3]); // E = 1
        let n = vec![[0.0, 0.0, 1.0]; 101];
        let pixels: Vec<[f32; 3]> = (0..=100).map(|i| [i as f32 / 100.0; 3]).collect();
        let mut trust = vec![true; 101];
        trust[100] = false; // the brightest is not trusted
                            // 100 trusted values 0.00 … 0.99: the 0.99 quantile is the 99th of them (index 98).
        let q = max_albedo(&pixels, &n, &trust, &old, [1e-6; 3], 0.99).unwrap();
        assert!((q - 0.98).abs() < 1e-5, "{q}");
        assert!(max_albedo(&pixels, &n, &[false; 101], &old, [1e-6; 3], 0.99).is_none());
        assert!(max_albedo(&pixels, &n, &trust, &old, [1e-6; 3], 0.0).is_none());
    }
}
