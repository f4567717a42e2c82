//! The person matte's models under ONNX Runtime (feature `ort`) against tract on the same
//! photos: every probability of both models compared. Needs `RELIGHT_ORT_DYLIB` (the path of
//! `libonnxruntime.so`, e.g. from the PyPI `onnxruntime` wheel; scripts/ci-ort.sh installs it);
//! without it the test says it is skipped, and with `RELIGHT_REQUIRE_SHARED` set (CI) it fails
//! instead. No paper equation: plumbing under the whole head's matte.
#![cfg(feature = "ort")]

use relight_face::Backend;
use relight_head::matte::{MatteModel, MatteParams, Matting};

/// Largest difference allowed between the two engines' probabilities.
const TOLERANCE: f32 = 1e-4;

#[test]
fn onnxruntime_gives_tracts_matte() {
    if !relight_testdata::ort_library_given() {
        return;
    }
    let tract = Matting::with_backend(MatteParams::default(), Backend::Tract).unwrap();
    let ort = Matting::with_backend(MatteParams::default(), Backend::OnnxRuntime).unwrap();
    assert_eq!(ort.backend(), Backend::OnnxRuntime);
    // Two engines sum in different orders: some probability differs in its last bits, which
    // shows that ONNX Runtime ran and not tract again.
    let mut differs = false;
    let mut compared = 0;
    for name in ["astronaut.png", "obama.jpg", "kodim15.png"] {
        let Some(path) = relight_testdata::face_photo(name) else {
            continue;
        };
        let img = image::open(&path).unwrap().to_rgb8();
        for model in [MatteModel::General, MatteModel::Landscape] {
            let a = tract.model_mask(&img, model).unwrap();
            let b = ort.model_mask(&img, model).unwrap();
            assert_eq!(a.len(), b.len());
            let worst = a
                .iter()
                .zip(&b)
                .map(|(p, q)| (p - q).abs())
                .fold(0.0f32, f32::max);
            let person = a.iter().filter(|&&p| p > 0.5).count();
            eprintln!(
                "{name} {model:?}: {} probabilities, {person} above 0.5, largest difference {worst:.2e}",
                a.len()
            );
            assert!(
                person > 0 && person < a.len(),
                "{name}: a matte of one value"
            );
            assert!(worst <= TOLERANCE, "{name} {model:?}: {worst}");
            differs |= worst > 0.0;
            compared += 1;
        }
    }
    assert!(compared > 0, "no photo to compare on");
    assert!(
        differs,
        "the same bits as tract's everywhere: did ONNX Runtime run?"
    );
}
