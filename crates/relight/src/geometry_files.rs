//! The geometry files `relight geometry` writes for outside scripts (README, "Geometry files"):
//! the 468-point landmarks as JSON, and the per-pixel maps of §6's geometry — camera-frame
//! normals, the soft face mask, the region labels — and the fitted mesh drawn over the photo, as
//! images in the photo's upright pixels. Encoding them to files is the caller's (`save_png`,
//! `save_text`).

use crate::{Error, Geometry, LoadedPhoto, Result};

/// The files of `relight geometry`, in memory.
#[derive(Clone, Debug)]
pub struct GeometryFiles {
    /// `landmarks.json`: `{"version": 1, "image": {...}, "faces": [...]}`, readable back with a
    /// landmark file option.
    pub landmarks_json: String,
    /// `normals.png`: RGB = (n + 1)/2 of the camera-frame normal, black off the faces.
    pub normals: image::RgbImage,
    /// `mask.png`: the 8-bit soft face mask.
    pub mask: image::GrayImage,
    /// `regions.png`: region labels in the colours of `relight_face::raster::REGION_PALETTE`.
    pub regions: image::RgbImage,
    /// `overlay.png`: the mesh drawn on the photo.
    pub overlay: image::RgbImage,
}

/// The geometry files of `geometry` (faces of `photo`).
pub fn geometry_files(photo: &LoadedPhoto, geometry: &[&Geometry]) -> Result<GeometryFiles> {
    use relight_face::{landmarks_file, raster};
    let (w, h) = (photo.photo.width(), photo.photo.height());
    let faces: Vec<relight_face::Face> = geometry.iter().map(|g| g.face.clone()).collect();
    let maps: Vec<relight_face::FaceMaps> = geometry.iter().map(|g| g.maps.clone()).collect();
    let landmarks_json = landmarks_file::write_landmarks(w, h, &faces)
        .map_err(|e| Error::Invalid(format!("landmarks.json: {e}")))?;
    let mut overlay = photo.photo.to_rgb8();
    raster::draw_overlay(&mut overlay, &faces);
    Ok(GeometryFiles {
        landmarks_json,
        normals: raster::normals_rgb(w, h, &maps),
        mask: raster::mask_gray(w, h, &maps),
        regions: raster::regions_rgb(w, h, &maps),
        overlay,
    })
}
