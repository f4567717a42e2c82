//! Size limits checked against the dimensions a file *declares*, before any pixel buffer is
//! allocated. Not an equation of the paper: a defence against hostile or broken uploads (a 100-byte
//! PNG can declare 60000×60000 pixels, 14 GB of RGBA).

/// Largest image [`crate::load`] / [`crate::decode`] accept.
///
/// The defaults (see [`Limits::default`]) take every camera photo we know of and refuse what no
/// camera makes:
///
/// | field | default | why |
/// | --- | --- | --- |
/// | `max_width`, `max_height` | 40 000 | wider than any camera sensor (the widest stills are ≈ 14 000 px); panoramas up to 40 000 px |
/// | `max_pixels` | 160 000 000 | 160 MP: the largest medium-format back (14 204 × 10 652 = 151 MP) fits; a 12 MP phone photo is 7.5 % of it |
/// | `max_alloc_bytes` | 1 GiB | the decoded buffer: 151 MP RGB8 is 454 MB, RGB16 908 MB |
///
/// `max_alloc_bytes` bounds the decoder's buffer for the image as stored. Applying an EXIF rotation
/// makes one more buffer of the same size, and [`crate::Photo::to_linear`] makes 12 bytes a pixel on
/// top; size the limits for the whole pipeline if memory is tight (the studio server does).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Limits {
    /// Largest accepted width in pixels.
    pub max_width: u32,
    /// Largest accepted height in pixels.
    pub max_height: u32,
    /// Largest accepted width × height.
    pub max_pixels: u64,
    /// Largest accepted decoded buffer (width × height × bytes per pixel), in bytes; also passed
    /// to the decoders as their allocation limit.
    pub max_alloc_bytes: u64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_width: 40_000,
            max_height: 40_000,
            max_pixels: 160_000_000,
            max_alloc_bytes: 1 << 30,
        }
    }
}

impl Limits {
    /// Checks declared dimensions and decoded size; `Err` carries a one-line reason.
    pub(crate) fn check(&self, width: u32, height: u32, bytes: u64) -> Result<(), String> {
        if width == 0 || height == 0 {
            return Err(format!("declares {width}×{height} pixels (empty image)"));
        }
        if width > self.max_width || height > self.max_height {
            return Err(format!(
                "declares {width}×{height} pixels, more than the limit of {}×{}",
                self.max_width, self.max_height
            ));
        }
        let pixels = u64::from(width) * u64::from(height);
        if pixels > self.max_pixels {
            return Err(format!(
                "declares {width}×{height} = {pixels} pixels, more than the limit of {}",
                self.max_pixels
            ));
        }
        if bytes > self.max_alloc_bytes {
            return Err(format!(
                "declares {width}×{height} pixels needing {bytes} bytes, more than the limit of {} bytes",
                self.max_alloc_bytes
            ));
        }
        Ok(())
    }

    /// The same limits in `image`'s terms, for the decoders' own internal checks.
    pub(crate) fn to_image(self) -> image::Limits {
        let mut l = image::Limits::default();
        l.max_image_width = Some(self.max_width);
        l.max_image_height = Some(self.max_height);
        l.max_alloc = Some(self.max_alloc_bytes);
        l
    }
}
