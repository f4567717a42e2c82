//! Fuzz target: the landmark-file parser (feature points of the paper's §6 route, or a mesh
//! reused from `relight geometry`) must answer every input with a value or a one-line error.
//! Run with `cargo +nightly fuzz run landmarks_json` from `fuzz/`.
#![no_main]

use libfuzzer_sys::fuzz_target;
use relight_face::landmarks_file::{parse_landmarks, write_landmarks, LandmarkInput};

fuzz_target!(|data: &[u8]| {
    match parse_landmarks(data) {
        Ok(LandmarkInput::Mesh {
            width,
            height,
            faces,
        }) => {
            // Whatever parses must write and read back to the same thing.
            let text = write_landmarks(width, height, &faces).expect("parsed faces write");
            let back = parse_landmarks(text.as_bytes()).expect("written file parses");
            assert_eq!(
                back,
                LandmarkInput::Mesh {
                    width,
                    height,
                    faces
                }
            );
        }
        Ok(LandmarkInput::Points { .. }) => {}
        Err(e) => assert!(!e.to_string().contains('\n')),
    }
});
