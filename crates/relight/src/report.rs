//! The JSON reports that outside scripts read (`relight estimate`): field names are part of the
//! interface, keep them stable. The numbers are those of the estimate (eq. 16): coefficients in the
//! project's order and units, the robust residual, the pixels used, the dominant light direction
//! and the back assumption of §6.

use serde::Serialize;

use crate::{FaceAnalysis, LoadedPhoto};

/// `{"photo", "width", "height", "transfer", "faces": [...]}`.
#[derive(Clone, Debug, Serialize)]
pub struct EstimateReport {
    /// The photo's name.
    pub photo: String,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// "srgb", "gamma G" or "linear".
    pub transfer: String,
    /// How many faces the photo has.
    pub faces_found: usize,
    /// One entry per analyzed face.
    pub faces: Vec<FaceReport>,
}

/// One face of an [`EstimateReport`].
#[derive(Clone, Debug, Serialize)]
pub struct FaceReport {
    /// The face's number (as `--face N` counts).
    pub index: usize,
    /// `[x, y, w, h]` in image pixels.
    pub bbox: [f32; 4],
    /// Detection / presence score.
    pub score: f32,
    /// The radiance environment map: 9 × `[r, g, b]`.
    pub sh: [[f32; 3]; 9],
    /// Pixels with a positive final weight.
    pub pixels: usize,
    /// Robust RMS residual (linear units).
    pub residual: f32,
    /// Unit direction the light mostly comes from (camera frame).
    pub light_direction: [f32; 3],
    /// The §6 assumption applied: "symmetric", "dark", "none" or "light".
    pub back: String,
    /// Share of the face's skin pixels the robust fit left out or nearly out (weight < 0.05):
    /// highlights, cast shadows, beard, glasses, or pixels too dark or saturated. (A relighting
    /// command finds its own §5.1 outliers for the new light, starting from these weights;
    /// `--save-outliers` writes them.)
    pub outlier_share: f32,
}

/// The report of `relight estimate`.
pub fn estimate_json(photo: &LoadedPhoto, faces: &[FaceAnalysis]) -> EstimateReport {
    EstimateReport {
        photo: photo.name(),
        width: photo.photo.width(),
        height: photo.photo.height(),
        transfer: match photo.transfer {
            relight_photo::Transfer::Srgb => "srgb".to_string(),
            relight_photo::Transfer::Gamma(g) => format!("gamma {g}"),
            relight_photo::Transfer::Linear => "linear".to_string(),
        },
        faces_found: faces.first().map_or(0, |f| f.faces_found),
        faces: faces.iter().map(face_report).collect(),
    }
}

fn face_report(f: &FaceAnalysis) -> FaceReport {
    let e = &f.estimate;
    let (mut skin, mut out) = (0usize, 0usize);
    for (i, &w) in e.weights.iter().enumerate() {
        if f.maps.region[i] == relight_face::Region::Skin as u8 && f.maps.mask[i] >= 0.5 {
            skin += 1;
            if w < 0.05 {
                out += 1;
            }
        }
    }
    FaceReport {
        index: f.index,
        bbox: f.face.bbox,
        score: f.face.score,
        sh: e.sh.0,
        pixels: e.pixels,
        residual: e.residual,
        light_direction: e.light_direction,
        back: e.back.name().to_string(),
        outlier_share: if skin > 0 {
            out as f32 / skin as f32
        } else {
            0.0
        },
    }
}
