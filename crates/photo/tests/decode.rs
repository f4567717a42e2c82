//! Decoding: every photo of ../shared/data/faces, malformed files, the size limits, random bytes.

mod common;

use proptest::prelude::*;
use relight_photo::{decode, load, BitDepth, ImageFormat, Limits, PhotoError};
use std::path::Path;

/// The faces of ../shared with what `file(1)` says about them: (name, format, width, height, grey, alpha).
const FACES: &[(&str, ImageFormat, u32, u32, bool, bool)] = &[
    ("32bit.png", ImageFormat::Png, 626, 1200, false, true),
    ("astronaut.png", ImageFormat::Png, 512, 512, false, false),
    ("biden.jpg", ImageFormat::Jpeg, 970, 2204, false, false),
    ("einstein.jpg", ImageFormat::Jpeg, 817, 1024, true, false),
    ("kodim04.png", ImageFormat::Png, 512, 768, false, false),
    ("kodim15.png", ImageFormat::Png, 768, 512, false, false),
    ("kodim18.png", ImageFormat::Png, 512, 768, false, false),
    ("obama.jpg", ImageFormat::Jpeg, 910, 1137, false, false),
    ("obama2.jpg", ImageFormat::Jpeg, 626, 1200, false, false),
    ("obama3.jpg", ImageFormat::Jpeg, 1434, 2333, false, false),
    ("takeo.ppm", ImageFormat::Pnm, 150, 225, false, false),
];

#[test]
fn decodes_every_shared_face_photo() {
    let Some(dir) = relight_testdata::shared("data/faces") else {
        return;
    };
    let mut seen = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
        if !matches!(
            ext,
            "png" | "jpg" | "jpeg" | "ppm" | "pgm" | "webp" | "tif" | "tiff"
        ) {
            continue;
        }
        let name = path.file_name().unwrap().to_str().unwrap();
        let photo = load(&path, &Limits::default()).unwrap_or_else(|e| panic!("{e}"));
        let &(_, format, w, h, grey, alpha) = FACES
            .iter()
            .find(|f| f.0 == name)
            .unwrap_or_else(|| panic!("new photo {name} in ../shared: add it to FACES"));
        assert_eq!(photo.format, format, "{name}");
        assert_eq!((photo.width(), photo.height()), (w, h), "{name}");
        assert_eq!(photo.is_grey(), grey, "{name}");
        assert_eq!(photo.has_alpha(), alpha, "{name}");
        assert_eq!(photo.bit_depth(), BitDepth::U8, "{name}");
        assert!(photo.warnings.is_empty(), "{name}: {:?}", photo.warnings);
        // The White House JPEGs carry camera EXIF, which must be kept for the outputs.
        if name.starts_with("obama") || name.starts_with("biden") {
            let exif = photo
                .exif
                .as_ref()
                .unwrap_or_else(|| panic!("{name}: EXIF lost"));
            assert!(
                exif.starts_with(b"II*\0") || exif.starts_with(b"MM\0*"),
                "{name}"
            );
        }
        // Decoding from memory gives the same pixels as loading the file.
        let again = decode(&std::fs::read(&path).unwrap(), &Limits::default()).unwrap();
        assert_eq!(again.image, photo.image, "{name}");
        seen += 1;
    }
    assert_eq!(seen, FACES.len(), "photos found in {}", dir.display());
}

#[test]
fn greyscale_stays_greyscale() {
    let Some(path) = relight_testdata::face_photo("einstein.jpg") else {
        return;
    };
    let photo = load(&path, &Limits::default()).unwrap();
    assert!(matches!(photo.image, image::DynamicImage::ImageLuma8(_)));
}

/// A PNG of a 33-byte header declaring `w × h` RGBA pixels, a tiny IDAT and IEND.
fn png_declaring(w: u32, h: u32) -> Vec<u8> {
    fn chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
        out.extend_from_slice(&(data.len() as u32).to_be_bytes());
        out.extend_from_slice(kind);
        out.extend_from_slice(data);
        let mut crc = crc32fast::Hasher::new();
        crc.update(kind);
        crc.update(data);
        out.extend_from_slice(&crc.finalize().to_be_bytes());
    }
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut ihdr = Vec::new();
    ihdr.extend_from_slice(&w.to_be_bytes());
    ihdr.extend_from_slice(&h.to_be_bytes());
    ihdr.extend_from_slice(&[8, 6, 0, 0, 0]); // 8-bit RGBA, deflate, no filter, no interlace
    chunk(&mut png, b"IHDR", &ihdr);
    chunk(
        &mut png,
        b"IDAT",
        &[0x78, 0x9c, 0x03, 0x00, 0x00, 0x00, 0x00, 0x01],
    );
    chunk(&mut png, b"IEND", &[]);
    png
}

#[test]
fn huge_declared_png_is_refused_before_allocation() {
    let png = png_declaring(60_000, 60_000);
    let err = decode(&png, &Limits::default()).unwrap_err();
    assert!(matches!(err, PhotoError::Limits { .. }), "{err:?}");
    let msg = err.to_string();
    assert!(msg.contains("60000×60000"), "{msg}");
    assert!(!msg.contains('\n'), "one line: {msg}");
    // Within width and height limits but over the pixel count.
    let limits = Limits {
        max_pixels: 1_000_000,
        ..Limits::default()
    };
    let err = decode(&png_declaring(2000, 1000), &limits).unwrap_err();
    assert!(err.to_string().contains("2000000 pixels"), "{err}");
    // Within the pixel count but over the allocation limit (4 bytes a pixel).
    let limits = Limits {
        max_alloc_bytes: 7_999_999,
        ..Limits::default()
    };
    let err = decode(&png_declaring(2000, 1000), &limits).unwrap_err();
    assert!(err.to_string().contains("8000000 bytes"), "{err}");
}

#[test]
fn default_limits_accept_large_camera_photos() {
    // 12 MP phone, 61 MP full frame, 150 MP medium format: declared sizes pass the checks (the
    // pixel data is missing, so decoding then fails — but not on the limits).
    for (w, h) in [(4000, 3000), (9504, 6336), (14204, 10652)] {
        match decode(&png_declaring(w, h), &Limits::default()) {
            Err(PhotoError::Limits { message, .. }) => panic!("{w}×{h} refused: {message}"),
            Err(_) => {}
            Ok(_) => panic!("{w}×{h}: decoded from 8 bytes of IDAT"),
        }
    }
}

#[test]
fn file_larger_than_limit_is_refused_without_reading() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("big.png");
    std::fs::write(&p, vec![0u8; 5000]).unwrap();
    let limits = Limits {
        max_alloc_bytes: 4096,
        ..Limits::default()
    };
    let err = load(&p, &limits).unwrap_err();
    assert!(matches!(err, PhotoError::Limits { .. }), "{err:?}");
}

#[test]
fn malformed_files_are_errors_naming_the_file() {
    let dir = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/bad"));
    let mut n = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        match load(&path, &Limits::default()) {
            Ok(p) => panic!(
                "{} decoded as {}×{} {:?}",
                path.display(),
                p.width(),
                p.height(),
                p.format
            ),
            Err(e) => {
                let msg = e.to_string();
                assert!(msg.contains(path.to_str().unwrap()), "{msg}");
                assert!(!msg.contains('\n'), "{msg}");
            }
        }
        n += 1;
    }
    assert!(n >= 10, "only {n} files in {}", dir.display());
}

#[test]
fn missing_file_is_an_io_error() {
    let err = load(Path::new("/nonexistent/photo.jpg"), &Limits::default()).unwrap_err();
    assert!(matches!(err, PhotoError::Io { .. }));
    assert!(
        err.to_string().starts_with("/nonexistent/photo.jpg: "),
        "{err}"
    );
}

fn valid_samples() -> Vec<Vec<u8>> {
    let img = image::DynamicImage::ImageRgb8(common::gradient(23, 17));
    let opts = relight_photo::SaveOptions::default();
    [
        ImageFormat::Png,
        ImageFormat::Jpeg,
        ImageFormat::WebP,
        ImageFormat::Tiff,
        ImageFormat::Pnm,
        ImageFormat::Gif,
    ]
    .iter()
    .map(|&f| relight_photo::encode_to_vec(&img, f, &opts).unwrap())
    .collect()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..2048)) {
        let _ = decode(&bytes, &Limits::default());
    }

    #[test]
    fn mutated_images_never_panic(
        which in 0usize..6,
        edits in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..16),
        cut in any::<prop::sample::Index>(),
    ) {
        let mut bytes = valid_samples().swap_remove(which);
        for (i, v) in edits {
            let i = i.index(bytes.len());
            bytes[i] = v;
        }
        let keep = bytes.len() - cut.index(bytes.len() / 2);
        bytes.truncate(keep);
        let small = Limits { max_width: 4096, max_height: 4096, max_pixels: 1 << 22, max_alloc_bytes: 1 << 26 };
        // The same pipeline as fuzz/fuzz_targets/image_decode.rs.
        if let Ok(p) = decode(&bytes, &small) {
            prop_assert!(p.width() <= 4096 && p.height() <= 4096);
            let t = relight_photo::Transfer::default_for(&p);
            let out = p.image_from_linear(&p.to_linear(t), t).unwrap();
            prop_assert_eq!(relight_photo::Layout::of(&out), p.layout());
            let _ = p.to_rgb8();
            let _ = relight_photo::encode_to_vec(&out, p.format, &relight_photo::SaveOptions::like(&p));
        }
    }
}

/// Small files written by Pillow in every layout a user may bring; see tests/good/.
#[test]
fn every_input_layout_decodes_as_itself() {
    use relight_photo::BitDepth::{U16, U8};
    let dir = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/good"));
    // (file, format, depth, grey, alpha)
    let cases = [
        ("lossy.webp", ImageFormat::WebP, U8, false, false),
        ("rgba.webp", ImageFormat::WebP, U8, false, true),
        ("progressive.jpg", ImageFormat::Jpeg, U8, false, false),
        ("cmyk.jpg", ImageFormat::Jpeg, U8, false, false),
        ("palette.png", ImageFormat::Png, U8, false, false),
        ("bilevel.png", ImageFormat::Png, U8, true, false),
        ("grey16.png", ImageFormat::Png, U16, true, false),
        ("grey16.tif", ImageFormat::Tiff, U16, true, false),
        ("grey16.pgm", ImageFormat::Pnm, U16, true, false),
        ("grey.pgm", ImageFormat::Pnm, U8, true, false),
        ("rgba.tif", ImageFormat::Tiff, U8, false, true),
        ("animated.gif", ImageFormat::Gif, U8, false, true),
    ];
    for (file, format, depth, grey, alpha) in cases {
        let p = load(&dir.join(file), &Limits::default()).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!((p.width(), p.height()), (24, 16), "{file}");
        assert_eq!(p.format, format, "{file}");
        assert_eq!(p.bit_depth(), depth, "{file}");
        assert_eq!(p.is_grey(), grey, "{file}");
        assert_eq!(p.has_alpha(), alpha, "{file}");
        let rgb = p.to_rgb8();
        // Pixel (5, 3) of the source: (50, 45, 48); 16-bit grey: 5·2000 + 3·100.
        let px = rgb.get_pixel(5, 3).0;
        match file {
            "grey16.png" | "grey16.tif" | "grey16.pgm" => {
                let v = p.image.as_luma16().unwrap().get_pixel(5, 3)[0];
                assert_eq!(v, 10_300, "{file}");
            }
            "grey.pgm" => assert_eq!(px, [50; 3], "{file}"),
            "rgba.webp" | "rgba.tif" => {
                assert_eq!(px, [50, 45, 48], "{file}");
                assert_eq!(p.alpha().unwrap()[3 * 24 + 5], 50.0 / 255.0, "{file}");
            }
            // The rest against Pillow 12's decoding of the same file (`.convert("RGB")`):
            // lossless ones exactly, JPEG/lossy WebP within the IDCT/upsampling differences
            // between decoders. The GIF is its first frame (the second is the negative).
            _ => {
                let (want, tol) = match file {
                    "animated.gif" => ([55, 45, 51], 0),
                    "palette.png" => ([50, 15, 36], 0),
                    "bilevel.png" => ([0, 0, 0], 0),
                    "lossy.webp" => ([51, 39, 52], 3),
                    "progressive.jpg" => ([53, 44, 49], 3),
                    "cmyk.jpg" => ([50, 45, 48], 3),
                    _ => unreachable!("{file}"),
                };
                let ok = px.iter().zip(want).all(|(a, b)| a.abs_diff(b) <= tol);
                assert!(ok, "{file}: {px:?}, Pillow {want:?}");
            }
        }
    }
}
