//! Image-comparison metrics for the ground-truth benchmarks, measured inside a face mask:
//! PSNR, SSIM (Wang, Bovik, Sheikh & Simoncelli 2004, with mask-weighted local statistics) and
//! the scale-invariant MSE (the error left after the best single gain, so an exposure difference
//! between the relit photo and the real one is not counted as a lighting error). They score the
//! relit photos of Yale B's T1 transfer (the paper's eq. 13) and T2 rotation (eq. 8, Fig. 6)
//! against the real ones; [`angle_deg`] scores T3's light directions.
//!
//! Values are linear intensities where 1.0 is the photo's white; the relit image is clipped to
//! [0, 1] first, as writing it to an 8- or 16-bit file would.

/// The three numbers reported for one comparison.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Metrics {
    /// Peak signal-to-noise ratio in dB (peak 1.0) over the masked pixels and all channels.
    pub psnr: f64,
    /// Mean structural similarity over the masked pixels (luminance), in [-1, 1].
    pub ssim: f64,
    /// Mean squared error after scaling `output` by the single gain that minimizes it.
    pub si_mse: f64,
}

/// Pixels with a mask value at or above this count as "inside the face".
pub const INSIDE: f32 = 0.5;

/// PSNR (peak 1) of a mean squared error; identical images (infinite PSNR) are capped at 100 dB
/// so JSON stays finite.
fn psnr_of_mse(mse: f64) -> f64 {
    if mse > 1e-10 {
        10.0 * (1.0 / mse).log10()
    } else {
        100.0
    }
}

/// The PSNR alone of [`compare`] (values clipped to [0, 1], pixels where `mask >= INSIDE`);
/// `None` when no pixel is inside or the lengths disagree.
pub fn psnr(output: &[[f32; 3]], truth: &[[f32; 3]], mask: &[f32]) -> Option<f64> {
    if output.len() != truth.len() || mask.len() != truth.len() {
        return None;
    }
    let clip = |v: f32| f64::from(v.clamp(0.0, 1.0));
    let (mut se, mut count) = (0.0f64, 0usize);
    for ((o, t), &m) in output.iter().zip(truth).zip(mask) {
        if m < INSIDE {
            continue;
        }
        count += 1;
        for ch in 0..3 {
            let d = clip(o[ch]) - clip(t[ch]);
            se += d * d;
        }
    }
    (count > 0).then(|| psnr_of_mse(se / (3 * count) as f64))
}

/// Compares `output` with `truth` over the pixels where `mask >= INSIDE`.
///
/// All three slices are `width * height` long (row-major). Returns `None` when no pixel is
/// inside the mask or the lengths disagree.
pub fn compare(
    output: &[[f32; 3]],
    truth: &[[f32; 3]],
    mask: &[f32],
    width: usize,
    height: usize,
) -> Option<Metrics> {
    let n = width.checked_mul(height)?;
    if output.len() != n || truth.len() != n || mask.len() != n {
        return None;
    }
    let clip = |v: f32| f64::from(v.clamp(0.0, 1.0));
    let (mut se, mut xy, mut xx, mut yy, mut count) = (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0usize);
    for i in 0..n {
        if mask[i] < INSIDE {
            continue;
        }
        count += 1;
        for ch in 0..3 {
            let x = clip(output[i][ch]);
            let y = clip(truth[i][ch]);
            se += (x - y) * (x - y);
            xy += x * y;
            xx += x * x;
            yy += y * y;
        }
    }
    if count == 0 {
        return None;
    }
    let m = (3 * count) as f64;
    let psnr = psnr_of_mse(se / m);
    // min over a of sum (a x - y)^2 = yy - xy^2 / xx.
    let si_mse = if xx > 0.0 {
        ((yy - xy * xy / xx) / m).max(0.0)
    } else {
        yy / m
    };
    let lum = |img: &[[f32; 3]]| -> Vec<f64> {
        img.iter()
            .map(|p| (clip(p[0]) + clip(p[1]) + clip(p[2])) / 3.0)
            .collect()
    };
    let ssim = ssim_masked(&lum(output), &lum(truth), mask, width, height);
    Some(Metrics { psnr, ssim, si_mse })
}

/// SSIM with an 11×11 Gaussian window (σ = 1.5), C1 = (0.01)², C2 = (0.03)² for a peak of 1,
/// where each local mean and (co)variance is weighted by the mask as well, so pixels outside
/// the face (unchanged by relighting, different in the ground truth) do not enter the statistics.
/// The SSIM map is averaged over the pixels inside the mask.
fn ssim_masked(x: &[f64], y: &[f64], mask: &[f32], w: usize, h: usize) -> f64 {
    const R: usize = 5;
    const SIGMA: f64 = 1.5;
    const C1: f64 = 0.01 * 0.01;
    const C2: f64 = 0.03 * 0.03;
    let g: Vec<f64> = (0..=2 * R)
        .map(|i| {
            let d = i as f64 - R as f64;
            (-d * d / (2.0 * SIGMA * SIGMA)).exp()
        })
        .collect();
    let inside: Vec<f64> = mask
        .iter()
        .map(|&m| if m >= INSIDE { 1.0 } else { 0.0 })
        .collect();
    // Separable weighted sums of m, m x, m y, m x², m y², m x y.
    let fields: [Vec<f64>; 6] = [
        inside.clone(),
        (0..w * h).map(|i| inside[i] * x[i]).collect(),
        (0..w * h).map(|i| inside[i] * y[i]).collect(),
        (0..w * h).map(|i| inside[i] * x[i] * x[i]).collect(),
        (0..w * h).map(|i| inside[i] * y[i] * y[i]).collect(),
        (0..w * h).map(|i| inside[i] * x[i] * y[i]).collect(),
    ];
    let blurred: Vec<Vec<f64>> = fields.iter().map(|f| blur(f, w, h, &g)).collect();
    let (mut sum, mut count) = (0.0, 0usize);
    for i in 0..w * h {
        if inside[i] == 0.0 {
            continue;
        }
        let wsum = blurred[0][i];
        if wsum <= 0.0 {
            continue;
        }
        let mx = blurred[1][i] / wsum;
        let my = blurred[2][i] / wsum;
        let vx = (blurred[3][i] / wsum - mx * mx).max(0.0);
        let vy = (blurred[4][i] / wsum - my * my).max(0.0);
        let cxy = blurred[5][i] / wsum - mx * my;
        let s =
            ((2.0 * mx * my + C1) * (2.0 * cxy + C2)) / ((mx * mx + my * my + C1) * (vx + vy + C2));
        sum += s;
        count += 1;
    }
    if count == 0 {
        0.0
    } else {
        sum / count as f64
    }
}

/// Separable convolution with kernel `g`, zero outside the image (the mask weights renormalize).
fn blur(f: &[f64], w: usize, h: usize, g: &[f64]) -> Vec<f64> {
    let rows = blur_pass(f, w, h, g, true);
    blur_pass(&rows, w, h, g, false)
}

/// One pass of [`blur`]: along x (`along_x`) or along y.
fn blur_pass(f: &[f64], w: usize, h: usize, g: &[f64], along_x: bool) -> Vec<f64> {
    let r = g.len() / 2;
    let mut out = vec![0.0; w * h];
    for yy in 0..h {
        for xx in 0..w {
            let (pos, len) = if along_x { (xx, w) } else { (yy, h) };
            let mut s = 0.0;
            for (k, gk) in g.iter().enumerate() {
                let p = pos as isize + k as isize - r as isize;
                if p >= 0 && (p as usize) < len {
                    let p = p as usize;
                    s += gk
                        * if along_x {
                            f[yy * w + p]
                        } else {
                            f[p * w + xx]
                        };
                }
            }
            out[yy * w + xx] = s;
        }
    }
    out
}

/// The global-gain baseline: `input` scaled by one factor so its mean inside the mask equals the
/// mean of `truth` there (per image, all channels together).
pub fn global_gain(input: &[[f32; 3]], truth: &[[f32; 3]], mask: &[f32]) -> Vec<[f32; 3]> {
    let (mut si, mut st) = (0.0f64, 0.0f64);
    for ((a, b), &m) in input.iter().zip(truth).zip(mask) {
        if m >= INSIDE {
            si += f64::from(a[0] + a[1] + a[2]);
            st += f64::from(b[0] + b[1] + b[2]);
        }
    }
    let k = if si > 0.0 { (st / si) as f32 } else { 1.0 };
    input
        .iter()
        .map(|p| [p[0] * k, p[1] * k, p[2] * k])
        .collect()
}

/// Angle in degrees between two directions (not necessarily unit); 180 if either is zero.
pub fn angle_deg(a: [f32; 3], b: [f32; 3]) -> f64 {
    let dot = f64::from(a[0] * b[0] + a[1] * b[1] + a[2] * b[2]);
    let na = f64::from(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    let nb = f64::from(b[0] * b[0] + b[1] * b[1] + b[2] * b[2]).sqrt();
    if na == 0.0 || nb == 0.0 {
        return 180.0;
    }
    (dot / (na * nb)).clamp(-1.0, 1.0).acos().to_degrees()
}

/// Median of a list (the mean of the two middle values for an even count); `None` when empty.
pub fn median(values: &[f64]) -> Option<f64> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| !x.is_nan()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp(w: usize, h: usize) -> Vec<[f32; 3]> {
        (0..w * h)
            .map(|i| {
                let v = 0.2 + 0.6 * ((i * 7919) % 101) as f32 / 101.0;
                [v, v * 0.9, v * 0.8]
            })
            .collect()
    }

    #[test]
    fn identical_images_are_perfect() {
        let (w, h) = (24, 20);
        let a = ramp(w, h);
        let mask = vec![1.0; w * h];
        let m = compare(&a, &a, &mask, w, h).unwrap();
        assert_eq!(m.psnr, 100.0);
        assert!((m.ssim - 1.0).abs() < 1e-9, "ssim {}", m.ssim);
        assert!(m.si_mse < 1e-12);
    }

    #[test]
    fn psnr_of_a_known_offset() {
        let (w, h) = (16, 16);
        let a = vec![[0.5f32; 3]; w * h];
        let b = vec![[0.6f32; 3]; w * h];
        let mask = vec![1.0; w * h];
        let m = compare(&a, &b, &mask, w, h).unwrap();
        // MSE = 0.01 -> 20 dB.
        assert!((m.psnr - 20.0).abs() < 1e-3, "psnr {}", m.psnr);
        // A constant offset of a constant image is a pure gain: scale-invariant error 0.
        assert!(m.si_mse < 1e-9, "si_mse {}", m.si_mse);
    }

    #[test]
    fn gain_is_forgiven_only_by_si_mse() {
        let (w, h) = (20, 20);
        let a = ramp(w, h);
        let b: Vec<[f32; 3]> = a
            .iter()
            .map(|p| [p[0] * 0.5, p[1] * 0.5, p[2] * 0.5])
            .collect();
        let mask = vec![1.0; w * h];
        let m = compare(&a, &b, &mask, w, h).unwrap();
        assert!(m.psnr < 20.0);
        assert!(m.si_mse < 1e-10);
        let g = global_gain(&a, &b, &mask);
        let mg = compare(&g, &b, &mask, w, h).unwrap();
        assert!(
            mg.psnr > 90.0,
            "gain baseline should undo a pure gain: {}",
            mg.psnr
        );
    }

    #[test]
    fn pixels_outside_the_mask_do_not_count() {
        let (w, h) = (10, 10);
        let a = ramp(w, h);
        let mut b = a.clone();
        let mut mask = vec![1.0; w * h];
        for i in 0..w * h / 2 {
            b[i] = [1.0, 0.0, 1.0];
            mask[i] = 0.0;
        }
        let m = compare(&a, &b, &mask, w, h).unwrap();
        assert_eq!(m.psnr, 100.0);
        assert!((m.ssim - 1.0).abs() < 1e-9);
        assert!(compare(&a, &b, &vec![0.0; w * h], w, h).is_none());
    }

    #[test]
    fn ssim_drops_for_noise() {
        let (w, h) = (32, 32);
        let a = ramp(w, h);
        let b: Vec<[f32; 3]> = a
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let n = if i % 2 == 0 { 0.1 } else { -0.1 };
                [p[0] + n, p[1] + n, p[2] + n]
            })
            .collect();
        let m = compare(&a, &b, &vec![1.0; w * h], w, h).unwrap();
        assert!(m.ssim < 0.9, "ssim {}", m.ssim);
    }

    #[test]
    fn angles_and_medians() {
        assert!((angle_deg([1.0, 0.0, 0.0], [0.0, 0.0, 2.0]) - 90.0).abs() < 1e-9);
        assert!(angle_deg([0.0, 1.0, 0.0], [0.0, 1.0, 0.0]) < 1e-9);
        assert_eq!(angle_deg([0.0; 3], [0.0, 1.0, 0.0]), 180.0);
        assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), Some(2.5));
        assert_eq!(median(&[]), None);
    }
}
