//! The ratio image `E′(n)/E(n)` of two radiance environment maps and its application to a photo
//! (eq. 8 and 13), blended through the soft face mask.
//!
//! Speed: relighting is a single streaming pass over the window. Both maps are turned into
//! monomial coefficients (`1, x, y, z, xy, yz, xz, z², x² − y²`, the basis constants folded in) so
//! a pixel costs 54 multiply-adds and three divisions; pixels go through in blocks of [`LANES`] in
//! structure-of-arrays form so the compiler vectorizes them, and rows are split across threads.

use rayon::prelude::*;
use relight_sh::basis::{C00, C1, C2, C20, C22};
use relight_sh::simd::{madd, smoothstep};
use relight_sh::{ShRgb, SH_COUNT};
use thiserror::Error;

/// A window of the photo: `(x0, y0, width, height)` in pixels.
pub type Rect = (usize, usize, usize, usize);

/// Pixels per vectorized group.
const LANES: usize = 32;

/// Why relighting could not be done. Every message is one line.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum RatioError {
    /// The window does not lie inside the image.
    #[error("relight: window {window:?} does not fit in a {width}×{height} image")]
    WindowOutOfBounds {
        /// The window.
        window: Rect,
        /// Image width.
        width: usize,
        /// Image height (from the buffer length).
        height: usize,
    },
    /// A buffer does not have the size its dimensions say.
    #[error("relight: {what} has {got} entries, expected {expected}")]
    LengthMismatch {
        /// Which buffer.
        what: &'static str,
        /// Its length.
        got: usize,
        /// The length expected.
        expected: usize,
    },
    /// A map has non-finite coefficients, or an option is out of range.
    #[error("relight: {0}")]
    Invalid(&'static str),
}

/// Options of the ratio.
#[derive(Clone, Debug, PartialEq)]
pub struct RatioOptions {
    /// The guard against tiny `E`: per channel, `E` is replaced by `max(E, guard · Ē)` where `Ē` is
    /// the old map's mean over the front hemisphere (z > 0), the directions a face shows. Default
    /// 0.02: where the old map is below 2% of the face's mean, the model has no information (a
    /// shadow, or a map that went through zero), and dividing by it would amplify noise without bound.
    pub guard: f32,
    /// Upper limit of the ratio (default infinity: no limit). Where the guard is active a ratio can
    /// be large; the LDR repair (§5.1) is the place that deals with those pixels.
    pub max_ratio: f32,
    /// Steady colour where the photo's light is weak (default on). Each channel of `E` is
    /// fitted apart from the others (eq. 16 per channel); where the photo's light is weak those
    /// small numbers are the fit's noise as much as light, and `E′/E` per channel turned their
    /// colour into yellow-green rims along biden.jpg's nose and lips under a sunset: there the
    /// map's green, relative to the map's colour, fell below both its red and its blue, which no
    /// mixture of daylight, lamps and skin gives (their spectra rise or fall smoothly, so green
    /// stays between red and blue; a warm key beside a neutral ambient does too, and is left as it
    /// is). At a normal where the old map's guarded value is weak ([`WEAK_LIGHT`]), its green out
    /// of that range ([`ODD_GREEN`]) and the new map lit (at least [`WEAK_LIGHT`]`[1]` of its front
    /// mean: where it is dark too, one channel above 0 would be spread over the others), both maps
    /// are taken toward their own colours over the whole sphere, the sum of their channels kept.
    /// And in either map a channel, relative to the map's colour, is at least [`OUT_OF_LINE`] of
    /// its largest: one far below the others (or at 0) is the fit going through zero where the
    /// photo showed no skin facing that way, not a light's colour — obama2.jpg's earlobe at yaw
    /// −55, whose normal turned to one the face never showed, had a new map of (0.055, 0.011,
    /// −0.037) of its front means, and came out black-red (`#150000`). Where the new map is all
    /// but dark (below [`WEAK_LIGHT`]`[1]` of its front mean) and saturated against its colour
    /// ([`SATURATED`]), both maps are taken toward their colours too: the pixel keeps its own
    /// colour as it darkens. Both maps are treated alike, so the same lighting still gives
    /// exactly 1.
    pub steady_colour: bool,
}

/// By what factor the old map's green at a normal (relative to the map's colour) must lie outside
/// the range of its red and blue for [`RatioOptions::steady_colour`] to begin (`ODD_GREEN[0]`)
/// and to be whole (`ODD_GREEN[1]`). On biden.jpg under the nose: 1.6 (a green 0.095 of its front
/// mean beside a red of 0.151 and a blue of 0.216).
pub const ODD_GREEN: [f32; 2] = [1.0, 1.22];

/// The least a map's channel at a normal may be, relative to the map's colour, as a share of its
/// largest channel ([`RatioOptions::steady_colour`]): below, it is lifted to this. The order-2
/// maps of the 26 HDR environments in ../shared go below 0.1 where a map rings through zero in
/// a channel (park, sunrise, Grace Cathedral: 0) and in three more (pedestrian overpass 0.07,
/// lab 0.09, sunrise); a warm key beside a blue sky, each seen alone, is about 0.12.
pub const OUT_OF_LINE: f32 = 0.1;

/// How saturated, relative to its map's colour (the smallest channel over the largest), an all but
/// dark new map's light must be for [`RatioOptions::steady_colour`] to take both maps toward their
/// colours: wholly below `SATURATED[0]`, not at all above `SATURATED[1]`.
pub const SATURATED: [f32; 2] = [0.25, 0.5];

/// How weak the old map's light is at a normal, as the sum of its guarded channels over the sum
/// of its front means, for [`RatioOptions::steady_colour`]: it acts from `WEAK_LIGHT[0]` (below,
/// the map is at the guard's floor, whose colour is the guard's, not the fit's), fully from
/// `WEAK_LIGHT[1]` (where the head's relit normals are tilted to in any case: `relight::analyze`'s
/// informed normals, 0.1 of the front mean) up to where it fades out at `WEAK_LIGHT[2]`.
pub const WEAK_LIGHT: [f32; 3] = [0.03, 0.1, 0.3];

impl Default for RatioOptions {
    fn default() -> Self {
        RatioOptions {
            guard: 0.02,
            max_ratio: f32::INFINITY,
            steady_colour: true,
        }
    }
}

/// The guard of [`RatioOptions::guard`] per channel: `E` is replaced by `max(E, floor)`.
pub fn guard_floor(old: &ShRgb, guard: f32) -> [f32; 3] {
    front_mean(old).map(|mean| (guard * mean).max(1e-6))
}

/// A map's mean over the front hemisphere (z > 0, the directions a face shows), per channel.
pub fn front_mean(sh: &ShRgb) -> [f32; 3] {
    // Y00 → C00, Y10 = C1·z → C1/2, Y20 averages to 0 there (mean z² = 1/3), and every other
    // term is odd in x or y.
    std::array::from_fn(|ch| C00 * sh.0[0][ch] + 0.5 * C1 * sh.0[2][ch])
}

/// A map as coefficients of `1, x, y, z, xy, yz, xz, z², x² − y²` per channel.
fn monomials(sh: &ShRgb) -> [[f32; 3]; SH_COUNT] {
    let c = &sh.0;
    let mut k = [[0.0f32; 3]; SH_COUNT];
    for ch in 0..3 {
        k[0][ch] = C00 * c[0][ch] - C20 * c[6][ch];
        k[1][ch] = C1 * c[3][ch];
        k[2][ch] = C1 * c[1][ch];
        k[3][ch] = C1 * c[2][ch];
        k[4][ch] = C2 * c[4][ch];
        k[5][ch] = C2 * c[5][ch];
        k[6][ch] = C2 * c[7][ch];
        k[7][ch] = 3.0 * C20 * c[6][ch];
        k[8][ch] = C22 * c[8][ch];
    }
    k
}

/// The ratio `E′(n)/E(n)` of two maps, ready to evaluate.
#[derive(Clone, Debug)]
pub struct Ratio {
    old: [[f32; 3]; SH_COUNT],
    new: [[f32; 3]; SH_COUNT],
    floor: [f32; 3],
    max_ratio: f32,
    steady: Option<Steady>,
}

/// A map's colour: its mean light over the whole sphere per channel, over their sum
/// ([`RatioOptions::steady_colour`]). The whole sphere's, not the front's: a map rotated behind
/// the face can be all but black in front, its colour there noise. Where the map goes below 0 it
/// counts as 0 ([`relight_sh::plausible::clamped_mean`]), not as its constant term does: a plain
/// fit (back none, as `relight transfer` estimates the reference) can extrapolate so far below 0
/// behind the face that its constant term is negative in green and blue (kodim04.png's map: a
/// colour of (1, 0, 0), which lifted every pixel's green and blue to a tenth of its red).
#[derive(Clone, Copy, Debug)]
struct Colour([f32; 3]);

impl Colour {
    /// `None` when the map has no light at all.
    fn new(sh: &ShRgb) -> Option<Colour> {
        let dc = relight_sh::plausible::clamped_mean(sh);
        let sum: f32 = dc.iter().sum();
        (sum > 1e-6).then(|| Colour(dc.map(|v| v / sum)))
    }

    /// By what factor `e`'s green, relative to this colour, lies outside the range of its red
    /// and blue (relative alike): 1 when it lies between them. `e` is guarded (positive).
    #[inline(always)]
    fn odd_green(&self, e: [f32; 3]) -> f32 {
        let [r, g, b] = std::array::from_fn(|ch| e[ch] / self.0[ch].max(1e-6));
        let (lo, hi) = if r < b { (r, b) } else { (b, r) };
        let (under, over) = (lo / g.max(1e-12), g / hi.max(1e-12));
        let f = if under > over { under } else { over };
        if f > 1.0 {
            f
        } else {
            1.0
        }
    }

    /// `e`'s channels relative to this colour, and the largest of them.
    #[inline(always)]
    fn relative(&self, e: [f32; 3]) -> ([f32; 3], f32) {
        let r: [f32; 3] = std::array::from_fn(|ch| e[ch] / self.0[ch].max(1e-6));
        let hi = if r[0] > r[1] { r[0] } else { r[1] };
        (r, if hi > r[2] { hi } else { r[2] })
    }

    /// The smallest of `e`'s channels relative to this colour over the largest: 1 in this
    /// colour's proportions, 0 with a channel at 0; 1 for `e` without light. `e` is guarded.
    #[inline(always)]
    fn spread(&self, e: [f32; 3]) -> f32 {
        let (r, hi) = self.relative(e);
        let lo = if r[0] < r[1] { r[0] } else { r[1] };
        let lo = if lo < r[2] { lo } else { r[2] };
        if hi > 1e-20 {
            lo / hi
        } else {
            1.0
        }
    }

    /// The least each channel of `e` may be: relative to this colour, [`OUT_OF_LINE`] of the
    /// largest.
    #[inline(always)]
    fn line_floor(&self, e: [f32; 3]) -> [f32; 3] {
        let (_, hi) = self.relative(e);
        std::array::from_fn(|ch| OUT_OF_LINE * hi * self.0[ch])
    }

    /// Whether [`Colour::in_line`] changes `e`.
    #[inline(always)]
    fn out_of_line(&self, e: [f32; 3]) -> bool {
        let lo = self.line_floor(e);
        (e[0] < lo[0]) | (e[1] < lo[1]) | (e[2] < lo[2])
    }

    /// `e` with every channel, relative to this colour, at least [`OUT_OF_LINE`] of the largest
    /// (`e` is guarded: at least 0). Unchanged where they are in line.
    #[inline(always)]
    fn in_line(&self, e: [f32; 3]) -> [f32; 3] {
        let lo = self.line_floor(e);
        std::array::from_fn(|ch| if e[ch] > lo[ch] { e[ch] } else { lo[ch] })
    }

    /// `e` taken `t` of the way to this colour, the sum of its channels kept.
    #[inline(always)]
    fn toward(&self, e: [f32; 3], t: f32) -> [f32; 3] {
        let s = e[0] + e[1] + e[2];
        std::array::from_fn(|ch| e[ch] + t * (s * self.0[ch] - e[ch]))
    }
}

/// `1 − smoothstep(e[0], e[1], v)`.
#[inline(always)]
fn below(e: [f32; 2], v: f32) -> f32 {
    1.0 - smoothstep(e[0], e[1], v)
}

/// One over the sum of a map's front means (the brightness its light is measured against), 0
/// when it has no light in front.
fn inv_front_level(sh: &ShRgb) -> f32 {
    let f: f32 = front_mean(sh).iter().map(|v| v.max(0.0)).sum();
    if f > 1e-6 {
        1.0 / f
    } else {
        0.0
    }
}

/// What [`RatioOptions::steady_colour`] needs of the two maps.
#[derive(Clone, Copy, Debug)]
struct Steady {
    /// One over the sum of the old map's front means (how weak its light is at a normal).
    old_level: f32,
    old: Colour,
    /// `None` for a new map without light: left as it is.
    new: Option<Colour>,
    /// One over the sum of the new map's front means (0 without light in front).
    new_level: f32,
}

impl Steady {
    /// `None` when the old map has no light in front.
    fn new(old: &ShRgb, new: &ShRgb) -> Option<Steady> {
        let old_level = inv_front_level(old);
        (old_level > 0.0).then_some(Steady {
            old_level,
            old: Colour::new(old)?,
            new: Colour::new(new),
            new_level: inv_front_level(new),
        })
    }

    /// Whether any lane may be steadied: the old map's guarded values weak, the new one's all but
    /// dark, or either map's channels out of line with its colour ([`Colour::out_of_line`], the
    /// very test by which [`Colour::in_line`] changes them); most blocks of a face are none of
    /// these, and skip the rest.
    #[inline(always)]
    fn any_weak<const L: usize>(&self, e: &[[f32; L]; 3], e2: &[[f32; L]; 3]) -> bool {
        let mut any = false;
        for l in 0..L {
            let (el, e2l) = ([e[0][l], e[1][l], e[2][l]], [e2[0][l], e2[1][l], e2[2][l]]);
            let level = (el[0] + el[1] + el[2]) * self.old_level;
            any |= (level > WEAK_LIGHT[0]) & (level < WEAK_LIGHT[2]);
            any |= (self.new_level > 0.0)
                & ((e2l[0] + e2l[1] + e2l[2]) * self.new_level < WEAK_LIGHT[1]);
            any |= self.old.out_of_line(el);
            if let Some(c) = &self.new {
                any |= c.out_of_line(e2l);
            }
        }
        any
    }

    /// The two maps' guarded values at a normal (the old at least `floor`, the new at least 0),
    /// their colours steadied where the old one is weak and its green out of line; the old is at
    /// least `floor` again after.
    #[inline(always)]
    fn apply(&self, e: [f32; 3], e2: [f32; 3], floor: &[f32; 3]) -> ([f32; 3], [f32; 3]) {
        let level = (e[0] + e[1] + e[2]) * self.old_level;
        // Weak, but not at the guard's floor, whose colour is the guard's and not the fit's.
        let weak = below([WEAK_LIGHT[1], WEAK_LIGHT[2]], level)
            * (1.0 - below([WEAK_LIGHT[0], WEAK_LIGHT[1]], level));
        let odd = 1.0 - below(ODD_GREEN, self.old.odd_green(e));
        // Where the new map has no light either, its colour is not light (one channel above 0
        // would be spread over the others).
        let dark = below(
            [WEAK_LIGHT[0], WEAK_LIGHT[1]],
            (e2[0] + e2[1] + e2[2]) * self.new_level,
        );
        let lit = 1.0 - dark;
        // Where the new map is all but dark (less than `WEAK_LIGHT[1]` of its front mean) and
        // saturated against its colour ([`SATURATED`]), that colour is the fit's noise around 0,
        // not light: both maps toward their colours, so that the pixel keeps its own colour as it
        // darkens. (An all but dark light in another colour than the map's, a cool ambient beside
        // a warm key, is left as it is: the head scan's rotation measures it.)
        let faint = match &self.new {
            Some(c) if self.new_level > 0.0 => dark * below(SATURATED, c.spread(e2)),
            _ => 0.0,
        };
        let t = weak * odd * lit;
        let t = if t > faint { t } else { faint };
        // Then no channel of either map far below the others: the fit through zero there.
        let e2 = match &self.new {
            Some(c) => c.in_line(c.toward(e2, t)),
            None => e2,
        };
        let e = self.old.in_line(self.old.toward(e, t));
        (
            std::array::from_fn(|ch| if e[ch] > floor[ch] { e[ch] } else { floor[ch] }),
            e2,
        )
    }
}

impl Ratio {
    /// Prepares the ratio of `new` over `old`.
    ///
    /// # Errors
    /// [`RatioError::Invalid`] for non-finite coefficients or options out of range.
    pub fn new(old: &ShRgb, new: &ShRgb, opts: &RatioOptions) -> Result<Ratio, RatioError> {
        // Beyond ±1e6 (a million times the photo's white) a map is not a lighting but garbage, and
        // its products could overflow f32 in the kernel; rejecting it keeps every ratio finite.
        let sane = |s: &ShRgb| s.0.iter().all(|c| c.iter().all(|v| v.abs() <= 1e6));
        if !sane(old) || !sane(new) {
            return Err(RatioError::Invalid(
                "a lighting map has non-finite or absurd (|c| > 1e6) coefficients",
            ));
        }
        if !(opts.guard > 0.0 && opts.guard.is_finite()) {
            return Err(RatioError::Invalid("guard must be finite and > 0"));
        }
        if opts.max_ratio.is_nan() || opts.max_ratio <= 0.0 {
            return Err(RatioError::Invalid("max_ratio must be > 0"));
        }
        Ok(Ratio {
            old: monomials(old),
            new: monomials(new),
            floor: guard_floor(old, opts.guard),
            max_ratio: opts.max_ratio,
            steady: if opts.steady_colour {
                Steady::new(old, new)
            } else {
                None
            },
        })
    }

    /// The ratio at one unit normal; 1 for a non-finite normal.
    #[inline]
    pub fn at(&self, n: [f32; 3]) -> [f32; 3] {
        let r = self.ratios::<1, false>(&[n[0]], &[n[1]], &[n[2]]);
        [r[0][0], r[1][0], r[2][0]]
    }

    /// Ratios of `L` normals given as structure of arrays, per channel: `out[ch][l]`.
    ///
    /// Written as straight loops over fixed-size arrays with selects instead of branches, so LLVM
    /// turns every loop into packed SIMD (SSE2 on the generic x86-64 target). The block and the
    /// one-pixel remainder run this same code, so a pixel's result does not depend on where it falls.
    /// With `FMA` the polynomials are evaluated with fused multiply-adds (one instruction each
    /// where the CPU has them: the kernels pass `true` only inside a runtime-dispatched SIMD
    /// context that has FMA, see [`relight_sh::simd::use_fma`]); the results then differ in the last bit.
    #[inline(always)]
    fn ratios<const L: usize, const FMA: bool>(
        &self,
        x: &[f32; L],
        y: &[f32; L],
        z: &[f32; L],
    ) -> [[f32; L]; 3] {
        let mut ok = [false; L];
        let (mut a, mut b, mut c) = ([0.0f32; L], [0.0f32; L], [1.0f32; L]);
        for l in 0..L {
            // A NaN normal would make a NaN ratio; treat it as "no change" (ratio 1).
            ok[l] = (x[l] + y[l] + z[l]).is_finite();
            a[l] = if ok[l] { x[l] } else { 0.0 };
            b[l] = if ok[l] { y[l] } else { 0.0 };
            c[l] = if ok[l] { z[l] } else { 1.0 };
        }
        // The 8 non-constant monomials, shared by the 6 polynomials (2 maps × 3 channels).
        let mut m = [[0.0f32; L]; SH_COUNT - 1];
        for l in 0..L {
            m[0][l] = a[l];
            m[1][l] = b[l];
            m[2][l] = c[l];
            m[3][l] = a[l] * b[l];
            m[4][l] = b[l] * c[l];
            m[5][l] = a[l] * c[l];
            m[6][l] = c[l] * c[l];
            m[7][l] = a[l] * a[l] - b[l] * b[l];
        }
        let mut out = [[1.0f32; L]; 3];
        let (mut eo, mut en) = ([[0.0f32; L]; 3], [[0.0f32; L]; 3]);
        for ch in 0..3 {
            let (e, e2) = (&mut eo[ch], &mut en[ch]);
            *e = [self.old[0][ch]; L];
            *e2 = [self.new[0][ch]; L];
            for i in 1..SH_COUNT {
                let (ko, kn) = (self.old[i][ch], self.new[i][ch]);
                for l in 0..L {
                    e[l] = madd::<FMA>(ko, m[i - 1][l], e[l]);
                    e2[l] = madd::<FMA>(kn, m[i - 1][l], e2[l]);
                }
            }
        }
        // The guards first: the new map at least 0, the old at least its floor.
        for ch in 0..3 {
            let floor = self.floor[ch];
            for l in 0..L {
                // Compare-and-select instead of f32::max/min: the same values (every second
                // operand is a number, and a NaN first operand gives that number in both forms),
                // but one packed max/min each instead of a NaN-handling sequence.
                en[ch][l] = if en[ch][l] > 0.0 { en[ch][l] } else { 0.0 };
                eo[ch][l] = if eo[ch][l] > floor { eo[ch][l] } else { floor };
            }
        }
        if let Some(st) = self.steady.as_ref().filter(|st| st.any_weak(&eo, &en)) {
            for l in 0..L {
                let (a, b) = st.apply(
                    [eo[0][l], eo[1][l], eo[2][l]],
                    [en[0][l], en[1][l], en[2][l]],
                    &self.floor,
                );
                for ch in 0..3 {
                    (eo[ch][l], en[ch][l]) = (a[ch], b[ch]);
                }
            }
        }
        for ch in 0..3 {
            let (den, num) = (&eo[ch], &en[ch]);
            for l in 0..L {
                let r = num[l] / den[l];
                let r = if r < self.max_ratio {
                    r
                } else {
                    self.max_ratio
                };
                out[ch][l] = if ok[l] { r } else { 1.0 };
            }
        }
        out
    }

    /// Relights [`LANES`] pixels in place (`px` interleaved RGB, `n` interleaved normals, `mask`).
    /// Fixed-size arrays: constant trip counts and no bounds checks, so the stride-3 loads and
    /// stores vectorize as shuffles.
    #[inline(always)]
    fn relight_block<const FMA: bool>(
        &self,
        px: &mut [f32; 3 * LANES],
        n: &[f32; 3 * LANES],
        mask: &[f32; LANES],
    ) {
        let (mut x, mut y, mut z, mut w) = (
            [0.0f32; LANES],
            [0.0f32; LANES],
            [0.0f32; LANES],
            [0.0f32; LANES],
        );
        for l in 0..LANES {
            x[l] = n[3 * l];
            y[l] = n[3 * l + 1];
            z[l] = n[3 * l + 2];
            let m = mask[l];
            w[l] = if m > 0.0 { m.min(1.0) } else { 0.0 };
        }
        let r = self.ratios::<LANES, FMA>(&x, &y, &z);
        for l in 0..LANES {
            // The ratio is finite (finite coefficients, sanitized normals, floor > 0, min with
            // max_ratio), so where w = 0 the factor is exactly 1.0 and the pixel keeps its bits.
            for ch in 0..3 {
                px[3 * l + ch] *= 1.0 + w[l] * (r[ch][l] - 1.0);
            }
        }
    }
}

fn check(
    len: usize,
    image_width: usize,
    window: Rect,
    normals: usize,
    mask: usize,
) -> Result<(), RatioError> {
    let (x0, y0, w, h) = window;
    let height = len.checked_div(image_width).unwrap_or(0);
    if image_width == 0 || !len.is_multiple_of(image_width) {
        return Err(RatioError::LengthMismatch {
            what: "image",
            got: len,
            expected: image_width.max(1) * height.max(1),
        });
    }
    let fits = x0.checked_add(w).is_some_and(|e| e <= image_width)
        && y0.checked_add(h).is_some_and(|e| e <= height);
    if !fits {
        return Err(RatioError::WindowOutOfBounds {
            window,
            width: image_width,
            height,
        });
    }
    for (what, got) in [("normals", normals), ("mask", mask)] {
        if got != w * h {
            return Err(RatioError::LengthMismatch {
                what,
                got,
                expected: w * h,
            });
        }
    }
    Ok(())
}

/// Relights one row of the window in place, [`LANES`] pixels at a time. Always inlined, so the
/// copy inside [`pulp::Arch::dispatch`] is compiled for the instruction set chosen at run time.
#[inline(always)]
fn relight_row<const FMA: bool>(
    ratio: &Ratio,
    row: &mut [[f32; 3]],
    normals: &[[f32; 3]],
    mask: &[f32],
) {
    let mut px = row.as_flattened_mut().chunks_exact_mut(3 * LANES);
    let mut nn = normals.as_flattened().chunks_exact(3 * LANES);
    let mut mm = mask.chunks_exact(LANES);
    for ((p, n), m) in (&mut px).zip(&mut nn).zip(&mut mm) {
        // Skip blocks entirely outside the face (most of a photo): one compare per pixel.
        if m.iter().any(|&v| v > 0.0) {
            let p: &mut [f32; 3 * LANES] = p.try_into().expect("full block");
            let n: &[f32; 3 * LANES] = n.try_into().expect("full block");
            let m: &[f32; LANES] = m.try_into().expect("full block");
            ratio.relight_block::<FMA>(p, n, m);
        }
    }
    // The partial last block goes through the same kernel, padded with pixels of mask 0 (which
    // it leaves unchanged), so every pixel gets the same arithmetic wherever it falls.
    let (p, n, m) = (px.into_remainder(), nn.remainder(), mm.remainder());
    if !m.is_empty() {
        let mut pb = [0.0f32; 3 * LANES];
        let mut nb = [0.0f32; 3 * LANES];
        let mut mb = [0.0f32; LANES];
        pb[..p.len()].copy_from_slice(p);
        nb[..n.len()].copy_from_slice(n);
        mb[..m.len()].copy_from_slice(m);
        ratio.relight_block::<FMA>(&mut pb, &nb, &mb);
        p.copy_from_slice(&pb[..p.len()]);
    }
}

/// One row of [`relight_window`] as a [`pulp::WithSimd`] operation: every call in the chain down to the
/// pixel loops is `#[inline(always)]`, so the whole kernel is compiled inside pulp's
/// `#[target_feature]` function (a closure would be a separate, baseline-compiled function).
struct RowKernel<'a> {
    ratio: &'a Ratio,
    row: &'a mut [[f32; 3]],
    normals: &'a [[f32; 3]],
    mask: &'a [f32],
}

relight_sh::fma_kernel!(RowKernel<'_> => ());

impl RowKernel<'_> {
    #[inline(always)]
    fn run<const FMA: bool>(self) {
        relight_row::<FMA>(self.ratio, self.row, self.normals, self.mask)
    }
}

/// Relights the window of `image` in place: `I′ = I · (1 + m · (E′(n)/E(n) − 1))` (eq. 8, 13).
///
/// * `image`: the whole photo, linear RGB, row-major, `image_width` pixels a row;
/// * `window`: `(x0, y0, w, h)`, the region `normals` and `mask` cover;
/// * `normals`: camera-frame unit normals of the window, row-major, `w · h` of them;
/// * `mask`: the soft face mask of the window in [0, 1]; pixels with 0 do not change;
/// * `old`, `new`: the radiance environment maps before and after.
///
/// # Errors
/// [`RatioError`] for a window outside the image, buffers of the wrong size, or non-finite maps;
/// nothing is changed then.
#[allow(clippy::too_many_arguments)]
pub fn relight_window(
    image: &mut [[f32; 3]],
    image_width: usize,
    window: Rect,
    normals: &[[f32; 3]],
    mask: &[f32],
    old: &ShRgb,
    new: &ShRgb,
    opts: &RatioOptions,
) -> Result<(), RatioError> {
    check(image.len(), image_width, window, normals.len(), mask.len())?;
    let ratio = Ratio::new(old, new, opts)?;
    let (x0, y0, w, h) = window;
    if w == 0 || h == 0 {
        return Ok(());
    }
    // Runtime dispatch: with AVX2 + FMA the same loops run 8 lanes wide instead of SSE2's 4.
    let arch = pulp::Arch::new();
    image
        .par_chunks_mut(image_width)
        .skip(y0)
        .take(h)
        .zip(normals.par_chunks(w).zip(mask.par_chunks(w)))
        .for_each(|(row, (nr, mr))| {
            arch.dispatch(RowKernel {
                ratio: &ratio,
                row: &mut row[x0..x0 + w],
                normals: nr,
                mask: mr,
            })
        });
    Ok(())
}

/// The ratio image `E′(n)/E(n)` of a window (`w · h` entries, row-major), without the mask: the
/// LDR repair (§5.1) needs the ratio where the mask is partial too. Non-finite normals give 1.
///
/// # Errors
/// [`RatioError`] for buffers of the wrong size or non-finite maps.
pub fn ratio_image(
    window_size: (usize, usize),
    normals: &[[f32; 3]],
    old: &ShRgb,
    new: &ShRgb,
    opts: &RatioOptions,
) -> Result<Vec<[f32; 3]>, RatioError> {
    let (w, h) = window_size;
    let expected = w
        .checked_mul(h)
        .ok_or(RatioError::Invalid("window too large"))?;
    if normals.len() != expected {
        return Err(RatioError::LengthMismatch {
            what: "normals",
            got: normals.len(),
            expected,
        });
    }
    let ratio = Ratio::new(old, new, opts)?;
    let mut out = vec![[1.0f32; 3]; expected];
    let arch = pulp::Arch::new();
    out.par_chunks_mut(4096)
        .zip(normals.par_chunks(4096))
        .for_each(|(o, n)| {
            arch.dispatch(RatioKernel {
                ratio: &ratio,
                out: o,
                normals: n,
            })
        });
    Ok(out)
}

/// A chunk of [`ratio_image`] as a [`pulp::WithSimd`] operation (see [`RowKernel`]).
struct RatioKernel<'a> {
    ratio: &'a Ratio,
    out: &'a mut [[f32; 3]],
    normals: &'a [[f32; 3]],
}

relight_sh::fma_kernel!(RatioKernel<'_> => ());

impl RatioKernel<'_> {
    #[inline(always)]
    fn run<const FMA: bool>(self) {
        for (oc, nc) in self.out.chunks_mut(LANES).zip(self.normals.chunks(LANES)) {
            // Padding lanes get the +z normal; their ratios are dropped.
            let (mut x, mut y, mut z) = ([0.0f32; LANES], [0.0f32; LANES], [1.0f32; LANES]);
            for (l, v) in nc.iter().enumerate() {
                (x[l], y[l], z[l]) = (v[0], v[1], v[2]);
            }
            let r = self.ratio.ratios::<LANES, FMA>(&x, &y, &z);
            for (l, o) in oc.iter_mut().enumerate() {
                *o = [r[0][l], r[1][l], r[2][l]];
            }
        }
    }
}

/// Applies a ratio image (from [`ratio_image`], possibly repaired) to the window of `image`
/// through the soft mask: `I′ = I · (1 + m · (r − 1))`; pixels with `m ≤ 0` do not change.
///
/// # Errors
/// [`RatioError`] for a window outside the image or buffers of the wrong size.
pub fn apply_ratio(
    image: &mut [[f32; 3]],
    image_width: usize,
    window: Rect,
    ratio: &[[f32; 3]],
    mask: &[f32],
) -> Result<(), RatioError> {
    check(image.len(), image_width, window, ratio.len(), mask.len())?;
    let (x0, y0, w, h) = window;
    if w == 0 || h == 0 {
        return Ok(());
    }
    image
        .par_chunks_mut(image_width)
        .skip(y0)
        .take(h)
        .zip(ratio.par_chunks(w).zip(mask.par_chunks(w)))
        .for_each(|(row, (rr, mr))| {
            for ((px, r), &m) in row[x0..x0 + w].iter_mut().zip(rr).zip(mr) {
                if m > 0.0 && r.iter().all(|v| v.is_finite()) {
                    let m = m.min(1.0);
                    for ch in 0..3 {
                        px[ch] *= 1.0 + m * (r[ch] - 1.0);
                    }
                }
            }
        });
    Ok(())
}
