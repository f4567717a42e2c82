//! EXIF orientation: the 8 EXIF-oriented copies of astronaut.png, decoded upright by
//! relight-photo, give the same landmarks within 0.5 px (each copy's stored pixels are a rotated
//! or mirrored astronaut; the decoder turns them back). On the committed data/astronaut.png.

use relight_face::FaceFinder;
use relight_photo::{decode, encode_to_vec, testing, DynamicImage, ImageFormat, Limits};

#[test]
fn eight_exif_orientations_give_the_same_landmarks() {
    let path = relight_testdata::repo("data/astronaut.png");
    let upright = relight_photo::load(&path, &Limits::default())
        .unwrap()
        .to_rgb8();
    let finder = FaceFinder::new().unwrap();
    let base = finder.find_faces(&upright).unwrap();
    assert_eq!(base.len(), 1);
    for o in 1..=8u16 {
        // Store the pixels the way a camera with orientation `o` would, then tag them with `o`.
        let stored = testing::stored_for_orientation(&upright, o);
        let png = encode_to_vec(
            &DynamicImage::ImageRgb8(stored),
            ImageFormat::Png,
            &Default::default(),
        )
        .unwrap();
        let tagged = testing::with_orientation(&png, o).unwrap();
        let photo = decode(&tagged, &Limits::default()).unwrap();
        let img = photo.to_rgb8();
        assert_eq!(img.dimensions(), upright.dimensions(), "orientation {o}");
        let faces = finder.find_faces(&img).unwrap();
        assert_eq!(faces.len(), 1, "orientation {o}: {} faces", faces.len());
        let (mut sum, mut max) = (0.0f32, 0.0f32);
        for (p, q) in faces[0].landmarks.iter().zip(&base[0].landmarks) {
            let d = (p[0] - q[0]).hypot(p[1] - q[1]);
            sum += d;
            max = max.max(d);
        }
        let mean = sum / 468.0;
        eprintln!("orientation {o}: mean {mean:.4} px, max {max:.4} px");
        assert!(
            max <= 0.5,
            "orientation {o}: landmarks differ by up to {max} px"
        );
    }
}
