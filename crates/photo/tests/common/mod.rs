//! Shared test helpers: locating ../shared, building synthetic images.
#![allow(dead_code)]

use std::path::PathBuf;

/// ../shared (or $RELIGHT_SHARED); panics naming the path when it is missing.
pub fn shared() -> PathBuf {
    let p = std::env::var_os("RELIGHT_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared")));
    assert!(
        p.join("data/faces").is_dir(),
        "shared test data missing: {} (set RELIGHT_SHARED to its location)",
        p.join("data/faces").display()
    );
    p
}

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
