//! Property tests of the landmark-file parser (the files that carry the paper's §6 feature
//! points or a reused mesh): random bytes and mutated valid files give errors, never panics;
//! what is written reads back exactly.

use proptest::prelude::*;
use relight_face::landmarks_file::{parse_landmarks, write_landmarks, LandmarkInput};
use relight_face::manual::Pose;
use relight_face::Face;

fn valid_mesh_file() -> String {
    let lm = Pose::from_angles(0.1, -0.05, 0.02, 9.5, [250.5, 270.25]).landmarks();
    let faces = vec![Face {
        bbox: [170.0, 180.0, 160.0, 190.0],
        score: 0.93,
        landmarks: lm,
    }];
    write_landmarks(512, 512, &faces).unwrap()
}

const POINTS_FILE: &str = r#"{"version": 1, "faces": [{"points": [{"index": 33, "xy": [211.5, 240]}, {"index": 263, "xy": [300, 238.25]}, {"index": 1, "xy": [255, 290]}, {"index": 152, "xy": [256, 380]}]}]}"#;

fn check(bytes: &[u8]) {
    match parse_landmarks(bytes) {
        Ok(_) => {}
        Err(e) => {
            let s = e.to_string();
            assert!(
                !s.is_empty() && !s.contains('\n'),
                "error not one line: {s:?}"
            );
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
        check(&bytes);
    }

    #[test]
    fn mutated_files_never_panic(
        which in 0usize..2,
        edits in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>(), 0u8..4), 1..8),
    ) {
        let mut bytes = if which == 0 { valid_mesh_file().into_bytes() } else { POINTS_FILE.as_bytes().to_vec() };
        for (at, byte, kind) in edits {
            if bytes.is_empty() {
                break;
            }
            let i = at.index(bytes.len());
            match kind {
                0 => bytes[i] = byte,             // overwrite
                1 => bytes.insert(i, byte),       // insert
                2 => { bytes.remove(i); }         // delete
                _ => bytes.truncate(i),           // cut short
            }
        }
        check(&bytes);
    }

    #[test]
    fn written_meshes_read_back_exactly(
        faces in proptest::collection::vec(
            (prop::array::uniform4(-1e4f32..1e4), 0.0f32..=1.0, proptest::collection::vec(prop::array::uniform3(-1e5f32..1e5), 468)),
            1..4,
        ),
        w in 1u32..10_000,
        h in 1u32..10_000,
    ) {
        let faces: Vec<Face> = faces
            .into_iter()
            .map(|(mut bbox, score, landmarks)| {
                bbox[2] = bbox[2].abs();
                bbox[3] = bbox[3].abs();
                Face { bbox, score, landmarks }
            })
            .collect();
        let s = write_landmarks(w, h, &faces).unwrap();
        prop_assert_eq!(parse_landmarks(s.as_bytes()).unwrap(), LandmarkInput::Mesh { width: w, height: h, faces });
    }
}

#[test]
fn the_valid_files_are_valid() {
    assert!(matches!(
        parse_landmarks(valid_mesh_file().as_bytes()),
        Ok(LandmarkInput::Mesh { .. })
    ));
    assert!(matches!(
        parse_landmarks(POINTS_FILE.as_bytes()),
        Ok(LandmarkInput::Points { .. })
    ));
}

#[test]
fn deep_nesting_is_an_error_not_a_stack_overflow() {
    let deep = format!(
        r#"{{"version": 1, "points": {}{}}}"#,
        "[".repeat(100_000),
        "]".repeat(100_000)
    );
    check(deep.as_bytes());
}

/// Found by the `landmarks_json` fuzz target (kept as a regression file): a key holding a
/// newline escape made serde's message, and so our error, two lines.
#[test]
fn fuzz_regression_newline_in_a_key_gives_one_line() {
    let bytes = include_bytes!("data/fuzz/landmarks-newline-in-error.json");
    let e = relight_face::landmarks_file::parse_landmarks(bytes).unwrap_err();
    let text = e.to_string();
    assert!(!text.contains('\n'), "two lines: {text:?}");
    check(bytes);
}
