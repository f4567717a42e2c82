//! The face mesh against MediaPipe's own Python face mesh on astronaut.png (reference points made
//! once by scripts/reference/mediapipe_mesh.py, committed in tests/data), and the Yale B crops.

use relight_face::FaceFinder;

fn load_rgb(path: &std::path::Path) -> image::RgbImage {
    assert!(path.is_file(), "missing test photo {}", path.display());
    relight_photo::load(path, &relight_photo::Limits::default())
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .to_rgb8()
}

fn reference() -> Vec<[f32; 3]> {
    let text = include_str!("data/astronaut_mediapipe.json");
    let v: serde_json::Value = serde_json::from_str(text).unwrap();
    v["landmarks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let p = p.as_array().unwrap();
            [
                p[0].as_f64().unwrap() as f32,
                p[1].as_f64().unwrap() as f32,
                p[2].as_f64().unwrap() as f32,
            ]
        })
        .collect()
}

fn errors(a: &[[f32; 3]], b: &[[f32; 3]]) -> (f32, f32) {
    assert_eq!(a.len(), b.len());
    let d: Vec<f32> = a
        .iter()
        .zip(b)
        .map(|(p, q)| (p[0] - q[0]).hypot(p[1] - q[1]))
        .collect();
    (
        d.iter().sum::<f32>() / d.len() as f32,
        d.iter().cloned().fold(0.0, f32::max),
    )
}

#[test]
fn astronaut_matches_mediapipe_python() {
    let img = load_rgb(&relight_testdata::repo("data/astronaut.png"));
    let finder = FaceFinder::new().unwrap();
    let faces = finder.find_faces(&img).unwrap();
    assert_eq!(
        faces.len(),
        1,
        "astronaut.png has one face, found {}",
        faces.len()
    );
    let refp = reference();
    // MediaPipe's static-image mode stops after the mesh on the detector's ROI: compare that
    // pass too, then the refined mesh that `find_faces` returns.
    let det = &finder.detect(&img).unwrap()[0];
    let first = finder
        .mesh_in(&img, &relight_face::mesh::roi_from_detection(det))
        .unwrap();
    let (mean0, max0) = errors(&first.landmarks, &refp);
    let (mean, max) = errors(&faces[0].landmarks, &refp);
    eprintln!("vs MediaPipe: detector ROI mean {mean0:.3} px max {max0:.3}; refined mean {mean:.3} px max {max:.3}");
    assert!(
        mean0 <= 1.0,
        "detector-ROI mesh: mean error {mean0} px > 1.0"
    );
    assert!(mean <= 1.0, "refined mesh: mean error {mean} px > 1.0");
    let zerr: f32 = faces[0]
        .landmarks
        .iter()
        .zip(&refp)
        .map(|(p, q)| (p[2] - q[2]).abs())
        .sum::<f32>()
        / refp.len() as f32;
    eprintln!("depth: mean |dz| {zerr:.3} px");
    assert!(zerr <= 2.0, "depth mean error {zerr} px");
    assert!(faces[0].score > 0.9, "presence {}", faces[0].score);
}
