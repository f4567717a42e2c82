//! Specular highlights under the new light: the ratio image (eq. 13) for a pixel that is not
//! purely diffuse.
//!
//! The paper's ratio assumes Lambertian skin, `I = ρ E(n)`. Real skin is oily: on the forehead,
//! the nose and the cheekbones the photo shows highlights, a reflection of the light itself,
//! added on top of the diffuse colour. Scaled by the diffuse ratio `E′(n)/E(n)` a highlight
//! turns into a grey (or, under a coloured light, blue) patch as soon as the new light dims
//! that side: the white of the reflection is kept and only darkened. Here each skin pixel is
//! split by the dichromatic model, `I = d · ĉ(n) + s · w`, with `ĉ(n)` the colour the fitted map
//! predicts there (the skin's albedo times the light's colour, `E(n)/|E(n)|`) and `w = (1, 1, 1)`
//! the photo's white, the colour of a reflected light in a white-balanced photo. Only pixels whose
//! mirror direction is in front of the face are split (`n_z ≥ 1/√2`), and only the part
//! of `s` above what ordinary skin shows (its median plus [`SPREAD`] robust deviations over the
//! skin) counts as a highlight. The diffuse part takes the diffuse ratio; the highlight is
//! re-rendered with the light of its mirror direction `r = 2 (n · v) n − v` (`v` toward the
//! camera, +z): the ratio `L′(r)/L(r)` of the two maps' lightings `L_lm = E_lm / Â_l` (eq. 15
//! inverted), which are sharper than the maps themselves, so a highlight dims where the new
//! light no longer comes from the direction it mirrors, and takes the new light's colour.
//!
//! The result is folded into the ratio image, `r_eff = (D · r_d + S · r_s) / I` per channel,
//! so the bound, the §5.1 repair and the blending downstream are unchanged.

use relight_sh::lambert::lighting_from_irradiance;
use relight_sh::ShRgb;

use crate::ratio::{guard_floor, RatioError};

/// Robust deviations above the skin's median whiteness from which a pixel counts as a highlight.
pub const SPREAD: f32 = 3.0;
/// Upper limit of the highlight's ratio `L′(r)/L(r)`: the order-2 lightings ring, and a highlight
/// should not grow without bound where the old lighting's ring went near zero.
pub const MAX_SPECULAR_RATIO: f32 = 4.0;
/// Smallest `n_z` whose mirror direction `r_z = 2 n_z² − 1` is not behind the face.
const MIN_NZ: f32 = std::f32::consts::FRAC_1_SQRT_2;
/// Median absolute deviation of a normal variable is 0.6745 σ.
const MAD_TO_SIGMA: f32 = 1.0 / 0.6745;

/// What [`relight_highlights`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct HighlightReport {
    /// Pixels with a highlight re-rendered.
    pub pixels: usize,
    /// The whiteness from which a pixel counted as a highlight (linear).
    pub threshold: f32,
}

/// The whiteness `s` of one pixel under the dichromatic model `I = d ĉ + s (1, 1, 1)` (least
/// squares, `d ≥ 0`); `None` when the predicted colour `c` is not usable.
fn whiteness(i: [f32; 3], c: [f32; 3]) -> Option<f32> {
    let cc = c[0] * c[0] + c[1] * c[1] + c[2] * c[2];
    let cu = c[0] + c[1] + c[2];
    let uu = 3.0;
    let ci = c[0] * i[0] + c[1] * i[1] + c[2] * i[2];
    let ui = i[0] + i[1] + i[2];
    let det = cc * uu - cu * cu;
    if !(cc > 1e-12 && det > 1e-6 * cc * uu) {
        // No light there, or a grey prediction: white and diffuse cannot be told apart.
        return None;
    }
    let d = (uu * ci - cu * ui) / det;
    let s = if d >= 0.0 {
        (cc * ui - cu * ci) / det
    } else {
        ui / uu
    };
    s.is_finite().then_some(s)
}

/// The highlight of every skin pixel (`skin[i]`) of a window: its whiteness under the
/// dichromatic model above what ordinary skin shows (the skin's median plus [`SPREAD`] robust
/// deviations), the part [`relight_highlights`] re-renders; 0 where there is none (not skin, the
/// mirror direction behind the face, too few skin pixels to tell). Also the threshold. Depends on
/// the photo and its map `old` only, not on the new light (the studio computes it once).
///
/// # Errors
/// [`RatioError::LengthMismatch`] when the buffers differ in length.
pub fn highlight_amounts(
    original: &[[f32; 3]],
    normals: &[[f32; 3]],
    skin: &[bool],
    old: &ShRgb,
) -> Result<(Vec<f32>, f32), RatioError> {
    let n = original.len();
    for (what, got) in [("normals", normals.len()), ("skin", skin.len())] {
        if got != n {
            return Err(RatioError::LengthMismatch {
                what,
                got,
                expected: n,
            });
        }
    }
    // Whiteness of every skin pixel, and its robust spread.
    let s: Vec<Option<f32>> = (0..n)
        .map(|i| {
            // Only where the mirror direction lies in front (r_z ≥ 0): the lightings are fitted
            // from the face's normals and say nothing about the light behind it; at the
            // silhouette a skin pixel also mixes with the background.
            if !skin[i] || normals[i][2] < MIN_NZ || !original[i].iter().all(|v| v.is_finite()) {
                return None;
            }
            whiteness(original[i], old.eval(normals[i]))
        })
        .collect();
    let mut all: Vec<f32> = s.iter().flatten().copied().collect();
    if all.len() < 16 {
        return Ok((vec![0.0; n], 0.0));
    }
    let med = median(&mut all);
    for v in all.iter_mut() {
        *v = (*v - med).abs();
    }
    let sigma = median(&mut all) * MAD_TO_SIGMA;
    let threshold = med + SPREAD * sigma;
    let amounts = s
        .iter()
        .map(|si| si.map_or(0.0, |si| (si - threshold).max(0.0)))
        .collect();
    Ok((amounts, threshold))
}

/// The ratio of a highlight under the new light: `L′(r)/L(r)` at the mirror direction `r` of the
/// view about the normal `nv`, with `L = E/Â` (eq. 15 inverted) of each map, both guarded by
/// `floor` ([`crate::ratio::guard_floor`] of the old lighting) alike, at most
/// [`MAX_SPECULAR_RATIO`].
pub fn specular_ratio(lo: &ShRgb, ln: &ShRgb, floor: [f32; 3], nv: [f32; 3]) -> [f32; 3] {
    // Mirror of the view direction (0, 0, 1) about n.
    let r = [
        2.0 * nv[2] * nv[0],
        2.0 * nv[2] * nv[1],
        2.0 * nv[2] * nv[2] - 1.0,
    ];
    let (lr, lnr) = (lo.eval(r), ln.eval(r));
    // Both guarded alike: the same lighting gives 1 exactly.
    std::array::from_fn(|ch| {
        (lnr[ch].max(floor[ch]) / lr[ch].max(floor[ch])).min(MAX_SPECULAR_RATIO)
    })
}

/// Re-renders the highlights of the skin pixels (`skin[i]`) of a window for the new map: the
/// ratio image `ratio` (the diffuse `E′(n)/E(n)`, possibly bounded) becomes the ratio of
/// diffuse-plus-highlight. `original` are the window's linear pixels, `normals` its unit
/// normals, `old` and `new` the maps of the ratio, `guard` the ratio's guard
/// ([`crate::RatioOptions::guard`]). The highlight of a pixel is [`highlight_amounts`]'; per
/// channel `sp = min(highlight, I)` takes [`specular_ratio`], the rest the diffuse ratio.
///
/// # Errors
/// [`RatioError::LengthMismatch`] when the buffers differ in length.
pub fn relight_highlights(
    ratio: &mut [[f32; 3]],
    original: &[[f32; 3]],
    normals: &[[f32; 3]],
    skin: &[bool],
    old: &ShRgb,
    new: &ShRgb,
    guard: f32,
) -> Result<HighlightReport, RatioError> {
    if original.len() != ratio.len() {
        return Err(RatioError::LengthMismatch {
            what: "original",
            got: original.len(),
            expected: ratio.len(),
        });
    }
    let (amounts, threshold) = highlight_amounts(original, normals, skin, old)?;
    let (lo, ln) = (lighting_from_irradiance(old), lighting_from_irradiance(new));
    let floor = guard_floor(&lo, guard);
    let mut pixels = 0;
    for (i, &spec) in amounts.iter().enumerate() {
        if spec <= 0.0 {
            continue;
        }
        let rs = specular_ratio(&lo, &ln, floor, normals[i]);
        let p = original[i];
        let mut changed = false;
        for ch in 0..3 {
            if p[ch] <= 0.0 {
                continue;
            }
            let sp = spec.min(p[ch]);
            let eff = ((p[ch] - sp) * ratio[i][ch] + sp * rs[ch]) / p[ch];
            if eff.is_finite() {
                ratio[i][ch] = eff;
                changed = true;
            }
        }
        pixels += usize::from(changed);
    }
    Ok(HighlightReport { pixels, threshold })
}

fn median(v: &mut [f32]) -> f32 {
    let mid = v.len() / 2;
    let (_, m, _) = v.select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
    *m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn whiteness_splits_a_white_reflection_from_the_diffuse_colour() {
        let c = [0.6, 0.4, 0.3];
        let s = whiteness([0.6 * 0.5 + 0.2, 0.4 * 0.5 + 0.2, 0.3 * 0.5 + 0.2], c).unwrap();
        assert!((s - 0.2).abs() < 1e-5, "{s}");
        let s = whiteness([0.3, 0.2, 0.15], c).unwrap();
        assert!(s.abs() < 1e-5, "{s}");
        assert!(whiteness([0.5; 3], [0.3; 3]).is_none());
    }

    #[test]
    fn the_same_lighting_changes_nothing() {
        // A map that rings below the guard at some mirror directions: skin pixels, a few with
        // a white highlight; the ratio of a map to itself stays 1.
        let mut sh = ShRgb::ZERO;
        sh.0[0] = [0.6, 0.4, 0.3];
        sh.0[2] = [0.5, 0.33, 0.25];
        sh.0[6] = [0.4, 0.27, 0.2];
        let n = 64;
        let normals: Vec<[f32; 3]> = (0..n)
            .map(|i| {
                let a = i as f32 / n as f32 * 1.2 - 0.6;
                [a.sin(), 0.0, a.cos()]
            })
            .collect();
        let original: Vec<[f32; 3]> = normals
            .iter()
            .enumerate()
            .map(|(i, &nv)| {
                let e = sh.eval(nv);
                let s = if i % 8 == 0 { 0.3 } else { 0.0 };
                [e[0] + s, e[1] + s, e[2] + s]
            })
            .collect();
        let mut ratio = vec![[1.0f32; 3]; n];
        let rep = relight_highlights(
            &mut ratio,
            &original,
            &normals,
            &vec![true; n],
            &sh,
            &sh,
            0.02,
        )
        .unwrap();
        assert!(rep.pixels > 0, "{rep:?}");
        for r in &ratio {
            for v in r {
                assert!((v - 1.0).abs() < 1e-5, "{r:?}");
            }
        }
    }
}
