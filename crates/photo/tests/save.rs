//! Saving: never over an input, over an existing file only with force, atomic, metadata kept.

mod common;

use image::DynamicImage;
use relight_photo::{
    encode_to_vec, exif_with_upright_orientation, load, save, ImageFormat, Limits, OutputFormat,
    PhotoError, SaveOptions,
};
use std::path::Path;

fn img() -> DynamicImage {
    DynamicImage::ImageRgb8(common::gradient(40, 30))
}

/// Files in `dir` whose name starts with ".relight-" (our temporary files).
fn temp_files(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(".relight-"))
        .collect()
}

#[test]
fn refuses_existing_file_without_force() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.png");
    std::fs::write(&out, b"precious").unwrap();
    let err = save(&img(), &out, &SaveOptions::default()).unwrap_err();
    assert!(matches!(err, PhotoError::Exists { .. }), "{err:?}");
    assert!(err.to_string().contains("--force"), "{err}");
    assert_eq!(std::fs::read(&out).unwrap(), b"precious");
    let force = SaveOptions {
        force: true,
        ..SaveOptions::default()
    };
    save(&img(), &out, &force).unwrap();
    assert_eq!(load(&out, &Limits::default()).unwrap().image, img());
    assert!(temp_files(dir.path()).is_empty());
}

#[test]
fn never_overwrites_an_input_even_with_force() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("in.png");
    save(&img(), &input, &SaveOptions::default()).unwrap();
    let before = std::fs::read(&input).unwrap();
    let photo = load(&input, &Limits::default()).unwrap();
    let opts = SaveOptions {
        force: true,
        ..SaveOptions::like(&photo)
    };
    // The same file spelled three ways, and a symbolic link to it.
    let sub = dir.path().join("sub");
    std::fs::create_dir(&sub).unwrap();
    let link = dir.path().join("link.png");
    std::os::unix::fs::symlink(&input, &link).unwrap();
    for spelling in [
        input.clone(),
        sub.join("../in.png"),
        dir.path().join("./in.png"),
        link,
    ] {
        let err = save(&photo.image, &spelling, &opts).unwrap_err();
        assert!(
            matches!(err, PhotoError::WouldOverwriteInput { .. }),
            "{spelling:?}: {err:?}"
        );
    }
    // A hard link is the same file under another name.
    let hard = dir.path().join("hard.png");
    std::fs::hard_link(&input, &hard).unwrap();
    let err = save(&photo.image, &hard, &opts).unwrap_err();
    assert!(
        matches!(err, PhotoError::WouldOverwriteInput { .. }),
        "{err:?}"
    );
    assert_eq!(std::fs::read(&input).unwrap(), before);
}

/// Outputs get the permissions of any file the user creates (0666 less the umask), not the
/// owner-only 0600 of a temporary file: a relit photo must be readable where the user's other
/// files are (a web server, a shared folder).
#[cfg(unix)]
#[test]
fn outputs_get_the_permissions_of_an_ordinary_new_file() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let plain = dir.path().join("plain.txt");
    std::fs::write(&plain, b"x").unwrap();
    let want = std::fs::metadata(&plain).unwrap().permissions().mode() & 0o777;
    let out = dir.path().join("out.png");
    save(&img(), &out, &SaveOptions::default()).unwrap();
    let got = std::fs::metadata(&out).unwrap().permissions().mode() & 0o777;
    assert_eq!(got, want, "saved {got:o}, a plain new file {want:o}");
    let text = dir.path().join("out.json");
    relight_photo::write_atomic(&text, b"{}", false).unwrap();
    let got = std::fs::metadata(&text).unwrap().permissions().mode() & 0o777;
    assert_eq!(got, want, "written {got:o}, a plain new file {want:o}");
}

#[test]
fn failed_write_leaves_no_file() {
    let dir = tempfile::tempdir().unwrap();
    // The rename onto a non-empty directory fails after the temporary file was written.
    let target = dir.path().join("taken.png");
    std::fs::create_dir(&target).unwrap();
    std::fs::write(target.join("x"), b"x").unwrap();
    let force = SaveOptions {
        force: true,
        ..SaveOptions::default()
    };
    let err = save(&img(), &target, &force).unwrap_err();
    assert!(matches!(err, PhotoError::Io { .. }), "{err:?}");
    assert!(
        temp_files(dir.path()).is_empty(),
        "{:?}",
        temp_files(dir.path())
    );
    // Encoding errors happen before any file exists.
    let out = dir.path().join("bad.jpg");
    let bad = SaveOptions {
        jpeg_quality: 0,
        ..SaveOptions::default()
    };
    assert!(save(&img(), &out, &bad).is_err());
    assert!(!out.exists());
    assert!(temp_files(dir.path()).is_empty());
    // An unknown extension is refused, nothing written.
    let out = dir.path().join("out.xyz");
    let err = save(&img(), &out, &SaveOptions::default()).unwrap_err();
    assert!(matches!(err, PhotoError::Unsupported { .. }), "{err:?}");
    assert!(!out.exists());
    // A directory that does not exist.
    let err = save(
        &img(),
        &dir.path().join("no/such/dir.png"),
        &SaveOptions::default(),
    );
    assert!(matches!(err, Err(PhotoError::Io { .. })), "{err:?}");
}

#[test]
fn icc_profile_survives_png_jpeg_and_webp() {
    // The encoders embed the bytes as given; a recognisable fake profile proves they come back.
    let icc: Vec<u8> = (0..3000u32).map(|i| (i * 31 % 251) as u8).collect();
    let opts = SaveOptions {
        icc_profile: Some(icc.clone()),
        ..SaveOptions::default()
    };
    let dir = tempfile::tempdir().unwrap();
    // TIFF is left out: `image` 0.25.10 writes the tag but reads no profile back (see encode.rs).
    for ext in ["png", "jpg", "webp"] {
        let out = dir.path().join(format!("icc.{ext}"));
        save(&img(), &out, &opts).unwrap();
        let p = load(&out, &Limits::default()).unwrap();
        assert_eq!(p.icc_profile.as_deref(), Some(&icc[..]), "{ext}");
    }
}

#[test]
fn camera_exif_survives_a_jpeg_save() {
    let Some(input) = relight_testdata::face_photo("obama.jpg") else {
        return;
    };
    let photo = load(&input, &Limits::default()).unwrap();
    let exif = photo.exif.clone().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.jpg");
    save(&photo.image, &out, &SaveOptions::like(&photo)).unwrap();
    let again = load(&out, &Limits::default()).unwrap();
    assert_eq!(
        again.exif.as_deref(),
        Some(&exif_with_upright_orientation(&exif)[..])
    );
    assert_eq!(
        (again.width(), again.height()),
        (photo.width(), photo.height())
    );
}

#[test]
fn format_choice() {
    let dir = tempfile::tempdir().unwrap();
    let like_jpeg = SaveOptions {
        input_format: Some(ImageFormat::Jpeg),
        ..SaveOptions::default()
    };
    assert_eq!(
        like_jpeg.resolve_format(Path::new("-")).unwrap(),
        ImageFormat::Jpeg
    );
    assert_eq!(
        like_jpeg.resolve_format(Path::new("a.png")).unwrap(),
        ImageFormat::Png
    );
    assert_eq!(
        like_jpeg.resolve_format(Path::new("noext")).unwrap(),
        ImageFormat::Jpeg
    );
    let keep = SaveOptions {
        format: OutputFormat::KeepInput,
        ..like_jpeg.clone()
    };
    assert_eq!(
        keep.resolve_format(Path::new("a.png")).unwrap(),
        ImageFormat::Jpeg
    );
    assert!(SaveOptions::default()
        .resolve_format(Path::new("-"))
        .is_err());
    // KeepInput writes JPEG bytes into a .png-named file: the content says what it is.
    let out = dir.path().join("a.png");
    save(&img(), &out, &keep).unwrap();
    assert_eq!(
        load(&out, &Limits::default()).unwrap().format,
        ImageFormat::Jpeg
    );
}

#[test]
fn every_writable_format_round_trips_its_layout() {
    use relight_photo::decode;
    let rgb16 = DynamicImage::ImageRgb16(image::ImageBuffer::from_fn(9, 7, |x, y| {
        image::Rgb([x as u16 * 7000, y as u16 * 9000, 12345])
    }));
    let grey = DynamicImage::ImageLuma8(image::GrayImage::from_fn(9, 7, |x, y| {
        image::Luma([(x * 20 + y) as u8])
    }));
    let rgba = DynamicImage::ImageRgba8(image::RgbaImage::from_fn(9, 7, |x, y| {
        image::Rgba([x as u8 * 20, y as u8 * 30, 5, (x * y) as u8 * 4])
    }));
    let opts = SaveOptions::default();
    // Lossless formats give the image back exactly in its own layout.
    for (f, im) in [
        (ImageFormat::Png, &rgb16),
        (ImageFormat::Png, &grey),
        (ImageFormat::Png, &rgba),
        (ImageFormat::Tiff, &rgb16),
        (ImageFormat::Tiff, &grey),
        (ImageFormat::Pnm, &rgb16),
        (ImageFormat::Pnm, &grey),
        (ImageFormat::WebP, &rgba),
    ] {
        let bytes = encode_to_vec(im, f, &opts).unwrap();
        let back = decode(&bytes, &Limits::default()).unwrap();
        assert_eq!(back.format, f);
        assert_eq!(&back.image, im, "{f:?} {:?}", im.color());
    }
    // JPEG keeps greyscale as greyscale.
    let bytes = encode_to_vec(&grey, ImageFormat::Jpeg, &opts).unwrap();
    assert!(decode(&bytes, &Limits::default()).unwrap().is_grey());
}

/// 8-bit PNM outputs are the binary PGM (P5) and PPM (P6) every reader takes, not PAM (P7).
#[test]
fn eight_bit_pnm_is_written_as_p5_or_p6() {
    let dir = tempfile::tempdir().unwrap();
    let rgb = dir.path().join("out.ppm");
    save(&img(), &rgb, &SaveOptions::default()).unwrap();
    let bytes = std::fs::read(&rgb).unwrap();
    assert_eq!(
        &bytes[..2],
        b"P6",
        "{:?}",
        String::from_utf8_lossy(&bytes[..8])
    );
    assert_eq!(load(&rgb, &Limits::default()).unwrap().image, img());
    let grey = DynamicImage::ImageLuma8(img().to_luma8());
    let pgm = dir.path().join("out.pgm");
    save(&grey, &pgm, &SaveOptions::default()).unwrap();
    let bytes = std::fs::read(&pgm).unwrap();
    assert_eq!(
        &bytes[..2],
        b"P5",
        "{:?}",
        String::from_utf8_lossy(&bytes[..8])
    );
    assert_eq!(load(&pgm, &Limits::default()).unwrap().image, grey);
}
