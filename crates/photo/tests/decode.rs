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
    let dir = common::shared().join("data/faces");
    let mut seen = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
        if !matches!(ext, "png" | "jpg" | "jpeg" | "ppm" | "pgm" | "webp" | "tif" | "tiff") {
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
            let exif = photo.exif.as_ref().unwrap_or_else(|| panic!("{name}: EXIF lost"));
            assert!(exif.starts_with(b"II*\0") || exif.starts_with(b"MM\0*"), "{name}");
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
    let photo = load(
        &common::shared().join("data/faces/einstein.jpg"),
        &Limits::default(),
    )
    .unwrap();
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
    chunk(&mut png, b"IDAT", &[0x78, 0x9c, 0x03, 0x00, 0x00, 0x00, 0x00, 0x01]);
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
    assert!(err.to_string().starts_with("/nonexistent/photo.jpg: "), "{err}");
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
        if let Ok(p) = decode(&bytes, &small) {
            prop_assert!(p.width() <= 4096 && p.height() <= 4096);
        }
    }
}
