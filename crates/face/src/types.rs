//! Types shared by every part of the face-geometry stage.

/// One face found in (or fitted to) a photo. Coordinates are full-resolution image pixels of the
/// upright (EXIF-oriented) photo, x to the right, y down; `z` is depth in pixels on the same scale,
/// smaller is closer to the camera, mean about 0 (MediaPipe's convention).
#[derive(Clone, Debug, PartialEq)]
pub struct Face {
    /// [x, y, w, h] in image pixels.
    pub bbox: [f32; 4],
    /// Detection / presence score in [0, 1] (1.0 for user-given landmarks).
    pub score: f32,
    /// 468 points [x, y, z] in MediaPipe's landmark order.
    pub landmarks: Vec<[f32; 3]>,
}

/// An axis-aligned pixel rectangle of the photo: the maps of one face cover only this window.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Window {
    /// Left column in the photo.
    pub x0: u32,
    /// Top row in the photo.
    pub y0: u32,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
}

/// What part of the face a pixel shows.
#[repr(u8)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Region {
    /// Not on the face mesh.
    #[default]
    Outside = 0,
    /// Skin: the pixels estimation uses.
    Skin = 1,
    /// Eyes (inside the eye contours).
    Eyes = 2,
    /// Eyebrows.
    Brows = 3,
    /// Lips.
    Lips = 4,
    /// Nostrils.
    Nostrils = 5,
}

/// Per-pixel geometry of one face, rasterized over `window` (row-major, `window.width * window.height`).
#[derive(Clone, Debug, Default)]
pub struct FaceMaps {
    /// Where in the photo these maps lie.
    pub window: Window,
    /// Unit normals in the camera frame (x right, y up, z toward the viewer); [0, 0, 0] outside the mesh.
    pub normals: Vec<[f32; 3]>,
    /// Depth in pixels (smaller is closer); 0 outside.
    pub depth: Vec<f32>,
    /// Soft face mask in [0, 1] (feathered edge), used to blend the relit face into the photo.
    pub mask: Vec<f32>,
    /// [`Region`] of each pixel, as `u8`.
    pub region: Vec<u8>,
}
