//! Known-answer tests of the rasterizer: the normals n(v) of the paper's eq. 1–2 and 16 on a
//! sphere-shaped face whose normals are known analytically, the mask's area, sub-pixel
//! shifts, and the region labels on the canonical face.

use relight_face::canonical::canonical;
use relight_face::manual::Pose;
use relight_face::raster::{rasterize, RasterOptions};
use relight_face::{Face, FaceMaps, Region};

const R: f64 = 12.0; // sphere radius, canonical centimetres

/// The canonical mesh's UV layout (flat and without folds, unlike the frontal view of the
/// mesh, whose nose sides overlap) scaled to a face's size and lifted onto a sphere of radius R
/// about the origin, posed by `pose` (a rotation about the sphere's centre, so the posed mesh
/// stays on a sphere centred at the pose's translation, depth 0).
fn sphere_face(pose: &Pose) -> Face {
    let lm: Vec<[f32; 3]> = canonical()
        .uv
        .iter()
        .map(|uv| {
            let (x, y) = ((uv[0] as f64 - 0.5) * 16.0, (0.5 - uv[1] as f64) * 20.0);
            let z = (R * R - x * x - y * y).sqrt();
            let p = pose.project([x as f32, y as f32, z as f32]);
            [p[0] as f32, p[1] as f32, p[2] as f32]
        })
        .collect();
    face_of(lm)
}

fn face_of(landmarks: Vec<[f32; 3]>) -> Face {
    Face {
        bbox: [0.0, 0.0, 1.0, 1.0],
        score: 1.0,
        landmarks,
    }
}

fn angle_deg(a: [f32; 3], b: [f32; 3]) -> f64 {
    let d = (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]) as f64;
    d.clamp(-1.0, 1.0).acos().to_degrees()
}

fn percentile(mut v: Vec<f64>, q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// Analytic camera-frame normal of the sphere at pixel centre (x + ½, y + ½).
fn sphere_normal(pose: &Pose, px: u32, py: u32) -> Option<[f32; 3]> {
    let s = pose.scale;
    let x = (px as f64 + 0.5 - pose.translation[0]) / s;
    let y = -(py as f64 + 0.5 - pose.translation[1]) / s;
    let z2 = R * R - x * x - y * y;
    (z2 > 0.0).then(|| [(x / R) as f32, (y / R) as f32, (z2.sqrt() / R) as f32])
}

fn sphere_errors(pose: &Pose, maps: &FaceMaps) -> Vec<f64> {
    let w = maps.window;
    let mut errs = Vec::new();
    for y in 0..w.height {
        for x in 0..w.width {
            let i = (y * w.width + x) as usize;
            // Interior pixels only: at the oval the chordal mesh and the sphere part ways.
            if maps.mask[i] < 1.0 {
                continue;
            }
            let truth = sphere_normal(pose, w.x0 + x, w.y0 + y).expect("pixel on the sphere");
            errs.push(angle_deg(maps.normals[i], truth));
        }
    }
    errs
}

#[test]
fn sphere_normals_match_the_analytic_ones() {
    for (yaw, pitch, roll) in [(0.0, 0.0, 0.0), (0.4, -0.2, 0.3), (-0.3, 0.25, -0.5)] {
        let pose = Pose::from_angles(yaw, pitch, roll, 20.0, [300.3, 280.7]);
        let maps = rasterize(&sphere_face(&pose), 640, 600, &RasterOptions::default());
        let errs = sphere_errors(&pose, &maps);
        assert!(errs.len() > 40_000, "{} interior pixels", errs.len());
        let (med, p99) = (percentile(errs.clone(), 0.5), percentile(errs, 0.99));
        eprintln!("sphere, pose ({yaw}, {pitch}, {roll}): pixel normals vs analytic: median {med:.3}°, 99% {p99:.3}°");
        // Area-weighted vertex normals of this irregular mesh are off by 0.55° (median) and
        // 2.6° (worst) on a sphere (`vertex_normals_on_a_sphere`); a pixel's normal is a blend
        // of three of them, so it cannot do much better, and must not do worse.
        assert!(
            med < 1.0 && p99 < 3.0,
            "pose ({yaw}, {pitch}, {roll}): median {med:.3}°, 99% {p99:.3}°"
        );
    }
}

#[test]
fn vertex_normals_on_a_sphere() {
    let pose = Pose::from_angles(0.3, 0.2, -0.4, 20.0, [300.0, 300.0]);
    let face = sphere_face(&pose);
    let vn = relight_face::raster::vertex_normals(&face.landmarks);
    let oval = &canonical().contours.face_oval;
    let mut errs = Vec::new();
    for (i, p) in face.landmarks.iter().enumerate() {
        if oval.contains(&(i as u16)) {
            continue; // boundary vertices see only one side of their neighbourhood
        }
        // Camera-frame radial direction from the sphere's centre (pose translation, depth 0).
        let r = 20.0 * R as f32;
        let truth = [(p[0] - 300.0) / r, -(p[1] - 300.0) / r, -p[2] / r];
        errs.push(angle_deg(vn[i], truth));
    }
    let (med, worst) = (percentile(errs.clone(), 0.5), percentile(errs, 1.0));
    eprintln!("sphere vertex normals: median {med:.3}°, worst {worst:.3}°");
    assert!(
        med < 0.7 && worst < 3.0,
        "vertex normals: median {med:.3}°, worst {worst:.3}°"
    );
}

fn oval_area(lm: &[[f32; 3]]) -> f64 {
    let oval = &canonical().contours.face_oval;
    let n = oval.len();
    let a: f64 = (0..n)
        .map(|i| {
            let p = lm[oval[i] as usize];
            let q = lm[oval[(i + 1) % n] as usize];
            p[0] as f64 * q[1] as f64 - q[0] as f64 * p[1] as f64
        })
        .sum();
    (a / 2.0).abs()
}

#[test]
fn hard_mask_area_is_the_projected_area() {
    for (yaw, pitch, roll, s) in [
        (0.0, 0.0, 0.0, 20.0),
        (0.3, 0.1, 0.2, 7.3),
        (-0.2, -0.3, 1.0, 31.0),
    ] {
        let pose = Pose::from_angles(yaw, pitch, roll, s, [500.0, 500.0]);
        let face = sphere_face(&pose);
        let maps = rasterize(&face, 1000, 1000, &RasterOptions { feather: 0.0 });
        assert!(
            maps.window.x0 > 0 && maps.window.y0 > 0 && maps.window.x0 + maps.window.width < 1000
        );
        assert!(maps.window.y0 + maps.window.height < 1000);
        let area: f64 = maps.mask.iter().map(|&m| m as f64).sum();
        let truth = oval_area(&face.landmarks);
        eprintln!("scale {s}: hard mask area {area:.1} px² vs projected oval {truth:.1} px²");
        // Box-filtered coverage is exact for straight edges; the oval's 36 corners cost a
        // fraction of a pixel each.
        // (Measured: within 0.7 px² of 10 000–190 000 px².)
        assert!(
            (area - truth).abs() < 3.0,
            "scale {s}: mask {area:.1} vs polygon {truth:.1}"
        );
        // The edge is anti-aliased: some pixels are neither 0 nor 1.
        assert!(maps.mask.iter().filter(|&&m| m > 0.05 && m < 0.95).count() > 100);
    }
}

#[test]
fn feather_is_inward_and_proportional_to_the_face() {
    let mut widths = Vec::new();
    for s in [8.0, 16.0] {
        let pose = Pose::from_angles(0.0, 0.0, 0.0, s, [320.0, 300.0]);
        let face = sphere_face(&pose);
        let maps = rasterize(&face, 640, 600, &RasterOptions { feather: 0.05 });
        let hard = rasterize(&face, 640, 600, &RasterOptions { feather: 0.0 });
        // Inward: nothing outside the hard mask, and the feathered mask is never larger.
        for (m, h) in maps.mask.iter().zip(&hard.mask) {
            assert!(*m <= *h + 1e-6);
        }
        // Width of the ramp along the row through the face's centre, from the left edge.
        let w = maps.window;
        let row = ((300.0 - w.y0 as f64) as u32 * w.width) as usize;
        let line = &maps.mask[row..row + w.width as usize];
        let first = line.iter().position(|&m| m > 0.0).unwrap();
        let full = line.iter().position(|&m| m >= 1.0).unwrap();
        widths.push((full - first) as f64);
        // The interior is exactly 1.
        assert_eq!(line[w.width as usize / 2], 1.0);
    }
    // Twice the face, twice the feather (to a pixel or two of rounding).
    assert!((widths[1] / widths[0] - 2.0).abs() < 0.25, "{widths:?}");
}

fn bilinear(maps: &FaceMaps, x: f64, y: f64) -> Option<f32> {
    // Values are stored at pixel centres (i + ½).
    let w = maps.window;
    let (fx, fy) = (x - w.x0 as f64 - 0.5, y - w.y0 as f64 - 0.5);
    let (ix, iy) = (fx.floor(), fy.floor());
    if ix < 0.0 || iy < 0.0 || ix + 1.0 >= w.width as f64 || iy + 1.0 >= w.height as f64 {
        return None;
    }
    let (tx, ty) = ((fx - ix) as f32, (fy - iy) as f32);
    let at = |dx: usize, dy: usize| {
        let i = (iy as usize + dy) * w.width as usize + ix as usize + dx;
        (maps.depth[i], maps.mask[i])
    };
    let c = [at(0, 0), at(1, 0), at(0, 1), at(1, 1)];
    if c.iter().any(|v| v.1 < 1.0) {
        return None;
    }
    Some(
        (c[0].0 * (1.0 - tx) + c[1].0 * tx) * (1.0 - ty) + (c[2].0 * (1.0 - tx) + c[3].0 * tx) * ty,
    )
}

#[test]
fn sub_pixel_shifts_move_the_maps() {
    let pose = Pose::from_angles(0.2, -0.1, 0.1, 15.0, [300.0, 280.0]);
    let a = sphere_face(&pose);
    let (dx, dy) = (0.37f32, 0.61f32);
    let b = face_of(
        a.landmarks
            .iter()
            .map(|p| [p[0] + dx, p[1] + dy, p[2]])
            .collect(),
    );
    let opts = RasterOptions::default();
    let (ma, mb) = (
        rasterize(&a, 640, 600, &opts),
        rasterize(&b, 640, 600, &opts),
    );

    let centroid = |m: &FaceMaps| {
        let (mut s, mut sx, mut sy) = (0.0f64, 0.0f64, 0.0f64);
        for y in 0..m.window.height {
            for x in 0..m.window.width {
                let v = m.mask[(y * m.window.width + x) as usize] as f64;
                s += v;
                sx += v * (m.window.x0 + x) as f64;
                sy += v * (m.window.y0 + y) as f64;
            }
        }
        (sx / s, sy / s)
    };
    let (ca, cb) = (centroid(&ma), centroid(&mb));
    eprintln!(
        "mask centroid shift ({:.4}, {:.4}) for ({dx}, {dy})",
        cb.0 - ca.0,
        cb.1 - ca.1
    );
    assert!(
        (cb.0 - ca.0 - dx as f64).abs() < 0.01,
        "x shift {}",
        cb.0 - ca.0
    );
    assert!(
        (cb.1 - ca.1 - dy as f64).abs() < 0.01,
        "y shift {}",
        cb.1 - ca.1
    );

    // Depth is piecewise linear: the shifted map equals the original resampled at p − δ.
    let (mut moved, mut still) = (Vec::new(), Vec::new());
    let w = mb.window;
    for y in 0..w.height {
        for x in 0..w.width {
            let i = (y * w.width + x) as usize;
            if mb.mask[i] < 1.0 {
                continue;
            }
            let (px, py) = ((w.x0 + x) as f64 + 0.5, (w.y0 + y) as f64 + 0.5);
            if let Some(v) = bilinear(&ma, px - dx as f64, py - dy as f64) {
                moved.push((mb.depth[i] - v).abs() as f64);
            }
            if let Some(v) = bilinear(&ma, px, py) {
                still.push((mb.depth[i] - v).abs() as f64);
            }
        }
    }
    let (m, s) = (percentile(moved, 0.5), percentile(still, 0.5));
    eprintln!("depth vs original resampled: median {m:.5} px at p − δ, {s:.4} px at p");
    assert!(
        m < 0.01 && s > 10.0 * m,
        "median depth error: shifted {m:.4} px, unshifted {s:.4} px"
    );
}

#[test]
fn integer_shifts_move_the_window_only() {
    let pose = Pose::from_angles(0.1, 0.1, 0.0, 12.0, [200.0, 200.0]);
    let a = sphere_face(&pose);
    let b = face_of(
        a.landmarks
            .iter()
            .map(|p| [p[0] + 3.0, p[1] + 5.0, p[2]])
            .collect(),
    );
    let opts = RasterOptions::default();
    let (ma, mb) = (
        rasterize(&a, 500, 500, &opts),
        rasterize(&b, 500, 500, &opts),
    );
    assert_eq!(
        (mb.window.x0, mb.window.y0),
        (ma.window.x0 + 3, ma.window.y0 + 5)
    );
    // f32 coordinates relative to the window are not bit-identical after the shift, so a
    // pixel centre lying on a triangle edge may go to the neighbouring triangle: rare.
    let differ = ma
        .region
        .iter()
        .zip(&mb.region)
        .filter(|(p, q)| p != q)
        .count();
    assert!(
        differ * 2000 < ma.region.len(),
        "{differ} of {} labels differ",
        ma.region.len()
    );
    let worst = ma
        .mask
        .iter()
        .zip(&mb.mask)
        .map(|(p, q)| (p - q).abs())
        .fold(0.0, f32::max);
    assert!(worst < 1e-4, "{worst}");
}

fn region_at(maps: &FaceMaps, x: f32, y: f32) -> u8 {
    let w = maps.window;
    let (ix, iy) = (x.floor() as u32 - w.x0, y.floor() as u32 - w.y0);
    maps.region[(iy * w.width + ix) as usize]
}

fn mid(lm: &[[f32; 3]], a: usize, b: usize) -> (f32, f32) {
    ((lm[a][0] + lm[b][0]) / 2.0, (lm[a][1] + lm[b][1]) / 2.0)
}

#[test]
fn regions_are_labelled() {
    let pose = Pose::from_angles(0.0, 0.0, 0.0, 20.0, [200.0, 220.0]);
    let lm = pose.landmarks();
    let maps = rasterize(&face_of(lm.clone()), 400, 440, &RasterOptions::default());
    let r = |p: (f32, f32)| region_at(&maps, p.0, p.1);
    // Inside each eye opening (between the eyelids' centres 159/145 and 386/374).
    assert_eq!(r(mid(&lm, 159, 145)), Region::Eyes as u8);
    assert_eq!(r(mid(&lm, 386, 374)), Region::Eyes as u8);
    // Upper lip (between 0 on the outer and 13 on the inner contour), the mouth (13–14).
    assert_eq!(r(mid(&lm, 0, 13)), Region::Lips as u8);
    assert_eq!(r(mid(&lm, 13, 14)), Region::Lips as u8);
    assert_eq!(r(mid(&lm, 17, 14)), Region::Lips as u8);
    // Brow band: between the lower (52) and upper (105) brow lines.
    assert_eq!(r(mid(&lm, 52, 105)), Region::Brows as u8);
    assert_eq!(r(mid(&lm, 282, 334)), Region::Brows as u8);
    // Cheeks, forehead, chin and the nose's back are skin.
    for v in [50, 280, 151, 199, 6, 5] {
        assert_eq!(r((lm[v][0], lm[v][1])), Region::Skin as u8, "vertex {v}");
    }
    let count = |m: &FaceMaps, reg: Region| m.region.iter().filter(|&&x| x == reg as u8).count();
    assert!(count(&maps, Region::Eyes) > 500 && count(&maps, Region::Lips) > 1500);
    assert!(count(&maps, Region::Skin) > 20 * count(&maps, Region::Eyes));

    // Nostrils face down: they show when the nose is turned up (negative pitch), below the
    // nose tip and beside the columella.
    let up = Pose::from_angles(0.0, -0.6, 0.0, 20.0, [200.0, 220.0]);
    let lm = up.landmarks();
    let maps = rasterize(&face_of(lm.clone()), 400, 440, &RasterOptions::default());
    let w = maps.window;
    let (mut left, mut right) = (0, 0);
    for (i, &reg) in maps.region.iter().enumerate() {
        if reg == Region::Nostrils as u8 {
            let (x, y) = (
                (i as u32 % w.width + w.x0) as f32 + 0.5,
                (i as u32 / w.width + w.y0) as f32 + 0.5,
            );
            assert!(y > lm[1][1], "nostril pixel above the nose tip");
            assert!((x - lm[1][0]).abs() < (lm[129][0] - lm[358][0]).abs() / 2.0);
            if x < lm[1][0] {
                left += 1;
            } else {
                right += 1;
            }
        }
    }
    eprintln!("nostril pixels with the nose turned up: {left} left, {right} right");
    assert!(
        left > 30 && right > 30,
        "nostril pixels: {left} left, {right} right"
    );
}

#[test]
fn malformed_faces_give_empty_maps() {
    let opts = RasterOptions::default();
    let short = face_of(vec![[1.0, 1.0, 0.0]; 10]);
    assert_eq!(rasterize(&short, 100, 100, &opts).window.width, 0);
    let mut nan = Pose::from_angles(0.0, 0.0, 0.0, 5.0, [50.0, 50.0]).landmarks();
    nan[7][2] = f32::NAN;
    assert!(rasterize(&face_of(nan), 100, 100, &opts).normals.is_empty());
    let far = face_of(Pose::from_angles(0.0, 0.0, 0.0, 5.0, [5000.0, 50.0]).landmarks());
    let m = rasterize(&far, 100, 100, &opts);
    assert!(m.window.width == 0 && m.mask.is_empty());
    // Half off the image: clipped, maps sized to the window.
    let half = face_of(Pose::from_angles(0.0, 0.0, 0.0, 5.0, [0.0, 100.0]).landmarks());
    let m = rasterize(&half, 100, 100, &opts);
    assert_eq!(m.window.x0, 0);
    assert_eq!(m.mask.len(), (m.window.width * m.window.height) as usize);
    assert!(m.window.y0 + m.window.height <= 100);
}
