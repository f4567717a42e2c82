//! No seam where the face mesh ends (issue 13, item 6). The ratio image (eq. 8) of a strong
//! rotation, relit over the whole head, is compared with the photo: across the face mask's
//! boundary the relit-to-original ratio may not jump more than it varies over the same distance
//! inside the face. With the face's region alone the light stops at the mask, and the same
//! measure shows the seam — which is what makes this test able to fail.
//!
//! The committable photos: `astronaut.png` (committed) always; `obama.jpg`, `obama2.jpg` and
//! `biden.jpg` from the reference data when it is there (skipped without it, an error under
//! RELIGHT_REQUIRE_SHARED).

use relight::{
    relight_faces, target, AnalyzeOptions, BackMode, FaceAnalysis, FaceMaps, LoadedPhoto,
    RelightJob, RelightOptions, RelightRegion, Relighter, Rotation,
};

/// Pixels on each side of the boundary (and the half distance inside the face).
const STEP: i64 = 4;

/// One photo's numbers: the 90th percentiles of the log-ratio differences across the boundary
/// and inside the face, and how many boundary pairs there were.
struct Seam {
    across: f64,
    inside: f64,
    pairs: usize,
}

/// Value of per-window `values` at photo pixel (x, y), if inside the window.
fn at<T: Copy>(maps: &FaceMaps, values: &[T], x: i64, y: i64) -> Option<T> {
    let w = maps.window;
    let (cx, cy) = (x - i64::from(w.x0), y - i64::from(w.y0));
    if cx < 0 || cy < 0 || cx >= i64::from(w.width) || cy >= i64::from(w.height) {
        return None;
    }
    Some(values[(cy * i64::from(w.width) + cx) as usize])
}

fn p90(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[(v.len() * 9 / 10).min(v.len() - 1)]
}

/// The seam measure of `relit` against `photo` for the face `a` (its face maps give the
/// boundary, its head maps where the head is).
fn seam(photo: &LoadedPhoto, relit: &relight::LinearImage, a: &FaceAnalysis) -> Seam {
    let (w, h) = (
        i64::from(photo.linear.width),
        i64::from(photo.linear.height),
    );
    let face = &a.maps;
    let head = a.region_maps.as_ref().expect("head maps");
    let lum = |img: &relight::LinearImage, x: i64, y: i64| -> Option<f64> {
        if x < 0 || y < 0 || x >= w || y >= h {
            return None;
        }
        let p = img.data[(y * w + x) as usize];
        Some(f64::from(p[0] + p[1] + p[2]) / 3.0)
    };
    // log(relit / original) where neither the original nor the relit pixel is dark or clipped
    // (near black the ratio of two 8-bit values is their quantization, and the log of it
    // grows without bound) and the pixel is inside the head (matte weight ≥ 0.9), so the ratio
    // is the light's and not the blend's.
    let log_ratio = |x: i64, y: i64| -> Option<f64> {
        let o = lum(&photo.linear, x, y)?;
        let r = lum(relit, x, y)?;
        let in_head = at(head, &head.mask, x, y)? >= 0.9;
        let fine = |v: f64| v > 0.02 && v < 0.9;
        (in_head && fine(o) && fine(r)).then(|| (r / o).ln())
    };
    let m = |x: i64, y: i64| at(face, &face.mask, x, y).unwrap_or(0.0);
    let (mut across, mut inside) = (Vec::new(), Vec::new());
    let win = face.window;
    for y in i64::from(win.y0)..i64::from(win.y0 + win.height) {
        for x in i64::from(win.x0)..i64::from(win.x0 + win.width) {
            let c = m(x, y);
            if c >= 0.999 {
                // Inside: the same distance (2·STEP) horizontally and vertically, both ends on
                // the full mask.
                for (dx, dy) in [(STEP, 0), (0, STEP)] {
                    if m(x - dx, y - dy) >= 0.999 && m(x + dx, y + dy) >= 0.999 {
                        if let (Some(a), Some(b)) =
                            (log_ratio(x - dx, y - dy), log_ratio(x + dx, y + dy))
                        {
                            inside.push((a - b).abs());
                        }
                    }
                }
                continue;
            }
            // The boundary: where the mask crosses one half, sampled along its gradient.
            if !(0.4..=0.6).contains(&c) {
                continue;
            }
            let (gx, gy) = (m(x + 1, y) - m(x - 1, y), m(x, y + 1) - m(x, y - 1));
            let g = f64::from(gx.hypot(gy));
            if g < 1e-3 {
                continue;
            }
            let (ux, uy) = (f64::from(gx) / g, f64::from(gy) / g);
            let s = STEP as f64;
            let inner = (
                (x as f64 + ux * s).round() as i64,
                (y as f64 + uy * s).round() as i64,
            );
            let outer = (
                (x as f64 - ux * s).round() as i64,
                (y as f64 - uy * s).round() as i64,
            );
            if m(inner.0, inner.1) < 0.9 || m(outer.0, outer.1) > 0.1 {
                continue;
            }
            if let (Some(a), Some(b)) = (log_ratio(inner.0, inner.1), log_ratio(outer.0, outer.1)) {
                across.push((a - b).abs());
            }
        }
    }
    assert!(
        across.len() >= 20 && inside.len() > 1000,
        "too few samples: {} across, {} inside",
        across.len(),
        inside.len()
    );
    Seam {
        pairs: across.len(),
        across: p90(across),
        inside: p90(inside),
    }
}

fn relit(photo: &LoadedPhoto, a: &FaceAnalysis, yaw: f32) -> relight::LinearImage {
    let jobs = [RelightJob {
        analysis: a,
        target: target::rotated(&a.estimate, Rotation::new(yaw, 0.0, 0.0).unwrap()),
    }];
    relight_faces(photo, &jobs, &RelightOptions::default())
        .expect("relight")
        .image
}

#[test]
fn no_seam_at_the_face_mask_when_the_head_is_relit() {
    let relighter = Relighter::new();
    let mut seen = 0;
    let mut failures = Vec::new();
    for name in ["astronaut.png", "obama.jpg", "obama2.jpg", "biden.jpg"] {
        let Some(path) = relight_testdata::face_photo(name) else {
            continue;
        };
        let photo = LoadedPhoto::load(&path, None).expect("load");
        let faces = relighter
            .analyze(
                &photo,
                &AnalyzeOptions {
                    back: BackMode::Dark,
                    region: RelightRegion::Head,
                    ..AnalyzeOptions::default()
                },
            )
            .expect("analyze");
        let a = &faces[0];
        let face_only = FaceAnalysis {
            region_maps: None,
            ..a.clone()
        };
        for yaw in [-55.0f32, 55.0] {
            let head = seam(&photo, &relit(&photo, a, yaw), a);
            let face = seam(&photo, &relit(&photo, &face_only, yaw), a);
            eprintln!(
                "{name} yaw {yaw:+}: |Δ log ratio| p90 across the mask's edge {:.3} (face region \
                 {:.3}) vs inside the face {:.3} (face region {:.3}); {} pairs",
                head.across, face.across, head.inside, face.inside, head.pairs
            );
            // The measure sees a seam: relighting the face alone jumps at its edge.
            if face.across <= 1.5 * face.inside {
                failures.push(format!(
                    "{name} yaw {yaw}: the face region's seam is not seen ({:.3} vs {:.3})",
                    face.across, face.inside
                ));
            }
            if head.across > head.inside {
                failures.push(format!(
                    "{name} yaw {yaw}: the ratio jumps at the mask's edge: {:.3} across vs {:.3} inside",
                    head.across, head.inside
                ));
            }
        }
        seen += 1;
    }
    assert!(seen >= 1);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
