//! Helpers for tests across the workspace: EXIF-oriented copies of an image, written byte by byte
//! (no re-encoding, so every copy holds exactly the same stored pixels and only the Orientation tag
//! differs). Not an equation of the paper; it checks that geometry is found on the upright photo
//! whatever the camera's orientation tag says (issue 3: "EXIF-rotated copies … give the same
//! landmarks, rotated").
//!
//! ```
//! # let png = relight_photo::encode_to_vec(
//! #     &image::DynamicImage::new_rgb8(3, 2), image::ImageFormat::Png, &Default::default()).unwrap();
//! use relight_photo::{decode, testing::with_orientation, Limits};
//! let turned = with_orientation(&png, 6).unwrap(); // "rotate 90° clockwise to view"
//! let photo = decode(&turned, &Limits::default()).unwrap();
//! assert_eq!((photo.width(), photo.height()), (2, 3));
//! ```

/// A minimal big-endian EXIF blob (TIFF header onwards) whose IFD0 holds only the Orientation tag
/// (0x0112, SHORT) with value `orientation`.
pub fn exif_orientation_blob(orientation: u16) -> Vec<u8> {
    let mut b = Vec::with_capacity(26);
    b.extend_from_slice(b"MM\0\x2a"); // big-endian TIFF
    b.extend_from_slice(&8u32.to_be_bytes()); // IFD0 right after the header
    b.extend_from_slice(&1u16.to_be_bytes()); // one entry
    b.extend_from_slice(&0x0112u16.to_be_bytes()); // Orientation
    b.extend_from_slice(&3u16.to_be_bytes()); // SHORT
    b.extend_from_slice(&1u32.to_be_bytes()); // count
    b.extend_from_slice(&orientation.to_be_bytes());
    b.extend_from_slice(&[0, 0]); // value padded to 4 bytes
    b.extend_from_slice(&0u32.to_be_bytes()); // no next IFD
    b
}

/// A copy of a JPEG or PNG file whose EXIF says `orientation` (1–8; 0 and 9+ are written as given,
/// to test invalid tags). Any EXIF already in the file is replaced; the pixel data is untouched.
///
/// JPEG: an APP1 `Exif\0\0` segment right after SOI. PNG: an `eXIf` chunk right after IHDR (it
/// must come before IDAT). Other formats: `Err`.
pub fn with_orientation(bytes: &[u8], orientation: u16) -> Result<Vec<u8>, String> {
    let blob = exif_orientation_blob(orientation);
    if bytes.starts_with(&[0xFF, 0xD8]) {
        jpeg_with_exif(bytes, &blob)
    } else if bytes.starts_with(b"\x89PNG\r\n\x1a\n") {
        png_with_exif(bytes, &blob)
    } else {
        Err("with_orientation takes JPEG or PNG bytes".to_string())
    }
}

fn jpeg_with_exif(bytes: &[u8], blob: &[u8]) -> Result<Vec<u8>, String> {
    let mut out = Vec::with_capacity(bytes.len() + blob.len() + 10);
    out.extend_from_slice(&bytes[..2]);
    let mut app1 = b"Exif\0\0".to_vec();
    app1.extend_from_slice(blob);
    let len = u16::try_from(app1.len() + 2).map_err(|_| "EXIF too long")?;
    out.extend_from_slice(&[0xFF, 0xE1]);
    out.extend_from_slice(&len.to_be_bytes());
    out.extend_from_slice(&app1);
    // Copy the marker segments, leaving out existing EXIF APP1s, up to the start of scan; the
    // entropy-coded rest is copied as is.
    let mut i = 2;
    loop {
        if i + 4 > bytes.len() || bytes[i] != 0xFF {
            return Err("malformed JPEG marker segment".to_string());
        }
        let marker = bytes[i + 1];
        let seg_len = usize::from(u16::from_be_bytes([bytes[i + 2], bytes[i + 3]]));
        let end = i + 2 + seg_len;
        if seg_len < 2 || end > bytes.len() {
            return Err("truncated JPEG segment".to_string());
        }
        let is_exif = marker == 0xE1 && bytes[i + 4..end].starts_with(b"Exif\0");
        if marker == 0xDA {
            out.extend_from_slice(&bytes[i..]);
            return Ok(out);
        }
        if !is_exif {
            out.extend_from_slice(&bytes[i..end]);
        }
        i = end;
    }
}

fn png_with_exif(bytes: &[u8], blob: &[u8]) -> Result<Vec<u8>, String> {
    let mut out = bytes[..8].to_vec();
    let mut i = 8;
    while i + 12 <= bytes.len() {
        let len = u32::from_be_bytes(bytes[i..i + 4].try_into().unwrap()) as usize;
        let end = i + 12 + len;
        if end > bytes.len() {
            return Err("truncated PNG chunk".to_string());
        }
        let kind = &bytes[i + 4..i + 8];
        if kind != b"eXIf" {
            out.extend_from_slice(&bytes[i..end]);
        }
        if kind == b"IHDR" {
            let n = u32::try_from(blob.len()).map_err(|_| "EXIF too long")?;
            out.extend_from_slice(&n.to_be_bytes());
            let mut crc = crc32fast::Hasher::new();
            crc.update(b"eXIf");
            crc.update(blob);
            out.extend_from_slice(b"eXIf");
            out.extend_from_slice(blob);
            out.extend_from_slice(&crc.finalize().to_be_bytes());
        }
        i = end;
    }
    if i != bytes.len() {
        return Err("trailing bytes after the last PNG chunk".to_string());
    }
    Ok(out)
}

/// For EXIF orientation `o` (1–8) and an upright image of `w × h`, the upright position (x, y)
/// shown at stored pixel (sx, sy) — straight from the tag's definition ("row 0 is at the visual
/// top/bottom/left/right, column 0 at …"), independent of `image`'s implementation. Stored images
/// of orientations 5–8 are `h` wide and `w` high.
pub fn upright_position(o: u16, w: u32, h: u32, sx: u32, sy: u32) -> (u32, u32) {
    match o {
        2 => (w - 1 - sx, sy),
        3 => (w - 1 - sx, h - 1 - sy),
        4 => (sx, h - 1 - sy),
        5 => (sy, sx),
        6 => (w - 1 - sy, sx),
        7 => (w - 1 - sy, h - 1 - sx),
        8 => (sy, h - 1 - sx),
        _ => (sx, sy),
    }
}

/// The stored image that an EXIF orientation `o` turns into `upright` (the inverse of applying
/// the tag), built with [`upright_position`].
pub fn stored_for_orientation(upright: &image::RgbImage, o: u16) -> image::RgbImage {
    let (w, h) = upright.dimensions();
    let (sw, sh) = if (5..=8).contains(&o) { (h, w) } else { (w, h) };
    image::RgbImage::from_fn(sw, sh, |sx, sy| {
        let (x, y) = upright_position(o, w, h, sx, sy);
        *upright.get_pixel(x, y)
    })
}
