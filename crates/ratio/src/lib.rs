//! # relight-ratio: the relit photo by the ratio image (Wen, Liu & Huang eq. 8 and 13)
//!
//! For a diffuse surface the albedo cancels in the ratio of two radiance environment maps, so a
//! pixel with normal `n` under the old map `E` is relit under the new map `E′` by
//!
//! `I′ = I · E′(n) / E(n)` per channel, in linear intensity (eq. 13);
//!
//! rotating the environment (eq. 8) is the same with `E′` = `E` rotated (the rotation of the
//! coefficients lives in `relight-sh`). The face's soft mask `m` blends the result,
//! `I′ = I · (1 + m · (E′/E − 1))`, so the face's edge is invisible and pixels with `m = 0`
//! are left bit-for-bit unchanged.
//!
//! * [`Ratio`] evaluates `E′(n)/E(n)` with the guard against tiny `E` and, where the photo's
//!   light is weak and its colour there the per-channel fit's noise, both maps' colours
//!   steadied ([`RatioOptions`]);
//! * [`relight_window`] relights a window of a photo in place;
//! * [`ratio_image`] gives the per-pixel ratio of a window (the LDR repair of §5.1 consumes it),
//!   and [`apply_ratio`] applies such a ratio image;
//! * [`relight_highlights`] re-renders the photo's specular highlights for the new light instead
//!   of scaling them by the diffuse ratio (the dichromatic split of a skin pixel);
//! * [`bound_folds`] keeps creases and cavities (the lips' line, the nostrils' wings) no
//!   brighter than the skin around them, where the mesh's folded normals make the ratio spike
//!   (one pixel at a time from a [`fold_guide`] computed once per photo);
//! * [`shadow_ratio`] puts the face's own shadows in a ratio image (order-2 transfer vectors
//!   of the head's depth);
//! * [`bound_ratio`] bounds a ratio image where the map is wrong about a pixel (an implied
//!   albedo `I / E(n)` no skin has, [`max_albedo`]), so a brightening light cannot make it glow.
//!
//! ```
//! use relight_ratio::{relight_window, RatioOptions};
//! use relight_sh::ShRgb;
//! let mut old = ShRgb::ZERO;
//! old.0[0] = [1.0; 3];
//! let new = old.scale(2.0);
//! // A 2×1 photo; the window is its right pixel.
//! let mut image = vec![[0.25f32; 3], [0.25; 3]];
//! relight_window(&mut image, 2, (1, 0, 1, 1), &[[0.0, 0.0, 1.0]], &[1.0], &old, &new,
//!         &RatioOptions::default()).unwrap();
//! assert_eq!(image, vec![[0.25; 3], [0.5; 3]]);
//! ```
//!
//! This crate does no file, network or terminal IO.
#![forbid(unsafe_code)]
#![warn(missing_docs)]
// Index loops over fixed-size arrays mirror the equations (and are what the compiler vectorizes).
#![allow(clippy::needless_range_loop)]

mod bound;
mod cavity;
mod highlights;
mod ratio;
mod shadow;

pub use bound::{bound_ratio, bound_ratio_local, max_albedo, LocalMean, MAX_ALBEDO_QUANTILE};
pub use cavity::{
    bound_folds, fold_guide, FoldGuide, FoldPixels, BRIGHTER, DARKER, FULLY_DARK, SPIKE,
};
pub use highlights::{
    highlight_amounts, relight_highlights, specular_ratio, HighlightReport, MAX_SPECULAR_RATIO,
    SPREAD,
};
pub use ratio::{
    apply_ratio, front_mean, guard_floor, ratio_image, relight_window, Ratio, RatioError,
    RatioOptions, Rect, ODD_GREEN, OUT_OF_LINE, SATURATED, WEAK_LIGHT,
};
pub use shadow::{lit_share, shadow_ratio, visibility, DominantLight, LEAST_VISIBLE};
