//! Lights a person can think in, and back: directional, disc and ambient lights turned into
//! radiance-map coefficients (Wen, Liu & Huang eq. 16 with albedo 1: `c_lm = Â_l L_lm`), and a
//! coefficient set summarized as a dominant direction, a colour, an ambient level and a
//! concentration (for display and for the editor, §5: "interactively modify lighting by changing
//! the coefficients"); plus the editor's warmth (colour temperature) control.
//!
//! # Units
//! `intensity` is chosen so that a white surface (albedo 1) turned toward the light shows
//! `intensity × colour` — in relight's units, where 1.0 is the photo's white:
//!
//! * **directional** light from unit direction `d` (the direction the light comes *from*, camera
//!   frame): radiance `I·δ(ω − d)`, so `L_lm = I·Y_lm(d)`. The l ≤ 2 truncation shows
//!   `1.0625·I` at the facing normal instead of `I` (Σ_l Â_l (2l+1)/4π = 17/16): that is the
//!   band-limit, not an error, and it is the same for every light.
//! * **disc** of angular radius α: uniform radiance over the cap with the same total power as the
//!   directional light (`I/Ω`, `Ω = 2π(1 − cos α)`), whose exact zonal coefficients are
//!   `2π∫_{cos α}^1 Y_l0(t) dt / Ω`, turned toward `d` with `c_lm = z_l √(4π/(2l+1)) Y_lm(d)`.
//!   As α → 0 it becomes the directional light; larger discs give softer shadows.
//! * **ambient**: the same radiance from every direction, scaled so every normal sees `I`
//!   (`c_00 = I / Y_00`).

use crate::basis::{basis, ShRgb, C00, C1, C20, SH_COUNT};
use crate::lambert::a_hat;
use std::f64::consts::PI;

/// Rec. 709 / sRGB luminance weights of linear RGB.
pub const LUMA: [f32; 3] = [0.2126, 0.7152, 0.0722];

/// Why a light could not be turned into coefficients.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LightError {
    /// A direction is zero or not finite.
    #[error("direction must be a finite non-zero vector, got {0:?}")]
    BadDirection([f32; 3]),
    /// A disc radius outside (0°, 180°].
    #[error("disc radius must be in (0, 180] degrees, got {0}")]
    BadRadius(f32),
    /// A colour channel or intensity that is negative or not finite.
    #[error("{what} must be finite and ≥ 0, got {value}")]
    BadValue {
        /// "color" or "intensity".
        what: &'static str,
        /// The value.
        value: f32,
    },
}

/// A light in terms a person thinks in. Directions point *toward* the light, camera frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Light {
    /// A distant point light (the sun, a small far lamp).
    Directional {
        /// Where the light comes from.
        direction: [f32; 3],
        /// Linear RGB colour (1, 1, 1 is white).
        color: [f32; 3],
        /// What a white surface facing the light shows.
        intensity: f32,
    },
    /// A round area light (a softbox, a window, the overcast sun) of angular radius `radius_deg`.
    Disc {
        /// Where the centre of the disc is.
        direction: [f32; 3],
        /// Angular radius in degrees, in (0, 180].
        radius_deg: f32,
        /// Linear RGB colour.
        color: [f32; 3],
        /// Same power as a directional light of this intensity.
        intensity: f32,
    },
    /// Light from everywhere at once.
    Ambient {
        /// Linear RGB colour.
        color: [f32; 3],
        /// What every white surface shows.
        intensity: f32,
    },
}

impl Light {
    /// The radiance-map coefficients of this light.
    pub fn to_sh(&self) -> Result<ShRgb, LightError> {
        match *self {
            Light::Directional {
                direction,
                color,
                intensity,
            } => {
                let d = unit(direction)?;
                let k = rgb(color, intensity)?;
                Ok(zonal_toward([C00 as f64, C1 as f64, sqrt5_y20_pole()], d).scale_rgb(k))
            }
            Light::Disc {
                direction,
                radius_deg,
                color,
                intensity,
            } => {
                let d = unit(direction)?;
                let k = rgb(color, intensity)?;
                if !(radius_deg.is_finite() && radius_deg > 0.0 && radius_deg <= 180.0) {
                    return Err(LightError::BadRadius(radius_deg));
                }
                Ok(zonal_toward(cap_zonal(radius_deg as f64), d).scale_rgb(k))
            }
            Light::Ambient { color, intensity } => {
                let k = rgb(color, intensity)?;
                let mut sh = ShRgb::ZERO;
                sh.0[0] = [k[0] / C00, k[1] / C00, k[2] / C00];
                Ok(sh)
            }
        }
    }
}

/// The sum of the lights' coefficients (light adds linearly).
pub fn sum_lights(lights: &[Light]) -> Result<ShRgb, LightError> {
    lights
        .iter()
        .try_fold(ShRgb::ZERO, |acc, l| Ok(acc.add(&l.to_sh()?)))
}

fn unit(d: [f32; 3]) -> Result<[f64; 3], LightError> {
    let v = [d[0] as f64, d[1] as f64, d[2] as f64];
    let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    if !(len.is_finite() && len > 1e-9) {
        return Err(LightError::BadDirection(d));
    }
    Ok([v[0] / len, v[1] / len, v[2] / len])
}

fn rgb(color: [f32; 3], intensity: f32) -> Result<[f32; 3], LightError> {
    for c in color {
        if !(c.is_finite() && c >= 0.0) {
            return Err(LightError::BadValue {
                what: "color",
                value: c,
            });
        }
    }
    if !(intensity.is_finite() && intensity >= 0.0) {
        return Err(LightError::BadValue {
            what: "intensity",
            value: intensity,
        });
    }
    Ok([
        color[0] * intensity,
        color[1] * intensity,
        color[2] * intensity,
    ])
}

/// Y_20 at the pole, 2·C20: a unit delta at +z has zonal coefficients (Y00, Y10(z), Y20(z)).
fn sqrt5_y20_pole() -> f64 {
    2.0 * C20 as f64
}

/// Zonal coefficients `z_l` (of `L`, light about +z) of a cap of angular radius `deg` whose total
/// power is that of a unit directional light.
fn cap_zonal(deg: f64) -> [f64; 3] {
    let a = deg.to_radians();
    let (s, c) = a.sin_cos();
    let omega = 2.0 * PI * (1.0 - c);
    let (c00, c1, c20) = (C00 as f64, C1 as f64, C20 as f64);
    // 2π ∫_{cos α}^1 Y_l0(t) dt for Y00 = c00, Y10 = c1·t, Y20 = c20·(3t² − 1).
    let z0 = 2.0 * PI * c00 * (1.0 - c);
    let z1 = PI * c1 * s * s;
    let z2 = 2.0 * PI * c20 * c * s * s;
    [z0 / omega, z1 / omega, z2 / omega]
}

/// Radiance coefficients (Â_l folded in) of a zonal lighting `z_l` turned toward unit `d`:
/// `L_lm = z_l · √(4π/(2l+1)) · Y_lm(d)` — the addition theorem.
fn zonal_toward(z: [f64; 3], d: [f64; 3]) -> ShRgb {
    let b = basis([d[0] as f32, d[1] as f32, d[2] as f32]);
    let mut sh = ShRgb::ZERO;
    for (i, c) in sh.0.iter_mut().enumerate() {
        let l = crate::lambert::band(i);
        let k = z[l] * (4.0 * PI / (2 * l + 1) as f64).sqrt() * b[i] as f64 * a_hat(i) as f64;
        *c = [k as f32; 3];
    }
    sh
}

/// What a coefficient set looks like to a person (all derived from the coefficients alone).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LightSummary {
    /// Unit vector toward where most light comes from (the luminance of the l = 1 band); `None`
    /// when that band is zero (uniform or perfectly symmetric light).
    pub direction: Option<[f32; 3]>,
    /// The average colour, normalized so its largest channel is 1 (`[0, 0, 0]` for no light).
    pub color: [f32; 3],
    /// The average radiance over all normals, per channel (`c_00 · Y_00`).
    pub mean: [f32; 3],
    /// The ambient level: the darkest radiance any normal sees, per channel, at least 0
    /// (dense sampling of the sphere).
    pub ambient: [f32; 3],
    /// How concentrated the light is: 0 for light from everywhere alike, 1 for a single
    /// directional light (`|l=1| / l=0`, relative to a directional light's ratio). Physical
    /// light stays within [0, 1]; more means the set has negative light somewhere.
    pub concentration: f32,
}

/// `|c_1| / c_0` of a single directional light: `(Â₁ C1) / (Â₀ C00) = 2/√3`.
pub const DIRECTIONAL_RATIO: f32 = 1.154_700_5;

/// Summarizes `sh` (see [`LightSummary`]).
pub fn summarize(sh: &ShRgb) -> LightSummary {
    let lum = |i: usize| (0..3).map(|ch| LUMA[ch] * sh.0[i][ch]).sum::<f32>();
    let v = [lum(3), lum(1), lum(2)];
    let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    let direction = if len > 1e-12 && len.is_finite() {
        Some([v[0] / len, v[1] / len, v[2] / len])
    } else {
        None
    };
    let mean = [sh.0[0][0] * C00, sh.0[0][1] * C00, sh.0[0][2] * C00];
    let mx = mean.iter().cloned().fold(0.0f32, f32::max);
    let color = if mx > 0.0 {
        [mean[0] / mx, mean[1] / mx, mean[2] / mx]
    } else {
        [0.0; 3]
    };
    let dc = lum(0);
    let concentration = if dc > 0.0 {
        len / dc / DIRECTIONAL_RATIO
    } else {
        0.0
    };
    let check = crate::plausible::check_nonnegative(sh);
    let ambient = [
        check.min[0].max(0.0),
        check.min[1].max(0.0),
        check.min[2].max(0.0),
    ];
    LightSummary {
        direction,
        color,
        mean,
        ambient,
        concentration,
    }
}

/// Linear-sRGB colour of a Planckian (black-body) light at `kelvin`, luminance 1, from Kang et al.
/// (2002)'s fit of the CIE 1931 Planckian locus (valid 1667–25000 K; clamped to 2000–20000 K,
/// where every channel stays positive in sRGB).
pub fn blackbody_rgb(kelvin: f32) -> [f32; 3] {
    let t = (kelvin as f64).clamp(2000.0, 20000.0);
    let x = if t <= 4000.0 {
        -0.266_123_9e9 / t.powi(3) - 0.234_358_9e6 / t.powi(2) + 0.877_695_6e3 / t + 0.179_910
    } else {
        -3.025_846_9e9 / t.powi(3) + 2.107_037_9e6 / t.powi(2) + 0.222_634_7e3 / t + 0.240_390
    };
    let y = if t <= 2222.0 {
        -1.106_381_4 * x.powi(3) - 1.348_110_20 * x * x + 2.185_558_32 * x - 0.202_196_83
    } else if t <= 4000.0 {
        -0.954_947_6 * x.powi(3) - 1.374_185_93 * x * x + 2.091_370_15 * x - 0.167_488_67
    } else {
        3.081_758_0 * x.powi(3) - 5.873_386_70 * x * x + 3.751_129_97 * x - 0.370_014_83
    };
    let (cx, cy, cz) = (x / y, 1.0, (1.0 - x - y) / y);
    let r = 3.240_454_2 * cx - 1.537_138_5 * cy - 0.498_531_4 * cz;
    let g = -0.969_266_0 * cx + 1.876_010_8 * cy + 0.041_556_0 * cz;
    let b = 0.055_643_4 * cx - 0.204_025_9 * cy + 1.057_225_2 * cz;
    let l = LUMA[0] as f64 * r + LUMA[1] as f64 * g + LUMA[2] as f64 * b;
    [(r / l) as f32, (g / l) as f32, (b / l) as f32]
}

/// The reference white of [`warmth`]: the Planckian light closest to D65.
pub const NEUTRAL_KELVIN: f32 = 6504.0;

/// The editor's "warmth": shifts the light's colour temperature by `mired` (micro reciprocal
/// degrees, the unit in which equal steps look equally large; + is warmer/redder, − cooler/bluer;
/// photographers' "1/4 CTO" is about +40). Each channel is multiplied by
/// `blackbody(T')/blackbody(6504 K)`, `1/T' = 1/6504 + mired·10⁻⁶`, which keeps the luminance of a
/// neutral light. Returns `sh` unchanged for a non-finite shift.
pub fn warmth(sh: &ShRgb, mired: f32) -> ShRgb {
    sh.scale_rgb(warmth_factors(mired))
}

/// The per-channel factors [`warmth`] applies.
pub fn warmth_factors(mired: f32) -> [f32; 3] {
    if !mired.is_finite() {
        return [1.0; 3];
    }
    let m0 = 1.0e6 / NEUTRAL_KELVIN as f64;
    let m1 = (m0 + mired as f64).max(1.0e6 / 20000.0);
    let a = blackbody_rgb(NEUTRAL_KELVIN);
    let b = blackbody_rgb((1.0e6 / m1) as f32);
    let f = [b[0] / a[0], b[1] / a[1], b[2] / a[2]];
    // The reference itself is not exactly (1, 1, 1): renormalize so a neutral light keeps its
    // luminance.
    let l: f32 = (0..3).map(|i| LUMA[i] * f[i]).sum();
    [f[0] / l, f[1] / l, f[2] / l]
}

/// Compile-time check: the zonal table above assumes 9 coefficients.
const _: () = assert!(SH_COUNT == 9);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn directional_light_shows_its_intensity_facing_it() {
        let sh = Light::Directional {
            direction: [0.0, 0.0, 2.0],
            color: [1.0, 0.5, 0.25],
            intensity: 2.0,
        }
        .to_sh()
        .unwrap();
        let e = sh.eval([0.0, 0.0, 1.0]);
        // 17/16 is the band limit of the clamped cosine (see the module docs).
        assert!((e[0] - 2.0 * 17.0 / 16.0).abs() < 1e-5, "{e:?}");
        assert!((e[1] - 1.0 * 17.0 / 16.0).abs() < 1e-5);
        let s = summarize(&sh);
        let d = s.direction.unwrap();
        assert!((d[2] - 1.0).abs() < 1e-6);
        assert!((s.concentration - 1.0).abs() < 1e-5, "{}", s.concentration);
        assert_eq!(s.color, [1.0, 0.5, 0.25]);
    }

    #[test]
    fn small_disc_tends_to_directional_and_large_disc_is_softer() {
        let d = [0.3, 0.4, 0.866];
        let dir = Light::Directional {
            direction: d,
            color: [1.0; 3],
            intensity: 1.0,
        }
        .to_sh()
        .unwrap();
        let small = Light::Disc {
            direction: d,
            radius_deg: 0.5,
            color: [1.0; 3],
            intensity: 1.0,
        }
        .to_sh()
        .unwrap();
        for (a, b) in dir.0.iter().zip(small.0.iter()) {
            assert!((a[0] - b[0]).abs() < 1e-4, "{a:?} {b:?}");
        }
        let big = Light::Disc {
            direction: d,
            radius_deg: 60.0,
            color: [1.0; 3],
            intensity: 1.0,
        }
        .to_sh()
        .unwrap();
        assert!(summarize(&big).concentration < summarize(&small).concentration);
        // Power (the DC term) is the same whatever the radius.
        assert!((big.0[0][0] - dir.0[0][0]).abs() < 1e-5);
    }

    #[test]
    fn hemisphere_disc_matches_numerical_integration() {
        // A 90° cap about +z: check the zonal coefficients against a midpoint-rule integral.
        let z = cap_zonal(90.0);
        let n = 100_000;
        let (mut i0, mut i1, mut i2) = (0.0, 0.0, 0.0);
        for k in 0..n {
            let t = (k as f64 + 0.5) / n as f64; // cos θ from 0 to 1
            i0 += C00 as f64;
            i1 += C1 as f64 * t;
            i2 += C20 as f64 * (3.0 * t * t - 1.0);
        }
        let (omega, dt) = (2.0 * PI, 1.0 / n as f64);
        let num = [
            2.0 * PI * i0 * dt / omega,
            2.0 * PI * i1 * dt / omega,
            2.0 * PI * i2 * dt / omega,
        ];
        for l in 0..3 {
            assert!(
                (z[l] - num[l]).abs() < 1e-6,
                "l={l}: {} vs {}",
                z[l],
                num[l]
            );
        }
    }

    #[test]
    fn ambient_is_flat_and_summarizes_as_ambient() {
        let sh = Light::Ambient {
            color: [0.2, 0.4, 0.8],
            intensity: 0.5,
        }
        .to_sh()
        .unwrap();
        let e = sh.eval([0.6, 0.0, -0.8]);
        assert!((e[2] - 0.4).abs() < 1e-6);
        let s = summarize(&sh);
        assert!(s.direction.is_none());
        assert_eq!(s.concentration, 0.0);
        assert!((s.ambient[1] - 0.2).abs() < 1e-5);
    }

    #[test]
    fn bad_lights_are_refused() {
        assert!(Light::Directional {
            direction: [0.0; 3],
            color: [1.0; 3],
            intensity: 1.0
        }
        .to_sh()
        .is_err());
        assert!(Light::Ambient {
            color: [1.0, -1.0, 1.0],
            intensity: 1.0
        }
        .to_sh()
        .is_err());
        assert!(Light::Disc {
            direction: [0.0, 0.0, 1.0],
            radius_deg: 0.0,
            color: [1.0; 3],
            intensity: 1.0
        }
        .to_sh()
        .is_err());
    }

    #[test]
    fn warmth_is_neutral_at_zero_and_warmer_is_redder() {
        let w0 = warmth_factors(0.0);
        for v in w0 {
            assert!((v - 1.0).abs() < 1e-6);
        }
        let w = warmth_factors(100.0);
        assert!(w[0] > 1.0 && w[2] < 1.0, "{w:?}");
        let c = warmth_factors(-60.0);
        assert!(c[0] < 1.0 && c[2] > 1.0, "{c:?}");
        // Luminance of a neutral light is kept.
        let l: f32 = (0..3).map(|i| LUMA[i] * w[i]).sum();
        assert!((l - 1.0).abs() < 1e-4);
        // 3200 K tungsten is orange in sRGB.
        let t = blackbody_rgb(3200.0);
        assert!(t[0] > t[1] && t[1] > t[2]);
    }
}
