//! Tight crops: the mesh is found on the frontal image `A+000E+00` of all 10 Extended Yale B
//! subjects (168×192 greyscale crops where the face fills the frame). Reads the reference data
//! (../shared or $RELIGHT_SHARED): skipped without it.

use relight_face::FaceFinder;

#[test]
fn all_ten_yale_b_subjects_get_a_mesh() {
    let Some(yale) = relight_testdata::shared("data/yale-b") else {
        return;
    };
    let finder = FaceFinder::new().unwrap();
    let mut missing = Vec::new();
    let mut extra = Vec::new();
    for s in 1..=10 {
        let name = format!("yaleB{s:02}");
        let path = yale.join(format!("{name}/{name}_P00A+000E+00.pgm"));
        assert!(path.is_file(), "missing Yale B photo {}", path.display());
        let img = relight_photo::load(&path, &relight_photo::Limits::default())
            .unwrap()
            .to_rgb8();
        let faces = finder.find_faces(&img).unwrap();
        let Some(f) = faces.first() else {
            missing.push(name);
            continue;
        };
        // One person per crop: a second "face" is a false detection (yaleB06 once got a small
        // mesh on its eye).
        if faces.len() > 1 {
            extra.push(format!(
                "{name}: {:?}",
                faces.iter().map(|f| f.bbox).collect::<Vec<_>>()
            ));
        }
        // The mesh must sit on the face: landmarks mostly inside the crop, eyes level and in
        // the upper half, nose tip (landmark 1) near the middle column.
        let (w, h) = (img.width() as f32, img.height() as f32);
        let inside = f
            .landmarks
            .iter()
            .filter(|p| p[0] >= 0.0 && p[0] < w && p[1] >= 0.0 && p[1] < h)
            .count();
        let (e0, e1, nose) = (f.landmarks[33], f.landmarks[263], f.landmarks[1]);
        eprintln!(
            "{name}: score {:.3} bbox {:?} inside {inside} eyes ({:.0},{:.0}) ({:.0},{:.0}) nose ({:.0},{:.0})",
            f.score, f.bbox, e0[0], e0[1], e1[0], e1[1], nose[0], nose[1]
        );
        // The crops cut the face off at the brows, cheeks and chin (yaleB02's face is wider than
        // its crop: the overlay shows the mesh on the face with its outline outside), so what must
        // be inside is the inner face: eye corners, nose, mouth corners.
        for i in [33usize, 133, 362, 263, 1, 61, 291] {
            let p = f.landmarks[i];
            assert!(
                p[0] >= 0.0 && p[0] < w && p[1] >= 0.0 && p[1] < h,
                "{name}: inner-face landmark {i} at {p:?} is outside the photo ({inside} of 468 inside)"
            );
        }
        assert!(
            inside >= 300,
            "{name}: only {inside} of 468 landmarks inside the photo"
        );
        assert!(
            e0[0] < e1[0] && (e0[1] - e1[1]).abs() < 0.1 * h,
            "{name}: eyes {e0:?} {e1:?}"
        );
        assert!(e0[1] < 0.6 * h && e1[1] < 0.6 * h, "{name}: eyes too low");
        assert!(
            (nose[0] - w / 2.0).abs() < 0.2 * w,
            "{name}: nose off-centre {nose:?}"
        );
    }
    assert!(missing.is_empty(), "no mesh on {missing:?}");
    assert!(extra.is_empty(), "more than one face on {extra:?}");
}
