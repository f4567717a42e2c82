//! Photos in and out of the library API, through `relight-photo` (the project's one IO place for
//! images): the photo with its linear pixels (the paper's §6 "mapping from the image pixels to a
//! radiometrically linear space"), and the relit photo saved like its input. Also the adapters
//! to the geometry stage (landmark files, rasterization).

use std::io::Write as _;
use std::path::Path;

use relight_face::{Face, FaceMaps};
use relight_photo::{BitDepth, Limits, LinearImage, Photo, SaveOptions, ToLinear, Transfer};

use crate::{Error, LandmarkInput, Relit, Result};

/// A decoded photo and its linear pixels.
#[derive(Clone, Debug)]
pub struct LoadedPhoto {
    /// The photo as decoded (upright, its own layout, ICC and EXIF).
    pub photo: Photo,
    /// How its values were turned into linear intensity (and will be turned back).
    pub transfer: Transfer,
    /// Linear RGB, 1.0 = the photo's white.
    pub linear: LinearImage,
}

impl LoadedPhoto {
    /// Loads a file with the default [`Limits`]; `transfer` `None` = sRGB for 8-bit photos,
    /// linear for 16-bit and float ones.
    pub fn load(path: &Path, transfer: Option<Transfer>) -> Result<LoadedPhoto> {
        let photo =
            crate::profile::stage("decode", || relight_photo::load(path, &Limits::default()))?;
        Ok(LoadedPhoto::from_photo(photo, transfer))
    }

    /// Decodes bytes (an upload) with `limits`.
    pub fn decode(
        bytes: &[u8],
        limits: &Limits,
        transfer: Option<Transfer>,
    ) -> Result<LoadedPhoto> {
        let photo = relight_photo::decode(bytes, limits)?;
        Ok(LoadedPhoto::from_photo(photo, transfer))
    }

    /// Converts an already decoded photo.
    pub fn from_photo(photo: Photo, transfer: Option<Transfer>) -> LoadedPhoto {
        let transfer = transfer.unwrap_or_else(|| Transfer::default_for(&photo));
        let linear = crate::profile::stage("to linear", || photo.to_linear(transfer));
        LoadedPhoto {
            photo,
            transfer,
            linear,
        }
    }

    /// The photo's name for messages (its path, or "input bytes").
    pub fn name(&self) -> String {
        self.photo.name()
    }

    /// The file it came from, if any.
    pub fn path(&self) -> Option<&Path> {
        self.photo.path.as_deref()
    }

    /// The relit photo encoded back into this photo's layout (bit depth, grey, alpha): only the
    /// faces' windows are converted from linear; every other pixel is the input's, bit for bit.
    pub fn encode(&self, relit: &crate::Relit) -> Result<relight_photo::DynamicImage> {
        let rects: Vec<[u32; 4]> = relit
            .faces
            .iter()
            .map(|f| [f.window.x0, f.window.y0, f.window.width, f.window.height])
            .collect();
        Ok(self
            .photo
            .image_from_linear_in(&relit.image, self.transfer, &rects)?)
    }
}

/// A decoded photo converted to linear light over its faces' windows only: what a first look at
/// a large photo needs ([`crate::Relighter::first_look`]: the faces and their estimates), without
/// waiting for the conversion of every pixel (150 MB of floats at 12 MP).
/// [`PartialPhoto::to_loaded`] converts it whole; [`PartialPhoto::linear_span`] converts any
/// pixels on demand (a preview), with the values [`LoadedPhoto::linear`] has.
pub struct PartialPhoto {
    photo: Photo,
    transfer: Transfer,
    /// `LoadedPhoto::linear`'s pixels inside the faces' windows, 0 elsewhere.
    linear: LinearImage,
    conv: ToLinear,
}

impl PartialPhoto {
    /// `loaded`, whose linear pixels are valid inside the faces' windows only.
    pub(crate) fn from_windowed(loaded: LoadedPhoto) -> PartialPhoto {
        PartialPhoto {
            conv: ToLinear::new(&loaded.photo, loaded.transfer),
            photo: loaded.photo,
            transfer: loaded.transfer,
            linear: loaded.linear,
        }
    }

    /// The photo as decoded.
    pub fn photo(&self) -> &Photo {
        &self.photo
    }

    /// How its values are turned into linear intensity.
    pub fn transfer(&self) -> Transfer {
        self.transfer
    }

    /// The linear pixels converted so far: [`LoadedPhoto::linear`]'s inside the windows of the
    /// faces analysed with it (`FaceAnalysis::maps.window`), 0 everywhere else.
    pub fn linear_within(&self) -> &LinearImage {
        &self.linear
    }

    /// Pixels `start .. start + out.len()` (row-major) in linear light, converted from the
    /// photo now: [`LoadedPhoto::linear`]'s values, bit for bit.
    ///
    /// # Panics
    /// When the span reaches past the photo's last pixel.
    pub fn linear_span(&self, start: usize, out: &mut [[f32; 3]]) {
        self.conv.convert(&self.photo, start, out);
    }

    /// Adds the linear values of pixels `start .. start + len`, `k` at a time, to `sums`
    /// (`relight_photo::ToLinear::add_runs`: a box filter of the photo in linear light without
    /// converting it).
    /// `scratch` holds a converted span where the photo is not 8-bit RGB.
    pub fn add_linear_runs(
        &self,
        (start, len, k): (usize, usize, usize),
        sums: &mut [[f32; 3]],
        scratch: &mut Vec<[f32; 3]>,
    ) {
        self.conv
            .add_runs(&self.photo, (start, len, k), sums, scratch);
    }

    /// The photo converted whole (a copy of the decoded photo), as [`LoadedPhoto::from_photo`]
    /// gives it.
    pub fn to_loaded(&self) -> LoadedPhoto {
        LoadedPhoto::from_photo(self.photo.clone(), Some(self.transfer))
    }
}

impl LoadedPhoto {
    /// The photo as it was and relit, side by side in one 8-bit sRGB image (before on the left,
    /// after on the right, a white gap between): the comparison a reader takes in at a glance
    /// (`--beside`).
    pub fn before_after(&self, relit: &Relit) -> Result<image::RgbImage> {
        let before = self.photo.rgb8();
        let after = self.encode(relit)?.to_rgb8();
        let (w, h) = before.dimensions();
        let gap = (w / 64).max(4);
        let width = w
            .checked_mul(2)
            .and_then(|d| d.checked_add(gap))
            .filter(|&d| u64::from(d) * u64::from(h) <= 2 * Limits::default().max_pixels)
            .ok_or_else(|| Error::Invalid(format!("{w}×{h} is too large to put beside itself")))?;
        let mut out = image::RgbImage::from_pixel(width, h, image::Rgb([255, 255, 255]));
        image::imageops::replace(&mut out, &*before, 0, 0);
        image::imageops::replace(&mut out, &after, i64::from(w + gap), 0);
        Ok(out)
    }
}

/// A relit photo encoded in memory (for a download, say).
#[derive(Clone, Debug)]
pub struct Encoded {
    /// The file's bytes.
    pub bytes: Vec<u8>,
    /// Its media type (`image/png`, `image/jpeg`, ...).
    pub mime: &'static str,
    /// Its usual file extension, without the dot.
    pub extension: &'static str,
}

impl LoadedPhoto {
    /// The relit photo encoded in memory like this photo's file: same format, layout, ICC and
    /// EXIF, as [`save_like`] would write it.
    pub fn encode_to_vec(&self, relit: &crate::Relit) -> Result<Encoded> {
        use relight_photo::ImageFormat as F;
        let img = self.encode(relit)?;
        let format = self.photo.format;
        let bytes = relight_photo::encode_to_vec(&img, format, &SaveOptions::like(&self.photo))?;
        let (mime, extension) = match format {
            F::Jpeg => ("image/jpeg", "jpg"),
            F::WebP => ("image/webp", "webp"),
            F::Tiff => ("image/tiff", "tif"),
            F::Pnm => ("image/x-portable-anymap", "pnm"),
            F::Gif => ("image/gif", "gif"),
            _ => ("image/png", "png"),
        };
        Ok(Encoded {
            bytes,
            mime,
            extension,
        })
    }
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(x), Ok(y)) => x == y,
        _ => a == b,
    }
}

/// Refuses an output path that is one of `inputs` (always) or exists (unless `force`).
/// `-` (stdout) is always fine.
pub fn check_output(out: &Path, inputs: &[&Path], force: bool) -> Result<()> {
    if out == Path::new("-") {
        return Ok(());
    }
    if inputs.iter().any(|i| same_file(i, out)) {
        return Err(relight_photo::PhotoError::WouldOverwriteInput {
            path: out.to_path_buf(),
        }
        .into());
    }
    if !force && out.symlink_metadata().is_ok() {
        return Err(relight_photo::PhotoError::Exists {
            path: out.to_path_buf(),
        }
        .into());
    }
    Ok(())
}

/// Saves the relit photo like its input: same layout, ICC and EXIF; the format from `out`'s
/// extension, else the input's (`-` = stdout in the input's format). Atomic, never over the
/// input, over an existing file only with `force`.
pub fn save_like(photo: &LoadedPhoto, relit: &Relit, out: &Path, force: bool) -> Result<()> {
    let img = crate::profile::stage("from linear", || photo.encode(relit))?;
    let opts = SaveOptions {
        force,
        ..SaveOptions::like(&photo.photo)
    };
    crate::profile::stage("encode + write", || relight_photo::save(&img, out, &opts))?;
    Ok(())
}

/// Saves an image (a sphere sheet, a mask) as PNG, atomically; never over one of `inputs`.
pub fn save_png(
    img: impl Into<relight_photo::DynamicImage>,
    out: &Path,
    inputs: &[Option<&Path>],
    force: bool,
) -> Result<()> {
    let opts = SaveOptions {
        force,
        inputs: inputs.iter().flatten().map(|p| p.to_path_buf()).collect(),
        format: relight_photo::OutputFormat::Exactly(relight_photo::ImageFormat::Png),
        ..SaveOptions::default()
    };
    relight_photo::save(&img.into(), out, &opts)?;
    Ok(())
}

/// Saves an image (a lit sphere, a frame) in the format of `out`'s extension, atomically; never
/// over one of `inputs`, over an existing file only with `force`.
pub fn save_image(
    img: impl Into<relight_photo::DynamicImage>,
    out: &Path,
    inputs: &[&Path],
    force: bool,
) -> Result<()> {
    let opts = SaveOptions {
        force,
        inputs: inputs.iter().map(|p| p.to_path_buf()).collect(),
        ..SaveOptions::default()
    };
    relight_photo::save(&img.into(), out, &opts)?;
    Ok(())
}

/// Writes text (a JSON report) atomically: a temporary file in the same folder, renamed into
/// place, so no partial file is ever left; `-` is stdout.
pub fn save_text(text: &str, out: &Path, inputs: &[&Path], force: bool) -> Result<()> {
    if out == Path::new("-") {
        let mut o = std::io::stdout().lock();
        return o
            .write_all(text.as_bytes())
            .and_then(|()| o.flush())
            .map_err(|source| io_error(out, source));
    }
    check_output(out, inputs, force)?;
    Ok(relight_photo::write_atomic(out, text.as_bytes(), force)?)
}

fn io_error(path: &Path, source: std::io::Error) -> Error {
    relight_photo::PhotoError::Io {
        path: path.to_path_buf(),
        source,
    }
    .into()
}

/// How the photo's values were quantized, for the repair's noise model (§5.1).
pub(crate) fn quantization(photo: &LoadedPhoto) -> relight_repair::Quantization {
    use relight_repair::Quantization as Q;
    match (photo.photo.bit_depth(), photo.transfer) {
        (BitDepth::U8, Transfer::Linear) => Q::Linear8,
        (BitDepth::U8, _) => Q::Srgb8,
        (BitDepth::U16, _) => Q::Srgb16,
        (BitDepth::F32, _) => Q::Float,
    }
}

/// The faces a landmark file gives for a `width`×`height` photo: a 468-point file must have been
/// written for a photo of this size (geometry found once is reused only in the same framing);
/// feature points are fitted with the canonical mesh (the paper's manual route, §6).
pub(crate) fn faces_from_landmarks(
    l: &LandmarkInput,
    width: u32,
    height: u32,
) -> Result<Vec<Face>> {
    use relight_face::landmarks_file::{parse_landmarks, LandmarkInput as File};
    let bad = |message: String| Error::Landmarks {
        path: l.path.clone(),
        message,
    };
    match parse_landmarks(&l.bytes).map_err(|e| bad(e.to_string()))? {
        File::Mesh {
            width: fw,
            height: fh,
            faces,
        } => {
            if (fw, fh) != (width, height) {
                return Err(bad(format!(
                    "written for a {fw}×{fh} photo, but this photo is {width}×{height}"
                )));
            }
            Ok(faces)
        }
        File::Points { faces } => faces
            .iter()
            .map(|pts| {
                relight_face::manual::fit_feature_points(pts, width, height)
                    .map(|fit| fit.face)
                    .map_err(|e| bad(e.to_string()))
            })
            .collect(),
    }
}

/// The face's maps at full resolution.
pub(crate) fn rasterize(face: &Face, width: u32, height: u32) -> FaceMaps {
    relight_face::raster::rasterize(
        face,
        width,
        height,
        &relight_face::raster::RasterOptions::default(),
    )
}
