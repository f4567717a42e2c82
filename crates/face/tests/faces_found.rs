//! Which faces the face stage finds, photo by photo: every face found before issue 14 made the
//! stage run only the passes a photo needs is still found, with no extra one, on the shared
//! photos and on all 640 + 10 photos of the 10 Extended Yale B subjects; a cat gets no face; and
//! in a group photo a small face beside the large ones is found too. No paper equation: these
//! are the faces whose normals n(v) enter eq. 16.
//!
//! How the recorded faces were measured (session 10, 18 Dec 2026): `FaceFinder::find_faces` of
//! the code before issue 14 (commit 34b6706: both detectors on every photo, the refinement pass
//! on every face, tiles only when nothing was found), dev profile, on each photo decoded by
//! `relight_photo::load`; the boxes are its `Face::bbox` (box of the 468 landmarks), rounded to
//! pixels. Reference data from ../shared (or $RELIGHT_SHARED); skipped without it.

use relight_face::{Face, FaceFinder};
use relight_photo::Limits;

/// Today's faces of the shared portraits: file under data/faces, and each face's landmark box
/// [x, y, w, h] in pixels. einstein.jpg: the seated man (the speaker is a known miss).
const PORTRAITS: &[(&str, &[[f32; 4]])] = &[
    ("astronaut.png", &[[179.0, 69.0, 94.0, 107.0]]),
    ("obama.jpg", &[[373.0, 127.0, 240.0, 294.0]]),
    ("obama2.jpg", &[[190.0, 274.0, 288.0, 358.0]]),
    ("obama3.jpg", &[[640.0, 290.0, 272.0, 322.0]]),
    ("biden.jpg", &[[424.0, 227.0, 291.0, 339.0]]),
    ("32bit.png", &[[191.0, 274.0, 287.0, 357.0]]),
    ("kodim04.png", &[[113.0, 232.0, 320.0, 333.0]]),
    ("kodim15.png", &[[372.0, 22.0, 348.0, 406.0]]),
    ("kodim18.png", &[[263.0, 182.0, 48.0, 57.0]]),
    ("einstein.jpg", &[[133.0, 627.0, 45.0, 53.0]]),
    ("takeo.ppm", &[[32.0, 64.0, 93.0, 107.0]]),
];

/// Today's faces of the frontal photo `yaleBnn_P00A+000E+00.pgm` of each subject (the mesh
/// spills out of these tight 168×192 crops, so the boxes do too).
const YALE_FRONTAL: [[f32; 4]; 10] = [
    [-17.0, -22.0, 201.0, 226.0],
    [-23.0, -35.0, 217.0, 256.0],
    [-19.0, -32.0, 207.0, 235.0],
    [-17.0, -12.0, 201.0, 216.0],
    [-23.0, -24.0, 208.0, 221.0],
    [-15.0, -23.0, 197.0, 233.0],
    [-19.0, -15.0, 203.0, 219.0],
    [-31.0, -31.0, 213.0, 242.0],
    [-28.0, -20.0, 210.0, 228.0],
    [-20.0, -26.0, 200.0, 230.0],
];

/// A found face is a recorded one when their boxes overlap by at least this IoU (the same
/// detection meshed with or without the refinement pass overlaps by more than 0.85 here).
const SAME_FACE: f32 = 0.7;

fn iou(a: &[f32; 4], b: &[f32; 4]) -> f32 {
    relight_face::detect::iou(a, b)
}

fn load(path: &std::path::Path) -> image::RgbImage {
    relight_photo::load(path, &Limits::default())
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .to_rgb8()
}

/// Compares found faces with recorded boxes: each recorded face found, nothing else.
fn check(name: &str, faces: &[Face], recorded: &[[f32; 4]], problems: &mut Vec<String>) {
    let boxes: Vec<[f32; 4]> = faces.iter().map(|f| f.bbox.map(f32::round)).collect();
    for r in recorded {
        if !faces.iter().any(|f| iou(&f.bbox, r) >= SAME_FACE) {
            problems.push(format!("{name}: face {r:?} lost; found {boxes:?}"));
        }
    }
    if faces.len() != recorded.len() {
        problems.push(format!(
            "{name}: {} faces, {} recorded: {boxes:?}",
            faces.len(),
            recorded.len()
        ));
    }
}

#[test]
fn every_face_found_before_is_found_on_the_portraits_and_yale_frontal_crops() {
    let finder = FaceFinder::new().unwrap();
    let mut problems = Vec::new();
    for &(name, recorded) in PORTRAITS {
        let Some(path) = relight_testdata::face_photo(name) else {
            return;
        };
        let faces = finder.find_faces(&load(&path)).unwrap();
        check(name, &faces, recorded, &mut problems);
    }
    let Some(yale) = relight_testdata::shared("data/yale-b") else {
        return;
    };
    for (s, recorded) in YALE_FRONTAL.iter().enumerate() {
        let name = format!("yaleB{:02}", s + 1);
        let path = yale.join(format!("{name}/{name}_P00A+000E+00.pgm"));
        let faces = finder.find_faces(&load(&path)).unwrap();
        check(&name, &faces, std::slice::from_ref(recorded), &mut problems);
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

/// Today's Yale B photos (all 64 lights and the ambient one of each subject) on which no face
/// is found: the light name of `yaleBnn_P00<light>.pgm` (the `.pgm.bad` files are not read).
/// Every other photo has exactly one face today. Measured as the module says, over every
/// `.pgm` of each subject's folder.
const YALE_WITHOUT_FACE: [&[&str]; 10] = include!("data/yale_without_face.in");

#[test]
fn every_yale_b_photo_with_a_face_before_has_one_now() {
    let Some(yale) = relight_testdata::shared("data/yale-b") else {
        return;
    };
    let finder = FaceFinder::new().unwrap();
    let mut problems = Vec::new();
    let (mut with, mut photos) = (0, 0);
    for (s, without) in YALE_WITHOUT_FACE.iter().enumerate() {
        let name = format!("yaleB{:02}", s + 1);
        let dir = yale.join(&name);
        let mut files: Vec<_> = std::fs::read_dir(&dir)
            .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "pgm"))
            .collect();
        files.sort();
        assert!(files.len() >= 60, "{name}: only {} photos", files.len());
        for path in files {
            let stem = path.file_stem().unwrap().to_string_lossy().into_owned();
            let light = stem.trim_start_matches(&format!("{name}_P00"));
            let faces = finder.find_faces(&load(&path)).unwrap();
            photos += 1;
            with += usize::from(!faces.is_empty());
            if faces.is_empty() && !without.contains(&light) {
                problems.push(format!("{stem}: face lost"));
            }
            if faces.len() > 1 {
                problems.push(format!("{stem}: {} faces", faces.len()));
            }
        }
    }
    eprintln!("Yale B: a face on {with} of {photos} photos");
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

/// A cat (chelsea.png, CC0, from the scikit-image 0.26.0 wheel, committed as data/chelsea.png):
/// the short-range detector sees a face in its head (score 0.52), the mesh says it is none
/// (presence 0.005). No face.
#[test]
fn a_cat_gets_no_face() {
    let img = load(&relight_testdata::repo("data/chelsea.png"));
    let faces = FaceFinder::new().unwrap().find_faces(&img).unwrap();
    assert!(
        faces.is_empty(),
        "faces on a cat: {:?}",
        faces.iter().map(|f| (f.bbox, f.score)).collect::<Vec<_>>()
    );
}

/// A group photo: obama.jpg twice (scaled 0.8, one mirrored) side by side, and beside them the
/// astronaut scaled 0.7, her face 64×73 pixels in a 2000×1100 photo (3 % of its side: 6 pixels
/// in the whole-photo 192² input). Before issue 14 the tiles ran only when the whole photo
/// found nothing, and this found the two large faces only; the small one must be found too.
#[test]
fn a_small_face_beside_large_ones_in_a_group_photo_is_found() {
    let Some(obama) = relight_testdata::face_photo("obama.jpg") else {
        return;
    };
    let obama = load(&obama);
    let astronaut = load(&relight_testdata::repo("data/astronaut.png"));
    let (w, h) = (2000u32, 1100u32);
    let mut group = image::RgbImage::from_pixel(w, h, image::Rgb([110, 110, 110]));
    let resize = |img: &image::RgbImage, s: f32| {
        let (iw, ih) = (img.width() as f32 * s, img.height() as f32 * s);
        image::imageops::resize(
            img,
            iw as u32,
            ih as u32,
            image::imageops::FilterType::Triangle,
        )
    };
    let left = resize(&obama, 0.8);
    let right = image::imageops::flip_horizontal(&left);
    let y = i64::from(h) - i64::from(left.height());
    image::imageops::overlay(&mut group, &left, 0, y);
    image::imageops::overlay(&mut group, &right, i64::from(left.width()) + 10, y);
    let small = resize(&astronaut, 0.7);
    let x = i64::from(w - small.width() - 20);
    image::imageops::overlay(&mut group, &small, x, i64::from(h / 3));
    let faces = FaceFinder::new().unwrap().find_faces(&group).unwrap();
    let boxes: Vec<[f32; 4]> = faces.iter().map(|f| f.bbox.map(f32::round)).collect();
    // The astronaut's face sits at (179, 69, 94, 107) in her 512² photo.
    let expect = [
        x as f32 + 179.0 * 0.7,
        (h / 3) as f32 + 69.0 * 0.7,
        94.0 * 0.7,
        107.0 * 0.7,
    ];
    assert!(
        faces.iter().any(|f| iou(&f.bbox, &expect) >= 0.5),
        "the small face {expect:?} not found: {boxes:?}"
    );
    assert_eq!(faces.len(), 3, "faces {boxes:?}");
}
