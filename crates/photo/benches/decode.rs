//! Photo IO speed on a 12-megapixel photo: JPEG decode, the §6 transfer to linear and back, and
//! the RGB8 copy for the detector, each next to a memcpy of the same bytes measured in the same
//! run (the floor any pass over the pixels pays).
//!
//! The photo is the committed data/astronaut.png upscaled to 4000×3000 (Catmull-Rom) and
//! encoded as a quality-90 JPEG in the setup. Run: `cargo bench -p relight-photo --bench decode`.

use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use image::{imageops::FilterType, DynamicImage, ImageFormat};
use relight_photo::{decode, encode_to_vec, Limits, SaveOptions, Transfer};

fn bench(c: &mut Criterion) {
    let astronaut = relight_testdata::repo("data/astronaut.png");
    let small = relight_photo::load(&astronaut, &Limits::default()).unwrap();
    let big = small.image.resize_exact(4000, 3000, FilterType::CatmullRom);
    let big = DynamicImage::ImageRgb8(big.to_rgb8());
    let opts = SaveOptions {
        jpeg_quality: 90,
        ..SaveOptions::default()
    };
    let jpeg = encode_to_vec(&big, ImageFormat::Jpeg, &opts).unwrap();
    let photo = decode(&jpeg, &Limits::default()).unwrap();
    let rgb_bytes = photo.image.as_bytes().to_vec();
    let linear = photo.to_linear(Transfer::Srgb);
    let linear_bytes = vec![0u8; linear.data.len() * 12];

    let mut g = c.benchmark_group("photo_12mp");
    g.sample_size(10);
    g.throughput(Throughput::Bytes(rgb_bytes.len() as u64));
    g.bench_function("memcpy_rgb8_36MB", |b| {
        let mut dst = vec![0u8; rgb_bytes.len()];
        b.iter(|| {
            dst.copy_from_slice(black_box(&rgb_bytes));
            black_box(&dst);
        })
    });
    g.bench_function("fresh_vec_rgb8_36MB", |b| {
        b.iter(|| black_box(&rgb_bytes).to_vec())
    });
    g.bench_function("decode_jpeg", |b| {
        b.iter(|| decode(black_box(&jpeg), &Limits::default()).unwrap())
    });
    g.bench_function("to_rgb8", |b| b.iter(|| black_box(&photo).to_rgb8()));
    g.bench_function("to_linear_srgb", |b| {
        b.iter(|| black_box(&photo).to_linear(Transfer::Srgb))
    });
    g.bench_function("to_linear_into_srgb", |b| {
        let mut out = photo.to_linear(Transfer::Srgb);
        b.iter(|| black_box(&photo).to_linear_into(Transfer::Srgb, &mut out))
    });
    g.bench_function("image_from_linear_srgb", |b| {
        b.iter(|| {
            photo
                .image_from_linear(black_box(&linear), Transfer::Srgb)
                .unwrap()
        })
    });
    g.throughput(Throughput::Bytes(linear_bytes.len() as u64));
    g.bench_function("memcpy_linear_144MB", |b| {
        let mut dst = vec![0u8; linear_bytes.len()];
        b.iter(|| {
            dst.copy_from_slice(black_box(&linear_bytes));
            black_box(&dst);
        })
    });
    // What every function returning a new 144 MB buffer pays: allocation and first touch.
    g.bench_function("fresh_vec_144MB", |b| {
        b.iter(|| {
            let mut v = vec![0u8; linear_bytes.len()];
            v.copy_from_slice(black_box(&linear_bytes));
            v
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
