//! The ratio image with the face's own shadows (eq. 8 and 13 with the face's relief): where its
//! depth hides part of what lights a pixel, a map's irradiance there is `E(p)` instead of
//! `E(n_p)`, and the ratio `E′(p) / E(p)`. Two models of what is hidden:
//!
//! * order-2 transfer vectors (Sloan, Kautz & Snyder 2002): `E(p) = Σ_i c_i (Y_i(n_p) − O_i(p))`,
//!   `O` the hidden part of the pixel's transfer (`relight_shape::shadow`) — [`visibility`];
//! * the map's dominant distant light ([`DominantLight`], `α + β max(n · d, 0)` fitted over the
//!   front hemisphere) hidden where it lies below the face's horizon: `E(p) = E(n) − β max(n · d,
//!   0) (1 − V(p, d))` — [`lit_share`]. An order-2 light is a broad lobe, so the first can only
//!   make a soft, weak shadow; the second casts the nose's and the brows' shadows.
//!
//! Either is applied as a grey share `v = Σ_ch E_ch(p) / Σ_ch E_ch(n)` of each map:
//! `r′ = r · v_new / max(v_old, LEAST_VISIBLE)`, `r` the smooth ratio with its guard and steady
//! colour ([`shadow_ratio`]). A per-channel `E(p)` of an estimated map goes near zero in one
//! channel where the others do not (the fit's colour is least certain in the directions the
//! face barely shows), which painted green and orange fringes at the eyes and the lips; the
//! light a face's own relief hides is, to first order, the same colour as the light it sees.

use rayon::prelude::*;
use relight_sh::{basis, ShRgb, SH_COUNT};

use crate::{RatioError, RatioOptions};

/// The least share of the photo's light a pixel is taken to keep when the ratio divides by it (and
/// when the estimate brings a pixel to full view): deeper shadow than this is noise to a division.
pub const LEAST_VISIBLE: f32 = 0.25;

/// The share of a map's irradiance at normal `n` that a pixel whose hidden transfer is `o` still
/// receives: `Σ_ch E_ch(p) / Σ_ch E_ch(n)`, clamped to [0, 1]; 1 where the map's `E(n)` is not
/// positive (a back the ratio's guard takes care of) or nothing is hidden.
pub fn visibility(sh: &ShRgb, n: [f32; 3], o: &[f32; SH_COUNT]) -> f32 {
    let grey = |i: usize| sh.0[i][0] + sh.0[i][1] + sh.0[i][2];
    let mut hidden = 0.0f32;
    for (i, &oi) in o.iter().enumerate() {
        hidden += grey(i) * oi;
    }
    // Nothing hidden: in full view (the basis is not needed).
    if hidden == 0.0 {
        return 1.0;
    }
    let y = basis(n);
    let mut full = 0.0f32;
    for (i, &yi) in y.iter().enumerate() {
        full += grey(i) * yi;
    }
    if full.is_nan() || full <= 0.0 {
        return 1.0;
    }
    ((full - hidden) / full).clamp(0.0, 1.0)
}

/// A map's dominant distant light, `E(n) ≈ α + β max(n · d, 0)`: the direction `d` where the
/// map is brightest in front (the channels summed), and per channel the `α` and `β ≥ 0` that fit
/// the map best over the front hemisphere (`z > 0`, the normals a face shows: behind them a map is whatever
/// its back assumption made it, and a plain fit's back says nothing about the light).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DominantLight {
    /// Unit direction toward the light, camera frame.
    pub direction: [f32; 3],
    /// `β` per channel, ≥ 0.
    pub strength: [f32; 3],
}

/// Directions over the front hemisphere the dominant light is fitted on.
const FRONT_SAMPLES: usize = 1024;

/// The front half (`z > 0`, the first half of its points) of a Fibonacci lattice of twice
/// [`FRONT_SAMPLES`] points over the sphere, made once.
fn front() -> &'static [[f32; 3]] {
    static FRONT: std::sync::OnceLock<Vec<[f32; 3]>> = std::sync::OnceLock::new();
    FRONT.get_or_init(|| {
        let mut all = relight_sh::plausible::fibonacci_sphere(2 * FRONT_SAMPLES);
        all.truncate(FRONT_SAMPLES);
        all
    })
}

impl DominantLight {
    /// The dominant light of `sh`; `None` for a map without light in front.
    pub fn of(sh: &ShRgb) -> Option<DominantLight> {
        let front = front();
        let values: Vec<[f32; 3]> = front.iter().map(|&w| sh.eval(w)).collect();
        // The direction: where the map is brightest in front (a plain fit's l = 1 band leans
        // toward whatever its back extrapolates).
        let grey = |e: &[f32; 3]| e[0] + e[1] + e[2];
        let (best, _) = values
            .iter()
            .enumerate()
            .max_by(|a, b| grey(a.1).total_cmp(&grey(b.1)))?;
        let d = front[best];
        // Least squares of α + β c, c = max(ω · d, 0), over the same directions.
        let (mut s1, mut sc, mut scc) = (0.0f64, 0.0f64, 0.0f64);
        let (mut se, mut sce) = ([0.0f64; 3], [0.0f64; 3]);
        for (w, e) in front.iter().zip(&values) {
            let c = f64::from((w[0] * d[0] + w[1] * d[1] + w[2] * d[2]).max(0.0));
            s1 += 1.0;
            sc += c;
            scc += c * c;
            for ch in 0..3 {
                se[ch] += f64::from(e[ch]);
                sce[ch] += c * f64::from(e[ch]);
            }
        }
        let det = s1 * scc - sc * sc;
        if det.abs() < 1e-12 {
            return None;
        }
        let strength = [0, 1, 2].map(|ch| (((s1 * sce[ch] - sc * se[ch]) / det) as f32).max(0.0));
        (strength.iter().sum::<f32>() > 0.0).then_some(DominantLight {
            direction: d,
            strength,
        })
    }
}

/// The share of a map's irradiance at normal `n` a pixel receives when only `seen` (0..1) of
/// its dominant light reaches it: `Σ_ch (E_ch(n) − β_ch max(n · d, 0) (1 − seen)) / Σ_ch E_ch(n)`,
/// clamped to [0, 1]; 1 where `E(n)` is not positive.
pub fn lit_share(sh: &ShRgb, light: &DominantLight, n: [f32; 3], seen: f32) -> f32 {
    // All of the light seen: in full view (the map is not needed).
    if seen >= 1.0 {
        return 1.0;
    }
    let full: f32 = sh.eval(n).iter().sum();
    if full.is_nan() || full <= 0.0 {
        return 1.0;
    }
    let d = light.direction;
    let cos = (n[0] * d[0] + n[1] * d[1] + n[2] * d[2]).max(0.0);
    let beta = light.strength[0] + light.strength[1] + light.strength[2];
    ((full - beta * cos * (1.0 - seen.max(0.0))) / full).clamp(0.0, 1.0)
}

/// Multiplies the ratio of every pixel of a `w × h` window for which `shares(x, y, n)` gives
/// the share of each map's light it receives, `(v_old, v_new)`, by `v_new / max(v_old,`
/// [`LEAST_VISIBLE`]`)`, at most [`RatioOptions::max_ratio`]; `None` keeps a pixel's ratio.
/// Non-finite normals keep their ratio.
///
/// # Errors
/// [`RatioError`] for buffers of the wrong size.
pub fn shadow_ratio(
    ratio: &mut [[f32; 3]],
    normals: &[[f32; 3]],
    (w, h): (usize, usize),
    shares: impl Fn(usize, usize, [f32; 3]) -> Option<(f32, f32)> + Sync,
    opts: &RatioOptions,
) -> Result<(), RatioError> {
    for (what, got) in [("ratio", ratio.len()), ("normals", normals.len())] {
        if got != w * h {
            return Err(RatioError::LengthMismatch {
                what,
                got,
                expected: w * h,
            });
        }
    }
    ratio
        .par_chunks_mut(w.max(1))
        .zip(normals.par_chunks(w.max(1)))
        .enumerate()
        .for_each(|(y, (row, nrow))| {
            for (x, (r, &n)) in row.iter_mut().zip(nrow).enumerate() {
                if !(n[0] + n[1] + n[2]).is_finite() {
                    continue;
                }
                let Some((v_old, v_new)) = shares(x, y, n) else {
                    continue;
                };
                let k = v_new / v_old.max(LEAST_VISIBLE);
                for v in r.iter_mut() {
                    *v = (*v * k).min(opts.max_ratio);
                }
            }
        });
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sh(l1x: f32) -> ShRgb {
        let mut s = ShRgb::ZERO;
        s.0[0] = [1.0; 3];
        s.0[2] = [0.5; 3];
        s.0[3] = [l1x; 3];
        s
    }

    #[test]
    fn unoccluded_pixels_keep_the_smooth_ratio() {
        let (old, new, opts) = (sh(0.0), sh(0.6), RatioOptions::default());
        let n = [[0.0, 0.0, 1.0]; 4];
        let r0 = crate::Ratio::new(&old, &new, &opts).unwrap().at(n[0]);
        let mut r = vec![r0; 4];
        shadow_ratio(&mut r, &n, (2, 2), |_, _, _| None, &opts).unwrap();
        assert_eq!(r, vec![r0; 4]);
    }

    /// A pixel that has lost the light from its right (x > 0): a new light from the right
    /// brightens it less than the smooth ratio says.
    #[test]
    fn light_from_the_hidden_side_brightens_less() {
        let (old, new, opts) = (sh(0.0), sh(0.6), RatioOptions::default());
        let n = [0.0, 0.0, 1.0];
        let smooth = crate::Ratio::new(&old, &new, &opts).unwrap().at(n);
        let mut o = [0.0; SH_COUNT];
        o[0] = 0.05;
        o[3] = 0.12;
        let mut r = vec![smooth];
        let shares = |_, _, n| Some((visibility(&old, n, &o), visibility(&new, n, &o)));
        shadow_ratio(&mut r, &[n], (1, 1), shares, &opts).unwrap();
        assert!(
            r[0][0] < smooth[0] - 0.05,
            "{:?} against {:?}",
            r[0],
            smooth
        );
        assert!(r[0][0] > 0.0);
    }

    /// A map of ambient `α` plus one distant light `β` toward `d` (its order-2 expansion, eq.
    /// 16's kernel): the dominant light is found along `d` with about `β`; a pixel that sees
    /// none of it keeps about the ambient's share, one that sees all of it everything.
    #[test]
    fn the_dominant_light_of_ambient_and_one_light_is_that_light() {
        let s = std::f32::consts::FRAC_1_SQRT_2;
        let d = [0.8 * s, 0.2, (1.0 - 0.64 * 0.5 - 0.04f32).sqrt()];
        let (alpha, beta) = ([0.2f32, 0.15, 0.1], [0.8f32, 0.7, 0.5]);
        let mut sh = ShRgb::ZERO;
        let y = basis(d);
        for ch in 0..3 {
            sh.0[0][ch] = alpha[ch] / relight_sh::basis::C00;
            for i in 0..SH_COUNT {
                sh.0[i][ch] += relight_sh::lambert::a_hat(i) * beta[ch] * y[i];
            }
        }
        let light = DominantLight::of(&sh).expect("a light");
        let cos = |a: [f32; 3], b: [f32; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
        let off = cos(light.direction, d).clamp(-1.0, 1.0).acos().to_degrees();
        assert!(off < 5.0, "direction {:?} is {off}° off", light.direction);
        for ch in 0..3 {
            let r = light.strength[ch] / beta[ch];
            assert!(
                (0.8..1.25).contains(&r),
                "strength {:?} against {beta:?}",
                light.strength
            );
        }
        // Facing the light: all of it seen, all kept; none of it seen, about the ambient's share.
        let (lit, dark) = (
            lit_share(&sh, &light, d, 1.0),
            lit_share(&sh, &light, d, 0.0),
        );
        assert_eq!(lit, 1.0);
        let ambient = (alpha[0] + alpha[1] + alpha[2]) / sh.eval(d).iter().sum::<f32>();
        assert!(
            (dark - ambient).abs() < 0.1,
            "{dark} against the ambient's {ambient}"
        );
        // A normal facing away from the light loses nothing to its shadow.
        let away = [-0.9f32, -0.3, 0.316];
        let l = cos(away, away).sqrt();
        let away = away.map(|v| v / l);
        assert!(cos(away, d) < 0.0);
        assert_eq!(lit_share(&sh, &light, away, 0.0), 1.0);
    }
}
