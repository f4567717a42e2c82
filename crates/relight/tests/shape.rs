//! The face's own geometry (issue 15): normals refined from the photo's shading explain its
//! skin better than the mesh's (eq. 16's residual), without wild tilts; the face's own shadows
//! change the relit photo only where its depth hides part of a pixel's sky, darker where it
//! hides more of the new light than of the photo's.
//!
//! On the committed astronaut.png, and on ../shared/data/faces/obama2.jpg and biden.jpg where
//! the reference data is there (an error under RELIGHT_REQUIRE_SHARED without it).

use relight::{
    relight_faces, target, AnalyzeOptions, BackMode, FaceAnalysis, LoadedPhoto, NormalsMode,
    Region, RelightJob, RelightOptions, RelightRegion, Relighter, Rotation, ShadowsMode,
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
fn shadows_darken_the_skin_the_relief_hides_from_the_new_light_and_nothing_else() {
    let relighter = Relighter::new();
    let path = relight_testdata::repo("data/astronaut.png");
    let photo = LoadedPhoto::load(&path, None).expect("load");
    for mode in [ShadowsMode::Soft, ShadowsMode::Hard] {
        let a = relighter
            .analyze(
                &photo,
                &AnalyzeOptions {
                    region: RelightRegion::Face,
                    back: BackMode::Dark,
                    shadows: mode,
                    ..AnalyzeOptions::default()
                },
            )
            .expect("analyze")
            .remove(0);
        let shadows = a.shadows.clone().expect("shadows keep the face's relief");
        assert_eq!(shadows.mode, mode);
        let share = shadows.occlusion.occluded_share();
        assert!(share > 0.01 && share < 0.9, "occluded share {share}");
        // The same analysis without its relief: the smooth ratio of the same estimate.
        let smooth = FaceAnalysis {
            shadows: None,
            ..a.clone()
        };
        let new = target::rotated(&a.estimate, Rotation::new(55.0, 0.0, 0.0).unwrap());
        let relit = |analysis: &FaceAnalysis| {
            let jobs = [RelightJob {
                analysis,
                target: new,
            }];
            relight_faces(&photo, &jobs, &RelightOptions::default())
                .expect("relight")
                .image
        };
        let (off, on) = (relit(&smooth), relit(&a));
        let (before, after) = (shadows.shares(&a.estimate.sh), shadows.shares(&new));
        let maps = &a.maps;
        let win = maps.window;
        let (w, h) = (win.width as usize, win.height as usize);
        let stride = photo.photo.width() as usize;
        let luma = |p: [f32; 3]| p[0] + p[1] + p[2];
        let (mut changed, mut unexplained, mut wrong_way) = (0usize, 0usize, 0usize);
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
            if !inside {
                unexplained += 1;
                continue;
            }
            let (lx, ly) = (x - win.x0 as usize, y - win.y0 as usize);
            let (n, m) = (maps.normals[ly * w + lx], maps.mask[ly * w + lx]);
            let (v0, v1) = (before.at(lx, ly, n, m), after.at(lx, ly, n, m));
            if m <= 0.0 || v0 == v1 {
                unexplained += 1;
                continue;
            }
            // Darker where the relief hides more of the new light than of the photo's, lighter
            // where less (a change below a tenth of a percent is rounding through the bounds).
            let k = v1 / v0.max(relight_ratio::LEAST_VISIBLE);
            let (b, c) = (luma(*p), luma(*q));
            if (k < 0.999 && c > b * 1.001) || (k > 1.001 && c < b * 0.999) {
                wrong_way += 1;
            }
        }
        eprintln!(
            "{}: {changed} pixels changed, {wrong_way} the wrong way, {unexplained} unexplained",
            mode.name()
        );
        // A no-op guard (measured: soft 4404, hard 350 — the nose's shadow on a 512² photo).
        assert!(changed > 200, "{}: {changed} pixels changed", mode.name());
        assert_eq!(
            unexplained,
            0,
            "{}: {unexplained} changed pixels are not hidden from either light",
            mode.name()
        );
        assert!(
            wrong_way * 100 <= changed,
            "{}: {wrong_way} of {changed} changed pixels went against their visibility",
            mode.name()
        );
    }
}
