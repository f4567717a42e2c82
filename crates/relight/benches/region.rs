//! A whole-head relight against the face-only route on a 12-megapixel JPEG (issue 13: within
//! 2×), end to end in the process as `relight rotate --yaw 30` runs it with the models loaded:
//! decode and conversion to linear, analysis (detection, mesh, rasterization, eq. 16; for the
//! head also the person matte and the head's geometry), the ratio image of eq. 8/13 with its
//! bounds and the §5.1 repair, conversion back and JPEG encoding. Baseline in the same run:
//! decoding and re-encoding the same JPEG.
//!
//! The photo is `../shared/data/faces/obama.jpg` scaled 3.5× (3185×3979) where the reference
//! data is there, else the committed astronaut.png scaled 7× (3584×3584). Before criterion runs,
//! a plain loop times the three routes interleaved (so a busy machine slows them alike) and
//! prints the medians and the ratios, then the stage profile of one whole-head relight and of
//! the baseline (`relight::profile`, what `relight --timings rotate` prints; issue 14):
//!
//!     cargo bench -p relight --bench region

use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion};
use relight::profile::{stage, Profile};
use relight::{
    target, AnalyzeOptions, LinearImage, RelightJob, RelightOptions, RelightRegion, Relighter,
    Rotation,
};
use relight_photo::{encode_to_vec, ImageFormat, Limits, SaveOptions};

fn jpeg_12mp() -> (String, Vec<u8>) {
    let (name, img, k) = match relight_testdata::shared("data/faces/obama.jpg") {
        Some(p) => ("obama.jpg × 3.5", image::open(&p), 3.5),
        None => (
            "astronaut.png × 7",
            image::open(relight_testdata::repo("data/astronaut.png")),
            7.0,
        ),
    };
    let img = img.expect("the photo decodes").to_rgb8();
    let (w, h) = (
        (img.width() as f32 * k) as u32,
        (img.height() as f32 * k) as u32,
    );
    let big = image::imageops::resize(&img, w, h, image::imageops::FilterType::Triangle);
    let bytes = encode_to_vec(
        &image::DynamicImage::ImageRgb8(big),
        ImageFormat::Jpeg,
        &SaveOptions::default(),
    )
    .expect("encodes");
    (format!("{name}, {w}×{h}"), bytes)
}

/// `relight rotate --yaw 30 --region <region>`, in memory.
fn rotate_once(relighter: &Relighter, jpeg: &[u8], region: RelightRegion) -> Vec<u8> {
    let photo = stage("decode", || relight::decode(jpeg, &Limits::default())).unwrap();
    let opts = AnalyzeOptions {
        region,
        ..AnalyzeOptions::default()
    };
    let (mut p, faces) = relighter.load_and_analyze(photo, None, &opts).unwrap();
    assert!(!faces.is_empty(), "no face in the benchmark's photo");
    let rotation = Rotation::new(30.0, 0.0, 0.0).unwrap();
    let targets: Vec<_> = faces
        .iter()
        .map(|f| target::rotated(&f.estimate, rotation))
        .collect();
    let jobs = RelightJob::pairs(&faces, &targets);
    let linear = std::mem::replace(&mut p.linear, LinearImage::new(0, 0));
    let relit = relight::relight_faces_into(&p, linear, &jobs, &RelightOptions::default()).unwrap();
    let out = stage("from linear", || p.encode(&relit)).unwrap();
    stage("encode", || {
        encode_to_vec(&out, ImageFormat::Jpeg, &SaveOptions::like(&p.photo))
    })
    .unwrap()
}

fn decode_encode(jpeg: &[u8]) -> Vec<u8> {
    let p = stage("decode", || relight::decode(jpeg, &Limits::default())).unwrap();
    stage("encode", || {
        encode_to_vec(&p.image, ImageFormat::Jpeg, &SaveOptions::like(&p))
    })
    .unwrap()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn bench(c: &mut Criterion) {
    let (name, jpeg) = jpeg_12mp();
    let relighter = Relighter::with_models().unwrap();
    // Warm-up: loads the matte's model too, and faults in the allocator's pages.
    rotate_once(&relighter, &jpeg, RelightRegion::Head);
    let (mut face, mut head, mut base) = (Vec::new(), Vec::new(), Vec::new());
    let time = |f: &mut dyn FnMut()| {
        let t = Instant::now();
        f();
        t.elapsed().as_secs_f64() * 1e3
    };
    for _ in 0..5 {
        face.push(time(&mut || {
            rotate_once(&relighter, &jpeg, RelightRegion::Face);
        }));
        head.push(time(&mut || {
            rotate_once(&relighter, &jpeg, RelightRegion::Head);
        }));
        base.push(time(&mut || {
            decode_encode(&jpeg);
        }));
    }
    let (f, hd, b) = (median(face), median(head), median(base));
    eprintln!(
        "{name}, rotate yaw 30, medians of 5 interleaved (wall): face {f:.0} ms, whole head \
         {hd:.0} ms ({:.2}× the face; goal ≤ 2), decode + encode {b:.0} ms (face {:.2}×, head \
         {:.2}×); cores {}",
        hd / f,
        f / b,
        hd / b,
        std::thread::available_parallelism().map_or(1, usize::from)
    );
    if let Some(profile) = Profile::start() {
        rotate_once(&relighter, &jpeg, RelightRegion::Head);
        eprint!("whole head, {}", profile.finish());
    }
    if let Some(profile) = Profile::start() {
        decode_encode(&jpeg);
        eprint!("decode + encode, {}", profile.finish());
    }
    let mut g = c.benchmark_group("rotate_12mp");
    g.sample_size(10);
    g.bench_function("baseline_decode_encode", |bch| {
        bch.iter(|| decode_encode(&jpeg))
    });
    g.bench_function("region_face", |bch| {
        bch.iter(|| rotate_once(&relighter, &jpeg, RelightRegion::Face))
    });
    g.bench_function("region_head", |bch| {
        bch.iter(|| rotate_once(&relighter, &jpeg, RelightRegion::Head))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
