//! MediaPipe's 468-point face mesh (`face_landmark`), run with tract-onnx: the landmarks with
//! depth from which the normals n(v) of the paper's eq. 1–2 and 16 are rasterized (§3 assumes a
//! known face geometry; this is where it comes from). No equation of the paper itself.
//!
//! The model looks at a square region of interest rotated with the face, resampled to 192×192
//! with the border replicated, values in [0, 1]. It returns 468 points (x, y, z) in crop pixels
//! and a face-presence logit. The ROI is computed as in MediaPipe's graphs:
//! - from a detection (`face_detection_front_detection_to_roi`): centre = box centre, rotation
//!   from keypoint 0 to keypoint 1 (the eyes), side 1.5 × the longer box side;
//! - from landmarks (`face_landmark_landmarks_to_roi`): centre = centre of the axis-aligned box
//!   of all 468 points, rotation from landmark 33 to landmark 263 (the outer eye corners),
//!   side 1.5 × the longer side of that box.
//!
//! Rotation θ = normalize(0 − atan2(−(y₁ − y₀), x₁ − x₀)) to [−π, π), image y down.

use image::RgbImage;

use crate::detect::Detection;
use crate::engine::{default_backend, load_plan, run_plan, Backend, ModelLoading, Plan};
use crate::error::FaceError;
use crate::sample::{sample_square, Border, Square};

static FACE_LANDMARK_ONNX: &[u8] = include_bytes!("../../../models/mediapipe/face_landmark.onnx");
const NAME: &str = "face_landmark";

/// Number of mesh landmarks.
pub const LANDMARKS: usize = 468;
/// Side of the model input, in pixels.
pub const INPUT: usize = 192;
/// Presence score below which the crop is taken to hold no face (MediaPipe's threshold).
pub const PRESENCE_THRESHOLD: f32 = 0.5;
/// ROI side as a multiple of the face box (MediaPipe's `scale_x`, `scale_y`).
pub const ROI_SCALE: f32 = 1.5;
/// Landmarks MediaPipe measures the ROI rotation between: outer corners of the right and left eye.
pub const EYE_LANDMARKS: (usize, usize) = (33, 263);

/// MediaPipe's `NormalizeRadians`: into [−π, π).
fn normalize_radians(a: f32) -> f32 {
    use std::f32::consts::PI;
    a - 2.0 * PI * ((a + PI) / (2.0 * PI)).floor()
}

/// Rotation that turns the line from `p0` to `p1` horizontal (image y down).
fn rotation(p0: [f32; 2], p1: [f32; 2]) -> f32 {
    normalize_radians(-(-(p1[1] - p0[1])).atan2(p1[0] - p0[0]))
}

/// The mesh ROI MediaPipe derives from a BlazeFace detection.
pub fn roi_from_detection(d: &Detection) -> Square {
    let [x, y, w, h] = d.bbox;
    Square {
        cx: x + w / 2.0,
        cy: y + h / 2.0,
        side: ROI_SCALE * w.max(h),
        rotation: rotation(d.keypoints[0], d.keypoints[1]),
    }
}

/// Axis-aligned [x, y, w, h] box of landmarks (x, y only).
pub fn landmark_bbox(landmarks: &[[f32; 3]]) -> [f32; 4] {
    let (mut x0, mut y0, mut x1, mut y1) = (f32::MAX, f32::MAX, f32::MIN, f32::MIN);
    for p in landmarks {
        x0 = x0.min(p[0]);
        y0 = y0.min(p[1]);
        x1 = x1.max(p[0]);
        y1 = y1.max(p[1]);
    }
    [x0, y0, x1 - x0, y1 - y0]
}

/// The mesh ROI MediaPipe derives from a previous mesh (for refinement and tracking).
///
/// # Panics
/// If `landmarks` has fewer than 264 points (it is meant for the 468 of a mesh;
/// [`crate::FaceFinder::mesh_from_landmarks`] checks the count first).
pub fn roi_from_landmarks(landmarks: &[[f32; 3]]) -> Square {
    let [x, y, w, h] = landmark_bbox(landmarks);
    let (a, b) = (landmarks[EYE_LANDMARKS.0], landmarks[EYE_LANDMARKS.1]);
    Square {
        cx: x + w / 2.0,
        cy: y + h / 2.0,
        side: ROI_SCALE * w.max(h),
        rotation: rotation([a[0], a[1]], [b[0], b[1]]),
    }
}

/// What the mesh model saw in one ROI.
#[derive(Clone, Debug, PartialEq)]
pub struct MeshResult {
    /// 468 points [x, y, z] in image pixels; z on the same scale as x, smaller is closer.
    pub landmarks: Vec<[f32; 3]>,
    /// Face-presence probability in [0, 1].
    pub presence: f32,
    /// The ROI the model looked at.
    pub roi: Square,
}

/// The face-mesh model, loaded once.
pub struct MeshModel {
    plan: Plan,
}

impl std::fmt::Debug for MeshModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("MeshModel { face_landmark }")
    }
}

impl MeshModel {
    /// Loads and optimizes the embedded face-mesh model ([`ModelLoading::Optimized`]).
    pub fn new() -> Result<Self, FaceError> {
        MeshModel::load(ModelLoading::Optimized)
    }

    /// Loads the embedded face-mesh model, prepared as `loading` says, on the engine
    /// [`default_backend`] gives.
    pub fn load(loading: ModelLoading) -> Result<Self, FaceError> {
        MeshModel::load_with(loading, default_backend())
    }

    /// Loads the embedded face-mesh model on `backend`.
    pub fn load_with(loading: ModelLoading, backend: Backend) -> Result<Self, FaceError> {
        let shape = [1, INPUT, INPUT, 3];
        Ok(MeshModel {
            plan: load_plan(NAME, FACE_LANDMARK_ONNX, shape, loading, backend)?,
        })
    }

    /// Runs the mesh on one ROI of the photo (full resolution) and projects the landmarks back.
    pub fn run(&self, img: &RgbImage, roi: &Square) -> Result<MeshResult, FaceError> {
        let finite = roi.cx.is_finite() && roi.cy.is_finite() && roi.rotation.is_finite();
        if !(finite && roi.side.is_finite() && roi.side > 0.0) {
            return Err(FaceError::BadFace(format!(
                "degenerate region of interest {roi:?}"
            )));
        }
        let input = sample_square(img, roi, INPUT, Border::Replicate, 1.0 / 255.0, 0.0);
        let outs = run_plan(NAME, &self.plan, [1, INPUT, INPUT, 3], input)?;
        let pts = outs
            .iter()
            .find(|(_, d)| d.len() == LANDMARKS * 3)
            .ok_or_else(|| FaceError::model(NAME, "no 1404-value landmark output"))?;
        let flag = outs
            .iter()
            .find(|(_, d)| d.len() == 1)
            .ok_or_else(|| FaceError::model(NAME, "no face-presence output"))?;
        let presence = 1.0 / (1.0 + (-flag.1[0].clamp(-100.0, 100.0)).exp());
        let n = INPUT as f32;
        let landmarks = pts
            .1
            .chunks_exact(3)
            .map(|p| {
                let [x, y] = roi.to_image(p[0] / n, p[1] / n);
                [x, y, p[2] / n * roi.side]
            })
            .collect();
        Ok(MeshResult {
            landmarks,
            presence,
            roi: *roi,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_follows_the_eye_line() {
        assert_eq!(rotation([0.0, 0.0], [10.0, 0.0]), 0.0);
        // Left eye lower in the image (y down): the ROI turns clockwise on screen, θ > 0.
        let r = rotation([0.0, 0.0], [10.0, 10.0]);
        assert!((r - std::f32::consts::FRAC_PI_4).abs() < 1e-6);
        let r = rotation([10.0, 0.0], [0.0, 0.0]);
        assert!((r + std::f32::consts::PI).abs() < 1e-6, "{r}");
    }

    #[test]
    fn roi_from_landmarks_uses_box_and_eyes() {
        let mut lm = vec![[50.0, 50.0, 0.0]; LANDMARKS];
        lm[0] = [10.0, 20.0, 0.0];
        lm[1] = [110.0, 60.0, 0.0];
        lm[33] = [30.0, 40.0, 0.0];
        lm[263] = [70.0, 40.0, 0.0];
        let r = roi_from_landmarks(&lm);
        assert_eq!((r.cx, r.cy, r.side, r.rotation), (60.0, 40.0, 150.0, 0.0));
    }
}
