//! Brush edits: "this area brighter, more red on that area" (the paper's future work, §7) as a
//! small regularized least-squares problem for the 9 × 3 coefficients.
//!
//! The preview shows I′ = I · E′(n)/E(n) (eq. 8 / 13), where E′ is the lighting now on screen.
//! A stroke asks for I″ = f · I′ on the pixels it covers, i.e. for a new map with
//! E″(n) = f · E′(n) there (the photo's own E cancels: the solve is ratio-consistent). Elsewhere
//! on the face the map should stay E′. Per channel, with basis rows b(n) (eq. 16's Y_lm):
//!
//!   min_c  Σ_stroke w_s (b·c − f E′)² + Σ_rest w_k (b·c − E′)² + λ ‖c − c′‖²
//!
//! a 9 × 9 symmetric positive definite system (the same matrix for the three channels) solved
//! in f64 by `relight_sh::linalg::cholesky_solve`. The strokes' pixels and the rest each carry a fixed
//! total weight, so a small stroke is not drowned by the rest of the face; λ keeps the solve
//! defined when the stroke's normals do not span all directions.
//!
//! A least-squares fit of a few face normals says nothing about the directions it did not see,
//! and a strong wish on one cheek used to be met by a map that dips below zero at grazing
//! normals — the side of the nose, the jaw line, the rim of the lit sphere — which the ratio
//! image shows as black (I′ = I · max(E″, 0)/E). So the map is also kept, on every direction of
//! the sphere, at or above a floor: `FLOOR` times the smallest factor asked for (at most 1) times
//! the map now on screen (never below 0). Where the plain solve goes under it, those directions
//! join the fit as targets at the floor, with a weight that grows until the floor holds (a few
//! rounds of an active-set penalty); a stroke whose plain solve stays above it is unchanged.

use relight_sh::linalg::cholesky_solve;
use relight_sh::{basis, ShRgb, SH_COUNT};
use serde::Deserialize;

/// Where a brush paints: the normals and blend mask of one face over a window of a picture
/// (the editor's preview, or the photo itself), in that picture's pixels.
#[derive(Clone, Copy, Debug)]
pub struct Surface<'a> {
    /// The window in the picture's pixels: x0, y0, width, height.
    pub window: [u32; 4],
    /// `width × height` texels of [nx, ny, nz, mask], row-major, top row first; normals in the
    /// camera frame.
    pub texels: &'a [[f32; 4]],
}

/// One painted stroke, in the surface's pixels.
#[derive(Clone, Debug, Deserialize)]
pub struct Stroke {
    /// The brush path, [x, y] in preview pixels.
    pub points: Vec<[f32; 2]>,
    /// Brush radius in preview pixels.
    pub radius: f32,
    /// Wanted change of each channel (1.3 = 30 % brighter; [1.2, 1, 0.9] = warmer).
    pub factor: [f32; 3],
}

/// Why a brush request cannot be solved.
#[derive(Debug, PartialEq, thiserror::Error)]
pub enum BrushError {
    /// A number is out of range or not finite.
    #[error("bad brush stroke: {0}")]
    Invalid(&'static str),
    /// No stroke touches the face.
    #[error("the brush strokes do not touch the face")]
    MissesFace,
}

/// Total weight of the stroke pixels and of the rest of the face.
const W_STROKE: f64 = 1.0;
const W_KEEP: f64 = 0.35;
/// Tikhonov weight relative to the mean diagonal of the normal matrix.
const LAMBDA: f64 = 1e-3;
/// Pixels of the rest of the face used (a regular subsample; the map is smooth).
const MAX_KEEP: usize = 20_000;
/// The floor of the new map, as a share of the map now on screen (see the module doc).
pub const FLOOR: f64 = 0.5;
/// Directions on which the floor is kept (a Fibonacci sphere; dense enough that the map does not
/// dip under the floor between them: with 400 a strong darkening stroke fell to 0.264 against a
/// floor of 0.275 between the samples).
const FLOOR_DIRECTIONS: usize = 1600;
/// Rounds of the active-set penalty; the weight of a direction doubles each round it is violated.
const FLOOR_ROUNDS: usize = 40;
/// Start weight of one floor direction, relative to the stroke's total weight.
const W_FLOOR: f64 = 0.05;

/// `n` directions spread evenly over the whole sphere.
fn sphere_directions(n: usize) -> Vec<[f32; 3]> {
    let g = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|k| {
            let y = 1.0 - 2.0 * (k as f64 + 0.5) / n as f64;
            let r = (1.0 - y * y).max(0.0).sqrt();
            let t = g * k as f64;
            [(t.cos() * r) as f32, y as f32, (t.sin() * r) as f32]
        })
        .collect()
}

fn dist2_to_segment(p: [f32; 2], a: [f32; 2], b: [f32; 2]) -> f32 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (qx, qy) = (a[0] + t * dx - p[0], a[1] + t * dy - p[1]);
    qx * qx + qy * qy
}

/// Validates strokes (sizes are limited by the caller before this runs).
pub fn validate(strokes: &[Stroke]) -> Result<(), BrushError> {
    if strokes.is_empty() {
        return Err(BrushError::Invalid("no strokes"));
    }
    for s in strokes {
        if s.points.is_empty() {
            return Err(BrushError::Invalid("a stroke has no points"));
        }
        if !(s.radius.is_finite() && s.radius > 0.0 && s.radius <= 1024.0) {
            return Err(BrushError::Invalid("radius must be in (0, 1024]"));
        }
        if !s
            .factor
            .iter()
            .all(|f| f.is_finite() && (0.05..=20.0).contains(f))
        {
            return Err(BrushError::Invalid("factors must be in [0.05, 20]"));
        }
        if !s
            .points
            .iter()
            .flatten()
            .all(|v| v.is_finite() && v.abs() < 1e6)
        {
            return Err(BrushError::Invalid(
                "points must be finite pixel coordinates",
            ));
        }
    }
    Ok(())
}

/// The factor wanted at preview pixel `p`, if a stroke covers it (the last stroke wins).
fn wanted(strokes: &[Stroke], p: [f32; 2]) -> Option<[f32; 3]> {
    strokes.iter().rev().find_map(|s| {
        let r2 = s.radius * s.radius;
        let hit = if s.points.len() == 1 {
            dist2_to_segment(p, s.points[0], s.points[0]) <= r2
        } else {
            s.points
                .windows(2)
                .any(|w| dist2_to_segment(p, w[0], w[1]) <= r2)
        };
        hit.then_some(s.factor)
    })
}

/// Solves for the coefficients that best make the strokes' wishes come true (see the module doc).
pub fn solve(face: Surface<'_>, current: &ShRgb, strokes: &[Stroke]) -> Result<ShRgb, BrushError> {
    validate(strokes)?;
    let [x0, y0, ww, wh] = face.window;
    // Bounding box of all strokes, to skip most of the window cheaply.
    let mut bb = [f32::MAX, f32::MAX, f32::MIN, f32::MIN];
    for s in strokes {
        for p in &s.points {
            bb = [
                bb[0].min(p[0] - s.radius),
                bb[1].min(p[1] - s.radius),
                bb[2].max(p[0] + s.radius),
                bb[3].max(p[1] + s.radius),
            ];
        }
    }
    let mut hit: Vec<([f32; SH_COUNT], [f32; 3])> = Vec::new();
    let mut keep: Vec<[f32; SH_COUNT]> = Vec::new();
    for wy in 0..wh {
        for wx in 0..ww {
            let t = face.texels[(wy * ww + wx) as usize];
            let n = [t[0], t[1], t[2]];
            if t[3] < 0.5 || n[0] * n[0] + n[1] * n[1] + n[2] * n[2] < 0.25 {
                continue;
            }
            // Pixel centres, in the preview's pixel coordinates (as the page sends them).
            let p = [(x0 + wx) as f32 + 0.5, (y0 + wy) as f32 + 0.5];
            let inside_bb = p[0] >= bb[0] && p[0] <= bb[2] && p[1] >= bb[1] && p[1] <= bb[3];
            match inside_bb.then(|| wanted(strokes, p)).flatten() {
                Some(f) => hit.push((basis(n), f)),
                None => keep.push(basis(n)),
            }
        }
    }
    if hit.is_empty() {
        return Err(BrushError::MissesFace);
    }
    let stride = keep.len().div_ceil(MAX_KEEP).max(1);
    let keep: Vec<_> = keep.into_iter().step_by(stride).collect();
    let ws = W_STROKE / hit.len() as f64;
    let wk = if keep.is_empty() {
        0.0
    } else {
        W_KEEP / keep.len() as f64
    };

    let cur: [[f64; 3]; SH_COUNT] = current.0.map(|c| c.map(f64::from));
    let eval = |b: &[f32; SH_COUNT]| -> [f64; 3] {
        std::array::from_fn(|ch| b.iter().zip(&cur).map(|(bi, ci)| *bi as f64 * ci[ch]).sum())
    };
    let mut a = [[0.0f64; SH_COUNT]; SH_COUNT];
    let mut r = [[0.0f64; 3]; SH_COUNT];
    let mut add = |b: &[f32; SH_COUNT], target: [f64; 3], w: f64| {
        for i in 0..SH_COUNT {
            let bi = b[i] as f64 * w;
            for ch in 0..3 {
                r[i][ch] += bi * target[ch];
            }
            for j in 0..SH_COUNT {
                a[i][j] += bi * b[j] as f64;
            }
        }
    };
    for (b, f) in &hit {
        let e = eval(b);
        add(b, std::array::from_fn(|ch| e[ch] * f[ch] as f64), ws);
    }
    for b in &keep {
        add(b, eval(b), wk);
    }
    let trace: f64 = (0..SH_COUNT).map(|i| a[i][i]).sum::<f64>() / SH_COUNT as f64;
    let lambda = LAMBDA * trace.max(1e-12);
    for i in 0..SH_COUNT {
        a[i][i] += lambda;
        for ch in 0..3 {
            r[i][ch] += lambda * cur[i][ch];
        }
    }

    // The floor: on every direction, at least FLOOR × (the smallest factor, at most 1) × E′.
    let least = strokes.iter().flat_map(|s| s.factor).fold(1.0f32, f32::min) as f64;
    let dirs: Vec<[f32; SH_COUNT]> = sphere_directions(FLOOR_DIRECTIONS)
        .into_iter()
        .map(basis)
        .collect();
    let floor: Vec<[f64; 3]> = dirs
        .iter()
        .map(|b| eval(b).map(|e| FLOOR * least * e.max(0.0)))
        .collect();
    let w0 = W_FLOOR * W_STROKE;
    let mut out = [[0.0f64; 3]; SH_COUNT];
    for ch in 0..3 {
        // Per channel: the floor's active directions differ between channels.
        let mut weight = vec![0.0f64; dirs.len()];
        let mut c = [0.0f64; SH_COUNT];
        for _ in 0..FLOOR_ROUNDS {
            let mut ac = a;
            let mut rc = [[0.0f64; 3]; SH_COUNT];
            for (o, ri) in rc.iter_mut().zip(&r) {
                o[0] = ri[ch];
            }
            for ((b, f), w) in dirs.iter().zip(&floor).zip(&weight) {
                if *w == 0.0 {
                    continue;
                }
                for i in 0..SH_COUNT {
                    let bi = b[i] as f64 * w;
                    rc[i][0] += bi * f[ch];
                    for j in 0..SH_COUNT {
                        ac[i][j] += bi * b[j] as f64;
                    }
                }
            }
            let x = cholesky_solve(&ac, &rc, SH_COUNT)
                .ok_or(BrushError::Invalid("the strokes give no usable system"))?;
            c = x.map(|v| v[0]);
            let mut violated = false;
            for ((b, f), w) in dirs.iter().zip(&floor).zip(weight.iter_mut()) {
                let e: f64 = b.iter().zip(&c).map(|(bi, ci)| *bi as f64 * ci).sum();
                // A small tolerance: the penalty meets the floor from below, never exactly.
                if e < f[ch] - 1e-3 * f[ch].abs().max(1e-6) {
                    *w = if *w == 0.0 { w0 } else { *w * 2.0 };
                    violated = true;
                }
            }
            if !violated {
                break;
            }
        }
        for (o, ci) in out.iter_mut().zip(&c) {
            o[ch] = *ci;
        }
    }
    let out = ShRgb(out.map(|v| v.map(|x| x as f32)));
    if !out.is_finite() {
        return Err(BrushError::Invalid("the solve did not converge"));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 64 × 64 hemisphere facing the camera: pixel (x, y) → the sphere's normal there.
    fn sphere() -> Vec<[f32; 4]> {
        let n = 64u32;
        let mut texels = vec![[0.0f32; 4]; (n * n) as usize];
        for y in 0..n {
            for x in 0..n {
                let u = (x as f32 + 0.5) / n as f32 * 2.0 - 1.0;
                let v = 1.0 - (y as f32 + 0.5) / n as f32 * 2.0;
                let r2 = u * u + v * v;
                if r2 < 0.95 {
                    texels[(y * n + x) as usize] = [u, v, (1.0 - r2).sqrt(), 1.0];
                }
            }
        }
        texels
    }

    fn surface(texels: &[[f32; 4]]) -> Surface<'_> {
        Surface {
            window: [10, 20, 64, 64],
            texels,
        }
    }

    fn ambient(level: f32) -> ShRgb {
        ShRgb::uniform([level; 3])
    }

    #[test]
    fn brightening_the_left_side_lights_from_the_left() {
        let face = sphere();
        let cur = ambient(0.5);
        // A vertical stroke over the sphere's left third (window offset 10, 20).
        let stroke = Stroke {
            points: vec![[10.0 + 14.0, 20.0 + 10.0], [10.0 + 14.0, 20.0 + 54.0]],
            radius: 6.0,
            factor: [1.5; 3],
        };
        let new = solve(surface(&face), &cur, &[stroke]).unwrap();
        let left = new.eval([-0.8, 0.0, 0.6]);
        let right = new.eval([0.8, 0.0, 0.6]);
        assert!(
            left[0] > 0.65,
            "left side should approach 0.75, got {}",
            left[0]
        );
        assert!(
            right[0] < 0.55,
            "the right side should not brighten, got {}",
            right[0]
        );
        // Light now comes from the image's left: the (1,1) x-coefficient turned negative.
        assert!(new.0[3][0] < -0.05);
    }

    #[test]
    fn a_colour_stroke_changes_that_channel_only() {
        let face = sphere();
        let cur = ambient(0.4);
        let stroke = Stroke {
            points: vec![[42.0, 52.0]],
            radius: 20.0,
            factor: [1.4, 1.0, 1.0],
        };
        let new = solve(surface(&face), &cur, &[stroke]).unwrap();
        let c = new.eval([0.0, 0.0, 1.0]);
        assert!(c[0] > 0.5, "red should rise at the centre, got {}", c[0]);
        assert!(
            (c[1] - 0.4).abs() < 1e-4 && (c[2] - 0.4).abs() < 1e-4,
            "{c:?}"
        );
    }

    #[test]
    fn factor_one_keeps_the_lighting() {
        let face = sphere();
        let mut cur = ambient(0.4);
        cur.0[3] = [0.2, 0.1, 0.05];
        let stroke = Stroke {
            points: vec![[30.0, 40.0], [50.0, 60.0]],
            radius: 5.0,
            factor: [1.0; 3],
        };
        let new = solve(surface(&face), &cur, &[stroke]).unwrap();
        for i in 0..SH_COUNT {
            for ch in 0..3 {
                assert!((new.0[i][ch] - cur.0[i][ch]).abs() < 1e-4, "{i} {ch}");
            }
        }
    }

    #[test]
    fn bad_strokes_are_refused() {
        let face = sphere();
        let cur = ambient(0.4);
        let miss = Stroke {
            points: vec![[500.0, 500.0]],
            radius: 3.0,
            factor: [2.0; 3],
        };
        assert_eq!(
            solve(surface(&face), &cur, &[miss]),
            Err(BrushError::MissesFace)
        );
        let nan = Stroke {
            points: vec![[30.0, 40.0]],
            radius: 3.0,
            factor: [f32::NAN, 1.0, 1.0],
        };
        assert!(matches!(
            solve(surface(&face), &cur, &[nan]),
            Err(BrushError::Invalid(_))
        ));
        assert!(matches!(
            solve(surface(&face), &cur, &[]),
            Err(BrushError::Invalid(_))
        ));
    }

    /// The lowest value of `sh` over the whole sphere, per channel, relative to `cur` there.
    fn lowest_share(sh: &ShRgb, cur: &ShRgb) -> f32 {
        sphere_directions(4000)
            .into_iter()
            .map(|d| {
                let (e, c) = (sh.eval(d), cur.eval(d));
                (0..3)
                    .filter(|&ch| c[ch] > 1e-3)
                    .map(|ch| e[ch] / c[ch])
                    .fold(f32::MAX, f32::min)
            })
            .fold(f32::MAX, f32::min)
    }

    #[test]
    fn a_strong_stroke_never_turns_the_map_black() {
        // A face lit from the front and a bit from the left, a strong "brighter" stroke on the
        // left cheek: the plain least-squares answer dips below zero at grazing normals (the
        // black outline on the nose wing, the black crescent on the sphere).
        let face = sphere();
        let mut cur = ambient(0.3);
        cur.0[2] = [0.5; 3];
        cur.0[3] = [-0.2; 3];
        for (points, factor) in [
            (
                vec![[10.0 + 14.0, 20.0 + 24.0], [10.0 + 14.0, 20.0 + 40.0]],
                1.8,
            ),
            (vec![[10.0 + 12.0, 20.0 + 32.0]], 2.0),
            (
                vec![[10.0 + 50.0, 20.0 + 30.0], [10.0 + 52.0, 20.0 + 36.0]],
                0.55,
            ),
        ] {
            let stroke = Stroke {
                points,
                radius: 5.0,
                factor: [factor; 3],
            };
            let new = solve(surface(&face), &cur, &[stroke]).unwrap();
            let low = lowest_share(&new, &cur);
            let floor = (FLOOR as f32) * factor.min(1.0);
            assert!(
                low >= floor * 0.97,
                "factor {factor}: the map falls to {low} of the old one somewhere (floor {floor})"
            );
        }
    }
}
