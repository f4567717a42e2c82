//! What the repair reads: the face window's original and relit pixels, the ratio image of the
//! paper's eq. 13 (`E′(n)/E(n)` per channel), the fitted radiance map `E(n)` of eq. 16 at every
//! pixel, the soft face mask, the region labels and the estimation's robust weights — all as
//! plain slices so this crate depends on no other relight crate — and how the photo was
//! quantized (the noise model of §5.1's "too dark" outliers).

use crate::RepairError;

/// The most pixels a window may have (a 16k × 16k face): checked before anything is allocated.
pub const MAX_PIXELS: usize = 1 << 28;

/// The region label of skin in [`RepairInput::region`] (relight-face's `FaceMaps::region`).
pub const SKIN: u8 = 1;

/// How the photo's values were stored before they were decoded to linear light: this sets the
/// quantization step that the ratio of eq. 13 multiplies.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Quantization {
    /// 8-bit sRGB (JPEG, PNG, the usual case).
    #[default]
    Srgb8,
    /// 16-bit sRGB (16-bit PNG/TIFF).
    Srgb16,
    /// 8-bit values that are linear in intensity (e.g. raw PGM scientific data).
    Linear8,
    /// Floating point (HDR input): no quantization, so nothing is "too dark".
    Float,
}

/// The sRGB transfer functions (IEC 61966-2-1, clamped), from the one place colour lives.
pub use relight_photo::{srgb_decode, srgb_encode};

impl Quantization {
    /// Half the width, in linear units, of the quantization bin that holds the linear value `v`:
    /// the largest error the stored value can carry at `v`. For sRGB the bin is measured in the
    /// encoded domain (one code value) and mapped back, so it is narrow in the dark toe and wide
    /// in the highlights, as the codec made it.
    pub fn half_step(self, v: f32) -> f32 {
        let levels = match self {
            Quantization::Srgb8 | Quantization::Linear8 => 255.0,
            Quantization::Srgb16 => 65535.0,
            Quantization::Float => return 0.0,
        };
        let h = 0.5 / levels;
        match self {
            Quantization::Linear8 => h,
            _ => {
                let e = srgb_encode(v);
                0.5 * (srgb_decode((e + h).min(1.0)) - srgb_decode((e - h).max(0.0)))
            }
        }
    }

    /// The linear value at and above which a channel counts as clipped: the lower edge of the
    /// top code value's bin. Floating point input never clips.
    pub fn saturation_level(self) -> f32 {
        match self {
            Quantization::Srgb8 => srgb_decode(254.5 / 255.0),
            Quantization::Srgb16 => srgb_decode(65534.5 / 65535.0),
            Quantization::Linear8 => 254.5 / 255.0,
            Quantization::Float => f32::INFINITY,
        }
    }
}

/// One face window to repair. Every slice is row-major over `width × height` pixels.
///
/// Build it with [`RepairInput::new`] (the required maps) and add the estimation's extras with
/// [`RepairInput::with_robust_weights`] and [`RepairInput::with_new_shading`].
#[derive(Clone, Copy, Debug)]
pub struct RepairInput<'a> {
    /// Window width in pixels.
    pub width: usize,
    /// Window height in pixels.
    pub height: usize,
    /// The photo, linear RGB, 1.0 = white (for a greyscale photo all three channels are equal).
    pub original: &'a [[f32; 3]],
    /// The ratio-image result `original · ratio` (eq. 13), before any blending with the mask.
    pub relit: &'a [[f32; 3]],
    /// `E′(n)/E(n)` per channel at each pixel (eq. 13's ratio).
    pub ratio: &'a [[f32; 3]],
    /// The fitted radiance environment map evaluated at each pixel's normal, `E(n)` (eq. 16,
    /// e.g. `ShRgb::eval(normal)`): the shading that the synthesis divides out so that patches
    /// from differently lit parts of the face can be compared, and the Lambertian model the
    /// residual outliers are measured against.
    pub shading: &'a [[f32; 3]],
    /// The new radiance map at each pixel's normal, `E′(n)`, when the caller has it; otherwise
    /// `ratio · shading` is used (which loses the new light where the old shading is 0, in a
    /// black shadow).
    pub new_shading: Option<&'a [[f32; 3]]>,
    /// Soft face mask in [0, 1].
    pub mask: &'a [f32],
    /// Region labels; [`RepairInput::skin_label`] marks skin, the only pixels repaired or used
    /// as examples (eyes, brows, lips and hair have no examples elsewhere on the face).
    pub region: &'a [u8],
    /// The label of skin in `region` ([`SKIN`] by default).
    pub skin_label: u8,
    /// The estimation's per-pixel robust weights (0 = excluded as an outlier), if it has them.
    pub robust_weights: Option<&'a [f32]>,
    /// How the photo was stored.
    pub quantization: Quantization,
}

impl<'a> RepairInput<'a> {
    /// The required maps; no robust weights, residual scale measured here, 8-bit sRGB, skin = [`SKIN`].
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        width: usize,
        height: usize,
        original: &'a [[f32; 3]],
        relit: &'a [[f32; 3]],
        ratio: &'a [[f32; 3]],
        shading: &'a [[f32; 3]],
        mask: &'a [f32],
        region: &'a [u8],
    ) -> Self {
        RepairInput {
            width,
            height,
            original,
            relit,
            ratio,
            shading,
            new_shading: None,
            mask,
            region,
            skin_label: SKIN,
            robust_weights: None,
            quantization: Quantization::Srgb8,
        }
    }

    /// Adds the new radiance map at each pixel, `E′(n)`.
    pub fn with_new_shading(mut self, e: &'a [[f32; 3]]) -> Self {
        self.new_shading = Some(e);
        self
    }

    /// Adds the estimation's robust weights (0 = outlier).
    pub fn with_robust_weights(mut self, w: &'a [f32]) -> Self {
        self.robust_weights = Some(w);
        self
    }

    /// Sets how the photo was stored.
    pub fn with_quantization(mut self, q: Quantization) -> Self {
        self.quantization = q;
        self
    }

    /// Number of pixels in the window.
    pub fn len(&self) -> usize {
        self.width * self.height
    }

    /// True when the window has no pixels.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// True when `i` is a skin pixel of the face (mask at least `min_mask`).
    #[inline]
    pub(crate) fn is_skin(&self, i: usize, min_mask: f32) -> bool {
        self.region[i] == self.skin_label && self.mask[i] >= min_mask
    }

    /// True when `i` is a skin pixel the repair may change (mask above `min_target_mask`).
    pub(crate) fn is_target(&self, i: usize, min_target_mask: f32) -> bool {
        self.region[i] == self.skin_label && self.mask[i] > min_target_mask
    }

    /// Checks sizes (before anything is allocated) and that the scale, if given, is usable.
    pub fn validate(&self) -> Result<(), RepairError> {
        let n = self
            .width
            .checked_mul(self.height)
            .filter(|&n| n <= MAX_PIXELS)
            .ok_or(RepairError::TooLarge {
                width: self.width,
                height: self.height,
                max: MAX_PIXELS,
            })?;
        if n == 0 {
            return Err(RepairError::EmptyWindow);
        }
        let check = |what: &'static str, got: usize| {
            if got == n {
                Ok(())
            } else {
                Err(RepairError::SizeMismatch {
                    what,
                    expected: n,
                    got,
                })
            }
        };
        check("original", self.original.len())?;
        check("relit", self.relit.len())?;
        check("ratio", self.ratio.len())?;
        check("shading", self.shading.len())?;
        check("mask", self.mask.len())?;
        check("region", self.region.len())?;
        if let Some(e) = self.new_shading {
            check("new_shading", e.len())?;
        }
        if let Some(w) = self.robust_weights {
            check("robust_weights", w.len())?;
        }
        Ok(())
    }
}
