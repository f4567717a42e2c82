//! Constrained texture synthesis for the paper's §5.1: the relit values of the outlier pixels are
//! synthesized from the inlier skin by a patch-based Image Analogy (Hertzmann et al. 2001, the
//! paper's \[11\]) "with the constraint that a candidate patch should match the original patch up
//! to a relighting scale factor".
//!
//! ## How
//! * **Analogy.** A = the photo at inlier skin, A′ = its relit values; B = the photo at the
//!   outliers, B′ = what we want. With the Lambertian model of eq. 10–13, `A = ρ E(n)` and
//!   `A′ = ρ E′(n)`, so the synthesis works on `α = I / E(n)` (the photo with the fitted shading
//!   of eq. 16 divided out) and the result is relit with the target's own `E′ = ratio · E`:
//!   `B′(q) = α̂(q) · E′(q)`. This is the same as taking the source's relit value `A′(p)` and
//!   moving it to the target's lighting, but it lets patches from any part of the face be
//!   compared whatever the light was there.
//! * **Scale constraint.** A target patch `t` matches a source patch `a` up to a per-patch
//!   scale per channel, solved in closed form for every candidate: `s_c = Σ w t a / Σ w a²`,
//!   distance `Σ w (t − s a)²`. A channel that has too little trustworthy data in the target
//!   patch (a crushed blue channel) takes the joint scale of the channels that have it, so the
//!   good channels decide the match and the crushed one inherits the source's colour.
//! * **What the target patch knows.** Trustworthy channels of outlier pixels, and every channel
//!   of the inlier skin in the margin around the region, with weight 1; a channel that was only
//!   too dark keeps the trust `(limit / error)²` of its quantization error; the current estimate
//!   of the untrusted channels enters with [`RepairOptions::estimate_weight`] (the EM scheme of
//!   Wexler et al. 2007). The coarsest level's first estimate is a push-pull fill.
//! * **Search.** PatchMatch (Barnes et al. 2009): random initialisation (coarsest level; finer
//!   levels start from the parent's field only), propagation and random
//!   search, only at the outlier pixels, coarse to fine over a pyramid; candidate centres are the
//!   skin pixels whose whole patch is inlier skin. Rows of targets are cut into fixed bands that
//!   run in parallel, each with its own seeded random stream and, across band edges, the
//!   previous iteration's field, so the result is the same for a given seed on any number of
//!   threads. The coarsest level runs `em_iterations` rounds searching the whole face; finer
//!   levels run one round refining the upsampled field within 2 patch widths; the finest level
//!   (3/4 of the work) one round of ⌈pm_iterations / 2⌉ iterations within one patch width.
//! * **Voting and seams.** Each pixel averages the scaled values that all patches covering it
//!   propose (weighted by `exp(−d / median d)`); where no channel of the photo could be trusted
//!   the matched source's own detail (value minus its 3×3 mean) is added back, since the
//!   average keeps only low frequencies. At the finest level the result is feathered into the
//!   plain ratio-image result over the dilated rim of the region (pixels marked by the
//!   dilation only), so the boundary is seamless. Channels that were not outliers keep their
//!   ratio-image value.

use rayon::prelude::*;

use crate::input::RepairInput;
use crate::outliers::{
    NoiseTable, OutlierMask, CAUSE_DILATED, CAUSE_NON_LAMBERTIAN, CAUSE_SATURATED,
};
use crate::rng::Rng;
use crate::scratch;
use crate::RepairError;

/// How a candidate patch is scaled to the target patch.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ScaleMode {
    /// One scale factor per channel (channels without enough trustworthy data share the joint
    /// scale of the others).
    #[default]
    PerChannel,
    /// One scale factor for all channels (keeps the source's colour exactly).
    Luminance,
}

/// Parameters of the synthesis. `Default` gives the values documented on each field.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RepairOptions {
    /// Seed of the random initialisation and search (default 0x5EED).
    pub seed: u64,
    /// Patch side in pixels, odd, 3..=15 (default 5).
    pub patch_size: usize,
    /// Pyramid levels; 0 = automatic (halve until the window's long side would drop below 64
    /// pixels, at most 5 halvings).
    pub levels: usize,
    /// Search-and-vote rounds at the coarsest level (default 2; finer levels run one).
    pub em_iterations: usize,
    /// PatchMatch iterations per round (default 3).
    pub pm_iterations: usize,
    /// How candidate patches are scaled (default per channel).
    pub scale: ScaleMode,
    /// The range a scale factor is clamped to (default [1/3, 3]).
    pub scale_range: [f32; 2],
    /// Weight of the current estimate of untrusted channels in the patch distance (default 0.5).
    pub estimate_weight: f32,
    /// Width in pixels of the feathered rim where the synthesis is blended into the plain
    /// result (dilated pixels only; default 3).
    pub feather: usize,
    /// Pixels whose face mask is below this are not examples (default 0.5; use the
    /// detection's value).
    pub min_mask: f32,
    /// Pixels whose face mask is at or below this are left alone (default 0; use the
    /// detection's value): the feathered edge between the two is repaired, not copied from.
    pub min_target_mask: f32,
}

impl Default for RepairOptions {
    fn default() -> Self {
        RepairOptions {
            seed: 0x5EED,
            patch_size: 5,
            levels: 0,
            em_iterations: 2,
            pm_iterations: 3,
            scale: ScaleMode::PerChannel,
            scale_range: [1.0 / 3.0, 3.0],
            estimate_weight: 0.5,
            feather: 3,
            min_mask: 0.5,
            min_target_mask: 0.0,
        }
    }
}

impl RepairOptions {
    fn validate(&self) -> Result<(), RepairError> {
        if self.patch_size.is_multiple_of(2) || !(3..=15).contains(&self.patch_size) {
            return Err(RepairError::BadOption("patch_size must be odd, 3 to 15"));
        }
        if self.levels > 8 {
            return Err(RepairError::BadOption("levels is at most 8"));
        }
        if self.em_iterations == 0 || self.em_iterations > 16 {
            return Err(RepairError::BadOption("em_iterations must be 1 to 16"));
        }
        if self.pm_iterations == 0 || self.pm_iterations > 32 {
            return Err(RepairError::BadOption("pm_iterations must be 1 to 32"));
        }
        let [lo, hi] = self.scale_range;
        if !(lo > 0.0 && hi >= lo && hi.is_finite()) {
            return Err(RepairError::BadOption(
                "scale_range must be 0 < low <= high, finite",
            ));
        }
        if !(self.estimate_weight >= 0.0 && self.estimate_weight <= 1.0) {
            return Err(RepairError::BadOption("estimate_weight must be in [0, 1]"));
        }
        if self.feather > 64 {
            return Err(RepairError::BadOption("feather is at most 64 pixels"));
        }
        if !self.min_mask.is_finite() || !self.min_target_mask.is_finite() {
            return Err(RepairError::BadOption(
                "min_mask and min_target_mask must be finite",
            ));
        }
        Ok(())
    }
}

/// One repaired pixel of the window.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RepairedPixel {
    /// Row-major index in the window.
    pub index: usize,
    /// Its new relit value (linear RGB).
    pub value: [f32; 3],
}

/// The result of [`repair`]: the changed pixels only, so a window without outliers costs
/// nothing and the caller's relit buffer need not be copied.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Repaired {
    /// The repaired pixels, in row-major order.
    pub pixels: Vec<RepairedPixel>,
    /// Repaired pixels as a share of the face's skin pixels.
    pub share_repaired: f32,
    /// Why nothing was synthesized although there were outliers (e.g. no inlier skin patch to
    /// learn from); `None` otherwise.
    pub skipped: Option<&'static str>,
}

impl Repaired {
    /// Writes the repaired pixels into `relit` (the window's relit buffer).
    pub fn apply(&self, relit: &mut [[f32; 3]]) {
        for p in &self.pixels {
            relit[p.index] = p.value;
        }
    }

    /// A copy of `relit` with the repaired pixels written in.
    pub fn to_image(&self, relit: &[[f32; 3]]) -> Vec<[f32; 3]> {
        let mut out = relit.to_vec();
        self.apply(&mut out);
        out
    }
}

/// Smallest shading treated as light: below it `I / E` says nothing about the albedo.
const MIN_SHADING: f32 = 1e-4;
/// Albedo-like values are clamped to this (a noisy crushed channel divided by a tiny shading).
const MAX_ALPHA: f32 = 16.0;
/// Targets per band of parallel PatchMatch work (fixed, so results do not depend on threads).
const BAND: usize = 512;
const NONE: u32 = u32::MAX;

/// One pyramid level.
struct Level {
    w: usize,
    h: usize,
    /// `I / E(n)` per channel (0 outside the skin).
    alpha: Vec<[f32; 4]>,
    /// Trust in each channel of `alpha` in [0, 1] (0 outside the skin).
    conf: Vec<[f32; 3]>,
    /// Inlier skin: usable as example.
    src: Vec<bool>,
    /// Outlier skin: to synthesize.
    target: Vec<bool>,
    /// Skin at all (some pixel of the block at level 0 is): everything else is 0 / false.
    skin: Vec<bool>,
}

/// One row of a level's maps, as [`Level::from_rows`] hands them to the code that fills them.
struct LevelRow<'a> {
    alpha: &'a mut [[f32; 4]],
    conf: &'a mut [[f32; 3]],
    src: &'a mut [bool],
    target: &'a mut [bool],
    skin: &'a mut [bool],
}

impl Level {
    /// A `w × h` level whose maps start at 0 / false and whose rows `fill(y, row)` writes,
    /// row-parallel (the buffers come zeroed, so pages no row writes cost nothing).
    fn from_rows(w: usize, h: usize, fill: impl Fn(usize, LevelRow<'_>) + Sync) -> Level {
        let mut alpha = scratch::F4.take(w * h, [0.0; 4]);
        let mut conf = scratch::F3.take(w * h, [0.0; 3]);
        let mut src = scratch::BOOL.take(w * h, false);
        let mut target = scratch::BOOL.take(w * h, false);
        let mut skin = scratch::BOOL.take(w * h, false);
        alpha
            .par_chunks_mut(w)
            .zip(conf.par_chunks_mut(w))
            .zip(src.par_chunks_mut(w).zip(target.par_chunks_mut(w)))
            .zip(skin.par_chunks_mut(w))
            .enumerate()
            .for_each(|(y, (((alpha, conf), (src, target)), skin))| {
                fill(
                    y,
                    LevelRow {
                        alpha,
                        conf,
                        src,
                        target,
                        skin,
                    },
                )
            });
        Level {
            w,
            h,
            alpha,
            conf,
            src,
            target,
            skin,
        }
    }

    /// Level 0 of the pyramid: the photo with the fitted shading of eq. 16 divided out,
    /// `α = I / E(n)`, with the trust in each channel, the inlier skin that teaches (sources)
    /// and the outliers to synthesize (targets). Everything off the skin stays 0.
    fn base(input: &RepairInput<'_>, outliers: &OutlierMask, opts: &RepairOptions) -> Level {
        let w = input.width;
        let noise = NoiseTable::new(input.quantization);
        Level::from_rows(w, input.height, |y, mut row| {
            for x in 0..w {
                let i = y * w + x;
                if input.is_target(i, opts.min_target_mask) {
                    base_pixel(input, outliers, opts, &noise, i, (x, &mut row));
                }
            }
        })
    }

    /// The next coarser pyramid level: each pixel the trust-weighted mean of α over its 2 × 2
    /// block, with the block's mean trust; a source only if the whole block is, a target if any
    /// of it is.
    fn down(&self) -> Level {
        let (w, h) = (self.w.div_ceil(2), self.h.div_ceil(2));
        Level::from_rows(w, h, |y, mut row| {
            for x in 0..w {
                self.down_pixel(x, y, &mut row);
            }
        })
    }

    /// Pixel `(x, y)` of the level [`Level::down`] makes, written into `row`.
    #[inline]
    fn down_pixel(&self, x: usize, y: usize, row: &mut LevelRow<'_>) {
        // Nothing but zeros below: leave the (zeroed) outputs untouched.
        let (fx, fy) = (2 * x, 2 * y);
        let fx1 = (fx + 1).min(self.w - 1);
        let fy1 = (fy + 1).min(self.h - 1);
        let any_skin = self.skin[fy * self.w + fx]
            || self.skin[fy * self.w + fx1]
            || self.skin[fy1 * self.w + fx]
            || self.skin[fy1 * self.w + fx1];
        if !any_skin {
            return;
        }
        row.skin[x] = true;
        let mut acc = [0.0f32; 3];
        let mut wsum = [0.0f32; 3];
        let mut all_src = true;
        let mut any_t = false;
        for (cy, cx) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
            let (fx, fy) = (2 * x + cx, 2 * y + cy);
            if fx >= self.w || fy >= self.h {
                continue;
            }
            let i = fy * self.w + fx;
            all_src &= self.src[i];
            any_t |= self.target[i];
            for c in 0..3 {
                acc[c] += self.conf[i][c] * self.alpha[i][c];
                wsum[c] += self.conf[i][c];
            }
        }
        for c in 0..3 {
            row.alpha[x][c] = if wsum[c] > 0.0 { acc[c] / wsum[c] } else { 0.0 };
            row.conf[x][c] = wsum[c] / 4.0;
        }
        row.alpha[x][3] = 1.0;
        row.src[x] = all_src && !any_t;
        row.target[x] = any_t;
    }
}

/// Level 0 at skin pixel `i` (column `x` of `row`): α per channel, the trust in each channel
/// and whether the pixel is a source or a target.
///
/// A channel that is not an outlier is trusted fully; one that is only too dark still says
/// something: it is trusted by how far its quantization error is over the limit,
/// `(limit / error)²`; clipped and non-Lambertian channels say nothing, nor does a channel
/// whose shading is (almost) dark.
#[inline]
fn base_pixel(
    input: &RepairInput<'_>,
    outliers: &OutlierMask,
    opts: &RepairOptions,
    noise: &NoiseTable,
    i: usize,
    (x, row): (usize, &mut LevelRow<'_>),
) {
    let (limit, floor) = outliers.dark_test;
    row.skin[x] = true;
    // Lane 3 is 1 on the skin (the only pixels a source patch covers): with the guide's lane 3
    // holding `Σ w g²` and weight 0, the distance loop sums the target's own energy for free
    // (see `Search::eval`).
    row.alpha[x][3] = 1.0;
    let bad = outliers.channels[i];
    let cause = outliers.causes[i];
    let soft = cause & (CAUSE_SATURATED | CAUSE_NON_LAMBERTIAN) == 0;
    let rl = input.relit[i];
    let bright = ((rl[0] + rl[1] + rl[2]) / 3.0).max(floor);
    let mut lit = true;
    for c in 0..3 {
        let e = input.shading[i][c];
        let o = input.original[i][c];
        let ok = e.is_finite() && o.is_finite() && e > MIN_SHADING;
        lit &= ok;
        row.alpha[x][c] = if ok {
            (o / e).clamp(0.0, MAX_ALPHA)
        } else {
            0.0
        };
        row.conf[x][c] = if !ok {
            0.0
        } else if bad & (1 << c) == 0 {
            1.0
        } else if soft {
            let err = noise.half_step(o.max(0.0)) * input.ratio[i][c].abs();
            if err > 0.0 {
                ((limit * bright / err).powi(2)).min(1.0)
            } else {
                1.0
            }
        } else {
            0.0
        };
    }
    row.target[x] = bad != 0;
    // Only the face proper teaches: the feathered edge mixes in what is beyond it.
    row.src[x] = bad == 0 && lit && input.mask[i] >= opts.min_mask;
}

/// A nearest-neighbour field entry: source centre, scale per channel, normalized distance.
#[derive(Clone, Copy, Debug)]
struct Match {
    p: u32,
    s: [f32; 3],
    d: f32,
}

const NO_MATCH: Match = Match {
    p: NONE,
    s: [1.0; 3],
    d: f32::INFINITY,
};

/// What a target patch is matched against, per pixel: `[WG]` = weight × value, whose lane 3
/// holds the pixel's `Σ_c w g²` (with `alpha`'s lane 3 = 1 the distance loop accumulates the
/// target's partial energy on the same SIMD registers), and `[W]` = weight (lane 3 is 0).
/// Plain arrays, so a zeroed buffer comes from the allocator's zero pages and the pixels no
/// target patch reads (left at 0) cost no memory.
type Guide = [[f32; 4]; 2];
const WG: usize = 0;
const W: usize = 1;

/// The parts of a target patch's distance that do not depend on the candidate:
/// `Σ w g²`, the trust `Σ c` per channel and the total weight.
#[derive(Clone, Copy, Default)]
struct TargetStats {
    tt: [f32; 3],
    nc: [f32; 3],
    nw: f32,
    /// The target's position in the level.
    x: u32,
    y: u32,
}

/// Four f32 lanes added and multiplied lane by lane, written so that the compiler keeps them
/// in one SIMD register (SSE2, x86-64's base ISA). Every operation rounds on its own (no fused
/// multiply-add), as the plain loop it replaces did: results are bit for bit the same.
#[derive(Clone, Copy)]
#[repr(C, align(16))]
struct Lanes([f32; 4]);

impl Lanes {
    const ZERO: Lanes = Lanes([0.0; 4]);
    #[inline(always)]
    fn load(v: &[f32; 4]) -> Lanes {
        Lanes(*v)
    }
    #[inline(always)]
    fn add(self, o: Lanes) -> Lanes {
        Lanes([0, 1, 2, 3].map(|c| self.0[c] + o.0[c]))
    }
    #[inline(always)]
    fn mul(self, o: Lanes) -> Lanes {
        Lanes([0, 1, 2, 3].map(|c| self.0[c] * o.0[c]))
    }
    #[inline(always)]
    fn get(self) -> [f32; 4] {
        self.0
    }
}

/// The bounding box of a level's targets grown by the patch radius, where the guide lives.
#[derive(Clone, Copy, Debug)]
struct GuideBox {
    x0: usize,
    y0: usize,
    w: usize,
    h: usize,
}

impl GuideBox {
    fn around(targets: &[u32], w: usize, h: usize, r: usize) -> GuideBox {
        let (mut x0, mut y0, mut x1, mut y1) = (w, h, 0, 0);
        for &q in targets {
            let (x, y) = (q as usize % w, q as usize / w);
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
        if x0 > x1 {
            return GuideBox {
                x0: 0,
                y0: 0,
                w: 0,
                h: 0,
            };
        }
        let (x0, y0) = (x0.saturating_sub(r), y0.saturating_sub(r));
        let (x1, y1) = ((x1 + r).min(w - 1), (y1 + r).min(h - 1));
        GuideBox {
            x0,
            y0,
            w: x1 - x0 + 1,
            h: y1 - y0 + 1,
        }
    }

    /// Index in the guide of level pixel (x, y), which must lie in the box.
    #[inline]
    fn index(&self, x: usize, y: usize) -> usize {
        (y - self.y0) * self.w + (x - self.x0)
    }
}

/// Everything the patch distance of one level reads.
struct Search<'a> {
    w: usize,
    h: usize,
    r: usize,
    alpha: &'a [[f32; 4]],
    guide: &'a [Guide],
    gb: GuideBox,
    stats: &'a [TargetStats],
    valid: &'a [bool],
    centres: &'a [u32],
    /// The level's targets in row-major order and the index of each in that list.
    targets: &'a [u32],
    tindex: &'a [u32],
    opts: &'a RepairOptions,
}

impl Search<'_> {
    /// Distance of target `k`'s patch to the source patch centred at `(px, py)`, with the best
    /// scales.
    #[inline]
    fn eval(&self, k: usize, px: usize, py: usize) -> Match {
        self.eval_below(k, px, py, f32::INFINITY)
    }

    /// [`Search::eval`], abandoned (distance ∞) as soon as the distance is sure to be above
    /// `bound`. Early termination without changing any result: over the rows summed so far,
    /// `Σ_c (Σ w t² − (Σ w t a)² / Σ w a²)` is the residual of the best unconstrained scale
    /// on part of the patch, a lower bound of the full patch's residual at any scale; the test
    /// keeps a margin above the rounding of both forms. The source patch lies inside the level
    /// (a valid centre); the target's may be cut by the level's edge.
    #[inline]
    fn eval_below(&self, k: usize, px: usize, py: usize, bound: f32) -> Match {
        let (w, h, r) = (self.w, self.h, self.r);
        let st = &self.stats[k];
        let (qx, qy) = (st.x as usize, st.y as usize);
        let p = py * w + px;
        // Columns and rows of the patch inside the level (offsets from its top-left corner).
        let (cx0, cx1) = (r.saturating_sub(qx), (2 * r).min(r + w - 1 - qx));
        let (ry0, ry1) = (r.saturating_sub(qy), (2 * r).min(r + h - 1 - qy));
        let len = cx1 - cx0 + 1;
        let mut xs = Lanes::ZERO;
        let mut aa = Lanes::ZERO;
        let (tt, nc, nw) = (st.tt, st.nc, st.nw);
        // The bound in units of the unnormalized residual, with the margin.
        let limit = if bound.is_finite() {
            bound * nw.max(1e-6) * (1.0 + 1e-3) + 1e-4 * (tt[0] + tt[1] + tt[2])
        } else {
            f32::INFINITY
        };
        // Level pixel (qx − r + cx0, qy − r + row) and source pixel (px − r + cx0, py − r + row).
        let g0 = self.gb.index(qx + cx0 - r, qy + ry0 - r);
        let a0 = (py + ry0 - r) * w + px + cx0 - r;
        for row in ry0..=ry1 {
            let gi = g0 + (row - ry0) * self.gb.w;
            let ai = a0 + (row - ry0) * w;
            let gs = &self.guide[gi..gi + len];
            let as_ = &self.alpha[ai..ai + len];
            for (g, a) in gs.iter().zip(as_) {
                let a = Lanes::load(a);
                xs = xs.add(Lanes::load(&g[WG]).mul(a));
                aa = aa.add(Lanes::load(&g[W]).mul(a).mul(a));
            }
            // From the second row to the last but one (after the first the bound is rarely
            // reached, after the last the full distance follows anyway), lane 3 of `xs`
            // holds the target's energy over the rows so far.
            if row > 0 && row < 2 * r && limit.is_finite() {
                let (x, a) = (xs.get(), aa.get());
                let mut lb = x[3];
                for c in 0..3 {
                    if a[c] > 0.0 {
                        lb -= x[c] * x[c] / a[c];
                    }
                }
                if lb > limit {
                    return Match {
                        p: p as u32,
                        s: [1.0; 3],
                        d: f32::INFINITY,
                    };
                }
            }
        }
        let (xs, aa) = (xs.get(), aa.get());
        let s = self.scales(&xs, &aa, nc);
        let mut d = 0.0f32;
        for c in 0..3 {
            d += tt[c] - 2.0 * s[c] * xs[c] + s[c] * s[c] * aa[c];
        }
        Match {
            p: p as u32,
            s,
            d: d.max(0.0) / nw.max(1e-6),
        }
    }

    /// The relighting scale per channel that best fits candidate sums `xs = Σ w t a` and
    /// `aa = Σ w a²` (the paper's "match up to a relighting scale factor"): `xs / aa` per channel
    /// clamped to [`RepairOptions::scale_range`]; a channel with too little trustworthy data in
    /// the target patch (`nc`, under 30 % of the patch) takes the joint scale of the channels
    /// that have it. [`ScaleMode::Luminance`]: one joint scale for all channels.
    #[inline(always)]
    fn scales(&self, xs: &[f32; 4], aa: &[f32; 4], nc: [f32; 3]) -> [f32; 3] {
        let r = self.r;
        let [lo, hi] = self.opts.scale_range;
        let area = ((2 * r + 1) * (2 * r + 1)) as f32;
        let enough = 0.3 * area;
        let mut s = [1.0f32; 3];
        match self.opts.scale {
            ScaleMode::Luminance => {
                let (x, a) = (xs[..3].iter().sum::<f32>(), aa[..3].iter().sum::<f32>());
                let k = if a > 1e-12 {
                    (x / a).clamp(lo, hi)
                } else {
                    1.0
                };
                s = [k; 3];
            }
            ScaleMode::PerChannel => {
                // Joint scale of the channels with enough trustworthy data; if none has,
                // of all channels (then the estimate anchors it).
                let (mut jx, mut ja) = (0.0f32, 0.0f32);
                for c in 0..3 {
                    if nc[c] >= enough {
                        jx += xs[c];
                        ja += aa[c];
                    }
                }
                if ja <= 1e-12 {
                    jx = xs[..3].iter().sum();
                    ja = aa[..3].iter().sum();
                }
                let joint = if ja > 1e-12 {
                    (jx / ja).clamp(lo, hi)
                } else {
                    1.0
                };
                for c in 0..3 {
                    s[c] = if nc[c] >= enough && aa[c] > 1e-12 {
                        (xs[c] / aa[c]).clamp(lo, hi)
                    } else {
                        joint
                    };
                }
            }
        }
        s
    }

    #[inline]
    fn try_candidate(&self, k: usize, best: &mut Match, cx: isize, cy: isize) {
        if cx < 0 || cy < 0 || cx >= self.w as isize || cy >= self.h as isize {
            return;
        }
        let (cx, cy) = (cx as usize, cy as usize);
        let p = cy * self.w + cx;
        if best.p == p as u32 || !self.valid[p] {
            return;
        }
        let m = self.eval_below(k, cx, cy, best.d);
        if m.d < best.d {
            *best = m;
        }
    }

    fn random_match(&self, k: usize, rng: &mut Rng) -> Match {
        let p = self.centres[rng.below(self.centres.len())] as usize;
        self.eval(k, p % self.w, p / self.w)
    }

    /// PatchMatch's initial match of target `k`. Coarsest level: a random match. Finer levels:
    /// the parent's match, moved to this level (a random candidate there is never better but
    /// costs a cold, unbounded evaluation: 1/4 of the finest level's time); random only where
    /// the parent has none.
    fn first_match(&self, k: usize, prev: Option<&Carried>, rng: &mut Rng) -> Match {
        let q = self.targets[k] as usize;
        let mut best = NO_MATCH;
        if prev.is_none() {
            best = self.random_match(k, rng);
        }
        if let Some(parent) = prev {
            let pw = parent.w;
            let (x, y) = (q % self.w, q / self.w);
            let pk = parent.tindex[(y / 2) * pw + x / 2];
            if pk != NONE && parent.nnf[pk as usize].p != NONE {
                let pp = parent.nnf[pk as usize].p as usize;
                let (ppx, ppy) = ((pp % pw) as isize, (pp / pw) as isize);
                self.try_candidate(
                    k,
                    &mut best,
                    2 * ppx + (x % 2) as isize,
                    2 * ppy + (y % 2) as isize,
                );
                self.try_candidate(k, &mut best, 2 * ppx, 2 * ppy);
            }
        }
        if best.p == NONE {
            best = self.random_match(k, rng);
        }
        best
    }

    /// PatchMatch's propagation: target `kq` tries the matches of its neighbour to the left
    /// and above (right and below on a backward pass), shifted by one pixel. A neighbour in
    /// this band (`chunk`, from target `start` on) gives its match of this pass, one in another
    /// band its match of the previous pass (`snapshot`), so bands can run in parallel.
    #[inline]
    fn propagate(
        &self,
        kq: usize,
        best: &mut Match,
        band: (&[Match], usize),
        snapshot: &[Match],
        forward: bool,
    ) {
        let (chunk, start) = band;
        let q = self.targets[kq] as usize;
        let (qx, qy) = ((q % self.w) as isize, (q / self.w) as isize);
        let step: isize = if forward { -1 } else { 1 };
        for (nx, ny) in [(qx + step, qy), (qx, qy + step)] {
            if nx < 0 || ny < 0 || nx >= self.w as isize || ny >= self.h as isize {
                continue;
            }
            let k = self.tindex[ny as usize * self.w + nx as usize];
            if k == NONE {
                continue;
            }
            let k = k as usize;
            let nm = if k >= start && k < start + chunk.len() {
                chunk[k - start]
            } else {
                snapshot[k]
            };
            if nm.p == NONE {
                continue;
            }
            let (npx, npy) = (
                (nm.p as usize % self.w) as isize,
                (nm.p as usize / self.w) as isize,
            );
            self.try_candidate(
                kq,
                best,
                npx - step * (nx - qx).signum().abs(),
                npy - step * (ny - qy).signum().abs(),
            );
        }
    }

    /// PatchMatch's random search: candidates at random offsets around the current best,
    /// halving the radius from `radius0` down to 1 (a random match where there is no best).
    #[inline]
    fn random_search(&self, kq: usize, best: &mut Match, radius0: isize, rng: &mut Rng) {
        if best.p == NONE {
            *best = self.random_match(kq, rng);
            return;
        }
        let (bx, by) = (
            (best.p as usize % self.w) as isize,
            (best.p as usize / self.w) as isize,
        );
        let mut rad = radius0;
        while rad >= 1 {
            let cx = bx + rng.offset(rad as i64) as isize;
            let cy = by + rng.offset(rad as i64) as isize;
            self.try_candidate(kq, best, cx, cy);
            rad /= 2;
        }
    }

    /// Initialises (first round) or re-scores (a later round: the guide changed) the field
    /// `nnf`, band by band, each band with its own seeded random stream.
    fn init_field(&self, nnf: &mut [Match], prev: Option<&Carried>, (lvl_idx, em): (usize, usize)) {
        nnf.par_chunks_mut(BAND).enumerate().for_each(|(b, chunk)| {
            let mut rng = Rng::new(self.opts.seed, &[lvl_idx as u64, em as u64, 1000, b as u64]);
            for (j, m) in chunk.iter_mut().enumerate() {
                let k = b * BAND + j;
                if em > 0 && m.p != NONE {
                    *m = self.eval(k, m.p as usize % self.w, m.p as usize / self.w);
                    continue;
                }
                *m = self.first_match(k, prev, &mut rng);
            }
        });
    }

    /// One PatchMatch iteration over the field (Barnes et al. 2009): propagation then random
    /// search at every target, scanning forward on even iterations and backward on odd ones.
    /// Targets are cut into fixed bands that run in parallel, each with its own random stream
    /// keyed by `(level, round, iteration, band)`, so the result does not depend on threads.
    fn patchmatch_pass(
        &self,
        nnf: &mut [Match],
        radius0: isize,
        (lvl_idx, em, it): (usize, usize, usize),
    ) {
        let snapshot = nnf.to_vec();
        let forward = it % 2 == 0;
        nnf.par_chunks_mut(BAND).enumerate().for_each(|(b, chunk)| {
            let start = b * BAND;
            let mut rng = Rng::new(
                self.opts.seed,
                &[lvl_idx as u64, em as u64, it as u64, b as u64],
            );
            let len = chunk.len();
            for jj in 0..len {
                let j = if forward { jj } else { len - 1 - jj };
                let mut best = chunk[j];
                self.propagate(start + j, &mut best, (chunk, start), &snapshot, forward);
                self.random_search(start + j, &mut best, radius0, &mut rng);
                chunk[j] = best;
            }
        });
    }
}

/// What a level hands the next finer one.
struct Carried {
    /// Its target index map (`NONE` off the targets).
    tindex: Vec<u32>,
    /// The estimate of α at its targets.
    est: Vec<[f32; 3]>,
    /// Their matches.
    nnf: Vec<Match>,
    /// Its width.
    w: usize,
}

/// The level's targets in row-major order, and the index of each in that list (`NONE` for
/// other pixels), built row-parallel.
fn index_targets(l: &Level) -> (Vec<u32>, Vec<u32>) {
    let w = l.w;
    let rows: Vec<Vec<u32>> = l
        .target
        .par_chunks(w)
        .enumerate()
        .map(|(y, row)| {
            row.iter()
                .enumerate()
                .filter(|(_, &t)| t)
                .map(|(x, _)| (y * w + x) as u32)
                .collect()
        })
        .collect();
    let mut starts = Vec::with_capacity(rows.len());
    let mut total = 0usize;
    for row in &rows {
        starts.push(total);
        total += row.len();
    }
    let mut tindex = scratch::U32.take(w * l.h, NONE);
    tindex
        .par_chunks_mut(w)
        .zip(&rows)
        .zip(&starts)
        .for_each(|((out, row), &start)| {
            for (j, &q) in row.iter().enumerate() {
                out[q as usize % w] = (start + j) as u32;
            }
        });
    (rows.concat(), tindex)
}

/// Valid source centres: skin inliers whose whole patch is inlier skin. Separable and
/// row-parallel: a pixel's row run (the `2r + 1` pixels around it all inlier skin), then the
/// `2r + 1` runs above and below it.
fn valid_centres(l: &Level, r: usize) -> (Vec<bool>, Vec<u32>) {
    let (w, h) = (l.w, l.h);
    let mut valid = scratch::BOOL.take(w * h, false);
    if w <= 2 * r || h <= 2 * r {
        return (valid, Vec::new());
    }
    let side = 2 * r + 1;
    // runs[i]: the pixels x − r ..= x + r of its row are all sources.
    let mut runs = scratch::BOOL.take(w * h, false);
    runs.par_chunks_mut(w)
        .zip(l.src.par_chunks(w))
        .for_each(|(out, src)| {
            let mut count = 0usize;
            for x in 0..w {
                count = if src[x] { count + 1 } else { 0 };
                if count >= side {
                    out[x - r] = true;
                }
            }
        });
    let rows: Vec<Vec<u32>> = valid
        .par_chunks_mut(w)
        .enumerate()
        .map(|(y, out)| {
            let mut centres = Vec::new();
            if y < r || y + r >= h {
                return centres;
            }
            for x in r..w - r {
                if (y - r..=y + r).all(|yy| runs[yy * w + x]) {
                    out[x] = true;
                    centres.push((y * w + x) as u32);
                }
            }
            centres
        })
        .collect();
    scratch::BOOL.give(runs);
    (valid, rows.concat())
}

/// Over the guide box: whether the pixel's row holds a target within `r` columns (a target
/// patch covering the pixel is centred within `r` rows of it, so the guide needs the pixel
/// only where one of those rows says so).
fn near_targets(l: &Level, gb: GuideBox, r: usize) -> Vec<bool> {
    let mut near = scratch::BOOL.take(gb.w * gb.h, false);
    if gb.w == 0 {
        return near;
    }
    near.par_chunks_mut(gb.w).enumerate().for_each(|(gy, out)| {
        let row = &l.target[(gy + gb.y0) * l.w + gb.x0..][..gb.w];
        // Distance to the last target at or left of x (and then right of x).
        let mut last = usize::MAX;
        for x in 0..gb.w {
            if row[x] {
                last = x;
            }
            out[x] = last != usize::MAX && x - last <= r;
        }
        let mut next = usize::MAX;
        for x in (0..gb.w).rev() {
            if row[x] {
                next = x;
            }
            out[x] |= next != usize::MAX && next - x <= r;
        }
    });
    near
}

/// Push-pull fill of the untrusted channels from the trusted ones around them (the coarsest
/// level's initial estimate).
fn push_pull(l: &Level) -> Vec<[f32; 3]> {
    let alpha3: Vec<[f32; 3]> = l.alpha.iter().map(|a| [a[0], a[1], a[2]]).collect();
    let mut vals = vec![(l.w, l.h, alpha3, l.conf.clone())];
    // The weights are the trust; pixels outside the skin carry none.
    loop {
        let (w, h, v, c) = vals.last().unwrap();
        if *w <= 1 && *h <= 1 {
            break;
        }
        let (nw, nh) = (w.div_ceil(2), h.div_ceil(2));
        let mut nv = vec![[0.0f32; 3]; nw * nh];
        let mut ncf = vec![[0.0f32; 3]; nw * nh];
        for y in 0..nh {
            for x in 0..nw {
                let mut acc = [0.0f32; 3];
                let mut ws = [0.0f32; 3];
                for (dy, dx) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
                    let (fx, fy) = (2 * x + dx, 2 * y + dy);
                    if fx >= *w || fy >= *h {
                        continue;
                    }
                    let i = fy * w + fx;
                    for ch in 0..3 {
                        acc[ch] += c[i][ch] * v[i][ch];
                        ws[ch] += c[i][ch];
                    }
                }
                for ch in 0..3 {
                    nv[y * nw + x][ch] = if ws[ch] > 0.0 { acc[ch] / ws[ch] } else { 0.0 };
                    ncf[y * nw + x][ch] = ws[ch].min(1.0);
                }
            }
        }
        vals.push((nw, nh, nv, ncf));
    }
    // Push: blend each level with its filled parent where it is not fully trusted.
    let mut filled = vals.last().unwrap().2.clone();
    for k in (0..vals.len() - 1).rev() {
        let (w, h, v, c) = &vals[k];
        let (pw, ph) = (vals[k + 1].0, vals[k + 1].1);
        let mut out = vec![[0.0f32; 3]; w * h];
        for y in 0..*h {
            for x in 0..*w {
                let i = y * w + x;
                // Bilinear, so the fill is smooth rather than blocky.
                let fx = ((x as f32 + 0.5) / 2.0 - 0.5).clamp(0.0, (pw - 1) as f32);
                let fy = ((y as f32 + 0.5) / 2.0 - 0.5).clamp(0.0, (ph - 1) as f32);
                let (x0, y0) = (fx as usize, fy as usize);
                let (x1, y1) = ((x0 + 1).min(pw - 1), (y0 + 1).min(ph - 1));
                let (tx, ty) = (fx - x0 as f32, fy - y0 as f32);
                let mut parent = [0.0f32; 3];
                for (ch, pv) in parent.iter_mut().enumerate() {
                    let a = filled[y0 * pw + x0][ch] * (1.0 - tx) + filled[y0 * pw + x1][ch] * tx;
                    let b = filled[y1 * pw + x0][ch] * (1.0 - tx) + filled[y1 * pw + x1][ch] * tx;
                    *pv = a * (1.0 - ty) + b * ty;
                }
                for ch in 0..3 {
                    let t = c[i][ch].min(1.0);
                    out[i][ch] = t * v[i][ch] + (1.0 - t) * parent[ch];
                }
            }
        }
        filled = out;
    }
    filled
}

/// Synthesizes the relit values of the outliers (the paper's §5.1 constrained texture
/// synthesis). Returns the changed pixels only; with no outliers it returns at once.
///
/// The steps: level 0 of the analogy (`Level::base`: α = I / E(n), the trust in each channel,
/// sources and targets), the pyramid (`pyramid`), the coarse-to-fine synthesis
/// (`synthesize_level` at each level: PatchMatch search and voting, in EM rounds), then the
/// feathered blend of the relit synthesis into the ratio-image result (`blend`).
pub fn repair(
    input: &RepairInput<'_>,
    outliers: &OutlierMask,
    opts: &RepairOptions,
) -> Result<Repaired, RepairError> {
    input.validate()?;
    opts.validate()?;
    check_mask(input, outliers)?;
    if outliers.is_empty() {
        return Ok(Repaired::default());
    }
    let pyr = pyramid(Level::base(input, outliers, opts), opts);

    // Coarse to fine, each level starting from what the coarser one carries.
    let mut prev: Option<Carried> = None;
    let mut found_any = false;
    for (lvl_idx, l) in pyr.iter().enumerate().rev() {
        let (carried, searched) = synthesize_level(l, lvl_idx, prev.as_ref(), opts);
        found_any |= searched && lvl_idx == 0;
        if let Some(old) = prev.replace(carried) {
            scratch::U32.give(old.tindex);
        }
    }

    if !found_any {
        recycle(pyr, prev.map(|p| p.tindex));
        return Ok(Repaired {
            pixels: Vec::new(),
            share_repaired: 0.0,
            skipped: Some("no inlier skin patch to learn from"),
        });
    }
    let finest = prev.expect("at least one level");
    let pixels = blend(input, outliers, opts, &pyr[0].target, &finest);
    let skin_pixels = outliers.skin_pixels;
    let share_repaired = if skin_pixels == 0 {
        0.0
    } else {
        pixels.len() as f32 / skin_pixels as f32
    };
    recycle(pyr, Some(finest.tindex));
    Ok(Repaired {
        pixels,
        share_repaired,
        skipped: None,
    })
}

/// The outlier mask must describe the input's window.
fn check_mask(input: &RepairInput<'_>, outliers: &OutlierMask) -> Result<(), RepairError> {
    if outliers.width != input.width || outliers.height != input.height {
        return Err(RepairError::SizeMismatch {
            what: "outlier mask",
            expected: input.len(),
            got: outliers.width * outliers.height,
        });
    }
    if outliers.channels.len() != input.len() || outliers.causes.len() != input.len() {
        return Err(RepairError::SizeMismatch {
            what: "outlier mask",
            expected: input.len(),
            got: outliers.channels.len(),
        });
    }
    Ok(())
}

/// The synthesis pyramid, finest level first: [`RepairOptions::levels`] levels (automatic: halve
/// until the window's long side would drop below 64 pixels, at most 5 halvings), fewer where a
/// level would be no larger than a patch.
fn pyramid(base: Level, opts: &RepairOptions) -> Vec<Level> {
    let r = opts.patch_size / 2;
    let levels = if opts.levels > 0 {
        opts.levels
    } else {
        let mut l = 1;
        while l < 6 && (base.w.max(base.h) >> l) >= 64 {
            l += 1;
        }
        l
    };
    let mut pyr = vec![base];
    while pyr.len() < levels {
        let next = pyr.last().unwrap().down();
        if next.w <= 2 * r + 1 || next.h <= 2 * r + 1 {
            break;
        }
        pyr.push(next);
    }
    pyr
}

/// Synthesizes one pyramid level (`lvl_idx`, 0 the finest): the EM scheme of Wexler et al.
/// 2007 with PatchMatch as the search. Each round builds the guide from the current estimate
/// ([`fill_guide`], [`target_stats`]), initialises or re-scores the field, runs the PatchMatch
/// iterations and votes a new estimate ([`vote`]). The coarsest level runs
/// [`RepairOptions::em_iterations`] rounds, finer ones one (they start from a field already
/// good at half resolution: two rounds there cost 15 % more time for no measurable gain).
///
/// Returns what the next finer level needs, and whether this level could search at all (an
/// example patch fits and there are targets); if not, the initial estimate is carried down.
fn synthesize_level(
    l: &Level,
    lvl_idx: usize,
    prev: Option<&Carried>,
    opts: &RepairOptions,
) -> (Carried, bool) {
    let r = opts.patch_size / 2;
    let (targets, tindex) = index_targets(l);
    let (valid, centres) = valid_centres(l, r);
    let mut est = initial_estimate(l, &targets, prev);
    if centres.is_empty() || targets.is_empty() {
        scratch::BOOL.give(valid);
        let nnf = vec![NO_MATCH; targets.len()];
        return (
            Carried {
                tindex,
                est,
                nnf,
                w: l.w,
            },
            false,
        );
    }
    // The guide is only read inside the targets' patches: keep it to their bounding box.
    let gb = GuideBox::around(&targets, l.w, l.h, r);
    let mut guide: Vec<Guide> = scratch::GUIDE.take(gb.w * gb.h, [[0.0; 4]; 2]);
    let near = near_targets(l, gb, r);
    let mut nnf: Vec<Match> = vec![NO_MATCH; targets.len()];
    let coarsest = prev.is_none();
    let (radius0, iterations) = search_schedule(l, lvl_idx, coarsest, opts);
    let rounds = if coarsest { opts.em_iterations } else { 1 };
    for em in 0..rounds {
        let place = (l, gb, r);
        fill_guide(
            &mut guide,
            place,
            &near,
            (&tindex, &est),
            opts.estimate_weight,
        );
        let stats = target_stats(place, &targets, &guide);
        let search = Search {
            w: l.w,
            h: l.h,
            r,
            alpha: &l.alpha,
            guide: &guide,
            gb,
            stats: &stats,
            valid: &valid,
            centres: &centres,
            targets: &targets,
            tindex: &tindex,
            opts,
        };
        search.init_field(&mut nnf, prev, (lvl_idx, em));
        for it in 0..iterations {
            search.patchmatch_pass(&mut nnf, radius0, (lvl_idx, em, it));
        }
        let detail = lvl_idx == 0 && em + 1 == rounds;
        vote(l, (&targets, &tindex), &nnf, &mut est, (r, detail));
    }
    scratch::GUIDE.give(guide);
    scratch::BOOL.give(near);
    scratch::BOOL.give(valid);
    (
        Carried {
            tindex,
            est,
            nnf,
            w: l.w,
        },
        true,
    )
}

/// The estimate of α at the level's targets before its first round: the push-pull fill at the
/// coarsest level, the parent's estimate at half resolution otherwise (a target whose parent
/// pixel was none starts from its own α).
fn initial_estimate(l: &Level, targets: &[u32], prev: Option<&Carried>) -> Vec<[f32; 3]> {
    match prev {
        None => {
            let f = push_pull(l);
            targets.iter().map(|&q| f[q as usize]).collect()
        }
        Some(parent) => targets
            .iter()
            .map(|&q| {
                let (x, y) = (q as usize % l.w, q as usize / l.w);
                let pk = parent.tindex[(y / 2) * parent.w + x / 2];
                if pk == NONE {
                    let a = l.alpha[q as usize];
                    [a[0], a[1], a[2]]
                } else {
                    parent.est[pk as usize]
                }
            })
            .collect(),
    }
}

/// PatchMatch's schedule at a level, `(first random-search radius, iterations per round)`:
/// the coarsest level searches the whole face, the finer ones refine the upsampled field
/// within 2 patch widths, the finest within one and with ⌈pm_iterations / 2⌉ iterations (it
/// holds 3/4 of the work and its field is already good at half resolution).
fn search_schedule(
    l: &Level,
    lvl_idx: usize,
    coarsest: bool,
    opts: &RepairOptions,
) -> (isize, usize) {
    let finest = lvl_idx == 0 && !coarsest;
    let radius0 = if coarsest {
        l.w.max(l.h) as isize
    } else if finest {
        opts.patch_size as isize
    } else {
        (2 * opts.patch_size) as isize
    };
    let iterations = if finest {
        opts.pm_iterations.div_ceil(2)
    } else {
        opts.pm_iterations
    };
    (radius0, iterations)
}

/// The guide a target patch is matched against, over the guide box: at a target, the trusted
/// data with its trust as weight and the current estimate of the rest with
/// [`RepairOptions::estimate_weight`] (λ); elsewhere α with its trust. Lane 3 of `[WG]` holds the
/// pixel's `Σ_c w g²`. Pixels no target patch reads stay 0.
fn fill_guide(
    guide: &mut [Guide],
    (l, gb, r): (&Level, GuideBox, usize),
    near: &[bool],
    (tindex, est): (&[u32], &[[f32; 3]]),
    lambda: f32,
) {
    guide
        .par_chunks_mut(gb.w)
        .enumerate()
        .for_each(|(gy, row)| {
            let (y0, y1) = (gy.saturating_sub(r), (gy + r).min(gb.h - 1));
            for (gx, g) in row.iter_mut().enumerate() {
                // Read by no target patch: stays 0.
                if !(y0..=y1).any(|yy| near[yy * gb.w + gx]) {
                    continue;
                }
                let i = (gy + gb.y0) * l.w + gx + gb.x0;
                let k = tindex[i];
                let cf = l.conf[i];
                let mut energy = 0.0f32;
                for c in 0..3 {
                    let (val, wt) = if k != NONE {
                        let e = est[k as usize][c];
                        (
                            cf[c] * l.alpha[i][c] + (1.0 - cf[c]) * e,
                            cf[c] + (1.0 - cf[c]) * lambda,
                        )
                    } else {
                        (l.alpha[i][c], cf[c])
                    };
                    g[WG][c] = wt * val;
                    g[W][c] = wt;
                    if g[W][c] > 0.0 {
                        energy += g[WG][c] * g[WG][c] / g[W][c];
                    }
                }
                g[WG][3] = energy;
                g[W][3] = 0.0;
            }
        });
}

/// The candidate-free parts of each target patch's distance ([`TargetStats`]), from the guide.
fn target_stats(
    (l, gb, r): (&Level, GuideBox, usize),
    targets: &[u32],
    guide: &[Guide],
) -> Vec<TargetStats> {
    let ri = r as isize;
    targets
        .par_iter()
        .map(|&q| {
            let q = q as usize;
            let (qx, qy) = ((q % l.w) as isize, (q / l.w) as isize);
            let mut st = TargetStats {
                x: qx as u32,
                y: qy as u32,
                ..Default::default()
            };
            for dy in -ri..=ri {
                for dx in -ri..=ri {
                    let (x, y) = (qx + dx, qy + dy);
                    if x < 0 || y < 0 || x >= l.w as isize || y >= l.h as isize {
                        continue;
                    }
                    let i = y as usize * l.w + x as usize;
                    let [wg, wt] = guide[gb.index(x as usize, y as usize)];
                    for c in 0..3 {
                        if wt[c] > 0.0 {
                            st.tt[c] += wg[c] * wg[c] / wt[c];
                        }
                        st.nc[c] += l.conf[i][c];
                        st.nw += wt[c];
                    }
                }
            }
            st
        })
        .collect()
}

/// Voting: every patch covering a target proposes its scaled source values, weighted by how
/// well it matched (`exp(−d / median d)`), and the target's new estimate is their mean. On the
/// last round of the finest level (`detail`) the matched source's own detail is added back
/// where the photo could be trusted in no channel ([`source_detail`]).
fn vote(
    l: &Level,
    (targets, tindex): (&[u32], &[u32]),
    nnf: &[Match],
    est: &mut [[f32; 3]],
    (r, detail): (usize, bool),
) {
    let sigma = median_distance(nnf);
    // Each match's vote weight, once per match rather than once per pixel it covers.
    let vote_w: Vec<f32> = nnf.par_iter().map(|m| (-m.d / sigma).exp()).collect();
    est.par_iter_mut().enumerate().for_each(|(k, e)| {
        let q = targets[k] as usize;
        if let Some(v) = patch_vote(l, q, (tindex, nnf), &vote_w, r) {
            *e = v;
        }
        // Where the photo said (almost) nothing in any channel, the average of the overlapping
        // patches keeps only the low frequencies: add back the matched source's own detail so
        // the skin keeps its grain.
        let m = nnf[k];
        let trust: f32 = l.conf[q].iter().sum();
        if detail && trust < 0.75 && m.p != NONE {
            let d = source_detail(l, m.p as usize);
            for c in 0..3 {
                e[c] += m.s[c] * d[c];
            }
        }
    });
}

/// The median distance of the field's finite matches (the vote's scale; 1 if none), at least
/// 1e-8.
fn median_distance(nnf: &[Match]) -> f32 {
    let mut ds: Vec<f32> = nnf.iter().map(|m| m.d).filter(|d| d.is_finite()).collect();
    if ds.is_empty() {
        1.0
    } else {
        let mid = ds.len() / 2;
        *ds.select_nth_unstable_by(mid, |a, b| a.total_cmp(b)).1
    }
    .max(1e-8)
}

/// The weighted mean of the values that the matched patches covering pixel `q` propose for it,
/// `None` where no patch with a match covers it.
#[inline]
fn patch_vote(
    l: &Level,
    q: usize,
    (tindex, nnf): (&[u32], &[Match]),
    vote_w: &[f32],
    r: usize,
) -> Option<[f32; 3]> {
    let rr = r as isize;
    let (qx, qy) = ((q % l.w) as isize, (q / l.w) as isize);
    let mut acc = [0.0f32; 3];
    let mut wsum = 0.0f32;
    for dy in -rr..=rr {
        for dx in -rr..=rr {
            let (cx, cy) = (qx - dx, qy - dy);
            if cx < 0 || cy < 0 || cx >= l.w as isize || cy >= l.h as isize {
                continue;
            }
            let kc = tindex[cy as usize * l.w + cx as usize];
            if kc == NONE {
                continue;
            }
            let m = nnf[kc as usize];
            if m.p == NONE {
                continue;
            }
            let (px, py) = ((m.p as usize % l.w) as isize, (m.p as usize / l.w) as isize);
            let a = l.alpha[(py + dy) as usize * l.w + (px + dx) as usize];
            let wt = vote_w[kc as usize];
            for c in 0..3 {
                acc[c] += wt * m.s[c] * a[c];
            }
            wsum += wt;
        }
    }
    (wsum > 0.0).then(|| [0, 1, 2].map(|c| acc[c] / wsum))
}

/// The detail of source pixel `p` (a valid centre): its α minus the mean α of its 3 × 3
/// neighbourhood.
#[inline]
fn source_detail(l: &Level, p: usize) -> [f32; 3] {
    let (px, py) = ((p % l.w) as isize, (p / l.w) as isize);
    let mut mean = [0.0f32; 3];
    for dy in -1..=1isize {
        for dx in -1..=1isize {
            let a = l.alpha[(py + dy) as usize * l.w + (px + dx) as usize];
            for c in 0..3 {
                mean[c] += a[c] / 9.0;
            }
        }
    }
    let a = l.alpha[p];
    [0, 1, 2].map(|c| a[c] - mean[c])
}

/// The feathered blend: the synthesized α at each level-0 target, relit with the target's own
/// `E′ = ratio · E` (or the fitted new map where given), replaces the ratio-image value of the
/// outlier channels; over the dilated rim of the region (pixels marked by the dilation only)
/// it is blended in by [`feather_weight`], so the boundary is seamless. Channels that were not
/// outliers keep their ratio-image value.
fn blend(
    input: &RepairInput<'_>,
    outliers: &OutlierMask,
    opts: &RepairOptions,
    target: &[bool],
    finest: &Carried,
) -> Vec<RepairedPixel> {
    let (w, h) = (input.width, input.height);
    let weight = |i: usize| feather_weight(w, h, target, opts.feather, i);
    let mut pixels = Vec::new();
    for i in 0..w * h {
        let k = finest.tindex[i];
        if k == NONE {
            continue;
        }
        let bad = outliers.channels[i];
        let full = outliers.causes[i] & !CAUSE_DILATED != 0;
        let t = if full { 1.0 } else { weight(i) };
        let mut v = input.relit[i];
        for c in 0..3 {
            if bad & (1 << c) == 0 {
                continue;
            }
            let e2 = match input.new_shading {
                Some(e) => e[i][c],
                None => input.ratio[i][c] * input.shading[i][c],
            };
            let synth = finest.est[k as usize][c].max(0.0) * e2;
            if synth.is_finite() {
                v[c] = (1.0 - t) * v[c] + t * synth;
            }
        }
        pixels.push(RepairedPixel { index: i, value: v });
    }
    pixels
}

/// Hands the pyramid's buffers (and the last target index) back to the scratch pools.
fn recycle(pyr: Vec<Level>, tindex: Option<Vec<u32>>) {
    for l in pyr {
        scratch::F4.give(l.alpha);
        scratch::F3.give(l.conf);
        scratch::BOOL.give(l.src);
        scratch::BOOL.give(l.target);
        scratch::BOOL.give(l.skin);
    }
    if let Some(t) = tindex {
        scratch::U32.give(t);
    }
}

/// Blend weight in [0, 1] of target pixel `i`: its chamfer 3-4 distance to the nearest
/// non-target pixel (in pixels; the window's edge counts as outside: nothing there to blend
/// with) over `feather`. The 3-4 distance between pixels `dx, dy` apart is `3·max + min` of
/// `|dx|, |dy|`, and only distances below `3·feather` matter, so a search of the
/// `(2·feather − 1)²` neighbourhood gives what a full two-pass distance transform would.
fn feather_weight(w: usize, h: usize, target: &[bool], feather: usize, i: usize) -> f32 {
    let f = feather.max(1);
    let (x, y) = ((i % w) as isize, (i / w) as isize);
    let reach = f as isize - 1;
    // Beyond the window's edge: the nearest outside pixel is one step past it.
    let mut d = [x + 1, y + 1, w as isize - x, h as isize - y]
        .into_iter()
        .min()
        .map_or(u32::MAX, |e| 3 * e as u32);
    for dy in -reach..=reach {
        let yy = y + dy;
        if yy < 0 || yy >= h as isize {
            continue;
        }
        for dx in -reach..=reach {
            let xx = x + dx;
            if xx < 0 || xx >= w as isize || target[yy as usize * w + xx as usize] {
                continue;
            }
            let (a, b) = (dx.unsigned_abs() as u32, dy.unsigned_abs() as u32);
            d = d.min(3 * a.max(b) + a.min(b));
        }
    }
    ((d as f32 / 3.0) / f as f32).min(1.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::outliers::CAUSE_DARK;

    fn mask_all(w: usize, h: usize, bits: u8) -> OutlierMask {
        let mut m = OutlierMask::empty(w, h);
        m.channels = vec![bits; w * h];
        m.causes = vec![CAUSE_DARK; w * h];
        m.outliers = w * h;
        m.skin_pixels = w * h;
        m
    }

    /// The two-pass chamfer 3-4 distance transform `feather_weight` replaced (session 1's
    /// `feather_weights`), kept as the reference.
    fn feather_reference(w: usize, h: usize, target: &[bool], feather: usize) -> Vec<f32> {
        let big = u32::MAX / 4;
        let mut d: Vec<u32> = target.iter().map(|&t| if t { big } else { 0 }).collect();
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                if d[i] == 0 {
                    continue;
                }
                let mut v = d[i];
                if x > 0 {
                    v = v.min(d[i - 1] + 3);
                }
                if y > 0 {
                    v = v.min(d[i - w] + 3);
                    if x > 0 {
                        v = v.min(d[i - w - 1] + 4);
                    }
                    if x + 1 < w {
                        v = v.min(d[i - w + 1] + 4);
                    }
                }
                if x == 0 || y == 0 {
                    v = v.min(3);
                }
                d[i] = v;
            }
        }
        for y in (0..h).rev() {
            for x in (0..w).rev() {
                let i = y * w + x;
                if d[i] == 0 {
                    continue;
                }
                let mut v = d[i];
                if x + 1 < w {
                    v = v.min(d[i + 1] + 3);
                }
                if y + 1 < h {
                    v = v.min(d[i + w] + 3);
                    if x + 1 < w {
                        v = v.min(d[i + w + 1] + 4);
                    }
                    if x > 0 {
                        v = v.min(d[i + w - 1] + 4);
                    }
                }
                if x + 1 == w || y + 1 == h {
                    v = v.min(3);
                }
                d[i] = v;
            }
        }
        let f = feather.max(1) as f32;
        d.iter().map(|&v| ((v as f32 / 3.0) / f).min(1.0)).collect()
    }

    #[test]
    fn feather_weight_equals_the_full_distance_transform() {
        let mut rng = Rng::new(11, &[]);
        for (w, h) in [(1, 1), (7, 5), (40, 33)] {
            for density in [2, 8, 32] {
                // Random blobs: a sparse seed field grown by one pixel, so there are solid
                // regions deeper than the feather as well as specks and edges.
                let seed: Vec<bool> = (0..w * h).map(|_| rng.below(64) < density).collect();
                let target: Vec<bool> = (0..w * h)
                    .map(|i| {
                        let (x, y) = ((i % w) as isize, (i / w) as isize);
                        (-1..=1isize).any(|dy| {
                            (-1..=1isize).any(|dx| {
                                let (xx, yy) = (x + dx, y + dy);
                                xx >= 0
                                    && yy >= 0
                                    && xx < w as isize
                                    && yy < h as isize
                                    && seed[yy as usize * w + xx as usize]
                            })
                        })
                    })
                    .collect();
                for feather in [0, 1, 3, 6] {
                    let reference = feather_reference(w, h, &target, feather);
                    for i in (0..w * h).filter(|&i| target[i]) {
                        assert_eq!(
                            feather_weight(w, h, &target, feather, i),
                            reference[i],
                            "{w}x{h}, density {density}, feather {feather}, pixel {i}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn valid_centres_are_the_pixels_whose_whole_patch_is_source() {
        let mut rng = Rng::new(12, &[]);
        for (w, h, r) in [(4, 4, 2), (5, 5, 2), (23, 17, 1), (31, 29, 2), (40, 40, 7)] {
            let src: Vec<bool> = (0..w * h).map(|_| rng.below(32) != 0).collect();
            let l = Level {
                w,
                h,
                alpha: vec![[0.0; 4]; w * h],
                conf: vec![[0.0; 3]; w * h],
                src: src.clone(),
                target: vec![false; w * h],
                skin: src.clone(),
            };
            let (valid, centres) = valid_centres(&l, r);
            let mut expected = Vec::new();
            for y in 0..h {
                for x in 0..w {
                    let inside = x >= r && y >= r && x + r < w && y + r < h;
                    let ok = inside
                        && (y - r..=y + r).all(|yy| (x - r..=x + r).all(|xx| src[yy * w + xx]));
                    assert_eq!(valid[y * w + x], ok, "{w}x{h} r {r} at ({x}, {y})");
                    if ok {
                        expected.push((y * w + x) as u32);
                    }
                }
            }
            assert_eq!(centres, expected);
        }
    }

    #[test]
    fn nothing_to_learn_from_is_skipped_not_an_error() {
        let (w, h) = (20, 20);
        let px = vec![[0.3f32, 0.2, 0.1]; w * h];
        let mask = vec![1.0f32; w * h];
        let region = vec![crate::SKIN; w * h];
        let input = RepairInput::new(w, h, &px, &px, &px, &px, &mask, &region);
        let r = repair(&input, &mask_all(w, h, 0b100), &RepairOptions::default()).unwrap();
        assert!(r.pixels.is_empty());
        assert_eq!(r.skipped, Some("no inlier skin patch to learn from"));
        // Outliers that are not skin for the repair's mask threshold: nothing to do, no panic.
        let half = vec![0.4f32; w * h];
        let input = RepairInput::new(w, h, &px, &px, &px, &px, &half, &region);
        let r = repair(&input, &mask_all(w, h, 0b100), &RepairOptions::default()).unwrap();
        assert!(r.pixels.is_empty());
    }

    #[test]
    fn bad_options_are_errors() {
        let (w, h) = (8, 8);
        let px = vec![[0.3f32; 3]; w * h];
        let mask = vec![1.0f32; w * h];
        let region = vec![crate::SKIN; w * h];
        let input = RepairInput::new(w, h, &px, &px, &px, &px, &mask, &region);
        let m = mask_all(w, h, 1);
        for o in [
            RepairOptions {
                patch_size: 4,
                ..Default::default()
            },
            RepairOptions {
                scale_range: [0.0, 2.0],
                ..Default::default()
            },
            RepairOptions {
                estimate_weight: f32::NAN,
                ..Default::default()
            },
        ] {
            assert!(matches!(
                repair(&input, &m, &o),
                Err(RepairError::BadOption(_))
            ));
        }
    }
}
