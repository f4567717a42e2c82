//! Decoding: bytes → an upright [`Photo`], with its format, bit depth, ICC profile and EXIF kept.
//!
//! The first stage of the pipeline (photo → face geometry → radiance environment map → relit
//! photo). No equation of the paper lives here; what matters for the method is that the pixels
//! come out upright (the face detector and the mesh are not rotation invariant) and that the bit
//! depth is known, because it decides the radiometric transfer of §6 ([`crate::Transfer`]).
//!
//! Order of work, chosen so that a hostile file costs nothing: guess the format from the content,
//! read the header only, check the *declared* size against [`Limits`], and only then allocate and
//! decode. EXIF orientation is applied after decoding (`image` 0.25 does not apply it itself).

use std::io::Cursor;
use std::path::{Path, PathBuf};

use image::metadata::Orientation;
use image::{DynamicImage, ImageDecoder, ImageFormat, ImageReader};

use crate::{Limits, PhotoError};

/// The name used in errors for photos decoded from memory.
pub const BYTES_NAME: &str = "input bytes";

/// Sample type of the decoded pixels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BitDepth {
    /// 8 bits per channel (JPEG, most PNG and WebP).
    U8,
    /// 16 bits per channel (16-bit PNG, TIFF, PNM).
    U16,
    /// 32-bit float per channel (float TIFF, OpenEXR, Radiance HDR).
    F32,
}

/// The pixel layout of a photo: what an output must have to look like its input.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Layout {
    /// Sample type.
    pub depth: BitDepth,
    /// One luminance channel (greyscale) instead of RGB.
    pub grey: bool,
    /// An alpha channel is present.
    pub alpha: bool,
}

impl Layout {
    /// The layout of a decoded `image` buffer.
    pub fn of(img: &DynamicImage) -> Layout {
        use image::ColorType as C;
        let c = img.color();
        let depth = match c {
            C::L16 | C::La16 | C::Rgb16 | C::Rgba16 => BitDepth::U16,
            C::Rgb32F | C::Rgba32F => BitDepth::F32,
            _ => BitDepth::U8,
        };
        Layout {
            depth,
            grey: !c.has_color(),
            alpha: c.has_alpha(),
        }
    }
}

/// A decoded photo, upright, with what is needed to write an output that looks like it.
///
/// `image` holds the pixels with the EXIF orientation already applied; `orientation` says which
/// one it was. `exif` is the blob as found in the file (its Orientation tag still says
/// `orientation`; [`crate::save`] resets it to 1 when it writes the blob back).
#[derive(Clone)]
pub struct Photo {
    /// The pixels, upright, in the sample type of the file (8-bit, 16-bit or float).
    pub image: DynamicImage,
    /// The container format the photo was decoded from.
    pub format: ImageFormat,
    /// The EXIF orientation that was applied to make `image` upright.
    pub orientation: Orientation,
    /// The embedded ICC colour profile, if any.
    pub icc_profile: Option<Vec<u8>>,
    /// The raw EXIF blob (TIFF header onwards, without JPEG's `Exif\0\0`), if any.
    pub exif: Option<Vec<u8>>,
    /// The file it was loaded from (`None` for [`decode`]).
    pub path: Option<PathBuf>,
    /// What messages call a photo that has no path (`None`: [`BYTES_NAME`]).
    pub label: Option<String>,
    /// Metadata that could not be read (a corrupt ICC or EXIF chunk). The pixels were fine, so the
    /// photo loads; callers may print these.
    pub warnings: Vec<String>,
}

/// Without the pixels: a failing `assert!` on a 12 MP photo should print one line, not 36 MB.
impl std::fmt::Debug for Photo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Photo")
            .field("size", &(self.width(), self.height()))
            .field("color", &self.image.color())
            .field("format", &self.format)
            .field("orientation", &self.orientation)
            .field(
                "icc_profile_bytes",
                &self.icc_profile.as_ref().map(Vec::len),
            )
            .field("exif_bytes", &self.exif.as_ref().map(Vec::len))
            .field("path", &self.path)
            .field("warnings", &self.warnings)
            .finish()
    }
}

impl Photo {
    /// Width of the upright image.
    pub fn width(&self) -> u32 {
        self.image.width()
    }

    /// Height of the upright image.
    pub fn height(&self) -> u32 {
        self.image.height()
    }

    /// Bit depth, greyscale and alpha of the pixels.
    pub fn layout(&self) -> Layout {
        Layout::of(&self.image)
    }

    /// Sample type of the pixels.
    pub fn bit_depth(&self) -> BitDepth {
        self.layout().depth
    }

    /// True for greyscale photos (one luminance channel, with or without alpha).
    pub fn is_grey(&self) -> bool {
        self.layout().grey
    }

    /// True when the photo has an alpha channel.
    pub fn has_alpha(&self) -> bool {
        self.layout().alpha
    }

    /// The name used in messages: the path, or "input bytes".
    pub fn name(&self) -> String {
        match (&self.path, &self.label) {
            (Some(p), _) => p.display().to_string(),
            (None, Some(l)) => l.clone(),
            (None, None) => BYTES_NAME.to_string(),
        }
    }

    /// A photo made from pixels already in memory (an array handed over by a program), named
    /// `label` in messages: no file, no metadata, PNG as its format when one must be chosen.
    /// `Err` when its size exceeds `limits`.
    pub fn from_image(
        image: DynamicImage,
        label: &str,
        limits: &Limits,
    ) -> Result<Photo, PhotoError> {
        let bytes = u64::from(image.width())
            * u64::from(image.height())
            * u64::from(image.color().bytes_per_pixel());
        limits
            .check(image.width(), image.height(), bytes)
            .map_err(|message| PhotoError::Limits {
                name: label.to_string(),
                message,
            })?;
        Ok(Photo {
            image,
            format: ImageFormat::Png,
            orientation: Orientation::NoTransforms,
            icc_profile: None,
            exif: None,
            path: None,
            label: Some(label.to_string()),
            warnings: Vec::new(),
        })
    }
}

/// Reads and decodes the photo at `path`; see [`decode`]. The format comes from the content; the
/// extension is only a fallback for content that has no signature.
pub fn load(path: &Path, limits: &Limits) -> Result<Photo, PhotoError> {
    let (bytes, name) = read_file(path, limits)?;
    let fallback = ImageFormat::from_path(path).ok();
    let mut photo = decode_named(&bytes, &name, fallback, limits)?;
    photo.path = Some(path.to_path_buf());
    Ok(photo)
}

/// Decodes a photo from memory (an upload): JPEG, PNG (8/16-bit, alpha), WebP, TIFF, PNM/PGM,
/// GIF (first frame), Radiance HDR and OpenEXR. The format comes from the content.
///
/// The declared dimensions are checked against `limits` before the pixels are allocated; the EXIF
/// orientation is applied, so the result is upright.
pub fn decode(bytes: &[u8], limits: &Limits) -> Result<Photo, PhotoError> {
    decode_named(bytes, BYTES_NAME, None, limits)
}

/// What a photo file says about itself besides its pixels: enough to write an output that looks
/// like it ([`crate::SaveOptions::like`]) without decoding the pixels.
#[derive(Clone, Debug)]
pub struct PhotoInfo {
    /// The container format.
    pub format: ImageFormat,
    /// The upright size (after the EXIF orientation), width × height.
    pub size: (u32, u32),
    /// The EXIF orientation the pixels are stored in.
    pub orientation: Orientation,
    /// The embedded ICC colour profile, if any.
    pub icc_profile: Option<Vec<u8>>,
    /// The raw EXIF blob, if any.
    pub exif: Option<Vec<u8>>,
    /// The file it was read from.
    pub path: Option<PathBuf>,
    /// Metadata that could not be read.
    pub warnings: Vec<String>,
}

/// Reads only the header and metadata of the photo at `path` (format, size, orientation, ICC,
/// EXIF), with the same checks as [`load`] but no pixel decoding: for writing another image
/// "like" this photo.
pub fn load_info(path: &Path, limits: &Limits) -> Result<PhotoInfo, PhotoError> {
    let (bytes, name) = read_file(path, limits)?;
    let fallback = ImageFormat::from_path(path).ok();
    let (decoder, mut info) = open_named(&bytes, &name, fallback, limits)?;
    drop(decoder);
    info.path = Some(path.to_path_buf());
    Ok(info)
}

fn read_file(path: &Path, limits: &Limits) -> Result<(Vec<u8>, String), PhotoError> {
    let name = path.display().to_string();
    let io_err = |source| PhotoError::Io {
        path: path.to_path_buf(),
        source,
    };
    // A compressed file is never larger than its decoded pixels (raw PNM is about equal), so the
    // allocation limit also bounds how much of a file we are willing to read.
    let len = std::fs::metadata(path).map_err(io_err)?.len();
    if len > limits.max_alloc_bytes {
        return Err(PhotoError::Limits {
            name,
            message: format!(
                "file is {len} bytes, more than the limit of {} bytes",
                limits.max_alloc_bytes
            ),
        });
    }
    let bytes = std::fs::read(path).map_err(io_err)?;
    Ok((bytes, name))
}

fn decode_named(
    bytes: &[u8],
    name: &str,
    fallback: Option<ImageFormat>,
    limits: &Limits,
) -> Result<Photo, PhotoError> {
    let (decoder, info) = open_named(bytes, name, fallback, limits)?;
    let mut image =
        DynamicImage::from_decoder(decoder).map_err(|e| PhotoError::from_image(name, e))?;
    image.apply_orientation(info.orientation);
    Ok(Photo {
        image,
        format: info.format,
        orientation: info.orientation,
        icc_profile: info.icc_profile,
        exif: info.exif,
        path: None,
        label: None,
        warnings: info.warnings,
    })
}

/// The decoder, its size checked against `limits`, and what the header says.
fn open_named<'a>(
    bytes: &'a [u8],
    name: &str,
    fallback: Option<ImageFormat>,
    limits: &Limits,
) -> Result<(Box<dyn ImageDecoder + 'a>, PhotoInfo), PhotoError> {
    let map = |e| PhotoError::from_image(name, e);
    if bytes.is_empty() {
        return Err(PhotoError::Decode {
            name: name.to_string(),
            message: "empty file".to_string(),
        });
    }
    let mut reader = ImageReader::new(Cursor::new(bytes));
    let format = match image::guess_format(bytes).ok().or(fallback) {
        Some(f) => f,
        None => {
            return Err(PhotoError::Unsupported {
                name: name.to_string(),
                message:
                    "not a recognised image format (JPEG, PNG, WebP, TIFF, PNM, GIF, HDR, EXR)"
                        .to_string(),
            })
        }
    };
    if format == ImageFormat::Jpeg {
        jpeg_is_complete(bytes).map_err(|message| PhotoError::Decode {
            name: name.to_string(),
            message,
        })?;
    }
    reader.set_format(format);
    // Only the allocation limit goes in now: the PNG decoder checks dimensions while it reads the
    // header and would answer with a vaguer message than ours.
    let mut first = image::Limits::default();
    first.max_alloc = Some(limits.max_alloc_bytes);
    reader.limits(first);
    let mut decoder = reader.into_decoder().map_err(map)?;
    let (w, h) = decoder.dimensions();
    limits
        .check(w, h, decoder.total_bytes())
        .map_err(|message| PhotoError::Limits {
            name: name.to_string(),
            message,
        })?;
    decoder.set_limits(limits.to_image()).map_err(map)?;

    let mut warnings = Vec::new();
    let icc_profile = decoder.icc_profile().unwrap_or_else(|e| {
        warnings.push(format!("{name}: ICC profile ignored: {e}"));
        None
    });
    let exif = decoder.exif_metadata().unwrap_or_else(|e| {
        warnings.push(format!("{name}: EXIF ignored: {e}"));
        None
    });
    // TIFF stores its orientation as a tag of the image itself, not in an EXIF blob.
    let orientation = decoder.orientation().unwrap_or_else(|e| {
        warnings.push(format!("{name}: orientation ignored: {e}"));
        Orientation::NoTransforms
    });
    let size = match orientation {
        Orientation::Rotate90
        | Orientation::Rotate270
        | Orientation::Rotate90FlipH
        | Orientation::Rotate270FlipH => (h, w),
        _ => (w, h),
    };
    let decoder: Box<dyn ImageDecoder + 'a> = Box::new(decoder);
    Ok((
        decoder,
        PhotoInfo {
            format,
            size,
            orientation,
            icc_profile,
            exif,
            path: None,
            warnings,
        },
    ))
}

/// Refuses a JPEG whose entropy-coded data does not end in an EOI marker: the decoder (zune-jpeg,
/// lenient) would fill the missing part of a truncated file with grey and call it a success, and a
/// relit photo with its lower half missing is a partial output.
///
/// The marker segments are walked up to the first SOS, so the EOI of an EXIF thumbnail (inside
/// APP1) does not count; after SOS an `FF D9` pair can only be the EOI, because the encoder stuffs
/// every `FF` data byte as `FF 00`.
fn jpeg_is_complete(bytes: &[u8]) -> Result<(), String> {
    let mut i = 2;
    loop {
        // Fill bytes (extra FFs) may precede a marker.
        while i + 1 < bytes.len() && bytes[i] == 0xFF && bytes[i + 1] == 0xFF {
            i += 1;
        }
        if i + 4 > bytes.len() {
            return Err("truncated JPEG (no image data)".to_string());
        }
        if bytes[i] != 0xFF {
            return Err(format!("malformed JPEG: no marker at byte {i}"));
        }
        let marker = bytes[i + 1];
        let len = usize::from(u16::from_be_bytes([bytes[i + 2], bytes[i + 3]]));
        if marker == 0xDA {
            let scan = &bytes[i + 2..];
            return if scan.windows(2).any(|w| w == [0xFF, 0xD9]) {
                Ok(())
            } else {
                Err("truncated JPEG (no end-of-image marker)".to_string())
            };
        }
        if len < 2 {
            return Err(format!("malformed JPEG: segment length {len} at byte {i}"));
        }
        i += 2 + len;
    }
}
