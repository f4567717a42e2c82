//! The ratio image with the face's own shadows (eq. 8 and 13 with order-2 transfer vectors,
//! Sloan, Kautz & Snyder 2002): where the head's depth hides part of a pixel's sky, a map's
//! irradiance is `E(p) = Σ_i c_i (Y_i(n_p) − O_i(p))` instead of `E(n_p)`, `O` the hidden part
//! of the pixel's transfer (`relight_shape::shadow`). A side light then darkens the skin the nose
//! or the brow hides from it, and a light from the front brightens the skin a side light's
//! shadow darkened in the photo. Pixels with `O = 0` keep the ratio they have.
//!
//! The shadow is applied as a grey visibility `v = E(p) / E(n)` (the channels summed, clamped to
//! [`LEAST_VISIBLE`, 1]) of each map: `r′ = r · v_new / v_old`, `r` the smooth ratio with its
//! guard and steady colour. A per-channel `E(p)` of an estimated map goes near zero in one
//! channel where the others do not (the fit's colour is least certain in the directions the
//! face barely shows), which painted green and orange fringes at the eyes and the lips; the
//! light a face's own relief hides is, to first order, the same colour as the light it sees.

use rayon::prelude::*;
use relight_sh::{basis, ShRgb, SH_COUNT};

use crate::{RatioError, RatioOptions};

/// The least visibility a pixel's light is taken to keep: deeper shadow than this (the grid's
/// few pixels in a pit) is noise to the ratio, which would divide by it.
pub const LEAST_VISIBLE: f32 = 0.25;

/// The share of a map's irradiance at normal `n` that a pixel whose hidden transfer is `o` still
/// receives: `Σ_ch E_ch(p) / Σ_ch E_ch(n)`, clamped to [[`LEAST_VISIBLE`], 1]; 1 where the map's
/// `E(n)` is not positive (a back the ratio's guard takes care of) or nothing is hidden.
pub fn visibility(sh: &ShRgb, n: [f32; 3], o: &[f32; SH_COUNT]) -> f32 {
    let y = basis(n);
    let (mut full, mut hidden) = (0.0f32, 0.0f32);
    for i in 0..SH_COUNT {
        let c = sh.0[i][0] + sh.0[i][1] + sh.0[i][2];
        full += c * y[i];
        hidden += c * o[i];
    }
    if full.is_nan() || full <= 0.0 || hidden == 0.0 {
        return 1.0;
    }
    ((full - hidden) / full).clamp(LEAST_VISIBLE, 1.0)
}

/// Multiplies the ratio of every pixel of a `w × h` window that `occluded(x, y)` says is partly
/// hidden (any `O_i ≠ 0`) by `v_new / v_old` ([`visibility`] of each map), at most
/// [`RatioOptions::max_ratio`]. Non-finite normals keep their ratio.
///
/// # Errors
/// [`RatioError`] for buffers of the wrong size.
pub fn shadow_ratio(
    ratio: &mut [[f32; 3]],
    normals: &[[f32; 3]],
    (w, h): (usize, usize),
    occluded: impl Fn(usize, usize) -> [f32; SH_COUNT] + Sync,
    (old, new, opts): (&ShRgb, &ShRgb, &RatioOptions),
) -> Result<(), RatioError> {
    for (what, got) in [("ratio", ratio.len()), ("normals", normals.len())] {
        if got != w * h {
            return Err(RatioError::LengthMismatch {
                what,
                got,
                expected: w * h,
            });
        }
    }
    ratio
        .par_chunks_mut(w.max(1))
        .zip(normals.par_chunks(w.max(1)))
        .enumerate()
        .for_each(|(y, (row, nrow))| {
            for (x, (r, &n)) in row.iter_mut().zip(nrow).enumerate() {
                if !(n[0] + n[1] + n[2]).is_finite() {
                    continue;
                }
                let o = occluded(x, y);
                if o.iter().all(|&v| v == 0.0) {
                    continue;
                }
                let k = visibility(new, n, &o) / visibility(old, n, &o);
                for v in r.iter_mut() {
                    *v = (*v * k).min(opts.max_ratio);
                }
            }
        });
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sh(l1x: f32) -> ShRgb {
        let mut s = ShRgb::ZERO;
        s.0[0] = [1.0; 3];
        s.0[2] = [0.5; 3];
        s.0[3] = [l1x; 3];
        s
    }

    #[test]
    fn unoccluded_pixels_keep_the_smooth_ratio() {
        let (old, new, opts) = (sh(0.0), sh(0.6), RatioOptions::default());
        let n = [[0.0, 0.0, 1.0]; 4];
        let r0 = crate::Ratio::new(&old, &new, &opts).unwrap().at(n[0]);
        let mut r = vec![r0; 4];
        shadow_ratio(
            &mut r,
            &n,
            (2, 2),
            |_, _| [0.0; SH_COUNT],
            (&old, &new, &opts),
        )
        .unwrap();
        assert_eq!(r, vec![r0; 4]);
    }

    /// A pixel that has lost the light from its right (x > 0): a new light from the right
    /// brightens it less than the smooth ratio says.
    #[test]
    fn light_from_the_hidden_side_brightens_less() {
        let (old, new, opts) = (sh(0.0), sh(0.6), RatioOptions::default());
        let n = [0.0, 0.0, 1.0];
        let smooth = crate::Ratio::new(&old, &new, &opts).unwrap().at(n);
        let mut o = [0.0; SH_COUNT];
        o[0] = 0.05;
        o[3] = 0.12;
        let mut r = vec![smooth];
        shadow_ratio(&mut r, &[n], (1, 1), |_, _| o, (&old, &new, &opts)).unwrap();
        assert!(
            r[0][0] < smooth[0] - 0.05,
            "{:?} against {:?}",
            r[0],
            smooth
        );
        assert!(r[0][0] > 0.0);
    }
}
