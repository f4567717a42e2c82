//! Speed of the §5.1 repair on a 1-megapixel synthetic face (1024 × 1024 window): detection and
//! synthesis with about 5 % outliers, and both with none, against the ratio image itself
//! (eq. 13, one multiply per channel) as the baseline measured in the same run.
// Pixel-index loops read clearer than iterator chains over several parallel buffers.
#![allow(clippy::needless_range_loop)]

#[path = "../tests/common/mod.rs"]
mod common;

use common::*;
use criterion::{black_box, criterion_group, criterion_main, Criterion};
use relight_repair::{detect_outliers, repair, OutlierMask, OutlierOptions, RepairOptions};

const SIZE: usize = 1024;

fn bench(c: &mut Criterion) {
    let scene = face(SIZE, SIZE, false);
    let new = light([0.1, 0.3, 0.95], [0.8; 3], [0.25; 3]);
    // A warm key light from the left whose blue fill is almost nil: the rim of the right
    // cheek has a crushed blue channel (about 5 % of the skin).
    let cast = light([-0.64, 0.1, 0.78], [1.0, 0.75, 0.45], [0.08, 0.05, 0.001]);
    let neutral = light([0.0, 0.2, 1.0], [0.7; 3], [0.2; 3]);
    let ex5 = experiment(&scene, &cast, &new, SKIN_ALBEDO);
    let ex0 = experiment(&scene, &neutral, &new, SKIN_ALBEDO);
    let input = |ex: &'static Experiment| {
        repair_input(scene_static(), ex).with_new_shading(&ex.new_shading)
    };
    // Leak the fixtures so the inputs can borrow them for the whole bench.
    SCENE.set(scene).ok();
    let ex5: &'static Experiment = Box::leak(Box::new(ex5));
    let ex0: &'static Experiment = Box::leak(Box::new(ex0));
    let in5 = input(ex5);
    let in0 = input(ex0);
    let opts = OutlierOptions::default();
    let m5 = detect_outliers(&in5, &opts).unwrap();
    let m0 = detect_outliers(&in0, &opts).unwrap();
    eprintln!(
        "1 MP window: {} skin px; cast: {} outliers ({:.2} %), neutral: {} outliers",
        m5.skin_pixels,
        m5.outliers,
        100.0 * m5.share(),
        m0.outliers
    );
    assert!(m0.is_empty());
    let empty = OutlierMask::empty(SIZE, SIZE);

    let mut g = c.benchmark_group("repair_1mp");
    g.sample_size(10);
    g.bench_function("baseline_ratio_image", |b| {
        b.iter(|| {
            let out: Vec<[f32; 3]> = ex5
                .original
                .iter()
                .zip(&ex5.ratio)
                .map(|(o, r)| [o[0] * r[0], o[1] * r[1], o[2] * r[2]])
                .collect();
            black_box(out)
        })
    });
    g.bench_function("detect_no_outliers", |b| {
        b.iter(|| black_box(detect_outliers(&in0, &opts).unwrap()))
    });
    g.bench_function("repair_no_outliers", |b| {
        b.iter(|| black_box(repair(&in0, &empty, &RepairOptions::default()).unwrap()))
    });
    g.bench_function("detect_5pct", |b| {
        b.iter(|| black_box(detect_outliers(&in5, &opts).unwrap()))
    });
    g.bench_function("repair_5pct", |b| {
        b.iter(|| black_box(repair(&in5, &m5, &RepairOptions::default()).unwrap()))
    });
    g.finish();
}

static SCENE: std::sync::OnceLock<Scene> = std::sync::OnceLock::new();

fn scene_static() -> &'static Scene {
    SCENE.get().expect("scene set before use")
}

criterion_group!(benches, bench);
criterion_main!(benches);
