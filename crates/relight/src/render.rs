//! The second half of the pipeline: every face relit by the ratio image (eq. 8 and 13) in linear
//! light, blended through its soft mask, with the low-dynamic-range repair of §5.1 where the
//! ratio would amplify quantization noise or clipping; and the lit spheres that show a lighting
//! before and after (the insets of the paper's Fig. 5).

use relight_repair::RepairMode;
use relight_sh::ShRgb;

use crate::{Error, FaceAnalysis, LinearImage, LoadedPhoto, Result};

/// One face and the map it is relit toward.
#[derive(Clone, Copy, Debug)]
pub struct RelightJob<'a> {
    /// The analyzed face (its geometry and estimated map E).
    pub analysis: &'a FaceAnalysis,
    /// The target map E′.
    pub target: ShRgb,
}

/// Options of [`relight`].
#[derive(Clone, Debug, Default)]
pub struct RelightOptions {
    /// The §5.1 repair: `Auto` repairs when outliers cover a meaningful part of the face
    /// ([`RelightOptions::auto_rule`]).
    pub repair: RepairMode,
    /// When `Auto` repairs.
    pub auto_rule: relight_repair::AutoRule,
    /// Outlier detection thresholds.
    pub outliers: relight_repair::OutlierOptions,
    /// Texture synthesis parameters (seeded: deterministic).
    pub synthesis: relight_repair::RepairOptions,
    /// The ratio's guard and limits.
    pub ratio: relight_relit::RatioOptions,
}

/// What happened to one face.
#[derive(Clone, Debug, PartialEq)]
pub struct RelitFace {
    /// The face's number in the photo.
    pub index: usize,
    /// What the §5.1 repair found and did.
    pub repair: relight_repair::RepairReport,
}

/// The relit photo: linear pixels (the input's outside the faces), and a report per face.
#[derive(Clone, Debug)]
pub struct Relit {
    /// The relit photo, linear, the input's size.
    pub image: LinearImage,
    /// One entry per job, in order.
    pub faces: Vec<RelitFace>,
}

/// Relights every face of `photo` toward its target (eq. 8/13): I′ = I · E′(n)/E(n) inside each
/// face's window, blended by its soft mask, I + m · (I′ − I); where outliers call for it,
/// repaired first (§5.1). Faces are processed in order on the same image, so overlapping faces
/// compose. Pixels outside every mask keep their exact input values.
pub fn relight(photo: &LoadedPhoto, jobs: &[RelightJob<'_>], opts: &RelightOptions) -> Result<Relit> {
    let mut image = photo.linear.clone();
    let mut faces = Vec::with_capacity(jobs.len());
    let quant = crate::io::quantization(photo);
    for job in jobs {
        faces.push(relight_face(&mut image, job, opts, quant)?);
    }
    Ok(Relit { image, faces })
}

fn relight_face(
    image: &mut LinearImage,
    job: &RelightJob<'_>,
    opts: &RelightOptions,
    quant: relight_repair::Quantization,
) -> Result<RelitFace> {
    let a = job.analysis;
    let maps = &a.maps;
    let win = maps.window;
    let (w, h) = (win.width as usize, win.height as usize);
    let stride = image.width as usize;
    let old = &a.estimate.sh;
    let err = |e: &dyn std::fmt::Display| Error::Relight(e.to_string());
    let ratio = relight_relit::ratio_image((w, h), &maps.normals, old, &job.target, &opts.ratio)
        .map_err(|e| err(&e))?;
    if opts.repair == RepairMode::Off {
        relight_relit::apply_ratio(&mut image.data, stride, (win.x0 as usize, win.y0 as usize, w, h), &ratio, &maps.mask)
            .map_err(|e| err(&e))?;
        return Ok(RelitFace { index: a.index, repair: relight_repair::RepairReport::default() });
    }
    let (original, _, _) = crate::analyze::face_samples(image, maps);
    let mut relit: Vec<[f32; 3]> = original
        .iter()
        .zip(&ratio)
        .map(|(p, r)| [p[0] * r[0], p[1] * r[1], p[2] * r[2]])
        .collect();
    let shading: Vec<[f32; 3]> = maps.normals.iter().map(|&n| old.eval(n)).collect();
    let outcome = {
        let input = relight_repair::RepairInput::new(
            w, h, &original, &relit, &ratio, &shading, &maps.mask, &maps.region,
        )
        .with_robust_weights(&a.estimate.weights)
        .with_quantization(quant);
        relight_repair::run(&input, opts.repair, &opts.outliers, &opts.synthesis, &opts.auto_rule)
            .map_err(|e| err(&e))?
    };
    outcome.repaired.apply(&mut relit);
    // Blend through the soft mask: I + m (I′ − I); m ≤ 0 leaves the pixel bit for bit.
    for row in 0..h {
        let y = win.y0 as usize + row;
        for col in 0..w {
            let i = row * w + col;
            let m = maps.mask[i];
            if m <= 0.0 || !relit[i].iter().all(|v| v.is_finite()) {
                continue;
            }
            let m = m.min(1.0);
            let px = &mut image.data[y * stride + win.x0 as usize + col];
            for ch in 0..3 {
                px[ch] += m * (relit[i][ch] - px[ch]);
            }
        }
    }
    Ok(RelitFace { index: a.index, repair: outcome.report })
}

/// Lit spheres side by side: one row per pair, `before | after`, each `size` pixels, sRGB, on
/// a dark grey background. Each row shares one exposure (its brightest sphere's 99th
/// percentile maps to 0.9) so before and after compare.
pub fn sphere_sheet(pairs: &[(ShRgb, ShRgb)], size: u32) -> image::RgbImage {
    let size = size.max(16);
    let rows = pairs.len().max(1) as u32;
    let mut img = image::RgbImage::from_pixel(2 * size, rows * size, image::Rgb([32, 32, 32]));
    for (row, (a, b)) in pairs.iter().enumerate() {
        let (va, vb) = (sphere_values(a, size), sphere_values(b, size));
        let mut all: Vec<f32> = va.iter().chain(&vb).flatten().flat_map(|p| p.iter().copied()).collect();
        all.sort_by(|x, y| x.total_cmp(y));
        let p99 = all.get(all.len() * 99 / 100).copied().unwrap_or(1.0).max(1e-6);
        let exposure = 0.9 / p99;
        for (col, vals) in [va, vb].iter().enumerate() {
            for (i, v) in vals.iter().enumerate() {
                if let Some(p) = v {
                    let (x, y) = (i as u32 % size, i as u32 / size);
                    let px = p.map(|c| srgb8(c * exposure));
                    img.put_pixel(col as u32 * size + x, row as u32 * size + y, image::Rgb(px));
                }
            }
        }
    }
    img
}

/// The map at each pixel of a sphere seen from the viewer (`None` off the sphere).
fn sphere_values(sh: &ShRgb, size: u32) -> Vec<Option<[f32; 3]>> {
    let r = size as f32 * 0.45;
    let c = size as f32 / 2.0;
    (0..size * size)
        .map(|i| {
            let x = ((i % size) as f32 + 0.5 - c) / r;
            let y = (c - ((i / size) as f32 + 0.5)) / r;
            let d = x * x + y * y;
            (d <= 1.0).then(|| sh.eval([x, y, (1.0 - d).sqrt()]).map(|v| v.max(0.0)))
        })
        .collect()
}

fn srgb8(l: f32) -> u8 {
    let l = l.clamp(0.0, 1.0);
    let v = if l <= 0.003_130_8 { 12.92 * l } else { 1.055 * l.powf(1.0 / 2.4) - 0.055 };
    (v * 255.0 + 0.5) as u8
}
