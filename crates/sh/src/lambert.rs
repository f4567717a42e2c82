//! The Lambert kernel in spherical harmonics (Wen, Liu & Huang eq. 14–16; Ramamoorthi & Hanrahan
//! 2001 eq. 8–12): the constants Â_l, the three kinds of coefficients relight meets, and
//! Ramamoorthi & Hanrahan's quadratic-form evaluator as a second, independent way to evaluate
//! a radiance environment map.
//!
//! Three sets of coefficients describe one lighting:
//!
//! | name | symbol | what it is |
//! | --- | --- | --- |
//! | lighting | `L_lm` | the distant light itself, radiance per direction (what an HDR map holds) |
//! | irradiance | `E_lm = Â_l L_lm` | eq. 15: the light a surface with normal n receives |
//! | radiance | `ρ E_lm` | eq. 16: what a diffuse surface of albedo ρ sends to the camera |
//!
//! relight's [`ShRgb`] values are **radiance** coefficients (see the crate docs); with albedo 1 they
//! equal the irradiance coefficients.

use crate::basis::{ShRgb, C00, C1, C20, C22, SH_COUNT};
use std::f32::consts::PI;

/// Â_l for l = 0, 1, 2: the Lambert (clamped cosine) kernel's coefficients, π, 2π/3, π/4.
pub const A_HAT: [f32; 3] = [PI, 2.0 * PI / 3.0, PI / 4.0];

/// The band l of coefficient index `i` in the project order (0 → 0, 1..=3 → 1, 4..=8 → 2).
#[inline]
pub const fn band(i: usize) -> usize {
    match i {
        0 => 0,
        1..=3 => 1,
        _ => 2,
    }
}

/// Â_l of coefficient index `i`.
#[inline]
pub fn a_hat(i: usize) -> f32 {
    A_HAT[band(i)]
}

/// `E_lm = Â_l L_lm` (eq. 15): the irradiance coefficients of a lighting.
pub fn irradiance_from_lighting(lighting: &ShRgb) -> ShRgb {
    per_band(lighting, a_hat)
}

/// `L_lm = E_lm / Â_l`: the lighting whose irradiance is `irradiance`.
pub fn lighting_from_irradiance(irradiance: &ShRgb) -> ShRgb {
    per_band(irradiance, |i| 1.0 / a_hat(i))
}

/// `ρ E_lm` (eq. 16): the radiance coefficients a surface of (linear RGB) albedo `albedo` shows.
pub fn radiance_from_irradiance(irradiance: &ShRgb, albedo: [f32; 3]) -> ShRgb {
    irradiance.scale_rgb(albedo)
}

/// `E_lm = radiance / ρ`; `None` when a channel of `albedo` is not a positive finite number
/// (the irradiance is then unknown, not infinite).
pub fn irradiance_from_radiance(radiance: &ShRgb, albedo: [f32; 3]) -> Option<ShRgb> {
    if albedo.iter().any(|a| !(a.is_finite() && *a > 0.0)) {
        return None;
    }
    Some(radiance.scale_rgb([1.0 / albedo[0], 1.0 / albedo[1], 1.0 / albedo[2]]))
}

/// `ρ Â_l L_lm`: the radiance map of a lighting seen on a surface of albedo `albedo`.
/// With albedo `[1.0; 3]` this is how an HDR environment becomes a relight [`ShRgb`].
pub fn radiance_from_lighting(lighting: &ShRgb, albedo: [f32; 3]) -> ShRgb {
    radiance_from_irradiance(&irradiance_from_lighting(lighting), albedo)
}

/// `L_lm = radiance / (ρ Â_l)`; `None` for a non-positive or non-finite albedo.
pub fn lighting_from_radiance(radiance: &ShRgb, albedo: [f32; 3]) -> Option<ShRgb> {
    irradiance_from_radiance(radiance, albedo).map(|e| lighting_from_irradiance(&e))
}

fn per_band(sh: &ShRgb, k: impl Fn(usize) -> f32) -> ShRgb {
    let mut out = *sh;
    for (i, c) in out.0.iter_mut().enumerate() {
        let f = k(i);
        for v in c.iter_mut() {
            *v *= f;
        }
    }
    out
}

/// Ramamoorthi & Hanrahan's constants c1…c5 (their eq. 12), derived here from the basis constants
/// and Â_l so that the two evaluators agree to rounding, not to the 6 printed digits:
/// c1 = Â₂·C22, c2 = Â₁·C1 / 2, c3 = 3·Â₂·C20, c4 = Â₀·C00, c5 = Â₂·C20.
/// (The halves come from each off-diagonal entry appearing twice in nᵀMn.)
pub const RH_C: [f32; 5] = [
    PI / 4.0 * C22,
    2.0 * PI / 3.0 * C1 / 2.0,
    3.0 * PI / 4.0 * C20,
    PI * C00,
    PI / 4.0 * C20,
];

/// The irradiance `E(n) = nᵀ M n` with `n = (x, y, z, 1)`, one symmetric 4×4 matrix per channel
/// (Ramamoorthi & Hanrahan 2001, eq. 12). The same function as [`ShRgb::eval`] of the irradiance
/// coefficients, computed a different way; relight keeps it as a cross-check and because a
/// shader wants it (10 multiply-adds per channel).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QuadraticForm(pub [[[f32; 4]; 4]; 3]);

impl QuadraticForm {
    /// The matrices of the irradiance of lighting coefficients `L_lm` (R&H's own input).
    pub fn from_lighting(lighting: &ShRgb) -> QuadraticForm {
        let [c1, c2, c3, c4, c5] = RH_C;
        let mut m = [[[0.0f32; 4]; 4]; 3];
        for (ch, mc) in m.iter_mut().enumerate() {
            let l = |i: usize| lighting.0[i][ch];
            let (l00, l1m1, l10, l11) = (l(0), l(1), l(2), l(3));
            let (l2m2, l2m1, l20, l21, l22) = (l(4), l(5), l(6), l(7), l(8));
            *mc = [
                [c1 * l22, c1 * l2m2, c1 * l21, c2 * l11],
                [c1 * l2m2, -c1 * l22, c1 * l2m1, c2 * l1m1],
                [c1 * l21, c1 * l2m1, c3 * l20, c2 * l10],
                [c2 * l11, c2 * l1m1, c2 * l10, c4 * l00 - c5 * l20],
            ];
        }
        QuadraticForm(m)
    }

    /// The matrices of a relight radiance map (albedo folded in): `L = radiance / Â_l`, then
    /// [`QuadraticForm::from_lighting`]; `eval` then returns the radiance.
    pub fn from_radiance(radiance: &ShRgb) -> QuadraticForm {
        QuadraticForm::from_lighting(&lighting_from_irradiance(radiance))
    }

    /// `nᵀ M n` per channel at unit direction `n`.
    pub fn eval(&self, n: [f32; 3]) -> [f32; 3] {
        let h = [n[0], n[1], n[2], 1.0];
        let mut out = [0.0f32; 3];
        for (o, m) in out.iter_mut().zip(self.0.iter()) {
            let mut s = 0.0;
            for r in 0..4 {
                for c in 0..4 {
                    s += h[r] * m[r][c] * h[c];
                }
            }
            *o = s;
        }
        out
    }
}

/// Compile-time check that the table above has one entry per coefficient band.
const _: () = assert!(SH_COUNT == 9);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constants_match_ramamoorthi_hanrahan_printed_values() {
        // The values printed in R&H 2001 (also in ../shared/data/sh/ramamoorthi_hanrahan_2001.json).
        let printed = [0.429043, 0.511664, 0.743125, 0.886227, 0.247708];
        for (ours, theirs) in RH_C.iter().zip(printed) {
            assert!((ours - theirs).abs() < 2e-6, "{ours} vs {theirs}");
        }
    }

    #[test]
    fn conversions_invert() {
        let mut l = ShRgb::ZERO;
        for (i, c) in l.0.iter_mut().enumerate() {
            *c = [i as f32 * 0.1 - 0.3, 0.2, -0.05 * i as f32];
        }
        let r = radiance_from_lighting(&l, [0.5, 0.7, 0.9]);
        let back = lighting_from_radiance(&r, [0.5, 0.7, 0.9]).unwrap();
        for (a, b) in l.0.iter().zip(back.0.iter()) {
            for ch in 0..3 {
                assert!((a[ch] - b[ch]).abs() < 1e-6);
            }
        }
        assert_eq!(r.0[0][0], l.0[0][0] * PI * 0.5);
        assert!(lighting_from_radiance(&r, [0.5, 0.0, 0.9]).is_none());
        assert!(irradiance_from_radiance(&r, [f32::NAN, 1.0, 1.0]).is_none());
    }

    #[test]
    fn uniform_light_gives_pi_irradiance() {
        // A uniform environment of radiance 1: L00 = √(4π), E = π everywhere (∫ cos over a hemisphere).
        let mut l = ShRgb::ZERO;
        l.0[0] = [(4.0 * PI).sqrt(); 3];
        let e = irradiance_from_lighting(&l).eval([0.3, -0.5, 0.8124]);
        assert!((e[0] - PI).abs() < 1e-5, "{e:?}");
    }
}
