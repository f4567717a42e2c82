//! Shared test helpers: building synthetic images. (The reference data of ../shared is found
//! with relight_testdata.)
#![allow(dead_code)]

/// A smooth, asymmetric RGB test image (no two orientations of it look alike).
pub fn gradient(w: u32, h: u32) -> image::RgbImage {
    image::RgbImage::from_fn(w, h, |x, y| {
        image::Rgb([
            (x * 255 / (w - 1)) as u8,
            (y * 255 / (h - 1)) as u8,
            ((x + 2 * y) * 255 / (w - 1 + 2 * (h - 1))) as u8,
        ])
    })
}

/// Largest per-channel difference of two images of the same size.
#[track_caller]
pub fn max_diff(a: &image::RgbImage, b: &image::RgbImage) -> u8 {
    assert_eq!(a.dimensions(), b.dimensions(), "sizes differ");
    a.as_raw()
        .iter()
        .zip(b.as_raw())
        .map(|(x, y)| x.abs_diff(*y))
        .max()
        .unwrap_or(0)
}
