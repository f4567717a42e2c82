//! The normal equations of the weighted least-squares fit of eq. 16, `(AᵀWA) c = AᵀW b`, with one
//! weight per pixel shared by the three colour channels, and their regularized solution.
//!
//! Accumulation is the hot loop of the estimation (it runs over every face pixel). Pixels are
//! gathered into blocks of [`BLOCK`] in structure-of-arrays form so that each of the 45 + 27 dot
//! products is a straight loop over lanes the compiler vectorizes; a block's sums are kept in
//! `f32` (64 terms) and added into `f64` totals, so precision does not depend on the face size.

use relight_sh::{basis, SH_COUNT};

/// Pixels per block of the accumulation.
pub(crate) const BLOCK: usize = 64;

/// One block of pixels in structure-of-arrays form. Unused lanes have weight 0.
pub(crate) struct Block {
    pub b: [[f32; BLOCK]; SH_COUNT],
    pub rgb: [[f32; BLOCK]; 3],
    pub w: [f32; BLOCK],
    pub len: usize,
}

impl Block {
    pub fn new() -> Self {
        Block {
            b: [[0.0; BLOCK]; SH_COUNT],
            rgb: [[0.0; BLOCK]; 3],
            w: [0.0; BLOCK],
            len: 0,
        }
    }

    /// Appends a pixel (normal already unit length); the caller sets its weight later.
    #[inline]
    pub fn push(&mut self, n: [f32; 3], rgb: [f32; 3]) {
        let k = self.len;
        let bb = basis(n);
        for i in 0..SH_COUNT {
            self.b[i][k] = bb[i];
        }
        for c in 0..3 {
            self.rgb[c][k] = rgb[c];
        }
        self.len += 1;
    }

    /// Clears the block for reuse (weights and basis of unused lanes must be zero).
    pub fn clear(&mut self) {
        self.w = [0.0; BLOCK];
        for row in self.b.iter_mut() {
            *row = [0.0; BLOCK];
        }
        for row in self.rgb.iter_mut() {
            *row = [0.0; BLOCK];
        }
        self.len = 0;
    }

    /// Per-lane residual RMS over the channels, `sqrt(mean_c (I_c − E_c(n))²)`, for coefficients `c`.
    pub fn residuals(&self, c: &[[f32; 3]; SH_COUNT], out: &mut [f32; BLOCK]) {
        let mut e = [[0.0f32; BLOCK]; 3];
        for (i, ci) in c.iter().enumerate() {
            for ch in 0..3 {
                let k = ci[ch];
                let bi = &self.b[i];
                let ec = &mut e[ch];
                for l in 0..BLOCK {
                    ec[l] += k * bi[l];
                }
            }
        }
        for l in 0..BLOCK {
            let d0 = self.rgb[0][l] - e[0][l];
            let d1 = self.rgb[1][l] - e[1][l];
            let d2 = self.rgb[2][l] - e[2][l];
            out[l] = ((d0 * d0 + d1 * d1 + d2 * d2) * (1.0 / 3.0)).sqrt();
        }
    }
}

#[inline]
fn dot(a: &[f32; BLOCK], b: &[f32; BLOCK]) -> f32 {
    // Eight independent partial sums: lets the compiler keep them in vector registers
    // (a single running sum would force a sequential chain of float adds).
    let mut acc = [0.0f32; 8];
    for k in 0..BLOCK / 8 {
        for l in 0..8 {
            acc[l] += a[k * 8 + l] * b[k * 8 + l];
        }
    }
    acc.iter().sum()
}

/// Accumulated normal equations.
#[derive(Clone, Debug)]
pub(crate) struct NormalEq {
    /// AᵀWA, upper triangle filled by accumulation, mirrored by [`NormalEq::finish`].
    pub ata: [[f64; SH_COUNT]; SH_COUNT],
    /// AᵀW b per channel.
    pub atb: [[f64; 3]; SH_COUNT],
    /// bᵀW b per channel (for the residual of the solution without another pass).
    pub btb: [f64; 3],
    /// Σ w.
    pub wsum: f64,
    /// Pixels with a positive weight.
    pub count: usize,
}

impl NormalEq {
    pub fn zero() -> Self {
        NormalEq {
            ata: [[0.0; SH_COUNT]; SH_COUNT],
            atb: [[0.0; 3]; SH_COUNT],
            btb: [0.0; 3],
            wsum: 0.0,
            count: 0,
        }
    }

    pub fn add(mut self, o: &NormalEq) -> Self {
        for i in 0..SH_COUNT {
            for j in 0..SH_COUNT {
                self.ata[i][j] += o.ata[i][j];
            }
            for c in 0..3 {
                self.atb[i][c] += o.atb[i][c];
            }
        }
        for c in 0..3 {
            self.btb[c] += o.btb[c];
        }
        self.wsum += o.wsum;
        self.count += o.count;
        self
    }

    /// Adds a block whose weights `blk.w` are set.
    pub fn accumulate(&mut self, blk: &Block) {
        let mut wb = [[0.0f32; BLOCK]; SH_COUNT];
        for i in 0..SH_COUNT {
            for l in 0..BLOCK {
                wb[i][l] = blk.w[l] * blk.b[i][l];
            }
        }
        for i in 0..SH_COUNT {
            for j in i..SH_COUNT {
                self.ata[i][j] += f64::from(dot(&wb[i], &blk.b[j]));
            }
            for c in 0..3 {
                self.atb[i][c] += f64::from(dot(&wb[i], &blk.rgb[c]));
            }
        }
        let mut wc = [0.0f32; BLOCK];
        for c in 0..3 {
            for l in 0..BLOCK {
                wc[l] = blk.w[l] * blk.rgb[c][l];
            }
            self.btb[c] += f64::from(dot(&wc, &blk.rgb[c]));
        }
        let mut ws = 0.0f32;
        for l in 0..BLOCK {
            ws += blk.w[l];
            if blk.w[l] > 0.0 {
                self.count += 1;
            }
        }
        self.wsum += f64::from(ws);
    }

    /// Mirrors the upper triangle into the lower one.
    pub fn finish(&mut self) {
        for i in 0..SH_COUNT {
            for j in 0..i {
                self.ata[i][j] = self.ata[j][i];
            }
        }
    }

    /// Weighted mean squared residual (over pixels and channels) of coefficients `c`, exact,
    /// from the accumulated sums: Σw(b − Ac)² = bᵀWb − 2cᵀAᵀWb + cᵀAᵀWAc.
    pub fn mean_sq_residual(&self, c: &[[f64; 3]; SH_COUNT]) -> f64 {
        if self.wsum <= 0.0 {
            return 0.0;
        }
        let mut total = 0.0;
        for ch in 0..3 {
            let mut s = self.btb[ch];
            for i in 0..SH_COUNT {
                s -= 2.0 * c[i][ch] * self.atb[i][ch];
                for j in 0..SH_COUNT {
                    s += c[i][ch] * self.ata[i][j] * c[j][ch];
                }
            }
            total += s.max(0.0);
        }
        total / (3.0 * self.wsum)
    }

    /// Solves the system restricted to the basis terms `idx` (the others are fixed at 0), with a
    /// ridge `lambda` relative to the mean diagonal on every term but the constant one.
    ///
    /// The ridge pulls combinations the normals do not constrain toward zero, that is toward a
    /// uniform environment, instead of letting them blow up; if the matrix is still not positive
    /// definite (all weights zero, say) the ridge is raised until it is, and `None` means even that failed.
    pub fn solve(&self, idx: &[usize], lambda: f64) -> Option<[[f64; 3]; SH_COUNT]> {
        if self.wsum <= 0.0 || !self.wsum.is_finite() {
            return None;
        }
        let n = idx.len();
        let inv = 1.0 / self.wsum;
        let mut a = [[0.0f64; SH_COUNT]; SH_COUNT];
        let mut rhs = [[0.0f64; 3]; SH_COUNT];
        let mut trace = 0.0;
        for (r, &i) in idx.iter().enumerate() {
            for (s, &j) in idx.iter().enumerate() {
                a[r][s] = self.ata[i][j] * inv;
            }
            for c in 0..3 {
                rhs[r][c] = self.atb[i][c] * inv;
            }
            trace += a[r][r];
        }
        let mean_diag = (trace / n as f64).max(1e-12);
        let mut lam = lambda.max(1e-12);
        for _ in 0..6 {
            let mut m = a;
            for (r, &i) in idx.iter().enumerate() {
                if i != 0 {
                    m[r][r] += lam * mean_diag;
                }
            }
            if let Some(x) = cholesky_solve(&m, &rhs, n) {
                let mut out = [[0.0f64; 3]; SH_COUNT];
                for (r, &i) in idx.iter().enumerate() {
                    out[i] = x[r];
                }
                if out.iter().all(|v| v.iter().all(|x| x.is_finite())) {
                    return Some(out);
                }
            }
            lam *= 100.0;
        }
        None
    }
}

/// Solves `m x = rhs` (three right-hand sides) for symmetric positive definite `m` of size `n`.
/// `None` when a pivot is not clearly positive (relative to the matrix's scale).
pub(crate) fn cholesky_solve<const N: usize>(
    m: &[[f64; N]; N],
    rhs: &[[f64; 3]; N],
    n: usize,
) -> Option<[[f64; 3]; N]> {
    let mut l = [[0.0f64; N]; N];
    let scale = (0..n).map(|i| m[i][i].abs()).fold(0.0, f64::max);
    if scale <= 0.0 || !scale.is_finite() {
        return None;
    }
    for i in 0..n {
        for j in 0..=i {
            let mut s = m[i][j];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            if i == j {
                if s <= scale * 1e-13 || !s.is_finite() {
                    return None;
                }
                l[i][i] = s.sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    let mut x = [[0.0f64; 3]; N];
    for c in 0..3 {
        let mut y = [0.0f64; N];
        for i in 0..n {
            let mut s = rhs[i][c];
            for k in 0..i {
                s -= l[i][k] * y[k];
            }
            y[i] = s / l[i][i];
        }
        for i in (0..n).rev() {
            let mut s = y[i];
            for k in i + 1..n {
                s -= l[k][i] * x[k][c];
            }
            x[i][c] = s / l[i][i];
        }
    }
    Some(x)
}
