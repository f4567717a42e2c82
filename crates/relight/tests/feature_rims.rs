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

/// `relight apply PHOTO sunset.exr` through the library (back dark, the command's default): the
/// photo, its largest face and the relit image; `None` without the reference data.
fn under_sunset(name: &str) -> Option<(LoadedPhoto, relight::FaceAnalysis, relight::LinearImage)> {
    let (photo, face, light) = analyzed_with_sunset(name)?;
    let relit = sunset_relit(&photo, &face, &light, &RelightOptions::default());
    Some((photo, face, relit))
}

/// The photo, its largest face's analysis and the sunset's lighting.
fn analyzed_with_sunset(
    name: &str,
) -> Option<(LoadedPhoto, relight::FaceAnalysis, relight::ShRgb)> {
    let path = relight_testdata::shared(&format!("data/faces/{name}"))?;
    let hdr = relight_testdata::shared("data/hdr/pmndrs/sunset.exr")?;
    let photo = LoadedPhoto::load(&path, None).expect("load");
    let opts = AnalyzeOptions {
        back: BackMode::Dark,
        ..AnalyzeOptions::default()
    };
    let face = Relighter::new()
        .analyze(&photo, &opts)
        .expect("analyze")
        .remove(0);
    let light = relight::lighting::load_lighting(&hdr).expect("sunset.exr");
    Some((photo, face, light))
}

/// The face relit by the sunset with `opts`.
fn sunset_relit(
    photo: &LoadedPhoto,
    face: &relight::FaceAnalysis,
    light: &relight::ShRgb,
    opts: &RelightOptions,
) -> relight::LinearImage {
    relit(
        photo,
        face,
        target::applied(face, light, Intensity::Auto),
        opts,
    )
}

/// The face relit to the map `target` with `opts`.
fn relit(
    photo: &LoadedPhoto,
    face: &relight::FaceAnalysis,
    target: relight::ShRgb,
    opts: &RelightOptions,
) -> relight::LinearImage {
    let jobs = [RelightJob {
        analysis: face,
        target,
    }];
    relight_faces(photo, &jobs, opts).expect("relight").image
}

#[test]
fn nostrils_stay_darker_than_the_skin_around_them_under_a_low_coloured_light() {
    let Some((photo, face, relit)) = under_sunset("obama2.jpg") else {
        return;
    };
    let (n0, r0, nn, nr) = nostril_and_ring(&photo.linear, &face.maps, 3);
    let (n1, r1, _, _) = nostril_and_ring(&relit, &face.maps, 3);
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

/// The lips' line (issue 13, item 5): biden.jpg under the sunset drew an orange-white line
/// along the closed lips, where the mesh's normals fold into the mouth (ratios of 6.5 there
/// against 0.9 on the skin around; `relight_ratio::bound_folds`). Measured: the relit
/// to photo brightness of the lips' pixels, its 99th percentile, against the median of the skin
/// within the lips' box grown by half its height.
#[test]
fn the_lips_line_does_not_glow_under_a_low_light() {
    let Some((photo, face, relit)) = under_sunset("biden.jpg") else {
        return;
    };
    let m = &face.maps;
    let w = m.window;
    let lum = |img: &relight::LinearImage, x: u32, y: u32| {
        let p = img.get(x, y);
        0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2]
    };
    let gain = |x: u32, y: u32| lum(&relit, x, y) / lum(&photo.linear, x, y).max(1e-4);
    let at = |i: usize| (w.x0 + i as u32 % w.width, w.y0 + i as u32 / w.width);
    let lips: Vec<usize> = (0..m.region.len())
        .filter(|&i| m.region[i] == Region::Lips as u8 && m.mask[i] >= 1.0)
        .collect();
    assert!(lips.len() > 500, "{} lip pixels", lips.len());
    let (mut x0, mut y0, mut x1, mut y1) = (u32::MAX, u32::MAX, 0, 0);
    for &i in &lips {
        let (x, y) = at(i);
        (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
    }
    let pad = (y1 - y0) / 2;
    let mut skin: Vec<f32> = (0..m.region.len())
        .filter(|&i| m.region[i] == Region::Skin as u8 && m.mask[i] >= 1.0)
        .map(at)
        .filter(|&(x, y)| x + pad >= x0 && x <= x1 + pad && y + pad >= y0 && y <= y1 + pad)
        .map(|(x, y)| gain(x, y))
        .collect();
    let mut lip: Vec<f32> = lips
        .iter()
        .map(|&i| at(i))
        .map(|(x, y)| gain(x, y))
        .collect();
    skin.sort_by(f32::total_cmp);
    lip.sort_by(f32::total_cmp);
    let (s50, l99) = (skin[skin.len() / 2], lip[lip.len() * 99 / 100]);
    eprintln!(
        "biden ← sunset: {} lip pixels, {} skin pixels around; brightness gain: lips p99 {l99:.2}, \
         skin around median {s50:.2}",
        lip.len(),
        skin.len()
    );
    assert!(
        l99 <= 2.0 * s50,
        "the lips' line glows: gain {l99:.2} against {s50:.2} on the skin around"
    );
}

/// How many pixels of the face (mesh mask ≥ ½, no channel darker than 0.01 in the photo) take a
/// colour of their own relit: the chroma of the pixel's relit-to-photo ratio (its log, less the
/// mean over the channels) departs in some channel by more than a factor `FACTOR` from its mean
/// over the face's pixels within `REACH` pixels. A light's colour changes smoothly over a face;
/// a coloured outline along a feature is thin.
fn own_colour_pixels(
    photo: &relight::LinearImage,
    relit: &relight::LinearImage,
    maps: &relight::FaceMaps,
) -> usize {
    const FACTOR: f32 = 1.3;
    const REACH: usize = 5;
    let w = maps.window;
    let (ww, wh) = (w.width as usize, w.height as usize);
    let mut chroma = vec![[0.0f64; 3]; ww * wh];
    let mut valid = vec![false; ww * wh];
    for i in 0..ww * wh {
        let (x, y) = (w.x0 + (i % ww) as u32, w.y0 + (i / ww) as u32);
        let (p, r) = (photo.get(x, y), relit.get(x, y));
        if maps.mask[i] < 0.5 || p.iter().any(|&v| v < 0.01) {
            continue;
        }
        let l: [f64; 3] = std::array::from_fn(|c| f64::from((r[c] / p[c]).max(1e-4)).ln());
        let m = (l[0] + l[1] + l[2]) / 3.0;
        chroma[i] = l.map(|v| v - m);
        valid[i] = true;
    }
    // Integral images of the valid pixels' chroma and of their count.
    let mut sum = vec![[0.0f64; 4]; (ww + 1) * (wh + 1)];
    for y in 0..wh {
        for x in 0..ww {
            let i = y * ww + x;
            let v = if valid[i] {
                [chroma[i][0], chroma[i][1], chroma[i][2], 1.0]
            } else {
                [0.0; 4]
            };
            let (a, b, c) = (
                sum[y * (ww + 1) + x + 1],
                sum[(y + 1) * (ww + 1) + x],
                sum[y * (ww + 1) + x],
            );
            sum[(y + 1) * (ww + 1) + x + 1] = std::array::from_fn(|k| v[k] + a[k] + b[k] - c[k]);
        }
    }
    let limit = f64::from(FACTOR).ln();
    let mut count = 0;
    for y in 0..wh {
        for x in 0..ww {
            let i = y * ww + x;
            if !valid[i] {
                continue;
            }
            let (x0, y0) = (x.saturating_sub(REACH), y.saturating_sub(REACH));
            let (x1, y1) = ((x + REACH + 1).min(ww), (y + REACH + 1).min(wh));
            let at = |x: usize, y: usize| sum[y * (ww + 1) + x];
            let (a, b, c, d) = (at(x1, y1), at(x0, y1), at(x1, y0), at(x0, y0));
            let s: [f64; 4] = std::array::from_fn(|k| a[k] - b[k] - c[k] + d[k]);
            let off = (0..3)
                .map(|k| (chroma[i][k] - s[k] / s[3]).abs())
                .fold(0.0, f64::max);
            count += usize::from(off > limit);
        }
    }
    count
}

/// Coloured outlines under a coloured light (issue 13, item 5): biden.jpg under the sunset drew
/// yellow-green lines along the nose's underside and the lips' line. Where the photo's light is
/// weak, its map's green (fitted apart from red and blue, eq. 16 per channel) fell below both, and
/// `E′/E` per channel turned that noise into a tint; now both maps' colours are steadied there
/// (`relight_ratio::RatioOptions::steady_colour`, measured here off and on). obama2.jpg had no
/// such line: its count is a guard.
#[test]
fn no_pixel_of_the_face_takes_a_colour_of_its_own_under_a_coloured_light() {
    for (name, most) in [("biden.jpg", 40), ("obama2.jpg", 40)] {
        let Some((photo, face, light)) = analyzed_with_sunset(name) else {
            return;
        };
        let relit = sunset_relit(&photo, &face, &light, &RelightOptions::default());
        let on = own_colour_pixels(&photo.linear, &relit, &face.maps);
        let mut opts = RelightOptions::default();
        opts.ratio.steady_colour = false;
        let off = sunset_relit(&photo, &face, &light, &opts);
        let off = own_colour_pixels(&photo.linear, &off, &face.maps);
        eprintln!(
            "{name} ← sunset: face pixels with a colour of their own (chroma > 1.3× off its mean \
             within 5 px): {on} (steady colour off: {off})"
        );
        assert!(on <= most, "{name}: {on} pixels with a colour of their own");
    }
}

/// The whole head turned from its light (issue 13, item 5): `relight rotate obama2.jpg --yaw -55`
/// drew the ear lobe's underside black-red (`#150000` beside a brown `#1A0804`), and with `--back
/// light` orange with no blue at all (`#854200`). The lobe's normal turns to one the face never
/// showed, where the per-channel fit (eq. 16) goes through zero in blue and green; now a map's
/// channel there is kept in line with the others (`relight_ratio::OUT_OF_LINE`), and where the
/// new map is all but dark both maps take their colours. Counted over the head's maps
/// (`FaceAnalysis::relit_maps`), as [`own_colour_pixels`] counts the face's: before, 6689
/// (dark) and 3759 (light), as many as with the steady colour off; now 1224 and 726, the rest
/// along the creases under the nose and the lips, where a dark ratio's colour is the photo's
/// own beside neighbours that take the turned light's.
#[test]
fn no_pixel_of_the_head_takes_a_colour_of_its_own_when_the_light_turns_away() {
    let Some(path) = relight_testdata::shared("data/faces/obama2.jpg") else {
        return;
    };
    let photo = LoadedPhoto::load(&path, None).expect("load");
    for (back, most) in [(BackMode::Dark, 1500), (BackMode::Light, 1000)] {
        let opts = AnalyzeOptions {
            back,
            ..AnalyzeOptions::default()
        };
        let face = Relighter::new()
            .analyze(&photo, &opts)
            .expect("analyze")
            .remove(0);
        let rotation = relight::Rotation::new(-55.0, 0.0, 0.0).expect("finite");
        let turned = |opts: &RelightOptions| {
            let image = relit(
                &photo,
                &face,
                target::rotated(&face.estimate, rotation),
                opts,
            );
            own_colour_pixels(&photo.linear, &image, face.relit_maps())
        };
        let on = turned(&RelightOptions::default());
        let mut off = RelightOptions::default();
        off.ratio.steady_colour = false;
        let off = turned(&off);
        eprintln!(
            "obama2 at yaw −55, back {}: head pixels with a colour of their own: {on} (steady \
             colour off: {off})",
            back.name()
        );
        assert!(on <= most, "back {}: {on} pixels", back.name());
    }
}
