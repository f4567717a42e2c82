//! The whole head's normals (`relight_head::geometry`, issue 13, item 2) against a real head:
//! the Lee Perry-Smith scan rendered orthographically with its true normals, its silhouette as
//! the matte, and the pipeline a user gets for the face (detector, 468-point mesh, rasterized
//! normals). The table of angular errors on the face mask and on the rest of the head (scalp,
//! hair line, ears, neck) for each candidate surface is how the inflation was chosen
//! (docs/notes/head-geometry.md); these normals feed the ratio image of the paper's eq. 8/13.
//!
//! Needs ../shared/data/heads (skipped when absent, an error under RELIGHT_REQUIRE_SHARED).
//! `RELIGHT_TEST_OUT=/tmp` also writes pictures of the normals, here and on obama2.jpg.

mod common;

use relight_face::raster::{rasterize, RasterOptions};
use relight_face::{Face, FaceFinder, FaceMaps};
use relight_head::geometry::{head_geometry, GeometryOptions, HeadMaps, Surface};
use relight_testdata::headscan;
use std::time::Instant;

const SIZE: usize = 640;
const BACKGROUND: f32 = 0.18;

fn to_srgb(c: f32) -> u8 {
    let c = c.clamp(0.0, 1.0);
    let v = if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    };
    (v * 255.0).round() as u8
}

fn angle(a: [f32; 3], b: [f32; 3]) -> f64 {
    f64::from((a[0] * b[0] + a[1] * b[1] + a[2] * b[2]).clamp(-1.0, 1.0))
        .acos()
        .to_degrees()
}

fn pct(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p) as usize]
}

/// The normals as an (n + 1)/2 picture over the whole photo, black where the weight is 0.
fn picture(w: usize, h: usize, m: &HeadMaps) -> image::RgbImage {
    let mut img = image::RgbImage::new(w as u32, h as u32);
    let win = m.window;
    for y in 0..win.height as usize {
        for x in 0..win.width as usize {
            let i = y * win.width as usize + x;
            let n = m.normals[i];
            let k = m.weight[i];
            let px = [0, 1, 2].map(|c| ((n[c] + 1.0) / 2.0 * 255.0 * k).round() as u8);
            img.put_pixel(win.x0 + x as u32, win.y0 + y as u32, image::Rgb(px));
        }
    }
    img
}

struct Row {
    face_median: f64,
    face_p90: f64,
    rest_median: f64,
    rest_p90: f64,
    rest_n: usize,
}

fn measure(head: &headscan::Head, maps: &FaceMaps, m: &HeadMaps) -> Row {
    let (mut face, mut rest) = (Vec::new(), Vec::new());
    let mw = maps.window;
    let win = m.window;
    for y in 0..win.height as usize {
        for x in 0..win.width as usize {
            let (px, py) = (win.x0 as usize + x, win.y0 as usize + y);
            let p = py * SIZE + px;
            let i = y * win.width as usize + x;
            if !head.covered[p] || m.weight[i] < 0.5 {
                continue;
            }
            let mask = (
                px.checked_sub(mw.x0 as usize),
                py.checked_sub(mw.y0 as usize),
            );
            let k = match mask {
                (Some(mx), Some(my)) if mx < mw.width as usize && my < mw.height as usize => {
                    maps.mask[my * mw.width as usize + mx]
                }
                _ => 0.0,
            };
            let e = angle(m.normals[i], head.normals[p]);
            if k >= 0.999 {
                face.push(e);
            } else if k <= 0.0 {
                rest.push(e);
            }
        }
    }
    Row {
        face_median: pct(&mut face, 0.5),
        face_p90: pct(&mut face, 0.9),
        rest_median: pct(&mut rest, 0.5),
        rest_p90: pct(&mut rest, 0.9),
        rest_n: rest.len(),
    }
}

/// The mesh's own error on its mask (mask ≥ 0.999, on the scan).
fn mesh_error(head: &headscan::Head, maps: &FaceMaps) -> (f64, f64) {
    let mw = maps.window;
    let mut e = Vec::new();
    for (i, &k) in maps.mask.iter().enumerate() {
        let (x, y) = (i % mw.width as usize, i / mw.width as usize);
        let p = (mw.y0 as usize + y) * SIZE + mw.x0 as usize + x;
        if k >= 0.999 && head.covered[p] {
            e.push(angle(maps.normals[i], head.normals[p]));
        }
    }
    (pct(&mut e, 0.5), pct(&mut e, 0.9))
}

#[test]
fn head_scan_normals_of_the_whole_head() {
    let Some(head) = headscan::rasterize(SIZE) else {
        return;
    };
    // A frontal key light with ambient, on grey: something the detector sees as a face.
    let l = common::unit([0.3, 0.35, 0.9]);
    let lin = head.render(|n| {
        let d = (n[0] * l[0] + n[1] * l[1] + n[2] * l[2]).max(0.0);
        [0.25 + 0.8 * d; 3]
    });
    let img = image::RgbImage::from_fn(SIZE as u32, SIZE as u32, |x, y| {
        let i = y as usize * SIZE + x as usize;
        let v = if head.covered[i] {
            lin[i]
        } else {
            [BACKGROUND; 3]
        };
        image::Rgb(v.map(to_srgb))
    });
    let finder = FaceFinder::new().expect("models");
    let faces = finder.find_faces(&img).expect("find faces");
    assert_eq!(faces.len(), 1, "one face in the render");
    let maps = rasterize(
        &faces[0],
        SIZE as u32,
        SIZE as u32,
        &RasterOptions::default(),
    );
    let matte: Vec<f32> = head
        .covered
        .iter()
        .map(|&c| f32::from(u8::from(c)))
        .collect();
    let (mesh_med, mesh_p90) = mesh_error(&head, &maps);
    eprintln!("mesh alone on its mask: median {mesh_med:.1}°, p90 {mesh_p90:.1}°");

    let mut rows = Vec::new();
    for (name, surface) in [
        ("inflation", Surface::Inflation),
        ("ellipsoid", Surface::Ellipsoid),
        ("blend", Surface::Blend),
    ] {
        for grid in [48usize, 96, 128] {
            let opts = GeometryOptions {
                surface,
                grid,
                ..GeometryOptions::default()
            };
            let t = Instant::now();
            let m = &head_geometry(
                SIZE as u32,
                SIZE as u32,
                &matte,
                &[(&faces[0], &maps)],
                &opts,
            )[0];
            let ms = t.elapsed().as_secs_f64() * 1e3;
            let r = measure(&head, &maps, m);
            eprintln!(
                "{name:<9} grid {grid:>3}: face mask median {:.1}° p90 {:.1}°; rest of head ({} px) \
                 median {:.1}° p90 {:.1}°  [{ms:.1} ms, debug build]",
                r.face_median, r.face_p90, r.rest_n, r.rest_median, r.rest_p90
            );
            if let Some(out) = std::env::var_os("RELIGHT_TEST_OUT") {
                if grid == 96 {
                    picture(SIZE, SIZE, m)
                        .save(std::path::Path::new(&out).join(format!("head_normals_{name}.png")))
                        .expect("write");
                }
            }
            rows.push((surface, grid, r));
        }
    }
    if let Some(out) = std::env::var_os("RELIGHT_TEST_OUT") {
        let truth = HeadMaps {
            window: relight_face::Window {
                x0: 0,
                y0: 0,
                width: SIZE as u32,
                height: SIZE as u32,
            },
            normals: head.normals.clone(),
            weight: matte.clone(),
            depth: Vec::new(),
        };
        picture(SIZE, SIZE, &truth)
            .save(std::path::Path::new(&out).join("head_normals_truth.png"))
            .expect("write");
        img.save(std::path::Path::new(&out).join("head_render.png"))
            .expect("write");
    }
    let (_, _, best) = rows
        .iter()
        .find(|(s, g, _)| *s == Surface::Inflation && *g == GeometryOptions::default().grid)
        .expect("default row");
    // Measured: rest of head median 10.6°, p90 31.6° (grid 96; ellipsoid 20.4°, blend 13.2°).
    // The face mask keeps the mesh's normals exactly.
    assert_eq!(best.face_median, mesh_med, "face mask changed");
    assert_eq!(best.face_p90, mesh_p90, "face mask changed");
    assert!(best.rest_n > 30_000, "rest of head {} px", best.rest_n);
    assert!(
        best.rest_median < 13.0,
        "rest of head median {:.1}°",
        best.rest_median
    );
}

/// A crude stand-in matte for a photo (no matte model here): an ellipse around the head and a
/// neck band under the chin, in the face's frame.
fn stand_in_matte(w: usize, h: usize, face: &Face) -> Vec<f32> {
    let t = face.landmarks[10];
    let c = face.landmarks[152];
    let (dx, dy) = (t[0] - c[0], t[1] - c[1]);
    let len = (dx * dx + dy * dy).sqrt();
    let up = [dx / len, dy / len];
    let centre = [
        (t[0] + c[0]) / 2.0 + 0.2 * len * up[0],
        (t[1] + c[1]) / 2.0 + 0.2 * len * up[1],
    ];
    let mut m = vec![0.0f32; w * h];
    for y in 0..h {
        for x in 0..w {
            let (px, py) = (x as f32 + 0.5 - centre[0], y as f32 + 0.5 - centre[1]);
            // Along up (v, positive up) and across (u).
            let v = px * up[0] + py * up[1];
            let u = px * -up[1] + py * up[0];
            let e = (u / (0.52 * len)).powi(2) + (v / (0.72 * len)).powi(2);
            let neck = v < 0.0 && u.abs() < 0.3 * len;
            if e <= 1.0 || neck {
                m[y * w + x] = 1.0;
            }
        }
    }
    m
}

#[test]
fn look_at_a_photo() {
    let Some(out) = std::env::var_os("RELIGHT_TEST_OUT") else {
        return;
    };
    let Some(p) = relight_testdata::shared("data/faces/obama2.jpg") else {
        return;
    };
    let rgb = image::open(&p).expect("decode").to_rgb8();
    let (w, h) = (rgb.width() as usize, rgb.height() as usize);
    let faces = FaceFinder::new()
        .expect("models")
        .find_faces(&rgb)
        .expect("faces");
    let maps: Vec<FaceMaps> = faces
        .iter()
        .map(|f| rasterize(f, w as u32, h as u32, &RasterOptions::default()))
        .collect();
    let mut matte = vec![0.0f32; w * h];
    for f in &faces {
        for (a, b) in matte.iter_mut().zip(stand_in_matte(w, h, f)) {
            *a = a.max(b);
        }
    }
    let pairs: Vec<(&Face, &FaceMaps)> = faces.iter().zip(&maps).collect();
    let heads = head_geometry(
        w as u32,
        h as u32,
        &matte,
        &pairs,
        &GeometryOptions::default(),
    );
    let mut img = rgb.clone();
    for m in &heads {
        let pic = picture(w, h, m);
        let win = m.window;
        for y in win.y0..win.y0 + win.height {
            for x in win.x0..win.x0 + win.width {
                let i = ((y - win.y0) * win.width + (x - win.x0)) as usize;
                if m.weight[i] > 0.0 {
                    img.put_pixel(x, y, *pic.get_pixel(x, y));
                }
            }
        }
    }
    img.save(std::path::Path::new(&out).join("obama2_head_normals.png"))
        .expect("write");
    eprintln!("{} faces in obama2.jpg", faces.len());
}
