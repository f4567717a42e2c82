//! `relight transfer`-like end to end on a 640×480 JPEG (issue 7: ≤ 100 ms wall, model loading
//! included), and its stages: model loading, decoding (the baseline: decode + encode of the same
//! photo), analysis of the photo and the reference (detection, mesh, rasterization, eq. 16),
//! relighting (eq. 13) and encoding. The photo is astronaut (the committed data/astronaut.png) resized to 480 rows and
//! padded to 640 columns; the reference is the same photo mirrored, so its light differs.

use criterion::{criterion_group, criterion_main, Criterion};
use relight::{
    target, AnalyzeOptions, FaceAnalysis, Keep, LoadedPhoto, RelightJob, RelightOptions, Relighter,
    ShRgb,
};
use relight_photo::{encode_to_vec, ImageFormat, Limits, SaveOptions};

/// A 640×480 JPEG of astronaut (and its mirror image).
fn jpegs() -> (Vec<u8>, Vec<u8>) {
    let path = relight_testdata::repo("data/astronaut.png");
    let img = image::open(&path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .to_rgb8();
    let small = image::imageops::resize(&img, 480, 480, image::imageops::FilterType::Triangle);
    let mut canvas = image::RgbImage::from_pixel(640, 480, image::Rgb([90, 90, 90]));
    image::imageops::replace(&mut canvas, &small, 80, 0);
    let mirror = image::imageops::flip_horizontal(&canvas);
    let enc = |im: image::RgbImage| {
        encode_to_vec(
            &image::DynamicImage::ImageRgb8(im),
            ImageFormat::Jpeg,
            &SaveOptions::default(),
        )
        .unwrap()
    };
    (enc(canvas), enc(mirror))
}

/// One job per face: the transfer (eq. 13) to `light`.
fn transfer_jobs<'a>(faces: &'a [FaceAnalysis], light: &ShRgb) -> Vec<RelightJob<'a>> {
    faces
        .iter()
        .map(|f| RelightJob {
            analysis: f,
            target: target::transferred(f, light, Keep::default()),
        })
        .collect()
}

fn transfer_once(relighter: &Relighter, photo: &[u8], reference: &[u8]) -> Vec<u8> {
    let limits = Limits::default();
    let p = LoadedPhoto::decode(photo, &limits, None).unwrap();
    let r = LoadedPhoto::decode(reference, &limits, None).unwrap();
    let faces = relighter.analyze(&p, &AnalyzeOptions::default()).unwrap();
    let refs = relighter.analyze(&r, &AnalyzeOptions::default()).unwrap();
    let light = refs[0].estimate.sh;
    let jobs = transfer_jobs(&faces, &light);
    let relit = relight::relight_faces(&p, &jobs, &RelightOptions::default()).unwrap();
    let out = p.encode(&relit).unwrap();
    encode_to_vec(&out, ImageFormat::Jpeg, &SaveOptions::like(&p.photo)).unwrap()
}

fn bench(c: &mut Criterion) {
    let (photo, reference) = jpegs();
    let limits = Limits::default();
    let mut g = c.benchmark_group("transfer_640x480");
    g.sample_size(10);
    g.bench_function("end_to_end_with_model_loading", |b| {
        b.iter(|| {
            let relighter = Relighter::with_models().unwrap();
            transfer_once(&relighter, &photo, &reference)
        })
    });
    let relighter = Relighter::with_models().unwrap();
    g.bench_function("end_to_end_models_loaded", |b| {
        b.iter(|| transfer_once(&relighter, &photo, &reference))
    });
    g.bench_function("stage_model_loading", |b| {
        b.iter(|| Relighter::with_models().unwrap())
    });
    g.bench_function("baseline_decode_encode", |b| {
        b.iter(|| {
            let p = LoadedPhoto::decode(&photo, &limits, None).unwrap();
            encode_to_vec(
                &p.photo.image,
                ImageFormat::Jpeg,
                &SaveOptions::like(&p.photo),
            )
            .unwrap()
        })
    });
    g.bench_function("stage_decode_to_linear", |b| {
        b.iter(|| LoadedPhoto::decode(&photo, &limits, None).unwrap())
    });
    let p = LoadedPhoto::decode(&photo, &limits, None).unwrap();
    g.bench_function("stage_analyze_one_photo", |b| {
        b.iter(|| relighter.analyze(&p, &AnalyzeOptions::default()).unwrap())
    });
    let faces = relighter.analyze(&p, &AnalyzeOptions::default()).unwrap();
    let light = relighter
        .analyze(
            &LoadedPhoto::decode(&reference, &limits, None).unwrap(),
            &AnalyzeOptions::default(),
        )
        .unwrap()[0]
        .estimate
        .sh;
    let jobs = transfer_jobs(&faces, &light);
    g.bench_function("stage_relight", |b| {
        b.iter(|| relight::relight_faces(&p, &jobs, &RelightOptions::default()).unwrap())
    });
    let relit = relight::relight_faces(&p, &jobs, &RelightOptions::default()).unwrap();
    g.bench_function("stage_encode_jpeg", |b| {
        b.iter(|| {
            let out = p.encode(&relit).unwrap();
            encode_to_vec(&out, ImageFormat::Jpeg, &SaveOptions::like(&p.photo)).unwrap()
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
