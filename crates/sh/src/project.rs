//! Projecting an equirectangular (lat-long) HDR environment onto the 9 coefficients:
//! `L_lm = ∫ L(ω) Y_lm(ω) dω` (Ramamoorthi & Hanrahan 2001, eq. 7), then `Â_l L_lm` to get the
//! radiance map of a white (albedo 1) diffuse surface (Wen, Liu & Huang eq. 15–16).
//!
//! # The map frame
//! Pixel `(i, j)` of a `w × h` map has its centre at `u = (i + ½)/w`, `v = (j + ½)/h`; the polar
//! angle from "up" is `θ = π v` and the longitude `φ = 2π (u − ½)`. In the **camera frame**
//! (x → image right, y up, z toward the viewer) that pixel looks along
//!
//! ```text
//! d = ( sin θ sin φ,  cos θ,  −sin θ cos φ )
//! ```
//!
//! so the top row is straight up (+y), the centre of the map (u = ½) is −z — the scene the camera
//! looks at, behind the subject — the left and right edges (u = 0, 1) are +z, behind the camera
//! and in front of the face, and u = ¾ is +x. This is how a panorama is seen from inside: panning
//! right moves to larger u. It is also how Poly Haven and most renderers lay their maps out, so an
//! HDR "looks like" the scene behind the person. A `yaw_deg` offset then rotates the environment
//! about +y with the sign of [`crate::rotate::Rotation::yaw`] (positive: what was in front of the
//! face moves to the image's right).
//!
//! # Weights
//! Each pixel carries its exact solid angle, `(2π / w)·(cos θ_top − cos θ_bottom)` for its row
//! (they add up to 4π exactly), while the basis is evaluated at the pixel centre. Non-finite
//! pixel values are refused; negative ones (lossy EXR compression rings near the sun) are clamped
//! to 0 before projection, because light cannot be negative.

use crate::basis::{basis, ShRgb, SH_COUNT};
use crate::lambert::radiance_from_lighting;
use crate::rotate::{rotate, Rotation};
use rayon::prelude::*;

/// Why a lat-long map could not be projected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProjectError {
    /// Width or height is zero, or the buffer length is not `width × height`.
    #[error("lat-long map: buffer of {len} pixels does not match {width}×{height}")]
    BadSize {
        /// Declared width.
        width: usize,
        /// Declared height.
        height: usize,
        /// Actual buffer length.
        len: usize,
    },
    /// A pixel is NaN or infinite.
    #[error("lat-long map: pixel ({x}, {y}) is not finite")]
    NotFinite {
        /// Column.
        x: usize,
        /// Row.
        y: usize,
    },
    /// The yaw offset is not finite.
    #[error("lat-long map: yaw {0} is not finite")]
    BadYaw(f64),
}

/// The camera-frame direction of lat-long coordinates `(u, v)` in `[0, 1]²` (see the module docs).
pub fn latlong_direction(u: f64, v: f64) -> [f64; 3] {
    let theta = std::f64::consts::PI * v;
    let phi = 2.0 * std::f64::consts::PI * (u - 0.5);
    let (st, ct) = theta.sin_cos();
    let (sp, cp) = phi.sin_cos();
    [st * sp, ct, -st * cp]
}

/// The lat-long `(u, v)` of a camera-frame unit direction; the inverse of [`latlong_direction`].
pub fn direction_to_latlong(d: [f64; 3]) -> (f64, f64) {
    let v = d[1].clamp(-1.0, 1.0).acos() / std::f64::consts::PI;
    let phi = d[0].atan2(-d[2]);
    let u = phi / (2.0 * std::f64::consts::PI) + 0.5;
    (u, v)
}

/// `L_lm` of a lat-long map of **lighting** (radiance per direction, as an HDR holds it), in the
/// camera frame, rotated by `yaw_deg`.
pub fn project_latlong(
    width: usize,
    height: usize,
    pixels: &[[f32; 3]],
    yaw_deg: f64,
) -> Result<ShRgb, ProjectError> {
    if width == 0 || height == 0 || width.checked_mul(height) != Some(pixels.len()) {
        return Err(ProjectError::BadSize {
            width,
            height,
            len: pixels.len(),
        });
    }
    if !yaw_deg.is_finite() {
        return Err(ProjectError::BadYaw(yaw_deg));
    }
    if let Some(k) = pixels.iter().position(|p| p.iter().any(|c| !c.is_finite())) {
        return Err(ProjectError::NotFinite {
            x: k % width,
            y: k / width,
        });
    }
    // The longitudes of a row are the same for every row: precompute sin/cos φ once.
    let phis: Vec<(f64, f64)> = (0..width)
        .map(|i| {
            let phi = 2.0 * std::f64::consts::PI * ((i as f64 + 0.5) / width as f64 - 0.5);
            phi.sin_cos()
        })
        .collect();
    let dphi = 2.0 * std::f64::consts::PI / width as f64;
    // Rows in parallel, f64 accumulation: a 1024×512 map sums half a million terms.
    let sums = pixels
        .par_chunks(width)
        .enumerate()
        .map(|(j, row)| {
            let t0 = std::f64::consts::PI * j as f64 / height as f64;
            let t1 = std::f64::consts::PI * (j + 1) as f64 / height as f64;
            let weight = dphi * (t0.cos() - t1.cos());
            let (st, ct) = (std::f64::consts::PI * (j as f64 + 0.5) / height as f64).sin_cos();
            let mut acc = [[0.0f64; 3]; SH_COUNT];
            for (p, (sp, cp)) in row.iter().zip(phis.iter()) {
                let d = [(st * sp) as f32, ct as f32, (-st * cp) as f32];
                let b = basis(d);
                let px = [
                    p[0].max(0.0) as f64,
                    p[1].max(0.0) as f64,
                    p[2].max(0.0) as f64,
                ];
                for (a, bi) in acc.iter_mut().zip(b.iter()) {
                    for ch in 0..3 {
                        a[ch] += *bi as f64 * px[ch];
                    }
                }
            }
            for a in acc.iter_mut() {
                for v in a.iter_mut() {
                    *v *= weight;
                }
            }
            acc
        })
        // Summed in row order, not rayon's (whose split follows the threads' timing): the same
        // map gives the same coefficients to the last bit on every run.
        .collect::<Vec<_>>()
        .into_iter()
        .fold([[0.0f64; 3]; SH_COUNT], |mut a, b| {
            for (x, y) in a.iter_mut().zip(b.iter()) {
                for ch in 0..3 {
                    x[ch] += y[ch];
                }
            }
            a
        });
    let mut l = ShRgb::ZERO;
    for (o, s) in l.0.iter_mut().zip(sums.iter()) {
        *o = [s[0] as f32, s[1] as f32, s[2] as f32];
    }
    if yaw_deg != 0.0 {
        l = rotate(&l, &Rotation::yaw(yaw_deg));
    }
    Ok(l)
}

/// The relight coefficients of a lat-long environment: the radiance map `Â_l L_lm` of a white
/// diffuse surface (albedo 1), so a surface facing a light of radiance `r` spanning solid angle
/// `Ω` shows about `r·Ω·cos`, in the map's own units, times `intensity`.
pub fn latlong_to_radiance(
    width: usize,
    height: usize,
    pixels: &[[f32; 3]],
    yaw_deg: f64,
    intensity: f32,
) -> Result<ShRgb, ProjectError> {
    let l = project_latlong(width, height, pixels, yaw_deg)?;
    Ok(radiance_from_lighting(&l, [1.0; 3]).scale(intensity))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f32::consts::PI;

    #[test]
    fn direction_round_trip_and_landmarks() {
        let up = latlong_direction(0.3, 0.0);
        assert!((up[1] - 1.0).abs() < 1e-12);
        let centre = latlong_direction(0.5, 0.5);
        assert!(
            (centre[2] + 1.0).abs() < 1e-12,
            "map centre is −z: {centre:?}"
        );
        let right = latlong_direction(0.75, 0.5);
        assert!((right[0] - 1.0).abs() < 1e-12, "u = 3/4 is +x: {right:?}");
        for (u, v) in [(0.1, 0.2), (0.6, 0.9), (0.8, 0.4)] {
            let (u2, v2) = direction_to_latlong(latlong_direction(u, v));
            assert!((u - u2).abs() < 1e-9 && (v - v2).abs() < 1e-9);
        }
    }

    #[test]
    fn constant_map_projects_to_dc_only() {
        // Radiance 1 everywhere: L00 = √(4π) exactly thanks to the row weights; the other
        // coefficients vanish up to the midpoint rule's O(1/h²) error in θ (Y20 ∝ 3cos²θ − 1 is
        // evaluated at row centres), which must shrink 4× when the height doubles.
        let mut worst = Vec::new();
        for (w, h) in [(64, 32), (128, 64)] {
            let px = vec![[1.0f32; 3]; w * h];
            let l = project_latlong(w, h, &px, 0.0).unwrap();
            assert!((l.0[0][0] - (4.0 * PI).sqrt()).abs() < 1e-5, "{:?}", l.0[0]);
            let m = l.0[1..].iter().map(|c| c[0].abs()).fold(0.0f32, f32::max);
            assert!(m < 3.0 / (h * h) as f32, "{h}: {m}");
            worst.push(m);
        }
        let ratio = worst[0] / worst[1];
        assert!((3.5..4.5).contains(&ratio), "error ratio {ratio}");
    }

    #[test]
    fn bright_pixel_lands_where_the_frame_says() {
        // One bright patch at u = 3/4 on the equator must give a band-1 vector along +x.
        let (w, h) = (128, 64);
        let mut px = vec![[0.0f32; 3]; w * h];
        px[(h / 2) * w + 3 * w / 4] = [100.0; 3];
        let l = project_latlong(w, h, &px, 0.0).unwrap();
        let (x, y, z) = (l.0[3][0], l.0[1][0], l.0[2][0]);
        assert!(x > 10.0 * y.abs() && x > 10.0 * z.abs(), "{x} {y} {z}");
        // Yawing by +90° moves +x to −z (a right-handed turn about +y).
        let l = project_latlong(w, h, &px, 90.0).unwrap();
        let (x, z) = (l.0[3][0], l.0[2][0]);
        assert!(-z > 10.0 * x.abs(), "{x} {z}");
    }

    #[test]
    fn refuses_bad_input() {
        assert!(project_latlong(4, 2, &[[0.0; 3]; 7], 0.0).is_err());
        assert!(project_latlong(0, 0, &[], 0.0).is_err());
        let mut px = vec![[0.0f32; 3]; 8];
        px[5][1] = f32::NAN;
        assert_eq!(
            project_latlong(4, 2, &px, 0.0),
            Err(ProjectError::NotFinite { x: 1, y: 1 })
        );
        let neg = vec![[-1.0f32; 3]; 8];
        assert_eq!(project_latlong(4, 2, &neg, 0.0).unwrap(), ShRgb::ZERO);
    }
}
