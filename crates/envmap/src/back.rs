//! The back of the environment (the paper's §6). A face photo only shows normals that face the
//! camera (z > 0), so the least-squares fit of eq. 16 says little about the map behind the face;
//! rotating the environment (eq. 8) brings that part into view. Two assumptions fill it in:
//!
//! * **Symmetric**, `E(x, y, −z) = E(x, y, z)`: the map is even in z, so only the six z-even basis
//!   terms [`Z_EVEN`] are fitted and the three z-odd ones [`Z_ODD`] are zero. (Fitting all nine and
//!   zeroing the odd ones afterwards is much worse: on front normals the odd terms are strongly
//!   correlated with the even ones, so the nine-term fit spreads the light over both.)
//! * **Dark**, no light from behind: the fitted map is replaced by the map that keeps the fit
//!   where the face's normals are (the data's own normal equations) while being driven to ≈ 0 behind
//!   the face and ≥ 0 everywhere, a penalized least squares on a sphere sampling ([`sphere_samples`]).
//! * **Light** (not in the paper): the back that one distant light with ambient would give. The
//!   clamped-cosine fit of the `clamped` module gives the dominant light's direction `d` and, per
//!   channel, `α, β ≥ 0` of `α + β · max(0, n · d)` over the face's pixels (those in attached
//!   shadow included: they say how much ambient there is); the map is then driven toward that
//!   model's order-2 expansion ([`light_model`]) behind the face, as the dark assumption drives it
//!   toward 0. Straight behind a light from the front this is the ambient level; a side light
//!   keeps lighting the back on its side, as it does in a room.

use relight_sh::basis::C00;
use relight_sh::lambert::a_hat;
use relight_sh::{basis, ShRgb, SH_COUNT};

use crate::normal_eq::cholesky_solve;

/// Basis terms even in z: (0,0), (1,−1), (1,1), (2,−2), (2,0), (2,2).
pub const Z_EVEN: [usize; 6] = [0, 1, 3, 4, 6, 8];
/// Basis terms odd in z: (1,0), (2,−1), (2,1).
pub const Z_ODD: [usize; 3] = [2, 5, 7];

/// `count` nearly uniform unit directions on the sphere (a Fibonacci spiral), deterministic.
pub(crate) fn sphere_samples(count: usize) -> Vec<[f32; 3]> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..count)
        .map(|i| {
            let z = 1.0 - (2.0 * i as f64 + 1.0) / count as f64;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let phi = golden * i as f64;
            [(r * phi.cos()) as f32, (r * phi.sin()) as f32, z as f32]
        })
        .collect()
}

/// Directions used by the dark-back constraint.
const SAMPLES: usize = 512;
/// Rounds of adding directions where the map went negative.
const NEG_ROUNDS: usize = 8;
/// Weight ν of the non-negativity penalty (per direction where the map went negative): large,
/// so that it acts nearly as a hard constraint.
pub(crate) const DARK_NEGATIVE_WEIGHT: f64 = 100.0;

/// Makes a map dark behind the face while keeping it where `gram` says the data constrain it.
///
/// Minimizes, per channel, `(c′ − c)ᵀ G (c′ − c) + μ Σ_back w_k E′(n_k)² + ν Σ_neg E′(n_k)²`
/// where `G` is the (weight-normalized) Gram matrix of the fitted pixels' basis vectors, the back
/// samples are the sphere directions with z < 0 weighted by `w_k = −z_k` (straight behind the face
/// the irradiance of a light in front is exactly 0; near the profile a light in front still reaches
/// a little), and the negative set collects, over a few rounds, every direction where `E′ < 0`.
pub(crate) fn constrain_dark(
    sh: &[[f64; 3]; SH_COUNT],
    gram: &[[f64; SH_COUNT]; SH_COUNT],
    mu: f64,
    nu: f64,
    ridge: f64,
) -> [[f64; 3]; SH_COUNT] {
    constrain_back(sh, gram, None, mu, nu, ridge)
}

/// [`constrain_dark`] with the back driven toward `target`'s values instead of 0 (`None`: 0):
/// minimizes `(c′ − c)ᵀ G (c′ − c) + μ Σ_back w_k (E′(n_k) − T(n_k))² + ν Σ_neg E′(n_k)²`.
pub(crate) fn constrain_back(
    sh: &[[f64; 3]; SH_COUNT],
    gram: &[[f64; SH_COUNT]; SH_COUNT],
    target: Option<&[[f64; 3]; SH_COUNT]>,
    mu: f64,
    nu: f64,
    ridge: f64,
) -> [[f64; 3]; SH_COUNT] {
    let dirs = sphere_samples(SAMPLES);
    let bases: Vec<[f64; SH_COUNT]> = dirs.iter().map(|&d| basis(d).map(f64::from)).collect();
    let k = SAMPLES as f64;
    let mut base = *gram;
    let trace: f64 = (0..SH_COUNT).map(|i| gram[i][i]).sum::<f64>() / SH_COUNT as f64;
    for i in 0..SH_COUNT {
        base[i][i] += ridge * trace.max(1e-12);
    }
    // Back penalty, normalized like a mean over the sphere so that μ = 1 weighs the back about
    // as much as the data.
    let mut rhs = [[0.0f64; 3]; SH_COUNT];
    for i in 0..SH_COUNT {
        for c in 0..3 {
            rhs[i][c] = (0..SH_COUNT).map(|j| gram[i][j] * sh[j][c]).sum();
        }
    }
    for (d, b) in dirs.iter().zip(bases.iter()) {
        if d[2] < 0.0 {
            let w = mu * f64::from(-d[2]) * 2.0 / k;
            add_outer(&mut base, b, w);
            if let Some(t) = target {
                for c in 0..3 {
                    let e: f64 = (0..SH_COUNT).map(|j| b[j] * t[j][c]).sum();
                    for i in 0..SH_COUNT {
                        rhs[i][c] += w * b[i] * e;
                    }
                }
            }
        }
    }
    let mut out = *sh;
    for c in 0..3 {
        let mut neg = vec![false; SAMPLES];
        let mut m = base;
        let mut x = match solve1(&m, &rhs, c) {
            Some(x) => x,
            None => continue,
        };
        for _ in 0..NEG_ROUNDS {
            let mut added = false;
            for (s, b) in bases.iter().enumerate() {
                let e: f64 = (0..SH_COUNT).map(|i| b[i] * x[i]).sum();
                if e < 0.0 && !neg[s] {
                    neg[s] = true;
                    add_outer(&mut m, b, nu / k);
                    added = true;
                }
            }
            if !added {
                break;
            }
            match solve1(&m, &rhs, c) {
                Some(nx) => x = nx,
                None => break,
            }
        }
        for i in 0..SH_COUNT {
            out[i][c] = x[i];
        }
    }
    out
}

fn add_outer(m: &mut [[f64; SH_COUNT]; SH_COUNT], b: &[f64; SH_COUNT], w: f64) {
    for i in 0..SH_COUNT {
        for j in 0..SH_COUNT {
            m[i][j] += w * b[i] * b[j];
        }
    }
}

fn solve1(
    m: &[[f64; SH_COUNT]; SH_COUNT],
    rhs: &[[f64; 3]; SH_COUNT],
    c: usize,
) -> Option<[f64; SH_COUNT]> {
    let x = cholesky_solve(m, rhs, SH_COUNT)?;
    let v: [f64; SH_COUNT] = std::array::from_fn(|i| x[i][c]);
    v.iter().all(|x| x.is_finite()).then_some(v)
}

/// Makes any map dark behind the face (z < 0) and non-negative, keeping its front hemisphere.
///
/// The same constraint as [`crate::BackMode::Dark`], with the front hemisphere's sphere samples
/// standing in for the face's normals; `strength` is μ (1.0 is the estimator's default).
pub fn dark_back(sh: &ShRgb, strength: f32) -> ShRgb {
    let dirs = sphere_samples(SAMPLES);
    let mut gram = [[0.0f64; SH_COUNT]; SH_COUNT];
    let mut front = 0usize;
    for d in dirs.iter().filter(|d| d[2] > 0.0) {
        add_outer(&mut gram, &basis(*d).map(f64::from), 1.0);
        front += 1;
    }
    for row in gram.iter_mut() {
        for v in row.iter_mut() {
            *v /= front.max(1) as f64;
        }
    }
    let c = sh.0.map(|v| v.map(f64::from));
    let out = constrain_dark(
        &c,
        &gram,
        f64::from(strength.max(0.0)),
        DARK_NEGATIVE_WEIGHT,
        1e-6,
    );
    ShRgb(out.map(|v| v.map(|x| x as f32)))
}

/// The map (order-2 expansion, eq. 14–16) of one distant light from `d` with ambient,
/// `α + β · max(0, n · d)` per channel: `α / Y₀₀` on the constant term, `β Â_l Y_lm(d)` on every term.
pub(crate) fn light_model(
    d: [f32; 3],
    ambient: [f32; 3],
    strength: [f32; 3],
) -> [[f64; 3]; SH_COUNT] {
    let y = basis(d);
    let mut out = [[0.0f64; 3]; SH_COUNT];
    for i in 0..SH_COUNT {
        for c in 0..3 {
            out[i][c] = f64::from(strength[c]) * f64::from(a_hat(i) * y[i]);
        }
    }
    for c in 0..3 {
        out[0][c] += f64::from(ambient[c]) / f64::from(C00);
    }
    out
}
