//! Edge-following upsampling of a coarse matte: the fast colour guided filter (He, Sun & Tang,
//! "Guided Image Filtering", ECCV 2010 / PAMI 2013, Algorithm 2 with the colour guide of §3.5;
//! He & Sun, "Fast Guided Filter", arXiv 1505.00996, for the subsampled variant).
//!
//! In a window ω_k the output is a linear function of the guide I (three channels):
//! q_i = a_kᵀ I_i + b_k, with a_k = (Σ_k + ε U)⁻¹ (mean_k(I p) − μ_k p̄_k) and b_k = p̄_k − a_kᵀ μ_k,
//! where Σ_k is the 3×3 covariance of I in ω_k (PAMI eq. 19–21). Averaging a and b over the
//! windows that cover a pixel gives q_i = ā_iᵀ I_i + b̄_i. The fast variant computes ā and b̄ at a
//! reduced working resolution and upsamples them bilinearly; the last step, ā·I + b̄, uses the
//! full-resolution photo, so the matte's edges land on the photo's edges at full resolution.
//!
//! Box means are O(N) (running sums, one pass per axis), windows clipped at the border and
//! normalized by the number of pixels they cover.

use image::RgbImage;
use rayon::prelude::*;

/// A planar f32 image (row-major, `width × height` values per plane).
#[derive(Clone, Debug, PartialEq)]
pub struct Plane {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Values, row-major.
    pub data: Vec<f32>,
}

/// Mean over the (2r+1)×(2r+1) window clipped to the image, for every pixel: O(N), independent
/// of `r`.
pub fn box_mean(src: &[f32], width: usize, height: usize, r: usize) -> Vec<f32> {
    debug_assert_eq!(src.len(), width * height);
    let mut out = vec![0.0f32; width * height];
    if width == 0 || height == 0 {
        return out;
    }
    // Horizontal running sums (windows clipped), then a vertical pass over rows.
    let inv_w = window_inverses(width, r);
    let mut horiz = vec![0.0f32; width * height];
    let block = RUNNING_ROWS * width;
    let whole = height / RUNNING_ROWS * block;
    for (rows, out) in src[..whole]
        .chunks_exact(block)
        .zip(horiz[..whole].chunks_exact_mut(block))
    {
        running_sums::<RUNNING_ROWS>(rows, out, width, r, &inv_w);
    }
    for (row, out) in src[whole..]
        .chunks_exact(width)
        .zip(horiz[whole..].chunks_exact_mut(width))
    {
        running_sums::<1>(row, out, width, r, &inv_w);
    }
    let mut acc = vec![0.0f32; width];
    for y in 0..r.min(height - 1) + 1 {
        for (a, &v) in acc.iter_mut().zip(&horiz[y * width..(y + 1) * width]) {
            *a += v;
        }
    }
    for y in 0..height {
        let lo = y.saturating_sub(r);
        let hi = (y + r).min(height - 1);
        let inv = 1.0 / (hi - lo + 1) as f32;
        for (o, &a) in out[y * width..(y + 1) * width].iter_mut().zip(&acc) {
            *o = a * inv;
        }
        if y + r + 1 < height {
            let add = &horiz[(y + r + 1) * width..(y + r + 2) * width];
            for (a, &v) in acc.iter_mut().zip(add) {
                *a += v;
            }
        }
        if y >= r {
            let sub = &horiz[(y - r) * width..(y - r + 1) * width];
            for (a, &v) in acc.iter_mut().zip(sub) {
                *a -= v;
            }
        }
    }
    out
}

/// Per column of a row `width` long, 1 / the number of values its window of radius `r` covers.
fn window_inverses(width: usize, r: usize) -> Vec<f32> {
    (0..width)
        .map(|x| {
            let lo = x.saturating_sub(r);
            let hi = (x + r).min(width - 1);
            1.0 / (hi - lo + 1) as f32
        })
        .collect()
}

/// Rows that [`box_mean`]'s horizontal pass runs together.
const RUNNING_ROWS: usize = 8;

/// The horizontal window means of `R` rows of `width` values (`rows`, row-major) into `out`:
/// each row's running sum is added in the same order as alone, so it gives the same bits, and
/// the rows' chains of additions overlap instead of waiting for each other.
#[inline]
fn running_sums<const R: usize>(
    rows: &[f32],
    out: &mut [f32],
    width: usize,
    r: usize,
    inv_w: &[f32],
) {
    let mut acc = [0.0f32; R];
    for (l, a) in acc.iter_mut().enumerate() {
        for &v in &rows[l * width..l * width + r.min(width - 1) + 1] {
            *a += v;
        }
    }
    for x in 0..width {
        for (l, a) in acc.iter().enumerate() {
            out[l * width + x] = a * inv_w[x];
        }
        if x + r + 1 < width {
            for (l, a) in acc.iter_mut().enumerate() {
                *a += rows[l * width + x + r + 1];
            }
        }
        if x >= r {
            for (l, a) in acc.iter_mut().enumerate() {
                *a -= rows[l * width + x - r];
            }
        }
    }
}

/// The guided filter's linear coefficients, already averaged over the windows (ā: three planes,
/// b̄: one), at the guide's resolution.
#[derive(Clone, Debug, PartialEq)]
pub struct Coefficients {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// ā for the R, G and B channels of the guide.
    pub a: [Vec<f32>; 3],
    /// b̄.
    pub b: Vec<f32>,
}

/// Colour guided filter coefficients for input `p` guided by `guide` (three planes in [0, 1],
/// same size as `p`), window radius `r`, regularization `eps` (on variances of values in
/// [0, 1]). PAMI 2013 eq. 19–21, then the mean of a and b over the windows.
#[allow(clippy::needless_range_loop)] // one index into a dozen planes
pub fn coefficients(
    guide: &[Vec<f32>; 3],
    p: &[f32],
    width: usize,
    height: usize,
    r: usize,
    eps: f32,
) -> Coefficients {
    let n = width * height;
    let bm = |v: &[f32]| box_mean(v, width, height, r);
    let prod = |a: &[f32], b: &[f32]| a.iter().zip(b).map(|(x, y)| x * y).collect::<Vec<f32>>();
    let [ir, ig, ib] = guide;
    let mean = [bm(ir), bm(ig), bm(ib)];
    let mean_p = bm(p);
    let mean_ip = [bm(&prod(ir, p)), bm(&prod(ig, p)), bm(&prod(ib, p))];
    let rr = bm(&prod(ir, ir));
    let rg = bm(&prod(ir, ig));
    let rb = bm(&prod(ir, ib));
    let gg = bm(&prod(ig, ig));
    let gb = bm(&prod(ig, ib));
    let bb = bm(&prod(ib, ib));
    let mut a = [vec![0.0f32; n], vec![0.0f32; n], vec![0.0f32; n]];
    let mut b = vec![0.0f32; n];
    for i in 0..n {
        let (mr, mg, mb) = (mean[0][i], mean[1][i], mean[2][i]);
        let mp = mean_p[i];
        // covariance of (I, p) and of I, regularized
        let c = [
            mean_ip[0][i] - mr * mp,
            mean_ip[1][i] - mg * mp,
            mean_ip[2][i] - mb * mp,
        ];
        let s_rr = rr[i] - mr * mr + eps;
        let s_rg = rg[i] - mr * mg;
        let s_rb = rb[i] - mr * mb;
        let s_gg = gg[i] - mg * mg + eps;
        let s_gb = gb[i] - mg * mb;
        let s_bb = bb[i] - mb * mb + eps;
        // inverse of the symmetric 3×3 by cofactors
        let i_rr = s_gg * s_bb - s_gb * s_gb;
        let i_rg = s_gb * s_rb - s_rg * s_bb;
        let i_rb = s_rg * s_gb - s_gg * s_rb;
        let i_gg = s_rr * s_bb - s_rb * s_rb;
        let i_gb = s_rb * s_rg - s_rr * s_gb;
        let i_bb = s_rr * s_gg - s_rg * s_rg;
        let det = s_rr * i_rr + s_rg * i_rg + s_rb * i_rb;
        let (ar, ag, ab) = if det.is_finite() && det > 0.0 {
            let inv = 1.0 / det;
            (
                (i_rr * c[0] + i_rg * c[1] + i_rb * c[2]) * inv,
                (i_rg * c[0] + i_gg * c[1] + i_gb * c[2]) * inv,
                (i_rb * c[0] + i_gb * c[1] + i_bb * c[2]) * inv,
            )
        } else {
            (0.0, 0.0, 0.0)
        };
        a[0][i] = ar;
        a[1][i] = ag;
        a[2][i] = ab;
        b[i] = mp - ar * mr - ag * mg - ab * mb;
    }
    Coefficients {
        width,
        height,
        a: [bm(&a[0]), bm(&a[1]), bm(&a[2])],
        b: bm(&b),
    }
}

/// Source index and weight of bilinear sampling with pixel centres aligned (`dst` samples over
/// `src`): position (i + ½)·src/dst − ½, clamped to the edge.
pub(crate) fn bilinear_taps(src: usize, dst: usize) -> Vec<(usize, usize, f32)> {
    let scale = src as f32 / dst as f32;
    (0..dst)
        .map(|i| {
            let s = ((i as f32 + 0.5) * scale - 0.5).clamp(0.0, (src - 1) as f32);
            let i0 = (s.floor() as usize).min(src - 1);
            let i1 = (i0 + 1).min(src - 1);
            (i0, i1, s - i0 as f32)
        })
        .collect()
}

/// Bilinear resize of one plane, pixel centres aligned.
pub fn resize_bilinear(src: &[f32], sw: usize, sh: usize, dw: usize, dh: usize) -> Vec<f32> {
    let tx = bilinear_taps(sw, dw);
    let ty = bilinear_taps(sh, dh);
    let mut out = vec![0.0f32; dw * dh];
    let mut row = vec![0.0f32; sw];
    for (y, &(y0, y1, wy)) in ty.iter().enumerate() {
        let (r0, r1) = (&src[y0 * sw..(y0 + 1) * sw], &src[y1 * sw..(y1 + 1) * sw]);
        for ((o, &a), &b) in row.iter_mut().zip(r0).zip(r1) {
            *o = a + wy * (b - a);
        }
        for (o, &(x0, x1, wx)) in out[y * dw..(y + 1) * dw].iter_mut().zip(&tx) {
            *o = row[x0] + wx * (row[x1] - row[x0]);
        }
    }
    out
}

/// The last, full-resolution step: q = ā·I + b̄ with ā, b̄ upsampled bilinearly from the working
/// resolution to the photo's, clamped to [0, 1]. Rows run in parallel (rayon).
pub fn apply_full(c: &Coefficients, photo: &RgbImage) -> Vec<f32> {
    let w = photo.width() as usize;
    apply_full_spans(c, photo, |_| Some((0, w)))
}

/// [`apply_full`] only inside the row spans `span(y) = Some((x0, x1))` (pixels x0..x1 of row y);
/// every other pixel is 0. Inside a span each value is bit for bit [`apply_full`]'s.
pub fn apply_full_spans(
    c: &Coefficients,
    photo: &RgbImage,
    span: impl Fn(usize) -> Option<(usize, usize)> + Sync,
) -> Vec<f32> {
    let (w, h) = (photo.width() as usize, photo.height() as usize);
    let tx = bilinear_taps(c.width, w);
    let ty = bilinear_taps(c.height, h);
    let cw = c.width;
    // Zeroed by the allocator: the pages of rows outside every span are never touched.
    let mut out = vec![0.0f32; w * h];
    let raw = photo.as_raw();
    const K: f32 = 1.0 / 255.0;
    out.par_chunks_mut(w.max(1)).enumerate().for_each_init(
        || [(); 4].map(|_| vec![0.0f32; cw]),
        |rows, (y, orow)| {
            let Some((sx0, sx1)) = span(y) else {
                return;
            };
            let (sx0, sx1) = (sx0.min(w), sx1.min(w));
            if sx0 >= sx1 {
                return;
            }
            let (y0, y1, wy) = ty[y];
            // Vertical interpolation of the four coefficient planes (ā for R, G, B, then b̄),
            // each into its own row, over the columns the span's taps read (taps are monotonic).
            let (c0, c1) = (tx[sx0].0, tx[sx1 - 1].1 + 1);
            let planes = [&c.a[0], &c.a[1], &c.a[2], &c.b];
            for (row, p) in rows.iter_mut().zip(planes) {
                let (r0, r1) = (
                    &p[y0 * cw + c0..y0 * cw + c1],
                    &p[y1 * cw + c0..y1 * cw + c1],
                );
                for ((o, &a), &b) in row[c0..c1].iter_mut().zip(r0).zip(r1) {
                    *o = a + wy * (b - a);
                }
            }
            let [ra, ga, ba, bb] = &*rows;
            let prow = &raw[3 * sx0 + 3 * y * w..3 * sx1 + 3 * y * w];
            for ((o, &(x0, x1, wx)), px) in orow[sx0..sx1]
                .iter_mut()
                .zip(&tx[sx0..sx1])
                .zip(prow.chunks_exact(3))
            {
                let ar = ra[x0] + wx * (ra[x1] - ra[x0]);
                let ag = ga[x0] + wx * (ga[x1] - ga[x0]);
                let ab = ba[x0] + wx * (ba[x1] - ba[x0]);
                let b = bb[x0] + wx * (bb[x1] - bb[x0]);
                let q = (ar * px[0] as f32 + ag * px[1] as f32 + ab * px[2] as f32) * K + b;
                *o = q.clamp(0.0, 1.0);
            }
        },
    );
    out
}

/// Area-average downsample of the photo by an integer factor `f` (partial blocks at the right
/// and bottom edges average what they cover), into three planes in [0, 1].
pub fn downsample_area(photo: &RgbImage, f: usize) -> ([Vec<f32>; 3], usize, usize) {
    let (w, h) = (photo.width() as usize, photo.height() as usize);
    let (dw, dh) = (w.div_ceil(f), h.div_ceil(f));
    let mut planes = [
        vec![0.0f32; dw * dh],
        vec![0.0f32; dw * dh],
        vec![0.0f32; dw * dh],
    ];
    let raw = photo.as_raw();
    let [pr, pg, pb] = &mut planes;
    // Rows of blocks in parallel (integer sums: the same values in any order).
    pr.par_chunks_mut(dw.max(1))
        .zip(pg.par_chunks_mut(dw.max(1)))
        .zip(pb.par_chunks_mut(dw.max(1)))
        .enumerate()
        .for_each_init(
            || vec![0u32; 3 * dw],
            |acc, (by, ((or, og), ob))| {
                acc.iter_mut().for_each(|a| *a = 0);
                let (ys, ye) = (by * f, ((by + 1) * f).min(h));
                for y in ys..ye {
                    let row = &raw[3 * y * w..3 * (y + 1) * w];
                    // one block of f pixels (3f bytes) at a time, no division per pixel
                    for (block, a) in row.chunks(3 * f).zip(acc.chunks_exact_mut(3)) {
                        let (mut r, mut g, mut b) = (0u32, 0u32, 0u32);
                        for px in block.chunks_exact(3) {
                            r += px[0] as u32;
                            g += px[1] as u32;
                            b += px[2] as u32;
                        }
                        a[0] += r;
                        a[1] += g;
                        a[2] += b;
                    }
                }
                for bx in 0..dw {
                    let n = ((((bx + 1) * f).min(w) - bx * f) * (ye - ys)) as f32;
                    let k = 1.0 / (255.0 * n);
                    or[bx] = acc[3 * bx] as f32 * k;
                    og[bx] = acc[3 * bx + 1] as f32 * k;
                    ob[bx] = acc[3 * bx + 2] as f32 * k;
                }
            },
        );
    (planes, dw, dh)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_mean_matches_brute_force() {
        // Fewer rows than run together, and two blocks of them with three rows left over.
        for (w, h, r) in [0, 1, 2, 6, 9]
            .into_iter()
            .flat_map(|r| [(7, 5, r), (9, 2 * RUNNING_ROWS + 3, r)])
        {
            let src: Vec<f32> = (0..w * h).map(|i| ((i * 37) % 11) as f32).collect();
            let fast = box_mean(&src, w, h, r);
            for y in 0..h {
                for x in 0..w {
                    let (mut s, mut n) = (0.0, 0.0);
                    for yy in y.saturating_sub(r)..=(y + r).min(h - 1) {
                        for xx in x.saturating_sub(r)..=(x + r).min(w - 1) {
                            s += src[yy * w + xx];
                            n += 1.0;
                        }
                    }
                    assert!((fast[y * w + x] - s / n).abs() < 1e-4, "r {r} at {x},{y}");
                }
            }
        }
    }

    #[test]
    fn rows_run_together_give_the_bits_of_rows_run_alone() {
        let (w, r) = (23usize, 3usize);
        let inv = window_inverses(w, r);
        let rows: Vec<f32> = (0..RUNNING_ROWS * w)
            .map(|i| ((i * 7919) % 101) as f32 / 7.0 + 1e-3)
            .collect();
        let mut together = vec![0.0f32; RUNNING_ROWS * w];
        running_sums::<RUNNING_ROWS>(&rows, &mut together, w, r, &inv);
        for l in 0..RUNNING_ROWS {
            let mut alone = vec![0.0f32; w];
            running_sums::<1>(&rows[l * w..(l + 1) * w], &mut alone, w, r, &inv);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&together[l * w..(l + 1) * w]), bits(&alone), "row {l}");
        }
    }

    #[test]
    fn full_resolution_step_is_the_bilinear_coefficients_times_the_photo_bit_for_bit() {
        // Coefficients of 9 × 7 stretched over a 40 × 31 photo, every row or only a span.
        let mut seed = 12345u32;
        let mut next = || {
            seed = seed.wrapping_mul(1664525).wrapping_add(1013904223);
            (seed >> 8) as f32 / (1 << 24) as f32
        };
        let (cw, ch, w, h) = (9, 7, 40, 31);
        let mut plane = || {
            (0..cw * ch)
                .map(|_| next() * 2.0 - 0.5)
                .collect::<Vec<f32>>()
        };
        let c = Coefficients {
            width: cw,
            height: ch,
            a: [plane(), plane(), plane()],
            b: plane(),
        };
        let mut photo = RgbImage::new(w as u32, h as u32);
        for p in photo.pixels_mut() {
            *p = image::Rgb([0, 1, 2].map(|_| (next() * 255.0) as u8));
        }
        let (tx, ty) = (bilinear_taps(cw, w), bilinear_taps(ch, h));
        let at = |plane: &[f32], x: usize, y: usize| {
            let (x0, x1, wx) = tx[x];
            let (y0, y1, wy) = ty[y];
            let v =
                |xx: usize| plane[y0 * cw + xx] + wy * (plane[y1 * cw + xx] - plane[y0 * cw + xx]);
            v(x0) + wx * (v(x1) - v(x0))
        };
        let span = |y: usize| match y % 3 {
            0 => None,
            1 => Some((3 + y % 5, 17 + y)),
            _ => Some((0, w)),
        };
        let out = apply_full_spans(&c, &photo, span);
        for y in 0..h {
            for x in 0..w {
                let inside = span(y).is_some_and(|(a, b)| x >= a && x < b.min(w));
                let want = if inside {
                    let px = photo.get_pixel(x as u32, y as u32).0;
                    let q = (at(&c.a[0], x, y) * px[0] as f32
                        + at(&c.a[1], x, y) * px[1] as f32
                        + at(&c.a[2], x, y) * px[2] as f32)
                        * (1.0 / 255.0)
                        + at(&c.b, x, y);
                    q.clamp(0.0, 1.0)
                } else {
                    0.0
                };
                assert_eq!(out[y * w + x].to_bits(), want.to_bits(), "({x}, {y})");
            }
        }
    }

    #[test]
    fn bilinear_identity_at_same_size() {
        let src: Vec<f32> = (0..12).map(|i| i as f32).collect();
        assert_eq!(resize_bilinear(&src, 4, 3, 4, 3), src);
    }
}
