//! The face's own shadows: what the head's depth hides of the sky at each pixel, as order-2
//! transfer vectors (Sloan, Kautz & Snyder 2002, precomputed radiance transfer), so that the
//! irradiance of a radiance environment map with coefficients `c` (eq. 16's, albedo and the
//! Lambert kernel folded in) at pixel `p` is
//!
//! ```text
//! E(p) = Σ_i c_i T̂_i(p),   T̂_i(p) = Y_i(n_p) − O_i(p),
//! O_i(p) = (1 / Â_l) ∫_{ω hidden from p} Y_i(ω) max(n_p · ω, 0) dω
//! ```
//!
//! instead of `E(n_p) = Σ_i c_i Y_i(n_p)` (eq. 16). Without occlusion `O = 0` and the two agree
//! exactly (Funk–Hecke: `∫ Y_i(ω) max(n · ω, 0) dω = Â_l Y_i(n)`); only the hidden part is
//! integrated numerically, so a pixel that sees its whole hemisphere keeps the smooth model's
//! value to the bit. The nose, the brows and the chin then shade the skin beside and under them
//! under a side or top light, in the estimation (eq. 16) and in the ratio (eq. 8, 13) alike.
//!
//! How: the window is reduced to a grid of at most [`ShadowOptions::grid`] cells a side (the
//! mean depth and normal of each cell's surface pixels); from each cell the horizon is found
//! along each of [`ShadowOptions::azimuths`] azimuths across the image (the steepest the grid's
//! depth, bilinear between cells, rises over the cell, for at most [`ShadowOptions::reach`] of
//! the window's larger side); of [`ShadowOptions::directions`] directions spread evenly over
//! the sphere (a Fibonacci lattice, each `4π / N` of solid angle), one above the cell's tangent
//! plane is hidden when it lies below the horizon of its nearest azimuth. `O` is kept
//! per cell and read back per pixel bilinearly ([`Occlusion::at`]): soft shadows are what an
//! order-2 light can make, so the grid loses nothing a ratio of two such lights could show.
//!
//! The same horizons give a distant light's cast shadow ([`Occlusion::light`]): the share of a
//! light from direction `d` that reaches each cell — 1 above its horizon along `d`'s azimuth, 0
//! below, a smooth step over a penumbra — for the dominant light of a map (the nose's shadow under
//! a side light, which an order-2 transfer can only blur away).
//!
//! No IO; the depth is the face's or the head's maps (camera frame: x right, y up, z toward the
//! viewer; depth in pixels, smaller is closer).

use rayon::prelude::*;
use relight_sh::{basis::basis, lambert::a_hat, SH_COUNT};

/// How the occlusion is sampled.
#[derive(Clone, Debug, PartialEq)]
pub struct ShadowOptions {
    /// Directions over the whole sphere (about half lie above a pixel's tangent plane).
    pub directions: usize,
    /// How far a ray is followed, as a share of the window's larger side.
    pub reach: f32,
    /// The grid's larger side, in cells.
    pub grid: usize,
    /// Azimuths across the image along which each cell's horizon is found (a direction is
    /// hidden when it lies below the horizon of its nearest azimuth).
    pub azimuths: usize,
}

impl Default for ShadowOptions {
    fn default() -> Self {
        ShadowOptions {
            directions: 128,
            reach: 0.35,
            grid: 48,
            azimuths: 16,
        }
    }
}

/// Why the occlusion could not be computed. Every message is one line.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum ShadowError {
    /// The maps do not have the window's size.
    #[error("shadows: {what} has {got} entries, the window {expected}")]
    Size {
        /// Which map.
        what: &'static str,
        /// Its length.
        got: usize,
        /// The window's pixel count.
        expected: usize,
    },
    /// An option is out of range.
    #[error("shadows: {0}")]
    Invalid(&'static str),
}

/// The hidden part `O_i` of every pixel's transfer vector over a window, kept on a coarse grid.
#[derive(Clone, Debug, PartialEq)]
pub struct Occlusion {
    grid: Cells,
    /// `O` per cell, row-major; zero where the cell sees its whole hemisphere or has no surface.
    cells: Vec<[f32; SH_COUNT]>,
    /// Per cell, [`Occlusion::azimuths`] horizons: the steepest the surface rises over the cell
    /// along each azimuth across the image, as a slope toward the viewer per pixel across
    /// (`−∞` where nothing rises within reach, or the cell has no surface).
    horizons: Vec<f32>,
    azimuths: usize,
}

/// How much of one distant light reaches each cell of an [`Occlusion`]'s grid
/// ([`Occlusion::light`]), read per pixel bilinearly ([`LightVisibility::at`]).
#[derive(Clone, Debug, PartialEq)]
pub struct LightVisibility {
    grid: Cells,
    cells: Vec<f32>,
}

impl LightVisibility {
    /// The share of the light reaching pixel `(x, y)` of the window, 0..1.
    pub fn at(&self, x: usize, y: usize) -> f32 {
        let ([a, b, d, e], tx, ty) = self.grid.corners(x, y);
        let c = &self.cells;
        let top = c[a] + tx * (c[b] - c[a]);
        let bottom = c[d] + tx * (c[e] - c[d]);
        top + ty * (bottom - top)
    }
}

/// The coarse grid's layout over the window: `stride` pixels a cell, `cols × rows` cells.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Cells {
    stride: usize,
    cols: usize,
    rows: usize,
}

impl Cells {
    /// Pixel `(x, y)`'s place on the grid: cell coordinates with the cells' centres at
    /// integers, clamped to the outermost centres.
    fn place(&self, x: usize, y: usize) -> (f32, f32) {
        let s = self.stride as f32;
        (
            ((x as f32 + 0.5) / s - 0.5).clamp(0.0, (self.cols - 1) as f32),
            ((y as f32 + 0.5) / s - 0.5).clamp(0.0, (self.rows - 1) as f32),
        )
    }

    /// The four cells around pixel `(x, y)` (top left, top right, bottom left, bottom right,
    /// row-major indices) and the pixel's place between their centres, for a bilinear read.
    fn corners(&self, x: usize, y: usize) -> ([usize; 4], f32, f32) {
        let (fx, fy) = self.place(x, y);
        let (x0, y0) = (fx as usize, fy as usize);
        let (x1, y1) = ((x0 + 1).min(self.cols - 1), (y0 + 1).min(self.rows - 1));
        let at = |cx: usize, cy: usize| cy * self.cols + cx;
        (
            [at(x0, y0), at(x1, y0), at(x0, y1), at(x1, y1)],
            fx - x0 as f32,
            fy - y0 as f32,
        )
    }
}

impl Occlusion {
    /// `O(p)` at pixel `(x, y)` of the window, bilinear between the cells' centres.
    pub fn at(&self, x: usize, y: usize) -> [f32; SH_COUNT] {
        let ([a, b, d, e], tx, ty) = self.grid.corners(x, y);
        let (a, b, d, e) = (
            &self.cells[a],
            &self.cells[b],
            &self.cells[d],
            &self.cells[e],
        );
        std::array::from_fn(|i| {
            let top = a[i] + tx * (b[i] - a[i]);
            let bottom = d[i] + tx * (e[i] - d[i]);
            top + ty * (bottom - top)
        })
    }

    /// How much of a distant light from unit direction `d` (camera frame) reaches each cell:
    /// 1 where it lies above the cell's horizon along its azimuth (linear between the two
    /// nearest azimuths) by more than `penumbra` radians (the light's angular radius), 0 below
    /// it by as much, a smooth step between. Straight from the front (no azimuth) and on cells
    /// without surface: 1.
    pub fn light(&self, d: [f32; 3], penumbra: f32) -> LightVisibility {
        let flat = d[0].hypot(d[1]);
        let turn = std::f32::consts::TAU;
        let az = self.azimuths;
        let cells = if flat < 1e-4 {
            vec![1.0; self.cells.len()]
        } else {
            let elevation = d[2].atan2(flat);
            let k = d[1].atan2(d[0]).rem_euclid(turn) / turn * az as f32;
            let (k0, t) = (k.floor() as usize % az, k - k.floor());
            let k1 = (k0 + 1) % az;
            let soft = penumbra.max(1e-3);
            (0..self.cells.len())
                .map(|c| {
                    let h = &self.horizons[c * az..(c + 1) * az];
                    let horizon = angle(h[k0]) + t * (angle(h[k1]) - angle(h[k0]));
                    let u = ((elevation - horizon) / soft * 0.5 + 0.5).clamp(0.0, 1.0);
                    u * u * (3.0 - 2.0 * u)
                })
                .collect()
        };
        LightVisibility {
            grid: self.grid,
            cells,
        }
    }

    /// The grid's size in cells, `(columns, rows)`: [`Occlusion::cell_values`] and
    /// [`Occlusion::horizon_angles`] are row-major over it.
    pub fn cell_count(&self) -> (usize, usize) {
        (self.grid.cols, self.grid.rows)
    }

    /// Pixel `(x, y)` of the window on the grid: cell coordinates with the cells' centres at
    /// integers, clamped to the outermost centres. [`Occlusion::at`] and [`LightVisibility::at`]
    /// interpolate bilinearly between the cells at `floor` and `floor + 1` (the last one past
    /// the grid's end) of each coordinate.
    pub fn cell_place(&self, x: usize, y: usize) -> (f32, f32) {
        self.grid.place(x, y)
    }

    /// `O` of each cell, row-major ([`Occlusion::cell_count`]).
    pub fn cell_values(&self) -> &[[f32; SH_COUNT]] {
        &self.cells
    }

    /// How many azimuths each cell has a horizon along (the first along +x, then turning
    /// toward +y, evenly over the full turn).
    pub fn azimuths(&self) -> usize {
        self.azimuths
    }

    /// Each cell's horizon along each of its [`Occlusion::azimuths`] as an elevation in
    /// radians above the image plane (−π/2 where nothing rises), cell by cell: what
    /// [`Occlusion::light`] compares a light's elevation with.
    pub fn horizon_angles(&self) -> Vec<f32> {
        self.horizons.iter().map(|&h| angle(h)).collect()
    }

    /// Whether no cell hides any direction (the transfer is then the smooth model's everywhere).
    pub fn is_empty(&self) -> bool {
        self.cells.iter().all(|c| c.iter().all(|&v| v == 0.0))
    }

    /// The share of the window's cells with some occlusion.
    pub fn occluded_share(&self) -> f32 {
        let n = self
            .cells
            .iter()
            .filter(|c| c.iter().any(|&v| v != 0.0))
            .count();
        n as f32 / self.cells.len().max(1) as f32
    }
}

/// A horizon's slope as an elevation angle: −π/2 where nothing rises.
fn angle(slope: f32) -> f32 {
    if slope == f32::NEG_INFINITY {
        -std::f32::consts::FRAC_PI_2
    } else {
        slope.atan()
    }
}

/// The coarse grid: each cell's mean depth and normal over its surface pixels.
struct Grid {
    cols: usize,
    rows: usize,
    depth: Vec<f32>,
    normal: Vec<[f32; 3]>,
    /// Whether the cell has surface pixels.
    surface: Vec<bool>,
}

impl Grid {
    fn new(depth: &[f32], normals: &[[f32; 3]], w: usize, h: usize, s: usize) -> Grid {
        let (cols, rows) = (w.div_ceil(s), h.div_ceil(s));
        let mut sum_d = vec![0.0f64; cols * rows];
        let mut sum_n = vec![[0.0f64; 3]; cols * rows];
        let mut count = vec![0u32; cols * rows];
        for y in 0..h {
            let cy = y / s;
            for x in 0..w {
                let n = normals[y * w + x];
                if n[0] * n[0] + n[1] * n[1] + n[2] * n[2] < 0.25 || !depth[y * w + x].is_finite() {
                    continue;
                }
                let c = cy * cols + x / s;
                sum_d[c] += depth[y * w + x] as f64;
                for k in 0..3 {
                    sum_n[c][k] += n[k] as f64;
                }
                count[c] += 1;
            }
        }
        let mut grid = Grid {
            cols,
            rows,
            depth: vec![0.0; cols * rows],
            normal: vec![[0.0; 3]; cols * rows],
            surface: vec![false; cols * rows],
        };
        for c in 0..cols * rows {
            if count[c] == 0 {
                continue;
            }
            let len = (sum_n[c][0].powi(2) + sum_n[c][1].powi(2) + sum_n[c][2].powi(2)).sqrt();
            if len <= 0.0 {
                continue;
            }
            grid.depth[c] = (sum_d[c] / count[c] as f64) as f32;
            grid.normal[c] = std::array::from_fn(|k| (sum_n[c][k] / len) as f32);
            grid.surface[c] = true;
        }
        grid
    }

    /// The surface's depth at cell coordinates `(x, y)` (cell centres at integers): bilinear
    /// where the four cells around have surface, else the nearest cell's, else none.
    fn depth_at(&self, x: f32, y: f32) -> Option<f32> {
        if x < 0.0 || y < 0.0 || x > (self.cols - 1) as f32 || y > (self.rows - 1) as f32 {
            return None;
        }
        let (x0, y0) = (x as usize, y as usize);
        let (x1, y1) = ((x0 + 1).min(self.cols - 1), (y0 + 1).min(self.rows - 1));
        let at = |cx: usize, cy: usize| cy * self.cols + cx;
        let four = [at(x0, y0), at(x1, y0), at(x0, y1), at(x1, y1)];
        if four.iter().all(|&c| self.surface[c]) {
            let (tx, ty) = (x - x0 as f32, y - y0 as f32);
            let d = |c: usize| self.depth[c];
            let top = d(four[0]) + tx * (d(four[1]) - d(four[0]));
            let bottom = d(four[2]) + tx * (d(four[3]) - d(four[2]));
            return Some(top + ty * (bottom - top));
        }
        let near = at((x + 0.5) as usize, (y + 0.5) as usize);
        self.surface[near].then(|| self.depth[near])
    }
}

/// The occlusion `O` of every pixel of a window from its depth and normals (`w · h` each,
/// row-major; pixels whose normal is not about unit length have no surface: they neither cast
/// nor receive a shadow).
///
/// # Errors
/// [`ShadowError`] for maps of the wrong size or options out of range.
pub fn occlusion(
    depth: &[f32],
    normals: &[[f32; 3]],
    (w, h): (usize, usize),
    opts: &ShadowOptions,
) -> Result<Occlusion, ShadowError> {
    let expected = w * h;
    for (what, got) in [("the depth", depth.len()), ("the normals", normals.len())] {
        if got != expected {
            return Err(ShadowError::Size {
                what,
                got,
                expected,
            });
        }
    }
    if !(8..=4096).contains(&opts.directions) {
        return Err(ShadowError::Invalid(
            "directions must be between 8 and 4096",
        ));
    }
    if !(opts.reach > 0.0 && opts.reach <= 1.0) {
        return Err(ShadowError::Invalid("reach must be in (0, 1]"));
    }
    if !(4..=1024).contains(&opts.grid) {
        return Err(ShadowError::Invalid(
            "grid must be between 4 and 1024 cells",
        ));
    }
    if !(4..=360).contains(&opts.azimuths) {
        return Err(ShadowError::Invalid("azimuths must be between 4 and 360"));
    }
    if expected == 0 {
        return Err(ShadowError::Invalid("the window is empty"));
    }
    let stride = w.max(h).div_ceil(opts.grid).max(1);
    let grid = Grid::new(depth, normals, w, h, stride);
    let s = stride as f32;
    // Each direction's solid angle and its basis over Â_l.
    let dirs = relight_sh::plausible::fibonacci_sphere(opts.directions);
    let weight = 4.0 * std::f32::consts::PI / opts.directions as f32;
    let scaled: Vec<[f32; SH_COUNT]> = dirs
        .iter()
        .map(|&d| {
            let y = basis(d);
            std::array::from_fn(|i| weight * y[i] / a_hat(i))
        })
        .collect();
    let steps = ((opts.reach * w.max(h) as f32) / s).ceil().max(1.0) as usize;
    // A ray leaves the surface this far above it (pixels): the grid's mean depth is half a
    // cell off a sloped surface at worst.
    let bias = 0.5 * s + 0.5;
    // Each direction's azimuth across the image (its nearest of the horizons') and its slope
    // toward the viewer per pixel across; straight along z nothing of a depth map lies across it.
    let az = opts.azimuths;
    let turn = std::f32::consts::TAU;
    let across: Vec<Option<(usize, f32)>> = dirs
        .iter()
        .map(|d| {
            let flat = d[0].hypot(d[1]);
            (flat >= 1e-4).then(|| {
                let phi = d[1].atan2(d[0]).rem_euclid(turn);
                ((phi / turn * az as f32).round() as usize % az, d[2] / flat)
            })
        })
        .collect();
    // One cell across the image per step along each horizon's azimuth: x right, rows down (y up
    // in the camera).
    let heading: Vec<(f32, f32)> = (0..az)
        .map(|k| {
            let phi = turn * k as f32 / az as f32;
            (phi.cos(), -phi.sin())
        })
        .collect();
    let (cols, rows) = (grid.cols, grid.rows);
    let mut cells = vec![[0.0f32; SH_COUNT]; cols * rows];
    let mut horizons = vec![f32::NEG_INFINITY; cols * rows * az];
    cells
        .par_chunks_mut(cols)
        .zip(horizons.par_chunks_mut(cols * az))
        .enumerate()
        .for_each(|(cy, (row, row_horizons))| {
            for (cx, (out, horizon)) in row.iter_mut().zip(row_horizons.chunks_mut(az)).enumerate()
            {
                let c = cy * cols + cx;
                if !grid.surface[c] {
                    continue;
                }
                let n = grid.normal[c];
                let z0 = -grid.depth[c];
                // The steepest the surface rises over the cell along each azimuth, per pixel.
                for (h, &(dx, dy)) in horizon.iter_mut().zip(&heading) {
                    *h = (1..=steps)
                        .filter_map(|u| {
                            let u = u as f32;
                            grid.depth_at(cx as f32 + u * dx, cy as f32 + u * dy)
                                .map(|depth| (-depth - z0 - bias) / (u * s))
                        })
                        .fold(f32::NEG_INFINITY, f32::max);
                }
                for ((d, y), a) in dirs.iter().zip(&scaled).zip(&across) {
                    let cos = n[0] * d[0] + n[1] * d[1] + n[2] * d[2];
                    let Some((k, slope)) = *a else { continue };
                    // Hidden: the surface passes in front of the ray somewhere along it.
                    if cos > 0.0 && slope < horizon[k] {
                        for i in 0..SH_COUNT {
                            out[i] += cos * y[i];
                        }
                    }
                }
            }
        });
    Ok(Occlusion {
        grid: Cells { stride, cols, rows },
        cells,
        horizons,
        azimuths: az,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const UP: [f32; 3] = [0.0, 0.0, 1.0];

    fn flat(w: usize, h: usize) -> (Vec<f32>, Vec<[f32; 3]>) {
        (vec![100.0; w * h], vec![UP; w * h])
    }

    /// A floor facing the camera, 96 × 64 pixels, with a wall 60 pixels closer to the camera
    /// over its right part (x ≥ 60), and its occlusion.
    fn wall() -> Occlusion {
        let (w, h) = (96, 64);
        let (mut d, n) = flat(w, h);
        for y in 0..h {
            for x in 60..w {
                d[y * w + x] = 40.0;
            }
        }
        occlusion(&d, &n, (w, h), &ShadowOptions::default()).unwrap()
    }

    #[test]
    fn a_plane_facing_the_camera_hides_nothing() {
        let (d, n) = flat(64, 48);
        let o = occlusion(&d, &n, (64, 48), &ShadowOptions::default()).unwrap();
        assert!(o.is_empty(), "share {}", o.occluded_share());
        assert_eq!(o.at(10, 10), [0.0; SH_COUNT]);
    }

    /// A wall standing toward the camera on the right of a floor facing the camera: the floor
    /// beside it loses the light from the right (x > 0), so its transfer's x term (index 3)
    /// drops: O_3 > 0; far from the wall, nothing.
    #[test]
    fn a_wall_hides_the_light_from_its_side() {
        let o = wall();
        let near = o.at(56, 32);
        let far = o.at(4, 32);
        assert!(near[3] > 0.05, "near the wall {near:?}");
        // Symmetric about the row through the middle: no y term.
        assert!(near[1].abs() < 0.2 * near[3], "{near:?}");
        assert!(far.iter().all(|v| v.abs() < 1e-3), "far {far:?}");
        // The light hidden can only be light from the wall's side: E of a light from the
        // left is not dimmed there, E of a light from the right is.
        let e = |dir: [f32; 3]| {
            let y = basis(dir);
            let t: Vec<f32> = (0..SH_COUNT)
                .map(|i| a_hat(i) * y[i] * (basis(UP)[i] - near[i]))
                .collect();
            t.iter().sum::<f32>()
        };
        let s = std::f32::consts::FRAC_1_SQRT_2;
        let (left, right) = (e([-s, 0.0, s]), e([s, 0.0, s]));
        assert!(right < 0.8 * left, "left {left} right {right}");
    }

    /// The same wall casts a distant light's shadow: a light low on the right is hidden beside
    /// it and seen far from it; a light from the left or the front is seen everywhere.
    #[test]
    fn a_wall_casts_the_shadow_of_a_light_from_its_side() {
        let o = wall();
        let (c, s) = (30f32.to_radians().cos(), 30f32.to_radians().sin());
        let right = o.light([c, 0.0, s], 0.1);
        let left = o.light([-c, 0.0, s], 0.1);
        let front = o.light(UP, 0.1);
        assert!(
            right.at(54, 32) < 0.05,
            "beside the wall {}",
            right.at(54, 32)
        );
        assert!(right.at(4, 32) > 0.95, "far from it {}", right.at(4, 32));
        for x in [4, 30, 54] {
            assert!(left.at(x, 32) > 0.95, "x {x}: {}", left.at(x, 32));
            assert_eq!(front.at(x, 32), 1.0);
        }
    }

    /// What a preview reads (each pixel's place on the grid, the cells' `O` and horizon
    /// angles) gives back what [`Occlusion::at`] and [`Occlusion::light`] give at every pixel:
    /// the studio's shader interpolates them itself.
    #[test]
    fn the_cells_and_places_read_back_the_occlusion_and_a_lights_share() {
        let o = wall();
        let (cols, rows) = o.cell_count();
        let (values, angles, az) = (o.cell_values(), o.horizon_angles(), o.azimuths());
        assert_eq!(
            (values.len(), angles.len()),
            (cols * rows, cols * rows * az)
        );
        let (c, s) = (30f32.to_radians().cos(), 30f32.to_radians().sin());
        let d = [c * 0.8, -c * 0.6, s];
        let light = o.light(d, 0.1);
        // The light's share per cell from the angles, as the studio's script computes it.
        let k =
            d[1].atan2(d[0]).rem_euclid(std::f32::consts::TAU) / std::f32::consts::TAU * az as f32;
        let (k0, t) = (k.floor() as usize % az, k - k.floor());
        let elevation = d[2].atan2(d[0].hypot(d[1]));
        let share: Vec<f32> = (0..cols * rows)
            .map(|i| {
                let h = &angles[i * az..(i + 1) * az];
                let horizon = h[k0] + t * (h[(k0 + 1) % az] - h[k0]);
                let u = ((elevation - horizon) / 0.1 * 0.5 + 0.5).clamp(0.0, 1.0);
                u * u * (3.0 - 2.0 * u)
            })
            .collect();
        let bilinear = |cx: f32, cy: f32, v: &dyn Fn(usize) -> f32| {
            let (x0, y0) = (cx.floor() as usize, cy.floor() as usize);
            let (x1, y1) = ((x0 + 1).min(cols - 1), (y0 + 1).min(rows - 1));
            let (tx, ty) = (cx - x0 as f32, cy - y0 as f32);
            let top = v(y0 * cols + x0) + tx * (v(y0 * cols + x1) - v(y0 * cols + x0));
            let bottom = v(y1 * cols + x0) + tx * (v(y1 * cols + x1) - v(y1 * cols + x0));
            top + ty * (bottom - top)
        };
        let mut shaded = 0;
        for y in 0..64 {
            for x in 0..96 {
                let (cx, cy) = o.cell_place(x, y);
                let want = o.at(x, y);
                for (i, &w) in want.iter().enumerate() {
                    let got = bilinear(cx, cy, &|c| values[c][i]);
                    assert!((got - w).abs() <= 1e-6, "O_{i} at ({x}, {y}): {got} vs {w}");
                }
                let got = bilinear(cx, cy, &|c| share[c]);
                assert!((got - light.at(x, y)).abs() <= 1e-5, "share at ({x}, {y})");
                shaded += usize::from(light.at(x, y) < 0.5);
            }
        }
        assert!(shaded > 100, "{shaded} pixels in the light's shadow");
    }

    /// The hidden part of a pixel's transfer is at most its whole transfer: a pit's floor that
    /// sees only a narrow cone keeps a little of its constant term, never below zero.
    #[test]
    fn a_pit_hides_most_but_not_more_than_all() {
        let (w, h) = (80, 80);
        let (mut d, n) = flat(w, h);
        for y in 0..h {
            for x in 0..w {
                let r = ((x as f32 - 40.0).powi(2) + (y as f32 - 40.0).powi(2)).sqrt();
                if r < 8.0 {
                    d[y * w + x] = 160.0; // a well 60 pixels deep
                }
            }
        }
        let o = occlusion(
            &d,
            &n,
            (w, h),
            &ShadowOptions {
                grid: 80,
                ..Default::default()
            },
        )
        .unwrap();
        let floor = o.at(40, 40);
        let whole = basis(UP)[0];
        assert!(floor[0] > 0.5 * whole, "{floor:?}");
        assert!(floor[0] < whole, "{floor:?} against {whole}");
    }

    #[test]
    fn bad_sizes_and_options_are_one_line_errors() {
        let (d, n) = flat(8, 8);
        let e = occlusion(&d[..10], &n, (8, 8), &ShadowOptions::default()).unwrap_err();
        assert!(e.to_string().contains("depth"), "{e}");
        let e = occlusion(
            &d,
            &n,
            (8, 8),
            &ShadowOptions {
                reach: 0.0,
                ..Default::default()
            },
        )
        .unwrap_err();
        assert!(!e.to_string().contains('\n'));
    }
}
