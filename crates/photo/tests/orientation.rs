//! EXIF orientation: all eight tags give the same upright image, and outputs say "upright".

mod common;

use image::{DynamicImage, ImageFormat};
use relight_photo::testing::{stored_for_orientation, upright_position, with_orientation};
use relight_photo::{decode, encode_to_vec, load, save, Limits, Orientation, SaveOptions};

fn encode(img: &image::RgbImage, f: ImageFormat) -> Vec<u8> {
    let opts = SaveOptions {
        jpeg_quality: 95,
        ..SaveOptions::default()
    };
    encode_to_vec(&DynamicImage::ImageRgb8(img.clone()), f, &opts).unwrap()
}

#[test]
fn upright_position_is_a_bijection_for_every_tag() {
    let (w, h) = (5, 3);
    for o in 1..=8u16 {
        let (sw, sh) = if o >= 5 { (h, w) } else { (w, h) };
        let mut hit = vec![false; (w * h) as usize];
        for sy in 0..sh {
            for sx in 0..sw {
                let (x, y) = upright_position(o, w, h, sx, sy);
                assert!(x < w && y < h);
                assert!(!hit[(y * w + x) as usize], "o={o}");
                hit[(y * w + x) as usize] = true;
            }
        }
    }
}

#[test]
fn all_eight_orientations_of_a_png_load_identical() {
    // 5 × 3 with every pixel distinct: any wrong flip or turn changes some pixel.
    let upright =
        image::RgbImage::from_fn(5, 3, |x, y| image::Rgb([x as u8 * 40, y as u8 * 90, 7]));
    for o in 1..=8u16 {
        let stored = stored_for_orientation(&upright, o);
        let bytes = with_orientation(&encode(&stored, ImageFormat::Png), o).unwrap();
        let photo = decode(&bytes, &Limits::default()).unwrap();
        assert_eq!(photo.orientation.to_exif(), o as u8);
        assert_eq!(photo.to_rgb8(), upright, "orientation {o}");
    }
}

#[test]
fn all_eight_orientations_of_a_jpeg_load_alike() {
    // Dimensions a multiple of the 16-px MCU so the blocks line up after any turn.
    let upright = common::gradient(64, 48);
    for o in 1..=8u16 {
        let stored = stored_for_orientation(&upright, o);
        let bytes = with_orientation(&encode(&stored, ImageFormat::Jpeg), o).unwrap();
        let photo = decode(&bytes, &Limits::default()).unwrap();
        assert_eq!(photo.orientation.to_exif(), o as u8);
        let got = photo.to_rgb8();
        // Quality-95 JPEG of a smooth gradient; the next-nearest orientation differs by ≥ 128.
        let d = common::max_diff(&got, &upright);
        assert!(d <= 12, "orientation {o}: max difference {d}");
        // The tolerance separates right from wrong: ignoring the tag is far off.
        let ignored = decode(&encode(&stored, ImageFormat::Jpeg), &Limits::default()).unwrap();
        if o != 1 && ignored.width() == upright.width() {
            let d = common::max_diff(&ignored.to_rgb8(), &upright);
            assert!(d > 100, "orientation {o} ignored differs by only {d}");
        }
    }
}

#[test]
fn oriented_copies_of_a_real_photo_are_its_turns() {
    let Some(path) = relight_testdata::face_photo("obama.jpg") else {
        return;
    };
    let bytes = std::fs::read(&path).unwrap();
    let plain = decode(&bytes, &Limits::default()).unwrap();
    assert_eq!(plain.orientation, Orientation::NoTransforms);
    let mut expected = plain.image.clone();
    expected.apply_orientation(Orientation::Rotate90);
    // Replaces the camera's EXIF (tag 1) by tag 6; pixels untouched, so exactly a 90° turn.
    let turned = decode(&with_orientation(&bytes, 6).unwrap(), &Limits::default()).unwrap();
    assert_eq!(
        (turned.width(), turned.height()),
        (plain.height(), plain.width())
    );
    assert_eq!(turned.image, expected);
}

#[test]
fn saved_exif_says_upright() {
    let upright = common::gradient(32, 16);
    let stored = stored_for_orientation(&upright, 8);
    let bytes = with_orientation(&encode(&stored, ImageFormat::Png), 8).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("in.png");
    std::fs::write(&input, &bytes).unwrap();
    let photo = load(&input, &Limits::default()).unwrap();
    assert_eq!(photo.orientation, Orientation::Rotate270);
    for ext in ["png", "jpg"] {
        let out = dir.path().join(format!("out.{ext}"));
        save(&photo.image, &out, &SaveOptions::like(&photo)).unwrap();
        let again = load(&out, &Limits::default()).unwrap();
        assert!(again.exif.is_some(), "{ext}: EXIF dropped");
        assert_eq!(again.orientation, Orientation::NoTransforms, "{ext}");
        assert_eq!((again.width(), again.height()), (32, 16), "{ext}");
    }
}

#[test]
fn invalid_orientation_tags_mean_upright() {
    let img = common::gradient(4, 3);
    for o in [0u16, 9, 65535] {
        let bytes = with_orientation(&encode(&img, ImageFormat::Png), o).unwrap();
        let photo = decode(&bytes, &Limits::default()).unwrap();
        assert_eq!(photo.to_rgb8(), img, "tag {o}");
    }
}
