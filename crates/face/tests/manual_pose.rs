//! The paper's §6 manual route end to end: feature points projected from a known pose of the
//! canonical mesh, fitted, rasterized; the normals n(v) (eq. 1–2, 16) must be the pose's own.

use relight_face::manual::{fit_feature_points, FeaturePoint, Pose};
use relight_face::raster::{rasterize, RasterOptions};
use relight_face::{Face, FaceMaps, Region};

/// The 8 points a person can click: eye corners, nose tip, mouth corners, chin.
const EIGHT: [u16; 8] = [33, 133, 362, 263, 1, 61, 291, 152];

fn angle_deg(a: [f32; 3], b: [f32; 3]) -> f64 {
    ((a[0] * b[0] + a[1] * b[1] + a[2] * b[2]) as f64)
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees()
}

/// Median angle between two faces' normals over pixels that are skin in both.
fn median_skin_angle(a: &FaceMaps, b: &FaceMaps) -> (f64, usize) {
    let mut errs = Vec::new();
    let (wa, wb) = (a.window, b.window);
    for y in wa.y0..wa.y0 + wa.height {
        for x in wa.x0..wa.x0 + wa.width {
            if x < wb.x0 || y < wb.y0 || x >= wb.x0 + wb.width || y >= wb.y0 + wb.height {
                continue;
            }
            let i = ((y - wa.y0) * wa.width + (x - wa.x0)) as usize;
            let j = ((y - wb.y0) * wb.width + (x - wb.x0)) as usize;
            if a.region[i] == Region::Skin as u8 && b.region[j] == Region::Skin as u8 {
                errs.push(angle_deg(a.normals[i], b.normals[j]));
            }
        }
    }
    errs.sort_by(f64::total_cmp);
    (errs[errs.len() / 2], errs.len())
}

fn clicks(truth: &Face, jitter: f32) -> Vec<FeaturePoint> {
    // A fixed pattern of offsets up to ±jitter px, like a person's clicks.
    let pattern = [
        [1.0, -0.5],
        [-0.75, 1.0],
        [0.5, 0.75],
        [-1.0, -1.0],
        [0.25, 1.0],
        [1.0, 0.0],
        [-0.5, 0.5],
        [0.0, -1.0],
    ];
    EIGHT
        .iter()
        .zip(pattern)
        .map(|(&i, d)| {
            let p = truth.landmarks[i as usize];
            FeaturePoint {
                index: i,
                xy: [p[0] + jitter * d[0], p[1] + jitter * d[1]],
            }
        })
        .collect()
}

#[test]
fn eight_points_reproduce_a_known_pose() {
    let (w, h) = (640, 640);
    let opts = RasterOptions::default();
    for (yaw, pitch, roll) in [(0.0, 0.0, 0.0), (0.44, -0.17, 0.14), (-0.35, 0.2, -0.25)] {
        let pose = Pose::from_angles(yaw, pitch, roll, 18.0, [320.0, 330.0]);
        let truth = Face {
            bbox: [0.0; 4],
            score: 1.0,
            landmarks: pose.landmarks(),
        };
        let want = rasterize(&truth, w, h, &opts);
        for jitter in [0.0f32, 2.0] {
            let fit = fit_feature_points(&clicks(&truth, jitter), w, h).unwrap();
            let got = rasterize(&fit.face, w, h, &opts);
            let (med, n) = median_skin_angle(&want, &got);
            eprintln!("pose ({yaw}, {pitch}, {roll}), clicks ±{jitter} px: median skin normal error {med:.3}° over {n} px");
            assert!(n > 50_000, "{n} skin pixels compared");
            // Exact clicks give the pose back up to the level-head prior's pull on the pitch
            // (0° for the level pose, 1.7° at 10° of pitch). Clicks off by up to ±2 px on this
            // 320-px face tilt the pose and bend the warp (which keeps the pose's depth).
            // Measured values are in docs/notes/face-geometry.md; these limits flag a worse fit.
            let limit = if jitter == 0.0 {
                if pitch == 0.0 {
                    0.1
                } else {
                    3.0
                }
            } else {
                5.0
            };
            assert!(
                med < limit,
                "pose ({yaw}, {pitch}, {roll}), ±{jitter} px: median {med:.3}°"
            );
        }
    }
}
