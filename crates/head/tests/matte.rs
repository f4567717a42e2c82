//! Tests of the person matte (`relight_head::matte`): the converted model against MediaPipe's own
//! output, the matte on real photos (face centre in, background out), the guided upsampling on a
//! synthetic edge, and sizes that must be refused or handled.

use std::sync::OnceLock;

use image::RgbImage;
use relight_head::matte::guided::{apply_full, coefficients, resize_bilinear};
use relight_head::matte::{MatteError, MatteModel, Matting};

fn matting() -> &'static Matting {
    static M: OnceLock<Matting> = OnceLock::new();
    M.get_or_init(|| Matting::new().expect("matte models load"))
}

fn open(p: &std::path::Path) -> RgbImage {
    image::open(p).expect("decodes").to_rgb8()
}

/// Largest |tract − MediaPipe| on the reference samples; measured 1.1e-5 (docs/notes/matte.md).
const MODEL_TOLERANCE: f32 = 1e-3;

#[test]
fn model_output_matches_mediapipe() {
    let ast = open(&relight_testdata::repo("data/astronaut.png"));
    assert_eq!(ast.dimensions(), (512, 512));
    // 2×2 box average with integer rounding, as scripts/models/check_selfie.py writes it
    let half = RgbImage::from_fn(256, 256, |x, y| {
        let mut px = [0u8; 3];
        for (c, v) in px.iter_mut().enumerate() {
            let s: u32 = [(0, 0), (1, 0), (0, 1), (1, 1)]
                .iter()
                .map(|&(dx, dy)| ast.get_pixel(2 * x + dx, 2 * y + dy)[c] as u32)
                .sum();
            *v = ((s + 2) / 4) as u8;
        }
        image::Rgb(px)
    });
    let reference: serde_json::Value =
        serde_json::from_str(include_str!("matte_reference.json")).unwrap();
    for model in [MatteModel::General, MatteModel::Landscape] {
        let img = match model {
            MatteModel::General => half.clone(),
            MatteModel::Landscape => image::imageops::crop_imm(&half, 0, 56, 256, 144).to_image(),
        };
        let out = matting().model_mask(&img, model).unwrap();
        let (w, h) = model.size();
        let r = &reference[model.name()];
        let want: Vec<f32> = r["mask"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap() as f32)
            .collect();
        assert_eq!(want.len(), (w / 8) * (h / 8));
        let mut worst = 0.0f32;
        for (i, &v) in want.iter().enumerate() {
            let (x, y) = (4 + 8 * (i % (w / 8)), 4 + 8 * (i / (w / 8)));
            worst = worst.max((out[y * w + x] - v).abs());
        }
        eprintln!("{}: max |tract - MediaPipe| = {worst:.2e}", model.name());
        assert!(worst <= MODEL_TOLERANCE, "{}: {worst}", model.name());
        // the reference is not all one value: it has person and background
        assert!(want.iter().any(|&v| v > 0.9) && want.iter().any(|&v| v < 0.1));
    }
}

/// Matte on a photo: ≥ 0.9 at each face's centre (from `FaceFinder`), ≤ 0.1 on average over a
/// corner patch that is background in that photo.
fn check_photo(img: &RgbImage, corner: (bool, bool), name: &str) {
    let m = matting().matte(img).unwrap();
    assert_eq!(m.alpha.len(), (img.width() * img.height()) as usize);
    assert!(m.alpha.iter().all(|v| (0.0..=1.0).contains(v)));
    let finder = relight_face::FaceFinder::new().unwrap();
    let faces = finder.find_faces(img).unwrap();
    assert!(!faces.is_empty(), "{name}: no face found");
    for f in &faces {
        let [x, y, w, h] = f.bbox;
        let (cx, cy) = ((x + w / 2.0) as u32, (y + h / 2.0) as u32);
        let a = m.at(cx, cy);
        eprintln!("{name}: matte {a:.3} at face centre ({cx}, {cy})");
        assert!(
            a >= 0.9,
            "{name}: matte {a} at the face centre ({cx}, {cy})"
        );
    }
    let (pw, ph) = ((img.width() / 10).max(1), (img.height() / 10).max(1));
    let x0 = if corner.0 { img.width() - pw } else { 0 };
    let y0 = if corner.1 { img.height() - ph } else { 0 };
    let mut s = 0.0;
    for y in y0..y0 + ph {
        for x in x0..x0 + pw {
            s += m.at(x, y) as f64;
        }
    }
    let mean = s / (pw * ph) as f64;
    eprintln!("{name}: mean matte {mean:.3} in the background corner");
    assert!(
        mean <= 0.1,
        "{name}: mean matte {mean} in a background corner"
    );
}

#[test]
fn astronaut_face_in_background_out() {
    // top right: the flag and the dark backdrop are at the top left; the right edge is backdrop
    check_photo(
        &open(&relight_testdata::repo("data/astronaut.png")),
        (true, false),
        "astronaut.png",
    );
}

#[test]
fn shared_photos_face_in_background_out() {
    for (name, corner) in [
        ("obama2.jpg", (false, false)),
        ("biden.jpg", (false, false)),
        ("32bit.png", (false, false)),
        ("obama.jpg", (false, false)),
        ("obama3.jpg", (false, false)),
    ] {
        let Some(p) = relight_testdata::shared(&format!("data/faces/{name}")) else {
            return;
        };
        check_photo(&open(&p), corner, name);
    }
}

#[test]
fn guided_upsampling_follows_a_sharp_edge() {
    // guide: a sharp vertical step at x = 160 in a 320×80 photo; coarse matte: a soft ramp over
    // 20 px around the step (5 coarse pixels, as blurred as the model's output upsampled), at a
    // quarter of the resolution
    let (w, h) = (320u32, 80u32);
    let photo = RgbImage::from_fn(w, h, |x, _| {
        if x < 160 {
            image::Rgb([40, 50, 60])
        } else {
            image::Rgb([210, 200, 190])
        }
    });
    let (cw, ch) = (80usize, 20usize);
    let coarse: Vec<f32> = (0..cw * ch)
        .map(|i| {
            let x = (i % cw) as f32 * 4.0 + 2.0;
            ((x - 150.0) / 20.0).clamp(0.0, 1.0)
        })
        .collect();
    let guide = relight_head::matte::guided::downsample_area(&photo, 4).0;
    let c = coefficients(&guide, &coarse, cw, ch, 4, 1e-3);
    let q = apply_full(&c, &photo);
    let plain = resize_bilinear(&coarse, cw, ch, w as usize, h as usize);
    let row = 40 * w as usize;
    // the bilinear matte is soft across the step; the guided one is a step at the photo's edge
    assert!(
        plain[row + 157] > 0.3 && plain[row + 162] < 0.7,
        "{} {}",
        plain[row + 157],
        plain[row + 162]
    );
    // (measured: guided 0.20 → 0.80 between x = 159 and 160, with tails of 0.1–0.2 within the
    // filter's radius; bilinear 0.475 → 0.525)
    let jump = q[row + 160] - q[row + 159];
    assert!(jump > 0.5, "guided step at the edge only {jump}");
    assert!(plain[row + 160] - plain[row + 159] < 0.06);
    assert!(q[row + 157] < 0.25, "left of the edge: {}", q[row + 157]);
    assert!(q[row + 162] > 0.75, "right of the edge: {}", q[row + 162]);
    // and flat away from the edge
    assert!(q[row + 10] < 0.05 && q[row + 310] > 0.95);
}

#[test]
fn empty_images_are_refused() {
    for (w, h) in [(0, 0), (0, 7), (7, 0)] {
        let err = matting().matte(&RgbImage::new(w, h)).unwrap_err();
        assert!(matches!(err, MatteError::BadImage { .. }), "{w}×{h}: {err}");
        assert!(matches!(
            matting().model_mask(&RgbImage::new(w, h), MatteModel::General),
            Err(MatteError::BadImage { .. })
        ));
    }
    let err = matting()
        .run_model(MatteModel::General, &[0.0; 10])
        .unwrap_err();
    assert!(matches!(err, MatteError::BadInput { .. }), "{err}");
}

#[test]
fn odd_sizes_give_a_matte() {
    for (w, h) in [
        (1, 1),
        (10000, 1),
        (1, 10000),
        (3, 2),
        (513, 257),
        (1025, 3),
    ] {
        let img = RgbImage::from_fn(w, h, |x, y| {
            image::Rgb([(x % 251) as u8, (y % 241) as u8, 90])
        });
        let m = matting().matte(&img).unwrap();
        assert_eq!((m.width, m.height), (w, h));
        assert_eq!(m.alpha.len(), (w * h) as usize);
        assert!(m.alpha.iter().all(|v| (0.0..=1.0).contains(v)), "{w}×{h}");
    }
}

#[test]
fn matting_is_shared_across_threads() {
    fn send_sync<T: Send + Sync>() {}
    send_sync::<Matting>();
    let img = open(&relight_testdata::repo("data/astronaut.png"));
    let one = matting().matte(&img).unwrap();
    let others: Vec<_> = std::thread::scope(|s| {
        let hs: Vec<_> = (0..2)
            .map(|_| s.spawn(|| matting().matte(&img).unwrap()))
            .collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for o in others {
        assert_eq!(o, one);
    }
}

/// Not a check: with `RELIGHT_MATTE_PNG=DIR` set, writes `matte_<photo>.png` there for each shared
/// photo: the photo with the background dimmed and tinted by (1 − matte), beside the matte itself.
#[test]
fn write_overlays_when_asked() {
    let Some(dir) = std::env::var_os("RELIGHT_MATTE_PNG") else {
        return;
    };
    for name in [
        "obama2.jpg",
        "biden.jpg",
        "32bit.png",
        "obama.jpg",
        "obama3.jpg",
        "astronaut.png",
    ] {
        let Some(p) = relight_testdata::shared(&format!("data/faces/{name}")) else {
            return;
        };
        let img = open(&p);
        let m = matting().matte(&img).unwrap();
        let (w, h) = img.dimensions();
        let out = RgbImage::from_fn(2 * w, h, |x, y| {
            let a = m.at(x % w, y);
            if x >= w {
                let v = (a * 255.0).round() as u8;
                return image::Rgb([v, v, v]);
            }
            let px = img.get_pixel(x, y).0;
            let tint = [255.0, 0.0, 200.0];
            image::Rgb(std::array::from_fn(|c| {
                let bg = px[c] as f32 * 0.35 + tint[c] * 0.3;
                (px[c] as f32 * a + bg * (1.0 - a))
                    .round()
                    .clamp(0.0, 255.0) as u8
            }))
        });
        out.save(std::path::Path::new(&dir).join(format!("matte_{name}.png")))
            .unwrap();
    }
}

/// A whole-head relight evaluates the matte at full resolution only where the heads' geometry
/// reads it (`matte_windows`): there it must be the whole matte bit for bit, and the head
/// geometry built from it identical to the one built from the whole matte. A photo with several
/// faces (32bit.png) and one with one (astronaut.png).
#[test]
fn the_matte_within_the_heads_windows_gives_the_same_heads() {
    use relight_face::raster::{rasterize, RasterOptions};
    use relight_head::{head_geometry, matte_windows, GeometryOptions};
    let ast = open(&relight_testdata::repo("data/astronaut.png"));
    // Two heads: the astronaut twice, side by side.
    let mut two = RgbImage::new(2 * ast.width(), ast.height());
    image::imageops::replace(&mut two, &ast, 0, 0);
    image::imageops::replace(&mut two, &ast, i64::from(ast.width()), 0);
    let mut photos = vec![
        ("astronaut.png".to_string(), ast),
        ("two astronauts".into(), two),
    ];
    for name in ["32bit.png", "biden.jpg"] {
        if let Some(p) = relight_testdata::face_photo(name) {
            photos.push((name.to_string(), open(&p)));
        }
    }
    let finder = relight_face::FaceFinder::new().unwrap();
    for (name, img) in photos {
        let (w, h) = img.dimensions();
        let faces = finder.find_faces(&img).unwrap();
        assert!(!faces.is_empty(), "{name}: no face");
        let maps: Vec<_> = faces
            .iter()
            .map(|f| rasterize(f, w, h, &RasterOptions::default()))
            .collect();
        let pairs: Vec<_> = faces.iter().zip(&maps).collect();
        let opts = GeometryOptions::default();
        let wins = matte_windows(w, h, &pairs, &opts).expect("head extent: windows");
        assert_eq!(wins.len(), faces.len());
        let whole = matting().matte(&img).unwrap();
        let within = matting().matte_within(&img, Some(&wins)).unwrap();
        let inside = |x: u32, y: u32| {
            wins.iter()
                .any(|v| x >= v.x0 && x < v.x0 + v.width && y >= v.y0 && y < v.y0 + v.height)
        };
        let mut covered = 0usize;
        for y in 0..h {
            for x in 0..w {
                let (a, b) = (whole.at(x, y), within.at(x, y));
                if inside(x, y) {
                    covered += 1;
                    assert_eq!(a.to_bits(), b.to_bits(), "{name}: ({x}, {y})");
                }
            }
        }
        assert!(covered > 0);
        let a = head_geometry(w, h, &whole.alpha, &pairs, &opts);
        let b = head_geometry(w, h, &within.alpha, &pairs, &opts);
        for (i, (a, b)) in a.iter().zip(&b).enumerate() {
            assert_eq!(a.window, b.window, "{name} head {i}");
            assert!(a.normals == b.normals && a.weight == b.weight && a.depth == b.depth);
            assert!(a.weight.iter().any(|&v| v > 0.5), "head {i} is empty");
        }
        eprintln!(
            "{name}: {} faces, matte evaluated on {:.0} % of the photo",
            faces.len(),
            100.0 * covered as f64 / (w as f64 * h as f64)
        );
    }
}

/// The embedded NNEF archives (`relight_head::matte::decluttered_nnef` of the committed ONNX
/// models) compute what tract's whole optimization of the ONNX files computes: on a photo and
/// on a synthetic ramp, for both models, within 1e-4 (measured: the ramp bit for bit, the photo
/// within 1.7e-5 in 6440 of 65,536 probabilities — the two plans' kernels sum in different
/// orders). Fails when an archive is stale after an ONNX update.
#[test]
fn the_embedded_nnef_models_compute_what_the_onnx_models_do() {
    use relight_head::matte::plan_from_onnx;
    use tract_onnx::prelude::*;
    let ast = open(&relight_testdata::repo("data/astronaut.png"));
    for model in [MatteModel::General, MatteModel::Landscape] {
        let (w, h) = model.size();
        let onnx = std::fs::read(relight_testdata::repo(&format!(
            "models/mediapipe/{}.onnx",
            model.name()
        )))
        .unwrap();
        let plan = plan_from_onnx(model, &onnx).expect("the ONNX model loads");
        let photo = image::imageops::resize(
            &ast,
            w as u32,
            h as u32,
            image::imageops::FilterType::Triangle,
        );
        let inputs: [Vec<f32>; 2] = [
            photo
                .as_raw()
                .iter()
                .map(|&v| f32::from(v) / 255.0)
                .collect(),
            (0..w * h * 3)
                .map(|i| ((i * 7 + i / 3 * 13) % 97) as f32 / 96.0)
                .collect(),
        ];
        for input in inputs {
            let from_nnef = matting().run_model(model, &input).unwrap();
            let t = Tensor::from_shape(&[1, h, w, 3], &input).unwrap();
            let out = plan.run(tvec!(t.into())).unwrap();
            let from_onnx: Vec<f32> = out[0]
                .to_plain_array_view::<f32>()
                .unwrap()
                .iter()
                .copied()
                .collect();
            assert_eq!(from_onnx.len(), from_nnef.len());
            let differ = from_onnx
                .iter()
                .zip(&from_nnef)
                .filter(|(a, b)| a.to_bits() != b.to_bits())
                .count();
            let worst = from_onnx
                .iter()
                .zip(&from_nnef)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0f32, f32::max);
            eprintln!(
                "{}: {differ} of {} differ, max {worst:e}",
                model.name(),
                from_onnx.len()
            );
            assert!(
                worst <= 1e-4,
                "{}: {differ} probabilities differ, by up to {worst:e}",
                model.name()
            );
        }
    }
}

/// Without the feature `ort`, a matte asked to run with ONNX Runtime runs with tract (the face
/// models are the ones that say the build has no ONNX Runtime): the same probabilities.
#[cfg(not(feature = "ort"))]
#[test]
fn a_matte_asked_for_onnx_runtime_in_a_build_without_it_runs_with_tract() {
    use relight_face::Backend;
    use relight_head::matte::MatteParams;
    let asked = Matting::with_backend(MatteParams::default(), Backend::OnnxRuntime).unwrap();
    assert_eq!(asked.backend(), Backend::Tract);
    let tract = Matting::with_backend(MatteParams::default(), Backend::Tract).unwrap();
    let img = RgbImage::from_fn(320, 400, |x, y| {
        let inside = (x as f32 - 160.0).powi(2) / 90.0f32.powi(2)
            + (y as f32 - 180.0).powi(2) / 120.0f32.powi(2)
            < 1.0;
        if inside {
            image::Rgb([190, 140, 120])
        } else {
            image::Rgb([40, 90, 160])
        }
    });
    assert_eq!(
        asked.model_mask(&img, MatteModel::General).unwrap(),
        tract.model_mask(&img, MatteModel::General).unwrap()
    );
}
