//! Encoding and saving: the last stage of the pipeline, the relit photo written back in the
//! input's format, bit depth, ICC profile and EXIF. No equation of the paper; the rules are the
//! project's: never overwrite an input, overwrite an existing file only with `force`, never leave a
//! partial file (write a temporary file in the same directory, then rename it into place).
//!
//! What each format keeps (checked against `image` 0.25.10's encoders; JPEG is written by the
//! `jpeg-encoder` crate, measured 2.2× faster than `image`'s encoder on a 12.7 MP photo at
//! quality 92, 4:4:4 chroma at quality ≥ 90 and 4:2:0 below, like libjpeg's `cjpeg` defaults):
//!
//! | format | bit depths written | alpha | ICC | EXIF |
//! | --- | --- | --- | --- | --- |
//! | PNG | 8, 16 (float → 16) | yes | yes (`iCCP`) | yes (`eXIf`) |
//! | JPEG | 8 (16/float → 8), grey or RGB | dropped | yes (APP2) | yes (APP1) |
//! | WebP (lossless only in `image` 0.25) | 8 | yes | yes | yes |
//! | TIFF | 8, 16, float | yes | written, but `image` 0.25.10 reads none back (untested elsewhere) | no (the encoder has no EXIF support) |
//! | PNM (PGM/PPM/PAM) | 8 as binary PGM (P5) or PPM (P6); 16 (float → 16) as PAM (P7) | only in PAM (16-bit) | no | no |
//! | GIF | 8, palette | 1-bit | no | no |
//! | OpenEXR, Radiance HDR | float | EXR only | no | no |
//!
//! EXIF written back has its Orientation tag reset to 1 ("top-left"): the pixels handed to
//! [`save`] are upright ([`crate::Photo`] applied the orientation), and a viewer that applied the
//! old tag again would rotate the photo a second time.

use std::io::{Cursor, Write};
use std::path::{Path, PathBuf};

use image::codecs::png::PngEncoder;
use image::codecs::tiff::TiffEncoder;
use image::codecs::webp::WebPEncoder;
use image::metadata::Orientation;
use image::{DynamicImage, ImageEncoder, ImageFormat};

use crate::{Photo, PhotoError, PhotoInfo};

/// How the output format is chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum OutputFormat {
    /// From the output path's extension; for "-" (stdout) or a path without a known extension,
    /// the input's format ([`SaveOptions::input_format`]), else an error.
    #[default]
    FromExtension,
    /// The input's format ([`SaveOptions::input_format`]) whatever the extension says.
    KeepInput,
    /// This format.
    Exactly(ImageFormat),
}

/// Options of [`save`] and [`encode_to_vec`].
#[derive(Clone, Debug)]
pub struct SaveOptions {
    /// Overwrite an existing output file. Never allows overwriting one of `inputs`.
    pub force: bool,
    /// The files the output was made from; the output path may never be one of them.
    pub inputs: Vec<PathBuf>,
    /// How the format is chosen.
    pub format: OutputFormat,
    /// The input photo's format, for [`OutputFormat::KeepInput`] and as the fallback of
    /// [`OutputFormat::FromExtension`].
    pub input_format: Option<ImageFormat>,
    /// JPEG quality, 1–100.
    pub jpeg_quality: u8,
    /// ICC profile to embed where the format can carry one.
    pub icc_profile: Option<Vec<u8>>,
    /// EXIF blob (TIFF header onwards) to embed where the format can carry one; its Orientation
    /// tag is reset to 1 on the way out.
    pub exif: Option<Vec<u8>>,
}

impl Default for SaveOptions {
    fn default() -> Self {
        SaveOptions {
            force: false,
            inputs: Vec::new(),
            format: OutputFormat::FromExtension,
            input_format: None,
            jpeg_quality: 92,
            icc_profile: None,
            exif: None,
        }
    }
}

impl SaveOptions {
    /// Options that make the output look like `photo`: its ICC profile and EXIF, its format as the
    /// fallback, and its path (if loaded from a file) among the inputs.
    pub fn like(photo: &Photo) -> SaveOptions {
        SaveOptions::like_parts(
            photo.path.as_deref(),
            photo.format,
            &photo.icc_profile,
            &photo.exif,
        )
    }

    /// Options that make the output look like the photo file `info` describes ([`crate::load_info`]):
    /// as [`SaveOptions::like`], without having decoded its pixels.
    pub fn like_info(info: &PhotoInfo) -> SaveOptions {
        SaveOptions::like_parts(
            info.path.as_deref(),
            info.format,
            &info.icc_profile,
            &info.exif,
        )
    }

    fn like_parts(
        path: Option<&Path>,
        format: ImageFormat,
        icc_profile: &Option<Vec<u8>>,
        exif: &Option<Vec<u8>>,
    ) -> SaveOptions {
        SaveOptions {
            inputs: path.iter().map(|p| p.to_path_buf()).collect(),
            input_format: Some(format),
            icc_profile: icc_profile.clone(),
            exif: exif.clone(),
            ..SaveOptions::default()
        }
    }

    /// The format `path` will be written in.
    pub fn resolve_format(&self, path: &Path) -> Result<ImageFormat, PhotoError> {
        let name = path.display().to_string();
        let input = || {
            self.input_format.ok_or_else(|| PhotoError::Unsupported {
                name: name.clone(),
                message: "no output format: give the file a known extension".to_string(),
            })
        };
        match self.format {
            OutputFormat::Exactly(f) => Ok(f),
            OutputFormat::KeepInput => input(),
            OutputFormat::FromExtension => {
                if path == Path::new("-") {
                    return input();
                }
                match ImageFormat::from_path(path) {
                    Ok(f) => Ok(f),
                    Err(_) if path.extension().is_none() => input(),
                    Err(_) => Err(PhotoError::Unsupported {
                        name,
                        message: format!(
                            "unknown output extension {:?}",
                            path.extension().unwrap_or_default()
                        ),
                    }),
                }
            }
        }
    }
}

/// `exif` with its IFD0 Orientation entry set to 1; unchanged when it has none.
pub fn exif_with_upright_orientation(exif: &[u8]) -> Vec<u8> {
    let mut out = exif.to_vec();
    // `image` locates the entry in IFD0 (either byte order) and writes 1 in place.
    let _ = Orientation::remove_from_exif_chunk(&mut out);
    out
}

/// Converts `img` to a colour type `format`'s encoder can write without losing more than needed.
fn compatible(img: &DynamicImage, format: ImageFormat) -> Option<DynamicImage> {
    use image::ColorType as C;
    let c = img.color();
    match format {
        ImageFormat::Png | ImageFormat::Pnm => match c {
            C::Rgb32F => Some(DynamicImage::ImageRgb16(img.to_rgb16())),
            C::Rgba32F => Some(DynamicImage::ImageRgba16(img.to_rgba16())),
            _ => None,
        },
        ImageFormat::Hdr => (c != C::Rgb32F).then(|| DynamicImage::ImageRgb32F(img.to_rgb32f())),
        ImageFormat::OpenExr => match c {
            C::Rgb32F | C::Rgba32F => None,
            _ if c.has_alpha() => Some(DynamicImage::ImageRgba32F(img.to_rgba32f())),
            _ => Some(DynamicImage::ImageRgb32F(img.to_rgb32f())),
        },
        ImageFormat::Gif => (c != C::Rgba8).then(|| DynamicImage::ImageRgba8(img.to_rgba8())),
        _ => None,
    }
}

/// Encodes `img` in `format` into memory, embedding the ICC profile and EXIF of `opts` where the
/// format supports them (see the module table). `opts.format` and the paths are not used.
pub fn encode_to_vec(
    img: &DynamicImage,
    format: ImageFormat,
    opts: &SaveOptions,
) -> Result<Vec<u8>, PhotoError> {
    encode_named(img, format, opts, "output bytes")
}

fn encode_named(
    img: &DynamicImage,
    format: ImageFormat,
    opts: &SaveOptions,
    name: &str,
) -> Result<Vec<u8>, PhotoError> {
    if !(1..=100).contains(&opts.jpeg_quality) {
        return Err(PhotoError::Parameter(format!(
            "JPEG quality {} is not between 1 and 100",
            opts.jpeg_quality
        )));
    }
    let converted = compatible(img, format);
    let img = converted.as_ref().unwrap_or(img);
    let icc = opts.icc_profile.clone().filter(|p| !p.is_empty());
    let exif = opts
        .exif
        .as_deref()
        .filter(|e| !e.is_empty())
        .map(exif_with_upright_orientation);
    let map = |e| PhotoError::from_image(name, e);
    let mut buf = Vec::new();
    // Setting metadata on an encoder that supports it cannot fail (the `Err` is "unsupported").
    fn with_meta<E: ImageEncoder>(mut enc: E, icc: Option<Vec<u8>>, exif: Option<Vec<u8>>) -> E {
        if let Some(p) = icc {
            let _ = enc.set_icc_profile(p);
        }
        if let Some(e) = exif {
            let _ = enc.set_exif_metadata(e);
        }
        enc
    }
    match format {
        ImageFormat::Png => img
            .write_with_encoder(with_meta(PngEncoder::new(&mut buf), icc, exif))
            .map_err(map)?,
        ImageFormat::Jpeg => {
            encode_jpeg(img, opts.jpeg_quality, icc, exif, &mut buf).map_err(|e| {
                PhotoError::Encode {
                    name: name.to_string(),
                    message: e,
                }
            })?
        }
        ImageFormat::WebP => img
            .write_with_encoder(with_meta(WebPEncoder::new_lossless(&mut buf), icc, exif))
            .map_err(map)?,
        ImageFormat::Tiff => {
            let mut cur = Cursor::new(&mut buf);
            img.write_with_encoder(with_meta(TiffEncoder::new(&mut cur), icc, None))
                .map_err(map)?
        }
        ImageFormat::Pnm => {
            use image::codecs::pnm::{PnmEncoder, PnmSubtype, SampleEncoding};
            use image::ColorType as C;
            // 8-bit samples as binary PGM (P5) or PPM (P6), what every reader takes; `image`
            // writes 16-bit samples only as PAM (P7), so those stay PAM.
            let (subtype, eight) = match img.color() {
                C::L8 | C::La8 => (
                    PnmSubtype::Graymap(SampleEncoding::Binary),
                    Some(DynamicImage::ImageLuma8(img.to_luma8())),
                ),
                C::Rgb8 | C::Rgba8 => (
                    PnmSubtype::Pixmap(SampleEncoding::Binary),
                    Some(DynamicImage::ImageRgb8(img.to_rgb8())),
                ),
                _ => (PnmSubtype::ArbitraryMap, None),
            };
            eight
                .as_ref()
                .unwrap_or(img)
                .write_with_encoder(PnmEncoder::new(&mut buf).with_subtype(subtype))
                .map_err(map)?
        }
        ImageFormat::Gif
        | ImageFormat::Hdr
        | ImageFormat::OpenExr
        | ImageFormat::Bmp
        | ImageFormat::Tga
        | ImageFormat::Qoi
        | ImageFormat::Farbfeld
        | ImageFormat::Ico => img
            .write_to(&mut Cursor::new(&mut buf), format)
            .map_err(map)?,
        other => {
            return Err(PhotoError::Unsupported {
                name: name.to_string(),
                message: format!("cannot write {other:?}"),
            })
        }
    }
    Ok(buf)
}

/// JPEG through `jpeg-encoder`: grey stays grey, everything else becomes 8-bit RGB (alpha
/// dropped, 16-bit and float samples rounded to 8 bits); the ICC profile goes into APP2 segments
/// (split as the ICC spec says when it is large) and EXIF into APP1.
fn encode_jpeg(
    img: &DynamicImage,
    quality: u8,
    icc: Option<Vec<u8>>,
    exif: Option<Vec<u8>>,
    buf: &mut Vec<u8>,
) -> Result<(), String> {
    let (w, h) = (img.width(), img.height());
    let (Ok(w16), Ok(h16)) = (u16::try_from(w), u16::try_from(h)) else {
        return Err(format!(
            "{w}×{h} pixels is larger than JPEG allows (65535 on a side)"
        ));
    };
    let mut enc = jpeg_encoder::Encoder::new(buf, quality);
    if let Some(p) = icc {
        enc.add_icc_profile(&p).map_err(|e| e.to_string())?;
    }
    if let Some(e) = exif {
        enc.add_exif_metadata(&e).map_err(|e| e.to_string())?;
    }
    use image::ColorType as C;
    let r = match img {
        DynamicImage::ImageLuma8(g) => {
            enc.encode(g.as_raw(), w16, h16, jpeg_encoder::ColorType::Luma)
        }
        DynamicImage::ImageRgb8(c) => {
            enc.encode(c.as_raw(), w16, h16, jpeg_encoder::ColorType::Rgb)
        }
        _ if matches!(img.color(), C::La8 | C::L16 | C::La16) => {
            let g = img.to_luma8();
            enc.encode(g.as_raw(), w16, h16, jpeg_encoder::ColorType::Luma)
        }
        _ => {
            let c = img.to_rgb8();
            enc.encode(c.as_raw(), w16, h16, jpeg_encoder::ColorType::Rgb)
        }
    };
    r.map_err(|e| e.to_string())
}

/// The path as the file system resolves it: canonical if it exists, else its canonical parent
/// joined with its file name (the file does not exist yet, so it cannot be an input).
fn resolved(path: &Path) -> Option<PathBuf> {
    if let Ok(p) = path.canonicalize() {
        return Some(p);
    }
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    Some(parent.canonicalize().ok()?.join(path.file_name()?))
}

/// True when `a` and `b` are the same file (same canonical path, or on Unix the same inode, which
/// also catches hard links).
fn same_file(a: &Path, b: &Path) -> bool {
    if let (Some(x), Some(y)) = (resolved(a), resolved(b)) {
        if x == y {
            return true;
        }
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if let (Ok(x), Ok(y)) = (std::fs::metadata(a), std::fs::metadata(b)) {
            return x.dev() == y.dev() && x.ino() == y.ino();
        }
    }
    false
}

/// Encodes `img` and writes it to `path` atomically, or to stdout when `path` is "-".
///
/// Refuses (before encoding) to write over one of `opts.inputs`, even with `force`, and over an
/// existing file without `force`. The bytes go to a temporary file in the output's directory which
/// is renamed into place; on any error it is removed, so no partial output is ever left. Without
/// `force` the rename does not replace a file that appeared meanwhile.
pub fn save(img: &DynamicImage, path: &Path, opts: &SaveOptions) -> Result<(), PhotoError> {
    let name = path.display().to_string();
    let format = opts.resolve_format(path)?;
    if path == Path::new("-") {
        let bytes = encode_named(img, format, opts, "-")?;
        let mut out = std::io::stdout().lock();
        return out
            .write_all(&bytes)
            .and_then(|()| out.flush())
            .map_err(|source| PhotoError::Io {
                path: path.to_path_buf(),
                source,
            });
    }
    if opts.inputs.iter().any(|i| same_file(i, path)) {
        return Err(PhotoError::WouldOverwriteInput {
            path: path.to_path_buf(),
        });
    }
    if !opts.force && path.symlink_metadata().is_ok() {
        return Err(PhotoError::Exists {
            path: path.to_path_buf(),
        });
    }
    let bytes = encode_named(img, format, opts, &name)?;
    write_atomic(path, &bytes, opts.force)
}

/// Writes `bytes` to `path` atomically: a temporary file in the same directory (created with
/// mode 0666 less the umask, like any file the user makes, not tempfile's private 0600), synced,
/// then renamed into place; on any error the temporary file is removed, so no partial file is
/// ever left. Without `force` the rename does not replace an existing file (one that appeared
/// meanwhile included): [`PhotoError::Exists`]. The caller checks inputs (see [`save`]).
pub fn write_atomic(path: &Path, bytes: &[u8], force: bool) -> Result<(), PhotoError> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let io_err = |source| PhotoError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut builder = tempfile::Builder::new();
    builder.prefix(".relight-").suffix(".tmp");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        builder.permissions(std::fs::Permissions::from_mode(0o666));
    }
    let mut tmp = builder.tempfile_in(dir).map_err(|source| PhotoError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    tmp.write_all(bytes).map_err(io_err)?;
    tmp.as_file().sync_all().map_err(io_err)?;
    let persisted = if force {
        tmp.persist(path).map(drop)
    } else {
        tmp.persist_noclobber(path).map(drop)
    };
    persisted.map_err(|e| {
        // Dropping `e.file` removes the temporary file.
        if e.error.kind() == std::io::ErrorKind::AlreadyExists {
            PhotoError::Exists {
                path: path.to_path_buf(),
            }
        } else {
            io_err(e.error)
        }
    })
}
