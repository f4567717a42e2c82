//! Robust least-squares estimation of the radiance environment map (the paper's eq. 16).
//!
//! `I(p) ≈ Σ_i c_i Y_i(n_p)` per channel over skin pixels, with the average albedo folded into the
//! coefficients (eq. 17–18: an albedo without low-frequency variation only adds orders ≥ 3).
//!
//! How (and why):
//! 1. Pixels are left out when their prior weight is 0, any channel is below
//!    [`EstimateOptions::dark_threshold`] or above [`EstimateOptions::saturation_threshold`] (the
//!    ratio of eq. 8/13 is meaningless there, and clipping bends the fit), or the normal is not a
//!    finite, roughly unit vector.
//! 2. Iteratively reweighted least squares with Tukey's biweight on the per-pixel residual
//!    (RMS over the three channels) and a scale from the median absolute residual, so that
//!    highlights, cast shadows, beard and glasses get weight 0 instead of bending the fit. One weight
//!    per pixel is shared by the channels, so the 9×9 normal matrix is accumulated once for all three.
//! 3. Speed: the robust iterations run on a deterministic subsample (every k-th usable pixel, at most
//!    [`EstimateOptions::subsample`] pixels); one final pass over all usable pixels then reweighs
//!    every pixel with the subsample's fit and scale and solves once more. That final pass is the
//!    only full-size work. Its loops run under `pulp::Arch::dispatch`, compiled for AVX2 + FMA
//!    where the CPU has them (the x86-64 baseline has only SSE2); results then differ from the
//!    baseline build in the last bits (fused multiply-adds round once).
//! 4. The normal equations are solved with a small ridge on the non-constant terms (relative to
//!    their mean diagonal) so that normals which do not span the sphere give a finite, sensible map.
//! 5. The back of the environment (§6) per [`BackMode`], see the `back` module.
//! 6. [`Estimate::light_direction`] comes from a separate clamped-cosine fit (the `clamped`
//!    module), run beside the robust iterations.

use rayon::prelude::*;
use relight_sh::{ShRgb, SH_COUNT};

use crate::back::{constrain_back, light_model, DARK_NEGATIVE_WEIGHT, Z_EVEN};
use crate::clamped::{clamped_direction, gather, ClampedOptions, Gathered};
use crate::direction::{direction_from_l1, dominant_direction};
use crate::error::EstimateError;
use crate::normal_eq::{sh_to_monomials, Block, NormalEq, BLOCK};

/// 9×3 coefficients in f64.
type Coeffs = [[f64; 3]; SH_COUNT];

const ALL: [usize; 9] = [0, 1, 2, 3, 4, 5, 6, 7, 8];
const L1: [usize; 4] = [0, 1, 2, 3];
/// Median of the per-pixel residual (RMS of 3 Gaussian channels of σ) is ≈ 0.888 σ.
const MEDIAN_TO_SIGMA: f32 = 1.0 / 0.888;
/// The robust scale is the median of every this-many-th residual of the subsample.
const MEDIAN_STRIDE: usize = 4;
/// Usable pixels per parallel task of the final pass.
const TASK: usize = 8192;

/// What the map does behind the face, where the photo has no normals (§6).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BackMode {
    /// The paper's rule: light mostly from the front → [`BackMode::Dark`], mostly from the sides →
    /// [`BackMode::Symmetric`]. "Mostly from the front" means the direction of the 4-term fit is
    /// within [`EstimateOptions::auto_front_angle_deg`] of +z.
    Auto,
    /// `E(x, y, −z) = E(x, y, z)`: only the six z-even terms are fitted.
    Symmetric,
    /// No light from behind: the 9-term fit, then constrained to ≈ 0 behind the face and ≥ 0.
    Dark,
    /// The plain 9-term fit; the back is whatever the fit extrapolates.
    None,
    /// The back one distant light with ambient would give: the 9-term fit, then driven behind the
    /// face toward the map of `α + β · max(0, n · d)` fitted to it along the dominant light
    /// direction `d` (see the `back` module), and ≥ 0.
    Light,
}

impl BackMode {
    /// Every assumption, in the order the command line lists them.
    pub const ALL: [BackMode; 5] = [
        BackMode::Auto,
        BackMode::Symmetric,
        BackMode::Dark,
        BackMode::None,
        BackMode::Light,
    ];

    /// One line saying what the assumption is, for a command line's help.
    pub fn describe(self) -> &'static str {
        match self {
            BackMode::Auto => {
                "Symmetric when the light comes mostly from the sides, dark when mostly from the front"
            }
            BackMode::Symmetric => "E(x, y, −z) = E(x, y, z)",
            BackMode::Dark => "No light from behind the face",
            BackMode::None => "The plain 9-term fit; the back is whatever it extrapolates",
            BackMode::Light => {
                "The back one distant light with ambient gives, fitted along the face's light direction"
            }
        }
    }

    /// The lower-case name used on the command line and in JSON ("auto", "symmetric", "dark",
    /// "none", "light").
    pub fn name(self) -> &'static str {
        match self {
            BackMode::Auto => "auto",
            BackMode::Symmetric => "symmetric",
            BackMode::Dark => "dark",
            BackMode::None => "none",
            BackMode::Light => "light",
        }
    }

    /// Parses [`BackMode::name`]; `None` for anything else.
    pub fn from_name(s: &str) -> Option<BackMode> {
        match s {
            "auto" => Some(BackMode::Auto),
            "symmetric" => Some(BackMode::Symmetric),
            "dark" => Some(BackMode::Dark),
            "none" => Some(BackMode::None),
            "light" => Some(BackMode::Light),
            _ => None,
        }
    }
}

/// Options of [`estimate`]. `Default` gives the values documented on each field.
#[derive(Clone, Debug, PartialEq)]
pub struct EstimateOptions {
    /// The back-of-the-environment assumption (default [`BackMode::Auto`]).
    pub back: BackMode,
    /// Iteratively reweighted least squares with Tukey's biweight (default true).
    pub robust: bool,
    /// A pixel with any linear channel below this is left out (default 0.01, about sRGB 25/255).
    pub dark_threshold: f32,
    /// A pixel with any linear channel above this is left out (default 0.98, about sRGB 252/255).
    pub saturation_threshold: f32,
    /// Robust iterations on the subsample before the final full pass (default 6).
    pub max_iterations: usize,
    /// Ridge on the non-constant terms, relative to the mean diagonal of the normal matrix
    /// (default 1e-6).
    pub regularization: f32,
    /// Tukey's constant in units of the robust scale σ (default 4.685, 95% efficiency).
    pub tukey_c: f32,
    /// Most pixels used by the robust iterations and by the light direction's fit (default
    /// 8192); the final pass uses all.
    pub subsample: usize,
    /// Fewer usable pixels than this is an error (default 50).
    pub min_pixels: usize,
    /// [`BackMode::Auto`]: a 4-term light direction within this angle of +z (degrees) counts as
    /// "from the front" (default 45).
    pub auto_front_angle_deg: f32,
    /// [`BackMode::Dark`]: weight μ of the darkness behind the face against the fit (default 1).
    pub dark_strength: f32,
}

impl Default for EstimateOptions {
    fn default() -> Self {
        EstimateOptions {
            back: BackMode::Auto,
            robust: true,
            dark_threshold: 0.01,
            saturation_threshold: 0.98,
            max_iterations: 6,
            regularization: 1e-6,
            tukey_c: 4.685,
            subsample: 8192,
            min_pixels: 50,
            auto_front_angle_deg: 45.0,
            dark_strength: 1.0,
        }
    }
}

/// The result of [`estimate`].
#[derive(Clone, Debug, PartialEq)]
pub struct Estimate {
    /// The radiance environment map, with the back assumption applied.
    pub sh: ShRgb,
    /// Robust RMS residual of the fit (linear units, over pixels and channels, weighted by
    /// [`Estimate::weights`]), before the back assumption changes the unobserved part.
    pub residual: f32,
    /// Pixels with a positive final weight.
    pub pixels: usize,
    /// Final weight of every input pixel: prior × robust weight, 0 for excluded pixels.
    pub weights: Vec<f32>,
    /// The back assumption applied (never [`BackMode::Auto`]).
    pub back: BackMode,
    /// The dominant light direction (unit, camera frame): the direction of the one distant light
    /// whose clamped cosine `max(0, n · b)` best explains the face's luminance (robust
    /// Gauss–Newton on a subsample, dark pixels included). Measured much better on face normals
    /// than the l = 1 band of a linear fit (Yale B: 8.7° vs 18.6° median, see
    /// docs/notes/estimation.md). Falls back to the l = 1 band of a 4-term (l ≤ 1) fit with
    /// the final weights when that fit is undetermined.
    pub light_direction: [f32; 3],
    /// The direction of the l = 1 band of [`Estimate::sh`] ([`dominant_direction`]), for comparison.
    pub map_direction: [f32; 3],
    /// The robust scale σ of the residuals (linear units) used for the final weights.
    pub scale: f32,
}

#[inline]
fn usable(rgb: [f32; 3], n: [f32; 3], w: f32, lo: f32, hi: f32) -> Option<[f32; 3]> {
    if !(w > 0.0 && w.is_finite()) {
        return None;
    }
    for c in rgb {
        if !(c >= lo && c <= hi) {
            return None;
        }
    }
    let l2 = n[0] * n[0] + n[1] * n[1] + n[2] * n[2];
    if !(0.25..=2.25).contains(&l2) {
        return None;
    }
    let inv = 1.0 / l2.sqrt();
    Some([n[0] * inv, n[1] * inv, n[2] * inv])
}

#[inline(always)]
fn tukey(r: f32, cut: f32) -> f32 {
    // Computed unconditionally and selected (no branch), so the caller's loop vectorizes.
    let u = r / cut;
    let t = 1.0 - u * u;
    if u < 1.0 {
        t * t
    } else {
        0.0
    }
}

/// Current model during the robust iterations.
struct Model {
    /// The fit as monomial coefficients (for residuals).
    q: [[f32; 3]; SH_COUNT],
    /// Tukey cut-off, `c · σ`.
    cut: f32,
    sigma: f32,
}

/// The paper's rule (§6): light mostly from the front → dark back, from the sides → symmetric.
fn auto_rule(d: [f32; 3], opts: &EstimateOptions) -> BackMode {
    let cos_lim = opts.auto_front_angle_deg.to_radians().cos();
    if d[2] >= cos_lim {
        BackMode::Dark
    } else {
        BackMode::Symmetric
    }
}

/// Solves for the coefficients under `mode`, returning them, the mode applied and the 4-term fit.
fn solve_mode(
    ne: &NormalEq,
    mode: BackMode,
    opts: &EstimateOptions,
) -> Result<(Coeffs, BackMode, Coeffs), EstimateError> {
    let lam = f64::from(opts.regularization);
    let four = ne.solve(&L1, lam).ok_or(EstimateError::Singular)?;
    let applied = match mode {
        BackMode::Auto => {
            // The 4-term direction, not the clamped-cosine one of `light_direction`: the rule is
            // about the whole environment (two side lights and ambient look "frontal" to a
            // single-light model, but their l = 1 band is small in z once the constant takes
            // the ambient).
            auto_rule(direction_from_l1([four[1], four[2], four[3]]), opts)
        }
        m => m,
    };
    let idx: &[usize] = if applied == BackMode::Symmetric {
        &Z_EVEN
    } else {
        &ALL
    };
    let c = ne.solve(idx, lam).ok_or(EstimateError::Singular)?;
    Ok((c, applied, four))
}

fn to_f32(c: &[[f64; 3]; SH_COUNT]) -> [[f32; 3]; SH_COUNT] {
    c.map(|v| v.map(|x| x as f32))
}

/// Median of `v` (reordered in place).
fn median(v: &mut [f32]) -> f32 {
    if v.is_empty() {
        return 0.0;
    }
    let mid = v.len() / 2;
    let (_, m, _) = v.select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
    *m
}

/// Residuals of the subsample's blocks under monomial coefficients `q`, as a
/// [`pulp::WithSimd`] operation so that the loops are compiled for the instruction set found at
/// run time (AVX2 on most x86-64 machines) instead of the SSE2 baseline.
struct SubResiduals<'a> {
    blocks: &'a [(Block, [f32; BLOCK])],
    q: &'a [[f32; 3]; SH_COUNT],
    res: &'a mut [f32],
}

relight_sh::fma_kernel!(SubResiduals<'_> => ());

impl SubResiduals<'_> {
    #[inline(always)]
    fn run<const FMA: bool>(self) {
        for (out, (b, _)) in self.res.chunks_mut(BLOCK).zip(self.blocks.iter()) {
            let mut r = [0.0f32; BLOCK];
            b.residuals::<FMA>(self.q, &mut r);
            out.copy_from_slice(&r[..b.len]);
        }
    }
}

/// Sets the subsample's weights to prior × Tukey(residual) (prior alone when `res` is empty) and
/// accumulates the normal equations (runtime-dispatched like [`SubResiduals`]).
struct SubReweigh<'a> {
    blocks: &'a mut [(Block, [f32; BLOCK])],
    res: &'a [f32],
    cut: f32,
}

relight_sh::fma_kernel!(SubReweigh<'_> => NormalEq);

impl SubReweigh<'_> {
    #[inline(always)]
    fn run<const FMA: bool>(self) -> NormalEq {
        let mut ne = NormalEq::zero();
        if self.res.is_empty() {
            for (b, p) in self.blocks.iter_mut() {
                b.w = *p;
                ne.accumulate::<FMA>(b);
            }
        } else {
            for ((b, p), r) in self.blocks.iter_mut().zip(self.res.chunks(BLOCK)) {
                for l in 0..b.len {
                    b.w[l] = p[l] * tukey(r[l], self.cut);
                }
                ne.accumulate::<FMA>(b);
            }
        }
        ne
    }
}

/// One parallel task of the final pass over every input pixel (runtime-dispatched like
/// [`SubResiduals`]): loads blocks of consecutive pixels, weighs them with the robust model and
/// accumulates the normal equations; writes the final weights to `wout`.
struct FinalChunk<'a> {
    wout: &'a mut [f32],
    rgb: &'a [[f32; 3]],
    nrm: &'a [[f32; 3]],
    pw: &'a [f32],
    model: Option<&'a Model>,
    lo: f32,
    hi: f32,
}

/// One block of [`FinalChunk`]; returns the usable pixels.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn final_block<const FMA: bool>(
    ne: &mut NormalEq,
    blk: &mut Block,
    model: Option<&Model>,
    c: &[f32; 3 * BLOCK],
    nn: &[f32; 3 * BLOCK],
    p: &[f32; BLOCK],
    wout: &mut [f32],
    (lo, hi): (f32, f32),
) -> usize {
    let count = blk.load(c, nn, p, lo, hi);
    if let Some(m) = model {
        let mut r = [0.0f32; BLOCK];
        blk.residuals::<FMA>(&m.q, &mut r);
        for l in 0..BLOCK {
            blk.w[l] *= tukey(r[l], m.cut);
        }
    }
    wout.copy_from_slice(&blk.w[..wout.len()]);
    ne.accumulate::<FMA>(blk);
    count
}

relight_sh::fma_kernel!(FinalChunk<'_> => (NormalEq, usize));

impl FinalChunk<'_> {
    #[inline(always)]
    fn run<const FMA: bool>(self) -> (NormalEq, usize) {
        let FinalChunk {
            wout,
            rgb,
            nrm,
            pw,
            model,
            lo,
            hi,
        } = self;
        let mut ne = NormalEq::zero();
        let mut blk = Block::new();
        let mut usable_count = 0usize;
        let mut wc = wout.chunks_exact_mut(BLOCK);
        let mut cc = rgb.as_flattened().chunks_exact(3 * BLOCK);
        let mut nc = nrm.as_flattened().chunks_exact(3 * BLOCK);
        let mut pc = pw.chunks_exact(BLOCK);
        for (((wo, c), nn), p) in (&mut wc).zip(&mut cc).zip(&mut nc).zip(&mut pc) {
            let c = c.try_into().expect("full block");
            let nn = nn.try_into().expect("full block");
            let p = p.try_into().expect("full block");
            usable_count += final_block::<FMA>(&mut ne, &mut blk, model, c, nn, p, wo, (lo, hi));
        }
        // The partial last block, padded with pixels of prior weight 0.
        let (wo, c, nn, p) = (
            wc.into_remainder(),
            cc.remainder(),
            nc.remainder(),
            pc.remainder(),
        );
        if !p.is_empty() {
            let mut cb = [0.0f32; 3 * BLOCK];
            let mut nb = [0.0f32; 3 * BLOCK];
            let mut pb = [0.0f32; BLOCK];
            cb[..c.len()].copy_from_slice(c);
            nb[..nn.len()].copy_from_slice(nn);
            pb[..p.len()].copy_from_slice(p);
            usable_count +=
                final_block::<FMA>(&mut ne, &mut blk, model, &cb, &nb, &pb, wo, (lo, hi));
        }
        (ne, usable_count)
    }
}

/// IRLS on the subsample `sub` (indices of usable pixels): returns the fit and robust scale.
fn robust_iterations(
    g: &Gathered,
    opts: &EstimateOptions,
    required: usize,
) -> Result<Model, EstimateError> {
    let idx: Vec<usize> = (0..g.usable.len()).filter(|&i| g.usable[i]).collect();
    let mut blocks: Vec<(Block, [f32; BLOCK])> = idx
        .chunks(BLOCK)
        .map(|idx| {
            let mut b = Block::new();
            let mut p = [0.0; BLOCK];
            for &i in idx {
                p[b.len] = g.w[i];
                b.push(g.n[i], g.rgb[i]);
            }
            (b, p)
        })
        .collect();
    let count = idx.len();
    let mut mean = 0.0f64;
    for (b, _) in &blocks {
        for l in 0..b.len {
            mean += f64::from(b.rgb[0][l] + b.rgb[1][l] + b.rgb[2][l]);
        }
    }
    let mean = (mean / (3.0 * count.max(1) as f64)) as f32;
    // Start from the prior weights alone.
    let mut ne = pulp::Arch::new().dispatch(SubReweigh {
        blocks: &mut blocks,
        res: &[],
        cut: f32::INFINITY,
    });
    ne.finish();
    let (mut c, _, _) = solve_mode(&ne, opts.back, opts)?;
    let mut res = vec![0.0f32; count];
    let mut tmp = Vec::with_capacity(res.len());
    let mut sigma = 0.0f32;
    for _ in 0..opts.max_iterations.max(1) {
        let cf = sh_to_monomials(&to_f32(&c));
        // Serial on purpose: a subsample pass is ~0.2 ms of work, less than what waking a second
        // thread costs on a busy machine (measured: the parallel version was slower here).
        pulp::Arch::new().dispatch(SubResiduals {
            blocks: &blocks,
            q: &cf,
            res: &mut res,
        });
        // The scale from every MEDIAN_STRIDE-th residual: enough for a median, and the
        // selection was the costliest part of an iteration.
        tmp.clear();
        tmp.extend(res.iter().step_by(MEDIAN_STRIDE));
        // A floor on σ keeps noise-free data (residuals at rounding level) from being cut.
        sigma = (median(&mut tmp) * MEDIAN_TO_SIGMA)
            .max(1e-4 * mean)
            .max(1e-7);
        let cut = opts.tukey_c * sigma;
        let mut ne = pulp::Arch::new().dispatch(SubReweigh {
            blocks: &mut blocks,
            res: &res,
            cut,
        });
        ne.finish();
        if ne.count < required {
            break;
        }
        let (nc, _, _) = solve_mode(&ne, opts.back, opts)?;
        let change = nc
            .iter()
            .zip(c.iter())
            .flat_map(|(a, b)| (0..3).map(move |ch| (a[ch] - b[ch]).abs()))
            .fold(0.0f64, f64::max);
        c = nc;
        if change < 1e-5 * f64::from(mean.max(1e-6)) {
            break;
        }
    }
    Ok(Model {
        q: sh_to_monomials(&to_f32(&c)),
        cut: opts.tukey_c * sigma,
        sigma,
    })
}

/// Estimates the radiance environment map of a face (eq. 16) from its pixels.
///
/// * `rgb`: linear RGB of each face pixel (1.0 = the photo's white);
/// * `normals`: the camera-frame unit normal under each pixel (x right, y up, z toward the viewer);
/// * `weights`: a prior weight per pixel in [0, 1] (a skin mask, a soft face mask); 0 leaves it out.
///
/// All three slices have one entry per pixel, in any order (typically a window of the photo).
///
/// # Errors
/// [`EstimateError::LengthMismatch`] for slices of different lengths,
/// [`EstimateError::InvalidOption`] for out-of-range options, [`EstimateError::TooFewPixels`] when
/// fewer than [`EstimateOptions::min_pixels`] pixels are usable, [`EstimateError::Singular`] when
/// the system cannot be solved even with regularization. Never returns non-finite coefficients.
pub fn estimate(
    rgb: &[[f32; 3]],
    normals: &[[f32; 3]],
    weights: &[f32],
    opts: &EstimateOptions,
) -> Result<Estimate, EstimateError> {
    if rgb.len() != normals.len() || rgb.len() != weights.len() {
        return Err(EstimateError::LengthMismatch {
            rgb: rgb.len(),
            normals: normals.len(),
            weights: weights.len(),
        });
    }
    if !(opts.dark_threshold.is_finite()
        && opts.saturation_threshold.is_finite()
        && opts.dark_threshold < opts.saturation_threshold)
    {
        return Err(EstimateError::InvalidOption(
            "dark_threshold must be finite and below saturation_threshold",
        ));
    }
    if !(opts.regularization >= 0.0 && opts.regularization.is_finite()) {
        return Err(EstimateError::InvalidOption(
            "regularization must be finite and >= 0",
        ));
    }
    if !(opts.tukey_c > 0.0 && opts.tukey_c.is_finite()) {
        return Err(EstimateError::InvalidOption(
            "tukey_c must be finite and > 0",
        ));
    }
    if !(opts.dark_strength >= 0.0 && opts.dark_strength.is_finite()) {
        return Err(EstimateError::InvalidOption(
            "dark_strength must be finite and >= 0",
        ));
    }
    let (lo, hi) = (opts.dark_threshold, opts.saturation_threshold);
    let required = opts.min_pixels.max(SH_COUNT + 1);
    let n = rgb.len();
    if n > u32::MAX as usize {
        return Err(EstimateError::InvalidOption("more than 2^32 pixels"));
    }

    let is_usable = |i: usize| usable(rgb[i], normals[i], weights[i], lo, hi).is_some();
    let count_all = || {
        (0..n)
            .into_par_iter()
            .with_min_len(16384)
            .filter(|&i| is_usable(i))
            .count()
    };

    // 1. A deterministic subsample, every k-th pixel, gathered once for the robust iterations
    //    (its usable pixels) and the light direction's fit.
    let target = opts.subsample.max(required);
    let mut k = (n / target).max(1);
    let mut sub = gather(rgb, normals, weights, k, (lo, hi));
    let mut sub_usable = sub.usable_count();
    if sub_usable < target / 2 && k > 1 {
        // Few usable pixels in the input (a small mask): sample more densely.
        k = (k * sub_usable / target).max(1);
        sub = gather(rgb, normals, weights, k, (lo, hi));
        sub_usable = sub.usable_count();
    }
    if opts.robust && sub_usable < required {
        let usable = if k == 1 { sub_usable } else { count_all() };
        if usable < required {
            return Err(EstimateError::TooFewPixels { usable, required });
        }
        sub = gather(rgb, normals, weights, 1, (lo, hi));
    }
    let robust = || -> Result<Option<Model>, EstimateError> {
        if !opts.robust {
            return Ok(None);
        }
        robust_iterations(&sub, opts, required).map(Some)
    };
    // The light direction is its own fit (see `clamped`): both serial stages run side by side.
    let direction = || {
        clamped_direction(
            &sub,
            &ClampedOptions {
                robust: opts.robust,
                tukey_c: opts.tukey_c,
            },
        )
    };
    let (model, clamped) = rayon::join(robust, direction);
    let model = model?;

    // 2. The final pass over every input pixel, in parallel over contiguous ranges of the input,
    //    in blocks of consecutive pixels (unusable ones get weight 0 inside the block instead of
    //    being compacted away: that keeps the whole pass free of per-pixel branches).
    let mut out_w = vec![0.0f32; n];
    let (mut ne, usable_count) = out_w
        .par_chunks_mut(TASK)
        .zip(rgb.par_chunks(TASK))
        .zip(normals.par_chunks(TASK).zip(weights.par_chunks(TASK)))
        .map(|((wout, rgb), (nrm, pw))| {
            pulp::Arch::new().dispatch(FinalChunk {
                wout,
                rgb,
                nrm,
                pw,
                model: model.as_ref(),
                lo,
                hi,
            })
        })
        // Summed in the input's order, not rayon's: a reduction follows the work's split,
        // which follows the threads' timing, and float sums in another order differ in their
        // last bits — enough for a photo's relight to change from run to run.
        .collect::<Vec<_>>()
        .into_iter()
        .fold((NormalEq::zero(), 0), |(a, ca), (b, cb)| {
            (a.add(&b), ca + cb)
        });
    if usable_count < required {
        return Err(EstimateError::TooFewPixels {
            usable: usable_count,
            required,
        });
    }
    ne.finish();
    if ne.count < required {
        return Err(EstimateError::TooFewPixels {
            usable: ne.count,
            required,
        });
    }
    let (c, applied, four) = solve_mode(&ne, opts.back, opts)?;
    let residual = ne.mean_sq_residual(&c).sqrt() as f32;
    let light_direction = clamped
        .map(|f| f.direction)
        .unwrap_or_else(|| direction_from_l1([four[1], four[2], four[3]]));
    let c = if matches!(applied, BackMode::Dark | BackMode::Light) {
        let mut gram = ne.ata;
        for row in gram.iter_mut() {
            for v in row.iter_mut() {
                *v /= ne.wsum;
            }
        }
        // No clamped fit (too few or all-dark pixels): the light model has nothing to go on and
        // the back is made dark.
        let target = clamped
            .filter(|_| applied == BackMode::Light)
            .map(|f| light_model(f.direction, f.ambient, f.strength));
        constrain_back(
            &c,
            &gram,
            target.as_ref(),
            f64::from(opts.dark_strength),
            DARK_NEGATIVE_WEIGHT,
            f64::from(opts.regularization),
        )
    } else {
        c
    };
    let sh = ShRgb(to_f32(&c));
    if !sh.is_finite() {
        return Err(EstimateError::Singular);
    }
    Ok(Estimate {
        sh,
        residual,
        pixels: ne.count,
        weights: out_w,
        back: applied,
        light_direction,
        map_direction: dominant_direction(&sh),
        scale: model.map(|m| m.sigma).unwrap_or(0.0),
    })
}
