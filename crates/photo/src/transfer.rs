//! Radiometry (paper §6): "a mapping from the image pixels to a radiometrically linear space"
//! before any arithmetic, and back on output.
//!
//! The ratio image of eq. 8 and 13, I′ = I · E′(n)/E(n), and the least-squares fit of eq. 16 hold
//! for linear intensity only; on sRGB-encoded values the ratio would brighten shadows and the fit
//! would see a bent lighting. So every photo goes through [`Photo::to_linear`] into a
//! [`LinearImage`] (row-major `[f32; 3]`, 1.0 = the photo's white), and the result back through
//! [`Photo::image_from_linear`] into the photo's own layout (bit depth, grey, alpha).
//!
//! Which transfer: [`Transfer::default_for`] picks sRGB for 8-bit photos (what cameras and phones
//! write), and linear for 16-bit and float photos (issue 7: "16-bit and HDR inputs stay linear":
//! 16-bit PNG/TIFF out of raw converters and scientific cameras, such as Yale B, are usually linear
//! data, and float files are linear by definition). The CLI overrides with `--gamma G` or
//! `--linear`.
//!
//! Speed: decoding is a lookup table for 8-bit (256 entries) and 16-bit (65 536 entries) samples;
//! encoding to 8 bits counts the curve's 255 decision thresholds below the value, starting from a
//! table indexed by the float's bits (exact: the same code as rounding the encoded value, without
//! a `powf` per sample). Both run rows in
//! parallel with rayon for images above [`PARALLEL_PIXELS`] (the windows of
//! [`Photo::to_linear_within`] and of an RGB photo's [`Photo::image_from_linear_in`] always).

use image::{DynamicImage, ImageBuffer, LumaA, Rgb, Rgb32FImage, RgbImage, Rgba};
use rayon::prelude::*;
use std::sync::OnceLock;

use crate::{BitDepth, Layout, Photo, PhotoError};

/// Images with more pixels than this are converted on the rayon pool; smaller ones on the calling
/// thread, where the pool's start-up costs more than it saves.
pub const PARALLEL_PIXELS: usize = 1 << 16;

/// Pixels per parallel work item (a few rows of a large photo).
const CHUNK: usize = 1 << 14;

/// The sRGB transfer function of IEC 61966-2-1, linear → encoded, clamped to [0, 1]: the one
/// definition of the workspace (the repair's noise model, the lit sphere and the studio's preview
/// use it too).
#[inline]
pub fn srgb_encode(l: f32) -> f32 {
    srgb_from_linear(l.clamp(0.0, 1.0))
}

/// The sRGB transfer function of IEC 61966-2-1, encoded → linear, clamped to [0, 1].
#[inline]
pub fn srgb_decode(v: f32) -> f32 {
    srgb_to_linear(v.clamp(0.0, 1.0))
}

#[inline]
fn srgb_to_linear(v: f32) -> f32 {
    if v <= 0.04045 {
        v / 12.92
    } else {
        ((v + 0.055) / 1.055).powf(2.4)
    }
}

#[inline]
fn srgb_from_linear(l: f32) -> f32 {
    if l <= 0.003_130_8 {
        l * 12.92
    } else {
        1.055 * l.powf(1.0 / 2.4) - 0.055
    }
}

/// A transfer function between stored sample values v ∈ [0, 1] and linear intensity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Transfer {
    /// The exact sRGB curve of IEC 61966-2-1: linear = v / 12.92 for v ≤ 0.04045, else
    /// ((v + 0.055) / 1.055)^2.4.
    Srgb,
    /// A pure power law: linear = v^γ (γ = 2.2 for old "gamma 2.2" files). γ must be positive and
    /// finite; build it with [`Transfer::gamma`] to have that checked.
    Gamma(f32),
    /// The samples already are linear intensity.
    Linear,
}

impl Transfer {
    /// The default for a photo: sRGB for 8-bit samples, linear for 16-bit and float samples.
    pub fn default_for(photo: &Photo) -> Transfer {
        match photo.bit_depth() {
            BitDepth::U8 => Transfer::Srgb,
            BitDepth::U16 | BitDepth::F32 => Transfer::Linear,
        }
    }

    /// A power-law transfer, refusing γ that is not finite and within [0.1, 10].
    pub fn gamma(g: f32) -> Result<Transfer, PhotoError> {
        if g.is_finite() && (0.1..=10.0).contains(&g) {
            Ok(Transfer::Gamma(g))
        } else {
            Err(PhotoError::Parameter(format!(
                "gamma {g} is not between 0.1 and 10"
            )))
        }
    }

    /// Stored value (0..1) → linear intensity.
    #[inline]
    pub fn to_linear(self, v: f32) -> f32 {
        match self {
            Transfer::Srgb => srgb_to_linear(v),
            // max(0) keeps powf away from NaN for negative float samples.
            Transfer::Gamma(g) => v.max(0.0).powf(g),
            Transfer::Linear => v,
        }
    }

    /// Linear intensity → stored value (not clamped; float outputs keep values above 1).
    #[inline]
    pub fn from_linear(self, l: f32) -> f32 {
        match self {
            Transfer::Srgb => srgb_from_linear(l),
            Transfer::Gamma(g) => l.max(0.0).powf(1.0 / g),
            Transfer::Linear => l,
        }
    }

    /// Linear value of every 8-bit code.
    fn lut8(self) -> [f32; 256] {
        std::array::from_fn(|i| self.to_linear(i as f32 / 255.0))
    }

    /// Linear value of every 16-bit code; the sRGB table is built once per process.
    fn lut16(self) -> std::borrow::Cow<'static, [f32]> {
        static SRGB: OnceLock<Vec<f32>> = OnceLock::new();
        let build = |t: Transfer| -> Vec<f32> {
            (0..=u16::MAX)
                .map(|i| t.to_linear(f32::from(i) / 65535.0))
                .collect()
        };
        match self {
            Transfer::Srgb => {
                std::borrow::Cow::Borrowed(SRGB.get_or_init(|| build(Transfer::Srgb)))
            }
            t => std::borrow::Cow::Owned(build(t)),
        }
    }

    /// The 255 linear values where the 8-bit encoding steps from code k to k + 1: the linear value
    /// of the stored value (k + 0.5) / 255. Encoding is then "how many thresholds are ≤ l", which is
    /// the same as rounding `from_linear(l) · 255` because the curve is monotonic.
    fn thresholds8(self) -> [f32; 255] {
        std::array::from_fn(|k| self.to_linear((k as f32 + 0.5) / 255.0))
    }
}

/// A linear RGB image: row-major, `data[y * width + x]`, 1.0 = the photo's white. Greyscale photos
/// have the grey value in all three channels; alpha is not here (it stays in the [`Photo`] and is
/// re-attached by [`Photo::image_from_linear`]).
#[derive(Clone, Debug, PartialEq)]
pub struct LinearImage {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width × height` pixels, row-major.
    pub data: Vec<[f32; 3]>,
}

impl LinearImage {
    /// A black image.
    pub fn new(width: u32, height: u32) -> LinearImage {
        LinearImage {
            width,
            height,
            data: vec![[0.0; 3]; width as usize * height as usize],
        }
    }

    /// The pixel at (x, y). Panics outside the image, like slice indexing.
    #[inline]
    pub fn get(&self, x: u32, y: u32) -> [f32; 3] {
        self.data[y as usize * self.width as usize + x as usize]
    }

    /// The linear values as an `image` float buffer (for saving as EXR/TIFF float, or resizing).
    pub fn to_rgb32f(&self) -> Rgb32FImage {
        let flat: Vec<f32> = self.data.iter().flatten().copied().collect();
        ImageBuffer::from_raw(self.width, self.height, flat)
            .expect("data has width × height pixels")
    }
}

/// Applies `f` to each (input chunk, output chunk) pair, on the rayon pool for large images.
fn map_chunks<I: Sync, O: Send>(
    input: &[I],
    in_per_px: usize,
    out: &mut [O],
    out_per_px: usize,
    f: impl Fn(&[I], &mut [O]) + Sync + Send,
) {
    let px = out.len() / out_per_px;
    if px > PARALLEL_PIXELS {
        input
            .par_chunks(CHUNK * in_per_px)
            .zip(out.par_chunks_mut(CHUNK * out_per_px))
            .for_each(|(i, o)| f(i, o));
    } else {
        f(input, out);
    }
}

/// Decodes interleaved samples with `ch` channels (colour first, alpha last, ignored) through `lut`.
fn samples_to_linear<T: Copy + Into<usize>>(
    samples: &[T],
    ch: usize,
    grey: bool,
    lut: &[f32],
    out: &mut [[f32; 3]],
) {
    for (px, dst) in samples.chunks_exact(ch).zip(out.iter_mut()) {
        *dst = if grey {
            let v = lut[px[0].into()];
            [v, v, v]
        } else {
            [lut[px[0].into()], lut[px[1].into()], lut[px[2].into()]]
        };
    }
}

/// Linear → 8-bit code, exactly `round(from_linear(l) · 255)` (clamped), without a `powf`.
///
/// The code is the number of decision thresholds ≤ l (`Transfer::thresholds8`). A table indexed
/// by the float's exponent and top 11 mantissa bits (64 KiB) gives the count at the start of l's
/// bin (bins 1/2048 of an octave wide, from 2^-32 to 1); the thresholds inside the bin — at most
/// one for sRGB and gammas ≥ 1, so the first step is branchless — are then stepped over. Values
/// below 2^-32 take a binary search.
pub struct Encoder8 {
    th: [f32; 255],
    lut: Vec<u8>,
}

/// Bits of the smallest value the bin table covers (2^-32), shifted to bin resolution.
const BIN_SHIFT: u32 = 12;
const BIN_MIN: u32 = (127 - 32) << (23 - BIN_SHIFT);
/// Bins up to 1.0 (exclusive): 32 octaves × 2048.
const BINS: u32 = 32 << (23 - BIN_SHIFT);

impl Encoder8 {
    /// The encoder of transfer `t` (builds a 64 KiB table: make one, encode many).
    pub fn new(t: Transfer) -> Encoder8 {
        let th = t.thresholds8();
        let lut = (0..BINS)
            .map(|b| {
                let start = f32::from_bits((BIN_MIN + b) << BIN_SHIFT);
                th.partition_point(|&x| x <= start) as u8
            })
            .collect();
        Encoder8 { th, lut }
    }

    /// The 8-bit code of linear value `l`: `round(from_linear(l) · 255)`, clamped; NaN is 0.
    #[inline]
    pub fn encode(&self, l: f32) -> u8 {
        // NaN is black too.
        if l.is_nan() || l <= 0.0 {
            return 0;
        }
        if l >= self.th[254] {
            return 255;
        }
        let bin = (l.to_bits() >> BIN_SHIFT).wrapping_sub(BIN_MIN);
        let mut k = match self.lut.get(bin as usize) {
            Some(&k) => usize::from(k),
            None => return self.th.partition_point(|&x| x <= l) as u8,
        };
        // l < th[254] here, so k ≤ 254 and th[k] exists; the step is a compare and an add.
        k += usize::from(self.th[k] <= l);
        while k < 255 && self.th[k] <= l {
            k += 1;
        }
        k as u8
    }
}

#[inline]
fn encode16(t: Transfer, l: f32) -> u16 {
    let v = t.from_linear(l).clamp(0.0, 1.0);
    // NaN → 0 through the saturating float-to-int cast.
    (v * 65535.0).round() as u16
}

/// Adds `line`, `k` pixels at a time (the last run cut short), to `sums`: run `i` to `sums[i]`,
/// pixel after pixel, channel by channel (a box filter's sums, in a fixed order).
pub fn sum_runs(line: &[[f32; 3]], k: usize, sums: &mut [[f32; 3]]) {
    for (run, sum) in line.chunks(k.max(1)).zip(sums.iter_mut()) {
        for p in run {
            sum[0] += p[0];
            sum[1] += p[1];
            sum[2] += p[2];
        }
    }
}

/// The photo's stored samples → linear light, any span of pixels at a time: for those pixels
/// what [`Photo::to_linear`] computes, bit for bit (it is the same code), without converting
/// the rest of the photo. Made for one photo's sample layout and one transfer; its table is
/// built once.
pub struct ToLinear {
    transfer: Transfer,
    layout: Layout,
    ch: usize,
    /// The 8- or 16-bit table; empty for float samples.
    lut: std::borrow::Cow<'static, [f32]>,
}

impl ToLinear {
    /// The converter of `photo`'s samples through `transfer`.
    pub fn new(photo: &Photo, transfer: Transfer) -> ToLinear {
        let layout = photo.layout();
        let lut = match layout.depth {
            BitDepth::U8 => std::borrow::Cow::Owned(transfer.lut8().to_vec()),
            BitDepth::U16 => transfer.lut16(),
            BitDepth::F32 => std::borrow::Cow::Borrowed(&[][..]),
        };
        ToLinear {
            transfer,
            layout,
            ch: usize::from(photo.image.color().channel_count()),
            lut,
        }
    }

    /// Adds the linear values of pixels `start .. start + len` of `photo` to `sums`, run by run:
    /// pixels `start + i·k ..` (k of them, the last run cut at `start + len`) to `sums[i]`, one
    /// after the other, channel by channel — the sums [`ToLinear::convert`] and adding would
    /// give, bit for bit, without writing the linear values anywhere (a preview's box filter).
    ///
    /// `scratch` holds the converted span where the samples are not 8-bit RGB.
    ///
    /// # Panics
    /// As [`ToLinear::convert`]; when `sums` has fewer than `len.div_ceil(k)` entries.
    pub fn add_runs(
        &self,
        photo: &Photo,
        (start, len, k): (usize, usize, usize),
        sums: &mut [[f32; 3]],
        scratch: &mut Vec<[f32; 3]>,
    ) {
        let k = k.max(1);
        let runs = len.div_ceil(k);
        assert!(
            sums.len() >= runs,
            "add_runs: {runs} runs, {} sums",
            sums.len()
        );
        if self.layout.depth == BitDepth::U8 && self.ch == 3 && !self.layout.grey {
            assert!(
                photo.layout() == self.layout,
                "ToLinear used on a photo of another layout"
            );
            let lut: &[f32; 256] = self.lut[..].try_into().expect("the 8-bit table");
            let bytes = &photo.image.as_bytes()[start * 3..(start + len) * 3];
            for (run, sum) in bytes.chunks(3 * k).zip(sums.iter_mut()) {
                for px in run.chunks_exact(3) {
                    sum[0] += lut[usize::from(px[0])];
                    sum[1] += lut[usize::from(px[1])];
                    sum[2] += lut[usize::from(px[2])];
                }
            }
            return;
        }
        scratch.resize(len, [0.0; 3]);
        self.convert(photo, start, &mut scratch[..len]);
        sum_runs(&scratch[..len], k, sums);
    }

    /// Pixels `start .. start + out.len()` of `photo` (row-major; a span may cross rows) into
    /// `out`, on the calling thread.
    ///
    /// # Panics
    /// When `photo` is not laid out as the photo the converter was made for, or the span
    /// reaches past its last pixel.
    pub fn convert(&self, photo: &Photo, start: usize, out: &mut [[f32; 3]]) {
        assert!(
            photo.layout() == self.layout,
            "ToLinear used on a photo of another layout"
        );
        let (ch, grey) = (self.ch, self.layout.grey);
        let span = start * ch..(start + out.len()) * ch;
        match self.layout.depth {
            BitDepth::U8 => {
                let samples = &photo.image.as_bytes()[span];
                let lut: &[f32; 256] = self.lut[..].try_into().expect("the 8-bit table");
                if ch == 3 && !grey {
                    // The common case (an RGB photo), the table indexed by the byte itself: no
                    // bounds checks.
                    for (px, dst) in samples.chunks_exact(3).zip(out.iter_mut()) {
                        *dst = [
                            lut[usize::from(px[0])],
                            lut[usize::from(px[1])],
                            lut[usize::from(px[2])],
                        ];
                    }
                } else {
                    samples_to_linear(samples, ch, grey, lut, out);
                }
            }
            BitDepth::U16 => {
                let samples: &[u16] = match &photo.image {
                    DynamicImage::ImageLuma16(b) => b.as_raw(),
                    DynamicImage::ImageLumaA16(b) => b.as_raw(),
                    DynamicImage::ImageRgb16(b) => b.as_raw(),
                    DynamicImage::ImageRgba16(b) => b.as_raw(),
                    _ => unreachable!("layout says 16-bit"),
                };
                samples_to_linear(&samples[span], ch, grey, &self.lut, out);
            }
            BitDepth::F32 => {
                let samples: &[f32] = match &photo.image {
                    DynamicImage::ImageRgb32F(b) => b.as_raw(),
                    DynamicImage::ImageRgba32F(b) => b.as_raw(),
                    _ => unreachable!("layout says float"),
                };
                for (px, dst) in samples[span].chunks_exact(ch).zip(out.iter_mut()) {
                    *dst = std::array::from_fn(|c| {
                        let v = self.transfer.to_linear(px[c]);
                        // Non-finite samples (NaN/inf in an EXR) would poison every sum downstream.
                        if v.is_finite() {
                            v
                        } else {
                            0.0
                        }
                    });
                }
            }
        }
    }
}

impl Photo {
    /// The photo as linear RGB through `transfer` (see [`Transfer::default_for`]).
    pub fn to_linear(&self, transfer: Transfer) -> LinearImage {
        let mut out = LinearImage::new(0, 0);
        self.to_linear_into(transfer, &mut out);
        out
    }

    /// [`Photo::to_linear`] into an existing image, reusing its allocation (resized to the
    /// photo's size). For repeated conversions (the studio re-renders on every slider move) this
    /// saves the page faults of a fresh 12-bytes-a-pixel buffer, most of the cost on a 12 MP photo.
    pub fn to_linear_into(&self, transfer: Transfer, linear: &mut LinearImage) {
        let (w, h) = (self.width(), self.height());
        linear.width = w;
        linear.height = h;
        let n = w as usize * h as usize;
        if linear.data.capacity() < n {
            // A fresh zeroed allocation (the OS's zero pages, no serial fill): every sample is
            // written below, by the threads that convert it, which also take its page faults.
            linear.data = vec![[0.0; 3]; n];
        } else {
            linear.data.resize(n, [0.0; 3]);
        }
        let conv = ToLinear::new(self, transfer);
        let out = &mut linear.data[..];
        if n > PARALLEL_PIXELS {
            out.par_chunks_mut(CHUNK)
                .enumerate()
                .for_each(|(i, o)| conv.convert(self, i * CHUNK, o));
        } else {
            conv.convert(self, 0, out);
        }
    }

    /// The photo as linear RGB over the rectangles `rects` only (`[x, y, width, height]`, clipped
    /// to the photo): those pixels are [`Photo::to_linear`]'s, bit for bit, every other pixel is 0.
    /// For a first look at a large photo that reads a few windows of it (a face's estimate):
    /// the rest of the buffer is the OS's zero pages, never written, so it costs neither the
    /// conversion nor its page faults.
    pub fn to_linear_within(&self, transfer: Transfer, rects: &[[u32; 4]]) -> LinearImage {
        let (w, h) = (self.width(), self.height());
        let mut linear = LinearImage {
            width: w,
            height: h,
            data: vec![[0.0; 3]; w as usize * h as usize],
        };
        let conv = ToLinear::new(self, transfer);
        for &[x, y, rw, rh] in rects {
            let (x0, y0) = (x.min(w) as usize, y.min(h) as usize);
            let x1 = (x0 + rw as usize).min(w as usize);
            let y1 = (y0 + rh as usize).min(h as usize);
            if x1 == x0 || y1 == y0 {
                continue;
            }
            let rows = &mut linear.data[y0 * w as usize..y1 * w as usize];
            rows.par_chunks_mut(w as usize)
                .enumerate()
                .for_each(|(r, row)| {
                    conv.convert(self, (y0 + r) * w as usize + x0, &mut row[x0..x1]);
                });
        }
        linear
    }

    /// The alpha channel as 0..1 values, row-major, if the photo has one.
    pub fn alpha(&self) -> Option<Vec<f32>> {
        if !self.has_alpha() {
            return None;
        }
        let a: Vec<f32> = match &self.image {
            DynamicImage::ImageLumaA8(b) => b.pixels().map(|p| f32::from(p[1]) / 255.0).collect(),
            DynamicImage::ImageRgba8(b) => b.pixels().map(|p| f32::from(p[3]) / 255.0).collect(),
            DynamicImage::ImageLumaA16(b) => {
                b.pixels().map(|p| f32::from(p[1]) / 65535.0).collect()
            }
            DynamicImage::ImageRgba16(b) => b.pixels().map(|p| f32::from(p[3]) / 65535.0).collect(),
            DynamicImage::ImageRgba32F(b) => b.pixels().map(|p| p[3]).collect(),
            other => other.to_rgba32f().pixels().map(|p| p[3]).collect(),
        };
        Some(a)
    }

    /// Encodes `linear` back into the photo's own layout: same bit depth, greyscale stays
    /// greyscale (the channels are averaged, which is exact when they are equal), the photo's
    /// alpha re-attached unchanged. Values are clamped to [0, 1] for integer outputs, then rounded;
    /// float outputs keep values above 1 (negative and NaN become 0).
    pub fn image_from_linear(
        &self,
        linear: &LinearImage,
        transfer: Transfer,
    ) -> Result<DynamicImage, PhotoError> {
        if (linear.width, linear.height) != (self.width(), self.height())
            || linear.data.len() != linear.width as usize * linear.height as usize
        {
            return Err(PhotoError::SizeMismatch {
                name: self.name(),
                width: self.width(),
                height: self.height(),
                got_width: linear.width,
                got_height: linear.height,
            });
        }
        Ok(encode_linear(
            linear,
            self.layout(),
            transfer,
            Some(&self.image),
        ))
    }

    /// Like [`Photo::image_from_linear`], but only the rectangles `rects` (`[x, y, width, height]`,
    /// clipped to the photo) are encoded from `linear`; every other pixel is the photo's own,
    /// bit for bit. For a relit photo whose changes lie inside the faces' windows: outside them
    /// nothing changes (not even by a transfer whose round trip is inexact), and only the windows
    /// pay for the conversion (on a 1 MP portrait about a third of the pixels).
    pub fn image_from_linear_in(
        &self,
        linear: &LinearImage,
        transfer: Transfer,
        rects: &[[u32; 4]],
    ) -> Result<DynamicImage, PhotoError> {
        let full = || self.image_from_linear(linear, transfer);
        if (linear.width, linear.height) != (self.width(), self.height())
            || linear.data.len() != linear.width as usize * linear.height as usize
        {
            return full(); // the size error
        }
        let mut out = self.image.clone();
        // The 8-bit table (64 KiB) only for the RGB photo's in-place path below.
        let enc = matches!(out, DynamicImage::ImageRgb8(_)).then(|| Encoder8::new(transfer));
        for &[x, y, w, h] in rects {
            let (x, y) = (x.min(self.width()), y.min(self.height()));
            let (w, h) = (w.min(self.width() - x), h.min(self.height() - y));
            if w == 0 || h == 0 {
                continue;
            }
            if let (DynamicImage::ImageRgb8(buf), Some(enc)) = (&mut out, &enc) {
                // The common case (an RGB photo): each row of the window encoded in place, the
                // bytes `encode_linear` gives, without the window's copies.
                let stride = linear.width as usize;
                let (x, y, w) = (x as usize, y as usize, w as usize);
                let rows = &mut buf.as_mut()[y * stride * 3..(y + h as usize) * stride * 3];
                rows.par_chunks_mut(stride * 3)
                    .enumerate()
                    .for_each(|(r, row)| {
                        let src = &linear.data[(y + r) * stride + x..(y + r) * stride + x + w];
                        for (p, d) in src.iter().zip(row[x * 3..(x + w) * 3].chunks_exact_mut(3)) {
                            d[0] = enc.encode(p[0]);
                            d[1] = enc.encode(p[1]);
                            d[2] = enc.encode(p[2]);
                        }
                    });
                continue;
            }
            let mut sub = LinearImage::new(w, h);
            let stride = linear.width as usize;
            for (r, row) in sub.data.chunks_exact_mut(w as usize).enumerate() {
                let start = (y as usize + r) * stride + x as usize;
                row.copy_from_slice(&linear.data[start..start + w as usize]);
            }
            let alpha = self.image.crop_imm(x, y, w, h);
            let enc = encode_linear(&sub, self.layout(), transfer, Some(&alpha));
            if !paste(&mut out, &enc, x, y) {
                return full(); // a layout the window cannot be pasted into: convert it all
            }
        }
        Ok(out)
    }

    /// The upright photo as 8-bit RGB, borrowed when it already is RGB8 (no copy: most JPEGs),
    /// converted like [`Photo::to_rgb8`] otherwise.
    pub fn rgb8(&self) -> std::borrow::Cow<'_, RgbImage> {
        match &self.image {
            DynamicImage::ImageRgb8(b) => std::borrow::Cow::Borrowed(b),
            _ => std::borrow::Cow::Owned(self.to_rgb8()),
        }
    }

    /// The upright photo as 8-bit RGB (for the face detector and previews). A copy of the buffer
    /// for RGB8 photos; other layouts are converted by `image` (16 → 8 bits by rounding, grey
    /// replicated, alpha dropped). No transfer is applied: the detector wants display values.
    pub fn to_rgb8(&self) -> RgbImage {
        match &self.image {
            DynamicImage::ImageRgb8(b) => b.clone(),
            DynamicImage::ImageLuma8(b) => {
                let (w, h) = b.dimensions();
                let mut out = vec![0u8; b.as_raw().len() * 3];
                map_chunks(b.as_raw(), 1, &mut out, 3, |s, o| {
                    for (v, d) in s.iter().zip(o.chunks_exact_mut(3)) {
                        d.fill(*v);
                    }
                });
                RgbImage::from_raw(w, h, out).expect("3 samples a pixel")
            }
            DynamicImage::ImageRgba8(b) => {
                let (w, h) = b.dimensions();
                let mut out = vec![0u8; w as usize * h as usize * 3];
                map_chunks(b.as_raw(), 4, &mut out, 3, |s, o| {
                    for (p, d) in s.chunks_exact(4).zip(o.chunks_exact_mut(3)) {
                        d.copy_from_slice(&p[..3]);
                    }
                });
                RgbImage::from_raw(w, h, out).expect("3 samples a pixel")
            }
            other => other.to_rgb8(),
        }
    }
}

/// Copies `src` into `dst` at (x, y) in their own sample type (`imageops::replace` on two
/// `DynamicImage`s would go through 8-bit RGBA and lose 16-bit and float precision). False when
/// the two layouts differ.
fn paste(dst: &mut DynamicImage, src: &DynamicImage, x: u32, y: u32) -> bool {
    use image::imageops::replace;
    use DynamicImage as D;
    let (x, y) = (i64::from(x), i64::from(y));
    match (dst, src) {
        (D::ImageLuma8(d), D::ImageLuma8(s)) => replace(d, s, x, y),
        (D::ImageLumaA8(d), D::ImageLumaA8(s)) => replace(d, s, x, y),
        (D::ImageRgb8(d), D::ImageRgb8(s)) => replace(d, s, x, y),
        (D::ImageRgba8(d), D::ImageRgba8(s)) => replace(d, s, x, y),
        (D::ImageLuma16(d), D::ImageLuma16(s)) => replace(d, s, x, y),
        (D::ImageLumaA16(d), D::ImageLumaA16(s)) => replace(d, s, x, y),
        (D::ImageRgb16(d), D::ImageRgb16(s)) => replace(d, s, x, y),
        (D::ImageRgba16(d), D::ImageRgba16(s)) => replace(d, s, x, y),
        (D::ImageRgb32F(d), D::ImageRgb32F(s)) => replace(d, s, x, y),
        (D::ImageRgba32F(d), D::ImageRgba32F(s)) => replace(d, s, x, y),
        _ => return false,
    }
    true
}

/// Encodes a linear image into `layout` through `transfer`; `alpha_from` (same size) supplies the
/// alpha channel when the layout has one (opaque otherwise). See [`Photo::image_from_linear`].
pub fn encode_linear(
    linear: &LinearImage,
    layout: Layout,
    transfer: Transfer,
    alpha_from: Option<&DynamicImage>,
) -> DynamicImage {
    let (w, h) = (linear.width, linear.height);
    let n = w as usize * h as usize;
    let data = &linear.data[..n];
    // Grey outputs take the channel mean: exact for the replicated grey of `to_linear`, and the
    // luminance-neutral choice when an edit coloured a grey photo.
    let grey_of = |p: &[f32; 3]| (p[0] + p[1] + p[2]) * (1.0 / 3.0);
    let alpha_same_size = alpha_from.filter(|a| a.width() == w && a.height() == h);
    match layout.depth {
        BitDepth::U8 => {
            let enc = Encoder8::new(transfer);
            let ch = if layout.grey { 1 } else { 3 };
            let mut out = vec![0u8; n * ch];
            map_chunks(data, 1, &mut out, ch, |s, o| {
                if layout.grey {
                    for (p, d) in s.iter().zip(o.iter_mut()) {
                        *d = enc.encode(grey_of(p));
                    }
                } else {
                    for (p, d) in s.iter().zip(o.chunks_exact_mut(3)) {
                        d[0] = enc.encode(p[0]);
                        d[1] = enc.encode(p[1]);
                        d[2] = enc.encode(p[2]);
                    }
                }
            });
            match (layout.grey, layout.alpha) {
                (true, false) => {
                    DynamicImage::ImageLuma8(ImageBuffer::from_raw(w, h, out).unwrap())
                }
                (false, false) => {
                    DynamicImage::ImageRgb8(ImageBuffer::from_raw(w, h, out).unwrap())
                }
                (true, true) => {
                    let a = alpha_same_size.map(|a| a.to_luma_alpha8());
                    let mut b = ImageBuffer::<LumaA<u8>, _>::new(w, h);
                    for (i, p) in b.pixels_mut().enumerate() {
                        let al = a.as_ref().map_or(255, |a| a.as_raw()[i * 2 + 1]);
                        *p = LumaA([out[i], al]);
                    }
                    DynamicImage::ImageLumaA8(b)
                }
                (false, true) => {
                    let a = alpha_same_size.map(|a| a.to_rgba8());
                    let mut b = ImageBuffer::<Rgba<u8>, _>::new(w, h);
                    for (i, p) in b.pixels_mut().enumerate() {
                        let al = a.as_ref().map_or(255, |a| a.as_raw()[i * 4 + 3]);
                        *p = Rgba([out[i * 3], out[i * 3 + 1], out[i * 3 + 2], al]);
                    }
                    DynamicImage::ImageRgba8(b)
                }
            }
        }
        BitDepth::U16 => {
            let ch = if layout.grey { 1 } else { 3 };
            let mut out = vec![0u16; n * ch];
            map_chunks(data, 1, &mut out, ch, |s, o| {
                if layout.grey {
                    for (p, d) in s.iter().zip(o.iter_mut()) {
                        *d = encode16(transfer, grey_of(p));
                    }
                } else {
                    for (p, d) in s.iter().zip(o.chunks_exact_mut(3)) {
                        for c in 0..3 {
                            d[c] = encode16(transfer, p[c]);
                        }
                    }
                }
            });
            match (layout.grey, layout.alpha) {
                (true, false) => {
                    DynamicImage::ImageLuma16(ImageBuffer::from_raw(w, h, out).unwrap())
                }
                (false, false) => {
                    DynamicImage::ImageRgb16(ImageBuffer::from_raw(w, h, out).unwrap())
                }
                (true, true) => {
                    let a = alpha_same_size.map(|a| a.to_luma_alpha16());
                    let mut b = ImageBuffer::<LumaA<u16>, _>::new(w, h);
                    for (i, p) in b.pixels_mut().enumerate() {
                        let al = a.as_ref().map_or(u16::MAX, |a| a.as_raw()[i * 2 + 1]);
                        *p = LumaA([out[i], al]);
                    }
                    DynamicImage::ImageLumaA16(b)
                }
                (false, true) => {
                    let a = alpha_same_size.map(|a| a.to_rgba16());
                    let mut b = ImageBuffer::<Rgba<u16>, _>::new(w, h);
                    for (i, p) in b.pixels_mut().enumerate() {
                        let al = a.as_ref().map_or(u16::MAX, |a| a.as_raw()[i * 4 + 3]);
                        *p = Rgba([out[i * 3], out[i * 3 + 1], out[i * 3 + 2], al]);
                    }
                    DynamicImage::ImageRgba16(b)
                }
            }
        }
        BitDepth::F32 => {
            // `image` has no float greyscale: grey float photos do not occur (decoders give RGB).
            let f = |l: f32| {
                let v = transfer.from_linear(l);
                if v.is_finite() {
                    v.max(0.0)
                } else {
                    0.0
                }
            };
            if layout.alpha {
                let a = alpha_same_size.map(|a| a.to_rgba32f());
                let mut b = ImageBuffer::<Rgba<f32>, _>::new(w, h);
                for (i, p) in b.pixels_mut().enumerate() {
                    let q = data[i];
                    let al = a.as_ref().map_or(1.0, |a| a.as_raw()[i * 4 + 3]);
                    *p = Rgba([f(q[0]), f(q[1]), f(q[2]), al]);
                }
                DynamicImage::ImageRgba32F(b)
            } else {
                let mut b = ImageBuffer::<Rgb<f32>, _>::new(w, h);
                for (i, p) in b.pixels_mut().enumerate() {
                    let q = data[i];
                    *p = Rgb([f(q[0]), f(q[1]), f(q[2])]);
                }
                DynamicImage::ImageRgb32F(b)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The bin table gives exactly the binary-search count, and that is the rounded curve.
    #[test]
    fn encoder8_equals_rounding_the_curve() {
        for t in [
            Transfer::Srgb,
            Transfer::Linear,
            Transfer::Gamma(2.2),
            Transfer::Gamma(0.1),
            Transfer::Gamma(10.0),
        ] {
            let enc = Encoder8::new(t);
            let mut off_by_rounding = 0;
            let n = 200_000;
            for i in 0..=n {
                // Uniform in [-0.1, 1.1] plus a log sweep down to 1e-40.
                let lin = -0.1 + 1.2 * i as f32 / n as f32;
                let tiny = 10f32.powf(-40.0 * i as f32 / n as f32);
                for l in [lin, tiny] {
                    let exact = enc.th.partition_point(|&x| x <= l) as u8;
                    assert_eq!(enc.encode(l), exact, "{t:?} l={l:e}");
                    let rounded = (t.from_linear(l).clamp(0.0, 1.0) * 255.0).round() as u8;
                    if rounded != exact {
                        // Only at a threshold, where float error decides the side.
                        assert!(rounded.abs_diff(exact) == 1, "{t:?} l={l:e}");
                        off_by_rounding += 1;
                    }
                }
            }
            assert!(off_by_rounding < 20, "{t:?}: {off_by_rounding} values off");
        }
        assert_eq!(Encoder8::new(Transfer::Srgb).encode(f32::NAN), 0);
        assert_eq!(Encoder8::new(Transfer::Srgb).encode(f32::INFINITY), 255);
    }

    fn photos() -> Vec<Photo> {
        let (w, h) = (300u32, 257u32);
        let v = |x: u32, y: u32, c: u32| (x * 7 + y * 13 + c * 71) % 256;
        let rgb8 =
            image::RgbImage::from_fn(w, h, |x, y| image::Rgb([0, 1, 2].map(|c| v(x, y, c) as u8)));
        let grey16 = image::ImageBuffer::<LumaA<u16>, Vec<u16>>::from_fn(w, h, |x, y| {
            LumaA([(v(x, y, 0) * 257 + x) as u16, 9])
        });
        let float = Rgb32FImage::from_fn(w, h, |x, y| {
            Rgb([0, 1, 2].map(|c| v(x, y, c) as f32 / 200.0))
        });
        [
            DynamicImage::ImageRgb8(rgb8),
            DynamicImage::ImageLumaA16(grey16),
            DynamicImage::ImageRgb32F(float),
        ]
        .into_iter()
        .map(|i| Photo::from_image(i, "test", &crate::Limits::default()).unwrap())
        .collect()
    }

    /// Converted over windows, a photo has the whole conversion's pixels there and 0 elsewhere;
    /// any span converted alone is the same pixels.
    #[test]
    fn windows_and_spans_are_the_whole_conversion() {
        for photo in photos() {
            for t in [Transfer::Srgb, Transfer::Gamma(1.8), Transfer::Linear] {
                let whole = photo.to_linear(t);
                let rects = [[10, 20, 50, 40], [280, 250, 100, 100], [40, 30, 5, 100]];
                let within = photo.to_linear_within(t, &rects);
                assert_eq!((within.width, within.height), (whole.width, whole.height));
                let inside = |x: u32, y: u32| {
                    rects
                        .iter()
                        .any(|&[rx, ry, rw, rh]| x >= rx && x < rx + rw && y >= ry && y < ry + rh)
                };
                let mut seen = 0;
                for y in 0..whole.height {
                    for x in 0..whole.width {
                        let i = (y * whole.width + x) as usize;
                        if inside(x, y) {
                            assert_eq!(within.data[i], whole.data[i], "{x},{y} {t:?}");
                            seen += 1;
                        } else {
                            assert_eq!(within.data[i], [0.0; 3], "{x},{y} {t:?}");
                        }
                    }
                }
                assert!(seen > 2000);
                let conv = ToLinear::new(&photo, t);
                let mut span = vec![[0.0; 3]; 777];
                conv.convert(&photo, 1234, &mut span);
                assert_eq!(&span[..], &whole.data[1234..1234 + 777]);
                // Runs of 7 (the last one short), added to sums that hold something already.
                let mut runs = vec![[0.5f32, 0.25, 1.0]; 777usize.div_ceil(7)];
                let mut want = runs.clone();
                conv.add_runs(&photo, (1234, 777, 7), &mut runs, &mut Vec::new());
                for (run, sum) in whole.data[1234..1234 + 777].chunks(7).zip(want.iter_mut()) {
                    for p in run {
                        for c in 0..3 {
                            sum[c] += p[c];
                        }
                    }
                }
                assert!(runs == want, "{t:?}: runs differ");
                assert!(whole.data.iter().any(|p| p[0] > 0.1));
            }
        }
    }
}
