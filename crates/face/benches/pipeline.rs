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
//! A second group times the 1-megapixel obama.jpg itself (910×1137, one face): `find_faces` as
//! it is against the pre-issue-14 pipeline rebuilt from the public parts (both detectors on the
//! letterboxed photo, the mesh and its refinement pass on each detection), and the loading of
//! each model. After the criterion groups the bench times both pipelines alternately, in the
//! same run, and prints their ratio (the machine is shared: compare ratios, not times).
//!
//!     cargo bench -p relight-face --bench pipeline
//!     RELIGHT_ORT_DYLIB=…/libonnxruntime.so cargo bench -p relight-face --features ort --bench pipeline

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use relight_face::detect::{merge, Detector, Range};
use relight_face::mesh::{roi_from_detection, roi_from_landmarks, MeshModel, PRESENCE_THRESHOLD};
use relight_face::raster::{rasterize, RasterOptions};
use relight_face::FaceFinder;
use relight_face::ModelLoading;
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
    one_core();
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

/// The face stage as it was before issue 14, for one photo whose face the whole-photo detectors
/// find: both detectors on the letterboxed photo, merged, the mesh on each detection's ROI and one
/// refinement pass on the ROI the mesh gives (duplicates are not removed: one face here).
fn all_passes(finder: &FaceFinder, det: &Detector, img: &image::RgbImage) -> usize {
    let dets = merge(
        det.detect_whole(img, Range::Short).unwrap(),
        det.detect_whole(img, Range::Full).unwrap(),
    );
    let mut n = 0;
    for d in dets {
        let first = finder.mesh_in(img, &roi_from_detection(&d)).unwrap();
        if first.presence >= PRESENCE_THRESHOLD {
            let refined = finder
                .mesh_in(img, &roi_from_landmarks(&first.landmarks))
                .unwrap();
            n += usize::from(refined.presence >= PRESENCE_THRESHOLD);
        }
    }
    n
}

/// Median of `rounds` alternating timings of `a` and `b` (seconds each).
fn alternate(rounds: usize, mut a: impl FnMut(), mut b: impl FnMut()) -> (f64, f64) {
    let (mut ta, mut tb) = (Vec::new(), Vec::new());
    for _ in 0..rounds {
        let t = std::time::Instant::now();
        a();
        ta.push(t.elapsed().as_secs_f64());
        let t = std::time::Instant::now();
        b();
        tb.push(t.elapsed().as_secs_f64());
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    (median(&mut ta), median(&mut tb))
}

/// One core: the global rayon pool gets one thread (set by whichever group runs first).
fn one_core() {
    let _ = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build_global();
}

fn bench_one_megapixel(c: &mut Criterion) {
    one_core();
    let Some(path) = relight_testdata::face_photo("obama.jpg") else {
        return;
    };
    let jpeg = std::fs::read(&path).unwrap();
    let img = decode(&jpeg, &Limits::default()).unwrap().to_rgb8();
    let finder = FaceFinder::new().unwrap();
    let det = Detector::new().unwrap();
    det.load_full_range().unwrap();
    assert_eq!(finder.find_faces(&img).unwrap().len(), 1);
    assert_eq!(all_passes(&finder, &det, &img), 1);

    let mut g = c.benchmark_group("face_1mp_one_core");
    g.sample_size(20)
        .measurement_time(Duration::from_secs(5))
        .warm_up_time(Duration::from_secs(1));
    g.bench_function("baseline_decode_jpeg_1mp", |b| {
        b.iter(|| decode(black_box(&jpeg), &Limits::default()).unwrap())
    });
    g.bench_function("before_issue_14_all_passes", |b| {
        b.iter(|| all_passes(&finder, &det, black_box(&img)))
    });
    g.bench_function("find_faces", |b| {
        b.iter(|| finder.find_faces(black_box(&img)).unwrap())
    });
    for loading in [ModelLoading::Optimized, ModelLoading::Quick] {
        g.bench_function(format!("load_short_range_{loading:?}"), |b| {
            b.iter(|| Detector::load(loading).unwrap())
        });
        g.bench_function(format!("load_full_range_{loading:?}"), |b| {
            b.iter(|| Detector::lazy(loading).load_full_range().unwrap())
        });
        g.bench_function(format!("load_mesh_{loading:?}"), |b| {
            b.iter(|| MeshModel::load(loading).unwrap())
        });
    }
    g.finish();

    // Ratios in one run, alternating, so that the machine's load hits both alike.
    let (before, now) = alternate(
        40,
        || {
            black_box(all_passes(&finder, &det, &img));
        },
        || {
            black_box(finder.find_faces(&img).unwrap());
        },
    );
    let (decode_t, _) = alternate(
        20,
        || {
            black_box(decode(&jpeg, &Limits::default()).unwrap());
        },
        || {},
    );
    eprintln!(
        "1 MP obama.jpg, one thread, medians of 40 alternating runs: before issue 14 {:.1} ms, \
         find_faces {:.1} ms, ratio {:.2}; JPEG decode {:.1} ms (find_faces / decode {:.2})",
        before * 1e3,
        now * 1e3,
        now / before,
        decode_t * 1e3,
        now / decode_t
    );
    // The ONNX Runtime engine (feature `ort`, library from $RELIGHT_ORT_DYLIB) against tract,
    // alternating in the same run.
    #[cfg(feature = "ort")]
    if std::env::var_os("RELIGHT_ORT_DYLIB").is_some() {
        let ort =
            FaceFinder::load_with(ModelLoading::Optimized, relight_face::Backend::OnnxRuntime)
                .unwrap();
        let (tract_t, ort_t) = alternate(
            40,
            || {
                black_box(finder.find_faces(&img).unwrap());
            },
            || {
                black_box(ort.find_faces(&img).unwrap());
            },
        );
        eprintln!(
            "1 MP obama.jpg, one thread: find_faces tract {:.1} ms, onnxruntime {:.1} ms (ratio {:.2})",
            tract_t * 1e3,
            ort_t * 1e3,
            ort_t / tract_t
        );
    }
    let (full, quick) = alternate(
        5,
        || {
            black_box(FaceFinder::load(ModelLoading::Optimized).unwrap());
        },
        || {
            black_box(FaceFinder::load(ModelLoading::Quick).unwrap());
        },
    );
    eprintln!(
        "FaceFinder::load (short range + mesh; the full range loads on first use), one thread: \
         optimized {:.1} ms, quick {:.1} ms (ratio {:.2})",
        full * 1e3,
        quick * 1e3,
        quick / full
    );
}

criterion_group!(benches, bench_one_megapixel, bench);
criterion_main!(benches);
