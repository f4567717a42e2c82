//! Before/after sheets of the §5.1 repair on real photos (the evidence of issue 4 (b)).
//!
//! `cargo run --release -p relight-repair --example sheets -- SHARED_DIR OUT_DIR [yale|astronaut|all]`
//!
//! Geometry: the face pipeline is not used here; each face is an ellipsoid fitted by hand to the
//! face box (camera-frame normals of `(x/a)² + (y/b)² + (z/c)² = 1`), as the issue allows. The
//! radiance maps are 9-term least-squares fits (eq. 16) over the ellipse, so the ratio image of
//! eq. 13 is what the pipeline would compute with that geometry.
//!
//! * **astronaut** (committable): `data/faces/astronaut.png` with its blue channel darkened by
//!   a blue light from the face's left (× `0.01 + 0.99 · clamp(0.3 − 1.1 n_x, 0, 1)`, i.e.
//!   ×0.01 where the normal turns right) and re-quantized to 8-bit
//!   sRGB — a face whose blue channel is almost empty on one side, the paper's Fig. 2 — relit
//!   to the lighting fitted to the undarkened photo, which is then the reference.
//! * **yale** (not committable; write it outside docs/): Yale B subject 01 lit from 70° to its
//!   right (crushed shadows on the image's right) relit to the lighting fitted to its frontal
//!   photo, which is the reference.
//!
//! Each sheet is, left to right: input | relit without repair | relit with repair |
//! outliers (blue = too dark, red = saturated, green = not Lambertian, grey = dilation) |
//! reference. The example prints PSNR / mean ΔE2000 of both results against the reference over
//! the repaired pixels.
// Pixel-index loops read clearer than iterator chains over several parallel buffers.
#![allow(clippy::needless_range_loop)]

use std::path::{Path, PathBuf};

use palette::color_difference::Ciede2000;
use palette::{FromColor, Lab, LinSrgb};
use relight_repair::{
    run, srgb_decode, srgb_encode, AutoRule, OutlierOptions, RepairInput, RepairMode,
    RepairOptions, SKIN,
};
use relight_sh::{basis, ShRgb, SH_COUNT};

struct Photo {
    w: usize,
    h: usize,
    px: Vec<[f32; 3]>,
}

fn load(path: &Path) -> Photo {
    let img = image::open(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()))
        .to_rgb8();
    let (w, h) = (img.width() as usize, img.height() as usize);
    let px = img
        .pixels()
        .map(|p| [0, 1, 2].map(|c| srgb_decode(p[c] as f32 / 255.0)))
        .collect();
    Photo { w, h, px }
}

fn quantize8(v: f32) -> f32 {
    srgb_decode((srgb_encode(v) * 255.0).round() / 255.0)
}

/// A face window with ellipsoid geometry.
struct Window {
    x0: usize,
    y0: usize,
    w: usize,
    h: usize,
    normals: Vec<[f32; 3]>,
    mask: Vec<f32>,
}

fn ellipsoid(cx: f32, cy: f32, a: f32, b: f32, photo: &Photo) -> Window {
    let x0 = (cx - a * 1.05).max(0.0) as usize;
    let y0 = (cy - b * 1.05).max(0.0) as usize;
    let x1 = ((cx + a * 1.05) as usize).min(photo.w);
    let y1 = ((cy + b * 1.05) as usize).min(photo.h);
    let (w, h) = (x1 - x0, y1 - y0);
    let c = a;
    let mut normals = vec![[0.0, 0.0, 1.0]; w * h];
    let mut mask = vec![0.0; w * h];
    for y in 0..h {
        for x in 0..w {
            let u = ((x + x0) as f32 + 0.5 - cx) / a;
            let v = (cy - ((y + y0) as f32 + 0.5)) / b;
            let r2 = u * u + v * v;
            if r2 >= 0.95 {
                continue;
            }
            let n = [u / a, v / b, (1.0 - r2).sqrt() / c];
            let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            normals[y * w + x] = [n[0] / l, n[1] / l, n[2] / l];
            mask[y * w + x] = ((0.95 - r2) / 0.1).clamp(0.0, 1.0);
        }
    }
    Window {
        x0,
        y0,
        w,
        h,
        normals,
        mask,
    }
}

fn crop(p: &Photo, win: &Window) -> Vec<[f32; 3]> {
    let mut out = Vec::with_capacity(win.w * win.h);
    for y in 0..win.h {
        for x in 0..win.w {
            out.push(p.px[(y + win.y0) * p.w + x + win.x0]);
        }
    }
    out
}

/// Least-squares 9-term radiance map (eq. 16) over the pixels with mask ≥ 0.9 and no clipped
/// channel — the fit an estimation would make, without its robust reweighting.
fn fit(px: &[[f32; 3]], win: &Window) -> ShRgb {
    let mut ata = [[0.0f64; SH_COUNT]; SH_COUNT];
    let mut atb = [[0.0f64; 3]; SH_COUNT];
    for i in 0..px.len() {
        if win.mask[i] < 0.9 || px[i].iter().any(|&v| v >= 0.99) {
            continue;
        }
        let y = basis(win.normals[i]);
        for r in 0..SH_COUNT {
            for c in 0..SH_COUNT {
                ata[r][c] += (y[r] * y[c]) as f64;
            }
            for ch in 0..3 {
                atb[r][ch] += (y[r] * px[i][ch]) as f64;
            }
        }
    }
    // Gauss-Jordan with a whisper of ridge: the ellipsoid's normals face the camera, so the
    // back-facing terms are barely constrained.
    let mut m = ata;
    for (r, row) in m.iter_mut().enumerate() {
        row[r] += 1e-6 * (1.0 + row[r]);
    }
    let mut b = atb;
    for col in 0..SH_COUNT {
        let piv = (col..SH_COUNT)
            .max_by(|&i, &j| m[i][col].abs().total_cmp(&m[j][col].abs()))
            .unwrap();
        m.swap(col, piv);
        b.swap(col, piv);
        let d = m[col][col];
        for c in 0..SH_COUNT {
            m[col][c] /= d;
        }
        for ch in 0..3 {
            b[col][ch] /= d;
        }
        for r in 0..SH_COUNT {
            if r != col {
                let f = m[r][col];
                for c in 0..SH_COUNT {
                    m[r][c] -= f * m[col][c];
                }
                for ch in 0..3 {
                    b[r][ch] -= f * b[col][ch];
                }
            }
        }
    }
    let mut sh = ShRgb::ZERO;
    for r in 0..SH_COUNT {
        for ch in 0..3 {
            sh.0[r][ch] = b[r][ch] as f32;
        }
    }
    sh
}

fn save(path: &Path, w: usize, h: usize, panels: &[&[[f32; 3]]], scale: usize) {
    let mut img = image::RgbImage::new((w * panels.len() * scale) as u32, (h * scale) as u32);
    for (k, p) in panels.iter().enumerate() {
        for y in 0..h * scale {
            for x in 0..w * scale {
                let v = p[(y / scale) * w + x / scale];
                let px =
                    [0, 1, 2].map(|c| (srgb_encode(v[c]) * 255.0).round().clamp(0.0, 255.0) as u8);
                img.put_pixel((k * w * scale + x) as u32, y as u32, image::Rgb(px));
            }
        }
    }
    img.save(path)
        .unwrap_or_else(|e| panic!("cannot write {}: {e}", path.display()));
    println!("wrote {}", path.display());
}

fn metrics(a: &[[f32; 3]], b: &[[f32; 3]], sel: &[usize]) -> (f64, f64) {
    let mut se = 0.0f64;
    let mut de = 0.0f64;
    let lab = |p: [f32; 3]| {
        Lab::<palette::white_point::D65, f32>::from_color(LinSrgb::new(
            p[0].clamp(0.0, 1.0),
            p[1].clamp(0.0, 1.0),
            p[2].clamp(0.0, 1.0),
        ))
    };
    for &i in sel {
        for c in 0..3 {
            let d = (srgb_encode(a[i][c]) - srgb_encode(b[i][c])) as f64;
            se += d * d;
        }
        de += lab(a[i]).difference(lab(b[i])) as f64;
    }
    let n = sel.len().max(1) as f64;
    (10.0 * (1.0 / (se / (3.0 * n)).max(1e-12)).log10(), de / n)
}

/// Relights `input` from the lighting fitted to it to `target`, repairs, writes the sheet.
fn experiment(name: &str, input: &[[f32; 3]], reference: &[[f32; 3]], win: &Window, out: &Path) {
    let old = fit(input, win);
    let new = fit(reference, win);
    let n = win.w * win.h;
    let mut shading = vec![[0.0f32; 3]; n];
    let mut new_shading = vec![[0.0f32; 3]; n];
    let mut ratio = vec![[1.0f32; 3]; n];
    let mut relit = input.to_vec();
    for i in 0..n {
        if win.mask[i] <= 0.0 {
            continue;
        }
        let e = old.eval(win.normals[i]);
        let e2 = new.eval(win.normals[i]);
        for c in 0..3 {
            shading[i][c] = e[c].max(0.0);
            new_shading[i][c] = e2[c].max(0.0);
            // The ratio of eq. 13 with the old shading floored, blended through the mask.
            let r = e2[c].max(0.0) / e[c].max(1e-3);
            ratio[i][c] = 1.0 + win.mask[i] * (r - 1.0);
            relit[i][c] = input[i][c] * ratio[i][c];
        }
    }
    let region = vec![SKIN; n];
    let ri = RepairInput::new(
        win.w, win.h, input, &relit, &ratio, &shading, &win.mask, &region,
    )
    .with_new_shading(&new_shading);
    let outcome = run(
        &ri,
        RepairMode::On,
        &OutlierOptions::default(),
        &RepairOptions::default(),
        &AutoRule::default(),
    )
    .expect("repair");
    let repaired = outcome.repaired.to_image(&relit);
    let sel: Vec<usize> = outcome.repaired.pixels.iter().map(|p| p.index).collect();
    let (p0, d0) = metrics(&relit, reference, &sel);
    let (p1, d1) = metrics(&repaired, reference, &sel);
    println!(
        "{name}: {}×{} window, {} outliers ({:.1} % of skin; dark {}, saturated {}, non-Lambertian {}), \
         over the repaired pixels vs the reference: PSNR {p0:.2} → {p1:.2} dB, mean ΔE2000 {d0:.2} → {d1:.2}",
        win.w,
        win.h,
        outcome.report.outliers,
        100.0 * outcome.report.outlier_share,
        outcome.report.counts.dark,
        outcome.report.counts.saturated,
        outcome.report.counts.non_lambertian
    );
    let mask: Vec<[f32; 3]> = outcome
        .outliers
        .as_ref()
        .unwrap()
        .to_rgb8()
        .iter()
        .map(|p| p.map(|v| srgb_decode(v as f32 / 255.0)))
        .collect();
    save(
        &out.join(format!("{name}.png")),
        win.w,
        win.h,
        &[input, &relit, &repaired, &mask, reference],
        2,
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 3 {
        eprintln!("usage: sheets SHARED_DIR OUT_DIR [yale|astronaut|all]");
        std::process::exit(2);
    }
    let shared = PathBuf::from(&args[1]);
    let out = PathBuf::from(&args[2]);
    let which = args.get(3).map(String::as_str).unwrap_or("all");
    std::fs::create_dir_all(&out).expect("create the output folder");

    if which == "astronaut" || which == "all" {
        let photo = load(&shared.join("data/faces/astronaut.png"));
        let win = ellipsoid(223.0, 122.0, 47.0, 63.0, &photo);
        let reference = crop(&photo, &win);
        // Darken blue by a ramp across the face and quantize again: blue almost empty on the
        // image's right.
        let mut dark = reference.clone();
        for y in 0..win.h {
            for x in 0..win.w {
                // A blue light from the face's left: a clamped lobe in the normal, which is
                // lighting (the SH fit can follow it), leaving blue at 1 % on the right.
                let nx = win.normals[y * win.w + x][0];
                let g = 0.01 + 0.99 * (0.3 - 1.1 * nx).clamp(0.0, 1.0);
                let p = &mut dark[y * win.w + x];
                p[2] = quantize8(p[2] * g);
                p[0] = quantize8(p[0]);
                p[1] = quantize8(p[1]);
            }
        }
        experiment("astronaut-blue-ramp", &dark, &reference, &win, &out);
    }
    if which == "yale" || which == "all" {
        let dir = shared.join("data/yale-b/yaleB01");
        let side = load(&dir.join("yaleB01_P00A+070E+00.pgm"));
        let front = load(&dir.join("yaleB01_P00A+000E+00.pgm"));
        let win = ellipsoid(84.0, 100.0, 78.0, 104.0, &side);
        let input = crop(&side, &win);
        let reference = crop(&front, &win);
        experiment("yaleB01-A+070-to-frontal", &input, &reference, &win, &out);
    }
}
