//! How well a repair did against a known answer — the measures of issue 4's evidence for the
//! §5.1 repair: PSNR of the 8-bit-style sRGB-encoded values and the mean CIEDE2000 colour
//! difference (Sharma, Wu & Dalal 2005, by `palette`), over a chosen set of pixels (the
//! affected region, or the repaired pixels). Linear inputs, 1.0 = white, clamped to [0, 1] as
//! writing them to a file would.

use palette::color_difference::Ciede2000;
use palette::{FromColor, Lab, LinSrgb};

use crate::input::srgb_encode;

/// PSNR in dB (peak 1) of the sRGB-encoded values of `a` against `b` over the pixel indices
/// `sel`, all three channels. `None` when `sel` is empty or an index is outside either image.
/// Identical pixels give 120 dB (the mean squared error is floored at 10⁻¹²).
pub fn psnr_srgb(a: &[[f32; 3]], b: &[[f32; 3]], sel: &[usize]) -> Option<f64> {
    if sel.is_empty() {
        return None;
    }
    let enc = |v: f32| f64::from(srgb_encode(v));
    let mut se = 0.0f64;
    for &i in sel {
        let (p, q) = (a.get(i)?, b.get(i)?);
        for c in 0..3 {
            let d = enc(p[c]) - enc(q[c]);
            se += d * d;
        }
    }
    let mse = se / (3 * sel.len()) as f64;
    Some(10.0 * (1.0 / mse.max(1e-12)).log10())
}

/// The D65 CIELAB colour of a linear sRGB pixel, clamped to [0, 1].
fn lab(p: [f32; 3]) -> Lab<palette::white_point::D65, f32> {
    let c = |v: f32| if v.is_nan() { 0.0 } else { v.clamp(0.0, 1.0) };
    Lab::from_color(LinSrgb::new(c(p[0]), c(p[1]), c(p[2])))
}

/// CIEDE2000 difference of two linear sRGB pixels (clamped to [0, 1]; NaN counts as 0).
pub fn delta_e2000(a: [f32; 3], b: [f32; 3]) -> f32 {
    lab(a).difference(lab(b))
}

/// Mean CIEDE2000 difference of `a` against `b` over the pixel indices `sel`. `None` when `sel`
/// is empty or an index is outside either image.
pub fn mean_delta_e2000(a: &[[f32; 3]], b: &[[f32; 3]], sel: &[usize]) -> Option<f64> {
    if sel.is_empty() {
        return None;
    }
    let mut s = 0.0f64;
    for &i in sel {
        s += f64::from(delta_e2000(*a.get(i)?, *b.get(i)?));
    }
    Some(s / sel.len() as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn psnr_of_one_code_step() {
        // Every channel one 8-bit code apart: MSE = (1/255)², PSNR = 20 log10(255) = 48.13 dB.
        let a = vec![[crate::srgb_decode(100.0 / 255.0); 3]; 4];
        let b = vec![[crate::srgb_decode(101.0 / 255.0); 3]; 4];
        let p = psnr_srgb(&a, &b, &[0, 1, 2, 3]).unwrap();
        assert!((p - 48.1308).abs() < 1e-3, "{p}");
        assert_eq!(psnr_srgb(&a, &b, &[]), None);
        assert_eq!(psnr_srgb(&a, &b, &[4]), None);
    }

    #[test]
    fn delta_e_of_grey_and_colour() {
        assert_eq!(delta_e2000([0.2; 3], [0.2; 3]), 0.0);
        // Black against white is ΔE00 = 100 (L* 0 → 100, no chroma).
        let d = delta_e2000([0.0; 3], [1.0; 3]);
        assert!((d - 100.0).abs() < 0.01, "{d}");
        // A hue shift counts more than nothing and is symmetric.
        let (x, y) = ([0.4, 0.2, 0.1], [0.4, 0.2, 0.3]);
        assert!(delta_e2000(x, y) > 5.0);
        assert!((delta_e2000(x, y) - delta_e2000(y, x)).abs() < 1e-4);
        assert_eq!(mean_delta_e2000(&[x], &[y], &[]), None);
    }
}
