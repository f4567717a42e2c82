//! `overlay.png`: the fitted mesh drawn over the photo, so a person can judge the geometry that
//! gives the normals n(v) of eq. 1–2 and 16 (no equation of the paper itself).
//!
//! Mesh edges are drawn thin and translucent, the contours (face oval, eyes, brows, lips, nose)
//! bold in their region's colour, the face's box in red with its index (the `--face N` to pick
//! it) in a corner. Lines are anti-aliased (coverage of a box-filtered capsule) and scale with
//! the face, so they stay visible on a 12-megapixel photo.

use crate::canonical::{canonical, NUM_LANDMARKS};
use crate::raster::{capsule_row, face_size};
use crate::types::Face;
use image::RgbImage;

/// 3×5 bitmap digits, one row per entry, the top bit (4) the left column.
const DIGITS: [[u8; 5]; 10] = [
    [7, 5, 5, 5, 7],
    [2, 6, 2, 2, 7],
    [7, 1, 7, 4, 7],
    [7, 1, 7, 1, 7],
    [5, 5, 7, 1, 1],
    [7, 4, 7, 1, 7],
    [7, 4, 7, 5, 7],
    [7, 1, 1, 1, 1],
    [7, 5, 7, 5, 7],
    [7, 5, 7, 1, 7],
];

fn blend(img: &mut RgbImage, x: u32, y: u32, c: [u8; 3], a: f32) {
    let p = img.get_pixel_mut(x, y);
    for (o, &v) in p.0.iter_mut().zip(&c) {
        *o = (*o as f32 * (1.0 - a) + v as f32 * a).round() as u8;
    }
}

/// An anti-aliased segment of width `lw` (pixels), opacity `alpha`.
fn line(img: &mut RgbImage, a: [f32; 2], b: [f32; 2], lw: f32, c: [u8; 3], alpha: f32) {
    let (w, h) = img.dimensions();
    let hw = lw * 0.5;
    let pad = hw + 1.0;
    if !(a.iter().chain(&b).all(|v| v.is_finite())) {
        return;
    }
    let x0 = (a[0].min(b[0]) - pad).floor().max(0.0);
    let x1 = (a[0].max(b[0]) + pad).ceil().min(w as f32 - 1.0);
    let y0 = (a[1].min(b[1]) - pad).floor().max(0.0);
    let y1 = (a[1].max(b[1]) + pad).ceil().min(h as f32 - 1.0);
    if !(x0 <= x1 && y0 <= y1) {
        return;
    }
    let d = [b[0] - a[0], b[1] - a[1]];
    let len2 = d[0] * d[0] + d[1] * d[1];
    for y in y0 as u32..=y1 as u32 {
        // Only the pixels of this row near the segment: a long segment crossing the picture
        // costs its length, not the picture's area.
        let Some((lo, hi)) = capsule_row(a, b, pad, y as f32 + 0.5) else {
            continue;
        };
        let (c0, c1) = ((lo - 0.5).floor().max(x0), (hi + 0.5).ceil().min(x1));
        if c0 > c1 {
            continue;
        }
        for x in c0 as u32..=c1 as u32 {
            let p = [x as f32 + 0.5 - a[0], y as f32 + 0.5 - a[1]];
            let t = if len2 > 0.0 {
                ((p[0] * d[0] + p[1] * d[1]) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let e = (p[0] - t * d[0]).hypot(p[1] - t * d[1]);
            let cov = (hw + 0.5 - e).clamp(0.0, 1.0);
            if cov > 0.0 {
                blend(img, x, y, c, cov * alpha);
            }
        }
    }
}

fn filled_rect(img: &mut RgbImage, x: f32, y: f32, w: f32, h: f32, c: [u8; 3], alpha: f32) {
    let (iw, ih) = img.dimensions();
    let (x0, y0) = (x.max(0.0) as u32, y.max(0.0) as u32);
    let (x1, y1) = (
        ((x + w).max(0.0) as u32).min(iw),
        ((y + h).max(0.0) as u32).min(ih),
    );
    for yy in y0..y1 {
        for xx in x0..x1 {
            blend(img, xx, yy, c, alpha);
        }
    }
}

fn number(img: &mut RgbImage, mut x: f32, y: f32, cell: f32, n: usize) {
    let s = n.to_string();
    let width = s.len() as f32 * 4.0 * cell + cell;
    filled_rect(img, x, y, width, 7.0 * cell, [0, 0, 0], 0.7);
    x += cell;
    for ch in s.bytes() {
        let g = DIGITS[(ch - b'0') as usize];
        for (r, bits) in g.iter().enumerate() {
            for col in 0..3 {
                if bits & (4 >> col) != 0 {
                    filled_rect(
                        img,
                        x + col as f32 * cell,
                        y + (r as f32 + 1.0) * cell,
                        cell,
                        cell,
                        [255, 255, 255],
                        1.0,
                    );
                }
            }
        }
        x += 4.0 * cell;
    }
}

/// Draws each face's mesh, contours, box and index over the photo.
pub fn draw_overlay(rgb: &mut RgbImage, faces: &[Face]) {
    let mesh = canonical();
    let c = &mesh.contours;
    for (fi, face) in faces.iter().enumerate() {
        let [bx, by, bw, bh] = face.bbox;
        let ok = face.landmarks.len() == NUM_LANDMARKS
            && face.landmarks.iter().flatten().all(|v| v.is_finite());
        let size = if ok {
            face_size(&face.landmarks)
        } else {
            bw.max(bh)
        };
        let size = if size.is_finite() { size } else { 0.0 };
        let lw = (size / 400.0).max(1.0);
        if ok {
            let p = |i: u16| [face.landmarks[i as usize][0], face.landmarks[i as usize][1]];
            for e in &mesh.edges {
                line(rgb, p(e[0]), p(e[1]), lw * 0.7, [120, 255, 140], 0.45);
            }
            let loops: [(&Vec<u16>, [u8; 3]); 7] = [
                (&c.face_oval, [255, 230, 60]),
                (&c.right_eye, [60, 200, 255]),
                (&c.left_eye, [60, 200, 255]),
                (&c.right_brow, [255, 150, 40]),
                (&c.left_brow, [255, 150, 40]),
                (&c.lips_outer, [255, 60, 120]),
                (&c.lips_inner, [255, 60, 120]),
            ];
            for (lp, col) in loops {
                for k in 0..lp.len() {
                    line(
                        rgb,
                        p(lp[k]),
                        p(lp[(k + 1) % lp.len()]),
                        lw * 1.5,
                        col,
                        0.95,
                    );
                }
            }
            for e in &c.nose_edges {
                line(rgb, p(e[0]), p(e[1]), lw * 1.5, [255, 255, 255], 0.8);
            }
        }
        if [bx, by, bw, bh].iter().all(|v| v.is_finite()) {
            let red = [255, 40, 40];
            let corners = [[bx, by], [bx + bw, by], [bx + bw, by + bh], [bx, by + bh]];
            for k in 0..4 {
                line(rgb, corners[k], corners[(k + 1) % 4], lw * 2.0, red, 1.0);
            }
            let cell = (size / 45.0).max(2.0).round();
            number(rgb, bx, (by - 7.0 * cell).max(0.0), cell, fi);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::manual::Pose;

    #[test]
    fn draws_inside_and_survives_faces_off_the_image() {
        let lm = Pose::from_angles(0.1, 0.0, 0.0, 8.0, [100.0, 100.0]).landmarks();
        let face = Face {
            bbox: [40.0, 20.0, 120.0, 160.0],
            score: 1.0,
            landmarks: lm.clone(),
        };
        let mut img = RgbImage::new(200, 200);
        draw_overlay(&mut img, std::slice::from_ref(&face));
        let lit = img.pixels().filter(|p| p.0 != [0, 0, 0]).count();
        assert!(lit > 2000, "{lit} pixels drawn");
        // The eye corner 33 lies on a drawn eye contour.
        let e = lm[33];
        assert_ne!(img.get_pixel(e[0] as u32, e[1] as u32).0, [0, 0, 0]);
        // Far outside, NaN and malformed faces draw nothing harmful.
        let off: Vec<[f32; 3]> = lm.iter().map(|p| [p[0] + 1e6, p[1] - 1e6, p[2]]).collect();
        let bad = Face {
            bbox: [f32::NAN, 0.0, 1.0, 1.0],
            score: 1.0,
            landmarks: vec![[f32::NAN; 3]; 468],
        };
        let short = Face {
            bbox: [0.0, 0.0, 10.0, 10.0],
            score: 1.0,
            landmarks: vec![[1.0; 3]; 3],
        };
        // A mesh a thousand times the picture: each edge costs its length inside, not the area.
        let huge: Vec<[f32; 3]> = lm
            .iter()
            .map(|p| {
                [
                    (p[0] - 100.0) * 1000.0 + 100.0,
                    (p[1] - 100.0) * 1000.0 + 100.0,
                    p[2],
                ]
            })
            .collect();
        let huge = Face {
            landmarks: huge,
            ..face.clone()
        };
        draw_overlay(
            &mut img,
            &[
                Face {
                    landmarks: off,
                    ..face
                },
                bad,
                short,
                huge,
            ],
        );
    }
}
