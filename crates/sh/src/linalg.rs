//! Small dense linear solvers, one of each kind, for the workspace's least-squares problems:
//! the normal equations of the radiance environment map (eq. 16, `relight-envmap`) and the
//! studio's brush (symmetric positive definite: [`cholesky_solve`]), and the manual route's
//! pose and thin-plate fit (§6, `relight-face`: a general system, [`lu_solve`]). The systems are
//! at most a few dozen unknowns, so plain `f64` loops beat a general-purpose library here.

/// Solves `m x = rhs` (three right-hand sides) for symmetric positive definite `m` of size `n`.
/// `None` when a pivot is not clearly positive (relative to the matrix's scale).
#[allow(clippy::needless_range_loop)] // the textbook recurrences read clearest with indices
pub fn cholesky_solve<const N: usize>(
    m: &[[f64; N]; N],
    rhs: &[[f64; 3]; N],
    n: usize,
) -> Option<[[f64; 3]; N]> {
    let mut l = [[0.0f64; N]; N];
    let scale = (0..n).map(|i| m[i][i].abs()).fold(0.0, f64::max);
    if scale <= 0.0 || !scale.is_finite() {
        return None;
    }
    for i in 0..n {
        for j in 0..=i {
            let mut s = m[i][j];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            if i == j {
                if s <= scale * 1e-13 || !s.is_finite() {
                    return None;
                }
                l[i][i] = s.sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    let mut x = [[0.0f64; 3]; N];
    for c in 0..3 {
        let mut y = [0.0f64; N];
        for i in 0..n {
            let mut s = rhs[i][c];
            for k in 0..i {
                s -= l[i][k] * y[k];
            }
            y[i] = s / l[i][i];
        }
        for i in (0..n).rev() {
            let mut s = y[i];
            for k in i + 1..n {
                s -= l[k][i] * x[k][c];
            }
            x[i][c] = s / l[i][i];
        }
    }
    Some(x)
}

/// Gaussian elimination with partial pivoting on an n×(n+m) augmented matrix; `None` when
/// (numerically) singular.
#[allow(clippy::needless_range_loop)] // row operations read clearest with indices
pub fn lu_solve(mut a: Vec<Vec<f64>>, n: usize, m: usize) -> Option<Vec<Vec<f64>>> {
    let scale = a
        .iter()
        .flat_map(|r| r[..n].iter())
        .fold(0.0f64, |s, v| s.max(v.abs()));
    if scale == 0.0 || !scale.is_finite() {
        return None;
    }
    for col in 0..n {
        let piv = (col..n).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[piv][col].abs() < 1e-12 * scale {
            return None;
        }
        a.swap(col, piv);
        for row in col + 1..n {
            let f = a[row][col] / a[col][col];
            if f != 0.0 {
                for k in col..n + m {
                    a[row][k] -= f * a[col][k];
                }
            }
        }
    }
    let mut x = vec![vec![0.0; m]; n];
    for col in (0..n).rev() {
        for j in 0..m {
            let s: f64 = (col + 1..n).map(|k| a[col][k] * x[k][j]).sum();
            x[col][j] = (a[col][n + j] - s) / a[col][col];
        }
    }
    x.iter().flatten().all(|v| v.is_finite()).then_some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_solves_a_spd_system_and_refuses_an_indefinite_one() {
        let m = [[4.0, 1.0, 0.0], [1.0, 3.0, 0.5], [0.0, 0.5, 2.0]];
        let x_true = [[1.0, -2.0, 0.5], [0.25, 1.0, -1.0], [2.0, 0.0, 3.0]];
        let mut rhs = [[0.0; 3]; 3];
        for i in 0..3 {
            for c in 0..3 {
                rhs[i][c] = (0..3).map(|k| m[i][k] * x_true[k][c]).sum();
            }
        }
        let x = cholesky_solve(&m, &rhs, 3).unwrap();
        for i in 0..3 {
            for c in 0..3 {
                assert!((x[i][c] - x_true[i][c]).abs() < 1e-12);
            }
        }
        let bad = [[1.0, 2.0], [2.0, 1.0]];
        assert!(cholesky_solve(&bad, &[[1.0; 3]; 2], 2).is_none());
    }

    #[test]
    fn lu_pivots_and_detects_singular_systems() {
        // A zero in the first pivot position needs a row swap.
        let a = vec![vec![0.0, 1.0, 3.0], vec![2.0, 1.0, 4.0]];
        let x = lu_solve(a, 2, 1).unwrap();
        assert!((x[0][0] - 0.5).abs() < 1e-12 && (x[1][0] - 3.0).abs() < 1e-12);
        let singular = vec![vec![1.0, 2.0, 1.0], vec![2.0, 4.0, 2.0]];
        assert!(lu_solve(singular, 2, 1).is_none());
    }
}
