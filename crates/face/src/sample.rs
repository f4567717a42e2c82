//! Resampling a rotated square of the photo into a model's input tensor (no paper equation:
//! the input side of the face-geometry stage, before the normals of §3 are rasterized).
//!
//! Both models look at a square region of the photo: the detector at the whole photo letterboxed
//! into a square, the face mesh at a square rotated with the face. The mapping is MediaPipe's
//! (`ImageToTensorCalculator`, OpenCV path): the corners of the output grid map to the corners of
//! the rotated square, in pixel-index coordinates, so output index `j` of `n` samples the photo
//! at `c + S·(j/n − ½)` along each rotated axis. The same mapping is used to project model
//! outputs back ([`Square::to_image`]), so any half-pixel convention cancels exactly.
//!
//! MediaPipe samples bilinearly, which is right up to a 2× reduction. A 12-megapixel photo is
//! reduced 20–30× into a 128² detector input, where one bilinear sample per output pixel
//! would alias badly; there each output pixel averages an `k×k` grid of samples
//! (`k = ceil(reduction / 2)`, at most [`MAX_SUPERSAMPLE`]) spread over its footprint. Those
//! sub-samples are nearest-pixel reads: they lie 1–2 pixels apart, so the grid average is already
//! the area filter, and one tap instead of bilinear's four makes the 12-megapixel case 3× cheaper. This
//! also means the large photo is never copied: the reduced copy is the tensor itself.

use image::RgbImage;

/// At most this many samples per axis per output pixel (16 per pixel): enough to stop
/// aliasing at the reductions met in practice and cheap on a 12-megapixel photo.
pub const MAX_SUPERSAMPLE: usize = 4;

/// A square region of the photo, possibly rotated: centre, side and rotation, in pixels/radians.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Square {
    /// Centre x in image pixels.
    pub cx: f32,
    /// Centre y in image pixels.
    pub cy: f32,
    /// Side length in image pixels.
    pub side: f32,
    /// Rotation in radians (image frame, y down: positive turns x toward y).
    pub rotation: f32,
}

impl Square {
    /// Image position of the point `(u, v)` of the square, with `u, v ∈ [0, 1]` across it.
    pub fn to_image(&self, u: f32, v: f32) -> [f32; 2] {
        let (s, c) = self.rotation.sin_cos();
        let (du, dv) = ((u - 0.5) * self.side, (v - 0.5) * self.side);
        [self.cx + c * du - s * dv, self.cy + s * du + c * dv]
    }
}

/// What lies outside the photo.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Border {
    /// A constant pixel value (0–255, same in every channel): MediaPipe's letterbox (`BORDER_ZERO`).
    Constant(f32),
    /// The nearest edge pixel: for the face-mesh crop, and for padding tight crops.
    Replicate,
}

/// Samples `square` into an `n × n × 3` tensor (row-major, HWC), each channel mapped by
/// `value · scale + offset` (e.g. `1/255, 0` for [0, 1] or `1/127.5, −1` for [−1, 1]).
pub fn sample_square(
    img: &RgbImage,
    square: &Square,
    n: usize,
    border: Border,
    scale: f32,
    offset: f32,
) -> Vec<f32> {
    let mut out = vec![0.0f32; n * n * 3];
    let (w, h) = (img.width() as i64, img.height() as i64);
    if w == 0 || h == 0 || n == 0 {
        return out;
    }
    let raw = img.as_raw();
    let step = square.side / n as f32;
    let k = ((step / 2.0).ceil() as usize).clamp(1, MAX_SUPERSAMPLE);
    let (sin, cos) = square.rotation.sin_cos();
    // One output pixel step along the square's u and v axes, in image pixels.
    let (ux, uy) = (cos * step, sin * step);
    let (vx, vy) = (-sin * step, cos * step);
    // Image position of output index (0, 0): the square's corner.
    let x00 = square.cx - 0.5 * square.side * (cos - sin);
    let y00 = square.cy - 0.5 * square.side * (sin + cos);
    let fetch = |x: i64, y: i64| -> [f32; 3] {
        let (x, y) = match border {
            Border::Replicate => (x.clamp(0, w - 1), y.clamp(0, h - 1)),
            Border::Constant(c) => {
                if x < 0 || y < 0 || x >= w || y >= h {
                    return [c; 3];
                }
                (x, y)
            }
        };
        let i = ((y * w + x) * 3) as usize;
        [raw[i] as f32, raw[i + 1] as f32, raw[i + 2] as f32]
    };
    // The four taps of one bilinear sample. Inside the photo (nearly every tap) the pixels are
    // read directly; only taps touching the border go through `fetch`. `floor` is done by
    // truncation and a correction: on the SSE2 baseline `f32::floor` is a libm call, and this
    // function is the hot loop of the face-mesh input on large photos.
    let wu = w as usize;
    let bilinear = |x: f32, y: f32| -> [f32; 3] {
        let floor = |v: f32| -> (i64, f32) {
            let t = v as i64;
            let t = if (t as f32) > v { t - 1 } else { t };
            (t, v - t as f32)
        };
        let ((x0, fx), (y0, fy)) = (floor(x), floor(y));
        let (a, b, c, d) = if x0 >= 0 && y0 >= 0 && x0 + 1 < w && y0 + 1 < h {
            let i = (y0 as usize * wu + x0 as usize) * 3;
            let j = i + wu * 3;
            let px = |k: usize| [raw[k] as f32, raw[k + 1] as f32, raw[k + 2] as f32];
            (px(i), px(i + 3), px(j), px(j + 3))
        } else {
            (
                fetch(x0, y0),
                fetch(x0 + 1, y0),
                fetch(x0, y0 + 1),
                fetch(x0 + 1, y0 + 1),
            )
        };
        let mut p = [0.0; 3];
        for ch in 0..3 {
            let top = a[ch] + (b[ch] - a[ch]) * fx;
            let bot = c[ch] + (d[ch] - c[ch]) * fx;
            p[ch] = top + (bot - top) * fy;
        }
        p
    };
    // Sub-sample offsets within one output pixel, symmetric about its sample point.
    let offs: Vec<f32> = (0..k).map(|i| (i as f32 + 0.5) / k as f32 - 0.5).collect();
    let norm = scale / (k * k) as f32;
    for i in 0..n {
        for j in 0..n {
            let mut acc = [0.0f32; 3];
            for &di in &offs {
                for &dj in &offs {
                    let (fj, fi) = (j as f32 + dj, i as f32 + di);
                    let x = x00 + fj * ux + fi * vx;
                    let y = y00 + fj * uy + fi * vy;
                    let p = if k == 1 {
                        bilinear(x, y)
                    } else {
                        fetch(
                            (x + 0.5) as i64 - (x < -0.5) as i64,
                            (y + 0.5) as i64 - (y < -0.5) as i64,
                        )
                    };
                    acc[0] += p[0];
                    acc[1] += p[1];
                    acc[2] += p[2];
                }
            }
            let o = (i * n + j) * 3;
            out[o] = acc[0] * norm + offset;
            out[o + 1] = acc[1] * norm + offset;
            out[o + 2] = acc[2] * norm + offset;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identity_square_reproduces_pixels() {
        // A square exactly over a 4×4 image, 4 samples: output j samples x = 2 + 4(j/4 − ½) = j.
        let img = RgbImage::from_fn(4, 4, |x, y| image::Rgb([(x * 10) as u8, (y * 10) as u8, 7]));
        let sq = Square {
            cx: 2.0,
            cy: 2.0,
            side: 4.0,
            rotation: 0.0,
        };
        let t = sample_square(&img, &sq, 4, Border::Replicate, 1.0, 0.0);
        for i in 0..4 {
            for j in 0..4 {
                let o = (i * 4 + j) * 3;
                assert_eq!(
                    [t[o], t[o + 1], t[o + 2]],
                    [j as f32 * 10.0, i as f32 * 10.0, 7.0]
                );
            }
        }
    }

    #[test]
    fn rotation_by_quarter_turn_transposes() {
        let img = RgbImage::from_fn(4, 4, |x, y| image::Rgb([(x * 10) as u8, (y * 10) as u8, 0]));
        let sq = Square {
            cx: 2.0,
            cy: 2.0,
            side: 4.0,
            rotation: std::f32::consts::FRAC_PI_2,
        };
        let t = sample_square(&img, &sq, 4, Border::Replicate, 1.0, 0.0);
        // u axis now points down the image: output (i, j) samples x = 4 − i, y = j (clamped).
        for i in 0..4 {
            for j in 0..4 {
                let o = (i * 4 + j) * 3;
                let ex = (4 - i as i32).min(3) as f32 * 10.0;
                assert!((t[o] - ex).abs() < 1e-3, "({i},{j}) {} vs {ex}", t[o]);
                assert!((t[o + 1] - j as f32 * 10.0).abs() < 1e-3);
            }
        }
    }

    #[test]
    fn constant_border_outside() {
        let img = RgbImage::from_pixel(2, 2, image::Rgb([200, 200, 200]));
        let sq = Square {
            cx: 1.0,
            cy: 1.0,
            side: 40.0,
            rotation: 0.0,
        };
        let t = sample_square(&img, &sq, 4, Border::Constant(0.0), 1.0, 0.0);
        assert_eq!(t[0], 0.0);
    }

    #[test]
    fn to_image_matches_sampling_grid() {
        let sq = Square {
            cx: 50.0,
            cy: 40.0,
            side: 20.0,
            rotation: 0.3,
        };
        let c = sq.to_image(0.5, 0.5);
        assert!((c[0] - 50.0).abs() < 1e-5 && (c[1] - 40.0).abs() < 1e-5);
        let a = sq.to_image(1.0, 0.5);
        assert!((a[0] - (50.0 + 10.0 * 0.3f32.cos())).abs() < 1e-4);
        assert!((a[1] - (40.0 + 10.0 * 0.3f32.sin())).abs() < 1e-4);
    }
}
