//! BlazeFace face detection (MediaPipe's short-range and full-range detectors), run with
//! tract-onnx. This finds where faces are, the start of the face-geometry stage that gives the
//! paper its per-pixel normals (§3, the n(v) of eq. 1–2 and 16); no equation of the paper itself.
//!
//! Processing follows MediaPipe's graphs exactly (see `docs/notes/face-detect.md`): the whole photo
//! letterboxed into a square (padding value −1), SSD anchors, box/keypoint decoding relative to
//! the anchors, sigmoid scores, and weighted non-maximum suppression at IoU 0.3. The short-range
//! model sees faces that fill a good part of the photo; the full-range one small and distant
//! faces; [`Detector::detect`] runs both and merges them. A face that fills the frame edge to edge
//! (a tight crop) is too big for either, so when nothing is found the photo is padded with its own
//! replicated edge and searched again.

use crate::engine::{default_backend, LazyPlan};
pub use crate::engine::{Backend, ModelLoading};
use crate::error::FaceError;
use crate::sample::{sample_square, Border, Square};
use image::RgbImage;

static SHORT_RANGE_ONNX: &[u8] =
    include_bytes!("../../../models/mediapipe/face_detection_short_range.onnx");
static FULL_RANGE_ONNX: &[u8] =
    include_bytes!("../../../models/mediapipe/face_detection_full_range.onnx");

/// IoU above which two detections are the same face (MediaPipe's `min_suppression_threshold`).
pub const NMS_IOU: f32 = 0.3;

/// One detected face, in image pixels of the photo given to [`Detector::detect`].
#[derive(Clone, Debug, PartialEq)]
pub struct Detection {
    /// [x, y, w, h]: the face box (forehead to chin, ear to ear roughly).
    pub bbox: [f32; 4],
    /// Detector confidence in [0, 1].
    pub score: f32,
    /// Six keypoints [x, y]: 0 the subject's right eye (image left), 1 left eye, 2 nose tip,
    /// 3 mouth centre, 4 right ear tragion, 5 left ear tragion.
    pub keypoints: [[f32; 2]; 6],
}

/// Geometry and thresholds of one BlazeFace variant.
struct Variant {
    name: &'static str,
    size: usize,
    score_threshold: f32,
    anchors: Vec<[f32; 2]>,
}

/// SSD anchor centres (fixed anchor size: all anchors are 1×1, only the centre matters),
/// MediaPipe's `SsdAnchorsCalculator`: layers of equal stride are grouped, and per grouped layer
/// the order is row, column, anchor.
fn anchors(size: usize, strides: &[usize], per_layer: usize) -> Vec<[f32; 2]> {
    let mut out = Vec::new();
    let mut l = 0;
    while l < strides.len() {
        let stride = strides[l];
        let mut count = 0;
        while l < strides.len() && strides[l] == stride {
            count += per_layer;
            l += 1;
        }
        let fm = size.div_ceil(stride);
        for y in 0..fm {
            for x in 0..fm {
                let c = [(x as f32 + 0.5) / fm as f32, (y as f32 + 0.5) / fm as f32];
                out.extend(std::iter::repeat_n(c, count));
            }
        }
    }
    out
}

impl Variant {
    fn short_range() -> Self {
        // 4 layers, strides 8, 16, 16, 16, two anchors each (aspect 1 and the interpolated one).
        let anchors = anchors(128, &[8, 16, 16, 16], 2);
        Variant {
            name: "face_detection_short_range",
            size: 128,
            score_threshold: 0.5,
            anchors,
        }
    }
    fn full_range() -> Self {
        // One layer of stride 4, one anchor per cell.
        let anchors = anchors(192, &[4], 1);
        Variant {
            name: "face_detection_full_range",
            size: 192,
            score_threshold: 0.6,
            anchors,
        }
    }
}

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x.clamp(-100.0, 100.0)).exp())
}

/// Intersection over union of two [x, y, w, h] boxes.
pub fn iou(a: &[f32; 4], b: &[f32; 4]) -> f32 {
    let ix = (a[0] + a[2]).min(b[0] + b[2]) - a[0].max(b[0]);
    let iy = (a[1] + a[3]).min(b[1] + b[3]) - a[1].max(b[1]);
    if ix <= 0.0 || iy <= 0.0 {
        return 0.0;
    }
    let inter = ix * iy;
    let union = a[2] * a[3] + b[2] * b[3] - inter;
    if union > 0.0 {
        inter / union
    } else {
        0.0
    }
}

/// MediaPipe's weighted non-maximum suppression: the best remaining detection and all that
/// overlap it by more than `threshold` form a cluster; its box and keypoints are the
/// score-weighted mean of the cluster, its score the best one's.
pub fn weighted_nms(mut dets: Vec<Detection>, threshold: f32) -> Vec<Detection> {
    dets.sort_by(|a, b| b.score.total_cmp(&a.score));
    let mut out = Vec::new();
    while !dets.is_empty() {
        let top = dets[0].clone();
        let (cluster, rest): (Vec<_>, Vec<_>) = dets
            .into_iter()
            .partition(|d| iou(&d.bbox, &top.bbox) > threshold);
        dets = rest;
        let total: f32 = cluster.iter().map(|d| d.score).sum();
        let mut merged = Detection {
            bbox: [0.0; 4],
            score: top.score,
            keypoints: [[0.0; 2]; 6],
        };
        // Average corners (not x, y, w, h) as MediaPipe does (xmin, ymin, xmax, ymax).
        let mut corners = [0.0f32; 4];
        for d in &cluster {
            let wgt = d.score / total;
            corners[0] += wgt * d.bbox[0];
            corners[1] += wgt * d.bbox[1];
            corners[2] += wgt * (d.bbox[0] + d.bbox[2]);
            corners[3] += wgt * (d.bbox[1] + d.bbox[3]);
            for (m, k) in merged.keypoints.iter_mut().zip(&d.keypoints) {
                m[0] += wgt * k[0];
                m[1] += wgt * k[1];
            }
        }
        merged.bbox = [
            corners[0],
            corners[1],
            corners[2] - corners[0],
            corners[3] - corners[1],
        ];
        out.push(merged);
    }
    out
}

/// Decodes raw model outputs into detections in the unit square of the model input.
fn decode(v: &Variant, regressors: &[f32], logits: &[f32]) -> Vec<Detection> {
    let s = v.size as f32;
    let mut dets = Vec::new();
    for (i, a) in v.anchors.iter().enumerate() {
        let score = sigmoid(logits[i]);
        if score < v.score_threshold {
            continue;
        }
        let r = &regressors[i * 16..i * 16 + 16];
        let (cx, cy) = (r[0] / s + a[0], r[1] / s + a[1]);
        let (w, h) = (r[2] / s, r[3] / s);
        let mut keypoints = [[0.0; 2]; 6];
        for (k, kp) in keypoints.iter_mut().enumerate() {
            *kp = [r[4 + 2 * k] / s + a[0], r[5 + 2 * k] / s + a[1]];
        }
        dets.push(Detection {
            bbox: [cx - w / 2.0, cy - h / 2.0, w, h],
            score,
            keypoints,
        });
    }
    weighted_nms(dets, NMS_IOU)
}

/// Maps a detection from the unit square of `square` (axis-aligned) to image pixels.
fn to_image(d: &Detection, square: &Square) -> Detection {
    let p = |u: f32, v: f32| square.to_image(u, v);
    let a = p(d.bbox[0], d.bbox[1]);
    let mut keypoints = [[0.0; 2]; 6];
    for (o, k) in keypoints.iter_mut().zip(&d.keypoints) {
        *o = p(k[0], k[1]);
    }
    let s = square.side;
    Detection {
        bbox: [a[0], a[1], d.bbox[2] * s, d.bbox[3] * s],
        score: d.score,
        keypoints,
    }
}

/// Both BlazeFace detectors. The short-range model loads with the detector, the full-range one
/// (the slower to load and to run) on the first photo that needs it.
pub struct Detector {
    short: (Variant, LazyPlan),
    full: (Variant, LazyPlan),
}

impl std::fmt::Debug for Detector {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Detector { short_range, full_range }")
    }
}

/// Which detector(s) to run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Range {
    /// Faces that fill a good part of the photo (within about 2 m of the camera).
    Short,
    /// Small and distant faces (up to about 5 m).
    Full,
    /// Both, merged: every face, large and small.
    Both,
}

impl Detector {
    /// Loads and optimizes the short-range detector ([`ModelLoading::Optimized`]); the
    /// full-range one loads on first use.
    pub fn new() -> Result<Self, FaceError> {
        Detector::load(ModelLoading::Optimized)
    }

    /// Loads the short-range detector now and prepares the full-range one to load on first use,
    /// both as `loading` says.
    pub fn load(loading: ModelLoading) -> Result<Self, FaceError> {
        let d = Detector::lazy(loading);
        d.short.1.load()?;
        Ok(d)
    }

    /// Both detectors, each loaded on its first use (nothing is parsed here), on the engine
    /// [`default_backend`] gives.
    pub fn lazy(loading: ModelLoading) -> Self {
        Detector::lazy_with(loading, default_backend())
    }

    /// Both detectors, each loaded on its first use, on `backend`.
    pub fn lazy_with(loading: ModelLoading, backend: Backend) -> Self {
        let short = Variant::short_range();
        let full = Variant::full_range();
        let (s, f) = (short.name, full.name);
        let sp = LazyPlan::new(s, SHORT_RANGE_ONNX, [1, 128, 128, 3], loading, backend);
        let fp = LazyPlan::new(f, FULL_RANGE_ONNX, [1, 192, 192, 3], loading, backend);
        Detector {
            short: (short, sp),
            full: (full, fp),
        }
    }

    /// Loads the short-range detector now (if not yet): to fail early, or to time loading.
    pub fn load_short_range(&self) -> Result<(), FaceError> {
        self.short.1.load().map(|_| ())
    }

    /// Loads the full-range detector now (if not yet).
    pub fn load_full_range(&self) -> Result<(), FaceError> {
        self.full.1.load().map(|_| ())
    }

    /// Whether the full-range detector has been loaded (a photo needed it, or
    /// [`Detector::load_full_range`]).
    pub fn full_range_loaded(&self) -> bool {
        self.full.1.is_loaded()
    }

    /// Runs one detector on one square of the photo; detections in image pixels.
    pub fn detect_in(
        &self,
        img: &RgbImage,
        square: &Square,
        border: Border,
        range: Range,
    ) -> Result<Vec<Detection>, FaceError> {
        let mut all = Vec::new();
        let variants: Vec<&(Variant, LazyPlan)> = match range {
            Range::Short => vec![&self.short],
            Range::Full => vec![&self.full],
            Range::Both => vec![&self.short, &self.full],
        };
        for (v, plan) in variants.into_iter().map(|p| (&p.0, &p.1)) {
            let n = v.size;
            let input = sample_square(img, square, n, border, 1.0 / 127.5, -1.0);
            debug_assert_eq!(plan.name(), v.name);
            let outs = plan.run(input)?;
            let count = v.anchors.len();
            let find = |last: usize| {
                outs.iter()
                    .find(|(s, d)| s.last() == Some(&last) && d.len() == count * last)
                    .map(|(_, d)| d.as_slice())
                    .ok_or_else(|| FaceError::model(v.name, "unexpected output shapes"))
            };
            let (reg, cls) = (find(16)?, find(1)?);
            all.extend(decode(v, reg, cls).iter().map(|d| to_image(d, square)));
        }
        Ok(all)
    }

    /// Finds the faces of the photo as it is, largest first: the photo letterboxed into a
    /// square (padding −1, MediaPipe's `BORDER_ZERO`), both detectors, merged by [`merge`].
    pub fn detect_letterboxed(&self, img: &RgbImage) -> Result<Vec<Detection>, FaceError> {
        let short = self.detect_whole(img, Range::Short)?;
        let full = self.detect_whole(img, Range::Full)?;
        Ok(merge(short, full))
    }

    /// One detector (or both, unmerged) on the whole photo letterboxed into a square (padding
    /// −1, MediaPipe's `BORDER_ZERO`); detections in image pixels, in no particular order.
    pub fn detect_whole(&self, img: &RgbImage, range: Range) -> Result<Vec<Detection>, FaceError> {
        let base = base_square(img)?;
        self.detect_in(img, &base, Border::Constant(0.0), range)
    }

    /// Finds the faces of a tight crop: the photo padded with its own replicated edge to `pad`
    /// times its longer side (the square is sampled with clamped coordinates, nothing is
    /// copied), short-range detector. A face that fills the frame is too large for the
    /// detectors; padding brings it down to the size they were trained on.
    pub fn detect_padded(&self, img: &RgbImage, pad: f32) -> Result<Vec<Detection>, FaceError> {
        let base = base_square(img)?;
        let sq = Square {
            side: base.side * pad,
            ..base
        };
        Ok(merge(
            self.detect_in(img, &sq, Border::Replicate, Range::Short)?,
            Vec::new(),
        ))
    }

    /// Finds every face in the photo, largest first: [`Detector::detect_letterboxed`], and if
    /// that finds nothing, [`Detector::detect_padded`] at each of [`TIGHT_CROP_PADDING`].
    pub fn detect(&self, img: &RgbImage) -> Result<Vec<Detection>, FaceError> {
        let mut dets = self.detect_letterboxed(img)?;
        for &pad in TIGHT_CROP_PADDING {
            if !dets.is_empty() {
                break;
            }
            dets = self.detect_padded(img, pad)?;
        }
        Ok(dets)
    }
}

/// Grids tried by [`Detector::detect_tiled`]: 2×2 and 3×3 overlapping squares.
pub const TILE_GRIDS: &[usize] = &[2, 3];

impl Detector {
    /// Finds small faces: both detectors on a `grid × grid` set of overlapping squares, each
    /// `1.5 / grid` of the photo's longer side (so neighbours overlap by a third and a face on a
    /// seam is whole in one of them), merged across tiles by weighted NMS. A face of 90 pixels
    /// in a 1000-pixel photo is 11 pixels in the whole-photo 128² input, below what the models
    /// were trained on; in a 2×2 tile it is twice that.
    pub fn detect_tiled(&self, img: &RgbImage, grid: usize) -> Result<Vec<Detection>, FaceError> {
        let base = base_square(img)?;
        let grid = grid.max(1);
        let side = base.side * 1.5 / grid as f32;
        let (w, h) = (img.width() as f32, img.height() as f32);
        let centres = |len: f32| -> Vec<f32> {
            // Tile centres spread so the outer tiles touch the photo's edges.
            let half = (side / 2.0).min(len / 2.0);
            (0..grid)
                .map(|i| {
                    if grid == 1 {
                        len / 2.0
                    } else {
                        half + (len - 2.0 * half) * i as f32 / (grid - 1) as f32
                    }
                })
                .collect()
        };
        let mut all = Vec::new();
        for &cy in &centres(h) {
            for &cx in &centres(w) {
                let sq = Square {
                    cx,
                    cy,
                    side,
                    rotation: 0.0,
                };
                all.extend(self.detect_in(img, &sq, Border::Constant(0.0), Range::Both)?);
            }
        }
        Ok(merge(weighted_nms(all, NMS_IOU), Vec::new()))
    }
}

/// Paddings (multiples of the photo's longer side) tried when a photo seems to hold no face.
pub const TIGHT_CROP_PADDING: &[f32] = &[2.0, 3.0];

/// The square the whole photo is letterboxed into; refuses an empty image.
fn base_square(img: &RgbImage) -> Result<Square, FaceError> {
    let (w, h) = (img.width() as f32, img.height() as f32);
    if img.width() == 0 || img.height() == 0 {
        return Err(FaceError::BadImage {
            width: img.width(),
            height: img.height(),
            reason: "no pixels",
        });
    }
    Ok(Square {
        cx: w / 2.0,
        cy: h / 2.0,
        side: w.max(h),
        rotation: 0.0,
    })
}

/// Merges the detections of the two models: every short-range one is kept (it is the detector
/// MediaPipe's face mesh itself uses, so its box gives the reference crop), and a full-range one
/// only where it overlaps none of them by more than [`NMS_IOU`]. Sorted largest first.
pub fn merge(primary: Vec<Detection>, secondary: Vec<Detection>) -> Vec<Detection> {
    let mut kept = primary;
    let mut secondary = secondary;
    secondary.sort_by(|a, b| b.score.total_cmp(&a.score));
    for d in secondary {
        if kept.iter().all(|k| iou(&k.bbox, &d.bbox) <= NMS_IOU) {
            kept.push(d);
        }
    }
    kept.sort_by(|a, b| (b.bbox[2] * b.bbox[3]).total_cmp(&(a.bbox[2] * a.bbox[3])));
    kept
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn anchor_counts_and_order() {
        let s = Variant::short_range();
        assert_eq!(s.anchors.len(), 896);
        assert_eq!(s.anchors[0], [0.5 / 16.0, 0.5 / 16.0]);
        assert_eq!(s.anchors[1], s.anchors[0]);
        assert_eq!(s.anchors[2], [1.5 / 16.0, 0.5 / 16.0]);
        assert_eq!(s.anchors[512], [0.5 / 8.0, 0.5 / 8.0]);
        assert_eq!(s.anchors[517], s.anchors[512]);
        assert_eq!(s.anchors[518], [1.5 / 8.0, 0.5 / 8.0]);
        let f = Variant::full_range();
        assert_eq!(f.anchors.len(), 2304);
        assert_eq!(f.anchors[48], [0.5 / 48.0, 1.5 / 48.0]);
    }

    #[test]
    fn weighted_nms_averages_cluster() {
        let d = |x: f32, s: f32| Detection {
            bbox: [x, 0.0, 10.0, 10.0],
            score: s,
            keypoints: [[x, 0.0]; 6],
        };
        let out = weighted_nms(vec![d(0.0, 0.9), d(1.0, 0.3), d(50.0, 0.6)], 0.3);
        assert_eq!(out.len(), 2);
        assert_eq!(out[0].score, 0.9);
        assert!((out[0].bbox[0] - 0.25).abs() < 1e-5);
        assert!((out[0].keypoints[3][0] - 0.25).abs() < 1e-5);
        assert_eq!(out[1].bbox[0], 50.0);
    }

    #[test]
    fn iou_basic() {
        assert_eq!(iou(&[0.0, 0.0, 2.0, 2.0], &[2.0, 0.0, 2.0, 2.0]), 0.0);
        assert!((iou(&[0.0, 0.0, 2.0, 2.0], &[1.0, 0.0, 2.0, 2.0]) - 1.0 / 3.0).abs() < 1e-6);
    }
}
