//! The normal equations of the weighted least-squares fit of eq. 16, `(AᵀWA) c = AᵀW b`, with one
//! weight per pixel shared by the three colour channels, and their regularized solution.
//!
//! Accumulation is the hot loop of the estimation (it runs over every face pixel). Pixels are
//! gathered into blocks of [`BLOCK`] in structure-of-arrays form; per pixel only 25 weighted
//! moments of the normal, 27 weighted colour moments and 3 squared colours are summed (see
//! [`MOMENTS`]), each a straight loop over lanes the compiler vectorizes; a block's sums are kept
//! in `f32` (64 terms) and added into `f64` totals, so precision does not depend on the face size.

use relight_sh::SH_COUNT;

/// Pixels per block of the accumulation.
pub(crate) const BLOCK: usize = 64;

/// Weighted moments kept per pixel: the monomials `x^a y^b z^c` with `c ≤ 1`, `a + b + c ≤ 4`.
///
/// Why moments: every entry of AᵀWA is `Σ w Y_i Y_j`, a polynomial of degree ≤ 4 in the normal;
/// on the unit sphere (`z² = 1 − x² − y²`) those polynomials span only 25 monomials, so 25 sums
/// per pixel replace the 45 of the matrix, and the 9 monomials of degree ≤ 2 (the first 9 here)
/// serve the right-hand side. The exact 9×9 system is assembled from them once per solve.
pub(crate) const MOMENTS: usize = 25;
const EXPONENTS: [(u8, u8, u8); MOMENTS] = [
    (0, 0, 0),
    (1, 0, 0),
    (0, 1, 0),
    (0, 0, 1),
    (2, 0, 0),
    (1, 1, 0),
    (0, 2, 0),
    (1, 0, 1),
    (0, 1, 1),
    (3, 0, 0),
    (2, 1, 0),
    (1, 2, 0),
    (0, 3, 0),
    (2, 0, 1),
    (1, 1, 1),
    (0, 2, 1),
    (4, 0, 0),
    (3, 1, 0),
    (2, 2, 0),
    (1, 3, 0),
    (0, 4, 0),
    (3, 0, 1),
    (2, 1, 1),
    (1, 2, 1),
    (0, 3, 1),
];
/// Monomials of the right-hand side (degree ≤ 2): the first 9 of [`EXPONENTS`].
const RHS_MONO: usize = 9;

/// A polynomial in (x, y, z), exponents up to 4 each.
type Poly = [[[f64; 5]; 5]; 5];

fn basis_poly(i: usize) -> Poly {
    use relight_sh::basis::{C00, C1, C2, C20, C22};
    let mut p = [[[0.0; 5]; 5]; 5];
    let f = f64::from;
    match i {
        0 => p[0][0][0] = f(C00),
        1 => p[0][1][0] = f(C1),
        2 => p[0][0][1] = f(C1),
        3 => p[1][0][0] = f(C1),
        4 => p[1][1][0] = f(C2),
        5 => p[0][1][1] = f(C2),
        6 => {
            p[0][0][2] = 3.0 * f(C20);
            p[0][0][0] = -f(C20);
        }
        7 => p[1][0][1] = f(C2),
        _ => {
            p[2][0][0] = f(C22);
            p[0][2][0] = -f(C22);
        }
    }
    p
}

fn mul(a: &Poly, b: &Poly) -> Poly {
    let mut out = [[[0.0; 5]; 5]; 5];
    for (i, ai) in a.iter().enumerate() {
        for (j, aij) in ai.iter().enumerate() {
            for (k, &v) in aij.iter().enumerate() {
                if v == 0.0 {
                    continue;
                }
                for (l, bl) in b.iter().enumerate() {
                    for (m, blm) in bl.iter().enumerate() {
                        for (n, &w) in blm.iter().enumerate() {
                            if w != 0.0 && i + l < 5 && j + m < 5 && k + n < 5 {
                                out[i + l][j + m][k + n] += v * w;
                            }
                        }
                    }
                }
            }
        }
    }
    out
}

/// Rewrites a polynomial on the unit sphere with z-exponents ≤ 1 (`z² = 1 − x² − y²`) and returns
/// its coefficients on [`EXPONENTS`].
fn reduce(mut p: Poly) -> [f64; MOMENTS] {
    for k in (2..5).rev() {
        for i in 0..5 {
            for j in 0..5 {
                let v = p[i][j][k];
                if v == 0.0 {
                    continue;
                }
                p[i][j][k] = 0.0;
                p[i][j][k - 2] += v;
                if i + 2 < 5 {
                    p[i + 2][j][k - 2] -= v;
                }
                if j + 2 < 5 {
                    p[i][j + 2][k - 2] -= v;
                }
            }
        }
    }
    let mut out = [0.0; MOMENTS];
    for (o, &(a, b, c)) in out.iter_mut().zip(EXPONENTS.iter()) {
        *o = p[a as usize][b as usize][c as usize];
    }
    out
}

/// `gram[i][j]`: the moments combination giving `Σ w Y_i Y_j`; `rhs[i]`: the monomial coefficients
/// of `Y_i` (on the first 9 monomials).
struct Tables {
    gram: [[[f64; MOMENTS]; SH_COUNT]; SH_COUNT],
    rhs: [[f64; RHS_MONO]; SH_COUNT],
}

fn tables() -> &'static Tables {
    static T: std::sync::OnceLock<Tables> = std::sync::OnceLock::new();
    T.get_or_init(|| {
        let polys: Vec<Poly> = (0..SH_COUNT).map(basis_poly).collect();
        let mut gram = [[[0.0; MOMENTS]; SH_COUNT]; SH_COUNT];
        let mut rhs = [[0.0; RHS_MONO]; SH_COUNT];
        for i in 0..SH_COUNT {
            for j in 0..SH_COUNT {
                gram[i][j] = reduce(mul(&polys[i], &polys[j]));
            }
            let r = reduce(polys[i]);
            rhs[i].copy_from_slice(&r[..RHS_MONO]);
        }
        Tables { gram, rhs }
    })
}

/// SH coefficients as coefficients of the first 9 monomials, for evaluating residuals.
pub(crate) fn sh_to_monomials(c: &[[f32; 3]; SH_COUNT]) -> [[f32; 3]; RHS_MONO] {
    let t = tables();
    let mut q = [[0.0f32; 3]; RHS_MONO];
    for (i, ci) in c.iter().enumerate() {
        for k in 0..RHS_MONO {
            for ch in 0..3 {
                q[k][ch] += (t.rhs[i][k] as f32) * ci[ch];
            }
        }
    }
    q
}

/// One block of pixels in structure-of-arrays form. Unused lanes have weight 0.
pub(crate) struct Block {
    pub n: [[f32; BLOCK]; 3],
    pub rgb: [[f32; BLOCK]; 3],
    pub w: [f32; BLOCK],
    pub len: usize,
}

impl Block {
    pub fn new() -> Self {
        Block {
            n: [[0.0; BLOCK]; 3],
            rgb: [[0.0; BLOCK]; 3],
            w: [0.0; BLOCK],
            len: 0,
        }
    }

    /// Appends a pixel (normal already unit length); the caller sets its weight later.
    #[inline]
    pub fn push(&mut self, n: [f32; 3], rgb: [f32; 3]) {
        let k = self.len;
        for c in 0..3 {
            self.n[c][k] = n[c];
            self.rgb[c][k] = rgb[c];
        }
        self.len += 1;
    }

    /// Loads [`BLOCK`] consecutive input pixels (interleaved RGB, interleaved normals, prior
    /// weights) without compaction: a pixel that is not usable (see `estimate::usable`: the same
    /// tests and the same renormalization) gets weight 0, normal +z and colour 0, so it adds
    /// nothing and stays finite. Straight loops with selects over fixed-size arrays, so the
    /// deinterleave, the tests and the renormalization vectorize. Returns the usable pixels.
    pub fn load(
        &mut self,
        rgb: &[f32; 3 * BLOCK],
        n: &[f32; 3 * BLOCK],
        prior: &[f32; BLOCK],
        lo: f32,
        hi: f32,
    ) -> usize {
        let mut count = 0usize;
        for l in 0..BLOCK {
            let (r, g, b) = (rgb[3 * l], rgb[3 * l + 1], rgb[3 * l + 2]);
            let (x, y, z) = (n[3 * l], n[3 * l + 1], n[3 * l + 2]);
            let w = prior[l];
            let l2 = x * x + y * y + z * z;
            // `&` rather than `&&`: no short-circuit branches, every test is a packed compare.
            let ok = (w > 0.0)
                & w.is_finite()
                & (r >= lo)
                & (r <= hi)
                & (g >= lo)
                & (g <= hi)
                & (b >= lo)
                & (b <= hi)
                & (0.25..=2.25).contains(&l2);
            let inv = 1.0 / l2.sqrt();
            self.n[0][l] = if ok { x * inv } else { 0.0 };
            self.n[1][l] = if ok { y * inv } else { 0.0 };
            self.n[2][l] = if ok { z * inv } else { 1.0 };
            self.rgb[0][l] = if ok { r } else { 0.0 };
            self.rgb[1][l] = if ok { g } else { 0.0 };
            self.rgb[2][l] = if ok { b } else { 0.0 };
            self.w[l] = if ok { w } else { 0.0 };
            count += usize::from(ok);
        }
        self.len = BLOCK;
        count
    }

    /// Per-lane residual RMS over the channels, `sqrt(mean_c (I_c − E_c(n))²)`, for monomial
    /// coefficients `q` ([`sh_to_monomials`]).
    pub fn residuals(&self, q: &[[f32; 3]; RHS_MONO], out: &mut [f32; BLOCK]) {
        let [x, y, z] = &self.n;
        for l in 0..BLOCK {
            let m = [
                1.0,
                x[l],
                y[l],
                z[l],
                x[l] * x[l],
                x[l] * y[l],
                y[l] * y[l],
                x[l] * z[l],
                y[l] * z[l],
            ];
            let mut s = 0.0f32;
            for ch in 0..3 {
                let mut e = 0.0f32;
                for k in 0..RHS_MONO {
                    e += q[k][ch] * m[k];
                }
                let d = self.rgb[ch][l] - e;
                s += d * d;
            }
            out[l] = (s * (1.0 / 3.0)).sqrt();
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

#[inline]
fn sum(a: &[f32; BLOCK]) -> f32 {
    let mut acc = [0.0f32; 8];
    for k in 0..BLOCK / 8 {
        for l in 0..8 {
            acc[l] += a[k * 8 + l];
        }
    }
    acc.iter().sum()
}

/// Accumulated normal equations, as weighted moments (see [`MOMENTS`]).
#[derive(Clone, Debug)]
pub(crate) struct NormalEq {
    /// Σ w · monomial_k.
    pub mom: [f64; MOMENTS],
    /// Σ w I_c · monomial_k for the first 9 monomials.
    pub rhs: [[f64; 3]; RHS_MONO],
    /// AᵀWA, assembled by [`NormalEq::finish`].
    pub ata: [[f64; SH_COUNT]; SH_COUNT],
    /// AᵀW b per channel, assembled by [`NormalEq::finish`].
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
            mom: [0.0; MOMENTS],
            rhs: [[0.0; 3]; RHS_MONO],
            ata: [[0.0; SH_COUNT]; SH_COUNT],
            atb: [[0.0; 3]; SH_COUNT],
            btb: [0.0; 3],
            wsum: 0.0,
            count: 0,
        }
    }

    pub fn add(mut self, o: &NormalEq) -> Self {
        for k in 0..MOMENTS {
            self.mom[k] += o.mom[k];
        }
        for k in 0..RHS_MONO {
            for c in 0..3 {
                self.rhs[k][c] += o.rhs[k][c];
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
        let [x, y, z] = &blk.n;
        let w = &blk.w;
        // Weighted monomials, built up by multiplying lower ones (w·x, w·x·x, ...).
        let mut m = [[0.0f32; BLOCK]; MOMENTS];
        for l in 0..BLOCK {
            let (a, b, c, wl) = (x[l], y[l], z[l], w[l]);
            let (wa, wb, wc) = (wl * a, wl * b, wl * c);
            let (waa, wab, wbb, wac, wbc) = (wa * a, wa * b, wb * b, wa * c, wb * c);
            m[0][l] = wl;
            m[1][l] = wa;
            m[2][l] = wb;
            m[3][l] = wc;
            m[4][l] = waa;
            m[5][l] = wab;
            m[6][l] = wbb;
            m[7][l] = wac;
            m[8][l] = wbc;
            m[9][l] = waa * a;
            m[10][l] = waa * b;
            m[11][l] = wab * b;
            m[12][l] = wbb * b;
            m[13][l] = waa * c;
            m[14][l] = wab * c;
            m[15][l] = wbb * c;
            m[16][l] = waa * a * a;
            m[17][l] = waa * a * b;
            m[18][l] = waa * b * b;
            m[19][l] = wab * b * b;
            m[20][l] = wbb * b * b;
            m[21][l] = waa * a * c;
            m[22][l] = waa * b * c;
            m[23][l] = wab * b * c;
            m[24][l] = wbb * b * c;
        }
        for k in 0..MOMENTS {
            // m[k] already carries the weight (unused lanes have w = 0): a plain sum.
            self.mom[k] += f64::from(sum(&m[k]));
        }
        for k in 0..RHS_MONO {
            for c in 0..3 {
                self.rhs[k][c] += f64::from(dot(&m[k], &blk.rgb[c]));
            }
        }
        for c in 0..3 {
            let mut wc = [0.0f32; BLOCK];
            for l in 0..BLOCK {
                wc[l] = w[l] * blk.rgb[c][l];
            }
            self.btb[c] += f64::from(dot(&wc, &blk.rgb[c]));
        }
        self.wsum += f64::from(sum(w));
        self.count += w.iter().filter(|&&v| v > 0.0).count();
    }

    /// Assembles AᵀWA and AᵀW b from the moments.
    pub fn finish(&mut self) {
        let t = tables();
        for i in 0..SH_COUNT {
            for j in 0..SH_COUNT {
                self.ata[i][j] = (0..MOMENTS).map(|k| t.gram[i][j][k] * self.mom[k]).sum();
            }
            for c in 0..3 {
                self.atb[i][c] = (0..RHS_MONO).map(|k| t.rhs[i][k] * self.rhs[k][c]).sum();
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
