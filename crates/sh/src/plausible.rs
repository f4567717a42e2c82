//! Physical plausibility of a radiance environment map (Wen, Liu & Huang eq. 16): light is never
//! negative, so `I(n) = Σ c_lm Y_lm(n) ≥ 0` for every normal. A least-squares estimate (eq. 16
//! fitted to a photo) or a user's edit in the editor can break that; this module measures it and
//! finds the nearest coefficient set that keeps it.
//!
//! The sphere is sampled densely ([`CHECK_SAMPLES`] Fibonacci points; the function is a quadratic
//! polynomial, so its minimum between samples is barely lower). "Nearest" is in the coefficient
//! (L²-on-the-sphere) norm, per channel: minimize `‖c' − c‖²` subject to `B c' ≥ 0` at
//! [`PROJECT_SAMPLES`] sample normals. By Moreau's decomposition that is `c' = c − A μ*`, where
//! `μ* ≥ 0` solves the 9-row non-negative least-squares problem `min ‖A μ − c‖` with the columns
//! of `A` the negated sample basis vectors; Lawson & Hanson's active-set NNLS solves it exactly in
//! a handful of 9×9 solves (well under a millisecond), fast enough to run on every editor drag.

use crate::basis::{basis, ShRgb, SH_COUNT};
use std::sync::OnceLock;

/// Sample normals used by [`check_nonnegative`].
pub const CHECK_SAMPLES: usize = 16_384;
/// Sample normals used as constraints by [`nearest_nonnegative`].
pub const PROJECT_SAMPLES: usize = 2_048;

/// The darkest radiance over the sphere, per channel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IrradianceCheck {
    /// The minimum per channel (negative: not physical).
    pub min: [f32; 3],
    /// The unit normal where each channel's minimum is.
    pub at: [[f32; 3]; 3],
}

impl IrradianceCheck {
    /// True when no channel goes below `-tolerance`.
    pub fn is_nonnegative(&self, tolerance: f32) -> bool {
        self.min.iter().all(|m| *m >= -tolerance)
    }
}

/// `n` points spread evenly over the unit sphere (the Fibonacci lattice).
pub fn fibonacci_sphere(n: usize) -> Vec<[f32; 3]> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let (s, c) = (golden * i as f64).sin_cos();
            [(r * c) as f32, (r * s) as f32, z as f32]
        })
        .collect()
}

fn table(cell: &'static OnceLock<Vec<[f32; SH_COUNT]>>, n: usize) -> &'static [[f32; SH_COUNT]] {
    cell.get_or_init(|| fibonacci_sphere(n).into_iter().map(basis).collect())
}

static CHECK_TABLE: OnceLock<Vec<[f32; SH_COUNT]>> = OnceLock::new();
static PROJECT_TABLE: OnceLock<Vec<[f32; SH_COUNT]>> = OnceLock::new();

/// The mean of the map's light over the sphere, per channel, where a map that goes below 0
/// counts as 0 there (over [`PROJECT_SAMPLES`] normals): the light's own colour even for a fit
/// that extrapolates through zero behind the face, whose constant term (the plain mean) can be
/// negative in a channel.
pub fn clamped_mean(sh: &ShRgb) -> [f32; 3] {
    let b = table(&PROJECT_TABLE, PROJECT_SAMPLES);
    let mut sum = [0.0f64; 3];
    for bk in b {
        for (ch, s) in sum.iter_mut().enumerate() {
            let v: f32 = (0..SH_COUNT).map(|i| bk[i] * sh.0[i][ch]).sum();
            *s += f64::from(v.max(0.0));
        }
    }
    sum.map(|s| (s / b.len() as f64) as f32)
}

/// The minimum of the radiance map over [`CHECK_SAMPLES`] normals, per channel.
pub fn check_nonnegative(sh: &ShRgb) -> IrradianceCheck {
    let b = table(&CHECK_TABLE, CHECK_SAMPLES);
    let mut min = [f32::INFINITY; 3];
    let mut at_index = [0usize; 3];
    for (k, bk) in b.iter().enumerate() {
        for ch in 0..3 {
            let v: f32 = (0..SH_COUNT).map(|i| bk[i] * sh.0[i][ch]).sum();
            if v < min[ch] {
                min[ch] = v;
                at_index[ch] = k;
            }
        }
    }
    // The direction is recovered from the basis table (Y1m = C1·(y, z, x)) instead of keeping a
    // second table of directions.
    let at = at_index.map(|k| {
        let c1 = crate::basis::C1;
        [b[k][3] / c1, b[k][1] / c1, b[k][2] / c1]
    });
    IrradianceCheck { min, at }
}

/// The nearest coefficient set (per channel, in coefficient norm) whose radiance is ≥ 0 at every
/// constraint normal, then lifted by the (tiny) remaining deficit on the denser check sampling so
/// that [`check_nonnegative`] finds no negative value. Returns `sh` itself when it is already
/// plausible. Non-finite input is returned unchanged (validation is the caller's job).
pub fn nearest_nonnegative(sh: &ShRgb) -> ShRgb {
    if !sh.is_finite() {
        return *sh;
    }
    let b = table(&PROJECT_TABLE, PROJECT_SAMPLES);
    let mut out = *sh;
    for ch in 0..3 {
        let c: [f64; SH_COUNT] = std::array::from_fn(|i| sh.0[i][ch] as f64);
        let x = project_channel(&c, b);
        for (o, v) in out.0.iter_mut().zip(x.iter()) {
            o[ch] = *v as f32;
        }
    }
    // Between the constraint normals a quadratic can dip a hair below zero: lift the constant term.
    // The optimum touches zero, so f32 rounding alone leaves minima of about −1e-8 relative:
    // lift by the deficit plus a margin a millionth of the channel's size (invisible, but makes the
    // result pass the check it promises to pass).
    let check = check_nonnegative(&out);
    for ch in 0..3 {
        if check.min[ch] < 0.0 {
            let size = (0..SH_COUNT)
                .map(|i| out.0[i][ch].abs())
                .fold(0.0f32, f32::max);
            out.0[0][ch] += (-check.min[ch] * 1.01 + 1e-6 * size) / crate::basis::C00;
        }
    }
    out
}

/// `c − A μ*` with `μ* = argmin_{μ ≥ 0} ‖A μ − c‖`, `A = −Bᵀ` (Lawson & Hanson 1974, ch. 23).
fn project_channel(c: &[f64; SH_COUNT], b: &[[f32; SH_COUNT]]) -> [f64; SH_COUNT] {
    let k = b.len();
    let col = |j: usize| -> [f64; SH_COUNT] { std::array::from_fn(|i| -(b[j][i] as f64)) };
    let scale = c.iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-30);
    let tol = 1e-10 * scale;
    let mut mu = vec![0.0f64; k];
    let mut passive: Vec<usize> = Vec::new();
    let residual = |mu: &[f64], passive: &[usize]| -> [f64; SH_COUNT] {
        let mut r = *c;
        for &j in passive {
            let a = col(j);
            for i in 0..SH_COUNT {
                r[i] -= a[i] * mu[j];
            }
        }
        r
    };
    for _outer in 0..(3 * SH_COUNT + 30) {
        let r = residual(&mu, &passive);
        // w = Aᵀ r = −B r: positive where the current point violates a constraint.
        let mut best = (tol, usize::MAX);
        for (j, bj) in b.iter().enumerate() {
            if passive.contains(&j) {
                continue;
            }
            let w: f64 = -(0..SH_COUNT).map(|i| bj[i] as f64 * r[i]).sum::<f64>();
            if w > best.0 {
                best = (w, j);
            }
        }
        if best.1 == usize::MAX || passive.len() >= SH_COUNT {
            break;
        }
        passive.push(best.1);
        // Inner loop: keep the passive set's least-squares solution feasible.
        for _inner in 0..(4 * SH_COUNT) {
            let Some(s) = least_squares(&passive, &col, c) else {
                passive.pop();
                break;
            };
            if s.iter().all(|v| *v > 0.0) {
                for (p, &j) in passive.iter().enumerate() {
                    mu[j] = s[p];
                }
                break;
            }
            let mut alpha = 1.0f64;
            for (p, &j) in passive.iter().enumerate() {
                if s[p] <= 0.0 {
                    let a = mu[j] / (mu[j] - s[p]);
                    alpha = alpha.min(a);
                }
            }
            for (p, &j) in passive.iter().enumerate() {
                mu[j] += alpha * (s[p] - mu[j]);
            }
            passive.retain(|&j| mu[j] > 1e-14 * scale);
            for (j, m) in mu.iter_mut().enumerate() {
                if !passive.contains(&j) {
                    *m = 0.0;
                }
            }
        }
    }
    residual(&mu, &passive)
}

/// Solves `min ‖A_P s − c‖` over the passive columns by the normal equations (at most 9×9,
/// partial pivoting); `None` when they are (numerically) dependent.
fn least_squares(
    passive: &[usize],
    col: &dyn Fn(usize) -> [f64; SH_COUNT],
    c: &[f64; SH_COUNT],
) -> Option<Vec<f64>> {
    let p = passive.len();
    let cols: Vec<[f64; SH_COUNT]> = passive.iter().map(|&j| col(j)).collect();
    let dot =
        |a: &[f64; SH_COUNT], b: &[f64; SH_COUNT]| (0..SH_COUNT).map(|i| a[i] * b[i]).sum::<f64>();
    let mut g: Vec<Vec<f64>> = (0..p)
        .map(|r| {
            let mut row: Vec<f64> = (0..p).map(|q| dot(&cols[r], &cols[q])).collect();
            row.push(dot(&cols[r], c));
            row
        })
        .collect();
    let diag = (0..p).map(|i| g[i][i]).fold(0.0f64, f64::max);
    for i in 0..p {
        let piv = (i..p).max_by(|&a, &b| g[a][i].abs().total_cmp(&g[b][i].abs()))?;
        if g[piv][i].abs() < 1e-12 * diag.max(1e-300) {
            return None;
        }
        g.swap(i, piv);
        for r in 0..p {
            if r != i {
                let f = g[r][i] / g[i][i];
                let pivot_row = g[i].clone();
                for (v, pv) in g[r].iter_mut().zip(pivot_row.iter()).skip(i) {
                    *v -= f * pv;
                }
            }
        }
    }
    Some((0..p).map(|i| g[i][p] / g[i][i]).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clamped_mean_is_the_constant_term_of_a_positive_map_and_counts_no_negative_light() {
        let mut sh = ShRgb::ZERO;
        sh.0[0] = [1.0, 2.0, 0.5];
        sh.0[2] = [0.5, 0.5, 0.5]; // light from the front, positive everywhere in red and green
        let m = clamped_mean(&sh);
        let c00 = crate::basis::C00;
        assert!(
            (m[0] - c00).abs() < 1e-3 && (m[1] - 2.0 * c00).abs() < 1e-3,
            "{m:?}"
        );
        // Blue goes below 0 behind: its clamped mean is above its constant term's.
        assert!(m[2] > 0.5 * c00 + 1e-3, "{m:?}");
        // A channel whose constant term is negative but which is lit in front has light.
        sh.0[0][2] = -0.2;
        sh.0[2][2] = 1.5;
        assert!(clamped_mean(&sh)[2] > 0.05, "{:?}", clamped_mean(&sh));
    }

    #[test]
    fn plausible_input_is_unchanged() {
        let mut sh = ShRgb::ZERO;
        sh.0[0] = [1.0, 2.0, 0.5];
        sh.0[2] = [0.3, 0.1, 0.0];
        assert_eq!(nearest_nonnegative(&sh), sh);
        assert!(check_nonnegative(&sh).is_nonnegative(0.0));
    }

    #[test]
    fn negative_light_is_repaired_and_reported() {
        // A pure l = 1 lobe is negative on its back half.
        let mut sh = ShRgb::ZERO;
        sh.0[3] = [1.0, 0.5, 2.0];
        let c = check_nonnegative(&sh);
        assert!(c.min[0] < -0.4, "{:?}", c.min);
        assert!(c.at[0][0] < -0.99, "minimum is at −x: {:?}", c.at[0]);
        let fixed = nearest_nonnegative(&sh);
        let c2 = check_nonnegative(&fixed);
        assert!(c2.is_nonnegative(0.0), "{:?}", c2.min);
        // Nearest: scaling the input up to a plausible set by raising only the DC term must be
        // farther than what we found (a feasible point, so the optimum is at most as far).
        let dist = |a: &ShRgb| {
            (0..9)
                .map(|i| (a.0[i][0] - sh.0[i][0]).powi(2))
                .sum::<f32>()
        };
        let mut lift = sh;
        lift.0[0][0] = -c.min[0] / crate::basis::C00;
        assert!(check_nonnegative(&lift).min[0] >= -1e-5);
        assert!(
            dist(&fixed) <= dist(&lift) + 1e-6,
            "{} vs {}",
            dist(&fixed),
            dist(&lift)
        );
    }
}
