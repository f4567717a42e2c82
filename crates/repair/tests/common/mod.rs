//! Shared by the tests and benches: a synthetic face with exact normals and a skin-like albedo
//! rendered under known directional lights, 8-bit sRGB
//! quantization, the ratio relighting of eq. 13, and the error measures (PSNR, CIEDE2000).
#![allow(dead_code)]
// Pixel-index loops read clearer than iterator chains over several parallel buffers.
#![allow(clippy::needless_range_loop)]

use relight_repair::{srgb_decode, srgb_encode, RepairInput};

/// A distant directional light plus a constant ambient term: irradiance
/// `E(n) = colour · max(n · dir, 0) + ambient` (eq. 1 for a point light and a uniform sky),
/// exact — not band-limited — so shadows are as hard as in a photo.
#[derive(Clone, Copy, Debug)]
pub struct Light {
    pub dir: [f32; 3],
    pub colour: [f32; 3],
    pub ambient: [f32; 3],
}

/// A light from `dir` (normalized here).
pub fn light(dir: [f32; 3], colour: [f32; 3], ambient: [f32; 3]) -> Light {
    let l = (dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]).sqrt();
    Light {
        dir: [dir[0] / l, dir[1] / l, dir[2] / l],
        colour,
        ambient,
    }
}

impl Light {
    /// Irradiance at unit normal `n`.
    pub fn eval(&self, n: [f32; 3]) -> [f32; 3] {
        let t = (n[0] * self.dir[0] + n[1] * self.dir[1] + n[2] * self.dir[2]).max(0.0);
        [0, 1, 2].map(|c| self.colour[c] * t + self.ambient[c])
    }
}

fn hash(x: i64, y: i64, s: u64) -> f32 {
    let mut h = (x as u64)
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add((y as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F))
        ^ s.wrapping_mul(0x1656_67B1_9E37_79F9);
    h ^= h >> 29;
    h = h.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    h ^= h >> 32;
    (h >> 40) as f32 / (1u64 << 24) as f32
}

/// Smooth value noise in [0, 1) with the given period in pixels.
fn value_noise(x: f32, y: f32, period: f32, s: u64) -> f32 {
    let (fx, fy) = (x / period, y / period);
    let (ix, iy) = (fx.floor() as i64, fy.floor() as i64);
    let (tx, ty) = (fx - ix as f32, fy - iy as f32);
    let (sx, sy) = (tx * tx * (3.0 - 2.0 * tx), ty * ty * (3.0 - 2.0 * ty));
    let a = hash(ix, iy, s);
    let b = hash(ix + 1, iy, s);
    let c = hash(ix, iy + 1, s);
    let d = hash(ix + 1, iy + 1, s);
    (a + (b - a) * sx) + ((c + (d - c) * sx) - (a + (b - a) * sx)) * sy
}

/// A synthetic face window with everything the repair and its evaluation need.
pub struct Scene {
    pub w: usize,
    pub h: usize,
    pub normals: Vec<[f32; 3]>,
    pub albedo: Vec<[f32; 3]>,
    pub mask: Vec<f32>,
    pub region: Vec<u8>,
}

/// Mean skin albedo of the scene (what an estimation folds into the radiance map).
pub const SKIN_ALBEDO: [f32; 3] = [0.62, 0.43, 0.34];

/// A face-like surface: an ellipsoid with a nose and brow ridge (exact normals), a skin albedo
/// with multi-octave texture, pores and blotches; two eyes labelled as non-skin.
pub fn face(w: usize, h: usize, grey: bool) -> Scene {
    let n = w * h;
    let mut normals = vec![[0.0, 0.0, 1.0]; n];
    let mut albedo = vec![[0.0; 3]; n];
    let mut mask = vec![0.0; n];
    let mut region = vec![0u8; n];
    let (cx, cy) = (w as f32 * 0.5, h as f32 * 0.5);
    let (ax, ay) = (w as f32 * 0.42, h as f32 * 0.47);
    let depth = w as f32 * 0.38;
    let height = |x: f32, y: f32| -> Option<f32> {
        // x right, y up, in pixels from the centre.
        let (u, v) = (x / ax, y / ay);
        let q = 1.0 - u * u - v * v;
        if q <= 0.0 {
            return None;
        }
        let nose = 0.16 * depth * (-(u * u / 0.012 + (v + 0.05) * (v + 0.05) / 0.06)).exp();
        let brow = 0.05
            * depth
            * (-((v - 0.25) * (v - 0.25) / 0.004)).exp()
            * (1.0 - u * u * 4.0).max(0.0);
        Some(depth * q.sqrt() + nose + brow)
    };
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let (px, py) = (x as f32 + 0.5 - cx, cy - (y as f32 + 0.5));
            let (u, v) = (px / ax, py / ay);
            let r2 = u * u + v * v;
            if r2 >= 0.93 {
                continue;
            }
            let (Some(zc), Some(zx), Some(zy)) =
                (height(px, py), height(px + 0.5, py), height(px, py + 0.5))
            else {
                continue;
            };
            let (gx, gy) = ((zx - zc) / 0.5, (zy - zc) / 0.5);
            let l = (gx * gx + gy * gy + 1.0).sqrt();
            normals[i] = [-gx / l, -gy / l, 1.0 / l];
            mask[i] = ((0.93 - r2) / 0.05).min(1.0);
            let eye = |ex: f32| ((u - ex) / 0.16).powi(2) + ((v - 0.12) / 0.07).powi(2) < 1.0;
            region[i] = if eye(-0.38) || eye(0.38) { 2 } else { 1 };
            let (fx, fy) = (x as f32, y as f32);
            let t = 0.5 * (value_noise(fx, fy, 2.5, 1) - 0.5)
                + 0.35 * (value_noise(fx, fy, 6.0, 2) - 0.5)
                + 0.3 * (value_noise(fx, fy, 15.0, 3) - 0.5);
            let blotch = value_noise(fx, fy, 9.0, 4) - 0.5;
            let pore = if hash(x as i64, y as i64, 5) < 0.02 {
                -0.2
            } else {
                0.0
            };
            let k = 1.0 + 0.45 * t + pore;
            albedo[i] = if grey {
                let g = 0.45 * k;
                [g, g, g]
            } else {
                [
                    SKIN_ALBEDO[0] * (k + 0.08 * blotch),
                    SKIN_ALBEDO[1] * (k - 0.05 * blotch),
                    SKIN_ALBEDO[2] * (k - 0.04 * blotch),
                ]
            };
            if region[i] == 2 {
                albedo[i] = [0.08, 0.06, 0.05];
            }
        }
    }
    Scene {
        w,
        h,
        normals,
        albedo,
        mask,
        region,
    }
}

/// 8-bit sRGB quantization: encode, round to a code value, decode.
pub fn quantize8(v: f32) -> f32 {
    srgb_decode((srgb_encode(v) * 255.0).round() / 255.0)
}

/// The images of one relighting experiment.
pub struct Experiment {
    pub original: Vec<[f32; 3]>,
    pub exact_relit: Vec<[f32; 3]>,
    pub relit: Vec<[f32; 3]>,
    pub ratio: Vec<[f32; 3]>,
    pub shading: Vec<[f32; 3]>,
    /// The fitted new radiance map at each pixel, `E′(n)`.
    pub new_shading: Vec<[f32; 3]>,
    /// The exact (unquantized) photo, for defining the affected region.
    pub exact: Vec<[f32; 3]>,
}

/// Renders the scene under `old` (quantized to 8 bits), relights it to `new` with the ratio of
/// eq. 13, and renders the exact answer under `new`. `fitted_albedo` is the mean albedo the
/// estimation folds into the radiance maps.
pub fn experiment(s: &Scene, old: &Light, new: &Light, fitted_albedo: [f32; 3]) -> Experiment {
    let n = s.w * s.h;
    let mut e = Experiment {
        original: vec![[0.0; 3]; n],
        exact_relit: vec![[0.0; 3]; n],
        relit: vec![[0.0; 3]; n],
        ratio: vec![[1.0; 3]; n],
        shading: vec![[0.0; 3]; n],
        new_shading: vec![[0.0; 3]; n],
        exact: vec![[0.0; 3]; n],
    };
    for i in 0..n {
        let nrm = s.normals[i];
        let eo = old.eval(nrm);
        let en = new.eval(nrm);
        for c in 0..3 {
            let eo_c = eo[c].max(0.0);
            let en_c = en[c].max(0.0);
            let exact = (s.albedo[i][c] * eo_c).min(1.0);
            e.exact[i][c] = exact;
            e.original[i][c] = quantize8(exact);
            e.exact_relit[i][c] = s.albedo[i][c] * en_c;
            e.shading[i][c] = fitted_albedo[c] * eo_c;
            e.new_shading[i][c] = fitted_albedo[c] * en_c;
            // As a ratio image does: the old shading floored so the ratio stays finite.
            e.ratio[i][c] = en_c / eo_c.max(1e-4);
            e.relit[i][c] = e.original[i][c] * e.ratio[i][c];
        }
    }
    e
}

/// The repair's input for experiment `ex` on `scene` (no fitted new radiance map, no robust
/// weights, 8-bit sRGB).
pub fn repair_input<'a>(scene: &'a Scene, ex: &'a Experiment) -> RepairInput<'a> {
    RepairInput::new(
        scene.w,
        scene.h,
        &ex.original,
        &ex.relit,
        &ex.ratio,
        &ex.shading,
        &scene.mask,
        &scene.region,
    )
}

/// PSNR in dB of sRGB-encoded values (clamped to [0, 1], peak 1) over the pixels `sel`
/// (the library's measure, `relight_repair::metrics::psnr_srgb`).
pub fn psnr(a: &[[f32; 3]], b: &[[f32; 3]], sel: &[usize]) -> f64 {
    relight_repair::metrics::psnr_srgb(a, b, sel).expect("a non-empty selection inside the images")
}

/// Mean CIEDE2000 colour difference (D65 CIELAB of linear sRGB, clamped to [0, 1]) over `sel`
/// (`relight_repair::metrics::mean_delta_e2000`).
pub fn mean_delta_e(a: &[[f32; 3]], b: &[[f32; 3]], sel: &[usize]) -> f64 {
    relight_repair::metrics::mean_delta_e2000(a, b, sel)
        .expect("a non-empty selection inside the images")
}

/// Writes a row of RGB panels (linear values, sRGB-encoded) as a PNG, for looking at results.
pub fn save_sheet(path: &std::path::Path, w: usize, h: usize, panels: &[&[[f32; 3]]]) {
    let mut img = image::RgbImage::new((w * panels.len()) as u32, h as u32);
    for (k, p) in panels.iter().enumerate() {
        for y in 0..h {
            for x in 0..w {
                let v = p[y * w + x];
                let px =
                    [0, 1, 2].map(|c| (srgb_encode(v[c]) * 255.0).round().clamp(0.0, 255.0) as u8);
                img.put_pixel((k * w + x) as u32, y as u32, image::Rgb(px));
            }
        }
    }
    img.save(path).unwrap();
}

/// 99th percentile over `sel` of the largest channel error, in 8-bit sRGB code values.
pub fn p99_error(a: &[[f32; 3]], b: &[[f32; 3]], sel: &[usize]) -> f64 {
    let mut e: Vec<f32> = sel
        .iter()
        .map(|&i| {
            (0..3)
                .map(|c| (srgb_encode(a[i][c]) - srgb_encode(b[i][c])).abs() * 255.0)
                .fold(0.0, f32::max)
        })
        .collect();
    e.sort_by(|x, y| x.total_cmp(y));
    e[(e.len() * 99 / 100).min(e.len() - 1)] as f64
}
