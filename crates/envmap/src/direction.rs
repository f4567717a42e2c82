//! The dominant light direction of a radiance environment map: the direction of its l = 1 band
//! (eq. 14–16: for one distant light, L_1m ∝ (y, z, x) of the light's direction).

use relight_sh::ShRgb;

/// Rec. 709 luminance weights: the direction is that of the brightness, not of one channel.
const LUMA: [f64; 3] = [0.2126, 0.7152, 0.0722];

/// Unit direction (camera frame) of the l = 1 coefficients `(c_11, c_1−1, c_10)`, luminance-weighted.
/// Returns +z (toward the viewer) when the band is zero.
pub fn direction_from_l1(l1: [[f64; 3]; 3]) -> [f32; 3] {
    // l1 = [c(1,-1), c(1,0), c(1,1)] = (y, z, x) components.
    let lum = |c: [f64; 3]| c[0] * LUMA[0] + c[1] * LUMA[1] + c[2] * LUMA[2];
    let (y, z, x) = (lum(l1[0]), lum(l1[1]), lum(l1[2]));
    let len = (x * x + y * y + z * z).sqrt();
    if len.is_nan() || len <= 1e-12 {
        return [0.0, 0.0, 1.0];
    }
    [(x / len) as f32, (y / len) as f32, (z / len) as f32]
}

/// The dominant direction of a map: the direction of its luminance-weighted l = 1 band.
///
/// On a map fitted to a face this is a poor estimate of where the light is (the l = 1 and l = 2
/// terms trade off over the narrow cone of face normals); [`crate::Estimate::light_direction`]
/// comes from a separate clamped-cosine fit, which measures better (see docs/notes/estimation.md).
pub fn dominant_direction(sh: &ShRgb) -> [f32; 3] {
    let f = |i: usize| sh.0[i].map(f64::from);
    direction_from_l1([f(1), f(2), f(3)])
}
