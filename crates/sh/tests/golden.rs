//! Golden images of lit spheres and lat-long views (Wen, Liu & Huang Fig. 5's insets, eq. 16):
//! each rendering is compared per channel with a PNG in `tests/golden/`, allowing
//! [`GOLDEN_TOLERANCE`]. On a mismatch an expected | diff | actual triptych is written to
//! `$CARGO_TARGET_TMPDIR/golden-failures/` and the first bad pixel is reported.
//! `RELIGHT_BLESS=1 cargo test -p relight-sh --test golden` rewrites the references (look at
//! them before committing).

use relight_sh::lights::{sum_lights, Light};
use relight_sh::rotate::{change_frame, rotate, Rotation};
use relight_sh::sphere::{latlong_picture, sphere_picture, Exposure, Picture};
use relight_sh::ShRgb;
use std::path::PathBuf;

/// Largest allowed difference per channel (8-bit sRGB steps): one step absorbs libm rounding
/// differences between platforms; anything a person could see is larger.
const GOLDEN_TOLERANCE: u8 = 1;

fn key_and_fill() -> ShRgb {
    sum_lights(&[
        Light::Disc {
            direction: [-1.0, 1.0, 1.0],
            radius_deg: 20.0,
            color: [1.0, 0.9, 0.8],
            intensity: 0.9,
        },
        Light::Ambient {
            color: [0.8, 0.9, 1.0],
            intensity: 0.15,
        },
    ])
    .unwrap()
}

/// Ramamoorthi & Hanrahan's Grace Cathedral lighting coefficients (their 2001 table), turned from
/// their frame into the camera frame (x_RH = x, y_RH = −y, z_RH = −z; see tests/grace.rs) and
/// made a radiance map (× Â_l).
fn grace() -> ShRgb {
    let rh = ShRgb([
        [0.78908, 0.43710, 0.54161],
        [0.39499, 0.34989, 0.60488],
        [-0.33974, -0.18236, -0.26940],
        [-0.29213, -0.05562, 0.00944],
        [-0.11141, -0.05090, -0.12231],
        [-0.26240, -0.22401, -0.47479],
        [-0.15570, -0.09471, -0.14733],
        [0.56014, 0.21444, 0.13915],
        [0.21205, -0.05432, -0.30374],
    ]);
    let cam = change_frame(&rh, [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]]).unwrap();
    relight_sh::lambert::radiance_from_lighting(&cam, [1.0; 3])
}

fn golden_dir() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/golden"))
}

fn to_rgb(p: &Picture) -> image::RgbImage {
    let raw: Vec<u8> = p.pixels.iter().flatten().copied().collect();
    image::RgbImage::from_raw(p.width, p.height, raw).unwrap()
}

#[track_caller]
fn assert_golden(name: &str, pic: &Picture) {
    let path = golden_dir().join(format!("{name}.png"));
    let actual = to_rgb(pic);
    if std::env::var_os("RELIGHT_BLESS").is_some_and(|v| v == "1") {
        std::fs::create_dir_all(golden_dir()).unwrap();
        actual.save(&path).unwrap();
        return;
    }
    let expected = match image::open(&path) {
        Ok(i) => i.to_rgb8(),
        Err(e) => panic!(
            "golden image {} cannot be read ({e}); run with RELIGHT_BLESS=1 to create it",
            path.display()
        ),
    };
    let mut first_bad = None;
    let mut worst = 0u8;
    if expected.dimensions() == actual.dimensions() {
        for (x, y, e) in expected.enumerate_pixels() {
            let a = actual.get_pixel(x, y);
            for ch in 0..3 {
                let d = e.0[ch].abs_diff(a.0[ch]);
                worst = worst.max(d);
                if d > GOLDEN_TOLERANCE && first_bad.is_none() {
                    first_bad = Some((x, y, e.0, a.0));
                }
            }
        }
    } else {
        first_bad = Some((0, 0, [0; 3], [0; 3]));
    }
    if let Some((x, y, e, a)) = first_bad {
        let (w, h) = actual.dimensions();
        let mut trip = image::RgbImage::new(3 * w, h);
        for (px, py, p) in actual.enumerate_pixels() {
            let ex = if px < expected.width() && py < expected.height() {
                *expected.get_pixel(px, py)
            } else {
                image::Rgb([255, 0, 255])
            };
            let diff = image::Rgb(std::array::from_fn(|c| {
                ex.0[c].abs_diff(p.0[c]).saturating_mul(16)
            }));
            trip.put_pixel(px, py, ex);
            trip.put_pixel(w + px, py, diff);
            trip.put_pixel(2 * w + px, py, *p);
        }
        let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("golden-failures");
        std::fs::create_dir_all(&dir).unwrap();
        let out = dir.join(format!("{name}.png"));
        trip.save(&out).unwrap();
        panic!(
            "{name}: differs from {} beyond {GOLDEN_TOLERANCE}/255 (largest {worst}); first at ({x}, {y}): expected {e:?}, got {a:?}; \
             sizes {:?} vs {:?}; expected | diff×16 | actual written to {}",
            path.display(),
            expected.dimensions(),
            actual.dimensions(),
            out.display()
        );
    }
}

#[test]
fn golden_front_light() {
    let sh = Light::Directional {
        direction: [0.0, 0.0, 1.0],
        color: [1.0; 3],
        intensity: 1.0,
    }
    .to_sh()
    .unwrap();
    assert_golden(
        "front-light",
        &sphere_picture(&sh, 64, Exposure::default(), relight_photo::srgb_encode).unwrap(),
    );
}

#[test]
fn golden_key_and_fill() {
    assert_golden(
        "key-and-fill",
        &sphere_picture(
            &key_and_fill(),
            64,
            Exposure::default(),
            relight_photo::srgb_encode,
        )
        .unwrap(),
    );
}

#[test]
fn golden_key_and_fill_yaw_90() {
    let sh = rotate(&key_and_fill(), &Rotation::yaw(90.0));
    assert_golden(
        "key-and-fill-yaw90",
        &sphere_picture(&sh, 64, Exposure::default(), relight_photo::srgb_encode).unwrap(),
    );
}

#[test]
fn golden_key_and_fill_fixed_exposure() {
    let p = sphere_picture(
        &key_and_fill(),
        64,
        Exposure::Fixed { ev: -0.5 },
        relight_photo::srgb_encode,
    )
    .unwrap();
    assert_golden("key-and-fill-ev-0.5", &p);
}

#[test]
fn golden_key_and_fill_latlong() {
    assert_golden(
        "key-and-fill-latlong",
        &latlong_picture(
            &key_and_fill(),
            32,
            Exposure::default(),
            relight_photo::srgb_encode,
        )
        .unwrap(),
    );
}

#[test]
fn golden_grace_from_published_coefficients() {
    assert_golden(
        "grace-rh2001",
        &sphere_picture(
            &grace(),
            64,
            Exposure::default(),
            relight_photo::srgb_encode,
        )
        .unwrap(),
    );
}

#[test]
fn golden_non_physical_lobe() {
    // Pure l = 1 lobe toward the right: its left half is negative, drawn black.
    let mut sh = ShRgb::ZERO;
    sh.0[3] = [1.0, 0.6, 0.3];
    assert_golden(
        "negative-lobe",
        &sphere_picture(&sh, 64, Exposure::default(), relight_photo::srgb_encode).unwrap(),
    );
}
