//! Speed of the model-free half of face geometry: rasterizing the normals n(v) of the paper's
//! eq. 1–2 and 16 (with depth, mask, regions) for one face of a 12-megapixel photo, and the
//! manual route's fit. Baseline in the same run: allocating and filling buffers the size of the
//! maps (the memory traffic no rasterizer can avoid).
//!
//! `RAYON_NUM_THREADS=1 cargo bench -p relight-face --no-default-features --bench raster`
//! for single-core numbers.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use relight_face::landmarks_file::{parse_landmarks, write_landmarks};
use relight_face::manual::{fit_feature_points, FeaturePoint, Pose};
use relight_face::raster::{normals_rgb, rasterize, RasterOptions};
use relight_face::{Face, FaceMaps};

fn face(scale: f64, centre: [f64; 2]) -> Face {
    let landmarks = Pose::from_angles(0.25, -0.1, 0.05, scale, centre).landmarks();
    Face {
        bbox: [0.0; 4],
        score: 1.0,
        landmarks,
    }
}

fn bench(c: &mut Criterion) {
    // A 4000×3000 photo with a face filling ~1500×1800 pixels.
    let big = face(100.0, [2000.0, 1500.0]);
    let opts = RasterOptions::default();
    let maps = rasterize(&big, 4000, 3000, &opts);
    let n = (maps.window.width * maps.window.height) as usize;
    eprintln!(
        "12-MP face window: {}×{}",
        maps.window.width, maps.window.height
    );

    c.bench_function("baseline: fill map-sized buffers (12-MP face)", |b| {
        b.iter(|| {
            let m = FaceMaps {
                window: maps.window,
                normals: vec![[1.0f32; 3]; black_box(n)],
                depth: vec![1.0f32; n],
                mask: vec![1.0f32; n],
                region: vec![1u8; n],
            };
            black_box(m)
        })
    });
    c.bench_function("rasterize 12-MP face", |b| {
        b.iter(|| black_box(rasterize(black_box(&big), 4000, 3000, &opts)))
    });
    let hard = RasterOptions { feather: 0.0 };
    c.bench_function("rasterize 12-MP face, no feather", |b| {
        b.iter(|| black_box(rasterize(black_box(&big), 4000, 3000, &hard)))
    });
    let small = face(12.0, [256.0, 256.0]);
    c.bench_function("rasterize 512² face", |b| {
        b.iter(|| black_box(rasterize(black_box(&small), 512, 512, &opts)))
    });
    c.bench_function("normals_rgb 512²", |b| {
        let m = rasterize(&small, 512, 512, &opts);
        b.iter(|| black_box(normals_rgb(512, 512, std::slice::from_ref(&m))))
    });

    let points: Vec<FeaturePoint> = [33u16, 133, 362, 263, 1, 61, 291, 152]
        .iter()
        .map(|&i| FeaturePoint {
            index: i,
            xy: [
                small.landmarks[i as usize][0],
                small.landmarks[i as usize][1],
            ],
        })
        .collect();
    c.bench_function("manual fit, 8 points", |b| {
        b.iter(|| black_box(fit_feature_points(black_box(&points), 512, 512).unwrap()))
    });

    let text = write_landmarks(512, 512, std::slice::from_ref(&small)).unwrap();
    c.bench_function("parse landmarks.json (1 face)", |b| {
        b.iter(|| black_box(parse_landmarks(black_box(text.as_bytes())).unwrap()))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
