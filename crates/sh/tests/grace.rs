//! The published-numbers check of the HDR projection: Debevec's Grace Cathedral probe projected
//! onto 9 SH coefficients must reproduce Ramamoorthi & Hanrahan's (2001) table, after one overall
//! scale and the axis change noted in ../shared/README.md, every coefficient within 0.01.
//!
//! Needs the reference data (../shared or $RELIGHT_SHARED): skipped without it, an error under
//! RELIGHT_REQUIRE_SHARED.

use relight_sh::project::project_latlong;
use relight_sh::rotate::change_frame;

#[test]
fn grace_cathedral_matches_ramamoorthi_hanrahan() {
    let (Some(exr), Some(table)) = (
        relight_testdata::shared("data/hdr/debevec/grace_latlong.exr"),
        relight_testdata::shared("data/sh/ramamoorthi_hanrahan_2001.json"),
    ) else {
        return;
    };

    let map = relight_photo::hdr::read_hdr(&exr).expect("read grace_latlong.exr");
    let camera = project_latlong(map.width, map.height, &map.pixels, 0.0).unwrap();

    // relight's map frame (relight_sh::project) in terms of the usual lat-long frame of the file,
    // direction (sin θ cos 2πu, sin θ sin 2πu, cos θ) with θ = πv: x_cam = −y_f, y_cam = z_f,
    // z_cam = x_f. So camera → file: x_f = z_cam, y_f = −x_cam, z_f = y_cam.
    let camera_to_file = [[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
    // ../shared/README.md: x_RH = −y_f, y_RH = −z_f, z_RH = −x_f.
    let file_to_rh = [[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [-1.0, 0.0, 0.0]];
    let in_file = change_frame(&camera, camera_to_file).unwrap();
    let ours = change_frame(&in_file, file_to_rh).unwrap();

    let text = std::fs::read_to_string(&table).unwrap();
    let json: serde_json::Value = serde_json::from_str(&text).unwrap();
    let rows = json["grace_cathedral"]
        .as_array()
        .expect("grace_cathedral row");
    let want: Vec<[f32; 3]> = rows
        .iter()
        .map(|r| {
            let r = r.as_array().unwrap();
            [0, 1, 2].map(|c| r[c].as_f64().unwrap() as f32)
        })
        .collect();
    assert_eq!(want.len(), 9);

    // One overall scale, by least squares over all 27 numbers.
    let (mut num, mut den) = (0.0f64, 0.0f64);
    for (o, w) in ours.0.iter().zip(want.iter()) {
        for ch in 0..3 {
            num += o[ch] as f64 * w[ch] as f64;
            den += o[ch] as f64 * o[ch] as f64;
        }
    }
    let scale = (num / den) as f32;
    let mut worst = 0.0f32;
    let mut report = String::new();
    for (i, (o, w)) in ours.0.iter().zip(want.iter()).enumerate() {
        for ch in 0..3 {
            let d = (o[ch] * scale - w[ch]).abs();
            worst = worst.max(d);
            report.push_str(&format!(
                "  [{i}][{ch}] ours {:+.5} table {:+.5} diff {d:.5}\n",
                o[ch] * scale,
                w[ch]
            ));
        }
    }
    eprintln!("Grace: scale {scale:.4}, largest difference {worst:.5}");
    assert!(
        worst <= 0.01,
        "Grace coefficients differ from the table by up to {worst} (scale {scale}):\n{report}"
    );
    assert!(scale > 0.0);
}
