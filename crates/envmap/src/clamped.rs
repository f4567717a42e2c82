//! The dominant light direction as the direction of one distant light under Lambert's law,
//! `I(n) = max(0, n · b)` with `b = ρ s l` (the clamped cosine that eq. 14–16 expand in
//! spherical harmonics; the paper's Â_l are its coefficients), fitted by robust Gauss–Newton.
//!
//! Why not the l = 1 band of a linear fit: over the narrow cone of face normals the constant term
//! and `n_z` are nearly collinear (most face normals have n_z ≈ 0.7–1), so a 4-term fit
//! `a + b · n` trades light toward +z for ambient and back, and it has to bend its plane to
//! follow the pixels in attached shadow, where the true shading is clamped at 0. The clamped
//! model is exact in the shadow: on Extended Yale B (subjects 01–10, face-mesh normals) the
//! median error of the 4-term fit was 18.6° and this fit's 8.7° (docs/notes/estimation.md lists
//! every variant measured).
//!
//! The fit uses luminance (the direction of the brightness), every pixel of the prior that is not
//! saturated — dark ones included, they say where the shadow is — on a deterministic subsample.
//! The model is `a + max(0, n · b)` with a ridge of [`AMBIENT_RIDGE`] × Σw on the ambient `a`:
//! a free `a` is collinear with `n_z` again (measured worse, 11.3° on Yale B), `a` = 0 pulls the
//! direction toward the viewer when there is real ambient light (4.4° on the synthetic test
//! against 2.0° with the ridge).

use crate::normal_eq::cholesky_solve;

/// Rec. 709 luminance weights, as in `direction`.
const LUMA: [f32; 3] = [0.2126, 0.7152, 0.0722];
/// Gauss–Newton steps; the first [`PLAIN_STEPS`] with the prior weights only.
const STEPS: usize = 6;
/// Pixels per block of the Gauss–Newton sums (f32 inside a block, f64 across).
const GN_BLOCK: usize = 64;
/// The robust scale is the median of every this-many-th residual.
const MEDIAN_STRIDE: usize = 4;
const PLAIN_STEPS: usize = 2;
/// Ridge on the ambient term, relative to the sum of the weights (see the module doc).
const AMBIENT_RIDGE: f64 = 0.1;
/// Median absolute deviation of a normal residual is 0.6745 σ.
const MAD_TO_SIGMA: f32 = 1.0 / 0.6745;

/// Options of [`clamped_direction`] (those of the estimate).
pub(crate) struct ClampedOptions {
    pub robust: bool,
    pub tukey_c: f32,
}

/// Sample of pixels in structure-of-arrays form.
#[derive(Default)]
struct Sample {
    n: [Vec<f32>; 3],
    y: Vec<f32>,
    w: Vec<f32>,
    lit: Vec<bool>,
}

/// The pixels of the deterministic subsample (every `k`-th input pixel) that have a prior weight,
/// a usable normal (renormalized) and no saturated or non-finite channel, gathered once for
/// both subsample fits: `usable` marks those the robust map fit takes too (no channel below the
/// dark threshold); the light direction's fit takes them all, dark ones included.
pub(crate) struct Gathered {
    pub n: Vec<[f32; 3]>,
    pub rgb: Vec<[f32; 3]>,
    pub w: Vec<f32>,
    pub usable: Vec<bool>,
}

impl Gathered {
    /// How many entries are `usable`.
    pub fn usable_count(&self) -> usize {
        self.usable.iter().filter(|&&u| u).count()
    }
}

/// Gathers every `k`-th pixel (see [`Gathered`]). One strided walk over the inputs: on a large
/// face every sampled pixel is a cache miss, so walking them once instead of once per fit
/// measured faster.
pub(crate) fn gather(
    rgb: &[[f32; 3]],
    normals: &[[f32; 3]],
    weights: &[f32],
    k: usize,
    (lo, hi): (f32, f32),
) -> Gathered {
    let cap = rgb.len() / k.max(1) + 1;
    let mut g = Gathered {
        n: Vec::with_capacity(cap),
        rgb: Vec::with_capacity(cap),
        w: Vec::with_capacity(cap),
        usable: Vec::with_capacity(cap),
    };
    for i in (0..rgb.len()).step_by(k.max(1)) {
        let (c, n, w) = (rgb[i], normals[i], weights[i]);
        let ok_w = w > 0.0 && w.is_finite();
        let ok_c = c.iter().all(|v| v.is_finite() && *v <= hi);
        if !(ok_w && ok_c) {
            continue;
        }
        let l2 = n[0] * n[0] + n[1] * n[1] + n[2] * n[2];
        if !(0.25..=2.25).contains(&l2) {
            continue;
        }
        let inv = 1.0 / l2.sqrt();
        g.n.push([n[0] * inv, n[1] * inv, n[2] * inv]);
        g.rgb.push(c);
        g.w.push(w);
        g.usable.push(c.iter().all(|v| *v >= lo));
    }
    g
}

fn sample(g: &Gathered) -> Sample {
    let mut s = Sample::default();
    for a in 0..3 {
        s.n[a] = g.n.iter().map(|n| n[a]).collect();
    }
    s.y = g
        .rgb
        .iter()
        .map(|c| LUMA[0] * c[0] + LUMA[1] * c[1] + LUMA[2] * c[2])
        .collect();
    s.w = g.w.clone();
    s.lit = g.usable.clone();
    s
}

/// Solves the 4×4 system `m x = g`; `None` when singular.
fn solve4(m: [[f64; 4]; 4], g: [f64; 4]) -> Option<[f64; 4]> {
    let trace = m[0][0] + m[1][1] + m[2][2] + m[3][3];
    if !(trace > 0.0 && trace.is_finite()) {
        return None;
    }
    let mut m = m;
    for (i, row) in m.iter_mut().enumerate() {
        row[i] += 1e-9 * trace;
    }
    let rhs = g.map(|v| [v, 0.0, 0.0]);
    let x = cholesky_solve(&m, &rhs, 4)?;
    let v = x.map(|r| r[0]);
    v.iter().all(|x| x.is_finite()).then_some(v)
}

fn median(v: &mut [f32]) -> f32 {
    if v.is_empty() {
        return 0.0;
    }
    let mid = v.len() / 2;
    *v.select_nth_unstable_by(mid, |a, b| a.total_cmp(b)).1
}

#[inline]
fn tukey(r: f32, cut: f32) -> f32 {
    let u = r / cut;
    let t = 1.0 - u * u;
    if u.abs() < 1.0 {
        t * t
    } else {
        0.0
    }
}

/// The Gauss–Newton normal equations `Σ w J Jᵀ`, `Σ w J r` of the model `a + max(0, n · b)`
/// (`J = (n·[n · b > 0], 1)`; with `b = None` every pixel counts as lit), as a
/// [`pulp::WithSimd`] operation so the loops are compiled for AVX2 where the CPU has it.
/// Slices are whole [`GN_BLOCK`]s.
struct GaussNewton<'a> {
    n: &'a [Vec<f32>; 3],
    w: &'a [f32],
    r: &'a [f32],
    b: Option<[f32; 3]>,
}

impl pulp::WithSimd for GaussNewton<'_> {
    type Output = ([[f64; 4]; 4], [f64; 4]);
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> Self::Output {
        // Sums: the 10 entries of the symmetric 4×4 matrix, then the 4 of the gradient.
        let mut tot = [[0.0f64; 8]; 14];
        let [nx, ny, nz] = self.n;
        let (lit_all, b) = match self.b {
            Some(b) => (false, b),
            None => (true, [0.0; 3]),
        };
        for blk in 0..self.w.len() / GN_BLOCK {
            let mut acc = [[0.0f32; 8]; 14];
            for c in 0..GN_BLOCK / 8 {
                let o = blk * GN_BLOCK + c * 8;
                for l in 0..8 {
                    let (x, y, z) = (nx[o + l], ny[o + l], nz[o + l]);
                    let lit = lit_all | (x * b[0] + y * b[1] + z * b[2] > 0.0);
                    let w = self.w[o + l];
                    let wl = if lit { w } else { 0.0 };
                    let (wx, wy, wz) = (wl * x, wl * y, wl * z);
                    let r = self.r[o + l];
                    let v = [
                        wx * x,
                        wx * y,
                        wx * z,
                        wx,
                        wy * y,
                        wy * z,
                        wy,
                        wz * z,
                        wz,
                        w,
                        wx * r,
                        wy * r,
                        wz * r,
                        w * r,
                    ];
                    for k in 0..14 {
                        acc[k][l] += v[k];
                    }
                }
            }
            for k in 0..14 {
                for l in 0..8 {
                    tot[k][l] += f64::from(acc[k][l]);
                }
            }
        }
        let t: [f64; 14] = std::array::from_fn(|k| tot[k].iter().sum());
        let m = [
            [t[0], t[1], t[2], t[3]],
            [t[1], t[4], t[5], t[6]],
            [t[2], t[5], t[7], t[8]],
            [t[3], t[6], t[8], t[9]],
        ];
        (m, [t[10], t[11], t[12], t[13]])
    }
}

/// The one distant light with ambient that best explains the face: see [`clamped_direction`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct ClampedFit {
    /// Unit direction toward the light (camera frame).
    pub direction: [f32; 3],
    /// Per channel, the ambient `α` and the light's strength `β` of `α + β · max(0, n · d)`, both
    /// ≥ 0, fitted with `d` = `direction` and the luminance fit's robust weights (dark pixels
    /// included: in attached shadow they say how much ambient there is).
    pub ambient: [f32; 3],
    /// See [`ClampedFit::ambient`].
    pub strength: [f32; 3],
}

/// The distant light that best explains the face's luminance as `a + max(0, n · b)` on the
/// gathered subsample, and then each channel's ambient and strength along its direction; `None`
/// when the pixels do not determine one (too few, or all dark).
pub(crate) fn clamped_direction(gathered: &Gathered, o: &ClampedOptions) -> Option<ClampedFit> {
    let mut s = sample(gathered);
    let len = s.y.len();
    if len < 16 {
        return None;
    }
    // Pad to whole blocks with weight-0 pixels so the loops below have fixed trip counts.
    let padded = len.div_ceil(GN_BLOCK) * GN_BLOCK;
    for v in s.n.iter_mut().chain([&mut s.y, &mut s.w]) {
        v.resize(padded, 0.0);
    }
    s.lit.resize(padded, false);
    let wsum: f64 = s.w.iter().map(|&v| f64::from(v)).sum();
    // Start: least squares of `a + n · b` over the lit pixels (the model without clamping).
    let w_lit: Vec<f32> =
        s.w.iter()
            .zip(&s.lit)
            .map(|(&w, &l)| if l { w } else { 0.0 })
            .collect();
    let (mut m, g) = pulp::Arch::new().dispatch(GaussNewton {
        n: &s.n,
        w: &w_lit,
        r: &s.y,
        b: None,
    });
    m[3][3] += AMBIENT_RIDGE * wsum;
    let mut b = solve4(m, g)?;
    let mean_y = s.y.iter().map(|&v| f64::from(v)).sum::<f64>() / len as f64;
    let mut w = s.w.clone();
    let mut r = vec![0.0f32; padded];
    let mut abs_r = Vec::with_capacity(len);
    let [nx, ny, nz] = &s.n;
    for step in 0..STEPS {
        let bf = b.map(|v| v as f32);
        for i in 0..padded {
            let e = nx[i] * bf[0] + ny[i] * bf[1] + nz[i] * bf[2];
            r[i] = s.y[i] - bf[3] - e.max(0.0);
        }
        let mut wsum = wsum;
        if o.robust && step >= PLAIN_STEPS {
            // Scale from every MEDIAN_STRIDE-th residual: a median needs no more, and it is the
            // costly part of a step otherwise.
            abs_r.clear();
            abs_r.extend(r[..len].iter().step_by(MEDIAN_STRIDE).map(|v| v.abs()));
            let sigma = (median(&mut abs_r) * MAD_TO_SIGMA)
                .max(1e-4 * mean_y as f32)
                .max(1e-7);
            let cut = o.tukey_c * sigma;
            wsum = 0.0;
            for i in 0..padded {
                w[i] = s.w[i] * tukey(r[i], cut);
                wsum += f64::from(w[i]);
            }
        }
        // Gauss–Newton: the Jacobian of a + max(0, n · b) is (n, 1) where lit, (0, 1) in the
        // shadow. The ridge pulls the ambient toward 0 where the pixels cannot tell it from n_z.
        let (mut m, mut g) = pulp::Arch::new().dispatch(GaussNewton {
            n: &s.n,
            w: &w,
            r: &r,
            b: Some([bf[0], bf[1], bf[2]]),
        });
        m[3][3] += AMBIENT_RIDGE * wsum;
        g[3] -= AMBIENT_RIDGE * wsum * b[3];
        let Some(dx) = solve4(m, g) else { break };
        for a in 0..4 {
            b[a] += dx[a];
        }
    }
    let l = (b[0] * b[0] + b[1] * b[1] + b[2] * b[2]).sqrt();
    if !(l > 1e-12 && l.is_finite()) {
        return None;
    }
    let direction = [(b[0] / l) as f32, (b[1] / l) as f32, (b[2] / l) as f32];
    let (ambient, strength) = channels(gathered, &w[..len], direction);
    Some(ClampedFit {
        direction,
        ambient,
        strength,
    })
}

/// Per channel, `α, β ≥ 0` of `α + β · max(0, n · d)` by weighted least squares over the
/// gathered pixels with weights `w`; both 0 when the pixels cannot tell them apart.
fn channels(g: &Gathered, w: &[f32], d: [f32; 3]) -> ([f32; 3], [f32; 3]) {
    let (mut s00, mut s01, mut s11) = (0.0f64, 0.0f64, 0.0f64);
    let mut r0 = [0.0f64; 3];
    let mut r1 = [0.0f64; 3];
    for ((n, c), &w) in g.n.iter().zip(&g.rgb).zip(w) {
        let w = f64::from(w);
        let s = f64::from((n[0] * d[0] + n[1] * d[1] + n[2] * d[2]).max(0.0));
        s00 += w;
        s01 += w * s;
        s11 += w * s * s;
        for k in 0..3 {
            r0[k] += w * f64::from(c[k]);
            r1[k] += w * s * f64::from(c[k]);
        }
    }
    // No ridge here: with the direction given, the ambient and the light's strength are told
    // apart by the attached shadow and the cosine's fall-off (a ridge measured 13.9 % instead of
    // 8.6 % error behind the face on the synthetic side light of the envmap tests).
    let m00 = s00;
    let det = m00 * s11 - s01 * s01;
    let mut ambient = [0.0f32; 3];
    let mut strength = [0.0f32; 3];
    if !(det > 1e-9 * m00 * s11 && det.is_finite()) {
        return (ambient, strength);
    }
    for k in 0..3 {
        let mut a = (r0[k] * s11 - r1[k] * s01) / det;
        let mut b = (r1[k] * m00 - r0[k] * s01) / det;
        if a < 0.0 {
            a = 0.0;
            b = (r1[k] / s11).max(0.0);
        } else if b < 0.0 {
            b = 0.0;
            a = (r0[k] / m00).max(0.0);
        }
        ambient[k] = a as f32;
        strength[k] = b as f32;
    }
    (ambient, strength)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn opts() -> ClampedOptions {
        ClampedOptions {
            robust: true,
            tukey_c: 4.685,
        }
    }

    fn fit(rgb: &[[f32; 3]], normals: &[[f32; 3]], prior: &[f32]) -> Option<[f32; 3]> {
        clamped_direction(&gather(rgb, normals, prior, 1, (0.01, 0.98)), &opts())
            .map(|f| f.direction)
    }

    /// Normals of a hemisphere cap (n_z ≥ 0.3), as a face's cover the front.
    fn cap() -> Vec<[f32; 3]> {
        let mut out = Vec::new();
        for i in 0..120 {
            for j in 0..120 {
                let (x, y) = (i as f32 / 60.0 - 0.995, j as f32 / 60.0 - 0.995);
                let r2 = x * x + y * y;
                if r2 < 0.91 {
                    out.push([x, y, (1.0 - r2).sqrt()]);
                }
            }
        }
        out
    }

    fn angle(a: [f32; 3], b: [f32; 3]) -> f32 {
        (a[0] * b[0] + a[1] * b[1] + a[2] * b[2])
            .clamp(-1.0, 1.0)
            .acos()
            .to_degrees()
    }

    #[test]
    fn recovers_a_point_light_with_attached_shadow_and_ambient() {
        let normals = cap();
        let prior = vec![1.0; normals.len()];
        for (az, el, amb) in [
            (0.0f32, 0.0f32, 0.0f32),
            (70.0, 0.0, 0.0),
            (-45.0, 30.0, 0.05),
        ] {
            let (a, e) = (az.to_radians(), el.to_radians());
            let d = [a.sin() * e.cos(), e.sin(), a.cos() * e.cos()];
            let rgb: Vec<[f32; 3]> = normals
                .iter()
                .map(|n| {
                    let s = amb + 0.8 * (n[0] * d[0] + n[1] * d[1] + n[2] * d[2]).max(0.0);
                    [s; 3]
                })
                .collect();
            let got = fit(&rgb, &normals, &prior).expect("a direction");
            let err = angle(got, d);
            eprintln!("az {az} el {el} ambient {amb}: {err}°");
            // The ridge on the ambient term biases a little toward +z when there is ambient.
            let tol = if amb > 0.0 { 2.5 } else { 0.1 };
            assert!(err < tol, "az {az} el {el} ambient {amb}: error {err}°");
        }
    }

    #[test]
    fn all_black_gives_none() {
        let normals = cap();
        let prior = vec![1.0; normals.len()];
        let rgb = vec![[0.0f32; 3]; normals.len()];
        assert!(fit(&rgb, &normals, &prior).is_none());
    }
}
