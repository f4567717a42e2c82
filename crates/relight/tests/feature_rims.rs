//! Coloured rims at the face's features (issue 13, item 5) through the library's pipeline: the
//! ratio image of eq. 13, `I′ = I · E′(n)/E(n)`, with the albedo bound of
//! `relight_ratio::bound_ratio`, on ../shared/data/faces/obama2.jpg lit by the Poly Haven
//! sunset (`relight apply obama2.jpg sunset.exr`). Under the nostrils the face mesh's normals
//! point down, where the low sun's E′ is bright and the photo's map E (light from above) dark,
//! so the ratio is many times 1 there. The skin around a nostril was bounded, the nostril's own
//! pixels (region `Nostrils`) were not: the dark opening came out brighter than the skin around
//! it, an orange outline along the nostril's edge.
//!
//! Measured here: the mean linear brightness of the nostril openings against the skin within
//! 3 pixels of them. In the photo the opening is darker than that ring (a cavity); relit, it
//! must stay so.
//!
//! Needs the reference data (../shared or $RELIGHT_SHARED): skipped without it, an error under
//! RELIGHT_REQUIRE_SHARED.

use relight::{
    relight_faces, target, AnalyzeOptions, BackMode, Intensity, LoadedPhoto, Region, RelightJob,
    RelightOptions, Relighter,
};

/// Mean brightness (sum of the linear channels) of the nostril pixels and of the skin ring
/// within `reach` pixels of them, in `image`.
fn nostril_and_ring(
    image: &relight::LinearImage,
    maps: &relight::FaceMaps,
    reach: i64,
) -> (f64, f64, usize, usize) {
    let w = maps.window;
    let (ww, wh) = (i64::from(w.width), i64::from(w.height));
    let at = |x: i64, y: i64| maps.region[(y * ww + x) as usize];
    let bright = |i: usize| {
        let (x, y) = (w.x0 + i as u32 % w.width, w.y0 + i as u32 / w.width);
        image.get(x, y).iter().map(|&v| f64::from(v)).sum::<f64>()
    };
    let (mut sn, mut nn, mut sr, mut nr) = (0.0, 0usize, 0.0, 0usize);
    for i in 0..maps.region.len() {
        if maps.mask[i] < 1.0 {
            continue;
        }
        let (x, y) = (i as i64 % ww, i as i64 / ww);
        let r = maps.region[i];
        if r == Region::Nostrils as u8 {
            sn += bright(i);
            nn += 1;
        } else if r == Region::Skin as u8 {
            let near = (-reach..=reach).any(|dy| {
                (-reach..=reach).any(|dx| {
                    let (a, b) = (x + dx, y + dy);
                    a >= 0 && b >= 0 && a < ww && b < wh && at(a, b) == Region::Nostrils as u8
                })
            });
            if near {
                sr += bright(i);
                nr += 1;
            }
        }
    }
    (sn / nn.max(1) as f64, sr / nr.max(1) as f64, nn, nr)
}

#[test]
fn nostrils_stay_darker_than_the_skin_around_them_under_a_low_coloured_light() {
    let Some(path) = relight_testdata::shared("data/faces/obama2.jpg") else {
        return;
    };
    let Some(hdr) = relight_testdata::shared("data/hdr/pmndrs/sunset.exr") else {
        return;
    };
    let photo = LoadedPhoto::load(&path, None).expect("load");
    let opts = AnalyzeOptions {
        back: BackMode::Dark, // `relight apply`'s default
        ..AnalyzeOptions::default()
    };
    let face = Relighter::new()
        .analyze(&photo, &opts)
        .expect("analyze")
        .remove(0);
    let light = relight::lighting::load_lighting(&hdr).expect("sunset.exr");
    let jobs = [RelightJob {
        analysis: &face,
        target: target::applied(&face, &light, Intensity::Auto),
    }];
    let relit = relight_faces(&photo, &jobs, &RelightOptions::default()).expect("relight");
    let (n0, r0, nn, nr) = nostril_and_ring(&photo.linear, &face.maps, 3);
    let (n1, r1, _, _) = nostril_and_ring(&relit.image, &face.maps, 3);
    eprintln!(
        "obama2 ← sunset: {nn} nostril pixels, {nr} ring pixels; nostril / ring brightness \
         {:.3} in the photo, {:.3} relit ({n0:.4} / {r0:.4} → {n1:.4} / {r1:.4})",
        n0 / r0,
        n1 / r1
    );
    assert!(nn > 50 && nr > 50, "{nn} nostril and {nr} ring pixels");
    assert!(n0 < r0, "the photo's nostrils are darker than the ring");
    assert!(
        n1 < r1,
        "relit, the nostril openings ({n1:.4}) are brighter than the skin around them ({r1:.4})"
    );
}
