//! Relighting a pixel the matte says is only partly the person: the compositing equation
//! `I = α F + (1 − α) B` (the matte's `α`, the person's colour `F`, the background's `B`).
//!
//! The ratio image (eq. 8, 13) relights the person, not the background behind a hair strand or
//! an ear's rim, so such a pixel should become `I′ = α F r + (1 − α) B = I + α F (r − 1)`, not
//! `I + α I (r − 1)`, which relights the background's share too: dark hair against a bright
//! sky then grows a bright halo under a light that brightens the hair's top. The blend weight is
//! therefore the person's share of the pixel's light, `s = α F / I` (luminance, so one weight
//! serves the three channels, and a preview can use it as it uses `α`). Two estimates of it:
//!
//! - from the background, `s_B = 1 − (1 − α) B / I`, with `B` the brightness of the pixels nearby
//!   that are certainly background (α ≤ [`BACKGROUND`]): exact when `B` and α are, and 1 at
//!   α = 1. An error δα of the matte moves it by δα·B/I: stable where the background is darker
//!   than the pixel (an ear's lit rim before a shaded wall), not where it is much brighter (a
//!   dark strand on a bright sky, where the matte's 0.95 against 0.99 would mean a share of 0.5
//!   against 0.9);
//! - from the person, `s_F = α F / I`, with `F` the brightness of the certainly-person pixels
//!   nearby (α ≥ [`CONFIDENT`]): moved by δα·F/I, stable on dark hair before a bright sky, but
//!   biased wherever the pixels nearby are another part of the person (the ear's lit skin beside
//!   dark hair). So it only ever lowers (`F/I ≤ 1`), and fades to α itself as the matte grows
//!   sure ([`SURE`] to 1), so that it is 1 at α = 1.
//!
//! `s = t s_B + (1 − t) s_F` with `t = min(1, I/B)²`, faded out as α → 0 (from
//! [`BACKGROUND_SURE`] down; at α = 0 an error of `B` is all of `s_B`'s, where `s_F` is 0): the
//! background's estimate where it is stable, the person's where it is not; where `F` and `B`
//! are both right the two agree. A first version used `s_F` alone below α = 0.95 and α above:
//! the weight jumped at that contour of the matte and followed the square windows of the mean, a
//! staircase of patches on an ear whose matte is uncertain (obama.jpg at yaw +55), which `s_F`
//! also dimmed to a third of its matte. The means are normalized convolutions on a grid of cells
//! half the radius wide, blurred by [`BLURS`] 3 × 3 means and interpolated bilinearly: smooth at
//! every pixel. Where nothing nearby is certain, an estimate is α itself.

use rayon::prelude::*;
use relight_sh::grid::{blur3, taps};

/// Matte value from which a pixel is taken to be the person alone (`F = I`).
pub const CONFIDENT: f32 = 0.95;
/// Matte value up to which a pixel is taken to be the background alone (`B = I`).
pub const BACKGROUND: f32 = 0.05;
/// Share of the pixels near a point that must be certain for its estimate to count fully (less,
/// and the estimate fades toward α).
const CERTAIN_SHARE: f32 = 0.25;
/// Matte value up to which the background's estimate fades out toward α = 0 (a smooth step):
/// at α → 0 its error δB / I is all of it (a background pixel brighter than the background's
/// mean nearby would take a share of the light), where the person's is 0.
pub const BACKGROUND_SURE: f32 = 0.5;
/// Linear brightness added to every brightness of a ratio (about 18/255 in sRGB): a pixel of the
/// darkest 8-bit levels is no evidence of its mixture.
const DARK: f32 = 0.005;
/// Matte value from which the person's estimate fades toward α (linearly, reaching it at 1).
pub const SURE: f32 = 0.5;

/// How many 3 × 3 means smooth the cells.
pub const BLURS: usize = 4;

/// Rec. 709 luminance weights.
const LUMA: [f32; 3] = [0.2126, 0.7152, 0.0722];

#[inline]
fn lum(p: &[f32; 3]) -> f32 {
    LUMA[0] * p[0] + LUMA[1] * p[1] + LUMA[2] * p[2]
}

/// The brightness of the certain person and the certain background around every pixel of a
/// window ([`Mixing::new`]), and the person's share of a pixel from it ([`Mixing::share`]).
#[derive(Clone, Debug)]
pub struct Mixing {
    /// Grid width in cells.
    gw: usize,
    /// Per column and per row of the window: its bilinear taps between the cells' centres.
    xs: Vec<(usize, usize, f32)>,
    ys: Vec<(usize, usize, f32)>,
    /// Per node: [person luminance sum, person share, background luminance sum, background
    /// share], each a mean over the cells around (sums are per pixel of the cell).
    nodes: Vec<[f32; 4]>,
}

impl Mixing {
    /// The means around every pixel of a `w × h` window within about `radius` pixels. The
    /// window's linear pixels and matte are read in place: pixel (x, y) of the window is
    /// `pixels[y * stride + x]` and `matte[y * stride + x]` (both start at the window's first
    /// pixel of a photo `stride` pixels wide).
    ///
    /// # Panics
    /// When `stride < w`, or `pixels` or `matte` is too short for the window.
    pub fn new(
        pixels: &[[f32; 3]],
        matte: &[f32],
        stride: usize,
        w: usize,
        h: usize,
        radius: usize,
    ) -> Mixing {
        let cs = (radius / 2).max(1);
        let (gw, gh) = (w.div_ceil(cs).max(1), h.div_ceil(cs).max(1));
        if w == 0 || h == 0 {
            return Mixing {
                gw,
                nodes: vec![[0.0; 4]; gw * gh],
                xs: Vec::new(),
                ys: Vec::new(),
            };
        }
        assert!(stride >= w, "stride {stride} < width {w}");
        let need = (h - 1) * stride + w;
        assert!(pixels.len() >= need && matte.len() >= need, "pixels");
        // Per cell: sums over its pixels, divided by its pixel count.
        let mut cells = vec![[0.0f32; 4]; gw * gh];
        cells.par_chunks_mut(gw).enumerate().for_each(|(cy, crow)| {
            let (y0, y1) = (cy * cs, ((cy + 1) * cs).min(h));
            let mut acc = vec![[0.0f64; 4]; gw];
            for y in y0..y1 {
                let (prow, mrow) = (
                    &pixels[y * stride..y * stride + w],
                    &matte[y * stride..y * stride + w],
                );
                // A cell's pixels at a time (no division per pixel).
                for ((c, ps), ms) in acc.iter_mut().zip(prow.chunks(cs)).zip(mrow.chunks(cs)) {
                    for (p, &a) in ps.iter().zip(ms) {
                        if a >= CONFIDENT {
                            c[0] += f64::from(lum(p).max(0.0));
                            c[1] += 1.0;
                        } else if a <= BACKGROUND {
                            c[2] += f64::from(lum(p).max(0.0));
                            c[3] += 1.0;
                        }
                    }
                }
            }
            for (cx, (c, a)) in crow.iter_mut().zip(&acc).enumerate() {
                let n = ((y1 - y0) * (((cx + 1) * cs).min(w) - cx * cs)) as f64;
                *c = a.map(|v| (v / n) as f32);
            }
        });
        // Four times a 3 × 3 mean: nearly a Gaussian of about a third of the radius, reaching out
        // to twice the radius, smooth once interpolated (a certain region's estimate fades in
        // over several cells, not at the edge of a window).
        for _ in 0..BLURS {
            cells = blur3(&cells, gw, gh);
        }
        Mixing {
            gw,
            nodes: cells,
            xs: (0..w).map(|x| taps(x, cs, gw)).collect(),
            ys: (0..h).map(|y| taps(y, cs, gh)).collect(),
        }
    }

    /// The person's share of the light of window pixel (x, y), whose matte is `alpha` and linear
    /// colour `pixel` (module doc), in [0, 1].
    #[inline]
    pub fn share(&self, x: usize, y: usize, alpha: f32, pixel: &[f32; 3]) -> f32 {
        if alpha <= 0.0 || alpha >= 1.0 || alpha.is_nan() {
            return alpha.clamp(0.0, 1.0);
        }
        let (Some(&xt), Some(&yt)) = (self.xs.get(x), self.ys.get(y)) else {
            return alpha;
        };
        mix(alpha, lum(pixel), self.means(xt, yt))
    }

    /// [`Mixing::share`] of the `N` pixels of window row `y` from column `x0` on, `alpha[i]` and
    /// `pixels[i]` (at least `N` of them) those of column `x0 + i`, for matte values strictly
    /// between 0 and 1 (`out[i]` is anything elsewhere, for the caller to leave unused). The
    /// shares are computed branch-free in blocks the compiler vectorizes: always inlined, so
    /// that a caller inside `pulp::Arch::dispatch` gets the instruction set chosen there.
    ///
    /// # Panics
    /// When the row or a column is outside the window, or `pixels` is shorter than `N`.
    #[inline(always)]
    pub fn shares<const N: usize>(
        &self,
        x0: usize,
        y: usize,
        alpha: &[f32; N],
        pixels: &[[f32; 3]],
        out: &mut [f32; N],
    ) {
        let yt = self.ys[y];
        let xs = &self.xs[x0..x0 + N];
        let mut l = [0.0f32; N];
        let mut q = [[0.0f32; 4]; N];
        for i in 0..N {
            l[i] = lum(&pixels[i]);
            q[i] = self.means(xs[i], yt);
        }
        for i in 0..N {
            out[i] = mix(alpha[i], l[i], q[i]);
        }
    }

    /// The four means around a pixel with bilinear taps `(x0, x1, fx)` and `(y0, y1, fy)`.
    #[inline(always)]
    fn means(
        &self,
        (x0, x1, fx): (usize, usize, f32),
        (y0, y1, fy): (usize, usize, f32),
    ) -> [f32; 4] {
        let at = |gx: usize, gy: usize| &self.nodes[gy * self.gw + gx];
        let (a, b, c, d) = (at(x0, y0), at(x1, y0), at(x0, y1), at(x1, y1));
        std::array::from_fn(|k| {
            let top = a[k] + fx * (b[k] - a[k]);
            let bottom = c[k] + fx * (d[k] - c[k]);
            top + fy * (bottom - top)
        })
    }
}

/// The person's share of a mixed pixel (module doc) with matte `alpha` in (0, 1), luminance
/// `lum` and the means `q` around it ([`Mixing`]'s nodes interpolated): every branch computed
/// and selected, so that a loop over pixels vectorizes.
#[inline(always)]
fn mix(alpha: f32, lum: f32, q: [f32; 4]) -> f32 {
    // Ratios of brightness are taken with a floor: near black they are 8-bit quantization.
    let l = lum.max(0.0) + DARK;
    // Each estimate fades to α where few certain pixels are near.
    let sure = ((alpha - SURE) / (1.0 - SURE)).clamp(0.0, 1.0);
    let s_f = {
        let t = (q[1] / CERTAIN_SHARE).min(1.0);
        let f = q[0] / q[1] + DARK;
        let e =
            t * (alpha * ((f / l).min(1.0) + sure * (1.0 - (f / l).min(1.0)))) + (1.0 - t) * alpha;
        if q[1] <= 0.0 {
            alpha
        } else {
            e
        }
    };
    // The background's estimate and how stable it is (t = 0 without one).
    let (s_b, t) = {
        let b = q[2] / q[3] + DARK;
        let a = (alpha / BACKGROUND_SURE).min(1.0);
        let m = (l / b).min(1.0);
        let t = (q[3] / CERTAIN_SHARE).min(1.0) * (m * m) * (a * a * (3.0 - 2.0 * a));
        if q[3] > 0.0 {
            (1.0 - (1.0 - alpha) * b / l, t)
        } else {
            (alpha, 0.0)
        }
    };
    let s = (t * s_b + (1.0 - t) * s_f).clamp(0.0, 1.0);
    if !l.is_finite() || (q[1] <= 0.0 && q[3] <= 0.0) {
        alpha
    } else {
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shares of a `w × h` window of one photo (stride `w`).
    fn shares(px: &[[f32; 3]], matte: &[f32], w: usize, h: usize, radius: usize) -> Vec<f32> {
        let m = Mixing::new(px, matte, w, w, h, radius);
        (0..w * h)
            .map(|i| m.share(i % w, i / w, matte[i], &px[i]))
            .collect()
    }

    /// Columns of (luminance, matte) repeated over `h` rows.
    fn columns(cols: &[(f32, f32)], h: usize) -> (Vec<[f32; 3]>, Vec<f32>) {
        let px = (0..h).flat_map(|_| cols.iter().map(|c| [c.0; 3])).collect();
        let mt = (0..h).flat_map(|_| cols.iter().map(|c| c.1)).collect();
        (px, mt)
    }

    #[test]
    fn dark_hair_on_a_bright_sky_relights_only_the_hair() {
        // Left the person (dark, α = 1), right the sky (bright, α = 0), one column of mixed
        // pixels between (α = 0.5, I = 0.5 · 0.05 + 0.5 · 0.8).
        let mut cols = vec![(0.05, 1.0); 4];
        cols.push((0.425, 0.5));
        cols.extend([(0.8, 0.0); 4]);
        let (px, mt) = columns(&cols, 3);
        let s = shares(&px, &mt, 9, 3, 2);
        // The person's share of the mixed pixel: α F / I = 0.5 · 0.05 / 0.425 (both estimates,
        // with the dark floor on every brightness).
        let want = 0.5 * (0.05 + DARK) / (0.425 + DARK);
        for y in 0..3 {
            assert!((s[y * 9 + 4] - want).abs() < 1e-5, "{}", s[y * 9 + 4]);
            assert_eq!(s[y * 9], 1.0);
            assert_eq!(s[y * 9 + 8], 0.0);
        }
    }

    #[test]
    fn a_bright_rim_before_a_darker_background_stays_the_person_s() {
        // Dark hair (α = 1), then an ear's lit rim the matte is unsure of (α = 0.6, brighter than
        // both), then a darker grey background: the background says the rim's light is 80 % the
        // person's, and is trusted (darker than the rim); the hair beside it is no guess of the
        // rim's colour (the person's estimate alone gave 0.6 · 0.05 / 0.4 = 0.075).
        let mut cols = vec![(0.05, 1.0); 4];
        cols.push((0.4, 0.6));
        cols.extend([(0.2, 0.0); 4]);
        let (px, mt) = columns(&cols, 3);
        let s = shares(&px, &mt, 9, 3, 2);
        let want = 1.0 - 0.4 * (0.2 + DARK) / (0.4 + DARK);
        assert!((s[4] - want).abs() < 1e-5, "{}", s[4]);
    }

    #[test]
    fn the_share_is_continuous_in_the_matte() {
        // A ramp of the matte through the confident value over pixels brighter than the person
        // nearby: steps of 0.005 in α change the share by a few hundredths at most (the first
        // version jumped from 0.31 to 0.95 where α crossed 0.95).
        let (w, h) = (41usize, 5usize);
        let mut cols = vec![(0.1, 1.0); 10];
        cols.extend((0..21).map(|i| (0.3, 0.9 + 0.1 * i as f32 / 20.0 - 1e-4)));
        cols.extend([(0.2, 0.0); 10]);
        let (px, mt) = columns(&cols, h);
        let s = shares(&px, &mt, w, h, 8);
        let row = &s[2 * w + 10..2 * w + 31];
        for p in row.windows(2) {
            assert!((p[1] - p[0]).abs() < 0.05, "{row:?}");
        }
    }

    #[test]
    fn nothing_certain_nearby_keeps_the_matte() {
        let (px, mt) = columns(&[(0.3, 0.4); 5], 1);
        assert!(shares(&px, &mt, 5, 1, 1).iter().all(|&v| v == 0.4));
    }

    #[test]
    fn a_window_read_in_place_is_the_window_copied() {
        // A 23 × 17 photo with a mixed band, its 11 × 9 window at (5, 4).
        let (pw, ph) = (23usize, 17usize);
        let photo: Vec<[f32; 3]> = (0..pw * ph)
            .map(|i| {
                let (x, y) = (i % pw, i / pw);
                [0.03 * x as f32, 0.05 * y as f32, 0.02 * (x + y) as f32]
            })
            .collect();
        let matte: Vec<f32> = (0..pw * ph)
            .map(|i| [1.0, 0.97, 0.6, 0.3, 0.0][(i % pw + i / pw) % 5])
            .collect();
        let (x0, y0, w, h) = (5usize, 4usize, 11usize, 9usize);
        let cut = |v: &[f32]| -> Vec<f32> {
            (0..h)
                .flat_map(|y| v[(y0 + y) * pw + x0..(y0 + y) * pw + x0 + w].to_vec())
                .collect()
        };
        let copy: Vec<[f32; 3]> = (0..h)
            .flat_map(|y| photo[(y0 + y) * pw + x0..(y0 + y) * pw + x0 + w].to_vec())
            .collect();
        let mcopy = cut(&matte);
        let a = shares(&copy, &mcopy, w, h, 2);
        let m = Mixing::new(&photo[y0 * pw + x0..], &matte[y0 * pw + x0..], pw, w, h, 2);
        let b: Vec<f32> = (0..w * h)
            .map(|i| m.share(i % w, i / w, mcopy[i], &copy[i]))
            .collect();
        assert_eq!(a, b);
        assert_ne!(a, mcopy, "some shares differ from the matte");
    }

    #[test]
    fn a_row_of_shares_at_once_is_the_shares_one_by_one() {
        // A 40 × 6 window of mixed pixels beside certain person and background, brightness and
        // matte varying along the row; every run of 8 mixed pixels from every column.
        let (w, h) = (40usize, 6usize);
        let px: Vec<[f32; 3]> = (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                [
                    0.02 * x as f32,
                    0.5 - 0.01 * x as f32,
                    0.1 + 0.03 * y as f32,
                ]
            })
            .collect();
        let mt: Vec<f32> = (0..w * h)
            .map(|i| match i % w {
                0..=5 => 1.0,
                34.. => 0.0,
                x => 0.02 + 0.96 * ((x * 7 + i / w * 3) % 29) as f32 / 28.0,
            })
            .collect();
        let m = Mixing::new(&px, &mt, w, w, h, 4);
        for y in 0..h {
            for x0 in 6..w - 8 {
                let i0 = y * w + x0;
                let alpha: [f32; 8] = std::array::from_fn(|i| mt[i0 + i]);
                let mut out = [0.0f32; 8];
                m.shares(x0, y, &alpha, &px[i0..], &mut out);
                for i in 0..8 {
                    if alpha[i] > 0.0 && alpha[i] < 1.0 {
                        let one = m.share(x0 + i, y, alpha[i], &px[i0 + i]);
                        assert_eq!(out[i].to_bits(), one.to_bits(), "({}, {y})", x0 + i);
                    }
                }
            }
        }
    }
}
