//! HDR environment maps (Radiance `.hdr`, OpenEXR `.exr`) read into linear lat-long buffers, the
//! input of the lighting `L_lm` projection (Ramamoorthi & Hanrahan 2001 eq. 7, feeding Wen, Liu &
//! Huang eq. 15–16 in `relight_sh::project`).
//!
//! * `.hdr`: Radiance RGBE through `image`'s decoder.
//! * `.exr`: the first RGB(A) layer at its largest resolution through the `exr` crate, every
//!   compression it knows, DWAA/DWAB included (the lossy kind Poly Haven's small maps use).
//!   Alpha is ignored.
//! * Negative values — lossy EXR compression rings around the sun — are clamped to 0 here, because
//!   light cannot be negative; NaN and infinite values are refused, naming the first pixel.
//! * The dimensions the file declares are checked against [`MAX_HDR_SIDE`] and
//!   [`MAX_HDR_PIXELS`] before any pixel buffer is allocated.

use std::io::{BufReader, Cursor, Read, Seek};
use std::path::Path;

/// Largest width or height accepted (16K lat-long maps exist; bigger ones are not environments).
pub const MAX_HDR_SIDE: usize = 16_384;
/// Largest width × height accepted: 8192 × 4096, 400 MB as linear f32 RGB.
pub const MAX_HDR_PIXELS: usize = 8192 * 4096;

/// Why an HDR map could not be read. `Display` is one line that names the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum HdrError {
    /// Opening or reading the file failed.
    #[error("{name}: {source}")]
    Io {
        /// The file as the user named it.
        name: String,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
    /// The file is not `.hdr` or `.exr` (by extension), or not what its extension says.
    #[error("{name}: unsupported HDR map: {message}")]
    Unsupported {
        /// The file.
        name: String,
        /// Why.
        message: String,
    },
    /// The bytes are not a valid file of their format.
    #[error("{name}: cannot decode HDR map: {message}")]
    Decode {
        /// The file.
        name: String,
        /// The decoder's reason.
        message: String,
    },
    /// The declared size is empty or above the limits; refused before allocating.
    #[error("{name}: HDR map declares {width}×{height} pixels; accepted are 1..={MAX_HDR_SIDE} per side and at most {MAX_HDR_PIXELS} in all")]
    TooLarge {
        /// The file.
        name: String,
        /// Declared width.
        width: usize,
        /// Declared height.
        height: usize,
    },
    /// A pixel is NaN or infinite.
    #[error("{name}: pixel ({x}, {y}) is not a finite number")]
    NotFinite {
        /// The file.
        name: String,
        /// Column.
        x: usize,
        /// Row.
        y: usize,
    },
}

/// The two HDR formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HdrFormat {
    /// Radiance RGBE (`.hdr`, `.pic`).
    Radiance,
    /// OpenEXR (`.exr`).
    OpenExr,
}

impl HdrFormat {
    /// The format a file name's extension says (case-insensitive), if it is an HDR map.
    pub fn from_path(path: &Path) -> Option<HdrFormat> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "hdr" | "pic" => Some(HdrFormat::Radiance),
            "exr" => Some(HdrFormat::OpenExr),
            _ => None,
        }
    }
}

/// A linear RGB HDR map, row-major, top row first (for a lat-long map: the row looking up).
#[derive(Debug, Clone, PartialEq)]
pub struct HdrMap {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// `width × height` linear RGB values, each ≥ 0 and finite.
    pub pixels: Vec<[f32; 3]>,
}

/// Reads an `.hdr` or `.exr` file (format by extension).
pub fn read_hdr(path: &Path) -> Result<HdrMap, HdrError> {
    let name = path.display().to_string();
    let format = HdrFormat::from_path(path).ok_or_else(|| HdrError::Unsupported {
        name: name.clone(),
        message: "expected a .hdr or .exr file".into(),
    })?;
    let file = std::fs::File::open(path).map_err(|source| HdrError::Io {
        name: name.clone(),
        source,
    })?;
    read_hdr_from(BufReader::new(file), format, &name)
}

/// Reads an HDR map from bytes in memory (uploads, tests); `name` is used in errors.
pub fn decode_hdr(bytes: &[u8], format: HdrFormat, name: &str) -> Result<HdrMap, HdrError> {
    read_hdr_from(Cursor::new(bytes), format, name)
}

fn read_hdr_from<R: Read + Seek>(
    mut reader: R,
    format: HdrFormat,
    name: &str,
) -> Result<HdrMap, HdrError> {
    let decode = |message: String| HdrError::Decode {
        name: name.to_string(),
        message,
    };
    let map = match format {
        HdrFormat::Radiance => {
            use image::ImageDecoder;
            let dec = image::codecs::hdr::HdrDecoder::new(&mut reader)
                .map_err(|e| decode(e.to_string()))?;
            let (w, h) = dec.dimensions();
            let (w, h) = (w as usize, h as usize);
            check_size(name, w, h)?;
            let mut buf = vec![0u8; dec.total_bytes() as usize];
            dec.read_image(&mut buf)
                .map_err(|e| decode(e.to_string()))?;
            // Rgb32F, native-endian f32s.
            let floats: Vec<f32> = buf
                .chunks_exact(4)
                .map(|b| f32::from_ne_bytes([b[0], b[1], b[2], b[3]]))
                .collect();
            if floats.len() != w * h * 3 {
                return Err(decode(format!(
                    "decoder returned {} values for {w}×{h} RGB",
                    floats.len()
                )));
            }
            HdrMap {
                width: w,
                height: h,
                pixels: floats.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
            }
        }
        HdrFormat::OpenExr => {
            use exr::prelude::*;
            let meta = exr::meta::MetaData::read_from_buffered(&mut reader, false)
                .map_err(|e| decode(e.to_string()))?;
            // Every layer's declared size is checked, since we do not know yet which one the
            // reader picks as "first valid".
            for h in meta.headers.iter() {
                check_size(name, h.layer_size.width(), h.layer_size.height())?;
            }
            reader.rewind().map_err(|source| HdrError::Io {
                name: name.to_string(),
                source,
            })?;
            let image = read()
                .no_deep_data()
                .largest_resolution_level()
                .rgba_channels(
                    |size, _| {
                        (
                            size.width(),
                            vec![[0.0f32; 3]; size.width() * size.height()],
                        )
                    },
                    |(w, px): &mut (usize, Vec<[f32; 3]>),
                     pos: Vec2<usize>,
                     (r, g, b, _a): (f32, f32, f32, f32)| {
                        px[pos.y() * *w + pos.x()] = [r, g, b];
                    },
                )
                .first_valid_layer()
                .all_attributes()
                .from_buffered(reader)
                .map_err(|e| decode(e.to_string()))?;
            let size = image.layer_data.size;
            let (width, pixels) = image.layer_data.channel_data.pixels;
            HdrMap {
                width,
                height: size.height(),
                pixels,
            }
        }
    };
    finish(map, name)
}

fn check_size(name: &str, width: usize, height: usize) -> Result<(), HdrError> {
    let ok = width >= 1
        && height >= 1
        && width <= MAX_HDR_SIDE
        && height <= MAX_HDR_SIDE
        && width.saturating_mul(height) <= MAX_HDR_PIXELS;
    if ok {
        Ok(())
    } else {
        Err(HdrError::TooLarge {
            name: name.to_string(),
            width,
            height,
        })
    }
}

fn finish(mut map: HdrMap, name: &str) -> Result<HdrMap, HdrError> {
    for (k, p) in map.pixels.iter_mut().enumerate() {
        for c in p.iter_mut() {
            if !c.is_finite() {
                return Err(HdrError::NotFinite {
                    name: name.to_string(),
                    x: k % map.width.max(1),
                    y: k / map.width.max(1),
                });
            }
            *c = c.max(0.0);
        }
    }
    Ok(map)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn garbage_is_a_decode_error_not_a_panic() {
        for format in [HdrFormat::Radiance, HdrFormat::OpenExr] {
            let e = decode_hdr(b"not an image at all", format, "x").unwrap_err();
            assert!(matches!(e, HdrError::Decode { .. }), "{e}");
            assert!(!e.to_string().contains('\n'));
        }
    }

    #[test]
    fn huge_declared_radiance_size_is_refused_before_allocating() {
        let bytes = b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 100000 +X 100000\n";
        let e = decode_hdr(bytes, HdrFormat::Radiance, "big.hdr").unwrap_err();
        assert!(matches!(e, HdrError::TooLarge { width: 100000, .. }), "{e}");
    }

    #[test]
    fn radiance_round_trip_and_format_by_extension() {
        // A 2×1 RGBE file written by hand: flat (non-RLE) scanline of 2 pixels.
        let mut bytes = b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 1 +X 2\n".to_vec();
        bytes.extend_from_slice(&[128, 64, 32, 129, 0, 0, 0, 0]); // (1, .5, .25) and black
        let m = decode_hdr(&bytes, HdrFormat::Radiance, "t.hdr").unwrap();
        assert_eq!((m.width, m.height), (2, 1));
        assert!((m.pixels[0][0] - 1.0).abs() < 0.01, "{:?}", m.pixels[0]);
        assert_eq!(m.pixels[1], [0.0; 3]);
        assert_eq!(
            HdrFormat::from_path(Path::new("a/B.EXR")),
            Some(HdrFormat::OpenExr)
        );
        assert_eq!(HdrFormat::from_path(Path::new("a.png")), None);
    }
}
