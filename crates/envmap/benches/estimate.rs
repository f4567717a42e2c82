//! Speed of the estimation of eq. 16 on a 200k-pixel synthetic face, robust iterations included,
//! against a baseline that only reads the same inputs once (a sum), measured in the same run.
//! (Everything runs on all cores through rayon; `RAYON_NUM_THREADS=1` gives the one-core time.)
#![allow(clippy::needless_range_loop)] // index loops mirror the math

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use relight_envmap::{estimate, BackMode, EstimateOptions};

#[path = "../tests/common/mod.rs"]
mod common;

fn bench(c: &mut Criterion) {
    // 582² pixels of which ~200k are inside the face's ellipse.
    let face = common::face(582, 0.25);
    let irr = common::ambient([0.12, 0.12, 0.13]).add(&common::directional(
        common::unit([0.45, 0.4, 0.8]),
        [0.46, 0.45, 0.42],
    ));
    let img = common::render_sh(&face, &irr);
    let prior: Vec<f32> = face
        .mask
        .iter()
        .map(|&m| if m > 0.5 { 1.0 } else { 0.0 })
        .collect();
    // Only the face's pixels are passed, as the pipeline does with a skin mask.
    let keep: Vec<usize> = (0..img.len()).filter(|&i| prior[i] > 0.0).collect();
    let rgb: Vec<[f32; 3]> = keep.iter().map(|&i| img[i]).collect();
    let normals: Vec<[f32; 3]> = keep.iter().map(|&i| face.normals[i]).collect();
    let w = vec![1.0f32; keep.len()];
    eprintln!("face pixels: {}", rgb.len());

    let mut g = c.benchmark_group("estimate_200k");
    g.bench_function("baseline_read_inputs", |b| {
        b.iter(|| {
            let mut s = [0.0f32; 7];
            for ((p, n), w) in rgb.iter().zip(&normals).zip(&w) {
                s[0] += p[0];
                s[1] += p[1];
                s[2] += p[2];
                s[3] += n[0];
                s[4] += n[1];
                s[5] += n[2];
                s[6] += w;
            }
            black_box(s)
        })
    });
    let default_sub = EstimateOptions::default().subsample;
    for (name, back, robust, subsample) in [
        ("robust_auto", BackMode::Auto, true, default_sub),
        ("robust_dark", BackMode::Dark, true, default_sub),
        ("robust_symmetric", BackMode::Symmetric, true, default_sub),
        ("plain_none", BackMode::None, false, default_sub),
        // Half the default subsample, for comparison in the same run.
        ("robust_dark_subsample_4096", BackMode::Dark, true, 4096),
    ] {
        let o = EstimateOptions {
            back,
            robust,
            subsample,
            ..EstimateOptions::default()
        };
        g.bench_function(name, |b| {
            b.iter(|| estimate(black_box(&rgb), black_box(&normals), black_box(&w), &o).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
