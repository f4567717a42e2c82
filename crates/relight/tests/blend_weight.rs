//! The blend weight of a whole-head relight (issue 13, items 1 and 3) follows the person matte:
//! the ratio image (eq. 8, 13) is applied with the person's share of each pixel's light
//! (`relight_head::matte::composite`), which may differ from the matte where a pixel is mixed
//! and depends on the pixel's brightness, but never jumps where neither the matte nor the photo
//! does. A first version did, along the matte's 0.95
//! contour and the square windows of its mean: a staircase of patches on obama.jpg's ear at yaw
//! +55, relit and unrelit side by side.
//!
//! The committable photos: `astronaut.png` (committed) always; `obama.jpg`, `obama2.jpg` and
//! `biden.jpg` from the reference data when it is there (skipped without it, an error under
//! RELIGHT_REQUIRE_SHARED).

use relight::{AnalyzeOptions, FaceAnalysis, LoadedPhoto, Relighter};
use relight_head::matte::{Matte, Matting};

/// A jump of the weight between neighbours...
const JUMP: f32 = 0.25;
/// ... where the matte changes by less than this...
const STILL: f32 = 0.05;
/// ... and the photo's luminance by less than this share.
const STILL_PHOTO: f32 = 0.1;

/// A shared photo (`None` without the reference data), analyzed as the commands do (the whole
/// head), with its person matte.
fn analyzed(name: &str) -> Option<(LoadedPhoto, Vec<FaceAnalysis>, Matte)> {
    let path = relight_testdata::face_photo(name)?;
    let photo = LoadedPhoto::load(&path, None).expect("photo");
    let faces = Relighter::new()
        .analyze(&photo, &AnalyzeOptions::default())
        .expect("analysis");
    let matte = Matting::new()
        .expect("matte models")
        .matte(&photo.photo.rgb8())
        .expect("matte");
    Some((photo, faces, matte))
}

#[test]
fn the_blend_weight_jumps_only_where_the_matte_does() {
    for name in ["astronaut.png", "obama.jpg", "obama2.jpg", "biden.jpg"] {
        let Some((photo, faces, matte)) = analyzed(name) else {
            continue;
        };
        let pw = photo.photo.width() as usize;
        for a in &faces {
            let head = a.region_maps.as_ref().expect("head maps");
            let win = head.window;
            let (ww, wh) = (win.width as usize, win.height as usize);
            // Pixels outside the face mask's core, where the weight is the matte's business.
            let face = &a.maps;
            let in_core = |x: usize, y: usize| {
                let (fx, fy) = (
                    x as i64 - face.window.x0 as i64,
                    y as i64 - face.window.y0 as i64,
                );
                fx >= 0
                    && fy >= 0
                    && (fx as u32) < face.window.width
                    && (fy as u32) < face.window.height
                    && face.mask[fy as usize * face.window.width as usize + fx as usize] > 0.0
            };
            let (mut pairs, mut jumps, mut largest) = (0usize, 0usize, 0.0f32);
            for y in 0..wh {
                for x in 0..ww {
                    let (px, py) = (win.x0 as usize + x, win.y0 as usize + y);
                    for (dx, dy) in [(1usize, 0usize), (0, 1)] {
                        if x + dx >= ww || y + dy >= wh {
                            continue;
                        }
                        let (qx, qy) = (px + dx, py + dy);
                        if in_core(px, py) || in_core(qx, qy) {
                            continue;
                        }
                        let (wp, wq) = (head.mask[y * ww + x], head.mask[(y + dy) * ww + x + dx]);
                        if wp <= 0.0 && wq <= 0.0 {
                            continue;
                        }
                        pairs += 1;
                        let (ap, aq) = (matte.alpha[py * pw + px], matte.alpha[qy * pw + qx]);
                        let lum = |i: usize| {
                            let p = photo.linear.data[i];
                            0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2]
                        };
                        let (lp, lq) = (lum(py * pw + px), lum(qy * pw + qx));
                        let photo_still = (lp - lq).abs() < STILL_PHOTO * lp.max(lq);
                        let still = (ap - aq).abs() < STILL && photo_still;
                        if still {
                            largest = largest.max((wp - wq).abs());
                        }
                        if (wp - wq).abs() > JUMP && still {
                            jumps += 1;
                        }
                    }
                }
            }
            eprintln!(
                "{name} face {}: {jumps} jumps of the weight over {JUMP} where the matte moves \
                 under {STILL} and the photo under {STILL_PHOTO} of its brightness, of {pairs} \
                 neighbour pairs of the head (the largest change there {largest:.3})",
                a.index
            );
            assert!(pairs > 1000, "{name}: {pairs} pairs");
            assert_eq!(jumps, 0, "{name} face {}: {jumps} jumps", a.index);
        }
    }
}

/// The ears of two shared photos (boxes inside each ear's outline, x0, x1, y0, y1 in photo
/// pixels, drawn on the photos by hand): the matte says about 0.75 there (less toward the rim
/// and the top), so the ear was relit by three quarters.
const EARS: [(&str, [usize; 4]); 2] = [
    ("obama.jpg", [352, 368, 212, 275]),
    ("obama2.jpg", [495, 525, 400, 470]),
];

#[test]
fn an_ear_the_matte_is_unsure_of_is_relit_as_the_head() {
    use relight_head::{head_geometry_in_photo, GeometryOptions};
    for (name, [x0, x1, y0, y1]) in EARS {
        let Some((photo, faces, matte)) = analyzed(name) else {
            continue;
        };
        let (pw, ph) = (photo.photo.width(), photo.photo.height());
        let pairs: Vec<_> = faces.iter().map(|a| (&a.face, &a.maps)).collect();
        let weights = |ears: bool| {
            let opts = GeometryOptions {
                ears,
                ..GeometryOptions::default()
            };
            let heads =
                head_geometry_in_photo(pw, ph, &matte.alpha, &photo.linear.data, &pairs, &opts);
            let head = heads.into_iter().next().expect("a head");
            let win = head.window;
            let at = |x: usize, y: usize| {
                let (wx, wy) = (x - win.x0 as usize, y - win.y0 as usize);
                head.weight[wy * win.width as usize + wx]
            };
            let mut ear = 0.0;
            for y in y0..y1 {
                for x in x0..x1 {
                    ear += at(x, y);
                }
            }
            ear /= ((x1 - x0) * (y1 - y0)) as f32;
            // The background beside the ear: every pixel of the head's window within a
            // quarter face height of the ear's box that the matte gives to the background.
            let r = (x1 - x0).max(y1 - y0);
            let (mut bg, mut n) = (0.0f32, 0usize);
            for y in y0.saturating_sub(r)..(y1 + r).min(ph as usize) {
                for x in x0.saturating_sub(r)..(x1 + r).min(pw as usize) {
                    let inside = x >= win.x0 as usize
                        && y >= win.y0 as usize
                        && x < (win.x0 + win.width) as usize
                        && y < (win.y0 + win.height) as usize;
                    if inside && matte.alpha[y * pw as usize + x] < 0.01 {
                        bg = bg.max(at(x, y));
                        n += 1;
                    }
                }
            }
            (ear, bg, n)
        };
        let (with, bg_with, n) = weights(true);
        let (without, bg_without, _) = weights(false);
        let matte_mean = (y0..y1)
            .flat_map(|y| (x0..x1).map(move |x| (x, y)))
            .map(|(x, y)| matte.alpha[y * pw as usize + x])
            .sum::<f32>()
            / ((x1 - x0) * (y1 - y0)) as f32;
        eprintln!(
            "{name}: the ear's mean matte {matte_mean:.3}, its mean blend weight {without:.3} \
             without the ear's lift, {with:.3} with it; the most weight on the background beside \
             it ({n} pixels) {bg_without:.4} / {bg_with:.4}"
        );
        assert!(n > 100, "{name}: {n} background pixels");
        assert!(with >= 0.9, "{name}: the ear's weight {with}");
        assert!(with > without + 0.1, "{name}: {with} against {without}");
        assert!(
            bg_with <= bg_without + 0.005,
            "{name}: the background beside the ear {bg_with} against {bg_without}"
        );
    }
}
