//! # relight-repair: what the ratio image cannot relight (Wen, Liu & Huang §5.1)
//!
//! The ratio image of the paper's eq. 13, `I′ = I · E′(n)/E(n)`, multiplies the photo's
//! quantization noise and clipping with the ratio. Where a channel is nearly black (the paper's
//! Fig. 2: a blue channel almost empty on one side of the face) or saturated, the relit face
//! turns an unnatural colour. §5.1 finds such pixels "as outliers that do not satisfy Lambertian
//! model using robust statistics" and re-synthesizes them from the rest of the face "using a
//! patch-based Image Analogy algorithm, with the constraint that a candidate patch should match
//! the original patch up to a relighting scale factor". This crate does both, on one face
//! window, with no IO:
//!
//! 1. [`detect_outliers`] marks, per pixel and channel, the outliers of three causes — not
//!    Lambertian (robust weight ≈ 0, or residual `I − E(n)` beyond k·MAD), too dark for the
//!    ratio (the 8-bit quantization step at that value times the ratio, as a share of the relit
//!    pixel's brightness, above a threshold) and saturated — drops specks and dilates a little.
//!    See [`OutlierOptions`] for every threshold.
//! 2. [`repair`] synthesizes the outliers' relit values with PatchMatch, coarse to fine, only
//!    over the outlier regions and a margin, matching each target patch to inlier skin patches
//!    up to a per-channel scale solved in closed form and letting trustworthy channels constrain
//!    the crushed ones; deterministic for a given [`RepairOptions::seed`]. See the [`synth`]
//!    module for the method.
//! 3. [`RepairMode`] (`auto|on|off`) and [`run`] tie them together for the relighting commands.
//!    `Auto` repairs when the outliers cover a meaningful part of the face: at least
//!    [`AutoRule::min_share`] (1 %) of the skin pixels and at least [`AutoRule::min_pixels`]
//!    (64) pixels.
//!
//! ## Example
//! ```
//! use relight_repair::{run, AutoRule, OutlierOptions, RepairInput, RepairMode, RepairOptions, SKIN};
//! let (w, h) = (8, 8);
//! let original = vec![[0.4f32, 0.3, 0.2]; w * h];
//! let ratio = vec![[1.0f32; 3]; w * h];
//! let relit = original.clone();
//! let shading = original.clone();
//! let mask = vec![1.0f32; w * h];
//! let region = vec![SKIN; w * h];
//! let input = RepairInput::new(w, h, &original, &relit, &ratio, &shading, &mask, &region);
//! let out = run(&input, RepairMode::Auto, &OutlierOptions::default(),
//!               &RepairOptions::default(), &AutoRule::default()).unwrap();
//! assert!(!out.report.applied); // nothing to repair in a flat, well-exposed face
//! assert!(out.repaired.pixels.is_empty());
//! ```
//!
//! Images are row-major `&[[f32; 3]]`, linear RGB, 1.0 = the photo's white; a greyscale photo
//! has three equal channels.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod input;
pub mod metrics;
pub mod outliers;
mod rng;
mod scratch;
pub mod synth;

use std::str::FromStr;

pub use input::{srgb_decode, srgb_encode, Quantization, RepairInput, MAX_PIXELS, SKIN};
pub use outliers::{
    detect_outliers, CauseCounts, OutlierMask, OutlierOptions, CAUSE_DARK, CAUSE_DILATED,
    CAUSE_NON_LAMBERTIAN, CAUSE_SATURATED,
};
pub use synth::{repair, RepairOptions, Repaired, RepairedPixel, ScaleMode};

/// Errors of the repair (one line each).
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum RepairError {
    /// A map does not have one value per pixel of the window.
    #[error("repair: {what} has {got} values, the {expected}-pixel window needs {expected}")]
    SizeMismatch {
        /// Which map.
        what: &'static str,
        /// Pixels in the window.
        expected: usize,
        /// Values given.
        got: usize,
    },
    /// The window has no pixels.
    #[error("repair: the face window is empty")]
    EmptyWindow,
    /// The window is larger than [`MAX_PIXELS`].
    #[error("repair: a {width}×{height} window is larger than the {max}-pixel limit")]
    TooLarge {
        /// Width asked for.
        width: usize,
        /// Height asked for.
        height: usize,
        /// The limit.
        max: usize,
    },
    /// An option is out of range.
    #[error("repair: {0}")]
    BadOption(&'static str),
    /// A `--repair` value other than auto, on or off.
    #[error("repair: unknown mode {0:?} (expected auto, on or off)")]
    BadMode(String),
}

/// Whether to repair: `--repair auto|on|off`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum RepairMode {
    /// Repair when the pixels the ratio cannot carry cover a meaningful part of the face
    /// ([`AutoRule`]), and only those ([`OutlierMask::ldr_only`]).
    #[default]
    Auto,
    /// Always repair every outlier found (§5.1).
    On,
    /// Never repair (and do not even look for outliers).
    Off,
}

impl FromStr for RepairMode {
    type Err = RepairError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "auto" => Ok(RepairMode::Auto),
            "on" => Ok(RepairMode::On),
            "off" => Ok(RepairMode::Off),
            _ => Err(RepairError::BadMode(s.to_string())),
        }
    }
}

impl std::fmt::Display for RepairMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            RepairMode::Auto => "auto",
            RepairMode::On => "on",
            RepairMode::Off => "off",
        })
    }
}

/// When [`RepairMode::Auto`] repairs: pixels whose colour the ratio cannot carry because of the
/// low dynamic range ([`OutlierMask::ldr_pixels`]: a channel too dark for its ratio or
/// saturated, or one channel out of line with the others — §5.1's cases) cover a meaningful
/// part of the face.
///
/// Pixels that are off the Lambertian model in all three channels alike (creases, cast shadows,
/// highlights, the mesh's edge) do not count toward the decision: the ratio image carries them
/// as texture, and re-synthesizing them on a well-exposed photo did harm. Measured (session 3):
/// with the old rule (all outliers ≥ 1 %) `relight rotate obama.jpg --yaw 30` repaired 22 % of
/// the skin and the synthesis drew a dark outline under the nose and a red line along a
/// nasolabial fold. Once it runs, Auto re-synthesizes those pixels only
/// ([`OutlierMask::ldr_only`]): repairing every outlier erased face paint and make-up, which
/// are off the skin's model in all channels (kodim15.png's painted ring, kodim18.png's eye
/// shadow, at yaw −55). [`RepairMode::On`] repairs every outlier, as §5.1 does.
///
/// The share (5 %) was chosen from the photos under ../shared/data/faces rotated by 50°: their
/// `ldr_pixels` shares are 0.2–4.0 % for the well-exposed ones (obama, obama2, obama3, biden,
/// 32bit, astronaut, takeo, kodim04, einstein), 10.9 % for kodim15 (dark skin in shade), 10.7 %
/// for kodim18 (saturated highlights), and 9.6 % for astronaut with its blue channel divided by
/// 60 on the right half (the paper's Fig. 2 case; the CLI test
/// `repair_changes_the_relit_photo_at_its_outliers_only`). At 2.7 % (astronaut) the synthesis
/// left a visible blocky patch at the hairline where the ratio alone was clean.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AutoRule {
    /// Smallest share of the face's skin pixels in [`OutlierMask::ldr_pixels`] (default 0.05 =
    /// 5 %): below it the ratio's artefacts are scattered pixels, and synthesis is not worth its
    /// risk.
    pub min_share: f32,
    /// Smallest number of [`OutlierMask::ldr_pixels`] (default 64, an 8 × 8 patch), so a tiny
    /// face with a handful of them is left alone.
    pub min_pixels: usize,
}

impl Default for AutoRule {
    fn default() -> Self {
        AutoRule {
            min_share: 0.05,
            min_pixels: 64,
        }
    }
}

impl RepairMode {
    /// Whether to repair a window with these outliers.
    pub fn decide(self, outliers: &OutlierMask, rule: &AutoRule) -> bool {
        match self {
            RepairMode::Off => false,
            RepairMode::On => !outliers.is_empty(),
            RepairMode::Auto => {
                let ldr = outliers.ldr_pixels();
                let share = if outliers.skin_pixels == 0 {
                    0.0
                } else {
                    ldr as f32 / outliers.skin_pixels as f32
                };
                !outliers.is_empty() && ldr >= rule.min_pixels && share >= rule.min_share
            }
        }
    }
}

/// What was found and done, for the `estimate` JSON and batch reports.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct RepairReport {
    /// The mode asked for.
    pub mode: RepairMode,
    /// Whether the synthesis ran and changed pixels.
    pub applied: bool,
    /// Outlier pixels (after specks and dilation); 0 with mode off.
    pub outliers: usize,
    /// Outliers as a share of the face's skin pixels.
    pub outlier_share: f32,
    /// Counts by cause.
    pub counts: CauseCounts,
    /// Pixels repaired.
    pub repaired_pixels: usize,
    /// Repaired pixels as a share of the face's skin pixels.
    pub share_repaired: f32,
    /// Why outliers were found but not repaired, if so.
    pub skipped: Option<&'static str>,
}

/// The result of [`run`].
#[derive(Clone, Debug, PartialEq)]
pub struct Outcome {
    /// The repaired pixels (empty when nothing was repaired); apply with [`Repaired::apply`].
    pub repaired: Repaired,
    /// The outliers found (`None` with mode off), e.g. for `--save-outliers`.
    pub outliers: Option<OutlierMask>,
    /// The summary.
    pub report: RepairReport,
}

/// Detects the outliers and, as `mode` decides, repairs them.
pub fn run(
    input: &RepairInput<'_>,
    mode: RepairMode,
    detect: &OutlierOptions,
    synth: &RepairOptions,
    rule: &AutoRule,
) -> Result<Outcome, RepairError> {
    input.validate()?;
    let mut report = RepairReport {
        mode,
        ..Default::default()
    };
    if mode == RepairMode::Off {
        return Ok(Outcome {
            repaired: Repaired::default(),
            outliers: None,
            report,
        });
    }
    let mut mask = detect_outliers(input, detect)?;
    report.outliers = mask.outliers;
    report.outlier_share = mask.share();
    report.counts = mask.counts;
    let repaired = if mode.decide(&mask, rule) {
        let synth = RepairOptions {
            min_mask: detect.min_mask,
            min_target_mask: detect.min_target_mask,
            ..*synth
        };
        // Auto re-synthesizes what it decided on, the pixels the ratio cannot carry.
        if mode == RepairMode::Auto {
            mask = mask.ldr_only(input, detect);
        }
        repair(input, &mask, &synth)?
    } else {
        Repaired::default()
    };
    report.applied = !repaired.pixels.is_empty();
    report.repaired_pixels = repaired.pixels.len();
    report.share_repaired = repaired.share_repaired;
    report.skipped = repaired.skipped;
    Ok(Outcome {
        repaired,
        outliers: Some(mask),
        report,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn modes_parse() {
        assert_eq!("auto".parse::<RepairMode>().unwrap(), RepairMode::Auto);
        assert_eq!("ON".parse::<RepairMode>().unwrap(), RepairMode::On);
        assert_eq!("off".parse::<RepairMode>().unwrap(), RepairMode::Off);
        let e = "sometimes".parse::<RepairMode>().unwrap_err();
        assert_eq!(
            e.to_string(),
            "repair: unknown mode \"sometimes\" (expected auto, on or off)"
        );
    }

    #[test]
    fn bad_sizes_are_one_line_errors() {
        let px = vec![[0.5f32; 3]; 4];
        let mask = vec![1.0f32; 3];
        let region = vec![SKIN; 4];
        let input = RepairInput::new(2, 2, &px, &px, &px, &px, &mask, &region);
        let e = detect_outliers(&input, &OutlierOptions::default()).unwrap_err();
        assert_eq!(
            e,
            RepairError::SizeMismatch {
                what: "mask",
                expected: 4,
                got: 3
            }
        );
        let input = RepairInput::new(usize::MAX, 2, &px, &px, &px, &px, &mask, &region);
        assert!(matches!(
            detect_outliers(&input, &OutlierOptions::default()),
            Err(RepairError::TooLarge { .. })
        ));
    }

    #[test]
    fn auto_rule_thresholds() {
        // 100 × 100 window, all skin.
        let mut m = OutlierMask::empty(100, 100);
        m.skin_pixels = 10_000;
        let mut mark = |range: std::ops::Range<usize>, cause: u8, ch: u8| {
            for i in range {
                m.causes[i] |= cause;
                m.channels[i] |= ch;
            }
        };
        mark(0..300, CAUSE_DARK, 0b100);
        mark(300..499, CAUSE_SATURATED, 0b001);
        // Off the model in every channel alike (a crease): not counted.
        mark(1_000..4_000, CAUSE_NON_LAMBERTIAN, 0b111);
        m.outliers = 3_499;
        let rule = AutoRule::default();
        assert_eq!(m.ldr_pixels(), 499);
        assert!(!RepairMode::Auto.decide(&m, &rule), "499 LDR pixels: < 5 %");
        assert!(RepairMode::On.decide(&m, &rule));
        assert!(!RepairMode::Off.decide(&m, &rule));
        // One channel out of line with the others (the paper's nearly empty blue): counted.
        m.causes[5_000] = CAUSE_NON_LAMBERTIAN;
        m.channels[5_000] = 0b100;
        m.outliers += 1;
        assert_eq!(m.ldr_pixels(), 500);
        assert!(RepairMode::Auto.decide(&m, &rule), "500 LDR pixels: 5 %");
    }
}
