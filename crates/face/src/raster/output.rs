//! 8-bit pictures of the rasterized maps, for `relight geometry`'s `normals.png`, `mask.png`
//! and `regions.png`: a person looks at them to see what normals n(v) (eq. 1–2, 16) and which
//! skin pixels the estimation will use. Pure functions into image buffers; encoding is
//! `relight-photo`'s job.
//!
//! Several faces are composed into one picture of the whole photo; where they overlap, each
//! pixel shows the face whose mask is largest there (the first such face on ties).

use crate::types::{FaceMaps, Region};
use image::{GrayImage, Rgb, RgbImage};

/// Colour of each [`Region`] in `regions.png`, indexed by the region's `u8` value:
/// outside black, skin beige, eyes blue, brows brown, lips red, nostrils green.
pub const REGION_PALETTE: [[u8; 3]; 6] = [
    [0, 0, 0],
    [224, 184, 150],
    [40, 110, 255],
    [120, 70, 20],
    [220, 30, 60],
    [40, 200, 80],
];

/// For every photo pixel covered by some face: the face and the index in its maps.
fn compose(
    width: u32,
    height: u32,
    maps: &[FaceMaps],
    mut put: impl FnMut(u32, u32, &FaceMaps, usize),
) {
    let mut best = vec![-1.0f32; width as usize * height as usize];
    let mut owner = vec![u32::MAX; best.len()];
    for (f, m) in maps.iter().enumerate() {
        let win = m.window;
        if m.region.len() != win.width as usize * win.height as usize {
            continue; // malformed maps: nothing to show.
        }
        for y in 0..win.height {
            let py = win.y0 + y;
            if py >= height {
                break;
            }
            for x in 0..win.width {
                let px = win.x0 + x;
                if px >= width {
                    break;
                }
                let i = (y * win.width + x) as usize;
                let o = (py * width + px) as usize;
                if m.region[i] != Region::Outside as u8 && m.mask[i] > best[o] {
                    best[o] = m.mask[i];
                    owner[o] = f as u32;
                }
            }
        }
    }
    for (o, &f) in owner.iter().enumerate() {
        if f != u32::MAX {
            let m = &maps[f as usize];
            let (px, py) = (o as u32 % width, o as u32 / width);
            let i = ((py - m.window.y0) * m.window.width + (px - m.window.x0)) as usize;
            put(px, py, m, i);
        }
    }
}

/// `normals.png`: RGB = (n + 1) / 2 of the camera-frame normal (a frontal pixel is
/// (128, 128, 255)); black off the face.
pub fn normals_rgb(width: u32, height: u32, maps: &[FaceMaps]) -> RgbImage {
    let mut img = RgbImage::new(width, height);
    compose(width, height, maps, |x, y, m, i| {
        let n = m.normals[i];
        let c = n.map(|v| ((v.clamp(-1.0, 1.0) + 1.0) * 0.5 * 255.0).round() as u8);
        img.put_pixel(x, y, Rgb(c));
    });
    img
}

/// `mask.png`: the soft mask, 0–255 (the largest over faces).
pub fn mask_gray(width: u32, height: u32, maps: &[FaceMaps]) -> GrayImage {
    let mut img = GrayImage::new(width, height);
    for m in maps {
        let win = m.window;
        if m.mask.len() != win.width as usize * win.height as usize {
            continue;
        }
        for y in 0..win.height.min(height.saturating_sub(win.y0)) {
            for x in 0..win.width.min(width.saturating_sub(win.x0)) {
                let v =
                    (m.mask[(y * win.width + x) as usize].clamp(0.0, 1.0) * 255.0).round() as u8;
                let p = img.get_pixel_mut(win.x0 + x, win.y0 + y);
                p.0[0] = p.0[0].max(v);
            }
        }
    }
    img
}

/// `regions.png`: each pixel's region in the colours of [`REGION_PALETTE`].
pub fn regions_rgb(width: u32, height: u32, maps: &[FaceMaps]) -> RgbImage {
    let mut img = RgbImage::new(width, height);
    compose(width, height, maps, |x, y, m, i| {
        let r = m.region[i] as usize;
        img.put_pixel(x, y, Rgb(REGION_PALETTE[r.min(REGION_PALETTE.len() - 1)]));
    });
    img
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::types::Window;
    use image::Luma;

    fn maps(x0: u32, y0: u32, mask: f32, n: [f32; 3], region: Region) -> FaceMaps {
        FaceMaps {
            window: Window {
                x0,
                y0,
                width: 2,
                height: 2,
            },
            normals: vec![n; 4],
            depth: vec![0.0; 4],
            mask: vec![mask; 4],
            region: vec![region as u8; 4],
        }
    }

    #[test]
    fn encodes_and_composes() {
        let a = maps(0, 0, 0.5, [0.0, 0.0, 1.0], Region::Skin);
        let b = maps(1, 1, 1.0, [1.0, 0.0, 0.0], Region::Lips);
        let n = normals_rgb(4, 4, &[a.clone(), b.clone()]);
        assert_eq!(n.get_pixel(0, 0).0, [128, 128, 255]);
        // Overlap at (1, 1): b's mask is larger.
        assert_eq!(n.get_pixel(1, 1).0, [255, 128, 128]);
        assert_eq!(n.get_pixel(3, 3).0, [0, 0, 0]);
        let r = regions_rgb(4, 4, &[a.clone(), b.clone()]);
        assert_eq!(r.get_pixel(0, 1).0, REGION_PALETTE[1]);
        assert_eq!(r.get_pixel(2, 2).0, REGION_PALETTE[4]);
        let m = mask_gray(4, 4, &[a, b]);
        assert_eq!(m.get_pixel(0, 0), &Luma([128]));
        assert_eq!(m.get_pixel(1, 1), &Luma([255]));
        // A window hanging over the edge of the picture is clipped, not a panic.
        let c = maps(3, 3, 1.0, [0.0, 1.0, 0.0], Region::Skin);
        assert_eq!(
            normals_rgb(4, 4, std::slice::from_ref(&c))
                .get_pixel(3, 3)
                .0,
            [128, 255, 128]
        );
        assert_eq!(mask_gray(4, 4, &[c]).get_pixel(3, 3), &Luma([255]));
    }
}
