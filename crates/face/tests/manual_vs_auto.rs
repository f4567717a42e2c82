//! The check of the paper's §6 manual route on astronaut.png: 8 clicked points give
//! normals n(v) (eq. 1–2, 16) within 15° (median, skin) of the automatic route's. The 8 are the
//! four eye corners, the nose tip, the chin and the two sides of the face (234, 454): points a
//! person finds, spread over the face so they pin its pitch. (Eight inner points, with the mouth
//! corners instead of the face sides, land at the limit on this smiling face: printed, see
//! docs/notes/face-geometry.md.)
//!
//! The clicks are the automatic landmarks of those 8 points moved by up to ±2 px in a fixed
//! pattern, as a person's clicks would be. Two automatic routes are compared:
//! - MediaPipe's own Python face mesh on astronaut.png (`tests/data/astronaut_mediapipe.json`,
//!   committed; the project's mesh matches it within 1 px): runs without the models;
//! - this crate's `FaceFinder` on the photo itself (feature `models`, the committed data/astronaut.png).

use relight_face::manual::{fit_feature_points, FeaturePoint};
use relight_face::raster::{rasterize, RasterOptions};
use relight_face::{Face, FaceMaps, Region};

const EIGHT: [u16; 8] = [33, 133, 362, 263, 1, 152, 234, 454];
const INNER: [u16; 8] = [33, 133, 362, 263, 1, 61, 291, 152];
const JITTER: [[f32; 2]; 8] = [
    [2.0, -1.0],
    [-1.5, 2.0],
    [1.0, 1.5],
    [-2.0, -2.0],
    [0.5, 2.0],
    [2.0, 0.0],
    [-1.0, 1.0],
    [0.0, -2.0],
];

fn clicks(auto: &Face, ids: &[u16; 8]) -> Vec<FeaturePoint> {
    ids.iter()
        .zip(JITTER)
        .map(|(&i, d)| {
            let p = auto.landmarks[i as usize];
            FeaturePoint {
                index: i,
                xy: [p[0] + d[0], p[1] + d[1]],
            }
        })
        .collect()
}

/// Median angle (degrees) between the normals of two maps over pixels that are skin in both,
/// and the number of such pixels.
fn median_skin_angle(a: &FaceMaps, b: &FaceMaps) -> (f64, usize) {
    let mut errs = Vec::new();
    let (wa, wb) = (a.window, b.window);
    for y in wa.y0.max(wb.y0)..(wa.y0 + wa.height).min(wb.y0 + wb.height) {
        for x in wa.x0.max(wb.x0)..(wa.x0 + wa.width).min(wb.x0 + wb.width) {
            let i = ((y - wa.y0) * wa.width + (x - wa.x0)) as usize;
            let j = ((y - wb.y0) * wb.width + (x - wb.x0)) as usize;
            if a.region[i] == Region::Skin as u8 && b.region[j] == Region::Skin as u8 {
                let (p, q) = (a.normals[i], b.normals[j]);
                let d = (p[0] * q[0] + p[1] * q[1] + p[2] * q[2]) as f64;
                errs.push(d.clamp(-1.0, 1.0).acos().to_degrees());
            }
        }
    }
    assert!(!errs.is_empty(), "no skin pixel in common");
    errs.sort_by(f64::total_cmp);
    (errs[errs.len() / 2], errs.len())
}

fn compare(name: &str, auto: &Face, width: u32, height: u32, ids: &[u16; 8]) -> f64 {
    let fit = fit_feature_points(&clicks(auto, ids), width, height).unwrap();
    let opts = RasterOptions::default();
    let (ma, mm) = (
        rasterize(auto, width, height, &opts),
        rasterize(&fit.face, width, height, &opts),
    );
    let (med, n) = median_skin_angle(&ma, &mm);
    let lm_err: f32 = auto
        .landmarks
        .iter()
        .zip(&fit.face.landmarks)
        .map(|(p, q)| (p[0] - q[0]).hypot(p[1] - q[1]))
        .sum::<f32>()
        / auto.landmarks.len() as f32;
    eprintln!(
        "{name}, points {ids:?}: manual (8 clicks ±2 px) vs automatic: median skin normal angle {med:.2}° over {n} px; \
         mean landmark distance {lm_err:.2} px; pose residual {:.2} px RMS",
        fit.rms_residual
    );
    // astronaut's face is ~95 px across: ~7000 skin pixels.
    assert!(n > 3000, "{n} skin pixels");
    med
}

#[test]
fn manual_route_agrees_with_mediapipe_on_astronaut() {
    let v: serde_json::Value =
        serde_json::from_str(include_str!("data/astronaut_mediapipe.json")).unwrap();
    let landmarks: Vec<[f32; 3]> = v["landmarks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| [0, 1, 2].map(|k| p[k].as_f64().unwrap() as f32))
        .collect();
    let (w, h) = (
        v["width"].as_u64().unwrap() as u32,
        v["height"].as_u64().unwrap() as u32,
    );
    let auto = Face {
        bbox: [0.0; 4],
        score: 1.0,
        landmarks,
    };
    compare("astronaut, MediaPipe Python mesh", &auto, w, h, &INNER);
    let med = compare("astronaut, MediaPipe Python mesh", &auto, w, h, &EIGHT);
    assert!(med <= 15.0, "median {med:.2}° > 15°");
}

#[cfg(feature = "models")]
#[test]
fn manual_route_agrees_with_the_automatic_route_on_astronaut() {
    let path = relight_testdata::repo("data/astronaut.png");
    let img = relight_photo::load(&path, &relight_photo::Limits::default())
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .to_rgb8();
    let faces = relight_face::FaceFinder::new()
        .unwrap()
        .find_faces(&img)
        .unwrap();
    assert_eq!(faces.len(), 1, "astronaut.png has one face");
    compare(
        "astronaut, FaceFinder",
        &faces[0],
        img.width(),
        img.height(),
        &INNER,
    );
    let med = compare(
        "astronaut, FaceFinder",
        &faces[0],
        img.width(),
        img.height(),
        &EIGHT,
    );
    assert!(med <= 15.0, "median {med:.2}° > 15°");
}
