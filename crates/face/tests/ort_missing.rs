//! The ONNX Runtime backend (feature `ort`) without its library: one clear error, no panic.
//! Its own test binary, as the library is looked up once per process. No paper equation.
#![cfg(feature = "ort")]

use relight_face::{Backend, FaceError, FaceFinder, ModelLoading};

#[test]
fn a_missing_library_is_one_clear_error() {
    // SAFETY of the test: the only test of this binary, set before any thread reads it.
    std::env::set_var("RELIGHT_ORT_DYLIB", "/nonexistent/libonnxruntime.so");
    let err = FaceFinder::load_with(ModelLoading::Quick, Backend::OnnxRuntime).unwrap_err();
    let msg = err.to_string();
    eprintln!("{msg}");
    assert!(matches!(err, FaceError::Backend(_)), "{err:?}");
    assert!(
        msg.contains("/nonexistent/libonnxruntime.so") && msg.contains("RELIGHT_ORT_DYLIB"),
        "{msg}"
    );
    assert!(!msg.contains('\n'), "not one line: {msg}");
}
