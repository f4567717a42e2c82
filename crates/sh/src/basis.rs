//! The 9 real spherical-harmonic basis functions Y_lm, l ≤ 2 (Ramamoorthi & Hanrahan 2001, eq. 3),
//! and evaluation of a radiance environment map `I(n) = Σ ρ Â_l L_lm Y_lm(n)` (Wen, Liu & Huang eq. 16).

/// Number of coefficients per colour channel (l ≤ 2).
pub const SH_COUNT: usize = 9;

/// Y_00 = 0.282095.
pub const C00: f32 = 0.282_094_8;
/// Y_1m = 0.488603 · (y, z, x).
pub const C1: f32 = 0.488_602_5;
/// Y_2−2, Y_2−1, Y_21 = 1.092548 · (xy, yz, xz).
pub const C2: f32 = 1.092_548_4;
/// Y_20 = 0.315392 · (3z² − 1).
pub const C20: f32 = 0.315_391_57;
/// Y_22 = 0.546274 · (x² − y²).
pub const C22: f32 = 0.546_274_2;

/// The 9 basis functions at a unit direction `n` (camera frame), in the project order.
#[inline]
pub fn basis(n: [f32; 3]) -> [f32; SH_COUNT] {
    let [x, y, z] = n;
    [
        C00,
        C1 * y,
        C1 * z,
        C1 * x,
        C2 * x * y,
        C2 * y * z,
        C20 * (3.0 * z * z - 1.0),
        C2 * x * z,
        C22 * (x * x - y * y),
    ]
}

/// Coefficients of an RGB function on the sphere: `c[i][ch]` multiplies `basis(n)[i]` for channel `ch`.
///
/// In relight this is almost always a radiance environment map (see the crate docs).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct ShRgb(pub [[f32; 3]; SH_COUNT]);

impl ShRgb {
    /// All coefficients zero (no light).
    pub const ZERO: ShRgb = ShRgb([[0.0; 3]; SH_COUNT]);

    /// The map that is `rgb` in every direction (only the (0,0) term).
    pub fn uniform(rgb: [f32; 3]) -> ShRgb {
        let mut s = ShRgb::ZERO;
        s.0[0] = rgb.map(|v| v / C00);
        s
    }

    /// Evaluates the function at unit direction `n`.
    #[inline]
    pub fn eval(&self, n: [f32; 3]) -> [f32; 3] {
        let b = basis(n);
        let mut out = [0.0f32; 3];
        for (bi, ci) in b.iter().zip(self.0.iter()) {
            out[0] += bi * ci[0];
            out[1] += bi * ci[1];
            out[2] += bi * ci[2];
        }
        out
    }

    /// `self + other`, coefficient by coefficient.
    pub fn add(&self, other: &ShRgb) -> ShRgb {
        let mut out = *self;
        for (o, b) in out.0.iter_mut().zip(other.0.iter()) {
            for ch in 0..3 {
                o[ch] += b[ch];
            }
        }
        out
    }

    /// Every coefficient multiplied by `k`.
    pub fn scale(&self, k: f32) -> ShRgb {
        self.scale_rgb([k; 3])
    }

    /// Each channel's coefficients multiplied by its own factor (a colour filter).
    pub fn scale_rgb(&self, k: [f32; 3]) -> ShRgb {
        let mut out = *self;
        for o in out.0.iter_mut() {
            for ch in 0..3 {
                o[ch] *= k[ch];
            }
        }
        out
    }

    /// True when every coefficient is finite.
    pub fn is_finite(&self) -> bool {
        self.0.iter().all(|c| c.iter().all(|v| v.is_finite()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_term_integrates_to_one() {
        // Y00 is orthonormal: a constant 1 function has coefficient sqrt(4π) = 1/C00 ... check eval.
        let mut s = ShRgb::ZERO;
        s.0[0] = [1.0 / C00; 3];
        let v = s.eval([0.0, 0.0, 1.0]);
        assert!((v[0] - 1.0).abs() < 1e-6);
    }

    #[test]
    fn order_matches_convention() {
        let b = basis([0.0, 1.0, 0.0]);
        assert!((b[1] - C1).abs() < 1e-7, "(1,-1) is y");
        let b = basis([0.0, 0.0, 1.0]);
        assert!((b[2] - C1).abs() < 1e-7, "(1,0) is z");
        let b = basis([1.0, 0.0, 0.0]);
        assert!((b[3] - C1).abs() < 1e-7, "(1,1) is x");
        assert!((b[8] - C22).abs() < 1e-7, "(2,2) is x^2-y^2");
    }
}
