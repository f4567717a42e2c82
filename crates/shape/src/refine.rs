//! Shape from shading, refined from the mesh: the face's own normals from the photo's shading
//! under its estimated radiance environment map (the paper's "future work"; in the spirit of
//! Kemelmacher-Shlizerman & Basri 2011, *3D face reconstruction from a single image using a
//! single reference face shape*).
//!
//! The photo's skin is modelled as `I(p) = ρ(p) · E(n_p)` (eq. 16 with a slowly varying albedo
//! `ρ` instead of the mean one): what the smooth mesh cannot explain at a scale finer than
//! `ρ`'s is put down to the geometry. The unknown is a height field `u` added to the mesh's
//! surface (pixels toward the viewer), on a grid of at most [`RefineOptions::grid`] cells a
//! side. With the mesh's normal `n = g / |g|`, `g = (−h_x, −h_y, 1)`, a height change moves
//! `g` by `Δg = (−∂u/∂x, ∂u/∂row)` (image rows run down, the camera's y up), and to first order
//!
//! ```text
//! I / (ρ E(n)) − 1 ≈ (∇_g E(n) · Δg) / E(n),   ∇_g E = (1 − n nᵀ) ∇_n E / |g|,
//! ```
//!
//! per channel, one equation per channel and cell. Each pass solves, by conjugate gradients on
//! the normal equations (Jacobi-preconditioned, matrix-free on the grid),
//!
//! ```text
//! min_u Σ_cells w Σ_ch (a_ch · Δg(u) − r_ch)² + λ Σ (Δ_5 u_total)² + μ Σ u_total²
//! ```
//!
//! — forward differences for `Δg`, the 5-point Laplacian `Δ_5` of the whole correction (the
//! prior on the difference to the mesh, KSB's Laplacian-of-Gaussian on the reference's
//! difference), `μ` a small pull to the mesh where no cell has data — then moves the normals
//! and linearizes again. `ρ` is the implied albedo `I / E(n)` smoothed over
//! [`RefineOptions::albedo_radius`] of the window's width (weighted), recomputed each pass. The weights `w`
//! are the estimation's (skin only, Tukey's biweight: highlights, cast shadows, beard and
//! glasses at 0) times the skin prior, and cells too dark or too bright for their shading to
//! be trusted are left out: albedo edges (brows, lips, eyes, stubble) have no data term, so
//! they do not become bumps. The full-resolution normals are the mesh's own, each moved by the
//! slope of the grid's correction at that pixel (bilinear), so the mesh's detail is kept.
//!
//! No IO; the estimate of the light again with the refined normals is the caller's (eq. 16).

use rayon::prelude::*;
use relight_sh::{basis, ShRgb, SH_COUNT};

/// How the normals are refined.
#[derive(Clone, Debug, PartialEq)]
pub struct RefineOptions {
    /// The grid's larger side, in cells.
    pub grid: usize,
    /// Weight of the Laplacian prior on the height correction (relative to one cell's data).
    pub smoothness: f32,
    /// Pull of the height correction toward the mesh (0 where there is data makes it free).
    pub anchor: f32,
    /// Gauss–Newton passes (each relinearizes the shading at the moved normals).
    pub passes: usize,
    /// Conjugate-gradient iterations per pass.
    pub iterations: usize,
    /// The albedo's smoothing radius, as a share of the window's width.
    pub albedo_radius: f32,
    /// The largest tilt a refined normal may take from the mesh's, degrees.
    pub max_tilt_deg: f32,
}

impl Default for RefineOptions {
    fn default() -> Self {
        RefineOptions {
            grid: 64,
            smoothness: 2.0,
            anchor: 1e-3,
            passes: 2,
            iterations: 60,
            albedo_radius: 0.5,
            max_tilt_deg: 30.0,
        }
    }
}

/// Why the normals could not be refined. Every message is one line.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum RefineError {
    /// A buffer does not have the window's size.
    #[error("refine: {what} has {got} entries, the window {expected}")]
    Size {
        /// Which buffer.
        what: &'static str,
        /// Its length.
        got: usize,
        /// The window's pixel count.
        expected: usize,
    },
    /// An option is out of range.
    #[error("refine: {0}")]
    Invalid(&'static str),
}

/// What the refinement reads: a window's linear pixels, the mesh's normals there and the weight
/// each pixel's shading may have in the fit (0: none), `w · h` each.
pub struct Shading<'a> {
    /// Linear RGB, 1.0 = the photo's white.
    pub rgb: &'a [[f32; 3]],
    /// The mesh's unit normals (camera frame; zero where there is no surface).
    pub normals: &'a [[f32; 3]],
    /// Per-pixel weights of the data term (the estimate's robust weights times the skin prior).
    pub weights: &'a [f32],
    /// The window's size.
    pub size: (usize, usize),
}

/// A cell's data: mean colour, mean normal, summed weight.
#[derive(Clone, Copy, Default)]
struct Cell {
    rgb: [f32; 3],
    n: [f32; 3],
    w: f32,
    surface: bool,
}

fn cells(s: &Shading<'_>, stride: usize, cols: usize, rows: usize) -> Vec<Cell> {
    let (w, h) = s.size;
    let mut acc = vec![([0.0f64; 3], [0.0f64; 3], 0.0f64, 0u32); cols * rows];
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let n = s.normals[i];
            if n[2] <= 0.1 || !(n[0] + n[1] + n[2]).is_finite() {
                continue;
            }
            let c = &mut acc[(y / stride) * cols + x / stride];
            let wt = s.weights[i].max(0.0) as f64;
            for (k, &v) in n.iter().enumerate() {
                c.0[k] += wt * s.rgb[i][k] as f64;
                c.1[k] += v as f64;
            }
            c.2 += wt;
            c.3 += 1;
        }
    }
    acc.into_iter()
        .map(|(rgb, n, wt, count)| {
            if count == 0 {
                return Cell::default();
            }
            let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt().max(1e-12);
            let area = (stride * stride) as f64;
            Cell {
                rgb: if wt > 0.0 {
                    std::array::from_fn(|k| (rgb[k] / wt) as f32)
                } else {
                    [0.0; 3]
                },
                n: std::array::from_fn(|k| (n[k] / len) as f32),
                // The cell's weight: the mean weight over its pixels (a cell half covered counts half).
                w: (wt / area) as f32,
                surface: true,
            }
        })
        .collect()
}

/// `E(n)` per channel and its gradient in `n` (3 × 3: `[ch][axis]`).
fn shading(sh: &ShRgb, n: [f32; 3]) -> ([f32; 3], [[f32; 3]; 3]) {
    use relight_sh::basis::{C1, C2, C20, C22};
    let y = basis(n);
    let [x, yy, z] = n;
    // ∂Y_i/∂(x, y, z).
    let d: [[f32; 3]; SH_COUNT] = [
        [0.0, 0.0, 0.0],
        [0.0, C1, 0.0],
        [0.0, 0.0, C1],
        [C1, 0.0, 0.0],
        [C2 * yy, C2 * x, 0.0],
        [0.0, C2 * z, C2 * yy],
        [0.0, 0.0, 6.0 * C20 * z],
        [C2 * z, 0.0, C2 * x],
        [2.0 * C22 * x, -2.0 * C22 * yy, 0.0],
    ];
    let mut e = [0.0f32; 3];
    let mut g = [[0.0f32; 3]; 3];
    for i in 0..SH_COUNT {
        for ch in 0..3 {
            let c = sh.0[i][ch];
            e[ch] += c * y[i];
            for k in 0..3 {
                g[ch][k] += c * d[i][k];
            }
        }
    }
    (e, g)
}

/// Separable box-of-boxes blur (three passes ≈ Gaussian) of `v` weighted by `wt`, radius `r`
/// cells: `Σ w v / Σ w` around each cell.
fn weighted_blur(v: &[[f32; 3]], wt: &[f32], cols: usize, rows: usize, r: usize) -> Vec<[f32; 3]> {
    let mut num: Vec<[f32; 4]> = v
        .iter()
        .zip(wt)
        .map(|(c, &w)| [c[0] * w, c[1] * w, c[2] * w, w])
        .collect();
    for _ in 0..3 {
        num = box_pass(&num, cols, rows, r, true);
        num = box_pass(&num, cols, rows, r, false);
    }
    num.iter()
        .map(|a| {
            if a[3] > 1e-9 {
                [a[0] / a[3], a[1] / a[3], a[2] / a[3]]
            } else {
                [0.0; 3]
            }
        })
        .collect()
}

fn box_pass(v: &[[f32; 4]], cols: usize, rows: usize, r: usize, along_x: bool) -> Vec<[f32; 4]> {
    let mut out = vec![[0.0f32; 4]; v.len()];
    let (len, lines) = if along_x { (cols, rows) } else { (rows, cols) };
    let at = |line: usize, k: usize| {
        if along_x {
            line * cols + k
        } else {
            k * cols + line
        }
    };
    for line in 0..lines {
        for k in 0..len {
            let (a, b) = (k.saturating_sub(r), (k + r).min(len - 1));
            let mut s = [0.0f32; 4];
            for j in a..=b {
                let p = v[at(line, j)];
                for c in 0..4 {
                    s[c] += p[c];
                }
            }
            out[at(line, k)] = s;
        }
    }
    out
}

/// The linear system of one pass on the grid.
struct System {
    cols: usize,
    rows: usize,
    /// Per cell: the data rows' coefficients on (∂u/∂x forward, ∂u/∂row forward) and targets,
    /// per channel, already weighted by √w.
    a: Vec<[[f32; 2]; 3]>,
    r: Vec<[f32; 3]>,
    surface: Vec<bool>,
    smooth: f32,
    anchor: f32,
}

impl System {
    /// Forward differences at cell `c` ([`grad_fwd`]).
    fn grad(&self, u: &[f32], c: usize) -> [f32; 2] {
        grad_fwd(u, &self.surface, self.cols, self.rows, c)
    }

    /// The 5-point Laplacian over the surface's cells into `out` (0 off the surface).
    fn laplacian(&self, u: &[f32], out: &mut [f32]) {
        let (cols, rows) = (self.cols, self.rows);
        for (c, o) in out.iter_mut().enumerate() {
            if !self.surface[c] {
                *o = 0.0;
                continue;
            }
            let (x, y) = (c % cols, c / cols);
            let mut s = 0.0;
            let mut n = 0.0;
            if x > 0 && self.surface[c - 1] {
                s += u[c - 1];
                n += 1.0;
            }
            if x + 1 < cols && self.surface[c + 1] {
                s += u[c + 1];
                n += 1.0;
            }
            if y > 0 && self.surface[c - cols] {
                s += u[c - cols];
                n += 1.0;
            }
            if y + 1 < rows && self.surface[c + cols] {
                s += u[c + cols];
                n += 1.0;
            }
            *o = s - n * u[c];
        }
    }

    /// `out = A v` with `A = Dᵀ Aᵀ A D + λ Lᵀ L + μ` (`work`: scratch of the grid's size).
    fn apply(&self, v: &[f32], out: &mut [f32], work: &mut Work) {
        // Data: residual rows a · grad(v) per channel, spread back by Dᵀ.
        for (c, q) in work.q.iter_mut().enumerate() {
            *q = [0.0; 2];
            if !self.surface[c] {
                continue;
            }
            let g = self.grad(v, c);
            for a in &self.a[c] {
                let row = a[0] * g[0] + a[1] * g[1];
                q[0] += a[0] * row;
                q[1] += a[1] * row;
            }
        }
        self.laplacian(v, &mut work.lap);
        self.laplacian(&work.lap, &mut work.lap2);
        for (c, o) in out.iter_mut().enumerate() {
            *o = if self.surface[c] {
                self.anchor * v[c] + self.smooth * work.lap2[c] + self.dt(&work.q, c)
            } else {
                v[c]
            };
        }
    }

    /// `Dᵀ q` at cell `c` for forward differences: −q_x(c) − q_y(c) + q_x(c−1) + q_y(c−cols),
    /// each only where that difference exists.
    fn dt(&self, q: &[[f32; 2]], c: usize) -> f32 {
        let (cols, rows) = (self.cols, self.rows);
        let (x, y) = (c % cols, c / cols);
        let mut s = 0.0;
        if x + 1 < cols && self.surface[c + 1] {
            s -= q[c][0];
        }
        if y + 1 < rows && self.surface[c + cols] {
            s -= q[c][1];
        }
        if x > 0 && self.surface[c - 1] {
            s += q[c - 1][0];
        }
        if y > 0 && self.surface[c - cols] {
            s += q[c - cols][1];
        }
        s
    }

    /// The right-hand side `Dᵀ Aᵀ r − (λ LᵀL + μ) u`.
    fn rhs(&self, u: &[f32], work: &mut Work) -> Vec<f32> {
        for (c, q) in work.q.iter_mut().enumerate() {
            *q = [0.0; 2];
            if self.surface[c] {
                for (a, r) in self.a[c].iter().zip(&self.r[c]) {
                    q[0] += a[0] * r;
                    q[1] += a[1] * r;
                }
            }
        }
        self.laplacian(u, &mut work.lap);
        self.laplacian(&work.lap, &mut work.lap2);
        (0..u.len())
            .map(|c| {
                if !self.surface[c] {
                    return 0.0;
                }
                self.dt(&work.q, c) - self.smooth * work.lap2[c] - self.anchor * u[c]
            })
            .collect()
    }

    /// The diagonal of `A` (Jacobi preconditioner), approximately: the data's own terms, the
    /// bi-Laplacian's 20 and the anchor.
    fn diagonal(&self) -> Vec<f32> {
        (0..self.a.len())
            .map(|c| {
                if !self.surface[c] {
                    return 1.0;
                }
                let mut d = self.anchor + 20.0 * self.smooth;
                for ch in 0..3 {
                    let a = self.a[c][ch];
                    d += a[0] * a[0] + a[1] * a[1];
                }
                d
            })
            .collect()
    }
}

fn dot(a: &[f32], b: &[f32]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (*x as f64) * (*y as f64))
        .sum()
}

/// Scratch buffers of the grid's size for [`System::apply`].
struct Work {
    q: Vec<[f32; 2]>,
    lap: Vec<f32>,
    lap2: Vec<f32>,
}

impl Work {
    fn new(n: usize) -> Work {
        Work {
            q: vec![[0.0; 2]; n],
            lap: vec![0.0; n],
            lap2: vec![0.0; n],
        }
    }
}

/// Preconditioned conjugate gradients for `A x = b` from `x = 0`.
fn solve(sys: &System, b: &[f32], iterations: usize, work: &mut Work) -> Vec<f32> {
    let n = b.len();
    let diag = sys.diagonal();
    let mut x = vec![0.0f32; n];
    let mut r = b.to_vec();
    let mut z: Vec<f32> = r.iter().zip(&diag).map(|(r, d)| r / d).collect();
    let mut p = z.clone();
    let mut ap = vec![0.0f32; n];
    let mut rz = dot(&r, &z);
    let b2 = dot(b, b).max(1e-30);
    for _ in 0..iterations {
        sys.apply(&p, &mut ap, work);
        let pap = dot(&p, &ap);
        if pap <= 0.0 {
            break;
        }
        let alpha = (rz / pap) as f32;
        for i in 0..n {
            x[i] += alpha * p[i];
            r[i] -= alpha * ap[i];
        }
        if dot(&r, &r) < 1e-10 * b2 {
            break;
        }
        for i in 0..n {
            z[i] = r[i] / diag[i];
        }
        let rz2 = dot(&r, &z);
        let beta = (rz2 / rz) as f32;
        rz = rz2;
        for i in 0..n {
            p[i] = z[i] + beta * p[i];
        }
    }
    x
}

/// `n` moved by `Δg = (dgx, dgy)` in gradient space (`g = n / n_z`), renormalized; at most
/// `max_tilt` (cosine) from `n`. Non-facing normals (`n_z ≤ 0.1`) are kept.
fn moved(n: [f32; 3], dgx: f32, dgy: f32, min_cos: f32) -> [f32; 3] {
    if n[2] <= 0.1 {
        return n;
    }
    let g = [n[0] / n[2] + dgx, n[1] / n[2] + dgy, 1.0];
    let len = (g[0] * g[0] + g[1] * g[1] + 1.0).sqrt();
    let m = [g[0] / len, g[1] / len, g[2] / len];
    let cos = m[0] * n[0] + m[1] * n[1] + m[2] * n[2];
    if cos >= min_cos {
        return m;
    }
    // Too far: along the great circle from n toward m, at the largest tilt allowed.
    let t = [m[0] - cos * n[0], m[1] - cos * n[1], m[2] - cos * n[2]];
    let tl = (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt().max(1e-12);
    let sin = (1.0 - min_cos * min_cos).max(0.0).sqrt();
    std::array::from_fn(|k| min_cos * n[k] + sin * t[k] / tl)
}

/// The mesh's normals over a window refined from its shading under `sh` (the face's estimated
/// radiance environment map, eq. 16), unit length, `w · h` of them.
///
/// # Errors
/// [`RefineError`] for buffers of the wrong size or options out of range.
pub fn refine_normals(
    s: &Shading<'_>,
    sh: &ShRgb,
    opts: &RefineOptions,
) -> Result<Vec<[f32; 3]>, RefineError> {
    let (w, h) = s.size;
    let expected = w * h;
    for (what, got) in [
        ("rgb", s.rgb.len()),
        ("normals", s.normals.len()),
        ("weights", s.weights.len()),
    ] {
        if got != expected {
            return Err(RefineError::Size {
                what,
                got,
                expected,
            });
        }
    }
    if expected == 0 {
        return Err(RefineError::Invalid("the window is empty"));
    }
    if !(4..=1024).contains(&opts.grid) || opts.passes > 16 || opts.iterations > 10_000 {
        return Err(RefineError::Invalid(
            "grid, passes or iterations out of range",
        ));
    }
    let ok = |v: f32| v.is_finite() && v >= 0.0;
    let in_range = ok(opts.smoothness)
        && ok(opts.anchor)
        && opts.albedo_radius > 0.0
        && opts.albedo_radius <= 1.0
        && opts.max_tilt_deg > 0.0
        && opts.max_tilt_deg <= 90.0;
    if !in_range {
        return Err(RefineError::Invalid(
            "smoothness, anchor, albedo radius or tilt out of range",
        ));
    }
    let stride = w.max(h).div_ceil(opts.grid).max(1);
    let (cols, rows) = (w.div_ceil(stride), h.div_ceil(stride));
    let cell = cells(s, stride, cols, rows);
    let surface: Vec<bool> = cell.iter().map(|c| c.surface).collect();
    let min_cos = opts.max_tilt_deg.to_radians().cos();
    let radius = ((opts.albedo_radius * w as f32) / stride as f32)
        .round()
        .max(1.0) as usize;
    // Heights are in pixels; a forward difference over a cell is Δu / stride of slope.
    let per_cell = 1.0 / stride as f32;
    let mut u = vec![0.0f32; cols * rows];
    for _ in 0..opts.passes {
        // The cells' normals under the current correction.
        let normals: Vec<[f32; 3]> = (0..cols * rows)
            .map(|c| {
                let sys_grad = grad_fwd(&u, &surface, cols, rows, c);
                moved(
                    cell[c].n,
                    -sys_grad[0] * per_cell,
                    sys_grad[1] * per_cell,
                    min_cos,
                )
            })
            .collect();
        let shaded: Vec<([f32; 3], [[f32; 3]; 3])> =
            normals.iter().map(|&n| shading(sh, n)).collect();
        // Usable cells: some weight, every channel's E and I well above zero and I below clipping.
        let usable: Vec<f32> = (0..cols * rows)
            .map(|c| {
                let (e, _) = shaded[c];
                let i = cell[c].rgb;
                let good = cell[c].surface
                    && cell[c].w > 0.05
                    && (0..3).all(|k| e[k] > 1e-3 && i[k] > 0.01 && i[k] < 0.95);
                if good {
                    cell[c].w
                } else {
                    0.0
                }
            })
            .collect();
        let implied: Vec<[f32; 3]> = (0..cols * rows)
            .map(|c| {
                let (e, _) = shaded[c];
                std::array::from_fn(|k| {
                    if usable[c] > 0.0 {
                        cell[c].rgb[k] / e[k]
                    } else {
                        0.0
                    }
                })
            })
            .collect();
        let albedo = weighted_blur(&implied, &usable, cols, rows, radius);
        let mut a = vec![[[0.0f32; 2]; 3]; cols * rows];
        let mut r = vec![[0.0f32; 3]; cols * rows];
        for c in 0..cols * rows {
            if usable[c] <= 0.0 || albedo[c].iter().any(|&v| v <= 0.0) {
                continue;
            }
            let n = normals[c];
            let (e, de) = shaded[c];
            let gl = (1.0 + (n[0] / n[2]).powi(2) + (n[1] / n[2]).powi(2)).sqrt();
            let sw = usable[c].sqrt();
            for ch in 0..3 {
                // ∇_g E = (1 − n nᵀ) ∇_n E / |g|, relative to E.
                let dn = de[ch];
                let along = dn[0] * n[0] + dn[1] * n[1] + dn[2] * n[2];
                let gx = (dn[0] - along * n[0]) / gl / e[ch];
                let gy = (dn[1] - along * n[1]) / gl / e[ch];
                // Δg = (−∂u/∂x, +∂u/∂row) per pixel: the forward differences over a cell.
                a[c][ch] = [-gx * per_cell * sw, gy * per_cell * sw];
                r[c][ch] = (cell[c].rgb[ch] / (albedo[c][ch] * e[ch]) - 1.0) * sw;
            }
        }
        let sys = System {
            cols,
            rows,
            a,
            r,
            surface: surface.clone(),
            smooth: opts.smoothness,
            anchor: opts.anchor,
        };
        // The increment around the current u: the data's residual already is at u.
        let mut work = Work::new(cols * rows);
        let b = sys.rhs(&u, &mut work);
        let du = solve(&sys, &b, opts.iterations, &mut work);
        for (v, d) in u.iter_mut().zip(&du) {
            *v += d;
        }
    }
    // Full resolution: each pixel's mesh normal moved by the correction's slope there.
    let fwd: Vec<[f32; 2]> = (0..cols * rows)
        .map(|c| grad_fwd(&u, &surface, cols, rows, c))
        .collect();
    let out: Vec<[f32; 3]> = (0..h)
        .into_par_iter()
        .flat_map_iter(|y| {
            let fwd = &fwd;
            (0..w).map(move |x| {
                let n = s.normals[y * w + x];
                let (dx, dy) = slope_at(fwd, cols, rows, stride, x, y);
                moved(n, -dx, dy, min_cos)
            })
        })
        .collect();
    Ok(out)
}

/// Forward differences of `u` at cell `c` (0 past the edge or off the surface).
fn grad_fwd(u: &[f32], surface: &[bool], cols: usize, rows: usize, c: usize) -> [f32; 2] {
    let (x, y) = (c % cols, c / cols);
    let dx = if x + 1 < cols && surface[c + 1] && surface[c] {
        u[c + 1] - u[c]
    } else {
        0.0
    };
    let dy = if y + 1 < rows && surface[c + cols] && surface[c] {
        u[c + cols] - u[c]
    } else {
        0.0
    };
    [dx, dy]
}

/// The slope (∂u/∂x, ∂u/∂row) per pixel at pixel `(x, y)`: the cells' forward differences
/// `fwd`, bilinear between where they lie (half a cell past the cell's centre).
fn slope_at(
    fwd: &[[f32; 2]],
    cols: usize,
    rows: usize,
    stride: usize,
    x: usize,
    y: usize,
) -> (f32, f32) {
    let s = stride as f32;
    let fx = ((x as f32 + 0.5) / s - 1.0).clamp(0.0, (cols.max(2) - 2) as f32);
    let fy = ((y as f32 + 0.5) / s - 0.5).clamp(0.0, (rows - 1) as f32);
    let gx = bilinear(|cx, cy| fwd[cy * cols + cx][0], fx, fy, cols, rows);
    let fx2 = ((x as f32 + 0.5) / s - 0.5).clamp(0.0, (cols - 1) as f32);
    let fy2 = ((y as f32 + 0.5) / s - 1.0).clamp(0.0, (rows.max(2) - 2) as f32);
    let gy = bilinear(|cx, cy| fwd[cy * cols + cx][1], fx2, fy2, cols, rows);
    (gx / s, gy / s)
}

fn bilinear(f: impl Fn(usize, usize) -> f32, x: f32, y: f32, cols: usize, rows: usize) -> f32 {
    let (x0, y0) = (x as usize, y as usize);
    let (x1, y1) = ((x0 + 1).min(cols - 1), (y0 + 1).min(rows - 1));
    let (tx, ty) = (x - x0 as f32, y - y0 as f32);
    let top = f(x0, y0) + tx * (f(x1, y0) - f(x0, y0));
    let bottom = f(x0, y1) + tx * (f(x1, y1) - f(x0, y1));
    top + ty * (bottom - top)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A light from the upper right with some ambient (eq. 16's coefficients of a white
    /// albedo 0.6 under ambient 0.2 and a distant light 0.8).
    fn light() -> ShRgb {
        let d = [0.5f32, 0.3, 0.81];
        let l = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        let d = [d[0] / l, d[1] / l, d[2] / l];
        let y = basis(d);
        let mut sh = ShRgb::ZERO;
        for (i, (row, yi)) in sh.0.iter_mut().zip(y).enumerate() {
            *row = [0.6 * 0.8 * relight_sh::lambert::a_hat(i) * yi; 3];
        }
        for ch in 0..3 {
            sh.0[0][ch] += 0.6 * 0.2 * 2.0 * std::f32::consts::PI.sqrt();
        }
        sh
    }

    fn angle(a: [f32; 3], b: [f32; 3]) -> f32 {
        (a[0] * b[0] + a[1] * b[1] + a[2] * b[2])
            .clamp(-1.0, 1.0)
            .acos()
            .to_degrees()
    }

    /// The most any normal moves under the default refinement, degrees.
    fn largest_move(s: &Shading<'_>, sh: &ShRgb) -> f32 {
        let r = refine_normals(s, sh, &RefineOptions::default()).unwrap();
        s.normals
            .iter()
            .zip(&r)
            .map(|(&a, &b)| angle(a, b))
            .fold(0.0f32, f32::max)
    }

    /// A bump the mesh does not have (a cheekbone, the nose's bridge: a Gaussian 6 pixels high,
    /// σ 7 pixels, on a plane), rendered under a known light: the refined normals come closer
    /// to the true ones than the mesh's flat ones.
    #[test]
    fn a_bump_the_mesh_misses_is_found_from_its_shading() {
        let (w, h) = (96usize, 96usize);
        let sh = light();
        let (amp, sigma) = (6.0f32, 7.0f32);
        let truth_at = |x: usize, y: usize| -> [f32; 3] {
            let (px, py) = (x as f32 - 48.0, y as f32 - 48.0);
            let b = amp * (-(px * px + py * py) / (2.0 * sigma * sigma)).exp();
            // h = b: ∂h/∂x = −px b / σ², ∂h/∂row = −py b / σ²; g = (−∂h/∂x, +∂h/∂row, 1).
            let (hx, hrow) = (-px * b / (sigma * sigma), -py * b / (sigma * sigma));
            let g = [-hx, hrow, 1.0];
            let l = (g[0] * g[0] + g[1] * g[1] + 1.0).sqrt();
            [g[0] / l, g[1] / l, g[2] / l]
        };
        let truth: Vec<[f32; 3]> = (0..w * h).map(|i| truth_at(i % w, i / w)).collect();
        let mesh = vec![[0.0f32, 0.0, 1.0]; w * h];
        let rgb: Vec<[f32; 3]> = truth.iter().map(|&n| sh.eval(n)).collect();
        let weights = vec![1.0f32; w * h];
        let s = Shading {
            rgb: &rgb,
            normals: &mesh,
            weights: &weights,
            size: (w, h),
        };
        // A cell a pixel (the bump is 14 pixels across), a light prior, three passes.
        let opts = RefineOptions {
            grid: 96,
            smoothness: 0.25,
            passes: 3,
            iterations: 150,
            ..RefineOptions::default()
        };
        let r = refine_normals(&s, &sh, &opts).unwrap();
        let median = |mut v: Vec<f32>| {
            v.sort_by(f32::total_cmp);
            v[v.len() / 2]
        };
        let bump = |i: usize| {
            let (px, py) = ((i % w) as f32 - 48.0, (i / w) as f32 - 48.0);
            (px * px + py * py).sqrt() < 2.0 * sigma
        };
        let before = median(
            (0..w * h)
                .filter(|&i| bump(i))
                .map(|i| angle(mesh[i], truth[i]))
                .collect(),
        );
        let after = median(
            (0..w * h)
                .filter(|&i| bump(i))
                .map(|i| angle(r[i], truth[i]))
                .collect(),
        );
        assert!(
            after < 0.5 * before,
            "median error over the bump {before:.2}° → {after:.2}°"
        );
    }

    /// Shading the mesh explains already (the photo rendered from the mesh's own normals)
    /// leaves the normals where they are.
    #[test]
    fn a_face_the_mesh_explains_is_left_alone() {
        let (w, h) = (64usize, 64usize);
        let sh = light();
        let n: Vec<[f32; 3]> = (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f32 - 32.0, 32.0 - (i / w) as f32);
                let g = [0.01 * x, 0.01 * y, 1.0];
                let l = (g[0] * g[0] + g[1] * g[1] + 1.0).sqrt();
                [g[0] / l, g[1] / l, 1.0 / l]
            })
            .collect();
        let rgb: Vec<[f32; 3]> = n.iter().map(|&v| sh.eval(v)).collect();
        let weights = vec![1.0f32; w * h];
        let s = Shading {
            rgb: &rgb,
            normals: &n,
            weights: &weights,
            size: (w, h),
        };
        let worst = largest_move(&s, &sh);
        assert!(worst < 0.5, "moved {worst:.3}°");
    }

    /// Pixels without weight (an eyebrow's albedo edge) have no data: a dark stripe there is
    /// not turned into a groove.
    #[test]
    fn an_albedo_edge_without_weight_is_no_bump() {
        let (w, h) = (64usize, 64usize);
        let sh = light();
        let n = vec![[0.0f32, 0.0, 1.0]; w * h];
        let mut rgb: Vec<[f32; 3]> = n.iter().map(|&v| sh.eval(v)).collect();
        let mut weights = vec![1.0f32; w * h];
        for y in 28..36 {
            for x in 0..w {
                let i = y * w + x;
                rgb[i] = [rgb[i][0] * 0.3, rgb[i][1] * 0.3, rgb[i][2] * 0.3];
                weights[i] = 0.0;
            }
        }
        let s = Shading {
            rgb: &rgb,
            normals: &n,
            weights: &weights,
            size: (w, h),
        };
        let worst = largest_move(&s, &sh);
        assert!(worst < 1.0, "moved {worst:.3}°");
    }

    #[test]
    fn wrong_sizes_are_one_line_errors() {
        let n = vec![[0.0f32, 0.0, 1.0]; 4];
        let rgb = vec![[0.5f32; 3]; 3];
        let w = vec![1.0f32; 4];
        let s = Shading {
            rgb: &rgb,
            normals: &n,
            weights: &w,
            size: (2, 2),
        };
        let e = refine_normals(&s, &light(), &RefineOptions::default()).unwrap_err();
        assert!(
            e.to_string().contains("rgb") && !e.to_string().contains('\n'),
            "{e}"
        );
    }
}
