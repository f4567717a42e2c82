//! The paper's manual route (§6): fit the generic face mesh to feature points a person gives.
//!
//! The paper marks a few feature points on the photo, fits a generic mesh to them and takes the
//! normals n(v) of eq. 1–2 and 16 from the fitted mesh. Here the generic mesh is MediaPipe's
//! canonical face ([`crate::canonical`]), and the fit has two steps:
//!
//! 1. **Pose**: a weighted orthographic (scaled-orthographic) Procrustes fit of rotation, scale
//!    and translation, p = s·(R·X)ₓᵧ + t, solved by Levenberg–Marquardt on the 2D reprojection
//!    error from several starting yaws and pitches (with few, nearly coplanar points a single
//!    start can land in the mirrored "Necker" pose). A prior toward a level head (about 20°
//!    against the usual face-to-canonical mismatch) keeps a few inner points from explaining a
//!    face's own proportions by pitching the head; the price is that a truly pitched head comes
//!    out pitched a little less (a fraction of its pitch, measured in the tests), which the warp
//!    then partly takes up. Yaw and roll are free.
//! 2. **Warp**: a 2D thin-plate spline through the pose's residuals, so the projected mesh passes
//!    exactly through every given point and bends smoothly in between. Depth comes from the pose.
//!
//! The result is a [`Face`] in the automatic mesh's convention: 468 [x, y, z] in image pixels,
//! z on the scale of x, smaller is closer, mean 0; `score` 1.0; `bbox` the landmarks' extent.

use crate::canonical::{canonical, NUM_LANDMARKS};
use crate::types::Face;
use relight_sh::linalg::lu_solve;

/// One feature point: where mesh landmark `index` lies in the photo.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FeaturePoint {
    /// Mesh landmark (0–467), e.g. 33/133/362/263 eye corners, 1 nose tip, 61/291 mouth
    /// corners, 152 chin, 234/454/10 face outline.
    pub index: u16,
    /// Position in image pixels of the upright photo (x right, y down).
    pub xy: [f32; 2],
}

/// Why feature points could not be fitted. One line each.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ManualError {
    /// Fewer than [`MIN_POINTS`].
    #[error("{got} feature points given; at least {MIN_POINTS} are needed to fit a face")]
    TooFewPoints {
        /// Number given.
        got: usize,
    },
    /// An index that is not a mesh landmark.
    #[error("feature point {position}: landmark {index} is not a mesh landmark (0–467)")]
    IndexOutOfRange {
        /// Position in the list.
        position: usize,
        /// The index given.
        index: u16,
    },
    /// The same landmark twice.
    #[error("feature point {position}: landmark {index} is given twice")]
    Duplicate {
        /// Position in the list of the second occurrence.
        position: usize,
        /// The landmark.
        index: u16,
    },
    /// A point outside the image (or not a finite number).
    #[error("feature point {position} (landmark {index}) at ({x}, {y}) is outside the {width}×{height} image")]
    OutsideImage {
        /// Position in the list.
        position: usize,
        /// The landmark.
        index: u16,
        /// x given.
        x: f32,
        /// y given.
        y: f32,
        /// Image width.
        width: u32,
        /// Image height.
        height: u32,
    },
    /// Points from which no face pose follows.
    #[error("feature points cannot be fitted: {0}")]
    Degenerate(String),
}

/// Fewest feature points accepted.
pub const MIN_POINTS: usize = 4;

/// A scaled-orthographic pose of the canonical mesh in the photo.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Rotation in the camera frame (x right, y up, z toward the viewer), applied to canonical
    /// vertices (which are in the same frame for a frontal face), row-major.
    pub rotation: [[f64; 3]; 3],
    /// Pixels per canonical centimetre.
    pub scale: f64,
    /// Image position (pixels, y down) of the canonical origin.
    pub translation: [f64; 2],
}

impl Pose {
    /// A pose from angles in radians: R = Rz(roll)·Ry(yaw)·Rx(pitch), right-handed rotations
    /// about the camera axes. Positive yaw turns the nose toward image right, positive pitch
    /// turns it down, positive roll turns the face counter-clockwise as seen in the photo.
    pub fn from_angles(yaw: f64, pitch: f64, roll: f64, scale: f64, translation: [f64; 2]) -> Pose {
        let rotation = mul(&rz(roll), &mul(&ry(yaw), &rx(pitch)));
        Pose {
            rotation,
            scale,
            translation,
        }
    }

    /// Image position [x, y] and depth z (pixels, smaller is closer, not centred) of a canonical
    /// vertex.
    pub fn project(&self, v: [f32; 3]) -> [f64; 3] {
        let q = apply(&self.rotation, [v[0] as f64, v[1] as f64, v[2] as f64]);
        [
            self.scale * q[0] + self.translation[0],
            -self.scale * q[1] + self.translation[1],
            -self.scale * q[2],
        ]
    }

    /// The 468 canonical vertices in this pose as landmarks (z centred to mean 0), the way the
    /// automatic mesh reports them.
    pub fn landmarks(&self) -> Vec<[f32; 3]> {
        let p: Vec<[f64; 3]> = canonical()
            .vertices
            .iter()
            .map(|&v| self.project(v))
            .collect();
        let mz = p.iter().map(|q| q[2]).sum::<f64>() / p.len() as f64;
        p.iter()
            .map(|q| [q[0] as f32, q[1] as f32, (q[2] - mz) as f32])
            .collect()
    }
}

/// The manual route's result.
#[derive(Clone, Debug)]
pub struct ManualFit {
    /// The fitted face (passes exactly through the given points).
    pub face: Face,
    /// The rigid pose before the warp.
    pub pose: Pose,
    /// Root-mean-square distance, in pixels, between the given points and the posed mesh
    /// before the warp (what the warp had to bend).
    pub rms_residual: f32,
}

/// Fits the canonical mesh to feature points in an image of `width × height` pixels.
pub fn fit_feature_points(
    points: &[FeaturePoint],
    width: u32,
    height: u32,
) -> Result<ManualFit, ManualError> {
    validate(points, width, height)?;
    let mesh = canonical();
    let model: Vec<[f64; 3]> = points
        .iter()
        .map(|p| {
            let v = mesh.vertices[p.index as usize];
            [v[0] as f64, v[1] as f64, v[2] as f64]
        })
        .collect();
    let obs: Vec<[f64; 2]> = points
        .iter()
        .map(|p| [p.xy[0] as f64, p.xy[1] as f64])
        .collect();
    // Outline points are silhouette points: where a person sees the face's edge depends on the
    // head's shape more than the mesh's, so they count half in the pose.
    let on_oval = |i: u16| mesh.contours.face_oval.contains(&i);
    let weights: Vec<f64> = points
        .iter()
        .map(|p| if on_oval(p.index) { 0.5 } else { 1.0 })
        .collect();

    check_spread(&obs, &model)?;
    let pose = fit_pose(&model, &obs, &weights)?;

    // Residuals of the rigid fit, then the thin-plate spline that removes them.
    let proj: Vec<[f64; 2]> = model
        .iter()
        .map(|&m| {
            let p = pose.project([m[0] as f32, m[1] as f32, m[2] as f32]);
            [p[0], p[1]]
        })
        .collect();
    let n = obs.len();
    let rms = (proj
        .iter()
        .zip(&obs)
        .map(|(p, o)| (p[0] - o[0]).powi(2) + (p[1] - o[1]).powi(2))
        .sum::<f64>()
        / n as f64)
        .sqrt();
    let sigma = spread(&obs);
    if rms > 0.25 * sigma {
        return Err(ManualError::Degenerate(format!(
            "they do not match a face (the best pose misses them by {rms:.1} px RMS, the points span {sigma:.1} px); \
             check the landmark indices (left/right swapped?)"
        )));
    }
    if pose.rotation[2][2] <= 0.0 {
        return Err(ManualError::Degenerate(
            "only a face turned away from the camera fits them (left and right swapped?)".into(),
        ));
    }
    let tps = Tps::fit(&proj, &obs)?;

    let posed: Vec<[f64; 3]> = mesh.vertices.iter().map(|&v| pose.project(v)).collect();
    let mz = posed.iter().map(|q| q[2]).sum::<f64>() / NUM_LANDMARKS as f64;
    let landmarks: Vec<[f32; 3]> = posed
        .iter()
        .map(|q| {
            let d = tps.displacement([q[0], q[1]]);
            [
                (q[0] + d[0]) as f32,
                (q[1] + d[1]) as f32,
                (q[2] - mz) as f32,
            ]
        })
        .collect();
    if landmarks.iter().flatten().any(|v| !v.is_finite()) {
        return Err(ManualError::Degenerate("the fit is not finite".into()));
    }
    // Given points are reproduced exactly (up to f32 rounding): the warp interpolates.
    let (mut x0, mut y0, mut x1, mut y1) = (f32::MAX, f32::MAX, f32::MIN, f32::MIN);
    for p in &landmarks {
        x0 = x0.min(p[0]);
        y0 = y0.min(p[1]);
        x1 = x1.max(p[0]);
        y1 = y1.max(p[1]);
    }
    Ok(ManualFit {
        face: Face {
            bbox: [x0, y0, x1 - x0, y1 - y0],
            score: 1.0,
            landmarks,
        },
        pose,
        rms_residual: rms as f32,
    })
}

fn validate(points: &[FeaturePoint], width: u32, height: u32) -> Result<(), ManualError> {
    if points.len() < MIN_POINTS {
        return Err(ManualError::TooFewPoints { got: points.len() });
    }
    let mut seen = [false; NUM_LANDMARKS];
    for (position, p) in points.iter().enumerate() {
        let index = p.index;
        if index as usize >= NUM_LANDMARKS {
            return Err(ManualError::IndexOutOfRange { position, index });
        }
        if std::mem::replace(&mut seen[index as usize], true) {
            return Err(ManualError::Duplicate { position, index });
        }
        let [x, y] = p.xy;
        let inside = x.is_finite()
            && y.is_finite()
            && x >= 0.0
            && y >= 0.0
            && x <= width as f32
            && y <= height as f32;
        if !inside {
            return Err(ManualError::OutsideImage {
                position,
                index,
                x,
                y,
                width,
                height,
            });
        }
    }
    Ok(())
}

fn spread(obs: &[[f64; 2]]) -> f64 {
    let n = obs.len() as f64;
    let c = [
        obs.iter().map(|p| p[0]).sum::<f64>() / n,
        obs.iter().map(|p| p[1]).sum::<f64>() / n,
    ];
    (obs.iter()
        .map(|p| (p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2))
        .sum::<f64>()
        / n)
        .sqrt()
}

/// Refuses point sets from which no pose follows: coinciding or collinear clicks, or landmarks
/// that lie on one line of the mesh (a rotation about that line would be free).
fn check_spread(obs: &[[f64; 2]], model: &[[f64; 3]]) -> Result<(), ManualError> {
    let sigma = spread(obs);
    if sigma < 2.0 {
        return Err(ManualError::Degenerate(format!(
            "the points lie within {sigma:.2} px of each other"
        )));
    }
    let n = obs.len() as f64;
    let c = [
        obs.iter().map(|p| p[0]).sum::<f64>() / n,
        obs.iter().map(|p| p[1]).sum::<f64>() / n,
    ];
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in obs {
        let (dx, dy) = (p[0] - c[0], p[1] - c[1]);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    let tr = sxx + syy;
    let det = sxx * syy - sxy * sxy;
    let small = tr / 2.0 - ((tr / 2.0).powi(2) - det).max(0.0).sqrt();
    if small < 1e-3 * tr {
        return Err(ManualError::Degenerate(
            "the points lie on a line in the photo".into(),
        ));
    }
    // In the mesh: the two largest extents of the landmarks' covariance must both be real.
    let m = model.len() as f64;
    let mc = [0, 1, 2].map(|k| model.iter().map(|p| p[k]).sum::<f64>() / m);
    let mut cov = [[0.0; 3]; 3];
    for p in model {
        for a in 0..3 {
            for b in 0..3 {
                cov[a][b] += (p[a] - mc[a]) * (p[b] - mc[b]);
            }
        }
    }
    let tr3 = cov[0][0] + cov[1][1] + cov[2][2];
    // Sum of the 2×2 principal minors = λ1λ2 + λ1λ3 + λ2λ3; for collinear points it vanishes.
    let minors = cov[0][0] * cov[1][1] - cov[0][1] * cov[1][0] + cov[0][0] * cov[2][2]
        - cov[0][2] * cov[2][0]
        + cov[1][1] * cov[2][2]
        - cov[1][2] * cov[2][1];
    if minors < 1e-4 * tr3 * tr3 {
        return Err(ManualError::Degenerate(
            "the landmarks lie on one line of the face mesh".into(),
        ));
    }
    Ok(())
}

// ---- small 3×3 helpers (f64: the fit is tiny and precision is free) ----

fn rx(a: f64) -> [[f64; 3]; 3] {
    let (s, c) = a.sin_cos();
    [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]
}
fn ry(a: f64) -> [[f64; 3]; 3] {
    let (s, c) = a.sin_cos();
    [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]
}
fn rz(a: f64) -> [[f64; 3]; 3] {
    let (s, c) = a.sin_cos();
    [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
}
fn mul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut r = [[0.0; 3]; 3];
    for (i, row) in r.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    r
}
fn apply(r: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| r[i][0] * v[0] + r[i][1] * v[1] + r[i][2] * v[2])
}
/// Rodrigues: the rotation by the rotation vector `w`.
fn exp_so3(w: [f64; 3]) -> [[f64; 3]; 3] {
    let th = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
    let k = [[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]];
    let k2 = mul(&k, &k);
    let (a, b) = if th < 1e-8 {
        (1.0, 0.5)
    } else {
        (th.sin() / th, (1.0 - th.cos()) / (th * th))
    };
    let mut r = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = if i == j { 1.0 } else { 0.0 } + a * k[i][j] + b * k2[i][j];
        }
    }
    r
}
/// Angle of a rotation (radians).
fn angle(r: &[[f64; 3]; 3]) -> f64 {
    ((r[0][0] + r[1][1] + r[2][2] - 1.0) / 2.0)
        .clamp(-1.0, 1.0)
        .acos()
}

/// Very weak prior toward small rotations, in units of the normalized residual (residual /
/// spread of the points) per radian: it only breaks exact ties.
const ROTATION_PRIOR: f64 = 0.01;

/// Prior toward a level head: on the vertical component of the face's forward axis R·ẑ (the
/// sine of the pitch), same units. A real face differs from the canonical one by about 15% of
/// the points' spread; against that, a pitch of ~20° costs as much as the mismatch. Without it,
/// a few inner points (eyes, nose, mouth) cannot tell a pitched head from a face of other
/// proportions: on astronaut.png the pitch came out 30° for a frontal face (see
/// docs/notes/face-geometry.md). Yaw needs no such help: the eye corners' depths pin it.
const PITCH_PRIOR: f64 = 0.4;

fn fit_pose(model: &[[f64; 3]], obs: &[[f64; 2]], w: &[f64]) -> Result<Pose, ManualError> {
    let sigma = spread(obs);
    // 2D similarity of the frontal canonical points (image frame: y down) to the clicks gives
    // scale, in-plane roll and a first translation.
    let ws: f64 = w.iter().sum();
    let mean = |f: &dyn Fn(usize) -> f64| (0..obs.len()).map(|i| w[i] * f(i)).sum::<f64>() / ws;
    let (ax, ay) = (mean(&|i| model[i][0]), mean(&|i| -model[i][1]));
    let (bx, by) = (mean(&|i| obs[i][0]), mean(&|i| obs[i][1]));
    let (mut re, mut im, mut aa) = (0.0, 0.0, 0.0);
    for i in 0..obs.len() {
        let (a0, a1) = (model[i][0] - ax, -model[i][1] - ay);
        let (b0, b1) = (obs[i][0] - bx, obs[i][1] - by);
        // conj(a)·b
        re += w[i] * (a0 * b0 + a1 * b1);
        im += w[i] * (a0 * b1 - a1 * b0);
        aa += w[i] * (a0 * a0 + a1 * a1);
    }
    if aa <= 0.0 || (re == 0.0 && im == 0.0) {
        return Err(ManualError::Degenerate(
            "no scale follows from the points".into(),
        ));
    }
    let s0 = (re * re + im * im).sqrt() / aa;
    // An image-frame rotation by φ (x toward y-down) is a camera-frame roll of −φ.
    let roll0 = -im.atan2(re);

    let mut best: Option<(f64, Pose)> = None;
    for &yaw in &[0.0, 0.5, -0.5] {
        for &pitch in &[0.0, 0.35, -0.35] {
            let rotation = mul(&rz(roll0), &mul(&ry(yaw), &rx(pitch)));
            let mut pose = Pose {
                rotation,
                scale: s0,
                translation: [0.0, 0.0],
            };
            recentre(&mut pose, model, obs, w);
            let (cost, pose) = refine(pose, model, obs, w, sigma);
            if best.as_ref().is_none_or(|(c, _)| cost < *c) {
                best = Some((cost, pose));
            }
        }
    }
    let (_, pose) = best.ok_or_else(|| ManualError::Degenerate("no pose".into()))?;
    if !(pose.scale.is_finite() && pose.scale > 0.0)
        || pose.translation.iter().any(|t| !t.is_finite())
    {
        return Err(ManualError::Degenerate(
            "no finite pose fits the points".into(),
        ));
    }
    Ok(pose)
}

fn recentre(pose: &mut Pose, model: &[[f64; 3]], obs: &[[f64; 2]], w: &[f64]) {
    pose.translation = [0.0, 0.0];
    let ws: f64 = w.iter().sum();
    let (mut dx, mut dy) = (0.0, 0.0);
    for i in 0..obs.len() {
        let p = pose.project([model[i][0] as f32, model[i][1] as f32, model[i][2] as f32]);
        dx += w[i] * (obs[i][0] - p[0]);
        dy += w[i] * (obs[i][1] - p[1]);
    }
    pose.translation = [dx / ws, dy / ws];
}

/// Normalized cost: weighted squared reprojection error over σ², plus the rotation prior.
fn cost(pose: &Pose, model: &[[f64; 3]], obs: &[[f64; 2]], w: &[f64], sigma: f64) -> f64 {
    let mut c = 0.0;
    for i in 0..obs.len() {
        let q = apply(&pose.rotation, model[i]);
        let x = pose.scale * q[0] + pose.translation[0];
        let y = -pose.scale * q[1] + pose.translation[1];
        c += w[i] * ((x - obs[i][0]).powi(2) + (y - obs[i][1]).powi(2));
    }
    // R·ẑ's y component is the third column's second entry.
    c / (sigma * sigma)
        + (ROTATION_PRIOR * angle(&pose.rotation)).powi(2)
        + (PITCH_PRIOR * pose.rotation[1][2]).powi(2)
}

/// Levenberg–Marquardt over (rotation increment ω, log scale, translation).
fn refine(
    mut pose: Pose,
    model: &[[f64; 3]],
    obs: &[[f64; 2]],
    w: &[f64],
    sigma: f64,
) -> (f64, Pose) {
    let mut c = cost(&pose, model, obs, w, sigma);
    let mut mu = 1e-3;
    for _ in 0..100 {
        let mut jtj = [[0.0; 6]; 6];
        let mut jtr = [0.0; 6];
        for i in 0..obs.len() {
            let q = apply(&pose.rotation, model[i]);
            let s = pose.scale;
            let rx_ = (s * q[0] + pose.translation[0] - obs[i][0]) / sigma;
            let ry_ = (-s * q[1] + pose.translation[1] - obs[i][1]) / sigma;
            // d(ω × q)/dω = −[q]×; image y is −s·q_y.
            let jx = [0.0, s * q[2], -s * q[1], s * q[0], 1.0, 0.0].map(|v| v / sigma);
            let jy = [s * q[2], 0.0, -s * q[0], -s * q[1], 0.0, 1.0].map(|v| v / sigma);
            for a in 0..6 {
                jtr[a] += w[i] * (jx[a] * rx_ + jy[a] * ry_);
                for b in 0..6 {
                    jtj[a][b] += w[i] * (jx[a] * jx[b] + jy[a] * jy[b]);
                }
            }
        }
        // The prior's gradient, linearized at the current rotation: the rotation vector.
        let rv = log_so3(&pose.rotation);
        let l2 = ROTATION_PRIOR * ROTATION_PRIOR;
        for k in 0..3 {
            jtj[k][k] += l2;
            jtr[k] += l2 * rv[k];
        }
        // Pitch prior: r = λ·f_y with f = R·ẑ; d(ω × f)_y/dω = (−f_z, 0, f_x).
        let f = [
            pose.rotation[0][2],
            pose.rotation[1][2],
            pose.rotation[2][2],
        ];
        let jp = [-f[2] * PITCH_PRIOR, 0.0, f[0] * PITCH_PRIOR];
        let rp = PITCH_PRIOR * f[1];
        for a in 0..3 {
            jtr[a] += jp[a] * rp;
            for b in 0..3 {
                jtj[a][b] += jp[a] * jp[b];
            }
        }
        let mut improved = false;
        for _ in 0..10 {
            let mut a: Vec<Vec<f64>> = jtj.iter().map(|r| r.to_vec()).collect();
            for (k, row) in a.iter_mut().enumerate() {
                row[k] += mu * (jtj[k][k] + 1e-9);
                row.push(-jtr[k]);
            }
            let Some(d) = lu_solve(a, 6, 1) else {
                mu *= 10.0;
                continue;
            };
            let d: Vec<f64> = d.iter().map(|r| r[0]).collect();
            let trial = Pose {
                rotation: mul(&exp_so3([d[0], d[1], d[2]]), &pose.rotation),
                scale: pose.scale * d[3].exp(),
                translation: [pose.translation[0] + d[4], pose.translation[1] + d[5]],
            };
            let ct = cost(&trial, model, obs, w, sigma);
            if ct.is_finite() && ct < c {
                let step = d.iter().map(|v| v.abs()).fold(0.0, f64::max);
                pose = trial;
                let dc = c - ct;
                c = ct;
                mu = (mu * 0.3).max(1e-12);
                improved = step > 1e-12 && dc > 1e-16;
                break;
            }
            mu *= 10.0;
        }
        if !improved {
            break;
        }
    }
    (c, pose)
}

fn log_so3(r: &[[f64; 3]; 3]) -> [f64; 3] {
    let th = angle(r);
    let v = [r[2][1] - r[1][2], r[0][2] - r[2][0], r[1][0] - r[0][1]];
    if th < 1e-9 {
        return v.map(|x| x / 2.0);
    }
    let k = th / (2.0 * th.sin()).max(1e-12);
    v.map(|x| x * k)
}

/// A 2D thin-plate spline giving the displacement that carries each source point onto its
/// target, with U(r) = r² log r and an affine part; coordinates are normalized to the points'
/// spread for conditioning.
struct Tps {
    centre: [f64; 2],
    sigma: f64,
    src: Vec<[f64; 2]>,
    w: Vec<[f64; 2]>,
    a: [[f64; 2]; 3],
}

fn tps_u(r2: f64) -> f64 {
    if r2 <= 0.0 {
        0.0
    } else {
        0.5 * r2 * r2.ln()
    }
}

impl Tps {
    fn fit(src: &[[f64; 2]], dst: &[[f64; 2]]) -> Result<Tps, ManualError> {
        let n = src.len();
        let sigma = spread(src).max(1e-9);
        let centre = [
            src.iter().map(|p| p[0]).sum::<f64>() / n as f64,
            src.iter().map(|p| p[1]).sum::<f64>() / n as f64,
        ];
        let norm: Vec<[f64; 2]> = src
            .iter()
            .map(|p| [(p[0] - centre[0]) / sigma, (p[1] - centre[1]) / sigma])
            .collect();
        let size = n + 3;
        let mut a = vec![vec![0.0; size + 2]; size];
        for i in 0..n {
            for j in 0..n {
                let d2 = (norm[i][0] - norm[j][0]).powi(2) + (norm[i][1] - norm[j][1]).powi(2);
                a[i][j] = tps_u(d2);
            }
            let p = [1.0, norm[i][0], norm[i][1]];
            for k in 0..3 {
                a[i][n + k] = p[k];
                a[n + k][i] = p[k];
            }
            a[i][size] = (dst[i][0] - src[i][0]) / sigma;
            a[i][size + 1] = (dst[i][1] - src[i][1]) / sigma;
        }
        let x = lu_solve(a, size, 2).ok_or_else(|| {
            ManualError::Degenerate(
                "the warp through the points is singular (two landmarks fall on one spot)".into(),
            )
        })?;
        Ok(Tps {
            centre,
            sigma,
            src: norm,
            w: x[..n].iter().map(|r| [r[0], r[1]]).collect(),
            a: [
                [x[n][0], x[n][1]],
                [x[n + 1][0], x[n + 1][1]],
                [x[n + 2][0], x[n + 2][1]],
            ],
        })
    }

    fn displacement(&self, p: [f64; 2]) -> [f64; 2] {
        let q = [
            (p[0] - self.centre[0]) / self.sigma,
            (p[1] - self.centre[1]) / self.sigma,
        ];
        let mut d = [0.0; 2];
        for (k, dk) in d.iter_mut().enumerate() {
            *dk = self.a[0][k] + self.a[1][k] * q[0] + self.a[2][k] * q[1];
        }
        for (s, w) in self.src.iter().zip(&self.w) {
            let u = tps_u((q[0] - s[0]).powi(2) + (q[1] - s[1]).powi(2));
            d[0] += w[0] * u;
            d[1] += w[1] * u;
        }
        [d[0] * self.sigma, d[1] * self.sigma]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const EIGHT: [u16; 8] = [33, 133, 362, 263, 1, 61, 291, 152];

    fn points_of(pose: &Pose, ids: &[u16]) -> Vec<FeaturePoint> {
        let lm = pose.landmarks();
        ids.iter()
            .map(|&i| FeaturePoint {
                index: i,
                xy: [lm[i as usize][0], lm[i as usize][1]],
            })
            .collect()
    }

    fn rotation_error_deg(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> f64 {
        let bt = [
            [b[0][0], b[1][0], b[2][0]],
            [b[0][1], b[1][1], b[2][1]],
            [b[0][2], b[1][2], b[2][2]],
        ];
        angle(&mul(a, &bt)).to_degrees()
    }

    #[test]
    fn exact_points_give_back_the_pose() {
        // Without pitch the level-head prior is silent and the fit is exact; with pitch it
        // pulls toward level by a fraction of the pitch (the price of the prior).
        for (yaw, pitch, roll) in [
            (0.0, 0.0, 0.0),
            (0.35, 0.0, 0.0),
            (0.0, 0.0, -0.3),
            (-0.5, 0.0, 0.0),
            (0.35, -0.15, 0.1),
            (0.2, 0.3, 0.6),
        ] {
            let truth = Pose::from_angles(yaw, pitch, roll, 14.0, [300.0, 260.0]);
            let fit = fit_feature_points(&points_of(&truth, &EIGHT), 640, 520).unwrap();
            let e = rotation_error_deg(&fit.pose.rotation, &truth.rotation);
            eprintln!("pose ({yaw}, {pitch}, {roll}): rotation error {e:.3}°");
            // The prior acts on the forward axis' vertical component (0 for these level poses).
            let tilt = truth.rotation[1][2].abs().asin().to_degrees();
            if tilt < 1e-9 {
                assert!(
                    e < 0.05,
                    "pose ({yaw}, {pitch}, {roll}): rotation off by {e}°"
                );
                assert!(
                    (fit.pose.scale / 14.0 - 1.0).abs() < 1e-3,
                    "scale {}",
                    fit.pose.scale
                );
                // Exact points leave nothing to warp: every landmark is where the pose puts it.
                let lm = truth.landmarks();
                let worst = lm
                    .iter()
                    .zip(&fit.face.landmarks)
                    .map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1]).max((a[2] - b[2]).abs()))
                    .fold(0.0f32, f32::max);
                assert!(worst < 0.05, "landmarks off by {worst} px");
            } else {
                let bound = 0.3 * tilt;
                assert!(
                    e < bound,
                    "pose ({yaw}, {pitch}, {roll}): rotation off by {e}° (bound {bound}°)"
                );
            }
        }
    }

    #[test]
    fn warp_passes_through_the_points() {
        let truth = Pose::from_angles(0.2, -0.1, 0.05, 12.0, [250.0, 240.0]);
        let mut pts = points_of(&truth, &EIGHT);
        // Move the points as a person's clicks would: the warp must still hit each one.
        let jitter = [
            [2.0, -1.5],
            [-1.0, 2.0],
            [1.5, 1.0],
            [-2.0, -2.0],
            [0.5, 1.5],
            [2.0, 0.0],
            [-1.5, 1.0],
            [0.0, -2.0],
        ];
        for (p, j) in pts.iter_mut().zip(jitter) {
            p.xy = [p.xy[0] + j[0], p.xy[1] + j[1]];
        }
        let fit = fit_feature_points(&pts, 500, 500).unwrap();
        for p in &pts {
            let l = fit.face.landmarks[p.index as usize];
            assert!(
                (l[0] - p.xy[0]).abs() < 1e-3 && (l[1] - p.xy[1]).abs() < 1e-3,
                "{p:?} → {l:?}"
            );
        }
        assert!(
            fit.rms_residual > 0.5 && fit.rms_residual < 3.0,
            "{}",
            fit.rms_residual
        );
        let mz: f32 = fit.face.landmarks.iter().map(|l| l[2]).sum::<f32>() / 468.0;
        assert!(mz.abs() < 1e-3);
        // Nose tip closer than the ears: smaller z.
        assert!(fit.face.landmarks[1][2] < fit.face.landmarks[234][2]);
        assert_eq!(fit.face.score, 1.0);
    }

    #[test]
    fn four_points_are_enough() {
        let truth = Pose::from_angles(0.1, 0.0, 0.0, 10.0, [200.0, 200.0]);
        let fit = fit_feature_points(&points_of(&truth, &[33, 263, 1, 152]), 400, 400).unwrap();
        let e = rotation_error_deg(&fit.pose.rotation, &truth.rotation);
        assert!(e < 0.05, "rotation off by {e}°");
    }

    #[test]
    fn bad_inputs_are_refused() {
        let truth = Pose::from_angles(0.0, 0.0, 0.0, 10.0, [200.0, 200.0]);
        let pts = points_of(&truth, &EIGHT);
        assert_eq!(
            fit_feature_points(&pts[..3], 400, 400).unwrap_err(),
            ManualError::TooFewPoints { got: 3 }
        );
        let mut p = pts.clone();
        p[2].index = 468;
        assert!(matches!(
            fit_feature_points(&p, 400, 400),
            Err(ManualError::IndexOutOfRange { position: 2, .. })
        ));
        let mut p = pts.clone();
        p[3].index = p[0].index;
        assert!(matches!(
            fit_feature_points(&p, 400, 400),
            Err(ManualError::Duplicate { position: 3, .. })
        ));
        let mut p = pts.clone();
        p[1].xy[0] = 401.0;
        assert!(matches!(
            fit_feature_points(&p, 400, 400),
            Err(ManualError::OutsideImage { position: 1, .. })
        ));
        let mut p = pts.clone();
        p[1].xy[1] = f32::NAN;
        assert!(matches!(
            fit_feature_points(&p, 400, 400),
            Err(ManualError::OutsideImage { .. })
        ));
        // All clicks on one spot, or on one line.
        let same: Vec<FeaturePoint> = pts
            .iter()
            .map(|p| FeaturePoint {
                index: p.index,
                xy: [100.0, 100.0],
            })
            .collect();
        assert!(matches!(
            fit_feature_points(&same, 400, 400),
            Err(ManualError::Degenerate(_))
        ));
        let line: Vec<FeaturePoint> = pts
            .iter()
            .enumerate()
            .map(|(i, p)| FeaturePoint {
                index: p.index,
                xy: [50.0 + 20.0 * i as f32, 100.0],
            })
            .collect();
        assert!(matches!(
            fit_feature_points(&line, 400, 400),
            Err(ManualError::Degenerate(_))
        ));
        // Left and right swapped (a mirror image): only a face seen from behind would fit.
        let mut p = points_of(&truth, &[33, 133, 362, 263, 61, 291]);
        let xy: Vec<[f32; 2]> = p.iter().map(|q| q.xy).collect();
        for (k, j) in [(0, 3), (1, 2), (2, 1), (3, 0), (4, 5), (5, 4)] {
            p[k].xy = xy[j];
        }
        let swapped = fit_feature_points(&p, 400, 400);
        assert!(
            matches!(swapped, Err(ManualError::Degenerate(_))),
            "{:?}",
            swapped.map(|f| f.pose)
        );
        // Landmarks on the midline (x = 0) are coplanar, not collinear: accepted.
        let mid = points_of(
            &Pose::from_angles(0.3, 0.0, 0.0, 10.0, [200.0, 200.0]),
            &[10, 1, 0, 152],
        );
        assert!(fit_feature_points(&mid, 400, 400).is_ok());
        // Every message is one line.
        for e in [
            fit_feature_points(&pts[..2], 400, 400).unwrap_err(),
            fit_feature_points(&same, 400, 400).unwrap_err(),
        ] {
            assert!(!e.to_string().contains('\n'));
        }
    }
}
