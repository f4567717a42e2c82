//! Outlier detection for the paper's §5.1: the skin pixels that the ratio image of eq. 13 cannot
//! relight, found with robust statistics. Three causes, each marking the channels it affects:
//!
//! * **not Lambertian** — the estimation gave the pixel a robust weight of (almost) 0 although
//!   it could use it (all channels inside [`OutlierOptions::weight_range`]): all channels; or
//!   a channel's relative residual against the fitted radiance map of eq. 16, `I / E(n) − 1`,
//!   is beyond `k` robust standard deviations (1.4826 · MAD over the skin): the channels that
//!   are out (a shadow or a highlight puts all of them out; a light that crushes one channel,
//!   the paper's Fig. 2, only that one, so the others still guide the synthesis). The residual is
//!   relative because skin texture is multiplicative (eq. 17–18: `ρ(n) E(n)`), so an absolute
//!   residual would call every dark freckle on a bright cheek an outlier and none in the shade.
//!   A channel the model leaves unlit (`E(n) ≈ 0`) that the photo shows lit counts here too
//!   (that channel only);
//! * **too dark for its ratio** — a channel whose 8-bit quantization error, multiplied by the
//!   ratio `E′/E` it will be relit with, is a large part of the relit pixel's brightness: that
//!   channel (this is the paper's Fig. 2, a blue channel almost empty on one side);
//! * **saturated** — a clipped channel: that channel.
//!
//! Isolated specks are dropped (a single clipped glint is not worth a synthesis) and the rest is
//! dilated a little, channel by channel, so the borderline pixels around a region go with it.

use rayon::prelude::*;

use crate::input::{Quantization, RepairInput};
use crate::RepairError;

/// Cause bit: the pixel does not fit the Lambertian model (robust weight ≈ 0 or residual > k·σ).
pub const CAUSE_NON_LAMBERTIAN: u8 = 1;
/// Cause bit: a channel too dark for the ratio it is multiplied by.
pub const CAUSE_DARK: u8 = 2;
/// Cause bit: a saturated channel.
pub const CAUSE_SATURATED: u8 = 4;
/// Cause bit: marked only because it is next to an outlier (dilation).
pub const CAUSE_DILATED: u8 = 8;

/// Thresholds of the outlier detection. `Default` gives the values documented on each field.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OutlierOptions {
    /// Residuals beyond `k_mad` robust standard deviations are not Lambertian (default 4;
    /// `f32::INFINITY` turns the residual test off).
    pub k_mad: f32,
    /// Robust weights below this are outliers (default 0.05) — where the estimation could
    /// judge the pixel, see [`OutlierOptions::weight_range`].
    pub min_weight: f32,
    /// The linear range every channel of a pixel must lie in for the estimation to have used
    /// it (default `[0.01, 0.98]`, `relight_envmap::EstimateOptions`' `dark_threshold` and
    /// `saturation_threshold`). Outside it the estimation leaves the pixel out with weight 0,
    /// which says nothing about whether it is Lambertian: such a pixel is judged by the other
    /// tests (its crushed or clipped channels by the dark and saturation tests, the rest by the
    /// residual), not marked non-Lambertian in all channels by its weight.
    pub weight_range: [f32; 2],
    /// A channel is too dark when `half_step(v) · ratio / brightness(relit) >` this (default
    /// 0.03, i.e. the relit pixel could be off by 3 % of its brightness from quantization alone).
    pub max_relative_error: f32,
    /// Brightness below which the relative error is measured against this floor instead
    /// (linear, default 0.002 ≈ sRGB code 8): keeps black relit pixels from dividing by zero.
    pub brightness_floor: f32,
    /// Linear level at and above which a channel is saturated; `None` = the top code value of
    /// the input's [`Quantization`].
    pub saturation_level: Option<f32>,
    /// Components of raw outliers smaller than this many pixels are dropped (default 4).
    pub min_speck: usize,
    /// Dilation radius in pixels (square neighbourhood, default 2).
    pub dilate: usize,
    /// Pixels whose face mask is below this are not part of the face's skin (default 0.5):
    /// they count neither in the skin statistics nor as examples.
    pub min_mask: f32,
    /// Pixels whose face mask is above this can be outliers (default 0: every pixel the
    /// relighting blends in, `I + m (I′ − I)` with m > 0). The feathered edge of the mask is
    /// relit too, so a crushed channel there shows the same false colour (a lavender rim along
    /// the face outline on the blue-cast sheet) and is repaired like the rest — from examples
    /// inside `min_mask`.
    pub min_target_mask: f32,
}

impl Default for OutlierOptions {
    fn default() -> Self {
        OutlierOptions {
            k_mad: 4.0,
            min_weight: 0.05,
            weight_range: [0.01, 0.98],
            max_relative_error: 0.03,
            brightness_floor: 0.002,
            saturation_level: None,
            min_speck: 4,
            dilate: 2,
            min_mask: 0.5,
            min_target_mask: 0.0,
        }
    }
}

impl OutlierOptions {
    fn validate(&self) -> Result<(), RepairError> {
        if self.k_mad.is_nan() || self.k_mad <= 0.0 {
            return Err(RepairError::BadOption("k_mad must be positive"));
        }
        if self.max_relative_error.is_nan() || self.max_relative_error <= 0.0 {
            return Err(RepairError::BadOption(
                "max_relative_error must be positive",
            ));
        }
        if !(self.brightness_floor > 0.0 && self.brightness_floor.is_finite()) {
            return Err(RepairError::BadOption(
                "brightness_floor must be positive and finite",
            ));
        }
        if !self.min_weight.is_finite()
            || !self.min_mask.is_finite()
            || !self.min_target_mask.is_finite()
        {
            return Err(RepairError::BadOption(
                "min_weight, min_mask and min_target_mask must be finite",
            ));
        }
        if self.weight_range.iter().any(|v| v.is_nan()) {
            return Err(RepairError::BadOption("weight_range is NaN"));
        }
        if self.dilate > 64 {
            return Err(RepairError::BadOption("dilate is at most 64 pixels"));
        }
        if let Some(s) = self.saturation_level {
            if s.is_nan() {
                return Err(RepairError::BadOption("saturation_level is NaN"));
            }
        }
        Ok(())
    }
}

/// How many pixels each cause marked (before dilation; a pixel may count under several causes).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CauseCounts {
    /// Not Lambertian: robust weight ≈ 0 or residual beyond k·σ.
    pub non_lambertian: usize,
    /// A channel too dark for its ratio.
    pub dark: usize,
    /// A saturated channel.
    pub saturated: usize,
    /// Raw outlier pixels dropped as specks.
    pub specks_dropped: usize,
    /// Pixels added by the dilation.
    pub dilated: usize,
}

/// The outliers of one window.
#[derive(Clone, Debug, PartialEq)]
pub struct OutlierMask {
    /// Window width.
    pub width: usize,
    /// Window height.
    pub height: usize,
    /// Per pixel, the channels that cannot be trusted: bit 0 red, bit 1 green, bit 2 blue
    /// (0 = an inlier).
    pub channels: Vec<u8>,
    /// Per pixel, the `CAUSE_*` bits that marked it (0 = an inlier).
    pub causes: Vec<u8>,
    /// Counts by cause.
    pub counts: CauseCounts,
    /// Number of outlier pixels (after specks and dilation).
    pub outliers: usize,
    /// Number of skin pixels in the face, its feathered edge included (mask above
    /// [`OutlierOptions::min_target_mask`]: every pixel that can be an outlier), the
    /// denominator of [`OutlierMask::share`], so the share is at most 1.
    pub skin_pixels: usize,
    /// The "too dark" test the mask was made with: `(max_relative_error, brightness_floor)`.
    /// The synthesis uses it to keep some trust in channels that were only a little too dark.
    pub dark_test: (f32, f32),
    /// Per pixel, before the dilation, the channels of an outlier [`OutlierMask::ldr_only`]
    /// keeps (by its own causes and channels), 0 elsewhere: what it dilates.
    pub ldr_raw: Vec<u8>,
}

impl OutlierMask {
    /// A mask with no outliers.
    pub fn empty(width: usize, height: usize) -> Self {
        OutlierMask {
            width,
            height,
            channels: vec![0; width * height],
            causes: vec![0; width * height],
            counts: CauseCounts::default(),
            outliers: 0,
            skin_pixels: 0,
            dark_test: (
                OutlierOptions::default().max_relative_error,
                OutlierOptions::default().brightness_floor,
            ),
            ldr_raw: vec![0; width * height],
        }
    }

    /// Outlier pixels as a share of the face's skin pixels (0 when there is no skin).
    pub fn share(&self) -> f32 {
        if self.skin_pixels == 0 {
            0.0
        } else {
            self.outliers as f32 / self.skin_pixels as f32
        }
    }

    /// Pixels whose colour the ratio cannot carry (§5.1): a channel too dark for its ratio or
    /// saturated, or some but not all channels off the Lambertian model (one channel out of
    /// line with the others, like the nearly empty blue of the paper's Fig. 2). A pixel that is
    /// off the model in all three channels alike — a crease, a cast shadow, a highlight, the
    /// mesh's edge — is not counted: the ratio image carries it as texture. Counted before the
    /// dilation. What [`crate::RepairMode::Auto`] decides on.
    pub fn ldr_pixels(&self) -> usize {
        self.causes
            .iter()
            .zip(&self.channels)
            .filter(|&(&c, &ch)| is_ldr(c, ch))
            .count()
    }

    /// What [`crate::RepairMode::Auto`] re-synthesizes: the outliers [`OutlierMask::ldr_pixels`]
    /// counts, each by its own causes and channels before the dilation ([`OutlierMask::ldr_raw`]),
    /// dilated again as the detection dilates (`opts.dilate`, within the pixels `input` allows).
    /// The pixels off the Lambertian model in all three channels, which do not count toward
    /// its decision, are not re-synthesized either: the ratio image carries them as texture, and
    /// among them are materials that are not skin — face paint, make-up — which the ratio
    /// relights as the albedo they are and a synthesis from the skin around erased (kodim15.png
    /// at yaw −55: the painted ring round the eye gone; kodim18.png's eye shadow). `counts` stay
    /// the detection's.
    pub fn ldr_only(mut self, input: &RepairInput<'_>, opts: &OutlierOptions) -> OutlierMask {
        let (w, h) = (self.width, self.height);
        let (raw, causes) = (
            std::mem::take(&mut self.ldr_raw),
            std::mem::take(&mut self.causes),
        );
        let mut out = OutlierMask {
            channels: vec![0; w * h],
            causes: vec![0; w * h],
            outliers: 0,
            counts: CauseCounts {
                dilated: 0,
                ..self.counts
            },
            ldr_raw: vec![0; w * h],
            ..self
        };
        // A raw pixel kept its own causes in the mask.
        dilate_into_mask(input, opts, &raw, &causes, &mut out);
        out
    }

    /// True when no pixel is an outlier.
    pub fn is_empty(&self) -> bool {
        self.outliers == 0
    }

    /// True when pixel `i` is an outlier.
    #[inline]
    pub fn is_outlier(&self, i: usize) -> bool {
        self.channels[i] != 0
    }

    /// The mask as 8-bit grey (255 = outlier, 0 = inlier), e.g. for `--save-outliers`.
    pub fn to_gray8(&self) -> Vec<u8> {
        self.channels
            .iter()
            .map(|&c| if c != 0 { 255 } else { 0 })
            .collect()
    }

    /// The mask as 8-bit RGB showing the causes: red = saturated, blue = too dark,
    /// green = not Lambertian, grey = dilation only, black = inlier.
    pub fn to_rgb8(&self) -> Vec<[u8; 3]> {
        self.causes
            .iter()
            .map(|&c| {
                if c & (CAUSE_SATURATED | CAUSE_DARK | CAUSE_NON_LAMBERTIAN) != 0 {
                    [
                        if c & CAUSE_SATURATED != 0 { 255 } else { 0 },
                        if c & CAUSE_NON_LAMBERTIAN != 0 {
                            255
                        } else {
                            0
                        },
                        if c & CAUSE_DARK != 0 { 255 } else { 0 },
                    ]
                } else if c & CAUSE_DILATED != 0 {
                    [110, 110, 110]
                } else {
                    [0, 0, 0]
                }
            })
            .collect()
    }
}

/// Half quantization steps by value, so the hot loop does a table look-up instead of powf:
/// sampled at 4096 points uniform in √v (dense in the dark toe, where it matters), each the
/// exact half width of the code bin holding that sample.
pub(crate) struct NoiseTable {
    lut: Vec<f32>,
}

const LUT_SIZE: usize = 4096;

impl NoiseTable {
    pub(crate) fn new(q: Quantization) -> Self {
        let levels: usize = match q {
            Quantization::Srgb8 | Quantization::Linear8 => 255,
            Quantization::Srgb16 => 65535,
            Quantization::Float => 0,
        };
        let to_lin = |e: f32| match q {
            Quantization::Linear8 => e,
            _ => crate::input::srgb_decode(e),
        };
        if levels == 0 {
            return NoiseTable { lut: Vec::new() };
        }
        let mut edges = Vec::with_capacity(levels + 1);
        let mut half = Vec::with_capacity(levels + 1);
        for code in 0..=levels {
            let lo = to_lin(((code as f32 - 0.5) / levels as f32).max(0.0));
            let hi = to_lin(((code as f32 + 0.5) / levels as f32).min(1.0));
            edges.push(hi);
            half.push(0.5 * (hi - lo));
        }
        let lut = (0..LUT_SIZE)
            .map(|i| {
                let t = (i as f32 + 0.5) / (LUT_SIZE - 1) as f32;
                let v = (t * t).min(1.0);
                let k = edges.partition_point(|&e| e < v);
                half[k.min(half.len() - 1)]
            })
            .collect();
        NoiseTable { lut }
    }

    /// `(a, b)` such that `half_step(v) ≤ a + b·√v` for every `v`: the look-up returns
    /// `lut[i]` only for `√v ≥ i / (N − 1)`, so `b = max (lut[i] − a)·(N − 1)/i` over the table
    /// (plus a little for rounding) bounds it without the look-up; `(0, 0)` for float input.
    pub(crate) fn sqrt_bound(&self) -> (f32, f32) {
        let Some(&a) = self.lut.first() else {
            return (0.0, 0.0);
        };
        let b = self
            .lut
            .iter()
            .enumerate()
            .skip(1)
            .map(|(i, &h)| (h - a).max(0.0) * (LUT_SIZE - 1) as f32 / i as f32)
            .fold(0.0, f32::max);
        (a, b * (1.0 + 1e-4))
    }

    #[inline]
    pub(crate) fn half_step(&self, v: f32) -> f32 {
        if self.lut.is_empty() {
            return 0.0;
        }
        let i = (v.clamp(0.0, 1.0).sqrt() * (LUT_SIZE - 1) as f32) as usize;
        self.lut[i.min(LUT_SIZE - 1)]
    }
}

/// Whether an outlier of causes `c` and channels `ch` is one whose colour the ratio cannot
/// carry ([`OutlierMask::ldr_pixels`]).
#[inline]
fn is_ldr(c: u8, ch: u8) -> bool {
    c & (CAUSE_DARK | CAUSE_SATURATED) != 0
        || (c & CAUSE_NON_LAMBERTIAN != 0 && ch != 0 && ch != 0b111)
}

/// Shading below which the relative residual is not measured (nothing is lit there).
const MIN_SHADING: f32 = 1e-4;

/// `I / E(n) − 1` in channel `c` (shading above [`MIN_SHADING`]).
#[inline]
fn relative_residual(input: &RepairInput<'_>, i: usize, c: usize) -> f32 {
    input.original[i][c] / input.shading[i][c] - 1.0
}

/// Median of a scratch vector (reordered in place); 0 for an empty one.
fn median(v: &mut [f32]) -> f32 {
    if v.is_empty() {
        return 0.0;
    }
    let mid = v.len() / 2;
    let (_, m, _) = v.select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
    *m
}

/// Finds the outliers of one window (the paper's §5.1 "we first identify these pixels as
/// outliers that do not satisfy Lambertian model using robust statistics").
///
/// One fused pass classifies every skin pixel without writing anything per pixel: only rows
/// that hold an outlier are kept, so a face without outliers costs a skin count, the residual
/// statistics over a subsample and that one pass — no per-pixel mask is built until an outlier
/// is found (the empty mask's zeroed buffers are lazily mapped pages). The steps: count the
/// skin (`count_skin`), the robust centre and scale of the residual
/// (`residual_statistics`), the fused classification (`classify_rows`), then dropping the
/// specks (`drop_specks`) and dilating the rest into the mask (`dilate_into_mask`).
pub fn detect_outliers(
    input: &RepairInput<'_>,
    opts: &OutlierOptions,
) -> Result<OutlierMask, RepairError> {
    input.validate()?;
    opts.validate()?;
    let (w, h) = (input.width, input.height);
    let skin_pixels = count_skin(input, opts.min_target_mask);
    let mut mask = OutlierMask::empty(w, h);
    mask.skin_pixels = skin_pixels;
    mask.dark_test = (opts.max_relative_error, opts.brightness_floor);
    if skin_pixels == 0 {
        return Ok(mask);
    }
    let residual_test = opts.k_mad.is_finite();
    let (centre, scale) = if residual_test {
        residual_statistics(input, opts, skin_pixels)
    } else {
        ([0.0; 3], [f32::INFINITY; 3])
    };
    let table = NoiseTable::new(input.quantization);
    let cls = Classifier {
        input,
        opts,
        table: &table,
        dark_bound: table.sqrt_bound(),
        sat: opts
            .saturation_level
            .unwrap_or_else(|| input.quantization.saturation_level()),
        residual_test,
        centre,
        limit: scale.map(|s| opts.k_mad * s),
    };
    let rows = classify_rows(&cls);
    if rows.is_empty() {
        return Ok(mask);
    }
    let (mut raw_ch, mut raw_cause) = raw_mask(w, h, &rows, &mut mask.counts);
    drop(rows);
    mask.counts.specks_dropped = drop_specks(w, h, &mut raw_ch, &mut raw_cause, opts.min_speck);
    dilate_into_mask(input, opts, &raw_ch, &raw_cause, &mut mask);
    Ok(mask)
}

/// The number of skin pixels that can be outliers: skin label and face mask above
/// `min_target` (the denominator of [`OutlierMask::share`]).
fn count_skin(input: &RepairInput<'_>, min_target: f32) -> usize {
    let label = input.skin_label;
    input
        .region
        .par_chunks(1 << 16)
        .zip(input.mask.par_chunks(1 << 16))
        .map(|(r, m)| {
            r.iter()
                .zip(m)
                .map(|(&r, &m)| ((r == label) & (m > min_target)) as usize)
                .sum::<usize>()
        })
        .sum::<usize>()
}

/// Robust centre and scale per channel of the relative Lambertian residual `I / E(n) − 1`
/// against the fitted radiance map of eq. 16: its median and `1.4826 · MAD`, over the skin the
/// estimation trusted.
///
/// Over a regular subsample of at least 2^16 skin pixels: as robust as over all of them, at a
/// fraction of the cost on a megapixel face. The stride is odd so it does not alias with the
/// rows.
fn residual_statistics(
    input: &RepairInput<'_>,
    opts: &OutlierOptions,
    skin_pixels: usize,
) -> ([f32; 3], [f32; 3]) {
    let stride = ((skin_pixels >> 16).max(1)) | 1;
    let mut samples = sample_residuals(input, opts, stride);
    let mut centre = [0.0f32; 3];
    let mut mad = [0.0f32; 3];
    for (c, v) in samples.iter_mut().enumerate() {
        centre[c] = median(v);
        for e in v.iter_mut() {
            *e = (*e - centre[c]).abs();
        }
        mad[c] = 1.4826 * median(v);
    }
    (centre, mad)
}

/// The relative residual of every `stride`-th pixel that the estimation trusted (skin inside
/// `min_mask`, robust weight at least `min_weight`), per channel where the shading is light.
///
/// One walk over the subsample gathers all three channels (a stride of 9 pixels touches nearly
/// every cache line, so three walks would cost three passes), in parallel blocks: the median of
/// a multiset does not depend on the order.
fn sample_residuals(
    input: &RepairInput<'_>,
    opts: &OutlierOptions,
    stride: usize,
) -> [Vec<f32>; 3] {
    let n = input.len();
    let trusted = |i: usize| {
        input.is_skin(i, opts.min_mask)
            && input
                .robust_weights
                .is_none_or(|wt| wt[i] >= opts.min_weight)
    };
    let block = stride * 4096;
    let parts: Vec<[Vec<f32>; 3]> = (0..n.div_ceil(block))
        .into_par_iter()
        .map(|b| {
            let mut part: [Vec<f32>; 3] = std::array::from_fn(|_| Vec::with_capacity(4096));
            for i in (b * block..((b + 1) * block).min(n)).step_by(stride) {
                if !trusted(i) {
                    continue;
                }
                for (c, v) in part.iter_mut().enumerate() {
                    if input.shading[i][c] > MIN_SHADING {
                        v.push(relative_residual(input, i, c));
                    }
                }
            }
            part
        })
        .collect();
    std::array::from_fn(|c| {
        let mut v = Vec::with_capacity(parts.iter().map(|p| p[c].len()).sum());
        for p in &parts {
            v.extend_from_slice(&p[c]);
        }
        v
    })
}

/// The fused classification pass, row-parallel: each row is classified into a per-thread
/// scratch row and kept (copied) only if it holds an outlier.
fn classify_rows(cls: &Classifier<'_, '_>) -> Vec<OutlierRow> {
    let w = cls.input.width;
    (0..cls.input.height)
        .into_par_iter()
        .with_min_len(16)
        .map_init(
            || (vec![0u8; w], vec![0u8; w], vec![false; w]),
            |(ch_row, cause_row, suspect), y| cls.row(y, ch_row, cause_row, suspect),
        )
        .flatten()
        .collect()
}

/// The raw (undilated) channel and cause maps of the window from the kept rows, adding the
/// rows' counts by cause to `counts`.
fn raw_mask(
    w: usize,
    h: usize,
    rows: &[OutlierRow],
    counts: &mut CauseCounts,
) -> (Vec<u8>, Vec<u8>) {
    let mut raw_ch = vec![0u8; w * h];
    let mut raw_cause = vec![0u8; w * h];
    for r in rows {
        raw_ch[r.y * w..(r.y + 1) * w].copy_from_slice(&r.ch);
        raw_cause[r.y * w..(r.y + 1) * w].copy_from_slice(&r.cause);
        counts.non_lambertian += r.counts[0];
        counts.dark += r.counts[1];
        counts.saturated += r.counts[2];
    }
    (raw_ch, raw_cause)
}

/// Dilates each channel's bits by [`OutlierOptions::dilate`] so borderline pixels go with their
/// region, and writes the result into `mask` over the pixels that can be outliers: a raw
/// outlier keeps its causes, a pixel marked by the dilation alone gets [`CAUSE_DILATED`].
fn dilate_into_mask(
    input: &RepairInput<'_>,
    opts: &OutlierOptions,
    raw_ch: &[u8],
    raw_cause: &[u8],
    mask: &mut OutlierMask,
) {
    let dil = dilate_bits(input.width, input.height, raw_ch, opts.dilate);
    for i in 0..input.len() {
        if raw_ch[i] != 0 && is_ldr(raw_cause[i], raw_ch[i]) {
            mask.ldr_raw[i] = raw_ch[i];
        }
        let d = dil[i];
        if d == 0 || !input.is_target(i, opts.min_target_mask) {
            continue;
        }
        mask.channels[i] = d;
        if raw_ch[i] != 0 {
            mask.causes[i] = raw_cause[i];
        } else {
            mask.causes[i] = CAUSE_DILATED;
            mask.counts.dilated += 1;
        }
        mask.outliers += 1;
    }
}

/// One row of the raw classification that holds at least one outlier.
struct OutlierRow {
    y: usize,
    ch: Vec<u8>,
    cause: Vec<u8>,
    /// Pixels marked non-Lambertian, dark, saturated in this row.
    counts: [usize; 3],
}

/// Everything the per-pixel tests need, fixed for one window.
struct Classifier<'a, 'b> {
    input: &'a RepairInput<'b>,
    opts: &'a OutlierOptions,
    table: &'a NoiseTable,
    /// `(a, b)` with `half_step(v) ≤ a + b·√v` for every `v` (see [`NoiseTable::sqrt_bound`]).
    dark_bound: (f32, f32),
    sat: f32,
    residual_test: bool,
    centre: [f32; 3],
    /// `k · σ` per channel.
    limit: [f32; 3],
}

impl Classifier<'_, '_> {
    /// Classifies row `y` into the scratch rows; returns the row if it holds an outlier.
    ///
    /// Two stages. The first, [`Classifier::screen`], runs the tests of [`Classifier::pixel`]
    /// that can mark a pixel without branches or look-ups on the row's slices, so the compiler
    /// can vectorize it, and keeps a "suspect" flag per pixel. It is exact, not a heuristic: a
    /// pixel it clears is an inlier (the dark test uses the bound `(a + b·√v) ≥ half_step(v)`,
    /// the residual test a division-free form loosened by more than the rounding of either
    /// form). The second, [`Classifier::classify_suspects`], runs the exact classification on
    /// the suspects only.
    fn row(
        &self,
        y: usize,
        ch_row: &mut [u8],
        cause_row: &mut [u8],
        suspect: &mut [bool],
    ) -> Option<OutlierRow> {
        if !self.screen(y, suspect) {
            return None;
        }
        self.classify_suspects(y, ch_row, cause_row, suspect)
    }

    /// Stage 1 of [`Classifier::row`]: flags in `suspect` every pixel of row `y` that may be an
    /// outlier (a superset of the outliers); returns whether any is.
    fn screen(&self, y: usize, suspect: &mut [bool]) -> bool {
        let input = self.input;
        let opts = self.opts;
        let w = input.width;
        let rows = y * w..(y + 1) * w;
        let region = &input.region[rows.clone()];
        let mask = &input.mask[rows.clone()];
        let original = &input.original[rows.clone()];
        let ratio = &input.ratio[rows.clone()];
        let relit = &input.relit[rows.clone()];
        let shading = &input.shading[rows.clone()];
        let weights = input.robust_weights.map(|wt| &wt[rows.clone()]);
        let label = input.skin_label;
        let (sat, floor, mre) = (self.sat, opts.brightness_floor, opts.max_relative_error);
        let (da, db) = self.dark_bound;
        let (centre, limit) = (self.centre, self.limit);
        let residual_test = self.residual_test;
        let one_c = [1.0 + centre[0], 1.0 + centre[1], 1.0 + centre[2]];
        let margin: [f32; 3] =
            std::array::from_fn(|c| 1e-6 * (2.0 + one_c[c].abs() + centre[c].abs() + limit[c]));
        let mut any = false;
        // Blocks of 16 pixels without skin (hair, background: ~40 % of a face window) are
        // skipped on their region bytes alone.
        const BLOCK: usize = 16;
        for x0 in (0..w).step_by(BLOCK) {
            let x1 = (x0 + BLOCK).min(w);
            if !region[x0..x1].contains(&label) {
                suspect[x0..x1].fill(false);
                continue;
            }
            for x in x0..x1 {
                let skin = (region[x] == label) & (mask[x] > opts.min_target_mask);
                let (o, r, rl, s) = (original[x], ratio[x], relit[x], shading[x]);
                let bright = ((rl[0] + rl[1] + rl[2]) / 3.0).max(floor);
                let dark_limit = mre * bright;
                let mut dark = false;
                let mut resid = false;
                for c in 0..3 {
                    // A NaN here is caught by `odd` below.
                    let v = o[c].clamp(0.0, 1.0);
                    dark |= (da + db * v.sqrt()) * r[c].abs() * (1.0 + 1e-4) > dark_limit;
                    // `|I/E − 1 − centre| > limit` without the division.
                    resid |= (s[c] > MIN_SHADING)
                        & ((o[c] - one_c[c] * s[c]).abs()
                            > limit[c] * s[c] - margin[c] * (s[c] + o[c].abs()));
                }
                let saturated = (o[0] >= sat) | (o[1] >= sat) | (o[2] >= sat);
                let unlit = (s[0] <= MIN_SHADING) | (s[1] <= MIN_SHADING) | (s[2] <= MIN_SHADING);
                let wout = match weights {
                    Some(wt) => wt[x] < opts.min_weight,
                    None => false,
                };
                // Non-finite values go to the exact test (the bounds assume finite ones).
                let odd = !(o[0].is_finite()
                    & o[1].is_finite()
                    & o[2].is_finite()
                    & s[0].is_finite()
                    & s[1].is_finite()
                    & s[2].is_finite());
                let sus = skin & (dark | saturated | unlit | wout | odd | (residual_test & resid));
                suspect[x] = sus;
                any |= sus;
            }
        }
        any
    }

    /// Stage 2 of [`Classifier::row`]: the exact classification of row `y`'s suspects into the
    /// scratch rows (every other pixel is an inlier); the row with its counts by cause if it
    /// holds an outlier.
    fn classify_suspects(
        &self,
        y: usize,
        ch_row: &mut [u8],
        cause_row: &mut [u8],
        suspect: &[bool],
    ) -> Option<OutlierRow> {
        let w = self.input.width;
        let mut marked = 0u8;
        for x in 0..w {
            let (ch, cause) = if suspect[x] {
                self.pixel(y * w + x)
            } else {
                (0, 0)
            };
            ch_row[x] = ch;
            cause_row[x] = cause;
            marked |= ch;
        }
        if marked == 0 {
            return None;
        }
        let mut counts = [0usize; 3];
        for &c in cause_row.iter() {
            counts[0] += (c & CAUSE_NON_LAMBERTIAN != 0) as usize;
            counts[1] += (c & CAUSE_DARK != 0) as usize;
            counts[2] += (c & CAUSE_SATURATED != 0) as usize;
        }
        Some(OutlierRow {
            y,
            ch: ch_row.to_vec(),
            cause: cause_row.to_vec(),
            counts,
        })
    }

    /// `(channel bits, cause bits)` of pixel `i` (both 0 for an inlier or a non-skin pixel).
    #[inline]
    fn pixel(&self, i: usize) -> (u8, u8) {
        let input = self.input;
        let opts = self.opts;
        if !input.is_target(i, opts.min_target_mask) {
            return (0, 0);
        }
        let o = input.original[i];
        let r = input.ratio[i];
        let rl = input.relit[i];
        let s = input.shading[i];
        let bright = ((rl[0] + rl[1] + rl[2]) / 3.0).max(opts.brightness_floor);
        let dark_limit = opts.max_relative_error * bright;
        let mut ch = 0u8;
        let mut cause = 0u8;
        let unlit = s[0] <= MIN_SHADING || s[1] <= MIN_SHADING || s[2] <= MIN_SHADING;
        let saturated = o[0] >= self.sat || o[1] >= self.sat || o[2] >= self.sat;
        for c in 0..3 {
            if saturated && o[c] >= self.sat {
                ch |= 1 << c;
                cause |= CAUSE_SATURATED;
            }
            let err = self.table.half_step(o[c].max(0.0)) * r[c].abs();
            if err > dark_limit {
                ch |= 1 << c;
                cause |= CAUSE_DARK;
            }
        }
        // A low weight only counts where the estimation could have used the pixel.
        let [wlo, whi] = opts.weight_range;
        let weight_out = input
            .robust_weights
            .is_some_and(|wt| wt[i] < opts.min_weight)
            && o.iter().all(|&v| v >= wlo && v <= whi);
        // The residual marks the channels that are out: a channel crushed by a coloured
        // light (the paper's Fig. 2) must not take the good channels, which guide the
        // synthesis, with it. A shadow or highlight puts every channel out anyway.
        let mut resid_ch = 0u8;
        if self.residual_test {
            for c in 0..3 {
                if s[c] > MIN_SHADING && (o[c] / s[c] - 1.0 - self.centre[c]).abs() > self.limit[c]
                {
                    resid_ch |= 1 << c;
                }
            }
        }
        // The model says no light reaches a channel but the photo shows some: the ratio
        // there is unbounded (E ≈ 0) and the residual cannot be measured. That channel.
        if unlit {
            for (c, &v) in o.iter().enumerate() {
                if s[c] <= MIN_SHADING && v > 2.0 * self.table.half_step(v.max(0.0)).max(1e-6) {
                    ch |= 1 << c;
                    cause |= CAUSE_NON_LAMBERTIAN;
                }
            }
        }
        if weight_out {
            ch = 0b111;
            cause |= CAUSE_NON_LAMBERTIAN;
        } else if resid_ch != 0 {
            ch |= resid_ch;
            cause |= CAUSE_NON_LAMBERTIAN;
        }
        (ch, cause)
    }
}

/// Removes 8-connected components of `ch != 0` with fewer than `min` pixels; returns how many
/// pixels were removed.
fn drop_specks(w: usize, h: usize, ch: &mut [u8], cause: &mut [u8], min: usize) -> usize {
    if min <= 1 {
        return 0;
    }
    let n = w * h;
    let mut seen = vec![false; n];
    let mut stack = Vec::new();
    let mut comp = Vec::new();
    let mut dropped = 0;
    for start in 0..n {
        if ch[start] == 0 || seen[start] {
            continue;
        }
        comp.clear();
        stack.push(start);
        seen[start] = true;
        while let Some(i) = stack.pop() {
            comp.push(i);
            let (x, y) = ((i % w) as isize, (i / w) as isize);
            for dy in -1..=1isize {
                for dx in -1..=1isize {
                    let (nx, ny) = (x + dx, y + dy);
                    if nx < 0 || ny < 0 || nx >= w as isize || ny >= h as isize {
                        continue;
                    }
                    let j = ny as usize * w + nx as usize;
                    if ch[j] != 0 && !seen[j] {
                        seen[j] = true;
                        stack.push(j);
                    }
                }
            }
        }
        if comp.len() < min {
            for &i in &comp {
                ch[i] = 0;
                cause[i] = 0;
            }
            dropped += comp.len();
        }
    }
    dropped
}

/// Square dilation of bit masks with radius `r` (separable OR filter).
pub(crate) fn dilate_bits(w: usize, h: usize, src: &[u8], r: usize) -> Vec<u8> {
    if r == 0 {
        return src.to_vec();
    }
    let mut tmp = vec![0u8; w * h];
    tmp.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        let s = &src[y * w..(y + 1) * w];
        if s.iter().all(|&v| v == 0) {
            return;
        }
        for (x, &v) in s.iter().enumerate() {
            if v != 0 {
                for o in row[x.saturating_sub(r)..(x + r + 1).min(w)].iter_mut() {
                    *o |= v;
                }
            }
        }
    });
    let mut out = vec![0u8; w * h];
    out.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        for yy in y.saturating_sub(r)..(y + r + 1).min(h) {
            let s = &tmp[yy * w..(yy + 1) * w];
            for (o, &v) in row.iter_mut().zip(s) {
                *o |= v;
            }
        }
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::input::RepairInput;

    fn flat(n: usize, v: [f32; 3]) -> Vec<[f32; 3]> {
        vec![v; n]
    }

    /// Sets channel `c` of the pixels `xs × ys` of a `w`-wide image to `v`.
    fn set_block(
        img: &mut [[f32; 3]],
        w: usize,
        (xs, ys): (std::ops::Range<usize>, std::ops::Range<usize>),
        c: usize,
        v: f32,
    ) {
        for y in ys {
            for x in xs.clone() {
                img[y * w + x][c] = v;
            }
        }
    }

    /// The outliers of a `w × h` window of skin (mask 1) relit with ratio 1, so the relit
    /// image is the photo itself.
    fn detect_unit_ratio(
        (w, h): (usize, usize),
        original: &[[f32; 3]],
        shading: &[[f32; 3]],
        weights: Option<&[f32]>,
        opts: &OutlierOptions,
    ) -> OutlierMask {
        let n = w * h;
        let ratio = flat(n, [1.0; 3]);
        let mask = vec![1.0; n];
        let region = vec![crate::SKIN; n];
        let mut input = RepairInput::new(w, h, original, original, &ratio, shading, &mask, &region);
        if let Some(wt) = weights {
            input = input.with_robust_weights(wt);
        }
        detect_outliers(&input, opts).unwrap()
    }

    /// The fused pass's stage 1 must never clear a pixel the exact classification marks:
    /// random pixels over the whole range (crushed, saturated, unlit, huge ratios, NaN and ∞),
    /// residual limits from tight to loose, with and without robust weights.
    #[test]
    fn fused_pass_agrees_with_the_exact_classification() {
        let mut rng = crate::rng::Rng::new(7, &[1]);
        let mut unit = move || (rng.next_u64() >> 40) as f32 / (1u64 << 24) as f32;
        let (w, h) = (37, 23);
        let n = w * h;
        for round in 0..40 {
            let k = round as f32 / 40.0;
            let centre = [0.3 * k - 0.1, 0.0, -0.2 * k];
            let limit = [k * k, 2.0 * k, 1e-6 + k];
            // Mostly values near the thresholds (dark photo values, ratios from 1 to 1000,
            // residuals around ±limit), a few specials.
            let mut px = |_| {
                let mut o = [0.0f32; 3];
                let mut sh = [0.0f32; 3];
                let mut r = [0.0f32; 3];
                for c in 0..3 {
                    o[c] = unit().powi(3);
                    r[c] = 10f32.powf(3.0 * unit());
                    let res = centre[c]
                        + limit[c] * (0.9 + 0.2 * unit()) * if unit() < 0.5 { -1.0 } else { 1.0 };
                    sh[c] = o[c] / (1.0 + res);
                    if unit() < 0.01 {
                        let special =
                            [f32::NAN, f32::INFINITY, 0.0, 1.0][(unit() * 4.0) as usize % 4];
                        match (unit() * 3.0) as usize {
                            0 => o[c] = special,
                            1 => sh[c] = special,
                            _ => r[c] = special,
                        }
                    }
                }
                (o, sh, r)
            };
            let pixels: Vec<_> = (0..n).map(&mut px).collect();
            let original: Vec<[f32; 3]> = pixels.iter().map(|p| p.0).collect();
            let shading: Vec<[f32; 3]> = pixels.iter().map(|p| p.1).collect();
            let ratio: Vec<[f32; 3]> = pixels.iter().map(|p| p.2).collect();
            let relit: Vec<[f32; 3]> = original
                .iter()
                .zip(&ratio)
                .map(|(o, r)| [o[0] * r[0], o[1] * r[1], o[2] * r[2]])
                .collect();
            let mask: Vec<f32> = (0..n).map(|_| unit()).collect();
            let region: Vec<u8> = (0..n).map(|_| (unit() * 1.3) as u8).collect();
            let weights: Vec<f32> = (0..n).map(|_| unit()).collect();
            let mut input =
                RepairInput::new(w, h, &original, &relit, &ratio, &shading, &mask, &region);
            if round % 2 == 1 {
                input = input.with_robust_weights(&weights);
            }
            let opts = OutlierOptions::default();
            let table = NoiseTable::new(input.quantization);
            let cls = Classifier {
                input: &input,
                opts: &opts,
                table: &table,
                dark_bound: table.sqrt_bound(),
                sat: input.quantization.saturation_level(),
                residual_test: true,
                centre,
                limit,
            };
            let (mut ch, mut cause, mut sus) = (vec![0u8; w], vec![0u8; w], vec![false; w]);
            for y in 0..h {
                let got = cls.row(y, &mut ch, &mut cause, &mut sus);
                let exact: Vec<(u8, u8)> = (0..w).map(|x| cls.pixel(y * w + x)).collect();
                match got {
                    None => assert!(
                        exact.iter().all(|&(c, _)| c == 0),
                        "round {round} row {y}: cleared but {exact:?}"
                    ),
                    Some(r) => {
                        for (x, &e) in exact.iter().enumerate() {
                            assert_eq!((r.ch[x], r.cause[x]), e, "round {round} ({x}, {y})");
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn noise_table_matches_direct_half_step() {
        let t = NoiseTable::new(Quantization::Srgb8);
        for code in [0u32, 1, 3, 10, 50, 128, 254, 255] {
            let v = crate::input::srgb_decode(code as f32 / 255.0);
            let direct = Quantization::Srgb8.half_step(v);
            let tab = t.half_step(v);
            assert!(
                (direct - tab).abs() <= 1e-3 * direct.max(1e-6) + 1e-9,
                "code {code}: {direct} vs {tab}"
            );
        }
    }

    #[test]
    fn causes_are_told_apart() {
        let (w, h) = (40, 20);
        let n = w * h;
        let mut original = flat(n, [0.4, 0.3, 0.2]);
        let shading = flat(n, [0.4, 0.3, 0.2]);
        let mut ratio = flat(n, [1.0; 3]);
        // A dark blue block relit with a large blue ratio on the left, a clipped red block on
        // the right, one clipped speck in the middle.
        for y in 5..15 {
            for x in 2..10 {
                original[y * w + x][2] = crate::input::srgb_decode(2.0 / 255.0);
                ratio[y * w + x][2] = 50.0;
            }
            for x in 28..36 {
                original[y * w + x][0] = 1.0;
            }
        }
        original[2 * w + 20][0] = 1.0;
        let relit: Vec<[f32; 3]> = original
            .iter()
            .zip(&ratio)
            .map(|(o, r)| [o[0] * r[0], o[1] * r[1], o[2] * r[2]])
            .collect();
        let mask = vec![1.0; n];
        let region = vec![crate::SKIN; n];
        let input = RepairInput::new(w, h, &original, &relit, &ratio, &shading, &mask, &region);
        let opts = OutlierOptions {
            k_mad: f32::INFINITY,
            ..Default::default()
        };
        let m = detect_outliers(&input, &opts).unwrap();
        assert_eq!(m.counts.dark, 80);
        assert_eq!(m.counts.saturated, 81);
        assert_eq!(m.counts.specks_dropped, 1);
        // Dilation by 2 around two 8×10 blocks: 12 × 14 each.
        assert_eq!(m.outliers, 2 * 12 * 14);
        assert_eq!(m.channels[10 * w + 5], 0b100);
        assert_eq!(m.channels[10 * w + 30], 0b001);
        assert_eq!(m.channels[2 * w + 20], 0);
        assert_eq!(m.causes[10 * w + 1], CAUSE_DILATED);
        assert_eq!(m.skin_pixels, n);
    }

    #[test]
    fn lit_where_the_model_says_unlit_is_not_lambertian() {
        let (w, h) = (16, 16);
        let n = w * h;
        let original = flat(n, [0.3, 0.2, 0.1]);
        let mut shading = flat(n, [0.3, 0.2, 0.1]);
        set_block(&mut shading, w, (4..10, 4..10), 2, 0.0);
        let opts = OutlierOptions {
            dilate: 0,
            ..Default::default()
        };
        let m = detect_unit_ratio((w, h), &original, &shading, None, &opts);
        assert_eq!(m.counts.non_lambertian, 36);
        assert_eq!(m.channels[6 * w + 6], 0b100);
        assert_eq!(m.causes[6 * w + 6], CAUSE_NON_LAMBERTIAN);
        assert_eq!(m.outliers, 36);
    }

    #[test]
    fn zero_weight_counts_only_where_the_estimation_could_use_the_pixel() {
        // The estimation gives weight 0 both to pixels it rejected (block A, every channel in
        // its range: not Lambertian, all channels) and to pixels it never used (block B, blue
        // below its dark threshold of 0.01: no evidence either way; the model fits them and
        // the ratio is 1, so they are inliers).
        let (w, h) = (16, 16);
        let n = w * h;
        let mut original = flat(n, [0.3, 0.2, 0.1]);
        let mut weights = vec![1.0f32; n];
        for y in 4..8 {
            for x in 2..6 {
                weights[y * w + x] = 0.0;
            }
            for x in 10..14 {
                weights[y * w + x] = 0.0;
                original[y * w + x][2] = 0.005;
            }
        }
        let detect = |opts: &OutlierOptions| {
            detect_unit_ratio((w, h), &original, &original, Some(&weights), opts)
        };
        let opts = OutlierOptions {
            dilate: 0,
            ..Default::default()
        };
        let m = detect(&opts);
        assert_eq!(m.channels[5 * w + 3], 0b111);
        assert_eq!(m.causes[5 * w + 3], CAUSE_NON_LAMBERTIAN);
        assert_eq!(m.channels[5 * w + 11], 0, "{:?}", m.counts);
        assert_eq!(m.outliers, 16);
        // With the old rule (any low weight counts) block B would be marked too.
        let all = OutlierOptions {
            weight_range: [f32::NEG_INFINITY, f32::INFINITY],
            ..opts
        };
        assert_eq!(detect(&all).outliers, 32);
    }

    #[test]
    fn a_residual_marks_only_the_channels_that_are_out() {
        // Blue at half the model in a block (a light crushing one channel): blue is not
        // Lambertian there, red and green are fine and stay trusted.
        let (w, h) = (16, 16);
        let n = w * h;
        let shading = flat(n, [0.3, 0.2, 0.1]);
        let mut original = shading.clone();
        set_block(&mut original, w, (5..11, 5..11), 2, 0.05);
        let opts = OutlierOptions {
            dilate: 0,
            ..Default::default()
        };
        let m = detect_unit_ratio((w, h), &original, &shading, None, &opts);
        assert_eq!(m.outliers, 36, "{:?}", m.counts);
        assert_eq!(m.channels[7 * w + 7], 0b100);
        assert_eq!(m.causes[7 * w + 7], CAUSE_NON_LAMBERTIAN);
    }

    #[test]
    fn the_feathered_edge_can_be_an_outlier_outside_the_mask_cannot() {
        // A crushed blue channel relit with a large ratio, on skin whose mask is 1, 0.3 (the
        // feathered edge, which the relighting blends in) and 0 (outside the face).
        let (w, h) = (24, 8);
        let n = w * h;
        let mut original = flat(n, [0.3, 0.2, 0.1]);
        let mut ratio = flat(n, [1.0; 3]);
        let mut mask = vec![1.0f32; n];
        for y in 0..h {
            for x in 0..w {
                mask[y * w + x] = [1.0, 0.3, 0.0][x / 8];
                if x % 8 >= 2 && x % 8 < 6 && (2..6).contains(&y) {
                    original[y * w + x][2] = crate::input::srgb_decode(2.0 / 255.0);
                    ratio[y * w + x][2] = 50.0;
                }
            }
        }
        let relit: Vec<[f32; 3]> = original
            .iter()
            .zip(&ratio)
            .map(|(o, r)| [o[0] * r[0], o[1] * r[1], o[2] * r[2]])
            .collect();
        let region = vec![crate::SKIN; n];
        let input = RepairInput::new(w, h, &original, &relit, &ratio, &original, &mask, &region);
        let opts = OutlierOptions {
            dilate: 0,
            k_mad: f32::INFINITY,
            ..Default::default()
        };
        let m = detect_outliers(&input, &opts).unwrap();
        assert_eq!(m.channels[3 * w + 3], 0b100);
        assert_eq!(m.channels[3 * w + 11], 0b100, "the edge block");
        assert_eq!(m.channels[3 * w + 19], 0, "outside the mask");
        assert_eq!(m.outliers, 32);
        // The skin count is every pixel that could be an outlier: the edge too.
        assert_eq!(m.skin_pixels, 16 * h);
        assert!(m.share() <= 1.0);
    }

    #[test]
    fn no_amplification_no_dark_outliers() {
        // A dark channel relit with ratio 1 carries no more noise than the photo had.
        let (w, h) = (16, 16);
        let n = w * h;
        let original = flat(n, [0.3, 0.2, crate::input::srgb_decode(3.0 / 255.0)]);
        let m = detect_unit_ratio(
            (w, h),
            &original,
            &original,
            None,
            &OutlierOptions::default(),
        );
        assert!(m.is_empty(), "{:?}", m.counts);
    }
}
