//! The geometry's share of the error (issue 7, item 6). The Lee Perry-Smith head scan is
//! rendered with its real albedo under known maps (eq. 16 per pixel), saved as an 8-bit sRGB
//! PNG and run through the whole pipeline a user gets: decoding to linear light, the detector and
//! the 468-point face mesh, the rasterized normals, mask and skin regions
//! ([`Relighter::analyze`]). Transfer (eq. 13) and rotation (eq. 8) are then compared with the
//! directly rendered target twice on the same pixels (skin inside the mesh's mask and on the
//! scan): once with the face mesh's normals, once with the scan's true normals put in their
//! place. Everything else (photo, pixels, estimation, ratio, blending) is the same, so the
//! difference between the two is the share of the error that is the geometry's.
//!
//! Needs the reference data (../shared or $RELIGHT_SHARED): skipped without it, an error under
//! RELIGHT_REQUIRE_SHARED.

#[path = "../../envmap/tests/common/mod.rs"]
mod common;

use common::{ambient, directional, unit};
use relight::{
    estimate_face, relight_faces, target, AnalyzeOptions, BackMode, EstimateOptions, FaceAnalysis,
    Geometry, Limits, LinearImage, LoadedPhoto, Region, RelightJob, RelightOptions, RepairMode,
    Rotation, ShRgb, Transfer,
};
use relight_testdata::headscan;

/// Side of the rendered photo.
const SIZE: usize = 640;
/// Linear grey of the background.
const BACKGROUND: f32 = 0.18;

fn light_a() -> ShRgb {
    ambient([0.2, 0.2, 0.21]).add(&directional(unit([0.45, 0.4, 0.8]), [0.75, 0.72, 0.68]))
}

fn light_b() -> ShRgb {
    ambient([0.16, 0.15, 0.14]).add(&directional(unit([-0.6, 0.1, 0.75]), [0.9, 0.7, 0.5]))
}

/// The head under `sh` on a grey background, linear.
fn render(head: &headscan::Head, sh: &ShRgb) -> Vec<[f32; 3]> {
    head.render(|n| sh.eval(n))
        .into_iter()
        .zip(&head.covered)
        .map(|(v, &c)| if c { v } else { [BACKGROUND; 3] })
        .collect()
}

/// Encodes a linear render as the 8-bit sRGB PNG a camera would give and decodes it like any
/// photo (default transfer: sRGB).
fn photo(lin: &[[f32; 3]]) -> LoadedPhoto {
    let t = Transfer::Srgb;
    let img = image::RgbImage::from_fn(SIZE as u32, SIZE as u32, |x, y| {
        let v = lin[y as usize * SIZE + x as usize];
        image::Rgb(v.map(|c| (t.from_linear(c.clamp(0.0, 1.0)) * 255.0).round() as u8))
    });
    let mut png = Vec::new();
    image::DynamicImage::ImageRgb8(img)
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .expect("encode PNG");
    LoadedPhoto::decode(&png, &Limits::default(), None).expect("decode PNG")
}

/// The same image quantized like the photo (what the target photo would hold), linear.
fn quantized(lin: &[[f32; 3]]) -> LinearImage {
    photo(lin).linear
}

/// Window pixel `i` of `a` in photo coordinates.
fn photo_index(a: &FaceAnalysis, i: usize) -> usize {
    let w = a.maps.window;
    let (x, y) = (i % w.width as usize, i / w.width as usize);
    (w.y0 as usize + y) * SIZE + w.x0 as usize + x
}

/// PSNR of `a` against `b` over the photo pixels `sel`.
fn psnr(a: &LinearImage, b: &LinearImage, sel: &[usize]) -> f64 {
    let mut se = 0.0f64;
    for &p in sel {
        for ch in 0..3 {
            let d = f64::from(a.data[p][ch] - b.data[p][ch]);
            se += d * d;
        }
    }
    let mse = se / (3 * sel.len()).max(1) as f64;
    10.0 * (1.0 / mse.max(1e-30)).log10()
}

/// The analysis with the scan's true normals in place of the mesh's (same window, mask and
/// regions), re-estimated from the same photo.
fn with_true_normals(
    photo: &LoadedPhoto,
    a: &FaceAnalysis,
    head: &headscan::Head,
    back: BackMode,
) -> FaceAnalysis {
    let mut maps = a.maps.clone();
    for (i, n) in maps.normals.iter_mut().enumerate() {
        if *n != [0.0; 3] {
            *n = head.normals[photo_index(a, i)];
        }
    }
    let g = Geometry {
        face: a.face.clone(),
        maps,
    };
    let opts = EstimateOptions {
        back,
        ..EstimateOptions::default()
    };
    estimate_face(photo, &g, &opts).expect("estimate with true normals")
}

fn relit(photo: &LoadedPhoto, a: &FaceAnalysis, target: ShRgb) -> LinearImage {
    let jobs = [RelightJob {
        analysis: a,
        target,
    }];
    let opts = RelightOptions {
        repair: RepairMode::Off,
        ..RelightOptions::default()
    };
    relight_faces(photo, &jobs, &opts).expect("relight").image
}

fn analyze(photo: &LoadedPhoto, back: BackMode) -> FaceAnalysis {
    let faces = relight::Relighter::new()
        .analyze(
            photo,
            &AnalyzeOptions {
                back,
                ..AnalyzeOptions::default()
            },
        )
        .expect("the pipeline finds the rendered face");
    assert_eq!(faces.len(), 1, "one face in the render");
    faces.into_iter().next().expect("one face")
}

#[test]
fn face_mesh_geometry_share_of_the_error_on_a_rendered_head() {
    let Some(head) = headscan::rasterize(SIZE) else {
        return;
    };
    let (lin_a, lin_b) = (render(&head, &light_a()), render(&head, &light_b()));
    let (pa, pb) = (photo(&lin_a), photo(&lin_b));

    // Back none for both tasks: the maps here are band-limited (order ≤ 2), so the plain fit's
    // extrapolation behind the face is exact with exact normals (a dark back would be wrong
    // for them; the Yale B bench measures the back assumptions on real light).
    let mesh_none = analyze(&pa, BackMode::None);

    // The compared pixels: skin where the mesh's soft mask is full (the relit face, not its
    // feathered blend with the photo) that the scan covers facing the camera.
    let sel: Vec<(usize, usize)> = (0..mesh_none.maps.normals.len())
        .filter(|&i| {
            let p = photo_index(&mesh_none, i);
            mesh_none.maps.mask[i] >= 0.999
                && mesh_none.maps.region[i] == Region::Skin as u8
                && head.covered[p]
                && head.normals[p][2] > 0.25
        })
        .map(|i| (i, photo_index(&mesh_none, i)))
        .collect();
    let px: Vec<usize> = sel.iter().map(|&(_, p)| p).collect();
    // How much of the mesh's mask lies on the scan (a mesh fitted off the face would not).
    let inside: Vec<usize> = (0..mesh_none.maps.mask.len())
        .filter(|&i| mesh_none.maps.mask[i] > 0.5)
        .collect();
    let on_scan = inside
        .iter()
        .filter(|&&i| head.covered[photo_index(&mesh_none, i)])
        .count() as f64
        / inside.len().max(1) as f64;
    // The mesh's normals against the scan's.
    let mut angles: Vec<f64> = sel
        .iter()
        .map(|&(i, p)| {
            let (m, t) = (mesh_none.maps.normals[i], head.normals[p]);
            let d = (m[0] * t[0] + m[1] * t[1] + m[2] * t[2]).clamp(-1.0, 1.0);
            f64::from(d).acos().to_degrees()
        })
        .collect();
    angles.sort_by(f64::total_cmp);
    let median_angle = angles[angles.len() / 2];
    let p90_angle = angles[angles.len() * 9 / 10];
    eprintln!(
        "rendered head {SIZE}²: mesh mask {} pixels, {:.1}% of them on the scan; {} compared skin \
         pixels; mesh vs true normals: median {median_angle:.1}°, 90th percentile {p90_angle:.1}°",
        inside.len(),
        100.0 * on_scan,
        px.len()
    );
    assert!(
        on_scan > 0.97 && px.len() > 15_000,
        "the mesh is not on the rendered face: {:.1}% of its mask on the scan, {} skin pixels",
        100.0 * on_scan,
        px.len()
    );
    if let Some(dir) = std::env::var_os("RELIGHT_TEST_OUT") {
        // For a look: the render with the mesh's mask darkened.
        let mut img = pa.photo.to_rgb8();
        for &i in &inside {
            let p = photo_index(&mesh_none, i);
            let px = img.get_pixel_mut((p % SIZE) as u32, (p / SIZE) as u32);
            px.0 = px.0.map(|v| v / 2);
        }
        img.save(std::path::Path::new(&dir).join("head_geometry.png"))
            .expect("write the look");
    }

    let true_none = with_true_normals(&pa, &mesh_none, &head, BackMode::None);

    // Transfer A → B (eq. 13): the target map is B's own estimate, with the same geometry.
    let qb = quantized(&lin_b);
    let transfer = |a: &FaceAnalysis, truth: bool| {
        let b = if truth {
            with_true_normals(&pb, a, &head, BackMode::None)
        } else {
            // B's geometry is A's (same pose), as the Yale B bench reuses it.
            estimate_face(
                &pb,
                &Geometry {
                    face: a.face.clone(),
                    maps: a.maps.clone(),
                },
                &EstimateOptions {
                    back: BackMode::None,
                    ..EstimateOptions::default()
                },
            )
            .expect("estimate B")
        };
        let t = target::transferred(a, &b.estimate.sh, target::Keep::default());
        psnr(&relit(&pa, a, t), &qb, &px)
    };
    let identity = psnr(&pa.linear, &qb, &px);
    let (t_mesh, t_true) = (transfer(&mesh_none, false), transfer(&true_none, true));

    // Rotation (eq. 8): the estimated map turned by `yaw`, against the render under the true
    // map turned by the same rotation.
    let mut rows = Vec::new();
    for yaw in [-35.0f32, -20.0, 20.0, 35.0] {
        let rot = Rotation::new(yaw, 0.0, 0.0).expect("finite");
        let truth_sh = relight_sh::rotate::rotate(
            &light_a(),
            &relight_sh::rotate::Rotation::from_yaw_pitch_roll(f64::from(yaw), 0.0, 0.0)
                .expect("finite"),
        );
        let q = quantized(&render(&head, &truth_sh));
        let r_mesh = psnr(
            &relit(&pa, &mesh_none, target::rotated(&mesh_none.estimate, rot)),
            &q,
            &px,
        );
        let r_true = psnr(
            &relit(&pa, &true_none, target::rotated(&true_none.estimate, rot)),
            &q,
            &px,
        );
        rows.push((yaw, psnr(&pa.linear, &q, &px), r_mesh, r_true));
    }

    // The geometry's share: of the mesh pipeline's squared error, the part that goes away with
    // true normals.
    // MSE = 10^(−PSNR/10), so 1 − MSE_true / MSE_mesh = 1 − 10^((mesh − true)/10).
    let share = |mesh: f64, truth: f64| (1.0 - 10f64.powf((mesh - truth) / 10.0)).max(0.0);
    eprintln!(
        "transfer A→B: mesh normals {t_mesh:.2} dB, true normals {t_true:.2} dB (identity \
         {identity:.2} dB); geometry's share of the squared error {:.0}%",
        100.0 * share(t_mesh, t_true)
    );
    for &(yaw, id, m, t) in &rows {
        eprintln!(
            "rotation yaw {yaw:+}°: mesh normals {m:.2} dB, true normals {t:.2} dB \
             (identity {id:.2} dB); geometry's share {:.0}%",
            100.0 * share(m, t)
        );
    }

    // Floors just under what was measured (docs/notes/relight.md, session 5: transfer 24.56 dB
    // with the mesh, 35.76 dB with true normals; median normal error 10.0°), so a regression of
    // the mesh, the rasterization or the pipeline around them fails; and the comparison must
    // mean something: true normals beat the mesh, the mesh beats doing nothing.
    assert!(
        median_angle < 13.0,
        "mesh normals off by {median_angle:.1}° (median)"
    );
    assert!(t_true > 33.0, "transfer with true normals {t_true:.2} dB");
    assert!(t_mesh > 23.0, "transfer with mesh normals {t_mesh:.2} dB");
    assert!(
        t_true > t_mesh + 3.0,
        "true normals {t_true:.2} vs mesh {t_mesh:.2}"
    );
    assert!(
        t_mesh > identity + 6.0,
        "transfer {t_mesh:.2} vs identity {identity:.2}"
    );
    for &(yaw, id, m, t) in &rows {
        assert!(m > id, "rotation {yaw}: mesh {m:.2} vs identity {id:.2}");
        assert!(t > m, "rotation {yaw}: true normals {t:.2} vs mesh {m:.2}");
    }
}
