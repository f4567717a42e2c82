//! Finding every face of a photo and its 468-point mesh: detection, mesh on the detector's ROI,
//! one refinement pass on the ROI the mesh itself gives. This produces the geometry whose
//! rasterized normals n(v) enter the paper's eq. 16 (§3, §4); no equation of the paper itself.
//!
//! Detection runs on a reduced copy of the photo (the detector input is resampled straight from
//! the photo), the mesh crop is sampled from the full-resolution photo, so a 12-megapixel photo
//! costs about what a small one does.

use image::RgbImage;

use crate::detect::{iou, merge, weighted_nms, Detection, Detector, ModelLoading, Range, NMS_IOU};
use crate::detect::{TIGHT_CROP_PADDING, TILE_GRIDS};
use crate::engine::{default_backend, Backend};
use crate::error::FaceError;
use crate::mesh::{landmark_bbox, roi_from_detection, roi_from_landmarks, MeshModel, MeshResult};
use crate::mesh::{LANDMARKS, PRESENCE_THRESHOLD};
use crate::sample::Square;
use crate::Face;

/// Two meshes whose landmark boxes overlap more than this are the same face (two detections,
/// e.g. one of each detector, that converged after refinement).
const SAME_FACE_IOU: f32 = 0.5;

/// The detectors and the face mesh, loaded once; use one `FaceFinder` for many photos.
#[derive(Debug)]
pub struct FaceFinder {
    detector: Detector,
    mesh: MeshModel,
}

impl FaceFinder {
    /// Loads and optimizes the three embedded models (no files, no configuration). The
    /// detectors and the mesh model load on two threads at once: parsing and optimizing is
    /// most of a short command's wall time.
    pub fn new() -> Result<Self, FaceError> {
        FaceFinder::load(ModelLoading::Optimized)
    }

    /// [`FaceFinder::new`] with the models prepared as `loading` says
    /// ([`ModelLoading::Quick`] for a command that analyzes one or two photos).
    pub fn load(loading: ModelLoading) -> Result<Self, FaceError> {
        FaceFinder::load_with(loading, default_backend())
    }

    /// [`FaceFinder::load`] on a given engine (else the process's [`default_backend`]). The
    /// short-range detector and the mesh load now, on two threads; the full-range detector on
    /// the first photo that needs it.
    pub fn load_with(loading: ModelLoading, backend: Backend) -> Result<Self, FaceError> {
        let detector = Detector::lazy_with(loading, backend);
        let (short, mesh) = rayon::join(
            || detector.load_short_range(),
            || MeshModel::load_with(loading, backend),
        );
        short?;
        Ok(FaceFinder {
            detector,
            mesh: mesh?,
        })
    }

    /// The BlazeFace detections of the photo, largest first (see [`Detector::detect`]).
    pub fn detect(&self, img: &RgbImage) -> Result<Vec<Detection>, FaceError> {
        self.detector.detect(img)
    }

    /// Runs the face mesh once on a given ROI, without refinement.
    pub fn mesh_in(&self, img: &RgbImage, roi: &Square) -> Result<MeshResult, FaceError> {
        self.mesh.run(img, roi)
    }

    /// Every face in the photo with its mesh, largest first. An empty vector means no face.
    ///
    /// Only the passes a photo needs run (docs/notes/face-detect.md, session 10):
    /// 1. the short-range detector on the letterboxed photo, the mesh on each detection's ROI,
    ///    and a second (refinement) mesh pass on the ROI the mesh gives only where that ROI
    ///    moved materially (`roi_moved`);
    /// 2. the full-range detector on the letterboxed photo only where it can add faces
    ///    (`needs_full_range`: nothing found, more than one face, or a face small in the
    ///    photo), merged as [`merge`] says;
    /// 3. when that yields no face, or a face that spills out of the photo, the same on the
    ///    photo padded with its replicated edge ([`TIGHT_CROP_PADDING`]), for tight crops;
    /// 4. both detectors on overlapping tiles ([`TILE_GRIDS`]) when nothing is found yet, or in a
    ///    group photo (two faces or more) for the small faces beside the large ones.
    ///
    /// `Face::bbox` is the axis-aligned box of the 468 landmarks, `Face::score` the mesh's
    /// face-presence probability on the pass kept.
    pub fn find_faces(&self, img: &RgbImage) -> Result<Vec<Face>, FaceError> {
        let mut meshed = Meshed::default();
        let short = self.detector.detect_whole(img, Range::Short)?;
        let mut faces = self.mesh_all(img, merge(short.clone(), Vec::new()), &mut meshed)?;
        if needs_full_range(&faces, img) {
            let full = self.detector.detect_whole(img, Range::Full)?;
            if !full.is_empty() {
                faces = self.mesh_all(img, merge(short, full), &mut meshed)?;
            }
        }
        // A tight crop: nothing found, only detections the mesh rejects, or a mesh that spills
        // far out of the photo (on crops that the face fills, the detector sees no context and
        // its box comes out too large, which blows the mesh up). Pad with the replicated edge
        // and retry; keep the padded result when it sits better inside the photo.
        for &pad in TIGHT_CROP_PADDING {
            let now = largest_inside_share(&faces, img);
            if !faces.is_empty() && now >= TIGHT_CROP_INSIDE {
                break;
            }
            let dets = self.detector.detect_padded(img, pad)?;
            let padded = self.mesh_all(img, dets, &mut meshed)?;
            if !padded.is_empty() && (faces.is_empty() || largest_inside_share(&padded, img) > now)
            {
                faces = padded;
            }
        }
        // Still nothing, or a group: the faces may be too small for the whole-photo inputs (a
        // person standing in a room, people behind the front row); look again in overlapping
        // tiles. Tile detections over a face already found are not meshed again.
        if faces.is_empty() || faces.len() >= GROUP {
            let mut dets = Vec::new();
            for &grid in TILE_GRIDS {
                dets.extend(self.detector.detect_tiled(img, grid)?);
            }
            let dets = merge(weighted_nms(dets, NMS_IOU), Vec::new());
            if faces.is_empty() {
                faces = self.mesh_all(img, dets, &mut meshed)?;
            } else {
                let new: Vec<Detection> = dets
                    .into_iter()
                    .filter(|d| faces.iter().all(|f| iou(&f.bbox, &d.bbox) <= NMS_IOU))
                    .collect();
                let mut more = self.mesh_all(img, new, &mut meshed)?;
                more.retain(|m| faces.iter().all(|f| iou(&f.bbox, &m.bbox) <= SAME_FACE_IOU));
                faces.extend(more);
                faces = drop_faces_inside_faces(faces);
            }
        }
        faces.sort_by(|a, b| (b.bbox[2] * b.bbox[3]).total_cmp(&(a.bbox[2] * a.bbox[3])));
        Ok(faces)
    }

    /// Mesh (+ refinement where needed) for each detection; drops those the mesh rejects and
    /// duplicates. Detections meshed before in the same search are taken from `meshed`.
    fn mesh_all(
        &self,
        img: &RgbImage,
        dets: Vec<Detection>,
        meshed: &mut Meshed,
    ) -> Result<Vec<Face>, FaceError> {
        let mut faces: Vec<Face> = Vec::new();
        for det in dets {
            let Some(face) = meshed.get_or_try(&det, |d| self.mesh_detection(img, d))? else {
                continue;
            };
            if faces
                .iter()
                .all(|f| iou(&f.bbox, &face.bbox) <= SAME_FACE_IOU)
            {
                faces.push(face);
            }
        }
        Ok(drop_faces_inside_faces(faces))
    }

    /// The mesh of one detection: the pass on the detector's ROI, and a refinement pass on the
    /// ROI that mesh gives when it moved materially ([`roi_moved`]). `None` when the mesh sees
    /// no face.
    fn mesh_detection(&self, img: &RgbImage, det: &Detection) -> Result<Option<Face>, FaceError> {
        let roi = roi_from_detection(det);
        let first = self.mesh.run(img, &roi)?;
        if first.presence < PRESENCE_THRESHOLD {
            return Ok(None);
        }
        let next = roi_from_landmarks(&first.landmarks);
        if !roi_moved(&roi, &next) {
            return Ok(Some(to_face(first)));
        }
        let refined = self.mesh.run(img, &next)?;
        // Refinement can only lose a face at the edge of the photo; then keep the first pass.
        let best = if refined.presence >= PRESENCE_THRESHOLD {
            refined
        } else {
            first
        };
        Ok(Some(to_face(best)))
    }

    /// Re-fits the mesh on the ROI that `prev` gives (refinement, or tracking from one video
    /// frame or a photo in the same pose to the next). Fails with [`FaceError::NoFaceInRoi`]
    /// when the model sees no face there.
    pub fn mesh_from_landmarks(&self, img: &RgbImage, prev: &Face) -> Result<Face, FaceError> {
        if prev.landmarks.len() != LANDMARKS {
            return Err(FaceError::BadFace(format!(
                "{} landmarks, expected {LANDMARKS}",
                prev.landmarks.len()
            )));
        }
        if prev.landmarks.iter().flatten().any(|v| !v.is_finite()) {
            return Err(FaceError::BadFace(
                "a landmark is not a finite number".into(),
            ));
        }
        let r = self.mesh.run(img, &roi_from_landmarks(&prev.landmarks))?;
        if r.presence < PRESENCE_THRESHOLD {
            return Err(FaceError::NoFaceInRoi(r.presence));
        }
        Ok(to_face(r))
    }
}

/// The meshes of the detections one search has meshed already (a detection comes back in a
/// later pass's merge: the short-range faces when the full-range detector runs too).
#[derive(Default)]
struct Meshed(Vec<(Detection, Option<Face>)>);

impl Meshed {
    fn get_or_try(
        &mut self,
        det: &Detection,
        mesh: impl FnOnce(&Detection) -> Result<Option<Face>, FaceError>,
    ) -> Result<Option<Face>, FaceError> {
        if let Some((_, f)) = self.0.iter().find(|(d, _)| d == det) {
            return Ok(f.clone());
        }
        let f = mesh(det)?;
        self.0.push((det.clone(), f.clone()));
        Ok(f)
    }
}

/// From this many faces on, a photo is a group photo: the tiles look for smaller faces beside
/// the ones found.
const GROUP: usize = 2;

/// A face found on the whole photo whose longer side is below this share of the photo's longer
/// side makes the photo a scene, where the full-range detector (made for faces up to 5 m away)
/// may find people the short-range one cannot see. Measured (session 10): the short-range faces
/// of the shared portraits are 0.14–0.53 of the photo (landmark boxes 0.19–0.79), and the
/// full-range detector found a face beside none of them.
const SCENE_FACE: f32 = 0.2;

/// Whether the full-range detector can add faces to those the short-range one gave: nothing
/// found, a group photo (more people may be farther away), or a face small in the photo.
fn needs_full_range(faces: &[Face], img: &RgbImage) -> bool {
    let longer = img.width().max(img.height()) as f32;
    faces.is_empty()
        || faces.len() >= GROUP
        || faces
            .iter()
            .all(|f| f.bbox[2].max(f.bbox[3]) < SCENE_FACE * longer)
}

/// Above this shift of its centre (a share of the first ROI's side), change of its side (ratio's
/// logarithm) or turn (radians), the ROI the first mesh gives is a different crop and the mesh
/// is run again on it. Measured (session 10): the frontal Yale B crops, where the refinement is
/// worth 0.4 dB (session 4), move by 0.024–0.057 and change side by 0.06–0.18; the portraits
/// whose detector ROI is already right (astronaut, obama, biden, kodim04, kodim15) move by at
/// most 0.047, change side by at most 0.036 and turn by at most 0.09.
const ROI_MOVE: (f32, f32, f32) = (0.05, 0.05, 0.1);

/// Whether the ROI `next` (from the first pass's landmarks) differs materially from `first`
/// (the detector's): see [`ROI_MOVE`].
fn roi_moved(first: &Square, next: &Square) -> bool {
    use std::f32::consts::PI;
    let shift = (next.cx - first.cx).hypot(next.cy - first.cy) / first.side;
    let size = (next.side / first.side).ln().abs();
    let mut turn = (next.rotation - first.rotation).abs() % (2.0 * PI);
    if turn > PI {
        turn = 2.0 * PI - turn;
    }
    !(shift <= ROI_MOVE.0 && size <= ROI_MOVE.1 && turn <= ROI_MOVE.2)
}

fn to_face(r: MeshResult) -> Face {
    Face {
        bbox: landmark_bbox(&r.landmarks),
        score: r.presence,
        landmarks: r.landmarks,
    }
}

/// Below this share of the largest face's landmarks inside the photo, [`FaceFinder::find_faces`]
/// also tries the padded photo (a tight crop).
const TIGHT_CROP_INSIDE: f32 = 0.95;

/// Share of a face's box that a box at least as large covers above which the smaller one is
/// taken for a false detection on a feature of the larger face (a real face cannot lie mostly
/// inside another's box). Measured: yaleB06's frontal crop got a second 57×67 px mesh on the
/// subject's eye, entirely inside the 197×233 px face.
const INSIDE_ANOTHER_FACE: f32 = 0.5;

/// Drops every face whose box lies mostly ([`INSIDE_ANOTHER_FACE`]) inside the box of a larger
/// face that is kept.
fn drop_faces_inside_faces(mut faces: Vec<Face>) -> Vec<Face> {
    let area = |b: &[f32; 4]| b[2].max(0.0) * b[3].max(0.0);
    faces.sort_by(|a, b| area(&b.bbox).total_cmp(&area(&a.bbox)));
    let mut kept: Vec<Face> = Vec::with_capacity(faces.len());
    for f in faces {
        let b = f.bbox;
        let inside = kept.iter().any(|k| {
            let k = k.bbox;
            let ix = (b[0] + b[2]).min(k[0] + k[2]) - b[0].max(k[0]);
            let iy = (b[1] + b[3]).min(k[1] + k[3]) - b[1].max(k[1]);
            ix > 0.0 && iy > 0.0 && ix * iy > INSIDE_ANOTHER_FACE * area(&b)
        });
        if !inside {
            kept.push(f);
        }
    }
    kept
}

/// Share of the largest face's 468 landmarks that fall inside the photo (0 without faces).
fn largest_inside_share(faces: &[Face], img: &RgbImage) -> f32 {
    let Some(f) = faces
        .iter()
        .max_by(|a, b| (a.bbox[2] * a.bbox[3]).total_cmp(&(b.bbox[2] * b.bbox[3])))
    else {
        return 0.0;
    };
    let (w, h) = (img.width() as f32, img.height() as f32);
    let inside = f
        .landmarks
        .iter()
        .filter(|p| p[0] >= 0.0 && p[0] < w && p[1] >= 0.0 && p[1] < h)
        .count();
    inside as f32 / f.landmarks.len().max(1) as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    fn face(bbox: [f32; 4]) -> Face {
        Face {
            bbox,
            score: 0.9,
            landmarks: Vec::new(),
        }
    }

    #[test]
    fn a_face_inside_a_larger_face_is_dropped_and_neighbours_are_kept() {
        let big = face([0.0, 0.0, 200.0, 230.0]);
        let on_its_eye = face([8.0, 30.0, 57.0, 67.0]);
        let neighbour = face([180.0, 10.0, 150.0, 170.0]); // overlaps the big box by 20 px
        let far = face([400.0, 0.0, 40.0, 40.0]);
        let kept = drop_faces_inside_faces(vec![
            on_its_eye,
            neighbour.clone(),
            far.clone(),
            big.clone(),
        ]);
        assert_eq!(kept, vec![big, neighbour, far]);
    }
}
