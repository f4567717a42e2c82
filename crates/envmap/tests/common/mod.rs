//! Synthetic ground truth for the estimation (eq. 16–18) and the ratio image (eq. 8, 13): an
//! analytic face-like height field with exact normals and an albedo that is a constant colour times
//! (1 + high-frequency texture), the paper's assumption of eq. 17–18.
//!
//! Shared by the tests of relight-envmap and relight-ratio (included by path).
#![allow(dead_code, clippy::needless_range_loop)]

use relight_sh::{basis, ShRgb, SH_COUNT};

/// A rendered synthetic face over an `n × n` window, row-major, row 0 at the top (y up).
pub struct Face {
    pub n: usize,
    pub normals: Vec<[f32; 3]>,
    pub albedo: Vec<[f32; 3]>,
    /// Soft mask in [0, 1] (1 inside, a smooth fall-off over the rim, 0 outside).
    pub mask: Vec<f32>,
}

fn height(u: f64, v: f64) -> f64 {
    // An ellipsoid slightly wider than the mask, so rim normals reach about 75° from the camera,
    // plus a nose, two eye sockets and a chin: normals that do not span a clean hemisphere.
    let (a, b, c) = (0.86, 1.06, 0.75);
    let q = 1.0 - (u / a).powi(2) - (v / b).powi(2);
    let base = c * q.max(1e-6).sqrt();
    let nose = 0.22 * (-(u * u / 0.012 + (v + 0.02).powi(2) / 0.08)).exp();
    let eyes = -0.07
        * ((-((u - 0.32).powi(2) + (v - 0.22).powi(2)) / 0.012).exp()
            + (-((u + 0.32).powi(2) + (v - 0.22).powi(2)) / 0.012).exp());
    let chin = 0.05 * (-(u * u / 0.05 + (v + 0.75).powi(2) / 0.02)).exp();
    base + nose + eyes + chin
}

/// Ellipse "radius" of (u, v): < 1 inside the face.
fn rim(u: f64, v: f64) -> f64 {
    ((u / 0.8).powi(2) + (v / 1.0).powi(2)).sqrt()
}

/// Zero-mean high-frequency texture in [-1, 1] (pores and freckles: no low-order content).
pub fn texture(u: f64, v: f64) -> f64 {
    let a = (2.0 * std::f64::consts::PI * 23.0 * u).sin()
        * (2.0 * std::f64::consts::PI * 19.0 * v).sin();
    let b = (2.0 * std::f64::consts::PI * (31.0 * u + 29.0 * v)).sin();
    0.6 * a + 0.4 * b
}

/// The synthetic face at `n × n` pixels; `tex` scales the texture (0 = constant albedo).
pub fn face(n: usize, tex: f64) -> Face {
    let base = [0.78, 0.57, 0.46];
    let mut normals = Vec::with_capacity(n * n);
    let mut albedo = Vec::with_capacity(n * n);
    let mut mask = Vec::with_capacity(n * n);
    let h = 1e-5;
    for r in 0..n {
        for c in 0..n {
            let u = -1.0 + 2.0 * (c as f64 + 0.5) / n as f64;
            let v = 1.0 - 2.0 * (r as f64 + 0.5) / n as f64;
            let hu = (height(u + h, v) - height(u - h, v)) / (2.0 * h);
            let hv = (height(u, v + h) - height(u, v - h)) / (2.0 * h);
            let len = (hu * hu + hv * hv + 1.0).sqrt();
            let e = rim(u, v);
            let m = if e < 0.94 {
                1.0
            } else if e < 1.0 {
                let t = (1.0 - e) / 0.06;
                t * t * (3.0 - 2.0 * t)
            } else {
                0.0
            };
            if e < 1.0 {
                normals.push([(-hu / len) as f32, (-hv / len) as f32, (1.0 / len) as f32]);
            } else {
                normals.push([0.0, 0.0, 1.0]);
            }
            let t = 1.0 + tex * texture(u, v);
            albedo.push(base.map(|b| (b * t) as f32));
            mask.push(m as f32);
        }
    }
    Face {
        n,
        normals,
        albedo,
        mask,
    }
}

/// The irradiance map (SH coefficients) of a directional light of colour `rgb` from unit `d`
/// (Ramamoorthi & Hanrahan: c_lm = Â_l · Y_lm(d), Â = π, 2π/3, π/4).
pub fn directional(d: [f32; 3], rgb: [f32; 3]) -> ShRgb {
    let a = [
        std::f32::consts::PI,
        2.0 * std::f32::consts::PI / 3.0,
        std::f32::consts::PI / 4.0,
    ];
    let y = basis(d);
    let mut out = ShRgb::ZERO;
    for i in 0..SH_COUNT {
        let band = if i == 0 {
            0
        } else if i < 4 {
            1
        } else {
            2
        };
        for ch in 0..3 {
            out.0[i][ch] = a[band] * y[i] * rgb[ch];
        }
    }
    out
}

/// A uniform ambient light of radiance `rgb` (irradiance π·rgb everywhere).
pub fn ambient(rgb: [f32; 3]) -> ShRgb {
    let mut out = ShRgb::ZERO;
    for ch in 0..3 {
        out.0[0][ch] = std::f32::consts::PI * rgb[ch] / relight_sh::basis::C00;
    }
    out
}

pub fn unit(v: [f32; 3]) -> [f32; 3] {
    let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    [v[0] / l, v[1] / l, v[2] / l]
}

/// Renders `albedo · irradiance(n)` (the irradiance given as SH coefficients).
pub fn render_sh(face: &Face, irr: &ShRgb) -> Vec<[f32; 3]> {
    face.normals
        .iter()
        .zip(face.albedo.iter())
        .map(|(&n, a)| {
            let e = irr.eval(n);
            [a[0] * e[0], a[1] * e[1], a[2] * e[2]]
        })
        .collect()
}

/// Radiance environment map of an albedo-`rho` surface under irradiance `irr` (eq. 16).
pub fn radiance(irr: &ShRgb, rho: [f32; 3]) -> ShRgb {
    irr.scale_rgb(rho)
}

/// The face's constant albedo colour (the ρ₀₀ of eq. 17).
pub const BASE_ALBEDO: [f32; 3] = [0.78, 0.57, 0.46];

/// Largest coefficient error relative to the per-channel coefficient norm of the truth.
pub fn coeff_error(est: &ShRgb, truth: &ShRgb) -> f32 {
    let mut worst = 0.0f32;
    for ch in 0..3 {
        let norm = (0..SH_COUNT)
            .map(|i| truth.0[i][ch] * truth.0[i][ch])
            .sum::<f32>()
            .sqrt();
        for i in 0..SH_COUNT {
            worst = worst.max((est.0[i][ch] - truth.0[i][ch]).abs() / norm);
        }
    }
    worst
}

/// PSNR (dB, peak 1.0) of `a` against `b` over pixels with mask > 0.5, all three channels.
pub fn psnr(a: &[[f32; 3]], b: &[[f32; 3]], mask: &[f32]) -> f64 {
    let mut se = 0.0f64;
    let mut n = 0usize;
    for ((x, y), &m) in a.iter().zip(b).zip(mask) {
        if m > 0.5 {
            for ch in 0..3 {
                let d = f64::from(x[ch] - y[ch]);
                se += d * d;
            }
            n += 3;
        }
    }
    let mse = se / n.max(1) as f64;
    10.0 * (1.0 / mse.max(1e-30)).log10()
}
