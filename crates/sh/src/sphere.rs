//! The lit sphere: a radiance environment map drawn as the white diffuse sphere it describes,
//! seen from the camera — the insets under the photos of Wen, Liu & Huang's Fig. 5 ("below each
//! image, we show the corresponding rotated radiance environment map"), `I_sphere(n)` of eq. 2
//! and 16 — and the same map unrolled as a lat-long picture. Rendered into an in-memory sRGB
//! buffer; encoding and writing it is the photo crate's job.
//!
//! # What you see
//! * Sphere: an orthographic view along −z, so the pixel at `(x, y)` of the disc shows the normal
//!   `(x, y, √(1 − x² − y²))` (camera frame: right, up, toward you). A light from the image's right
//!   lights the sphere's right side, as it would the face.
//! * Lat-long: `2s × s` pixels in the map frame of [`crate::project`] (centre column = −z, behind
//!   the subject; left/right edges = +z, in front of the face; top = up), so the lat-long view of an
//!   HDR's coefficients looks like a very blurred copy of the HDR itself.
//! * Tone: linear radiance times the exposure, clamped to [0, 1] and encoded by the caller's curve
//!   ([`Encode`]: sRGB, IEC 61966-2-1, from relight-photo).
//!   [`Exposure::Auto`] maps the brightest channel shown to 1.0 and then applies the EV offset;
//!   [`Exposure::Fixed`] multiplies by 2^EV only, so at EV 0 the sphere shows relight's units
//!   directly (1.0 = the photo's white). Negative radiance (non-physical coefficients) shows
//!   black: see [`crate::plausible`] to measure it.
//! * Edges are anti-aliased with 4×4 supersampling of the pixels the outline crosses; outside the
//!   sphere is a neutral dark grey, so a black (unlit) side of the sphere is still visible.

use crate::basis::ShRgb;
use crate::project::latlong_direction;

/// Largest picture side accepted (a 4096² sphere is 48 MiB of RGB8).
pub const MAX_SIZE: u32 = 4096;

/// Background outside the sphere, sRGB 8-bit (neutral, dark enough that the lit side stands out
/// and light enough that the unlit side's outline stays visible).
pub const BACKGROUND: [u8; 3] = [40, 40, 40];

/// How bright to draw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Exposure {
    /// Brightest channel shown → 1.0, then `ev` stops more (+) or less (−).
    Auto {
        /// Offset in stops.
        ev: f32,
    },
    /// Linear × 2^`ev` (EV 0: 1.0 = the photo's white is drawn white).
    Fixed {
        /// Exposure in stops.
        ev: f32,
    },
}

impl Default for Exposure {
    fn default() -> Self {
        Exposure::Auto { ev: 0.0 }
    }
}

/// An 8-bit sRGB picture, row-major, top row first.
#[derive(Debug, Clone, PartialEq)]
pub struct Picture {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width × height` pixels.
    pub pixels: Vec<[u8; 3]>,
    /// The linear multiplier that was applied before encoding (what auto exposure chose).
    pub scale: f32,
}

/// Why a picture could not be drawn.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PictureError {
    /// The size is 0 or above [`MAX_SIZE`].
    #[error("picture size must be 1..={MAX_SIZE}, got {0}")]
    BadSize(u32),
    /// The exposure is not finite.
    #[error("exposure must be a finite number of stops, got {0}")]
    BadExposure(f32),
    /// The coefficients contain NaN or infinity.
    #[error("lighting coefficients are not finite")]
    NotFinite,
}

/// The picture's encoding: a linear value, clamped to [0, 1], to an encoded value in [0, 1]. The
/// caller passes the workspace's one sRGB curve, `relight_photo::srgb_encode` (this crate does no
/// colour management of its own).
pub type Encode = fn(f32) -> f32;

fn to_u8(encode: Encode, v: f32) -> u8 {
    (encode(v) * 255.0 + 0.5) as u8
}

fn check(sh: &ShRgb, size: u32, exposure: Exposure) -> Result<f32, PictureError> {
    if size == 0 || size > MAX_SIZE {
        return Err(PictureError::BadSize(size));
    }
    let ev = match exposure {
        Exposure::Auto { ev } | Exposure::Fixed { ev } => ev,
    };
    if !ev.is_finite() {
        return Err(PictureError::BadExposure(ev));
    }
    if !sh.is_finite() {
        return Err(PictureError::NotFinite);
    }
    Ok(ev)
}

fn scale_for(exposure: Exposure, peak: f32) -> f32 {
    match exposure {
        Exposure::Fixed { ev } => 2f32.powf(ev),
        Exposure::Auto { ev } => {
            let base = if peak > 1e-20 { 1.0 / peak } else { 1.0 };
            base * 2f32.powf(ev)
        }
    }
}

/// The sphere, `size × size` pixels.
pub fn sphere_picture(
    sh: &ShRgb,
    size: u32,
    exposure: Exposure,
    encode: Encode,
) -> Result<Picture, PictureError> {
    check(sh, size, exposure)?;
    let s = size as usize;
    const SUB: usize = 4;
    // Per pixel: linear radiance averaged over the covered subsamples, and the coverage.
    let mut lin = vec![([0.0f32; 3], 0.0f32); s * s];
    let mut peak = 0.0f32;
    for j in 0..s {
        for i in 0..s {
            let at = |fx: f32, fy: f32| {
                let x = 2.0 * (i as f32 + fx) / s as f32 - 1.0;
                let y = 1.0 - 2.0 * (j as f32 + fy) / s as f32;
                (x, y, x * x + y * y)
            };
            // Whole pixel inside or outside the disc? Test its four corners and centre.
            let corners = [at(0.0, 0.0), at(1.0, 0.0), at(0.0, 1.0), at(1.0, 1.0)];
            let inside = corners.iter().filter(|c| c.2 <= 1.0).count();
            let samples: Vec<(f32, f32)> = if inside == 4 {
                vec![(0.5, 0.5)]
            } else if inside == 0 && at(0.5, 0.5).2 > 1.0 && s > 2 {
                vec![]
            } else {
                (0..SUB * SUB)
                    .map(|k| {
                        (
                            ((k % SUB) as f32 + 0.5) / SUB as f32,
                            ((k / SUB) as f32 + 0.5) / SUB as f32,
                        )
                    })
                    .collect()
            };
            let mut acc = [0.0f32; 3];
            let mut hit = 0usize;
            for (fx, fy) in &samples {
                let (x, y, r2) = at(*fx, *fy);
                if r2 <= 1.0 {
                    let n = [x, y, (1.0 - r2).sqrt()];
                    let v = sh.eval(n);
                    for ch in 0..3 {
                        acc[ch] += v[ch].max(0.0);
                    }
                    hit += 1;
                }
            }
            if hit > 0 {
                let a = [
                    acc[0] / hit as f32,
                    acc[1] / hit as f32,
                    acc[2] / hit as f32,
                ];
                peak = peak.max(a[0]).max(a[1]).max(a[2]);
                let coverage = if samples.len() == 1 {
                    1.0
                } else {
                    hit as f32 / samples.len() as f32
                };
                lin[j * s + i] = (a, coverage);
            }
        }
    }
    let scale = scale_for(exposure, peak);
    let bg = BACKGROUND.map(|b| b as f32 / 255.0);
    let pixels = lin
        .iter()
        .map(|(rgb, cov)| {
            // Blend in the encoded domain, as a viewer composites an anti-aliased edge.
            std::array::from_fn(|ch| {
                let fg = encode(rgb[ch] * scale);
                let v = fg * cov + bg[ch] * (1.0 - cov);
                (v * 255.0 + 0.5).clamp(0.0, 255.0) as u8
            })
        })
        .collect();
    Ok(Picture {
        width: size,
        height: size,
        pixels,
        scale,
    })
}

/// The lat-long view, `2·size × size` pixels (see the module docs for the frame).
pub fn latlong_picture(
    sh: &ShRgb,
    size: u32,
    exposure: Exposure,
    encode: Encode,
) -> Result<Picture, PictureError> {
    check(sh, size, exposure)?;
    let (w, h) = (2 * size as usize, size as usize);
    let mut lin = Vec::with_capacity(w * h);
    let mut peak = 0.0f32;
    for j in 0..h {
        for i in 0..w {
            let d = latlong_direction((i as f64 + 0.5) / w as f64, (j as f64 + 0.5) / h as f64);
            let v = sh
                .eval([d[0] as f32, d[1] as f32, d[2] as f32])
                .map(|c| c.max(0.0));
            peak = peak.max(v[0]).max(v[1]).max(v[2]);
            lin.push(v);
        }
    }
    let scale = scale_for(exposure, peak);
    Ok(Picture {
        width: w as u32,
        height: h as u32,
        pixels: lin
            .iter()
            .map(|v| v.map(|c| to_u8(encode, c * scale)))
            .collect(),
        scale,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lights::Light;

    #[test]
    fn light_from_the_right_lights_the_right_side() {
        let sh = Light::Directional {
            direction: [1.0, 0.0, 0.3],
            color: [1.0; 3],
            intensity: 1.0,
        }
        .to_sh()
        .unwrap();
        let p = sphere_picture(&sh, 64, Exposure::default(), relight_photo::srgb_encode).unwrap();
        let px = |x: usize, y: usize| p.pixels[y * 64 + x][0];
        assert!(px(56, 32) > px(8, 32) + 100, "{} {}", px(56, 32), px(8, 32));
        assert_eq!(p.pixels[0], BACKGROUND, "corner is background");
        // Auto exposure: the brightest pixel is (almost) white.
        assert!(p.pixels.iter().map(|q| q[0]).max().unwrap() >= 250);
    }

    #[test]
    fn fixed_exposure_shows_relight_units() {
        let sh = Light::Ambient {
            color: [1.0; 3],
            intensity: 0.5,
        }
        .to_sh()
        .unwrap();
        let p = sphere_picture(
            &sh,
            32,
            Exposure::Fixed { ev: 0.0 },
            relight_photo::srgb_encode,
        )
        .unwrap();
        let c = p.pixels[16 * 32 + 16];
        assert_eq!(c[0], to_u8(relight_photo::srgb_encode, 0.5));
        let p = sphere_picture(
            &sh,
            32,
            Exposure::Fixed { ev: 1.0 },
            relight_photo::srgb_encode,
        )
        .unwrap();
        assert_eq!(p.pixels[16 * 32 + 16][0], 255);
    }

    #[test]
    fn latlong_centre_is_behind_the_subject() {
        // Light from −z (behind the subject) is brightest at the centre column.
        let sh = Light::Directional {
            direction: [0.0, 0.0, -1.0],
            color: [1.0; 3],
            intensity: 1.0,
        }
        .to_sh()
        .unwrap();
        let p = latlong_picture(&sh, 32, Exposure::default(), relight_photo::srgb_encode).unwrap();
        assert_eq!((p.width, p.height), (64, 32));
        let row = 16 * 64;
        assert!(p.pixels[row + 32][0] > p.pixels[row + 1][0] + 100);
    }

    #[test]
    fn bad_arguments_are_refused() {
        assert!(sphere_picture(
            &ShRgb::ZERO,
            0,
            Exposure::default(),
            relight_photo::srgb_encode
        )
        .is_err());
        assert!(sphere_picture(
            &ShRgb::ZERO,
            MAX_SIZE + 1,
            Exposure::default(),
            relight_photo::srgb_encode
        )
        .is_err());
        assert!(latlong_picture(
            &ShRgb::ZERO,
            8,
            Exposure::Auto { ev: f32::NAN },
            relight_photo::srgb_encode
        )
        .is_err());
        let mut sh = ShRgb::ZERO;
        sh.0[4][1] = f32::INFINITY;
        assert!(sphere_picture(&sh, 8, Exposure::default(), relight_photo::srgb_encode).is_err());
    }
}
