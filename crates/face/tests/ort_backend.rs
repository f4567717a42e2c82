//! The ONNX Runtime backend (feature `ort`) against tract on the same inputs: the detections
//! and the mesh of the astronaut and of obama.jpg, every model output compared. Needs
//! `RELIGHT_ORT_DYLIB` (the path of `libonnxruntime.so`, e.g. from the PyPI `onnxruntime`
//! wheel; scripts/ci-ort.sh installs it); without it the test says it is skipped, and with
//! `RELIGHT_REQUIRE_SHARED` set (CI) it fails instead. No paper equation: plumbing.
#![cfg(feature = "ort")]

use relight_face::detect::{Detector, Range};
use relight_face::mesh::{roi_from_detection, MeshModel};
use relight_face::{Backend, FaceFinder, ModelLoading};

/// Largest difference allowed between the two engines, in normalized model-output units:
/// detector boxes and keypoints as shares of the input square, mesh points as shares of the crop
/// (MediaPipe's normalized landmarks: the raw output in 192-pixel crop units / 192), scores and
/// presence as probabilities. Measured (session 10): detections 1.2e-7, mesh 7.5e-7 (raw, in
/// crop pixels, 1.45e-4), presence below 1e-6.
const TOLERANCE: f32 = 1e-4;

fn photo(name: &str) -> Option<image::RgbImage> {
    let p = relight_testdata::face_photo(name)?;
    Some(
        relight_photo::load(&p, &relight_photo::Limits::default())
            .unwrap()
            .to_rgb8(),
    )
}

#[test]
fn onnxruntime_gives_tracts_outputs() {
    if !relight_testdata::ort_library_given() {
        return;
    }
    let tract_det = Detector::lazy_with(ModelLoading::Optimized, Backend::Tract);
    let ort_det = Detector::lazy_with(ModelLoading::Optimized, Backend::OnnxRuntime);
    let tract_mesh = MeshModel::load_with(ModelLoading::Optimized, Backend::Tract).unwrap();
    let ort_mesh = MeshModel::load_with(ModelLoading::Optimized, Backend::OnnxRuntime).unwrap();
    let mut worst = 0.0f32;
    let mut compared = 0;
    for name in ["astronaut.png", "obama.jpg", "kodim18.png"] {
        let Some(img) = photo(name) else { return };
        for range in [Range::Short, Range::Full] {
            let a = tract_det.detect_whole(&img, range).unwrap();
            let b = ort_det.detect_whole(&img, range).unwrap();
            assert_eq!(a.len(), b.len(), "{name} {range:?}: {a:?} vs {b:?}");
            let side = img.width().max(img.height()) as f32;
            for (p, q) in a.iter().zip(&b) {
                let mut d = (p.score - q.score).abs();
                for (x, y) in p.bbox.iter().zip(&q.bbox) {
                    d = d.max((x - y).abs() / side);
                }
                for (k, l) in p.keypoints.iter().zip(&q.keypoints) {
                    d = d
                        .max((k[0] - l[0]).abs() / side)
                        .max((k[1] - l[1]).abs() / side);
                }
                worst = worst.max(d);
                compared += 1;
                // The mesh on the same ROI (tract's detection) on both engines.
                let roi = roi_from_detection(p);
                let m = tract_mesh.run(&img, &roi).unwrap();
                let n = ort_mesh.run(&img, &roi).unwrap();
                let mut dm = (m.presence - n.presence).abs();
                for (u, v) in m.landmarks.iter().zip(&n.landmarks) {
                    for c in 0..3 {
                        dm = dm.max((u[c] - v[c]).abs() / roi.side);
                    }
                }
                eprintln!("{name} {range:?}: detection Δ {d:.2e}, mesh Δ {dm:.2e}");
                worst = worst.max(dm);
            }
        }
    }
    assert!(compared >= 3, "only {compared} detections compared");
    eprintln!("onnxruntime vs tract: largest output difference {worst:.2e}");
    assert!(
        worst <= TOLERANCE,
        "outputs differ by {worst:e} > {TOLERANCE:e}"
    );
    // And the whole search on one engine and the other: the same faces.
    let img = photo("astronaut.png").unwrap();
    let a = FaceFinder::load_with(ModelLoading::Quick, Backend::Tract).unwrap();
    let b = FaceFinder::load_with(ModelLoading::Quick, Backend::OnnxRuntime).unwrap();
    let (fa, fb) = (a.find_faces(&img).unwrap(), b.find_faces(&img).unwrap());
    assert_eq!(fa.len(), fb.len());
}
