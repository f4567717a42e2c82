//! The ratio image with the face's own shadows (eq. 8 and 13 with order-2 transfer vectors,
//! Sloan, Kautz & Snyder 2002): where the head's depth hides part of a pixel's sky, both maps'
//! irradiances are `E(p) = Σ_i c_i (Y_i(n_p) − O_i(p))` instead of `E(n_p)`, `O` the hidden part
//! of the pixel's transfer (`relight_shape::shadow`). A side light then darkens the skin the nose
//! or the brow hides from it, and a light from the front brightens the skin a side light's
//! shadow darkened in the photo. Pixels with `O = 0` keep the ratio they have.

use rayon::prelude::*;
use relight_sh::{basis, ShRgb, SH_COUNT};

use crate::{Ratio, RatioError, RatioOptions};

/// `Σ_i c_i (Y_i(n) − O_i)` per channel.
fn shadowed(sh: &ShRgb, n: [f32; 3], o: &[f32; SH_COUNT]) -> [f32; 3] {
    let y = basis(n);
    let mut e = [0.0f32; 3];
    for i in 0..SH_COUNT {
        let t = y[i] - o[i];
        for (ch, v) in e.iter_mut().enumerate() {
            *v += sh.0[i][ch] * t;
        }
    }
    e
}

/// Replaces the ratio of every pixel of a `w × h` window that `occluded(x, y)` says is partly
/// hidden (any `O_i ≠ 0`) by the shadowed ratio `max(E′(p), f′) / max(E(p), f)`, with the
/// guard floors of [`RatioOptions::guard`] (the old map's, for both, as [`crate::Ratio`]) and
/// its [`RatioOptions::max_ratio`]. Non-finite normals keep their ratio.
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
    // The kernel's guard and steady colour, on the shadowed irradiances.
    let guarded = Ratio::new(old, new, opts)?;
    let floor = guarded.floor();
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
                let (e, e2) = (shadowed(old, n, &o), shadowed(new, n, &o));
                let (e, e2) = guarded.steadied(
                    std::array::from_fn(|ch| e[ch].max(floor[ch])),
                    std::array::from_fn(|ch| e2[ch].max(floor[ch])),
                );
                for ch in 0..3 {
                    r[ch] = (e2[ch] / e[ch]).min(opts.max_ratio);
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
        let r0 = Ratio::new(&old, &new, &opts).unwrap().at(n[0]);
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
        let smooth = Ratio::new(&old, &new, &opts).unwrap().at(n);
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
