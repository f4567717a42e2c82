//! Coarse grids of cells for smooth local means, one of each piece for the workspace: the
//! whole head's inflated surface and the person's share of a mixed pixel (`relight-head`, for
//! the ratio image of eq. 8 / 13 over the whole head) and the albedo bound's local mean
//! (`relight-ratio`). A stage sums what it needs per cell, smooths the cells with [`blur3`] and
//! reads them back at every pixel through the bilinear [`taps`] between cell centres, so the
//! result is smooth from pixel to pixel at a fraction of a full-resolution filter's cost.

use rayon::prelude::*;

/// Bilinear taps along one axis: pixel `p` of cells of side `cs`, `n` nodes at the cells'
/// centres. Returns the two nodes and the weight of the second.
#[inline]
pub fn taps(p: usize, cs: usize, n: usize) -> (usize, usize, f32) {
    let u = ((p as f32 + 0.5) / cs as f32 - 0.5).clamp(0.0, (n - 1) as f32);
    let i0 = (u as usize).min(n - 1);
    (i0, (i0 + 1).min(n - 1), u - i0 as f32)
}

/// The mean over each cell's 3 × 3 neighbourhood of a `w × h` grid (clipped at the border).
pub fn blur3(src: &[[f32; 4]], w: usize, h: usize) -> Vec<[f32; 4]> {
    let mut out = vec![[0.0f32; 4]; w * h];
    out.par_chunks_mut(w.max(1))
        .enumerate()
        .for_each(|(y, orow)| {
            for (x, o) in orow.iter_mut().enumerate() {
                let (mut acc, mut n) = ([0.0f32; 4], 0.0f32);
                for yy in y.saturating_sub(1)..(y + 2).min(h) {
                    for xx in x.saturating_sub(1)..(x + 2).min(w) {
                        for (a, v) in acc.iter_mut().zip(&src[yy * w + xx]) {
                            *a += v;
                        }
                        n += 1.0;
                    }
                }
                *o = acc.map(|v| v / n);
            }
        });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn taps_interpolate_between_cell_centres_and_clamp_at_the_ends() {
        // Cells of 4 pixels, 3 nodes at the cells' centres, x = 2, 6 and 10 (pixel p covers
        // p .. p + 1).
        assert_eq!(taps(0, 4, 3), (0, 1, 0.0));
        let (a, b, t) = taps(3, 4, 3); // 3.5: 1.5 of the 4 from node 0 to node 1
        assert_eq!((a, b), (0, 1));
        assert!((t - 0.375).abs() < 1e-6, "{t}");
        let (a, b, t) = taps(7, 4, 3); // 7.5: 1.5 past node 1
        assert_eq!((a, b), (1, 2));
        assert!((t - 0.375).abs() < 1e-6, "{t}");
        assert_eq!(taps(11, 4, 3), (2, 2, 0.0));
    }

    #[test]
    fn blur3_is_the_clipped_neighbourhood_mean() {
        // A 3 × 2 grid: the corner sees 4 cells, the middle of the top row 6.
        let src: Vec<[f32; 4]> = (0..6).map(|i| [i as f32; 4]).collect();
        let b = blur3(&src, 3, 2);
        assert_eq!(b[0][0], (0.0 + 1.0 + 3.0 + 4.0) / 4.0);
        assert_eq!(b[1][2], (0.0 + 1.0 + 2.0 + 3.0 + 4.0 + 5.0) / 6.0);
    }
}
