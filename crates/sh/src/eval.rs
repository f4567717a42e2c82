//! Batched evaluation of a radiance environment map `I(n) = Σ c_lm Y_lm(n)` (Wen, Liu & Huang
//! eq. 16) over millions of normals: every pixel of a face, every frame of the editor.
//!
//! The 9 basis functions are multiplied out into one quadratic polynomial per channel,
//! `k0 + kx·x + ky·y + kz·z + kxy·xy + kyz·yz + kxz·xz + kxx·x² + kyy·y² + kzz·z²`, so each normal
//! costs 6 products shared by the channels and 9 multiply-adds per channel. Normals are processed
//! in fixed-size blocks copied into local structure-of-arrays buffers, because LLVM vectorizes the
//! straight loops over `[f32; BLOCK]` but not the stride-3 arithmetic on `[[f32; 3]]`. Blocks are
//! spread over threads with rayon. No `unsafe`, no intrinsics: the same code runs (and vectorizes
//! to whatever the target allows) everywhere.

use crate::basis::{ShRgb, C00, C1, C2, C20, C22};
use rayon::prelude::*;

/// Normals handled per inner block: small enough to live in L1 (12 × 256 floats = 12 KiB).
const BLOCK: usize = 256;
/// Normals per rayon task: large enough that scheduling costs nothing next to the arithmetic.
const TASK: usize = 32 * 1024;

/// The per-channel polynomial coefficients of a radiance map, in the order
/// `[k0, kx, ky, kz, kxy, kyz, kxz, kxx, kyy, kzz]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Polynomial(pub [[f32; 10]; 3]);

impl Polynomial {
    /// Multiplies out the basis: `Y_20 = C20 (3z² − 1)` moves `−C20·c20` into the constant.
    pub fn new(sh: &ShRgb) -> Polynomial {
        let mut p = [[0.0f32; 10]; 3];
        for (ch, k) in p.iter_mut().enumerate() {
            let c = |i: usize| sh.0[i][ch];
            *k = [
                C00 * c(0) - C20 * c(6),
                C1 * c(3),
                C1 * c(1),
                C1 * c(2),
                C2 * c(4),
                C2 * c(5),
                C2 * c(7),
                C22 * c(8),
                -C22 * c(8),
                3.0 * C20 * c(6),
            ];
        }
        Polynomial(p)
    }

    /// The polynomial at one (unit) normal.
    #[inline]
    pub fn eval(&self, n: [f32; 3]) -> [f32; 3] {
        let [x, y, z] = n;
        let mono = [1.0, x, y, z, x * y, y * z, x * z, x * x, y * y, z * z];
        let mut out = [0.0f32; 3];
        for (o, k) in out.iter_mut().zip(self.0.iter()) {
            *o = mono.iter().zip(k.iter()).map(|(m, k)| m * k).sum();
        }
        out
    }

    /// The polynomial at `L` normals side by side, as structure of arrays (`n[0]` the x of every
    /// lane, ...): `out[ch][l]`, the same values as [`Polynomial::eval`] lane by lane, in straight
    /// loops the compiler vectorizes (for callers that work on a few normals at a time).
    #[inline(always)]
    pub fn eval_lanes<const L: usize>(&self, n: &[[f32; L]; 3]) -> [[f32; L]; 3] {
        let mut out = [[0.0f32; L]; 3];
        for (k, o) in self.0.iter().zip(out.iter_mut()) {
            poly_lanes(k, &n[0], &n[1], &n[2], o);
        }
        out
    }
}

/// Evaluates `sh` at every normal: `out[i] = sh.eval(normals[i])`, in parallel.
///
/// Normals are expected to be unit length (the basis is only orthonormal on the sphere); they are
/// not renormalized here, because the face-geometry crate already stores unit normals and doing it
/// again would cost a square root per pixel.
///
/// # Panics
/// If `normals` and `out` differ in length (a programming error, not bad input).
pub fn eval_batch(sh: &ShRgb, normals: &[[f32; 3]], out: &mut [[f32; 3]]) {
    assert_eq!(
        normals.len(),
        out.len(),
        "eval_batch: normals and out differ in length"
    );
    let p = Polynomial::new(sh);
    // Runtime dispatch: with AVX2 the same loops run 8 lanes wide instead of SSE2's 4.
    let arch = pulp::Arch::new();
    normals
        .par_chunks(TASK)
        .zip(out.par_chunks_mut(TASK))
        .for_each(|(normals, out)| {
            arch.dispatch(Serial {
                p: &p,
                normals,
                out,
            })
        });
}

/// [`eval_serial`] as a [`pulp::WithSimd`] operation: every call down to the loops is
/// `#[inline(always)]`, so they are compiled inside pulp's `#[target_feature]` function.
struct Serial<'a> {
    p: &'a Polynomial,
    normals: &'a [[f32; 3]],
    out: &'a mut [[f32; 3]],
}

impl pulp::WithSimd for Serial<'_> {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        eval_serial_inline(self.p, self.normals, self.out)
    }
}

/// The planes of one task of [`eval_batch_soa`], as a [`pulp::WithSimd`] operation.
struct SoaTask<'a> {
    p: &'a Polynomial,
    xyz: [&'a [f32]; 3],
    rgb: [&'a mut [f32]; 3],
}

impl pulp::WithSimd for SoaTask<'_> {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let [x, y, z] = self.xyz;
        let [r, g, b] = self.rgb;
        for (((((x, y), z), r), g), b) in x
            .chunks(BLOCK)
            .zip(y.chunks(BLOCK))
            .zip(z.chunks(BLOCK))
            .zip(r.chunks_mut(BLOCK))
            .zip(g.chunks_mut(BLOCK))
            .zip(b.chunks_mut(BLOCK))
        {
            poly_slice(&self.p.0[0], x, y, z, r);
            poly_slice(&self.p.0[1], x, y, z, g);
            poly_slice(&self.p.0[2], x, y, z, b);
        }
    }
}

/// [`eval_batch`] on the calling thread only (for callers that parallelize at a coarser level).
pub fn eval_serial(p: &Polynomial, normals: &[[f32; 3]], out: &mut [[f32; 3]]) {
    pulp::Arch::new().dispatch(Serial { p, normals, out })
}

#[inline(always)]
fn eval_serial_inline(p: &Polynomial, normals: &[[f32; 3]], out: &mut [[f32; 3]]) {
    assert_eq!(
        normals.len(),
        out.len(),
        "eval_serial: normals and out differ in length"
    );
    let mut x = [0.0f32; BLOCK];
    let mut y = [0.0f32; BLOCK];
    let mut z = [0.0f32; BLOCK];
    let mut rgb = [[0.0f32; BLOCK]; 3];
    let mut full_in = normals.chunks_exact(BLOCK);
    let mut full_out = out.chunks_exact_mut(BLOCK);
    for (nb, ob) in (&mut full_in).zip(&mut full_out) {
        // Fixed-size views: constant trip counts and no bounds checks, so the stride-3 gathers
        // and scatters below vectorize as interleaved loads/stores.
        let nb: &[f32; 3 * BLOCK] = nb.as_flattened().try_into().expect("full block");
        let ob: &mut [f32; 3 * BLOCK] = ob.as_flattened_mut().try_into().expect("full block");
        for i in 0..BLOCK {
            x[i] = nb[3 * i];
            y[i] = nb[3 * i + 1];
            z[i] = nb[3 * i + 2];
        }
        for (k, dst) in p.0.iter().zip(rgb.iter_mut()) {
            poly_lanes(k, &x, &y, &z, dst);
        }
        for i in 0..BLOCK {
            ob[3 * i] = rgb[0][i];
            ob[3 * i + 1] = rgb[1][i];
            ob[3 * i + 2] = rgb[2][i];
        }
    }
    // The partial last block, one normal at a time.
    for (n, o) in full_in
        .remainder()
        .iter()
        .zip(full_out.into_remainder().iter_mut())
    {
        *o = p.eval(*n);
    }
}

/// Structure-of-arrays evaluation: `r[i], g[i], b[i] = sh.eval([x[i], y[i], z[i]])`, in parallel.
/// Faster than [`eval_batch`] when the caller already keeps normals as separate planes (no
/// interleave/deinterleave), e.g. for a GPU-style pipeline.
///
/// # Panics
/// If the six slices differ in length.
pub fn eval_batch_soa(sh: &ShRgb, normals: [&[f32]; 3], out: [&mut [f32]; 3]) {
    let [x, y, z] = normals;
    let [r, g, b] = out;
    let n = x.len();
    assert!(
        y.len() == n && z.len() == n && r.len() == n && g.len() == n && b.len() == n,
        "eval_batch_soa: slices differ in length"
    );
    let p = Polynomial::new(sh);
    let arch = pulp::Arch::new();
    x.par_chunks(TASK)
        .zip(y.par_chunks(TASK))
        .zip(z.par_chunks(TASK))
        .zip(r.par_chunks_mut(TASK))
        .zip(g.par_chunks_mut(TASK))
        .zip(b.par_chunks_mut(TASK))
        .for_each(|(((((x, y), z), r), g), b)| {
            arch.dispatch(SoaTask {
                p: &p,
                xyz: [x, y, z],
                rgb: [r, g, b],
            })
        });
}

/// One channel's polynomial `k` at `L` normals side by side (fixed trip count and no bounds
/// checks in the body: the loop becomes packed SIMD).
#[inline(always)]
fn poly_lanes<const L: usize>(
    k: &[f32; 10],
    x: &[f32; L],
    y: &[f32; L],
    z: &[f32; L],
    out: &mut [f32; L],
) {
    for i in 0..L {
        let (x, y, z) = (x[i], y[i], z[i]);
        out[i] = k[0]
            + k[1] * x
            + k[2] * y
            + k[3] * z
            + k[4] * (x * y)
            + k[5] * (y * z)
            + k[6] * (x * z)
            + k[7] * (x * x)
            + k[8] * (y * y)
            + k[9] * (z * z);
    }
}

#[inline(always)]
fn poly_slice(k: &[f32; 10], x: &[f32], y: &[f32], z: &[f32], out: &mut [f32]) {
    for (((o, x), y), z) in out.iter_mut().zip(x).zip(y).zip(z) {
        let (x, y, z) = (*x, *y, *z);
        *o = k[0]
            + k[1] * x
            + k[2] * y
            + k[3] * z
            + k[4] * (x * y)
            + k[5] * (y * z)
            + k[6] * (x * z)
            + k[7] * (x * x)
            + k[8] * (y * y)
            + k[9] * (z * z);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_sh() -> ShRgb {
        let mut s = ShRgb::ZERO;
        for (i, c) in s.0.iter_mut().enumerate() {
            *c = [
                0.3 - 0.07 * i as f32,
                0.1 * (i % 3) as f32,
                (i as f32).sin(),
            ];
        }
        s
    }

    fn normals(n: usize) -> Vec<[f32; 3]> {
        (0..n)
            .map(|i| {
                let t = i as f32 * 0.7548;
                let z = 1.0 - 2.0 * ((i as f32 + 0.5) / n as f32);
                let r = (1.0 - z * z).sqrt();
                [r * t.cos(), r * t.sin(), z]
            })
            .collect()
    }

    #[test]
    fn lanes_are_the_one_at_a_time_values() {
        let p = Polynomial::new(&sample_sh());
        for chunk in normals(803).chunks_exact(8) {
            let n: [[f32; 8]; 3] = std::array::from_fn(|k| std::array::from_fn(|l| chunk[l][k]));
            let lanes = p.eval_lanes(&n);
            for (l, nl) in chunk.iter().enumerate() {
                let one = p.eval(*nl);
                for ch in 0..3 {
                    assert_eq!(lanes[ch][l], one[ch], "lane {l}, channel {ch}");
                }
            }
        }
    }

    #[test]
    fn batch_equals_basis_evaluator() {
        let sh = sample_sh();
        // An odd length exercises the partial last block and last task.
        let ns = normals(TASK + BLOCK + 37);
        let mut out = vec![[0.0; 3]; ns.len()];
        eval_batch(&sh, &ns, &mut out);
        for (n, o) in ns.iter().zip(out.iter()) {
            let e = sh.eval(*n);
            for ch in 0..3 {
                assert!((e[ch] - o[ch]).abs() < 1e-5, "{n:?}: {e:?} vs {o:?}");
            }
        }
    }

    #[test]
    fn soa_equals_aos() {
        let sh = sample_sh();
        let ns = normals(3 * BLOCK + 5);
        let mut aos = vec![[0.0; 3]; ns.len()];
        eval_batch(&sh, &ns, &mut aos);
        let planes: Vec<Vec<f32>> = (0..3).map(|c| ns.iter().map(|n| n[c]).collect()).collect();
        let (mut r, mut g, mut b) = (
            vec![0.0; ns.len()],
            vec![0.0; ns.len()],
            vec![0.0; ns.len()],
        );
        eval_batch_soa(
            &sh,
            [&planes[0], &planes[1], &planes[2]],
            [&mut r, &mut g, &mut b],
        );
        for i in 0..ns.len() {
            assert!((aos[i][0] - r[i]).abs() < 1e-6);
            assert!((aos[i][1] - g[i]).abs() < 1e-6);
            assert!((aos[i][2] - b[i]).abs() < 1e-6);
        }
    }
}
