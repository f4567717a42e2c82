//! The textures the editor's shader relights from: the photo and, for each face, its normals and
//! soft mask, at screen resolution (longest side ≤ 2048 px by default).
//!
//! The shader computes the paper's ratio image I′ = I · E′(n)/E(n) (eq. 8 / 13) per pixel, so it
//! needs I (the photo, 8-bit sRGB, linearized in the shader with the same curve as the Rust code),
//! n (camera-frame normals) and the blend mask. A photo larger than the preview is reduced by an
//! integer box filter in linear light; at factor 1 the preview is the photo itself, byte for byte
//! for an 8-bit sRGB input, so the shader and `relight apply` see the same data.

use rayon::prelude::*;

use super::engine::Analysis;

/// The preview of one face: normals and mask over a window of the preview image.
pub struct FacePreview {
    /// Window in preview pixels: x0, y0, width, height.
    pub window: [u32; 4],
    /// `width × height` texels of [nx, ny, nz, mask], row-major, top row first.
    pub texels: Vec<[f32; 4]>,
    /// `width × height` shares of skin (the ratio's bound applies there, as in
    /// `relight::bound_ratio`): 0 or 1 at factor 1, the box-filtered share otherwise.
    pub skin: Vec<f32>,
}

/// The preview of a photo.
pub struct Preview {
    /// Preview width.
    pub width: u32,
    /// Preview height.
    pub height: u32,
    /// Full-resolution pixels per preview pixel, along each axis.
    pub factor: u32,
    /// 8-bit sRGB RGBA (alpha 255), row-major, top row first.
    pub rgba: Vec<u8>,
    /// One per face of the analysis, same order.
    pub faces: Vec<FacePreview>,
}

/// The reduction factor that brings the longest side to at most `side`.
pub fn factor_for(width: u32, height: u32, side: u32) -> u32 {
    let longest = width.max(height).max(1);
    longest.div_ceil(side.max(1)).max(1)
}

/// sRGB transfer (IEC 61966-2-1), linear → encoded, clamped to [0, 1].
pub fn srgb_encode(v: f32) -> f32 {
    let v = v.clamp(0.0, 1.0);
    if v <= 0.003_130_8 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    }
}

fn to_u8(v: f32) -> u8 {
    (srgb_encode(v) * 255.0 + 0.5) as u8
}

/// [`to_u8`] without a `powf` per value: the 255 linear values where the byte steps up, found
/// once by bisection on [`to_u8`] itself, then a binary search per value. Same bytes exactly.
struct SrgbEncoder {
    steps: [f32; 255],
}

impl SrgbEncoder {
    fn new() -> SrgbEncoder {
        let mut steps = [0.0f32; 255];
        for (b, s) in steps.iter_mut().enumerate() {
            // The smallest linear value whose byte is > b.
            let (mut lo, mut hi) = (0.0f32, 1.0f32);
            for _ in 0..40 {
                let mid = 0.5 * (lo + hi);
                if to_u8(mid) > b as u8 {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            *s = hi;
        }
        SrgbEncoder { steps }
    }

    fn byte(&self, v: f32) -> u8 {
        if v.is_nan() {
            return to_u8(v);
        }
        self.steps.partition_point(|&s| s <= v) as u8
    }
}

/// Builds the preview of `a` with the longest side at most `side`.
pub fn build(a: &Analysis, side: u32) -> Preview {
    let k = factor_for(a.width, a.height, side);
    let (w, h) = (a.width as usize, a.height as usize);
    let pw = (a.width.div_ceil(k)) as usize;
    let ph = (a.height.div_ceil(k)) as usize;
    let ku = k as usize;
    let linear = a.linear.pixels();
    let encode = SrgbEncoder::new();
    let mut rgba = vec![0u8; pw * ph * 4];
    // Rows in parallel: a 12-megapixel photo is 150 MB of f32 to average.
    rgba.par_chunks_mut(pw * 4)
        .enumerate()
        .for_each(|(py, row)| {
            let ys = py * ku..((py + 1) * ku).min(h);
            for (px, o) in row.chunks_exact_mut(4).enumerate() {
                let mut sum = [0.0f32; 3];
                let xs = px * ku..((px + 1) * ku).min(w);
                for y in ys.clone() {
                    for p in &linear[y * w + xs.start..y * w + xs.end] {
                        sum[0] += p[0];
                        sum[1] += p[1];
                        sum[2] += p[2];
                    }
                }
                let n = (ys.len() * xs.len()).max(1) as f32;
                for c in 0..3 {
                    o[c] = encode.byte(sum[c] / n);
                }
                o[3] = 255;
            }
        });
    let faces = a
        .faces
        .iter()
        .map(|f| face_preview(&f.maps, k, pw as u32, ph as u32))
        .collect();
    Preview {
        width: pw as u32,
        height: ph as u32,
        factor: k,
        rgba,
        faces,
    }
}

fn face_preview(m: &relight::FaceMaps, k: u32, pw: u32, ph: u32) -> FacePreview {
    let win = m.window;
    let x0 = win.x0 / k;
    let y0 = win.y0 / k;
    let x1 = (win.x0 + win.width).div_ceil(k).min(pw);
    let y1 = (win.y0 + win.height).div_ceil(k).min(ph);
    let (ww, wh) = (x1.saturating_sub(x0), y1.saturating_sub(y0));
    let mut texels = vec![[0.0f32; 4]; (ww * wh) as usize];
    let mut skin = vec![0.0f32; (ww * wh) as usize];
    let area = (k * k) as f32;
    for py in y0..y1 {
        for px in x0..x1 {
            let mut nsum = [0.0f32; 3];
            let mut msum = 0.0f32;
            let mut ssum = 0.0f32;
            for y in py * k..(py + 1) * k {
                for x in px * k..(px + 1) * k {
                    if x < win.x0
                        || y < win.y0
                        || x >= win.x0 + win.width
                        || y >= win.y0 + win.height
                    {
                        continue;
                    }
                    let i = ((y - win.y0) * win.width + (x - win.x0)) as usize;
                    let nn = m.normals[i];
                    nsum[0] += nn[0];
                    nsum[1] += nn[1];
                    nsum[2] += nn[2];
                    msum += m.mask[i];
                    ssum += f32::from(u8::from(m.region[i] == relight::Region::Skin as u8));
                }
            }
            skin[((py - y0) * ww + (px - x0)) as usize] = ssum / area;
            let len = (nsum[0] * nsum[0] + nsum[1] * nsum[1] + nsum[2] * nsum[2]).sqrt();
            let t = &mut texels[((py - y0) * ww + (px - x0)) as usize];
            if k == 1 {
                // Factor 1: the maps themselves, untouched, so preview and export agree exactly.
                *t = [nsum[0], nsum[1], nsum[2], msum];
            } else if len > 1e-6 {
                *t = [nsum[0] / len, nsum[1] / len, nsum[2] / len, msum / area];
            }
        }
    }
    FacePreview {
        window: [x0, y0, ww, wh],
        texels,
        skin,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn factor_brings_the_longest_side_under_the_limit() {
        assert_eq!(factor_for(512, 512, 2048), 1);
        assert_eq!(factor_for(2048, 100, 2048), 1);
        assert_eq!(factor_for(2049, 100, 2048), 2);
        assert_eq!(factor_for(4000, 3000, 2048), 2);
        assert_eq!(factor_for(100, 9000, 2048), 5);
    }

    #[test]
    fn the_encoder_table_gives_the_same_bytes_as_powf() {
        let e = SrgbEncoder::new();
        for i in 0..=200_000 {
            let v = i as f32 / 150_000.0 - 0.1;
            assert_eq!(e.byte(v), to_u8(v), "at {v}");
        }
        for b in 0..255 {
            let s = e.steps[b];
            assert_eq!(e.byte(s), to_u8(s));
            let below = f32::from_bits(s.to_bits() - 1);
            assert_eq!(e.byte(below), to_u8(below));
        }
    }

    #[test]
    fn srgb_round_trip_keeps_every_8_bit_value() {
        for b in 0..=255u8 {
            let c = b as f32 / 255.0;
            let lin = if c <= 0.04045 {
                c / 12.92
            } else {
                ((c + 0.055) / 1.055).powf(2.4)
            };
            assert_eq!(to_u8(lin), b, "byte {b}");
        }
    }
}
