//! Rotating a lighting environment: the paper's §3.2 and §5 ("relighting when rotating in the same
//! lighting condition", eq. 8), done exactly on the coefficients.
//!
//! # Conventions
//! A [`Rotation`] acts on directions of the **camera frame** (x → image right, y up, z toward the
//! viewer) as `v' = M v`. Rotating an *environment* by `M` moves the light that came from
//! direction `d` so that it now comes from `M d`; the rotated function is
//! `f'(n) = f(Mᵀ n)`. All three elementary rotations are right-handed (counter-clockwise when
//! seen from the tip of the axis):
//!
//! * **yaw** about +y: positive yaw moves a light in front of the face (+z) toward the image's
//!   **right** (+x) — for the person in the photo, from their right to their left, the direction of
//!   the paper's Fig. 5 sequence.
//! * **pitch** about +x: positive pitch moves a light in front of the face **down** (+z → −y), and
//!   a light from above toward the viewer (+y → +z).
//! * **roll** about +z: positive roll turns the environment counter-clockwise as seen by the
//!   viewer: a light at the image's right moves **up** (+x → +y).
//!
//! [`Rotation::from_yaw_pitch_roll`] applies roll first, then pitch, then yaw
//! (`M = Yaw · Pitch · Roll`), so yaw always turns about the camera's vertical axis.
//!
//! # How the bands are rotated
//! Band 1 is a linear function `C1·v·n` with `v = (c₁₁, c₁₋₁, c₁₀)`, so it rotates as `v' = M v`.
//! Band 2 is a quadratic form `nᵀQn` with traceless symmetric `Q`; the five `Q_m` of the real basis
//! are orthogonal under the Frobenius product, so `c'_m = ⟨Q_m, M Q Mᵀ⟩ / ⟨Q_m, Q_m⟩` exactly. No
//! recurrence, no sampling, no approximation: both matrices are exact up to f64 rounding. The same
//! formulas hold for any orthogonal matrix, which [`change_frame`] uses for reflections between
//! frames (e.g. a lat-long file's frame and the camera frame).

use crate::basis::ShRgb;

/// Why a rotation could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RotationError {
    /// The axis of an axis–angle rotation is zero or not finite.
    #[error("rotation axis must be a finite non-zero vector, got {0:?}")]
    BadAxis([f64; 3]),
    /// An angle is NaN or infinite.
    #[error("rotation angle must be finite, got {0}")]
    BadAngle(f64),
    /// A matrix is not a rotation (orthonormal with determinant +1, within 1e-4).
    #[error("matrix is not a rotation (orthonormal, determinant +1): {0}")]
    NotARotation(String),
}

/// A proper 3D rotation of the camera frame, stored as a row-major 3×3 matrix (`v' = M v`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rotation {
    m: [[f64; 3]; 3],
}

impl Default for Rotation {
    fn default() -> Self {
        Rotation::IDENTITY
    }
}

impl Rotation {
    /// No rotation.
    pub const IDENTITY: Rotation = Rotation {
        m: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
    };

    /// Yaw by `deg` degrees about +y (positive: front light moves to the image's right).
    pub fn yaw(deg: f64) -> Rotation {
        let (s, c) = deg.to_radians().sin_cos();
        Rotation {
            m: [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]],
        }
    }

    /// Pitch by `deg` degrees about +x (positive: front light moves down).
    pub fn pitch(deg: f64) -> Rotation {
        let (s, c) = deg.to_radians().sin_cos();
        Rotation {
            m: [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]],
        }
    }

    /// Roll by `deg` degrees about +z (positive: counter-clockwise as the viewer sees it).
    pub fn roll(deg: f64) -> Rotation {
        let (s, c) = deg.to_radians().sin_cos();
        Rotation {
            m: [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]],
        }
    }

    /// `Yaw(yaw) · Pitch(pitch) · Roll(roll)`, angles in degrees; `Err` for a non-finite angle.
    pub fn from_yaw_pitch_roll(yaw: f64, pitch: f64, roll: f64) -> Result<Rotation, RotationError> {
        for a in [yaw, pitch, roll] {
            if !a.is_finite() {
                return Err(RotationError::BadAngle(a));
            }
        }
        Ok(Rotation::yaw(yaw)
            .compose(&Rotation::pitch(pitch))
            .compose(&Rotation::roll(roll)))
    }

    /// Right-handed rotation by `deg` degrees about `axis` (any length; normalized here).
    pub fn from_axis_angle(axis: [f64; 3], deg: f64) -> Result<Rotation, RotationError> {
        if !deg.is_finite() {
            return Err(RotationError::BadAngle(deg));
        }
        let len = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
        if !(len.is_finite() && len > 1e-12) {
            return Err(RotationError::BadAxis(axis));
        }
        let [x, y, z] = [axis[0] / len, axis[1] / len, axis[2] / len];
        let (s, c) = deg.to_radians().sin_cos();
        let t = 1.0 - c;
        // Rodrigues' formula.
        Ok(Rotation {
            m: [
                [t * x * x + c, t * x * y - s * z, t * x * z + s * y],
                [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
                [t * x * z - s * y, t * y * z + s * x, t * z * z + c],
            ],
        })
    }

    /// A rotation from a row-major matrix; refused unless orthonormal with determinant +1 within
    /// 1e-4 (then re-orthonormalized, so rounding in the input does not leak into the bands).
    pub fn from_matrix(m: [[f64; 3]; 3]) -> Result<Rotation, RotationError> {
        if m.iter().flatten().any(|v| !v.is_finite()) {
            return Err(RotationError::NotARotation("non-finite entry".into()));
        }
        for i in 0..3 {
            for j in 0..3 {
                let dot: f64 = (0..3).map(|k| m[i][k] * m[j][k]).sum();
                let want = if i == j { 1.0 } else { 0.0 };
                if (dot - want).abs() > 1e-4 {
                    return Err(RotationError::NotARotation(format!(
                        "rows {i} and {j} have dot product {dot:.6}"
                    )));
                }
            }
        }
        let det = det3(&m);
        if (det - 1.0).abs() > 1e-4 {
            return Err(RotationError::NotARotation(format!("determinant {det:.6}")));
        }
        Ok(Rotation {
            m: orthonormalize(m),
        })
    }

    /// The matrix, row-major (`v' = M v`).
    pub fn matrix(&self) -> [[f64; 3]; 3] {
        self.m
    }

    /// `self · other`: first `other`, then `self`.
    pub fn compose(&self, other: &Rotation) -> Rotation {
        Rotation {
            m: mat_mul(&self.m, &other.m),
        }
    }

    /// The inverse rotation (the transpose).
    pub fn inverse(&self) -> Rotation {
        Rotation {
            m: transpose(&self.m),
        }
    }

    /// `M v`.
    pub fn apply(&self, v: [f32; 3]) -> [f32; 3] {
        let v = [v[0] as f64, v[1] as f64, v[2] as f64];
        let r = mat_vec(&self.m, v);
        [r[0] as f32, r[1] as f32, r[2] as f32]
    }

    /// The precomputed band matrices, for rotating many coefficient sets by the same rotation.
    pub fn sh_matrices(&self) -> ShRotation {
        ShRotation::from_orthogonal(&self.m)
    }
}

/// The exact l = 1 (3×3) and l = 2 (5×5) matrices of a rotation, acting on coefficients in the
/// project order: `band1` on (1,−1), (1,0), (1,1); `band2` on (2,−2) … (2,2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShRotation {
    /// The l = 1 block.
    pub band1: [[f64; 3]; 3],
    /// The l = 2 block.
    pub band2: [[f64; 5]; 5],
}

// Exact f64 versions of the basis constants (basis.rs holds them as f32).
const C2_64: f64 = 1.092_548_430_592_079_2; // √(15/4π)
const C20_64: f64 = 0.315_391_565_252_520_05; // √(5/16π)
const C22_64: f64 = 0.546_274_215_296_039_6; // √(15/16π)

/// The traceless symmetric matrices with `nᵀ Q_m n = Y_2m(n)` on the unit sphere
/// (using `3z² − 1 = 2z² − x² − y²` there).
fn band2_forms() -> [[[f64; 3]; 3]; 5] {
    let h = C2_64 / 2.0;
    [
        [[0.0, h, 0.0], [h, 0.0, 0.0], [0.0, 0.0, 0.0]],
        [[0.0, 0.0, 0.0], [0.0, 0.0, h], [0.0, h, 0.0]],
        [
            [-C20_64, 0.0, 0.0],
            [0.0, -C20_64, 0.0],
            [0.0, 0.0, 2.0 * C20_64],
        ],
        [[0.0, 0.0, h], [0.0, 0.0, 0.0], [h, 0.0, 0.0]],
        [[C22_64, 0.0, 0.0], [0.0, -C22_64, 0.0], [0.0, 0.0, 0.0]],
    ]
}

impl ShRotation {
    /// The band matrices of any orthogonal matrix `m` (a rotation or a reflection): the
    /// coefficients of `f'(n) = f(mᵀ n)`.
    pub fn from_orthogonal(m: &[[f64; 3]; 3]) -> ShRotation {
        // Band 1 in project order (y, z, x): index k ↔ axis AX[k].
        const AX: [usize; 3] = [1, 2, 0];
        let mut band1 = [[0.0; 3]; 3];
        for (i, row) in band1.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = m[AX[i]][AX[j]];
            }
        }
        let q = band2_forms();
        let mt = transpose(m);
        let mut band2 = [[0.0; 5]; 5];
        for j in 0..5 {
            let rotated = mat_mul(&mat_mul(m, &q[j]), &mt);
            for i in 0..5 {
                band2[i][j] = frobenius(&q[i], &rotated) / frobenius(&q[i], &q[i]);
            }
        }
        ShRotation { band1, band2 }
    }

    /// The rotated coefficients.
    pub fn apply(&self, sh: &ShRgb) -> ShRgb {
        let mut out = ShRgb::ZERO;
        out.0[0] = sh.0[0];
        for ch in 0..3 {
            for i in 0..3 {
                let s: f64 = (0..3)
                    .map(|j| self.band1[i][j] * sh.0[1 + j][ch] as f64)
                    .sum();
                out.0[1 + i][ch] = s as f32;
            }
            for i in 0..5 {
                let s: f64 = (0..5)
                    .map(|j| self.band2[i][j] * sh.0[4 + j][ch] as f64)
                    .sum();
                out.0[4 + i][ch] = s as f32;
            }
        }
        out
    }
}

/// The coefficients of the environment rotated by `r` (see the module docs for the direction).
pub fn rotate(sh: &ShRgb, r: &Rotation) -> ShRgb {
    r.sh_matrices().apply(sh)
}

/// Re-expresses coefficients in another frame: `m` maps old-frame coordinates to new-frame
/// coordinates (`v_new = m · v_old`) and must be orthogonal (a signed permutation such as a map
/// file's axis convention, or a rotation). `Err` when `m` is not orthogonal within 1e-4.
pub fn change_frame(sh: &ShRgb, m: [[f64; 3]; 3]) -> Result<ShRgb, RotationError> {
    for i in 0..3 {
        for j in 0..3 {
            let dot: f64 = (0..3).map(|k| m[i][k] * m[j][k]).sum();
            let want = if i == j { 1.0 } else { 0.0 };
            // Written so that a NaN entry fails too.
            if (dot - want).abs() > 1e-4 || dot.is_nan() {
                return Err(RotationError::NotARotation(format!(
                    "frame change is not orthogonal (rows {i}, {j}: {dot})"
                )));
            }
        }
    }
    Ok(ShRotation::from_orthogonal(&m).apply(sh))
}

fn frobenius(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> f64 {
    (0..3)
        .flat_map(|i| (0..3).map(move |j| (i, j)))
        .map(|(i, j)| a[i][j] * b[i][j])
        .sum()
}

fn mat_mul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut out = [[0.0; 3]; 3];
    for (i, row) in out.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    out
}

fn mat_vec(a: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    [
        a[0][0] * v[0] + a[0][1] * v[1] + a[0][2] * v[2],
        a[1][0] * v[0] + a[1][1] * v[1] + a[1][2] * v[2],
        a[2][0] * v[0] + a[2][1] * v[1] + a[2][2] * v[2],
    ]
}

fn transpose(a: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut t = [[0.0; 3]; 3];
    for (i, row) in a.iter().enumerate() {
        for (j, v) in row.iter().enumerate() {
            t[j][i] = *v;
        }
    }
    t
}

fn det3(m: &[[f64; 3]; 3]) -> f64 {
    m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
}

/// Gram–Schmidt on the rows, then the third row as the cross product (keeps det = +1).
fn orthonormalize(m: [[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let norm = |v: [f64; 3]| {
        let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        [v[0] / l, v[1] / l, v[2] / l]
    };
    let a = norm(m[0]);
    let d = a[0] * m[1][0] + a[1] * m[1][1] + a[2] * m[1][2];
    let b = norm([m[1][0] - d * a[0], m[1][1] - d * a[1], m[1][2] - d * a[2]]);
    let c = [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ];
    [a, b, c]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: [f32; 3], b: [f32; 3], tol: f32) -> bool {
        (0..3).all(|i| (a[i] - b[i]).abs() < tol)
    }

    #[test]
    fn yaw_moves_front_light_to_image_right() {
        let v = Rotation::yaw(90.0).apply([0.0, 0.0, 1.0]);
        assert!(close(v, [1.0, 0.0, 0.0], 1e-6), "{v:?}");
    }

    #[test]
    fn pitch_moves_front_light_down_and_roll_turns_right_to_up() {
        assert!(close(
            Rotation::pitch(90.0).apply([0.0, 0.0, 1.0]),
            [0.0, -1.0, 0.0],
            1e-6
        ));
        assert!(close(
            Rotation::roll(90.0).apply([1.0, 0.0, 0.0]),
            [0.0, 1.0, 0.0],
            1e-6
        ));
    }

    #[test]
    fn axis_angle_agrees_with_elementary_rotations() {
        let a = Rotation::from_axis_angle([0.0, 2.0, 0.0], 33.0).unwrap();
        let b = Rotation::yaw(33.0);
        for (ra, rb) in a.matrix().iter().zip(b.matrix().iter()) {
            for (x, y) in ra.iter().zip(rb.iter()) {
                assert!((x - y).abs() < 1e-12);
            }
        }
        assert!(Rotation::from_axis_angle([0.0; 3], 10.0).is_err());
        assert!(Rotation::from_axis_angle([1.0, 0.0, 0.0], f64::NAN).is_err());
    }

    #[test]
    fn from_matrix_refuses_reflections_and_accepts_rotations() {
        let flip = [[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        assert!(Rotation::from_matrix(flip).is_err());
        let r = Rotation::from_yaw_pitch_roll(10.0, 20.0, 30.0).unwrap();
        assert_eq!(
            Rotation::from_matrix(r.matrix())
                .unwrap()
                .apply([1.0, 2.0, 3.0]),
            r.apply([1.0, 2.0, 3.0])
        );
    }

    #[test]
    fn directional_lobe_follows_its_direction() {
        // The band-1 vector of a light from +z must point along M·z after rotation.
        let mut sh = ShRgb::ZERO;
        sh.0[2] = [1.0; 3];
        let r = Rotation::from_yaw_pitch_roll(40.0, -25.0, 70.0).unwrap();
        let out = rotate(&sh, &r);
        let d = r.apply([0.0, 0.0, 1.0]);
        assert!(close([out.0[3][0], out.0[1][0], out.0[2][0]], d, 1e-6));
    }
}
