//! Relighting a pixel the matte says is only partly the person: the compositing equation
//! `I = α F + (1 − α) B` (the matte's `α`, the person's colour `F`, the background's `B`).
//!
//! The ratio image (eq. 8, 13) relights the person, not the background behind a hair strand or
//! an ear's rim, so such a pixel should become `I′ = α F r + (1 − α) B = I + α F (r − 1)`, not
//! `I + α I (r − 1)`, which relights the background's share too: dark hair against a bright
//! sky then grows a bright halo under a light that brightens the hair's top. With the person's
//! brightness `F` taken from the pixels nearby that are certainly the person (α ≥
//! [`CONFIDENT`]), the blend weight `α` becomes `α · min(1, F / I)` (luminance, so one weight
//! serves the three channels, and a preview can use it as it uses `α`): only ever lowered, as
//! the mean of the certain pixels nearby is a poor guess of a brighter person's colour (the
//! skin of the temple beside dark hair on a dark backdrop). Where nothing nearby is certainly
//! the person the weight stays `α`.

use rayon::prelude::*;

/// Matte value from which a pixel is taken to be the person alone (`F = I`).
pub const CONFIDENT: f32 = 0.95;

/// Rec. 709 luminance weights.
const LUMA: [f32; 3] = [0.2126, 0.7152, 0.0722];

/// Turns the matte weights `weight` of a `w × h` window into the weights of the person's share
/// of each pixel (module doc), looking for the person's brightness within `radius` pixels. The
/// window's linear pixels are read in place: pixel (x, y) of the window is
/// `pixels[y * stride + x]` (`pixels` starts at the window's first pixel of a photo `stride`
/// pixels wide; `stride = w` for a window of its own).
///
/// The luminance of the confident pixels and their count are summed into integral images, row
/// by row (rows in parallel), then down the columns; the weights are then set row by row in
/// parallel. Every sum is formed in the same order as a serial pass would, so the result does
/// not depend on the threads.
///
/// # Panics
/// When `weight` is not `w × h` long, `stride < w`, or `pixels` is too short for the window.
pub fn foreground_weight(
    pixels: &[[f32; 3]],
    stride: usize,
    weight: &mut [f32],
    w: usize,
    h: usize,
    radius: usize,
) {
    assert_eq!(weight.len(), w * h, "weight");
    if w == 0 || h == 0 {
        return;
    }
    assert!(stride >= w, "stride {stride} < width {w}");
    assert!(pixels.len() >= (h - 1) * stride + w, "pixels");
    let lum = |p: &[f32; 3]| LUMA[0] * p[0] + LUMA[1] * p[1] + LUMA[2] * p[2];
    let row = |y: usize| &pixels[y * stride..y * stride + w];
    // Integral images of the confident pixels' luminance and count: each row's running sums...
    let iw = w + 1;
    let mut sum = vec![0.0f64; iw * (h + 1)];
    let mut cnt = vec![0u32; iw * (h + 1)];
    sum[iw..]
        .par_chunks_mut(iw)
        .zip(cnt[iw..].par_chunks_mut(iw))
        .zip(weight.par_chunks(w))
        .enumerate()
        .for_each(|(y, ((srow, crow), wrow))| {
            let (mut rs, mut rc) = (0.0f64, 0u32);
            for (x, (p, &a)) in row(y).iter().zip(wrow).enumerate() {
                if a >= CONFIDENT {
                    rs += f64::from(lum(p).max(0.0));
                    rc += 1;
                }
                srow[x + 1] = rs;
                crow[x + 1] = rc;
            }
        });
    // ... then down the columns: `I(y + 1, x) = I(y, x) + row sum`, as the serial pass adds.
    for y in 1..=h {
        let (above, here) = sum.split_at_mut(y * iw);
        for (v, a) in here[..iw].iter_mut().zip(&above[(y - 1) * iw..]) {
            *v += *a;
        }
        let (above, here) = cnt.split_at_mut(y * iw);
        for (v, a) in here[..iw].iter_mut().zip(&above[(y - 1) * iw..]) {
            *v += *a;
        }
    }
    let at = |yy: usize, xx: usize| yy * iw + xx;
    weight.par_chunks_mut(w).enumerate().for_each(|(y, wrow)| {
        let (y0, y1) = (y.saturating_sub(radius), (y + radius + 1).min(h));
        for (x, (a, p)) in wrow.iter_mut().zip(row(y)).enumerate() {
            if *a <= 0.0 || *a >= CONFIDENT {
                continue;
            }
            let (x0, x1) = (x.saturating_sub(radius), (x + radius + 1).min(w));
            let n = cnt[at(y1, x1)] + cnt[at(y0, x0)] - cnt[at(y0, x1)] - cnt[at(y1, x0)];
            if n == 0 {
                continue;
            }
            let s = sum[at(y1, x1)] + sum[at(y0, x0)] - sum[at(y0, x1)] - sum[at(y1, x0)];
            let f = (s / f64::from(n)) as f32;
            let l = lum(p);
            if !(l > 1e-6 && f.is_finite()) {
                continue;
            }
            // α F / I where the person is darker than the pixel (F < I: the background's
            // share brightens it). Never raised: where the person looks brighter than the
            // pixel, the certain pixels nearby are likely another part of the person (skin
            // beside dark hair), not this pixel's colour.
            *a *= (f / l).min(1.0);
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dark_hair_on_a_bright_sky_relights_only_the_hair() {
        // Left half the person (dark, α = 1), right half the sky (bright, α = 0), one column of
        // mixed pixels between (α = 0.5, I = 0.5 · 0.05 + 0.5 · 0.8).
        let (w, h) = (9, 3);
        let mut px = vec![[0.0f32; 3]; w * h];
        let mut wt = vec![0.0f32; w * h];
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                let (v, a) = match x {
                    0..=3 => (0.05, 1.0),
                    4 => (0.425, 0.5),
                    _ => (0.8, 0.0),
                };
                px[i] = [v; 3];
                wt[i] = a;
            }
        }
        foreground_weight(&px, w, &mut wt, w, h, 2);
        // The person's share of the mixed pixel: α F / I = 0.5 · 0.05 / 0.425.
        let want = 0.5 * 0.05 / 0.425;
        for y in 0..h {
            assert!((wt[y * w + 4] - want).abs() < 1e-5, "{}", wt[y * w + 4]);
            assert_eq!(wt[y * w], 1.0);
            assert_eq!(wt[y * w + 8], 0.0);
        }
    }

    #[test]
    fn nothing_certain_nearby_keeps_the_matte() {
        let (w, h) = (5, 1);
        let px = vec![[0.3f32; 3]; w * h];
        let mut wt = vec![0.4f32; w * h];
        foreground_weight(&px, w, &mut wt, w, h, 1);
        assert!(wt.iter().all(|&v| v == 0.4));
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
        let (x0, y0, w, h) = (5usize, 4usize, 11usize, 9usize);
        let weights: Vec<f32> = (0..w * h)
            .map(|i| [1.0, 0.97, 0.6, 0.3, 0.0][(i % w + i / w) % 5])
            .collect();
        let copy: Vec<[f32; 3]> = (0..h)
            .flat_map(|y| photo[(y0 + y) * pw + x0..(y0 + y) * pw + x0 + w].to_vec())
            .collect();
        let mut a = weights.clone();
        foreground_weight(&copy, w, &mut a, w, h, 2);
        let mut b = weights.clone();
        foreground_weight(&photo[y0 * pw + x0..], pw, &mut b, w, h, 2);
        assert_eq!(a, b);
        assert_ne!(a, weights, "some weights are lowered");
    }
}
