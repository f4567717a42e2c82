//! The ratio image (eq. 8) over the whole head is evaluated only at normals where the photo's
//! own map says something: within the cone the light was fitted on, an order-2 map goes through
//! zero and below in the azimuths no light came from (an earlobe's or a jaw's underside under a
//! top light), and there `E′(n)/E(n)` was the new map over the guard's floor, per channel — on
//! obama2.jpg at yaw −55 the underside of the image-right earlobe kept its green and blue and
//! lost its red, a green rim (docs/notes/head.md, session 17).
//!
//! The committable photos: `astronaut.png` (committed) always; `obama.jpg`, `obama2.jpg` and
//! `biden.jpg` from the reference data when it is there (skipped without it, an error under
//! RELIGHT_REQUIRE_SHARED).

use relight::{
    relight_faces, target, AnalyzeOptions, BackMode, LoadedPhoto, RelightJob, RelightOptions,
    Relighter, Rotation,
};

/// A relit pixel whose channels part this far — one kept (ratio ≥ KEPT), another darkened
/// (ratio ≤ DARKENED) — is a coloured fringe, not a light: the new light of a rotation is the
/// photo's own, so its colour changes slowly over the head.
const KEPT: f32 = 0.9;
const DARKENED: f32 = 0.3;

#[test]
fn the_head_is_relit_only_at_normals_the_photo_s_light_informs() {
    let relighter = Relighter::new();
    for name in ["astronaut.png", "obama.jpg", "obama2.jpg", "biden.jpg"] {
        let Some(path) = relight_testdata::face_photo(name) else {
            continue;
        };
        let photo = LoadedPhoto::load(&path, None).expect("photo");
        let opts = AnalyzeOptions {
            back: BackMode::Dark, // `relight rotate`'s default
            ..AnalyzeOptions::default()
        };
        let faces = relighter.analyze(&photo, &opts).expect("analysis");
        for a in &faces {
            let maps = a.relit_maps();
            let old = &a.estimate.sh;
            // The front hemisphere's mean of the map (the guard's reference).
            let mean = relight_ratio::front_mean(old);
            let mut worst = f32::INFINITY;
            for (n, w) in maps.normals.iter().zip(&maps.mask) {
                if *w > 0.0 {
                    let e = old.eval(*n);
                    for c in 0..3 {
                        worst = worst.min(e[c] / mean[c]);
                    }
                }
            }
            let mut fringes = 0usize;
            for yaw in [-55.0, 55.0] {
                let jobs = [RelightJob {
                    analysis: a,
                    target: target::rotated(&a.estimate, Rotation::new(yaw, 0.0, 0.0).unwrap()),
                }];
                let relit = relight_faces(&photo, &jobs, &RelightOptions::default())
                    .expect("relight")
                    .image;
                let win = maps.window;
                // Beyond the face mesh's mask, where the ratio and the albedo bound are all
                // there is (on the face the highlights' split and the folds' bounds act too).
                let fw = a.maps.window;
                let on_face = |x: u32, y: u32| {
                    x >= fw.x0
                        && y >= fw.y0
                        && x < fw.x0 + fw.width
                        && y < fw.y0 + fw.height
                        && a.maps.mask[((y - fw.y0) * fw.width + (x - fw.x0)) as usize] > 0.0
                };
                for (i, w) in maps.mask.iter().enumerate() {
                    let (x, y) = (win.x0 + i as u32 % win.width, win.y0 + i as u32 / win.width);
                    if *w < 0.5 || on_face(x, y) {
                        continue;
                    }
                    let (p, r) = (photo.linear.get(x, y), relit.get(x, y));
                    // Channels too dark to tell (8-bit black) are no evidence.
                    if p.iter().any(|&v| v < 0.01) {
                        continue;
                    }
                    let q: [f32; 3] = std::array::from_fn(|c| r[c] / p[c]);
                    let (hi, lo) = (
                        q.iter().cloned().fold(0.0, f32::max),
                        q.iter().cloned().fold(f32::INFINITY, f32::min),
                    );
                    fringes += usize::from(hi >= KEPT && lo <= DARKENED);
                }
            }
            eprintln!(
                "{name} face {}: the lowest E(n) / its front mean at a relit normal {worst:.3}; \
                 {fringes} pixels of the head beyond the face at yaw ±55 with one channel kept (≥ {KEPT}) and \
                 another darkened (≤ {DARKENED})",
                a.index
            );
            assert!(worst >= 0.1 - 1e-3, "{name}: E(n) {worst} of its mean");
            assert_eq!(fringes, 0, "{name}: {fringes} fringe pixels");
        }
    }
}
