//! numpy arrays ⇄ photos: an H×W (grey), H×W×2 (grey + alpha), H×W×3 (RGB) or H×W×4 (RGBA)
//! array of `uint8`, `uint16` or `float32` becomes a `relight_photo::Photo` of the same layout, and
//! a relit photo comes back in the layout and dtype it came in. No paper equation: plumbing. The
//! radiometric transfer (§6: integer samples are sRGB unless told otherwise, float32 is linear)
//! is chosen in `options`.

use image::{DynamicImage, ImageBuffer, Luma, LumaA, Rgb, Rgba};
use numpy::{PyArray1, PyArrayDyn, PyArrayMethods as _};
use pyo3::prelude::*;
use relight::{Limits, Photo};

/// The sample type of an array.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dtype {
    /// `uint8`
    U8,
    /// `uint16`
    U16,
    /// `float32` (linear)
    F32,
}

/// What an array looked like, so the result can look the same.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Kind {
    /// Its dtype.
    pub dtype: Dtype,
    /// Channels: 1 (an H×W array), 2, 3 or 4.
    pub channels: usize,
    /// True for an H×W array (no channel axis).
    pub flat: bool,
}

/// An image handed over by Python, converted to a photo (a copy: the work runs without the GIL
/// while Python may change the array).
pub struct Input {
    /// The photo.
    pub photo: Photo,
    /// What the array looked like.
    pub kind: Kind,
}

fn shape_of(arr: &Bound<'_, PyAny>, what: &str) -> PyResult<(u32, u32, usize, bool)> {
    let Ok(shape) = arr.getattr("shape").and_then(|s| s.extract::<Vec<usize>>()) else {
        return Err(crate::input_error(format!(
            "{what}: expected a numpy array of uint8, uint16 or float32, got {}",
            arr.get_type().name()?
        )));
    };
    let (h, w, c, flat) = match shape[..] {
        [h, w] => (h, w, 1, true),
        [h, w, c] if (1..=4).contains(&c) => (h, w, c, false),
        _ => {
            return Err(crate::input_error(format!(
                "{what}: expected an H×W or H×W×C array with C = 1, 2, 3 or 4, got shape {shape:?}"
            )))
        }
    };
    if h == 0 || w == 0 {
        return Err(crate::input_error(format!(
            "{what}: the image is empty ({w}×{h})"
        )));
    }
    let limits = Limits::default();
    if w > limits.max_width as usize
        || h > limits.max_height as usize
        || (w as u64) * (h as u64) > limits.max_pixels
    {
        return Err(crate::input_error(format!(
            "{what}: image too large: {w}×{h} is more than the limit of {}×{} or {} pixels",
            limits.max_width, limits.max_height, limits.max_pixels
        )));
    }
    Ok((w as u32, h as u32, c, flat))
}

/// The samples of `arr` in row-major order (a copy; any strides).
fn samples<T: numpy::Element + Copy>(arr: &Bound<'_, PyArrayDyn<T>>) -> PyResult<Vec<T>> {
    let ro = arr.try_readonly()?;
    let view = ro.as_array();
    Ok(match view.as_slice() {
        Some(s) => s.to_vec(),
        None => view.iter().copied().collect(),
    })
}

fn layout_error(what: &str, dtype: &str, c: usize) -> PyErr {
    crate::input_error(format!(
        "{what}: a {dtype} image must have 1, 3 or 4 channels (grey, RGB, RGBA), not {c}"
    ))
}

fn buffer<P: image::Pixel>(
    w: u32,
    h: u32,
    v: Vec<P::Subpixel>,
) -> ImageBuffer<P, Vec<P::Subpixel>> {
    ImageBuffer::from_raw(w, h, v).expect("the length is w × h × channels")
}

/// `obj` (a numpy array) as a photo named `what` in messages.
pub fn to_photo(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Input> {
    let (w, h, c, flat) = shape_of(obj, what)?;
    let c = if flat { 1 } else { c };
    // An integer array in the buffer of its channel count.
    macro_rules! integer_image {
        ($a:expr, $t:ty, $l:ident, $la:ident, $rgb:ident, $rgba:ident) => {{
            let v = samples($a)?;
            match c {
                1 => DynamicImage::$l(buffer::<Luma<$t>>(w, h, v)),
                2 => DynamicImage::$la(buffer::<LumaA<$t>>(w, h, v)),
                3 => DynamicImage::$rgb(buffer::<Rgb<$t>>(w, h, v)),
                _ => DynamicImage::$rgba(buffer::<Rgba<$t>>(w, h, v)),
            }
        }};
    }
    let (image, dtype) = if let Ok(a) = obj.cast::<PyArrayDyn<u8>>() {
        let img = integer_image!(a, u8, ImageLuma8, ImageLumaA8, ImageRgb8, ImageRgba8);
        (img, Dtype::U8)
    } else if let Ok(a) = obj.cast::<PyArrayDyn<u16>>() {
        let img = integer_image!(a, u16, ImageLuma16, ImageLumaA16, ImageRgb16, ImageRgba16);
        (img, Dtype::U16)
    } else if let Ok(a) = obj.cast::<PyArrayDyn<f32>>() {
        let v = samples(a)?;
        if v.iter().any(|x| !x.is_finite()) {
            return Err(crate::input_error(format!(
                "{what}: the float32 image holds NaN or infinite values"
            )));
        }
        // `image` has no float grey buffer: grey is carried as RGB with equal channels (the
        // result is averaged back, as the library does for grey photos).
        let img = match c {
            1 => DynamicImage::ImageRgb32F(buffer::<Rgb<f32>>(
                w,
                h,
                v.iter().flat_map(|&x| [x, x, x]).collect(),
            )),
            3 => DynamicImage::ImageRgb32F(buffer::<Rgb<f32>>(w, h, v)),
            4 => DynamicImage::ImageRgba32F(buffer::<Rgba<f32>>(w, h, v)),
            _ => return Err(layout_error(what, "float32", c)),
        };
        (img, Dtype::F32)
    } else {
        let dtype: String = match obj.getattr("dtype") {
            Ok(d) => d.str()?.extract()?,
            Err(_) => obj.get_type().name()?.extract()?,
        };
        return Err(crate::input_error(format!(
            "{what}: expected a numpy array of uint8, uint16 or float32 (float32 = linear: for linear floats pass .astype(numpy.float32)), got {dtype}"
        )));
    };
    let photo = Photo::from_image(image, what, &Limits::default())
        .map_err(|e| crate::input_error(e.to_string()))?;
    Ok(Input {
        photo,
        kind: Kind {
            dtype,
            channels: c,
            flat,
        },
    })
}

/// The kind of array a decoded photo is returned as by `relight.read`.
pub fn kind_of(img: &DynamicImage) -> Kind {
    let layout = relight_photo::Layout::of(img);
    let dtype = match layout.depth {
        relight_photo::BitDepth::U8 => Dtype::U8,
        relight_photo::BitDepth::U16 => Dtype::U16,
        relight_photo::BitDepth::F32 => Dtype::F32,
    };
    let channels = if layout.grey { 1 } else { 3 } + usize::from(layout.alpha);
    Kind {
        dtype,
        channels,
        flat: channels == 1,
    }
}

fn array<'py, T: numpy::Element>(
    py: Python<'py>,
    v: Vec<T>,
    h: usize,
    w: usize,
    c: usize,
    flat: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let a = PyArray1::from_vec(py, v);
    Ok(if flat {
        a.reshape([h, w])?.into_any()
    } else {
        a.reshape([h, w, c])?.into_any()
    })
}

/// `img` (in the layout of `kind`, as the library encodes a relit photo) as a numpy array of
/// `kind`'s dtype and shape. The buffer is handed to numpy without a copy where the layouts agree.
pub fn to_array<'py>(
    py: Python<'py>,
    img: DynamicImage,
    kind: Kind,
) -> PyResult<Bound<'py, PyAny>> {
    let (w, h) = (img.width() as usize, img.height() as usize);
    let c = kind.channels;
    match kind.dtype {
        Dtype::U8 => {
            let v = match c {
                1 => img.into_luma8().into_raw(),
                2 => img.into_luma_alpha8().into_raw(),
                3 => img.into_rgb8().into_raw(),
                _ => img.into_rgba8().into_raw(),
            };
            array(py, v, h, w, c, kind.flat)
        }
        Dtype::U16 => {
            let v = match c {
                1 => img.into_luma16().into_raw(),
                2 => img.into_luma_alpha16().into_raw(),
                3 => img.into_rgb16().into_raw(),
                _ => img.into_rgba16().into_raw(),
            };
            array(py, v, h, w, c, kind.flat)
        }
        Dtype::F32 => match c {
            // Grey floats were carried as RGB with equal channels: the mean is the grey value.
            1 => {
                let rgb = img.into_rgb32f().into_raw();
                let v: Vec<f32> = rgb
                    .chunks_exact(3)
                    .map(|p| (p[0] + p[1] + p[2]) / 3.0)
                    .collect();
                array(py, v, h, w, 1, kind.flat)
            }
            4 => array(py, img.into_rgba32f().into_raw(), h, w, 4, kind.flat),
            _ => array(py, img.into_rgb32f().into_raw(), h, w, 3, kind.flat),
        },
    }
}
