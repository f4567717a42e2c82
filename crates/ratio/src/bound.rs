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
//! The bound: a brightening ratio (`r > 1`) may not make a pixel brighter than the brightest
//! plausible albedo under the new map, nor than the pixel already is:
//!
//! `I′ = min(I · r, max(I, ρ_max · E′(n)))`, i.e. `r ← min(r, max(1, ρ_max E′(n) / I))`,
//!
//! per channel, where `ρ_max` is a high quantile of `ρ̂` over the skin the estimation trusted
//! ([`max_albedo`]; one number for the three channels). The caller says which pixels are bounded:
//! those whose albedo is never above the skin's (the library bounds skin, the nostrils and the
//! brows). The map folds in the skin's albedo, so for teeth and the whites of the eyes a large
//! `ρ̂` is their own albedo, not a wrong normal (bounded, the teeth on the lit side of a rotated
//! face stayed grey).
//! Darkening ratios and pixels the model explains are unchanged, and `E′ = E` still gives
//! `I′ = I` (so a highlight stays as it is when the light does not change).

use rayon::prelude::*;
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

/// Applies the bound to a ratio image in place (see the module doc): `ratio`, `pixels` (the
/// photo's linear values), `normals` and `skin` (the pixels it applies to) cover the same
/// window, `new` is `E′`, `max_albedo` is `ρ_max` ([`max_albedo`]; `f32::INFINITY` leaves the
/// ratio unbounded).
///
/// # Errors
/// [`RatioError::LengthMismatch`] for buffers of different lengths, [`RatioError::Invalid`]
/// for a NaN or non-positive `max_albedo`.
pub fn bound_ratio(
    ratio: &mut [[f32; 3]],
    pixels: &[[f32; 3]],
    normals: &[[f32; 3]],
    skin: &[bool],
    new: &ShRgb,
    max_albedo: f32,
) -> Result<(), RatioError> {
    for (what, len) in [
        ("pixels", pixels.len()),
        ("normals", normals.len()),
        ("skin", skin.len()),
    ] {
        if len != ratio.len() {
            return Err(RatioError::LengthMismatch {
                what,
                got: len,
                expected: ratio.len(),
            });
        }
    }
    if max_albedo.is_nan() || max_albedo <= 0.0 {
        return Err(RatioError::Invalid("max_albedo must be > 0"));
    }
    // The polynomial form of E′ (relight_sh::eval): 6 products and 9 multiply-adds per channel.
    let poly = relight_sh::eval::Polynomial::new(new);
    ratio
        .par_chunks_mut(4096)
        .zip(pixels.par_chunks(4096).zip(normals.par_chunks(4096)))
        .zip(skin.par_chunks(4096))
        .for_each(|((r, (p, n)), s)| {
            // Branch-free (selects), so the loop vectorizes: every pixel gets the same arithmetic.
            for (((r, p), &n), &s) in r.iter_mut().zip(p).zip(n).zip(s) {
                let e2 = poly.eval(n);
                for ch in 0..3 {
                    // I·r > max(I, ρ_max E′) ⇔ r > max(1, ρ_max E′ / I) for I > 0.
                    let lit = p[ch] * r[ch];
                    let cap = p[ch].max(max_albedo * e2[ch].max(0.0));
                    let bounded = (cap / p[ch].max(f32::MIN_POSITIVE)).max(1.0);
                    let apply = s & (lit > cap) & (p[ch] > 0.0);
                    r[ch] = if apply { bounded } else { r[ch] };
                }
            }
        });
    Ok(())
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
