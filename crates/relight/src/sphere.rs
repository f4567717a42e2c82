//! The radiance environment map drawn as a lit sphere — the insets under the photos of Wen, Liu &
//! Huang's Fig. 5, `I_sphere(n)` of eq. 2 and 16 on a white diffuse sphere seen from the camera —
//! or unrolled as a lat-long picture, as 8-bit sRGB images ready to save. The drawing is
//! `relight_sh::sphere`'s; this module hands it over as images.

use relight_sh::sphere::{latlong_picture, sphere_picture, Picture, BACKGROUND};
pub use relight_sh::sphere::{Exposure, MAX_SIZE};
use relight_sh::ShRgb;

use crate::Result;

fn to_image(pic: Picture) -> image::RgbImage {
    let mut img = image::RgbImage::new(pic.width, pic.height);
    for (dst, src) in img.pixels_mut().zip(pic.pixels.iter()) {
        dst.0 = *src;
    }
    img
}

/// `sh` as a lit sphere `size` pixels wide (1..=[`MAX_SIZE`]).
pub fn sphere_image(sh: &ShRgb, size: u32, exposure: Exposure) -> Result<image::RgbImage> {
    Ok(to_image(sphere_picture(
        sh,
        size,
        exposure,
        relight_photo::srgb_encode,
    )?))
}

/// `sh` unrolled as a `2·size × size` lat-long picture (centre column behind the subject).
pub fn latlong_image(sh: &ShRgb, size: u32, exposure: Exposure) -> Result<image::RgbImage> {
    Ok(to_image(latlong_picture(
        sh,
        size,
        exposure,
        relight_photo::srgb_encode,
    )?))
}

/// Lit spheres side by side (`relight_sh::sphere`): one row per pair, `before | after`, each
/// `size` pixels. Each row shares one exposure (the auto exposure of the brighter sphere), so a
/// brighter "after" looks brighter. Coefficients that are not finite draw nothing (background).
pub fn sphere_sheet(pairs: &[(ShRgb, ShRgb)], size: u32) -> image::RgbImage {
    let size = size.clamp(16, MAX_SIZE);
    let rows = pairs.len().max(1) as u32;
    let mut img = image::RgbImage::from_pixel(2 * size, rows * size, image::Rgb(BACKGROUND));
    for (row, (a, b)) in pairs.iter().enumerate() {
        let auto = |sh: &ShRgb| {
            sphere_picture(sh, size, Exposure::default(), relight_photo::srgb_encode)
                .ok()
                .map(|p| p.scale)
        };
        // The smaller auto scale belongs to the brighter sphere: use it for both.
        let scale = match (auto(a), auto(b)) {
            (Some(x), Some(y)) => x.min(y),
            (Some(x), None) | (None, Some(x)) => x,
            (None, None) => continue,
        };
        let ev = scale.max(1e-12).log2();
        for (col, sh) in [a, b].into_iter().enumerate() {
            let Ok(pic) =
                sphere_picture(sh, size, Exposure::Fixed { ev }, relight_photo::srgb_encode)
            else {
                continue;
            };
            for (i, p) in pic.pixels.iter().enumerate() {
                let (x, y) = (i as u32 % pic.width, i as u32 / pic.width);
                img.put_pixel(col as u32 * size + x, row as u32 * size + y, image::Rgb(*p));
            }
        }
    }
    img
}
