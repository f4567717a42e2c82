//! The whole detection + mesh pipeline on real photos: greyscale, a 12-megapixel enlargement
//! (detected on a reduced copy, meshed at full resolution), and a photo without a face. The
//! committed astronaut.png always; einstein.jpg and obama.jpg from ../shared (or
//! $RELIGHT_SHARED), skipped without it.

use relight_face::{FaceFinder, ModelLoading};
use relight_photo::Limits;

/// A portrait of data/faces: astronaut.png is committed, the others are reference data (`None`:
/// skipped without it).
fn load(name: &str) -> Option<image::RgbImage> {
    let path = relight_testdata::face_photo(name)?;
    Some(
        relight_photo::load(&path, &Limits::default())
            .unwrap()
            .to_rgb8(),
    )
}

/// Both model loadings on `name`: the same faces, landmark for landmark.
fn quick_loading_finds_the_same_faces_on(name: &str) {
    let Some(img) = load(name) else { return };
    let optimized = FaceFinder::load(ModelLoading::Optimized).unwrap();
    let quick = FaceFinder::load(ModelLoading::Quick).unwrap();
    let a = optimized.find_faces(&img).unwrap();
    let b = quick.find_faces(&img).unwrap();
    assert!(!a.is_empty(), "{name}: no face");
    assert_eq!(a, b, "{name}: quick loading changed the faces");
}

/// The quick model loading (no decluttering) finds the same faces, landmark for landmark, as the
/// fully optimized one: on a colour portrait (committed, always run) ...
#[test]
fn quick_loading_finds_the_same_faces() {
    quick_loading_finds_the_same_faces_on("astronaut.png");
}

/// ... and on a greyscale photo whose face only the tiled search finds (every detector input and
/// mesh pass of both routes; reference data).
#[test]
fn quick_loading_finds_the_same_faces_by_tiles() {
    quick_loading_finds_the_same_faces_on("einstein.jpg");
}

/// A greyscale photo (8-bit luma PNG, decoded as greyscale and replicated to RGB for the models)
/// gets a mesh that agrees with the colour photo's.
#[test]
fn greyscale_photo_gets_a_mesh() {
    let colour = load("astronaut.png").unwrap();
    let grey = image::DynamicImage::ImageRgb8(colour.clone()).into_luma8();
    let mut png = Vec::new();
    image::DynamicImage::ImageLuma8(grey)
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .unwrap();
    let photo = relight_photo::decode(&png, &Limits::default()).unwrap();
    assert!(photo.is_grey());
    let finder = FaceFinder::new().unwrap();
    let g = finder.find_faces(&photo.to_rgb8()).unwrap();
    let c = finder.find_faces(&colour).unwrap();
    assert!(
        !g.is_empty() && !c.is_empty(),
        "no face on the greyscale astronaut"
    );
    let mean: f32 = g[0]
        .landmarks
        .iter()
        .zip(&c[0].landmarks)
        .map(|(a, b)| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt())
        .sum::<f32>()
        / 468.0;
    eprintln!("greyscale vs colour astronaut: mean landmark distance {mean:.2} px");
    assert!(
        mean < 3.0,
        "greyscale mesh {mean:.2} px from the colour one"
    );
}

/// einstein.jpg: an 817×1024 greyscale press photo of a speaker at a lectern, with a man seated
/// at the lower left whose face is about 50 pixels tall (5% of the photo; 6 pixels in the 128²
/// whole-photo detector input). The whole-photo pass finds nothing; the tiled pass
/// (`Detector::detect_tiled`) must find the seated man's face.
#[test]
fn small_face_in_a_large_scene_is_found_by_tiles() {
    let Some(img) = load("einstein.jpg") else {
        return;
    };
    let faces = FaceFinder::new().unwrap().find_faces(&img).unwrap();
    assert!(!faces.is_empty(), "no face on einstein.jpg");
    let seated = faces.iter().find(|f| {
        let [x, y, w, h] = f.bbox;
        let (cx, cy) = (x + w / 2.0, y + h / 2.0);
        (100.0..220.0).contains(&cx) && (600.0..720.0).contains(&cy) && w < 90.0
    });
    let seated = seated.unwrap_or_else(|| panic!("the seated man's face not found: {faces:?}"));
    assert!(seated.score > 0.5, "score {}", seated.score);
    assert_eq!(seated.landmarks.len(), 468);
}

/// Known failure (kept visible, not hidden): the speaker's own face in einstein.jpg (tilted back,
/// lit from above, under a mass of white hair; its 68 points are in einstein.pts, x 354–438,
/// y 282–381) is found by neither detector, whole-photo or tiled. Run with
/// `cargo test -- --ignored` while working on it.
#[test]
#[ignore = "known failure: BlazeFace misses the speaker's face in einstein.jpg (docs/notes/face-detect.md)"]
fn einstein_face_is_found() {
    let Some(img) = load("einstein.jpg") else {
        return;
    };
    let faces = FaceFinder::new().unwrap().find_faces(&img).unwrap();
    let (cx, cy) = ((354.0 + 438.0) / 2.0, (282.0 + 381.0) / 2.0);
    assert!(
        faces.iter().any(|f| {
            let [x, y, w, h] = f.bbox;
            (x..x + w).contains(&cx) && (y..y + h).contains(&cy)
        }),
        "no face over einstein.pts: {:?}",
        faces.iter().map(|f| f.bbox).collect::<Vec<_>>()
    );
}

#[test]
fn twelve_megapixel_photo_matches_the_small_one() {
    let Some(small) = load("obama.jpg") else {
        return;
    };
    let (w, h) = (small.width() * 7 / 2, small.height() * 7 / 2);
    let big = image::imageops::resize(&small, w, h, image::imageops::FilterType::Triangle);
    assert!(w as u64 * h as u64 >= 12_000_000, "{w}×{h} is not 12 MP");
    let finder = FaceFinder::new().unwrap();
    let a = finder.find_faces(&small).unwrap();
    let b = finder.find_faces(&big).unwrap();
    assert!(
        !a.is_empty() && !b.is_empty(),
        "faces: small {}, big {}",
        a.len(),
        b.len()
    );
    // Same face, landmarks compared in the small photo's pixels.
    let s = 3.5f32;
    let mean = a[0]
        .landmarks
        .iter()
        .zip(&b[0].landmarks)
        .map(|(p, q)| (p[0] - q[0] / s).hypot(p[1] - q[1] / s))
        .sum::<f32>()
        / 468.0;
    let face = a[0].bbox[2].max(a[0].bbox[3]);
    eprintln!("12 MP vs original: mean {mean:.3} px (face {face:.0} px)");
    assert!(
        mean <= 1.5,
        "12 MP landmarks differ from the original's by {mean} px on average"
    );
}

#[test]
fn no_face_gives_an_empty_list() {
    let img = image::RgbImage::from_pixel(640, 480, image::Rgb([120, 130, 140]));
    let faces = FaceFinder::new().unwrap().find_faces(&img).unwrap();
    assert!(
        faces.is_empty(),
        "found {} faces in a flat grey image",
        faces.len()
    );
}

#[test]
fn empty_image_is_an_error() {
    let img = image::RgbImage::new(0, 0);
    assert!(FaceFinder::new().unwrap().find_faces(&img).is_err());
}
