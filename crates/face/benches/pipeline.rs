//! Speed of the face-geometry stage on one face in a 12-megapixel photo, on one core:
//! model loading, detection, the face mesh, the whole `find_faces` (detection + mesh +
//! refinement), rasterization of the normals/mask/regions, and all of it together, with the JPEG decode of the same
//! photo as the baseline. Not an equation of the paper: it feeds n(v) of eq. 16.
//!
//! The photo is obama.jpg of the reference data (../shared or $RELIGHT_SHARED: skipped without
//! it), 910×1137 with one face, enlarged 3.5× to 3185×3980 (12.7 MP) and stored as a JPEG in
//! memory, so the decode baseline is a real 12 MP decode.
//! The global rayon pool has one thread (tract runs on the calling thread).
//!
//!     cargo bench -p relight-face --bench pipeline

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use relight_face::mesh::roi_from_detection;
use relight_face::raster::{rasterize, RasterOptions};
use relight_face::FaceFinder;
use relight_photo::{decode, encode_to_vec, DynamicImage, ImageFormat, Limits};

/// `None` (skipped) without the reference data's obama.jpg.
fn twelve_megapixel_jpeg() -> Option<Vec<u8>> {
    let path = relight_testdata::face_photo("obama.jpg")?;
    let small = relight_photo::load(&path, &Limits::default())
        .unwrap()
        .to_rgb8();
    let (w, h) = (small.width() * 7 / 2, small.height() * 7 / 2);
    let big = image::imageops::resize(&small, w, h, image::imageops::FilterType::Triangle);
    Some(
        encode_to_vec(
            &DynamicImage::ImageRgb8(big),
            ImageFormat::Jpeg,
            &Default::default(),
        )
        .unwrap(),
    )
}

fn bench(c: &mut Criterion) {
    // One core: the global rayon pool (used by rasterization) gets one thread; tract and the
    // resampling run on the calling thread.
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build_global()
        .expect("rayon pool set once");
    {
        let Some(jpeg) = twelve_megapixel_jpeg() else {
            return;
        };
        let img = decode(&jpeg, &Limits::default()).unwrap().to_rgb8();
        eprintln!(
            "photo: {}×{} ({:.1} MP), JPEG {} bytes",
            img.width(),
            img.height(),
            img.width() as f64 * img.height() as f64 / 1e6,
            jpeg.len()
        );
        let finder = FaceFinder::new().unwrap();
        let faces = finder.find_faces(&img).unwrap();
        assert_eq!(faces.len(), 1, "the bench photo must hold exactly one face");
        let det = finder.detect(&img).unwrap().remove(0);
        let roi = roi_from_detection(&det);

        let mut g = c.benchmark_group("face_12mp_one_core");
        g.sample_size(10)
            .measurement_time(Duration::from_secs(8))
            .warm_up_time(Duration::from_secs(2));
        g.bench_function("baseline_decode_jpeg_12mp", |b| {
            b.iter(|| {
                decode(black_box(&jpeg), &Limits::default())
                    .unwrap()
                    .to_rgb8()
            })
        });
        g.bench_function("load_models", |b| b.iter(|| FaceFinder::new().unwrap()));
        g.bench_function("detect", |b| {
            b.iter(|| finder.detect(black_box(&img)).unwrap())
        });
        g.bench_function("mesh_one_pass", |b| {
            b.iter(|| finder.mesh_in(black_box(&img), &roi).unwrap())
        });
        g.bench_function("find_faces", |b| {
            b.iter(|| finder.find_faces(black_box(&img)).unwrap())
        });
        // The whole stage the issue times: detection + mesh (+ refinement) + rasterization of
        // the face's normals, depth, mask and regions at full resolution.
        g.bench_function("find_faces_and_rasterize", |b| {
            b.iter(|| {
                let faces = finder.find_faces(black_box(&img)).unwrap();
                rasterize(
                    &faces[0],
                    img.width(),
                    img.height(),
                    &RasterOptions::default(),
                )
            })
        });
        g.bench_function("rasterize", |b| {
            b.iter(|| {
                rasterize(
                    black_box(&faces[0]),
                    img.width(),
                    img.height(),
                    &RasterOptions::default(),
                )
            })
        });
        g.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
