//! Benchmark of the person matte on a 1-megapixel photo: the whole `Matting::matte`, its parts
//! (model, guided filter, full-resolution step), and two baselines timed in the same run: a plain
//! bilinear resize of the model's output to full resolution, and decoding the photo.
//!
//! The photo is `../shared/data/faces/obama.jpg` (910×1137, 1.03 MP) where present, else the
//! committed astronaut.png upscaled to 1024×1024. The measurement is the process's **CPU time**
//! (the sum over its threads of the on-CPU nanoseconds in `/proc/self/task/*/schedstat`, Linux),
//! not wall time, so that a loaded machine does not inflate it; one thread keeps it comparable
//! with wall time: `RAYON_NUM_THREADS=1 cargo bench -p relight-head --bench matte`.

use criterion::measurement::{Measurement, ValueFormatter};
use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use image::RgbImage;
use relight_head::matte::guided::{apply_full, coefficients, downsample_area, resize_bilinear};
use relight_head::matte::{MatteModel, Matting};

/// CPU time of this process in nanoseconds, all threads.
fn cpu_ns() -> u64 {
    let mut total = 0;
    for t in std::fs::read_dir("/proc/self/task")
        .expect("/proc/self/task (Linux)")
        .flatten()
    {
        if let Ok(s) = std::fs::read_to_string(t.path().join("schedstat")) {
            total += s
                .split_whitespace()
                .next()
                .and_then(|v| v.parse::<u64>().ok())
                .unwrap_or(0);
        }
    }
    total
}

/// Criterion measurement: CPU time ([`cpu_ns`]).
struct CpuTime;

impl Measurement for CpuTime {
    type Intermediate = u64;
    type Value = u64;
    fn start(&self) -> u64 {
        cpu_ns()
    }
    fn end(&self, i: u64) -> u64 {
        cpu_ns().saturating_sub(i)
    }
    fn add(&self, a: &u64, b: &u64) -> u64 {
        a + b
    }
    fn zero(&self) -> u64 {
        0
    }
    fn to_f64(&self, v: &u64) -> f64 {
        *v as f64
    }
    fn formatter(&self) -> &dyn ValueFormatter {
        &CpuFormatter
    }
}

/// Shows CPU nanoseconds as CPU milliseconds.
struct CpuFormatter;

impl ValueFormatter for CpuFormatter {
    fn scale_values(&self, _typical: f64, values: &mut [f64]) -> &'static str {
        values.iter_mut().for_each(|v| *v /= 1e6);
        "ms CPU"
    }
    fn scale_throughputs(
        &self,
        _typical: f64,
        _t: &Throughput,
        values: &mut [f64],
    ) -> &'static str {
        values.iter_mut().for_each(|v| *v /= 1e6);
        "ms CPU"
    }
    fn scale_for_machines(&self, _values: &mut [f64]) -> &'static str {
        "ns CPU"
    }
}

fn photo() -> (Vec<u8>, RgbImage, &'static str) {
    let p = relight_testdata::shared_root().join("data/faces/obama.jpg");
    if let Ok(bytes) = std::fs::read(&p) {
        let img = image::load_from_memory(&bytes).unwrap().to_rgb8();
        return (bytes, img, "obama.jpg");
    }
    let p = relight_testdata::repo("data/astronaut.png");
    let bytes = std::fs::read(&p).unwrap();
    let img = image::load_from_memory(&bytes).unwrap().to_rgb8();
    let img = image::imageops::resize(&img, 1024, 1024, image::imageops::FilterType::Triangle);
    (bytes, img, "astronaut.png ×2")
}

fn bench(c: &mut Criterion<CpuTime>) {
    let (bytes, img, name) = photo();
    let m = Matting::new().unwrap();
    let (w, h) = (img.width() as usize, img.height() as usize);
    eprintln!("photo: {name}, {w}×{h} ({:.2} MP)", (w * h) as f64 / 1e6);
    let mut g = c.benchmark_group("matte_1mp");
    g.sample_size(30);
    g.bench_function("matte (whole)", |b| {
        b.iter(|| m.matte(black_box(&img)).unwrap())
    });

    let model = MatteModel::General;
    let (mw, mh) = model.size();
    let input = vec![0.5f32; mw * mh * 3];
    g.bench_function("model only", |b| {
        b.iter(|| m.run_model(model, black_box(&input)).unwrap())
    });

    let f = w.max(h).div_ceil(m.params().working_size as usize);
    g.bench_function("area downsample to working size", |b| {
        b.iter(|| downsample_area(black_box(&img), f))
    });
    let (guide, ww, wh) = downsample_area(&img, f);
    let prob = m.model_mask(&img, model).unwrap();
    let p = resize_bilinear(&prob, mw, mh, ww, wh);
    let r = ((m.params().radius * ww.max(wh) as f32).round() as usize).max(1);
    g.bench_function("guided coefficients at working size", |b| {
        b.iter(|| coefficients(black_box(&guide), black_box(&p), ww, wh, r, m.params().eps))
    });
    let coef = coefficients(&guide, &p, ww, wh, r, m.params().eps);
    g.bench_function("full-resolution step", |b| {
        b.iter(|| apply_full(black_box(&coef), black_box(&img)))
    });

    g.bench_function("baseline: bilinear resize of the model output", |b| {
        b.iter(|| resize_bilinear(black_box(&prob), mw, mh, w, h))
    });
    g.bench_function("baseline: decode the photo", |b| {
        b.iter(|| image::load_from_memory(black_box(&bytes)).unwrap())
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().with_measurement(CpuTime);
    targets = bench
}
criterion_main!(benches);
