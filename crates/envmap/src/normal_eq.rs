//! The normal equations of the weighted least-squares fit of eq. 16, `(AᵀWA) c = AᵀW b`, with one
//! weight per pixel shared by the three colour channels, and their regularized solution.
//!
//! Accumulation is the hot loop of the estimation (it runs over every face pixel). Pixels are
//! gathered into blocks of [`BLOCK`] in structure-of-arrays form; per pixel only 25 weighted
//! moments of the normal, 27 weighted colour moments and 3 squared colours are summed (see
//! [`MOMENTS`]), eight pixels at a time in `[f32; 8]` lanes; a block's sums are kept in `f32`
//! (8 terms per lane) and added per lane into `f64` totals, so precision does not depend on the
//! face size. The callers run these loops inside `pulp::Arch::dispatch` (every function on the
//! way is `#[inline(always)]`), so they are compiled for AVX2 when the CPU has it.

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
    #[inline(always)]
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
    #[inline(always)]
    pub fn load(
        &mut self,
        rgb: &[f32; 3 * BLOCK],
        n: &[f32; 3 * BLOCK],
        prior: &[f32; BLOCK],
        lo: f32,
        hi: f32,
    ) -> usize {
        // Two loops: the deinterleave (pure data movement), then the tests and renormalization
        // on the planes. In one loop the compiler ran the arithmetic 4 lanes wide (the
        // interleaved loads set the width): perf showed 37% of the final pass in xmm code.
        // The deinterleave goes to local planes and every plane of the block is then written
        // once with a select: writing a plane in place only where a pixel is rejected
        // (`r = if ok { r } else { 0 }`) compiles to masked stores, which are microcoded and
        // very slow on AMD Zen (perf: 13% of the final pass in `vmaskmovps`).
        let mut c3 = [[0.0f32; BLOCK]; 3];
        let mut n3 = [[0.0f32; BLOCK]; 3];
        for l in 0..BLOCK {
            for c in 0..3 {
                c3[c][l] = rgb[3 * l + c];
                n3[c][l] = n[3 * l + c];
            }
        }
        let [x, y, z] = &n3;
        let [r, g, b] = &c3;
        for l in 0..BLOCK {
            let w = prior[l];
            let l2 = x[l] * x[l] + y[l] * y[l] + z[l] * z[l];
            // `&` rather than `&&`: no short-circuit branches, every test is a packed compare.
            let ok = (w > 0.0)
                & w.is_finite()
                & (r[l] >= lo)
                & (r[l] <= hi)
                & (g[l] >= lo)
                & (g[l] <= hi)
                & (b[l] >= lo)
                & (b[l] <= hi)
                & (0.25..=2.25).contains(&l2);
            let inv = 1.0 / l2.sqrt();
            self.n[0][l] = if ok { x[l] * inv } else { 0.0 };
            self.n[1][l] = if ok { y[l] * inv } else { 0.0 };
            self.n[2][l] = if ok { z[l] * inv } else { 1.0 };
            self.rgb[0][l] = if ok { r[l] } else { 0.0 };
            self.rgb[1][l] = if ok { g[l] } else { 0.0 };
            self.rgb[2][l] = if ok { b[l] } else { 0.0 };
            self.w[l] = if ok { w } else { 0.0 };
        }
        // Counted apart (a usable pixel is one of weight > 0): a `usize` counter inside the loop
        // above sets its vector width to four 64-bit lanes.
        let count = self.w.iter().map(|&w| u32::from(w > 0.0)).sum::<u32>() as usize;
        self.len = BLOCK;
        count
    }

    /// Per-lane residual RMS over the channels, `sqrt(mean_c (I_c − E_c(n))²)`, for monomial
    /// coefficients `q` ([`sh_to_monomials`]).
    #[inline(always)]
    pub fn residuals<const FMA: bool>(&self, q: &[[f32; 3]; RHS_MONO], out: &mut [f32; BLOCK]) {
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
                    e = madd::<FMA>(q[k][ch], m[k], e);
                }
                let d = self.rgb[ch][l] - e;
                s += d * d;
            }
            out[l] = (s * (1.0 / 3.0)).sqrt();
        }
    }
}

pub(crate) use relight_sh::linalg::cholesky_solve;
pub(crate) use relight_sh::simd::madd;

/// Lanes of the accumulators: one AVX register of f32 (two SSE registers on the baseline).
const LANES: usize = 8;
/// Sums kept per lane: the 25 moments, 27 colour moments, 3 squared colours.
const SUMS: usize = MOMENTS + 3 * RHS_MONO + 3;
type F8 = [f32; LANES];

#[inline(always)]
fn lanes(a: &[f32; BLOCK], c: usize) -> F8 {
    a[c * LANES..(c + 1) * LANES].try_into().expect("in range")
}

#[inline(always)]
fn mul8(a: F8, b: F8) -> F8 {
    let mut o = [0.0f32; LANES];
    for i in 0..LANES {
        o[i] = a[i] * b[i];
    }
    o
}

#[inline(always)]
fn add_into<const N: usize>(acc: &mut [F8; N], v: &[F8; N]) {
    for k in 0..N {
        for l in 0..LANES {
            acc[k][l] += v[k][l];
        }
    }
}

#[inline(always)]
fn madd_into<const FMA: bool>(acc: &mut F8, a: F8, b: F8) {
    for l in 0..LANES {
        acc[l] = madd::<FMA>(a[l], b[l], acc[l]);
    }
}

/// One pass of [`NormalEq::accumulate`] over a block: the colour moments `Σ m_k I_c` of the
/// `K` weighted monomials `f` gives (the monomials `first..first + K` of [`EXPONENTS`]), into
/// their places in `out`. `S = 3 K` (stable Rust has no `3 * K` in a type).
#[inline(always)]
fn colour_pass<const FMA: bool, const K: usize, const S: usize>(
    blk: &Block,
    out: &mut [F8; SUMS],
    first: usize,
    f: impl Fn(F8, F8, F8, F8) -> [F8; K],
) {
    let mut acc = [[0.0f32; LANES]; S];
    for c in 0..BLOCK / LANES {
        let m = f(
            lanes(&blk.w, c),
            lanes(&blk.n[0], c),
            lanes(&blk.n[1], c),
            lanes(&blk.n[2], c),
        );
        for ch in 0..3 {
            let col = lanes(&blk.rgb[ch], c);
            for k in 0..K {
                madd_into::<FMA>(&mut acc[3 * k + ch], m[k], col);
            }
        }
    }
    let start = MOMENTS + 3 * first;
    out[start..start + S].copy_from_slice(&acc);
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
    /// Per-lane sums not yet folded into `mom`, `rhs`, `btb` (see [`NormalEq::accumulate`]).
    lanes: [[f64; LANES]; SUMS],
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
            lanes: [[0.0; LANES]; SUMS],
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
        for k in 0..SUMS {
            for l in 0..LANES {
                self.lanes[k][l] += o.lanes[k][l];
            }
        }
        self
    }

    /// Adds a block whose weights `blk.w` are set.
    ///
    /// Eight pixels at a time as `[f32; 8]` lanes (straight-line code the compiler maps onto
    /// one vector register per array), summed into per-lane f32 accumulators over the block and
    /// then per lane into f64; lanes are only added together in [`NormalEq::finish`]. (A sum per
    /// moment over the block's 64 pixels instead was vectorized across the moments with gathers:
    /// perf showed it as the hottest code.)
    #[inline(always)]
    pub fn accumulate<const FMA: bool>(&mut self, blk: &Block) {
        // The 55 sums in seven passes over the block of ≤ 9 sums each, so that one pass's
        // accumulators and inputs fit the 16 vector registers (all 55 at once spilled to the
        // stack on every pixel, and passes of 12–13 sums still spilled one accumulator into a
        // store-to-load chain: perf showed those as the hottest instructions). Each pass
        // recomputes the few monomials it needs from the block (in L1).
        let mut out = [[0.0f32; LANES]; SUMS];
        let input = |c: usize| {
            (
                lanes(&blk.n[0], c),
                lanes(&blk.n[1], c),
                lanes(&blk.n[2], c),
                lanes(&blk.w, c),
            )
        };
        // Moments 0..9: w, wx, wy, wz, wxx, wxy, wyy, wxz, wyz.
        let mut acc = [[0.0f32; LANES]; 9];
        for c in 0..BLOCK / LANES {
            let (a, b, z, w) = input(c);
            let (wa, wb) = (mul8(w, a), mul8(w, b));
            let v = [
                w,
                wa,
                wb,
                mul8(w, z),
                mul8(wa, a),
                mul8(wa, b),
                mul8(wb, b),
                mul8(wa, z),
                mul8(wb, z),
            ];
            add_into(&mut acc, &v);
        }
        out[..9].copy_from_slice(&acc);
        // Moments 9..17: wxxx, wxxy, wxyy, wyyy, wxxz, wxyz, wyyz, wxxxx.
        let mut acc = [[0.0f32; LANES]; 8];
        for c in 0..BLOCK / LANES {
            let (a, b, z, w) = input(c);
            let (wa, wb) = (mul8(w, a), mul8(w, b));
            let (waa, wab, wbb) = (mul8(wa, a), mul8(wa, b), mul8(wb, b));
            let waaa = mul8(waa, a);
            let v = [
                waaa,
                mul8(waa, b),
                mul8(wab, b),
                mul8(wbb, b),
                mul8(waa, z),
                mul8(wab, z),
                mul8(wbb, z),
                mul8(waaa, a),
            ];
            add_into(&mut acc, &v);
        }
        out[9..17].copy_from_slice(&acc);
        // Moments 17..25: wxxxy, wxxyy, wxyyy, wyyyy, wxxxz, wxxyz, wxyyz, wyyyz.
        let mut acc = [[0.0f32; LANES]; 8];
        for c in 0..BLOCK / LANES {
            let (a, b, z, w) = input(c);
            let (wa, wb) = (mul8(w, a), mul8(w, b));
            let (waa, wab, wbb) = (mul8(wa, a), mul8(wa, b), mul8(wb, b));
            let (waaa, waab, wabb, wbbb) = (mul8(waa, a), mul8(waa, b), mul8(wab, b), mul8(wbb, b));
            let v = [
                mul8(waaa, b),
                mul8(waab, b),
                mul8(wabb, b),
                mul8(wbbb, b),
                mul8(waaa, z),
                mul8(waab, z),
                mul8(wabb, z),
                mul8(wbbb, z),
            ];
            add_into(&mut acc, &v);
        }
        out[17..MOMENTS].copy_from_slice(&acc);
        // Colour moments, monomials (k0, k1): 1 and x, then y and z, then xx, xy, yy, then
        // xz and yz.
        colour_pass::<FMA, 2, 6>(blk, &mut out, 0, |w, a, _, _| [w, mul8(w, a)]);
        colour_pass::<FMA, 2, 6>(blk, &mut out, 2, |w, _, b, z| [mul8(w, b), mul8(w, z)]);
        colour_pass::<FMA, 3, 9>(blk, &mut out, 4, |w, a, b, _| {
            let (wa, wb) = (mul8(w, a), mul8(w, b));
            [mul8(wa, a), mul8(wa, b), mul8(wb, b)]
        });
        colour_pass::<FMA, 2, 6>(blk, &mut out, 7, |w, a, b, z| {
            [mul8(mul8(w, a), z), mul8(mul8(w, b), z)]
        });
        // Squared colours and the count.
        let mut sq = [[0.0f32; LANES]; 3];
        let mut count = 0usize;
        for c in 0..BLOCK / LANES {
            let w = lanes(&blk.w, c);
            for ch in 0..3 {
                let col = lanes(&blk.rgb[ch], c);
                madd_into::<FMA>(&mut sq[ch], mul8(w, col), col);
            }
            for l in 0..LANES {
                count += usize::from(w[l] > 0.0);
            }
        }
        out[MOMENTS + 3 * RHS_MONO..].copy_from_slice(&sq);
        for k in 0..SUMS {
            for l in 0..LANES {
                self.lanes[k][l] += f64::from(out[k][l]);
            }
        }
        self.count += count;
    }

    /// Adds the per-lane sums into the totals.
    fn fold(&mut self) {
        let total = |v: &[f64; LANES]| -> f64 { v.iter().sum() };
        for k in 0..MOMENTS {
            self.mom[k] += total(&self.lanes[k]);
        }
        for k in 0..RHS_MONO {
            for c in 0..3 {
                self.rhs[k][c] += total(&self.lanes[MOMENTS + 3 * k + c]);
            }
        }
        for c in 0..3 {
            self.btb[c] += total(&self.lanes[MOMENTS + 3 * RHS_MONO + c]);
        }
        self.lanes = [[0.0; LANES]; SUMS];
        // The first moment is Σ w.
        self.wsum = self.mom[0];
    }

    /// Assembles AᵀWA and AᵀW b from the moments.
    pub fn finish(&mut self) {
        self.fold();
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
