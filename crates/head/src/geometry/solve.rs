//! A small elliptic solver for the head geometry: Σₙ aₙ (uₙ − u) = f on a masked grid, solved by
//! cascadic multigrid (the problem restricted to 2× coarser grids down to ≤ 8 cells, solved there,
//! injected upward and smoothed by SOR at each level).
//!
//! Free cells are unknowns; fixed cells hold Dirichlet values; missing neighbours (outside the
//! grid) are Neumann (zero flux). At the finest level a free cell next to a fixed cell may see
//! that neighbour's value at a fraction θ ∈ (0, 1] of the cell spacing (Shortley–Weller), which
//! puts a silhouette between cell centres where the matte crosses ½. It serves the inflation
//! Δg = −1 (g = h², the head's height squared, whose normals feed the ratio image of the paper's
//! eq. 8/13) and the harmonic extension of the face mesh's residuals.

/// Relaxation factor of the SOR sweeps.
const OMEGA: f32 = 1.7;
/// The coarsest grid's largest side.
const COARSEST: usize = 8;

/// The problem on one level.
pub(crate) struct Grid<'a> {
    pub w: usize,
    pub h: usize,
    /// Dirichlet cells (their value is kept).
    pub fixed: &'a [bool],
    /// Per free cell the fraction θ of the spacing at which each fixed neighbour's value holds,
    /// in the order left, right, up, down (1 where the neighbour is free or the value is at the
    /// neighbour's centre). `None`: θ = 1 everywhere.
    pub theta: Option<&'a [[f32; 4]]>,
}

/// Solves Σ aₙ (uₙ − u) = `f` (f per cell, in units of the cell spacing²: for Δu = c on cells
/// of side s, f = c·s²) for the free cells of `u`, starting from its values; `iters` SOR sweeps
/// at this level, twice as many at each coarser one (at most 256).
pub(crate) fn solve<const K: usize>(g: &Grid, u: &mut [[f32; K]], f: f32, iters: usize) {
    let (w, h) = (g.w, g.h);
    debug_assert_eq!(u.len(), w * h);
    if w.max(h) <= COARSEST {
        // The coarsest level: enough sweeps to converge on ≤ 8² cells.
        sor(g, u, f, 256);
        return;
    }
    {
        let (cw, ch) = (w.div_ceil(2), h.div_ceil(2));
        let mut cfixed = vec![false; cw * ch];
        let mut cu = vec![[0.0f32; K]; cw * ch];
        for cy in 0..ch {
            for cx in 0..cw {
                let (mut n, mut nf, mut sum) = (0usize, 0usize, [0.0f32; K]);
                let mut free_sum = [0.0f32; K];
                for y in 2 * cy..(2 * cy + 2).min(h) {
                    for x in 2 * cx..(2 * cx + 2).min(w) {
                        let i = y * w + x;
                        n += 1;
                        if g.fixed[i] {
                            nf += 1;
                            for k in 0..K {
                                sum[k] += u[i][k];
                            }
                        } else {
                            for k in 0..K {
                                free_sum[k] += u[i][k];
                            }
                        }
                    }
                }
                let c = cy * cw + cx;
                if nf * 2 >= n {
                    cfixed[c] = true;
                    cu[c] = sum.map(|v| v / nf as f32);
                } else {
                    cu[c] = free_sum.map(|v| v / (n - nf) as f32);
                }
            }
        }
        let coarse = Grid {
            w: cw,
            h: ch,
            fixed: &cfixed,
            theta: None,
        };
        solve(&coarse, &mut cu, 4.0 * f, (iters * 2).min(256));
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                if !g.fixed[i] {
                    u[i] = cu[(y / 2) * cw + x / 2];
                }
            }
        }
    }
    sor(g, u, f, iters);
}

fn sor<const K: usize>(g: &Grid, u: &mut [[f32; K]], f: f32, iters: usize) {
    let (w, h) = (g.w, g.h);
    // Per free cell, its neighbours and their weights, computed once for all sweeps: left,
    // right, up, down, a missing neighbour (outside the grid: Neumann) as the cell itself with
    // weight 0, and the weights' sum.
    let mut cells: Vec<Stencil> = Vec::new();
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            if g.fixed[i] {
                continue;
            }
            let th = g.theta.map_or([1.0; 4], |t| t[i]);
            let nb = [
                (x > 0).then(|| i - 1),
                (x + 1 < w).then(|| i + 1),
                (y > 0).then(|| i - w),
                (y + 1 < h).then(|| i + w),
            ];
            let mut c = Stencil {
                cell: i,
                nb: [i; 4],
                a: [0.0; 4],
                asum: 0.0,
            };
            for axis in 0..2 {
                let (l, r) = (nb[2 * axis], nb[2 * axis + 1]);
                let (tl, tr) = (th[2 * axis], th[2 * axis + 1]);
                match (l, r) {
                    (Some(l), Some(r)) => {
                        let (al, ar) = (2.0 / (tl * (tl + tr)), 2.0 / (tr * (tl + tr)));
                        c.asum += al + ar;
                        c.nb[2 * axis] = l;
                        c.nb[2 * axis + 1] = r;
                        c.a[2 * axis] = al;
                        c.a[2 * axis + 1] = ar;
                    }
                    (Some(j), None) | (None, Some(j)) => {
                        // One-sided: the missing side mirrors this cell.
                        let side = if l.is_some() { 2 * axis } else { 2 * axis + 1 };
                        let t = th[side];
                        let a = 1.0 / (t * t);
                        c.asum += a;
                        c.nb[side] = j;
                        c.a[side] = a;
                    }
                    (None, None) => {}
                }
            }
            if c.asum > 0.0 {
                cells.push(c);
            }
        }
    }
    for _ in 0..iters {
        for c in &cells {
            let mut acc = [0.0f32; K];
            for axis in 0..2 {
                let (l, r) = (c.nb[2 * axis], c.nb[2 * axis + 1]);
                let (al, ar) = (c.a[2 * axis], c.a[2 * axis + 1]);
                for k in 0..K {
                    acc[k] += al * u[l][k] + ar * u[r][k];
                }
            }
            let v = &mut u[c.cell];
            for k in 0..K {
                let target = (acc[k] - f) / c.asum;
                v[k] += OMEGA * (target - v[k]);
            }
        }
    }
}

/// One free cell's five-point stencil ([`sor`]).
struct Stencil {
    cell: usize,
    /// Left, right, up, down (the cell itself where the neighbour is missing).
    nb: [usize; 4],
    /// Their weights (0 where missing).
    a: [f32; 4],
    /// The weights' sum, added axis by axis.
    asum: f32,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn disc_inflation_is_a_paraboloid() {
        // Δg = −1 on a disc of radius R with g = 0 outside: g = (R² − r²)/4.
        let n = 64usize;
        let r0 = 28.0f32;
        let c = n as f32 / 2.0;
        let fixed: Vec<bool> = (0..n * n)
            .map(|i| {
                let (x, y) = ((i % n) as f32 + 0.5 - c, (i / n) as f32 + 0.5 - c);
                x * x + y * y >= r0 * r0
            })
            .collect();
        let mut u = vec![[0.0f32; 1]; n * n];
        let g = Grid {
            w: n,
            h: n,
            fixed: &fixed,
            theta: None,
        };
        solve(&g, &mut u, -1.0, 40);
        let centre = u[(n / 2) * n + n / 2][0];
        let expect = r0 * r0 / 4.0;
        assert!(
            (centre - expect).abs() < 0.06 * expect,
            "centre {centre} vs {expect}"
        );
    }
}
