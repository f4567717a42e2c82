//! Highlights follow the light (issue 13, item 4): the photo's specular highlights are re-rendered
//! for the new light (`relight_ratio::relight_highlights`) instead of being scaled by the
//! diffuse ratio of eq. 13, which keeps their white and turns them into grey patches when the
//! light moves away from the direction they mirror.
//!
//! On ../shared/data/faces/obama2.jpg (a frontal light with highlights on the forehead and the
//! nose) rotated by 55° (`relight rotate --yaw 55`): the highlight pixels, found in the photo
//! independently of the library's split (skin much less saturated than the face's skin and
//! brighter than most of it), must come out closer to the colour of the skin around them than
//! with the plain ratio — which leaves them as desaturated as in the photo, though the light
//! that made them is gone.
//!
//! Needs the reference data (../shared or $RELIGHT_SHARED): skipped without it, an error under
//! RELIGHT_REQUIRE_SHARED.

use relight::{
    relight_faces, target, AnalyzeOptions, BackMode, LoadedPhoto, Region, RelightJob,
    RelightOptions, Relighter, Rotation,
};

/// Saturation `1 − min/max` of a linear pixel.
fn saturation(p: [f32; 3]) -> f64 {
    let (lo, hi) = (p[0].min(p[1]).min(p[2]), p[0].max(p[1]).max(p[2]));
    if hi <= 0.0 {
        return 0.0;
    }
    f64::from(1.0 - lo / hi)
}

fn quantile(mut v: Vec<f64>, q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() as f64 * q) as usize).min(v.len() - 1)]
}

#[test]
fn highlights_take_the_skin_colour_when_their_light_moves_away() {
    let Some(path) = relight_testdata::shared("data/faces/obama2.jpg") else {
        return;
    };
    let photo = LoadedPhoto::load(&path, None).expect("load");
    let opts = AnalyzeOptions {
        back: BackMode::Dark, // `relight rotate`'s default
        ..AnalyzeOptions::default()
    };
    let face = Relighter::new()
        .analyze(&photo, &opts)
        .expect("analyze")
        .remove(0);
    let jobs = [RelightJob {
        analysis: &face,
        target: target::rotated(&face.estimate, Rotation::new(55.0, 0.0, 0.0).unwrap()),
    }];
    let relit = |highlights| {
        relight_faces(
            &photo,
            &jobs,
            &RelightOptions {
                highlights,
                ..RelightOptions::default()
            },
        )
        .expect("relight")
        .image
    };
    let (on, off) = (relit(true), relit(false));
    // Skin pixels of the face (fully inside its mask), in photo coordinates.
    let m = &face.maps;
    let w = m.window;
    let skin: Vec<(u32, u32)> = (0..m.region.len())
        .filter(|&i| m.region[i] == Region::Skin as u8 && m.mask[i] >= 1.0)
        .map(|i| (w.x0 + i as u32 % w.width, w.y0 + i as u32 / w.width))
        .collect();
    let sat = |img: &relight::LinearImage, &(x, y): &(u32, u32)| saturation(img.get(x, y));
    let lum = |img: &relight::LinearImage, &(x, y): &(u32, u32)| {
        let p = img.get(x, y);
        f64::from(p[0] + p[1] + p[2])
    };
    let skin_sat = quantile(skin.iter().map(|p| sat(&photo.linear, p)).collect(), 0.5);
    let bright = quantile(skin.iter().map(|p| lum(&photo.linear, p)).collect(), 0.9);
    let spots: Vec<(u32, u32)> = skin
        .iter()
        .copied()
        .filter(|p| sat(&photo.linear, p) < 0.7 * skin_sat && lum(&photo.linear, p) > bright)
        .collect();
    // Each image's highlight saturation relative to its own skin's median.
    let rel = |img: &relight::LinearImage| {
        let s = quantile(skin.iter().map(|p| sat(img, p)).collect(), 0.5);
        quantile(spots.iter().map(|p| sat(img, p)).collect(), 0.5) / s
    };
    // And their brightness relative to the skin's median.
    let glow = |img: &relight::LinearImage| {
        let s = quantile(skin.iter().map(|p| lum(img, p)).collect(), 0.5);
        quantile(spots.iter().map(|p| lum(img, p)).collect(), 0.5) / s
    };
    let (r_photo, r_off, r_on) = (rel(&photo.linear), rel(&off), rel(&on));
    let (g_photo, g_off, g_on) = (glow(&photo.linear), glow(&off), glow(&on));
    eprintln!(
        "obama2 yaw 55: {} highlight pixels of {} skin; their saturation / the skin's: photo \
         {r_photo:.3}, plain ratio {r_off:.3}, highlights relit {r_on:.3}; their brightness / \
         the skin's: {g_photo:.3}, {g_off:.3}, {g_on:.3}",
        spots.len(),
        skin.len()
    );
    assert!(spots.len() > 100, "{} highlight pixels", spots.len());
    assert!(
        r_photo < 0.7,
        "the highlights are whiter than the skin in the photo"
    );
    assert!(
        r_off < r_photo,
        "the plain ratio keeps the highlights as white as in the photo ({r_off:.3}): the test \
         can see them"
    );
    // Measured (session 9): saturation 0.581 → 0.634 (photo 0.605), brightness 1.66 → 1.23
    // (photo 2.41).
    assert!(
        r_on > r_off + 0.03,
        "re-rendered highlights ({r_on:.3}) are not nearer the skin's colour than scaled ones \
         ({r_off:.3})"
    );
    assert!(
        g_on < g_off,
        "re-rendered highlights ({g_on:.3}) are not dimmer than scaled ones ({g_off:.3})"
    );
}
