//! Ground truth with a real albedo (issue 7, item 6): the Lee Perry-Smith head scan from
//! ../shared/data/heads, rasterized with its true (interpolated vertex) normals and its albedo map,
//! lit by known maps; estimation (eq. 16) then transfer (eq. 13) and rotation (eq. 8) are compared
//! with the directly rendered target inside the face. Real skin has low-frequency albedo variation
//! (lips, brows, cheeks), which the paper's eq. 17–18 assume away, so the error here is the
//! method's own, not the geometry's.
//!
//! Needs ../shared (or $RELIGHT_SHARED); fails loudly, naming the path, when it is missing.
#![allow(clippy::needless_range_loop)] // index loops mirror the math

#[path = "../../envmap/tests/common/mod.rs"]
mod common;

use common::{ambient, directional, psnr, unit};
use relight_envmap::{estimate, BackMode, EstimateOptions};
use relight_relit::{relight, RatioOptions};
use relight_sh::rotate::{rotate, Rotation};
use relight_sh::ShRgb;
use std::path::PathBuf;

fn shared() -> PathBuf {
    std::env::var_os("RELIGHT_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared")))
}

fn read(rel: &str) -> Vec<u8> {
    let p = shared().join(rel);
    std::fs::read(&p).unwrap_or_else(|e| {
        panic!(
            "missing test data {}: {e} (set RELIGHT_SHARED to the shared/ folder)",
            p.display()
        )
    })
}

fn srgb_to_linear(v: u8) -> f32 {
    let c = f32::from(v) / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// The head rasterized orthographically along −z (it faces +z, y up): per pixel the unit normal,
/// the linear albedo and whether the mesh covers it.
struct Head {
    n: usize,
    normals: Vec<[f32; 3]>,
    albedo: Vec<[f32; 3]>,
    covered: Vec<bool>,
}

fn rasterize(size: usize) -> Head {
    let glb = read("data/heads/lee-perry-smith/LeePerrySmith.glb");
    let jpg = read("data/heads/lee-perry-smith/Map-COL.jpg");
    let tex = image::load_from_memory_with_format(&jpg, image::ImageFormat::Jpeg)
        .expect("decode Map-COL.jpg")
        .to_rgb8();
    let lin: Vec<f32> = (0..=255u8).map(srgb_to_linear).collect();
    let gltf = gltf::Gltf::from_slice(&glb).expect("parse LeePerrySmith.glb");
    let blob = gltf.blob.as_deref().expect("glb without binary chunk");
    let mesh = gltf.meshes().next().expect("no mesh");
    let prim = mesh.primitives().next().expect("no primitive");
    let reader = prim.reader(|_| Some(blob));
    let pos: Vec<[f32; 3]> = reader.read_positions().expect("positions").collect();
    let nrm: Vec<[f32; 3]> = reader.read_normals().expect("normals").collect();
    let uv: Vec<[f32; 2]> = reader.read_tex_coords(0).expect("uvs").into_f32().collect();
    let idx: Vec<u32> = reader.read_indices().expect("indices").into_u32().collect();
    let (mut lo, mut hi) = ([f32::MAX; 2], [f32::MIN; 2]);
    for p in &pos {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let span = (hi[0] - lo[0]).max(hi[1] - lo[1]) * 1.02;
    let (cx, cy) = ((lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0);
    let to_px = |p: [f32; 3]| -> [f32; 2] {
        [
            ((p[0] - cx) / span + 0.5) * size as f32,
            (0.5 - (p[1] - cy) / span) * size as f32,
        ]
    };
    let mut depth = vec![f32::MIN; size * size];
    let mut normals = vec![[0.0f32, 0.0, 1.0]; size * size];
    let mut uvs = vec![[0.0f32; 2]; size * size];
    let mut covered = vec![false; size * size];
    for t in idx.chunks_exact(3) {
        let (a, b, c) = (t[0] as usize, t[1] as usize, t[2] as usize);
        let (pa, pb, pc) = (to_px(pos[a]), to_px(pos[b]), to_px(pos[c]));
        let area = (pb[0] - pa[0]) * (pc[1] - pa[1]) - (pb[1] - pa[1]) * (pc[0] - pa[0]);
        if area.abs() < 1e-12 {
            continue;
        }
        let x0 = pa[0].min(pb[0]).min(pc[0]).floor().max(0.0) as usize;
        let x1 = (pa[0].max(pb[0]).max(pc[0]).ceil() as usize).min(size - 1);
        let y0 = pa[1].min(pb[1]).min(pc[1]).floor().max(0.0) as usize;
        let y1 = (pa[1].max(pb[1]).max(pc[1]).ceil() as usize).min(size - 1);
        for y in y0..=y1 {
            for x in x0..=x1 {
                let (px, py) = (x as f32 + 0.5, y as f32 + 0.5);
                let wa = ((pb[0] - px) * (pc[1] - py) - (pb[1] - py) * (pc[0] - px)) / area;
                let wb = ((pc[0] - px) * (pa[1] - py) - (pc[1] - py) * (pa[0] - px)) / area;
                let wc = 1.0 - wa - wb;
                if wa < 0.0 || wb < 0.0 || wc < 0.0 {
                    continue;
                }
                let z = wa * pos[a][2] + wb * pos[b][2] + wc * pos[c][2];
                let i = y * size + x;
                if z <= depth[i] {
                    continue;
                }
                depth[i] = z;
                let n = [0, 1, 2].map(|k| wa * nrm[a][k] + wb * nrm[b][k] + wc * nrm[c][k]);
                normals[i] = unit(n);
                uvs[i] = [0, 1].map(|k| wa * uv[a][k] + wb * uv[b][k] + wc * uv[c][k]);
                covered[i] = true;
            }
        }
    }
    let (tw, th) = (tex.width() as usize, tex.height() as usize);
    let albedo = uvs
        .iter()
        .map(|&[u, v]| {
            // Bilinear at (u, 1 − v), in linear light.
            let fx = (u.clamp(0.0, 1.0) * tw as f32 - 0.5).clamp(0.0, (tw - 1) as f32);
            let fy = ((1.0 - v).clamp(0.0, 1.0) * th as f32 - 0.5).clamp(0.0, (th - 1) as f32);
            let (ix, iy) = (fx as usize, fy as usize);
            let (ax, ay) = (fx - ix as f32, fy - iy as f32);
            let (jx, jy) = ((ix + 1).min(tw - 1), (iy + 1).min(th - 1));
            let px =
                |x: usize, y: usize, ch: usize| lin[tex.get_pixel(x as u32, y as u32)[ch] as usize];
            [0, 1, 2].map(|ch| {
                (1.0 - ay) * ((1.0 - ax) * px(ix, iy, ch) + ax * px(jx, iy, ch))
                    + ay * ((1.0 - ax) * px(ix, jy, ch) + ax * px(jx, jy, ch))
            })
        })
        .collect();
    Head {
        n: size,
        normals,
        albedo,
        covered,
    }
}

impl Head {
    /// The face region: covered pixels facing the camera (the back and sides of the head, ears
    /// and neck at grazing angles are out), as a 0/1 mask.
    fn mask(&self) -> Vec<f32> {
        self.covered
            .iter()
            .zip(&self.normals)
            .map(|(&c, n)| if c && n[2] > 0.25 { 1.0 } else { 0.0 })
            .collect()
    }

    fn render(&self, f: impl Fn([f32; 3]) -> [f32; 3]) -> Vec<[f32; 3]> {
        self.normals
            .iter()
            .zip(&self.albedo)
            .zip(&self.covered)
            .map(|((&n, a), &c)| {
                if !c {
                    return [0.0; 3];
                }
                let e = f(n);
                [a[0] * e[0], a[1] * e[1], a[2] * e[2]]
            })
            .collect()
    }
}

fn light_a() -> ShRgb {
    ambient([0.2, 0.2, 0.21]).add(&directional(unit([0.45, 0.4, 0.8]), [0.75, 0.72, 0.68]))
}

fn light_b() -> ShRgb {
    ambient([0.16, 0.15, 0.14]).add(&directional(unit([-0.6, 0.1, 0.75]), [0.9, 0.7, 0.5]))
}

fn est(img: &[[f32; 3]], head: &Head, mask: &[f32], back: BackMode) -> relight_envmap::Estimate {
    estimate(
        img,
        &head.normals,
        mask,
        &EstimateOptions {
            back,
            ..EstimateOptions::default()
        },
    )
    .unwrap()
}

fn relit(src: &[[f32; 3]], head: &Head, mask: &[f32], old: &ShRgb, new: &ShRgb) -> Vec<[f32; 3]> {
    let mut out = src.to_vec();
    relight(
        &mut out,
        head.n,
        (0, 0, head.n, head.n),
        &head.normals,
        mask,
        old,
        new,
        &RatioOptions::default(),
    )
    .unwrap();
    out
}

#[test]
fn head_scan_transfer_and_rotation_with_true_normals() {
    let head = rasterize(384);
    let mask = head.mask();
    let px = mask.iter().filter(|m| **m > 0.0).count();
    assert!(
        px > 30_000,
        "the head covers too few pixels ({px}): wrong orientation?"
    );
    let (a, b) = (
        head.render(|n| light_a().eval(n)),
        head.render(|n| light_b().eval(n)),
    );
    let ea = est(&a, &head, &mask, BackMode::None);
    let eb = est(&b, &head, &mask, BackMode::None);
    let t = psnr(&relit(&a, &head, &mask, &ea.sh, &eb.sh), &b, &mask);
    eprintln!(
        "head, {px} face pixels: transfer A→B {t:.1} dB (identity {:.1} dB)",
        psnr(&a, &b, &mask)
    );
    let mut worst = f64::INFINITY;
    for yaw in [-35.0, -20.0, 20.0, 35.0] {
        let r = Rotation::yaw(yaw);
        let inv = r.inverse();
        let target = head.render(|n| light_a().eval(inv.apply(n)));
        let p = psnr(
            &relit(&a, &head, &mask, &ea.sh, &rotate(&ea.sh, &r)),
            &target,
            &mask,
        );
        eprintln!(
            "head: rotation yaw {yaw:+}°: {p:.1} dB (identity {:.1} dB)",
            psnr(&a, &target, &mask)
        );
        worst = worst.min(p);
    }
    // The prototype reached 36–39 dB with true normals. These floors sit just under what this
    // implementation measured (transfer 45.8 dB; rotation 28.8 dB at −35°, 39.2 dB at +20°; see
    // docs/notes/estimation.md), so a regression fails.
    assert!(t >= 44.5, "transfer {t:.1} dB");
    assert!(worst >= 28.0, "rotation worst {worst:.1} dB");
}

/// The back assumptions (§6) on rotations of a light that is not band-limited: a point light
/// (clamped cosine) plus ambient, from the front and from the side.
#[test]
fn back_modes_on_point_light_rotation() {
    let head = rasterize(256);
    let mask = head.mask();
    let point = |d: [f32; 3], amb: f32| {
        move |n: [f32; 3]| {
            let s = amb + 0.8 * (n[0] * d[0] + n[1] * d[1] + n[2] * d[2]).max(0.0);
            [s; 3]
        }
    };
    let yaw_dir = |az: f32, el: f32| {
        let (a, e) = (az.to_radians(), el.to_radians());
        [a.sin() * e.cos(), e.sin(), a.cos() * e.cos()]
    };
    let mut table = String::new();
    let mut mean = std::collections::BTreeMap::new();
    for (name, az, el) in [("front", 10.0f32, 15.0f32), ("side", 65.0, 10.0)] {
        let d = yaw_dir(az, el);
        let src = head.render(point(d, 0.1));
        for back in [
            BackMode::None,
            BackMode::Symmetric,
            BackMode::Dark,
            BackMode::Auto,
        ] {
            let e = est(&src, &head, &mask, back);
            let mut row = format!(
                "{name:5} light, back {:9} (applied {:9})",
                back.name(),
                e.back.name()
            );
            for delta in [-50.0f32, -35.0, -20.0, -10.0, 10.0, 20.0, 35.0, 50.0] {
                let r = Rotation::yaw(f64::from(delta));
                let target = head.render(point(r.apply(d), 0.1));
                let p = psnr(
                    &relit(&src, &head, &mask, &e.sh, &rotate(&e.sh, &r)),
                    &target,
                    &mask,
                );
                row += &format!(" {p:5.1}");
                *mean.entry((name, back.name())).or_insert(0.0) += p / 8.0;
            }
            table += &row;
            table += "\n";
        }
    }
    eprintln!("PSNR (dB) for yaw Δ = −50 −35 −20 −10 +10 +20 +35 +50:\n{table}");
    eprintln!("means: {mean:?}");
    // What §6 claims, measured: for a light from the front the dark back beats the symmetric one
    // and the plain fit; for a light from the side the symmetric back beats the dark one; and auto
    // picks the better of the two in both cases.
    let m = |a: &str, b: &str| mean[&(a, b)];
    assert!(m("front", "dark") > m("front", "symmetric") + 1.0);
    assert!(m("front", "dark") > m("front", "none"));
    assert!(m("side", "symmetric") > m("side", "dark") + 1.0);
    assert_eq!(m("front", "auto"), m("front", "dark"));
    assert_eq!(m("side", "auto"), m("side", "symmetric"));
}
