//! Speed of the ratio-image relighting (eq. 13) of a 12-megapixel photo with a face window covering
//! the whole frame (every pixel inside the mask: the worst case), against copying the same image
//! bytes (`copy_from_slice`, a memcpy) measured in the same run: the fused kernel ([`relight_window`]),
//! and the route the library's `relight::relight_faces` takes (a ratio image, the bound on implausible
//! brightening over skin — each pixel judged by itself, and by the local mean of its kind as the
//! library now bounds — then the ratio applied through the mask).
#![allow(clippy::needless_range_loop)] // index loops mirror the math

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use relight_ratio::{
    apply_ratio, bound_ratio, bound_ratio_local, ratio_image, relight_window, LocalMean,
    RatioOptions,
};
use relight_sh::ShRgb;

const W: usize = 4000;
const H: usize = 3000;

fn bench(c: &mut Criterion) {
    let mut old = ShRgb::ZERO;
    let mut new = ShRgb::ZERO;
    for i in 0..9 {
        for ch in 0..3 {
            old.0[i][ch] =
                [1.3, 0.1, 0.5, 0.3, 0.05, 0.08, 0.1, 0.07, 0.02][i] * (1.0 - 0.1 * ch as f32);
            new.0[i][ch] =
                [1.2, -0.2, 0.4, -0.4, 0.03, -0.05, 0.12, 0.02, -0.04][i] * (1.0 + 0.1 * ch as f32);
        }
    }
    let normals: Vec<[f32; 3]> = (0..W * H)
        .map(|i| {
            let (x, y) = (
                (i % W) as f32 / W as f32 * 1.6 - 0.8,
                (i / W) as f32 / H as f32 * 1.6 - 0.8,
            );
            let z = (1.0 - x * x - y * y).max(0.0).sqrt();
            [x, y, z]
        })
        .collect();
    let mask = vec![1.0f32; W * H];
    let src: Vec<[f32; 3]> = (0..W * H)
        .map(|i| [(i % 251) as f32 / 251.0, 0.4, 0.3])
        .collect();
    let mut img = src.clone();
    let mut copy = vec![[0.0f32; 3]; W * H];
    let opts = RatioOptions::default();

    let mut g = c.benchmark_group("relight_12mp");
    g.sample_size(20);
    g.bench_function("memcpy_image_bytes", |b| {
        b.iter(|| {
            copy.copy_from_slice(black_box(&src));
            black_box(&copy);
        })
    });
    // The image is restored before every timed call (untimed): relighting the same buffer in place
    // again and again multiplies each pixel by its ratio each time, and pixels with a ratio < 1
    // would sink into subnormals, whose arithmetic is many times slower than the real case.
    let restored = |iters: u64, img: &mut Vec<[f32; 3]>, f: &dyn Fn(&mut [[f32; 3]])| {
        let mut total = std::time::Duration::ZERO;
        for _ in 0..iters {
            img.copy_from_slice(&src);
            let t = std::time::Instant::now();
            f(black_box(img.as_mut_slice()));
            total += t.elapsed();
        }
        total
    };
    g.bench_function("relight_full_frame", |b| {
        b.iter_custom(|iters| {
            restored(iters, &mut img, &|img| {
                relight_window(img, W, (0, 0, W, H), &normals, &mask, &old, &new, &opts).unwrap()
            })
        })
    });
    // The library's route. Every pixel is skin; ρ_max 1.5 bounds the brightest part of `src`.
    let skin = vec![true; W * H];
    g.bench_function("ratio_bound_apply_full_frame", |b| {
        b.iter_custom(|iters| {
            restored(iters, &mut img, &|img| {
                let mut r = ratio_image((W, H), black_box(&normals), &old, &new, &opts).unwrap();
                bound_ratio(&mut r, &src, &normals, &skin, &new, 1.5).unwrap();
                apply_ratio(img, W, (0, 0, W, H), &r, &mask).unwrap();
            })
        })
    });
    // The same with the bound judging each pixel by the local mean of its kind (all skin here,
    // cells of 1/50 of the frame), as the library now bounds: the means' grid, then the bound
    // row by row.
    let class = vec![1u8; W * H];
    g.bench_function("ratio_local_bound_apply_full_frame", |b| {
        b.iter_custom(|iters| {
            restored(iters, &mut img, &|img| {
                let mut r = ratio_image((W, H), black_box(&normals), &old, &new, &opts).unwrap();
                let local = LocalMean::new(&src, &class, W, H, W / 50);
                bound_ratio_local(&mut r, &src, &class, &local, &normals, &new, 1.5).unwrap();
                apply_ratio(img, W, (0, 0, W, H), &r, &mask).unwrap();
            })
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
