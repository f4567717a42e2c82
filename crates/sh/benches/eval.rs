//! E(n) (the radiance map of eq. 16) at 8 million normals, next to a memcpy of the same bytes in
//! the same run: the copy is the floor any evaluator that reads 12 bytes and writes 12 bytes per
//! normal must pay. Run with `cargo bench -p relight-sh --bench eval`; target ≥ 400 M normals/s
//! on 2 cores.

use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use relight_sh::eval::{eval_batch, eval_batch_soa};
use relight_sh::lights::Light;
use relight_sh::plausible::nearest_nonnegative;
use relight_sh::ShRgb;

const N: usize = 8 * 1024 * 1024;

fn normals() -> Vec<[f32; 3]> {
    relight_sh::plausible::fibonacci_sphere(N)
}

fn lighting() -> ShRgb {
    let key = Light::Disc {
        direction: [-1.0, 1.0, 1.0],
        radius_deg: 20.0,
        color: [1.0, 0.9, 0.8],
        intensity: 0.9,
    };
    let fill = Light::Ambient {
        color: [1.0; 3],
        intensity: 0.15,
    };
    relight_sh::lights::sum_lights(&[key, fill]).unwrap()
}

fn bench_eval(c: &mut Criterion) {
    let ns = normals();
    let sh = lighting();
    let mut out = vec![[0.0f32; 3]; N];
    let mut g = c.benchmark_group("8M normals");
    g.throughput(Throughput::Elements(N as u64));
    g.sample_size(20);
    g.bench_function("memcpy 96 MiB (baseline)", |b| {
        b.iter(|| {
            out.copy_from_slice(black_box(&ns));
            black_box(&out);
        })
    });
    g.bench_function("eval_batch (AoS, rayon)", |b| {
        b.iter(|| {
            eval_batch(black_box(&sh), black_box(&ns), &mut out);
            black_box(&out);
        })
    });
    let planes: Vec<Vec<f32>> = (0..3).map(|k| ns.iter().map(|n| n[k]).collect()).collect();
    let (mut r, mut gg, mut bb) = (vec![0.0f32; N], vec![0.0f32; N], vec![0.0f32; N]);
    g.bench_function("eval_batch_soa (SoA, rayon)", |b| {
        b.iter(|| {
            eval_batch_soa(
                black_box(&sh),
                [&planes[0], &planes[1], &planes[2]],
                [&mut r, &mut gg, &mut bb],
            );
            black_box(&r);
        })
    });
    g.finish();
}

fn bench_editor(c: &mut Criterion) {
    // What the editor runs on a drag: repair a non-physical edit.
    let mut sh = lighting();
    sh.0[3] = [2.0, 1.5, 1.0];
    sh.0[8] = [-0.6, -0.6, -0.6];
    c.bench_function("nearest_nonnegative (editor edit)", |b| {
        b.iter(|| black_box(nearest_nonnegative(black_box(&sh))))
    });
}

criterion_group!(benches, bench_eval, bench_editor);
criterion_main!(benches);
