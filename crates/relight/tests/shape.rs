//! The face's own geometry (issue 15): normals refined from the photo's shading explain its
//! skin better than the mesh's (eq. 16's residual), without wild tilts; the face's own shadows
//! change the relit photo only where its depth hides part of a pixel's sky.
//!
//! On the committed astronaut.png, and on ../shared/data/faces/obama2.jpg and biden.jpg where
//! the reference data is there (an error under RELIGHT_REQUIRE_SHARED without it).

use relight::{
    relight_faces, target, AnalyzeOptions, BackMode, FaceAnalysis, LoadedPhoto, NormalsMode,
    Region, RelightJob, RelightOptions, RelightRegion, Relighter, Rotation,
};

fn photos() -> Vec<std::path::PathBuf> {
    let mut v = vec![relight_testdata::repo("data/astronaut.png")];
    for name in ["data/faces/obama2.jpg", "data/faces/biden.jpg"] {
        if let Some(p) = relight_testdata::shared(name) {
            v.push(p);
        }
    }
    v
}

fn analyze(relighter: &Relighter, photo: &LoadedPhoto, normals: NormalsMode) -> FaceAnalysis {
    relighter
        .analyze(
            photo,
            &AnalyzeOptions {
                region: RelightRegion::Face,
                back: BackMode::Dark,
                normals,
                ..AnalyzeOptions::default()
            },
        )
        .expect("analyze")
        .remove(0)
}

fn angle(a: [f32; 3], b: [f32; 3]) -> f32 {
    (a[0] * b[0] + a[1] * b[1] + a[2] * b[2])
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees()
}

#[test]
fn refined_normals_explain_the_skin_better_than_the_mesh() {
    let relighter = Relighter::new();
    for path in photos() {
        let photo = LoadedPhoto::load(&path, None).expect("load");
        let mesh = analyze(&relighter, &photo, NormalsMode::Mesh);
        let refined = analyze(&relighter, &photo, NormalsMode::Refined);
        assert_eq!(mesh.maps.window, refined.maps.window);
        let (r0, r1) = (mesh.estimate.residual, refined.estimate.residual);
        assert!(
            r1 < r0,
            "{}: residual of eq. 16 {r0} with the mesh, {r1} refined",
            path.display()
        );
        // Moved, but no wild tilts over the skin.
        let mut moved: Vec<f32> = (0..mesh.maps.normals.len())
            .filter(|&i| mesh.maps.region[i] == Region::Skin as u8 && mesh.maps.mask[i] >= 0.5)
            .map(|i| angle(mesh.maps.normals[i], refined.maps.normals[i]))
            .collect();
        moved.sort_by(f32::total_cmp);
        let (med, p99) = (
            moved[moved.len() / 2],
            moved[(moved.len() as f32 * 0.99) as usize],
        );
        eprintln!(
            "{}: residual {r0:.5} → {r1:.5}; normals moved median {med:.2}°, 99th percentile {p99:.2}°",
            path.display()
        );
        assert!(med > 0.2 && med < 8.0, "median {med}");
        assert!(p99 <= 30.0 + 1e-3, "99th percentile {p99}");
    }
}

#[test]
fn shadows_change_the_relit_face_only_where_its_depth_hides_the_sky() {
    let relighter = Relighter::new();
    let path = relight_testdata::repo("data/astronaut.png");
    let photo = LoadedPhoto::load(&path, None).expect("load");
    let a = analyze(&relighter, &photo, NormalsMode::Mesh);
    let jobs = [RelightJob {
        analysis: &a,
        target: target::rotated(&a.estimate, Rotation::new(55.0, 0.0, 0.0).unwrap()),
    }];
    let relit = |shadows| {
        relight_faces(
            &photo,
            &jobs,
            &RelightOptions {
                shadows,
                ..RelightOptions::default()
            },
        )
        .expect("relight")
        .image
    };
    let (off, on) = (relit(false), relit(true));
    let maps = a.relit_maps();
    let win = maps.window;
    let (w, h) = (win.width as usize, win.height as usize);
    let hidden = relight_shape::occlusion(
        &maps.depth,
        &maps.normals,
        (w, h),
        &relight_shape::ShadowOptions::default(),
    )
    .unwrap();
    let share = hidden.occluded_share();
    assert!(share > 0.01 && share < 0.9, "occluded share {share}");
    let stride = photo.photo.width() as usize;
    let (mut changed, mut outside) = (0usize, 0usize);
    for (i, (p, q)) in off.data.iter().zip(&on.data).enumerate() {
        if p == q {
            continue;
        }
        changed += 1;
        let (x, y) = (i % stride, i / stride);
        let inside = x >= win.x0 as usize
            && y >= win.y0 as usize
            && x < win.x0 as usize + w
            && y < win.y0 as usize + h;
        if !inside || hidden.at(x - win.x0 as usize, y - win.y0 as usize) == [0.0; 9] {
            outside += 1;
        }
    }
    assert!(changed > 500, "{changed} pixels changed");
    assert_eq!(
        outside, 0,
        "{outside} of {changed} changed pixels see their whole sky"
    );
}
