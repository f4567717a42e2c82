//! Radiometry (paper §6): the sRGB curve, linear ⇄ stored round trips in every layout.

mod common;

use image::{DynamicImage, ImageBuffer, LumaA, Rgb, Rgba};
use relight_photo::{
    decode, encode_to_vec, BitDepth, ImageFormat, Limits, LinearImage, Photo, SaveOptions, Transfer,
};

fn photo_of(img: DynamicImage) -> Photo {
    // Through PNG bytes, as a user's file would come in.
    let bytes = encode_to_vec(&img, ImageFormat::Png, &SaveOptions::default()).unwrap();
    decode(&bytes, &Limits::default()).unwrap()
}

#[test]
fn srgb_curve_matches_the_standard() {
    // IEC 61966-2-1 reference points.
    let t = Transfer::Srgb;
    assert_eq!(t.to_linear(0.0), 0.0);
    assert!((t.to_linear(1.0) - 1.0).abs() < 1e-6);
    assert!((t.to_linear(0.04045) - 0.04045 / 12.92).abs() < 1e-9);
    assert!((t.to_linear(0.5) - 0.214_041_14).abs() < 1e-6);
    assert!((t.from_linear(0.214_041_14) - 0.5).abs() < 1e-6);
    assert!((t.from_linear(0.18) - 0.461_356_1).abs() < 1e-5);
    // Continuous at the joint of the two pieces.
    let below = t.to_linear(0.04045);
    let above = t.to_linear(0.040_450_1);
    assert!((above - below).abs() < 1e-6);
}

#[test]
fn every_8bit_value_survives_srgb_and_gamma_round_trips() {
    let grey = image::GrayImage::from_fn(256, 1, |x, _| image::Luma([x as u8]));
    let rgb = image::RgbImage::from_fn(256, 1, |x, _| Rgb([x as u8, 255 - x as u8, (x * 7) as u8]));
    for t in [
        Transfer::Srgb,
        Transfer::Gamma(2.2),
        Transfer::Gamma(1.8),
        Transfer::Linear,
    ] {
        for img in [
            DynamicImage::ImageLuma8(grey.clone()),
            DynamicImage::ImageRgb8(rgb.clone()),
        ] {
            let p = photo_of(img.clone());
            let back = p.image_from_linear(&p.to_linear(t), t).unwrap();
            assert_eq!(back, img, "{t:?}");
        }
    }
}

#[test]
fn to_linear_values_are_the_curve() {
    let p = photo_of(DynamicImage::ImageRgb8(image::RgbImage::from_fn(
        256,
        1,
        |x, _| Rgb([x as u8, 0, 255]),
    )));
    let lin = p.to_linear(Transfer::Srgb);
    for x in 0..256u32 {
        let v = lin.get(x, 0);
        assert_eq!(v[0], Transfer::Srgb.to_linear(x as f32 / 255.0));
        assert_eq!(v[1], 0.0);
        assert!((v[2] - 1.0).abs() < 1e-6);
    }
}

#[test]
fn default_transfer_by_bit_depth() {
    let p8 = photo_of(DynamicImage::new_rgb8(2, 2));
    let p16 = photo_of(DynamicImage::new_rgb16(2, 2));
    assert_eq!(Transfer::default_for(&p8), Transfer::Srgb);
    assert_eq!(Transfer::default_for(&p16), Transfer::Linear);
    assert!(Transfer::gamma(0.0).is_err());
    assert!(Transfer::gamma(f32::NAN).is_err());
    assert_eq!(Transfer::gamma(2.2).unwrap(), Transfer::Gamma(2.2));
}

#[test]
fn sixteen_bit_stays_sixteen_bit_and_exact() {
    let img = ImageBuffer::<Rgb<u16>, _>::from_fn(256, 256, |x, y| {
        Rgb([
            (x * 256 + y) as u16,
            (y * 256 + x) as u16,
            65535 - (x * 256 + y) as u16,
        ])
    });
    let img = DynamicImage::ImageRgb16(img);
    let p = photo_of(img.clone());
    assert_eq!(p.bit_depth(), BitDepth::U16);
    let t = Transfer::default_for(&p);
    let back = p.image_from_linear(&p.to_linear(t), t).unwrap();
    assert_eq!(back, img);
    // And through a PNG file: still 16-bit, same samples.
    let bytes = encode_to_vec(&back, ImageFormat::Png, &SaveOptions::default()).unwrap();
    assert_eq!(decode(&bytes, &Limits::default()).unwrap().image, img);
}

#[test]
fn grey_with_alpha_stays_grey_with_alpha() {
    let img = DynamicImage::ImageLumaA8(ImageBuffer::<LumaA<u8>, _>::from_fn(300, 300, |x, y| {
        LumaA([(x % 256) as u8, (y % 256) as u8])
    }));
    let p = photo_of(img.clone());
    assert!(p.is_grey() && p.has_alpha());
    let mut lin = p.to_linear(Transfer::Srgb);
    assert!(lin.data.iter().all(|v| v[0] == v[1] && v[1] == v[2]));
    let back = p.image_from_linear(&lin, Transfer::Srgb).unwrap();
    assert_eq!(back, img);
    // An edit changes the grey, never the alpha.
    for v in &mut lin.data {
        *v = [0.0; 3];
    }
    let black = p.image_from_linear(&lin, Transfer::Srgb).unwrap();
    let DynamicImage::ImageLumaA8(b) = black else {
        panic!("layout changed")
    };
    for (q, o) in b.pixels().zip(img.to_luma_alpha8().pixels()) {
        assert_eq!(q[0], 0);
        assert_eq!(q[1], o[1]);
    }
}

#[test]
fn rgba_alpha_is_kept_and_exported() {
    let img = DynamicImage::ImageRgba16(ImageBuffer::<Rgba<u16>, _>::from_fn(20, 10, |x, y| {
        Rgba([x as u16 * 3000, y as u16 * 6000, 100, (x * y) as u16 * 300])
    }));
    let p = photo_of(img.clone());
    let alpha = p.alpha().unwrap();
    assert_eq!(alpha.len(), 200);
    assert_eq!(alpha[21], (1.0 * 1.0 * 300.0) / 65535.0);
    let t = Transfer::Linear;
    assert_eq!(p.image_from_linear(&p.to_linear(t), t).unwrap(), img);
}

#[test]
fn encoding_clamps_and_rounds() {
    let p = photo_of(DynamicImage::new_rgb8(4, 1));
    let lin = LinearImage {
        width: 4,
        height: 1,
        data: vec![
            [-1.0, 2.0, f32::NAN],
            [0.5, 0.5, 0.5],
            [1.0, 0.0, f32::INFINITY],
            [1e-9; 3],
        ],
    };
    let out = p
        .image_from_linear(&lin, Transfer::Linear)
        .unwrap()
        .to_rgb8();
    assert_eq!(
        out.as_raw(),
        &[0, 255, 0, 128, 128, 128, 255, 0, 255, 0, 0, 0]
    );
}

#[test]
fn size_mismatch_is_an_error() {
    let p = photo_of(DynamicImage::new_rgb8(4, 4));
    let err = p
        .image_from_linear(&LinearImage::new(4, 3), Transfer::Srgb)
        .unwrap_err();
    assert!(err.to_string().contains("4×3"), "{err}");
}

#[test]
fn large_images_convert_in_parallel_like_small_ones() {
    // Above PARALLEL_PIXELS the rayon path runs; its result must equal the per-pixel curve.
    let img = common::gradient(1000, 300);
    let p = photo_of(DynamicImage::ImageRgb8(img.clone()));
    let lin = p.to_linear(Transfer::Srgb);
    for (i, px) in img.pixels().enumerate() {
        for c in 0..3 {
            assert_eq!(
                lin.data[i][c],
                Transfer::Srgb.to_linear(px[c] as f32 / 255.0)
            );
        }
    }
    assert_eq!(
        p.image_from_linear(&lin, Transfer::Srgb).unwrap().to_rgb8(),
        img
    );
    assert_eq!(p.to_rgb8(), img);
    assert!(matches!(p.rgb8(), std::borrow::Cow::Borrowed(_)));
    assert_eq!(*p.rgb8(), img);
}

#[test]
fn to_rgb8_of_grey_and_rgba() {
    let g = image::GrayImage::from_fn(400, 300, |x, y| image::Luma([(x ^ y) as u8]));
    let p = photo_of(DynamicImage::ImageLuma8(g.clone()));
    let rgb = p.to_rgb8();
    assert_eq!(*p.rgb8(), rgb);
    for (a, b) in rgb.pixels().zip(g.pixels()) {
        assert_eq!(a.0, [b[0]; 3]);
    }
    let rgba = ImageBuffer::<Rgba<u8>, _>::from_fn(400, 300, |x, y| Rgba([x as u8, y as u8, 3, 9]));
    let p = photo_of(DynamicImage::ImageRgba8(rgba.clone()));
    assert_eq!(p.to_rgb8(), DynamicImage::ImageRgba8(rgba).to_rgb8());
}

#[test]
fn to_linear_into_reuses_any_buffer() {
    let p = photo_of(DynamicImage::ImageRgb8(common::gradient(30, 20)));
    let want = p.to_linear(Transfer::Srgb);
    for start in [
        LinearImage::new(0, 0),
        LinearImage::new(100, 100),
        LinearImage::new(30, 20),
    ] {
        let mut out = start;
        out.data.iter_mut().for_each(|v| *v = [9.0; 3]);
        p.to_linear_into(Transfer::Srgb, &mut out);
        assert_eq!(out, want);
    }
}

/// `image_from_linear_in` converts only the given rectangles: inside them it equals the full
/// conversion, outside them every pixel is the photo's own, in every layout.
#[test]
fn encoding_only_the_windows_equals_the_full_conversion_inside_them() {
    let (w, h) = (37u32, 29u32);
    let rgba = ImageBuffer::from_fn(w, h, |x, y| {
        Rgba([
            (x * 7) as u8,
            (y * 9) as u8,
            (x * y) as u8,
            (255 - x * 3) as u8,
        ])
    });
    let grey_alpha =
        ImageBuffer::from_fn(w, h, |x, y| LumaA([(x * 5 + y) as u8, (200 - y * 2) as u8]));
    let rgb16 = ImageBuffer::from_fn(w, h, |x, y| {
        Rgb([(x * 1700) as u16, (y * 2100) as u16, ((x + y) * 900) as u16])
    });
    let rgb8 = ImageBuffer::from_fn(w, h, |x, y| {
        Rgb([(x * 5 + 3) as u8, (y * 8) as u8, (x * y + 40) as u8])
    });
    let rects = [[3u32, 4, 10, 8], [20, 15, 30, 30], [8, 6, 5, 5]]; // the second runs off the edge
    for (img, t) in [
        (DynamicImage::ImageRgb8(rgb8), Transfer::Srgb),
        (DynamicImage::ImageRgba8(rgba), Transfer::Srgb),
        (DynamicImage::ImageLumaA8(grey_alpha), Transfer::Gamma(2.2)),
        (DynamicImage::ImageRgb16(rgb16), Transfer::Linear),
    ] {
        let p = photo_of(img);
        let mut lin = p.to_linear(t);
        for v in lin.data.iter_mut() {
            *v = [v[0] * 1.7, v[1] * 0.6, v[2] * 1.1 + 0.01]; // "relit" everywhere
        }
        let full = p.image_from_linear(&lin, t).unwrap();
        let part = p.image_from_linear_in(&lin, t, &rects).unwrap();
        assert_eq!(part.color(), full.color());
        let inside = |x: u32, y: u32| {
            rects
                .iter()
                .any(|r| x >= r[0] && x < r[0] + r[2] && y >= r[1] && y < r[1] + r[3])
        };
        let (f, q, o) = (full.to_rgba16(), part.to_rgba16(), p.image.to_rgba16());
        for (x, y, px) in q.enumerate_pixels() {
            let want = if inside(x, y) {
                f.get_pixel(x, y)
            } else {
                o.get_pixel(x, y)
            };
            assert_eq!(
                px,
                want,
                "{:?} at ({x}, {y}), inside {}",
                p.image.color(),
                inside(x, y)
            );
        }
    }
}
