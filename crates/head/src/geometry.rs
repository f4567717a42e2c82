//! Normals for every pixel of the head (issue 13, item 2): the face mesh where it is, and around
//! it a surface inflated from the person matte, for the ratio image I'(p) = I(p)·E'(n_p)/E(n_p)
//! of the paper's eq. 8 and 13 applied over the whole head, not only the face mask.
//!
//! Per face, over a window of the photo (the head: forehead, hair, ears and neck down to a little
//! under the chin; or, on request, every matte pixel nearer this face than any other):
//!
//! 1. **Inflation.** On a coarse grid (≤ [`GeometryOptions::grid`]² cells over the window) the
//!    matte's region Ω (matte ≥ ½, plus the mesh) is inflated: g solves Δg = −1 in Ω, g = 0 on the
//!    silhouette (placed between cell centres where the matte crosses ½), zero flux where the
//!    window cuts the person (the neck below, the photo's edges). The height above the silhouette
//!    is h = l + s·√g: for an ellipse-shaped Ω, g is exactly the squared height of an ellipsoid
//!    (Δ(z²) is constant on any ellipsoid z² = c²(1 − x²/a² − y²/b²)), so √g turns toward the
//!    image plane at the silhouette (n_z → 0) with the right profile. The offset l and the depth
//!    scale s are fitted to the mesh's depth by least squares.
//! 2. **Continuity with the mesh.** On the mesh's cells the residuals of the slope (the mesh's
//!    normal as a gradient, minus the inflation's) and of the depth are known; they are extended
//!    harmonically over the rest of the head, vanishing at the silhouette. The corrected slope is
//!    continuous across the mesh's border: no crease where the mesh ends.
//! 3. **Full resolution.** The coarse fields (g, ∇g, corrected slope, depth residual) are
//!    interpolated bilinearly at every pixel and the normal evaluated there, so the silhouette
//!    sits where the interpolated g crosses 0; inside the face mask the mesh's own normals are
//!    kept (blended with the extension over the mask's feather only).
//!
//! Alternatives kept for measurement ([`Surface`]): an ellipsoid proxy posed by the matte's
//! moments above the chin and the mesh's depth, and the mean of the two. See
//! docs/notes/head-geometry.md for the measurement on the head scan and why the inflation won.
//!
//! Pure computation: no IO.

mod solve;

use crate::matte::composite::Mixing;
use rayon::prelude::*;
use relight_face::{Face, FaceMaps, Window};
use relight_sh::grid::{blur3, taps as lerp_index};
use relight_sh::simd::smoothstep;
use solve::{solve, Grid};

/// Which pixels a head's maps weigh.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Extent {
    /// Face, forehead, hair, ears and neck down to a little under the chin.
    #[default]
    Head,
    /// Every matte pixel nearer this face than any other (shoulders and clothes too).
    Person,
}

/// The surface used outside the mesh.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Surface {
    /// The matte's region inflated (Δg = −1, h = l + s√g): follows the silhouette exactly.
    #[default]
    Inflation,
    /// An ellipsoid from the matte's second moments above the chin, depth fitted to the mesh.
    Ellipsoid,
    /// The mean of the two squared heights.
    Blend,
}

/// How to build the head geometry.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GeometryOptions {
    /// Head or whole person.
    pub extent: Extent,
    /// The surface outside the mesh.
    pub surface: Surface,
    /// Cells along the window's longer side of the coarse grid.
    pub grid: usize,
    /// Where the head's weight starts to fall below the chin, in face heights (forehead top to
    /// chin).
    pub neck: f32,
    /// Over how many face heights below that the weight falls to 0.
    pub neck_fade: f32,
    /// SOR sweeps on the finest grid (twice as many on each coarser one).
    pub sweeps: usize,
    /// Take the blend weight up toward the person at the ears beside a 468-point face, where the
    /// matte's model is unsure of them (about 0.75 inside the shared photos' ears, 0.4–0.5 at
    /// an ear's top) and an ear would be relit by three quarters: by the matte's smooth local
    /// mean, only beside the face at the ear's height and off the face mesh, never on the
    /// background; the normals are the same either way (docs/notes/head.md, "Session 17").
    pub ears: bool,
}

impl Default for GeometryOptions {
    fn default() -> Self {
        GeometryOptions {
            extent: Extent::Head,
            surface: Surface::Inflation,
            grid: 96,
            neck: 0.25,
            neck_fade: 0.2,
            sweeps: 12,
            ears: true,
        }
    }
}

/// The geometry of one head over a window of the photo (row-major, `window.width ×
/// window.height`).
#[derive(Clone, Debug, Default)]
pub struct HeadMaps {
    /// Where in the photo these maps lie.
    pub window: Window,
    /// Unit normals in the camera frame (x right, y up, z toward the viewer), at every pixel of
    /// the window (meaningful where `weight` > 0; [0, 0, 1] on the background, weight 0).
    pub normals: Vec<[f32; 3]>,
    /// How much of the pixel belongs to this head, in [0, 1]: the matte at the silhouette, 1
    /// inside, falling below the neck (for [`Extent::Head`]); never below the face mask.
    pub weight: Vec<f32>,
    /// Depth in pixels (smaller is closer, the mesh's scale and offset; 0 on the background).
    pub depth: Vec<f32>,
}

/// One face's frame: where its head is.
#[derive(Clone, Copy, Debug)]
struct Frame {
    /// Head centre (image pixels).
    centre: [f32; 2],
    /// Unit vector toward the top of the head (image coordinates, y down).
    up: [f32; 2],
    /// Chin point.
    chin: [f32; 2],
    /// Face height: forehead top to chin.
    len: f32,
}

/// Where an ear is: an ellipse beside the face oval, centred at `c`, with semi-axes `ru` along
/// `u` (away from the face) and `rv` along `v` (toward the top of the head), image pixels.
///
/// The person matte's model is unsure of ears (about 0.75 inside the shared photos' ears, 0.4–0.5
/// at an ear's top, the model's own probability: docs/notes/matte.md), so an ear whose skin is
/// the person in full was relit by three quarters, its top by half. Inside this zone the matte is taken up toward 1 by
/// how much the model sees there on average ([`EarMeans`]: the smooth local mean of the matte,
/// through a smooth step from [`EAR_UNSURE`] to [`EAR_SURE`]), and by the pixel's own matte
/// from [`EAR_FLOOR`] to [`EAR_EDGE`] (the background beside the ear stays where it is), the
/// zone fading out over its outer [`EAR_FADE`] share: what the model finds at all beside the
/// face at the ear's height is the ear. Only the blend weight off the face mesh takes the lift
/// (on the mesh the face's mask decides), after the person's
/// share of the light ([`crate::matte::composite`]), whose slope in the matte would steepen it;
/// the head's silhouette and normals are the matte's as it is (an ear lifted into the
/// inflation's silhouette turned the cheek's edge beside it: the face's relit texture there
/// varied more from pixel to pixel, `tests/albedo_bound.rs` in the relight crate). The local mean, not the pixel's matte, decides how much: the full-resolution matte
/// carries the photo's JPEG blocks at the ear (its guided filter follows the photo's colour), and
/// a steep step of the pixel's own value drew them as square patches.
#[derive(Clone, Copy, Debug)]
struct Ear {
    c: [f32; 2],
    u: [f32; 2],
    v: [f32; 2],
    ru: f32,
    rv: f32,
}

/// MediaPipe landmark ids: forehead top and chin.
const FOREHEAD: usize = 10;
const CHIN: usize = 152;
/// MediaPipe landmark ids: the face oval's widest points, just in front of each ear.
const EAR_SIDES: [usize; 2] = [234, 454];
/// The ear zone, in face heights: its centre's offset from the oval's side point away from the
/// face and up, and its semi-axes across and along the head (measured on obama.jpg's and
/// obama2.jpg's ears, about 0.14 × 0.34 face heights, 0.06–0.1 out from the side point, their
/// centres within 0.04 of its height; the zone a little larger).
const EAR_OUT: f32 = 0.08;
const EAR_UP: f32 = 0.02;
const EAR_HALF_WIDTH: f32 = 0.14;
const EAR_HALF_HEIGHT: f32 = 0.26;
/// The zone's outer share over which the lift fades out.
const EAR_FADE: f32 = 0.3;
/// Local mean matte from which the ear zone is lifted toward the person (see [`Ear`]).
const EAR_UNSURE: f32 = 0.05;
/// Local mean matte from which the ear zone is the person in full.
const EAR_SURE: f32 = 0.3;
/// A pixel's own matte from which its lift grows with it (linearly, in full at [`EAR_EDGE`]):
/// the background beside the ear, its matte a little above 0, stays where it is.
const EAR_FLOOR: f32 = 0.02;
/// See [`EAR_FLOOR`].
const EAR_EDGE: f32 = 0.4;
/// A matte from which a pixel is not lifted: it is nearly the person already.
const EAR_FULL: f32 = 0.995;
/// The local mean's cells, in face heights.
const EAR_CELL: f32 = 1.0 / 32.0;
/// The fewest pixels a side of those cells has.
const EAR_CELL_MIN: usize = 3;
/// How many 3 × 3 means smooth them.
const EAR_BLURS: usize = 3;

/// The smooth local mean of the matte over an ear's zone ([`Ear`]): cells of [`EAR_CELL`]
/// face heights, [`EAR_BLURS`] 3 × 3 means, read bilinearly (per node: the mean, the cell's
/// pixel count; the other two of [`blur3`]'s four values unused).
struct EarMeans {
    zone: Ear,
    /// The zone's bounding box, x0..x1 × y0..y1 (photo pixels).
    x0: usize,
    y0: usize,
    x1: usize,
    y1: usize,
    cs: usize,
    gw: usize,
    gh: usize,
    nodes: Vec<[f32; 4]>,
}

impl EarMeans {
    /// Over the zone's bounding box in a `w × h` matte; `None` when the box is empty.
    fn new(zone: Ear, len: f32, matte: &[f32], w: usize, h: usize) -> Option<EarMeans> {
        let ex = ((zone.ru * zone.u[0]).powi(2) + (zone.rv * zone.v[0]).powi(2)).sqrt();
        let ey = ((zone.ru * zone.u[1]).powi(2) + (zone.rv * zone.v[1]).powi(2)).sqrt();
        let clip = |v: f32, n: usize| (v.max(0.0) as usize).min(n);
        let (x0, x1) = (clip(zone.c[0] - ex, w), clip(zone.c[0] + ex + 1.0, w));
        let (y0, y1) = (clip(zone.c[1] - ey, h), clip(zone.c[1] + ey + 1.0, h));
        if x0 >= x1 || y0 >= y1 || matte.len() != w * h {
            return None;
        }
        let cs = ((EAR_CELL * len).round() as usize).max(EAR_CELL_MIN);
        let (gw, gh) = ((x1 - x0).div_ceil(cs), (y1 - y0).div_ceil(cs));
        let mut cells = vec![[0.0f32; 4]; gw * gh];
        for y in y0..y1 {
            for (x, &a) in (x0..x1).zip(&matte[y * w + x0..y * w + x1]) {
                let c = &mut cells[((y - y0) / cs) * gw + (x - x0) / cs];
                c[0] += a;
                c[1] += 1.0;
            }
        }
        for c in &mut cells {
            c[0] /= c[1].max(1.0);
        }
        for _ in 0..EAR_BLURS {
            cells = blur3(&cells, gw, gh);
        }
        Some(EarMeans {
            zone,
            x0,
            y0,
            x1,
            y1,
            cs,
            gw,
            gh,
            nodes: cells,
        })
    }

    /// How much of the way to 1 the matte `a` at pixel (x, y) (centre (fx, fy)) is taken up
    /// as the ear's ([`Ear`]), in [0, 1].
    fn lift(&self, x: usize, y: usize, fx: f32, fy: f32, a: f32) -> f32 {
        if x < self.x0 || x >= self.x1 || y < self.y0 || y >= self.y1 {
            return 0.0;
        }
        let z = self.zone.within(fx, fy);
        if z <= 0.0 {
            return 0.0;
        }
        let (gx0, gx1, tx) = lerp_index(x - self.x0, self.cs, self.gw);
        let (gy0, gy1, ty) = lerp_index(y - self.y0, self.cs, self.gh);
        let at = |gx: usize, gy: usize| self.nodes[gy * self.gw + gx][0];
        let top = at(gx0, gy0) + tx * (at(gx1, gy0) - at(gx0, gy0));
        let bottom = at(gx0, gy1) + tx * (at(gx1, gy1) - at(gx0, gy1));
        let mean = top + ty * (bottom - top);
        z * smoothstep(EAR_UNSURE, EAR_SURE, mean)
            * ((a - EAR_FLOOR) / (EAR_EDGE - EAR_FLOOR)).clamp(0.0, 1.0)
    }
}

impl Ear {
    /// How much (x, y) is in the zone: 1 inside, 0 outside, a smooth step over the rim.
    fn within(&self, x: f32, y: f32) -> f32 {
        let d = [x - self.c[0], y - self.c[1]];
        let a = (d[0] * self.u[0] + d[1] * self.u[1]) / self.ru;
        let b = (d[0] * self.v[0] + d[1] * self.v[1]) / self.rv;
        let r2 = a * a + b * b;
        if r2 >= 1.0 {
            0.0
        } else if r2 <= (1.0 - EAR_FADE) * (1.0 - EAR_FADE) {
            1.0
        } else {
            1.0 - smoothstep(1.0 - EAR_FADE, 1.0, r2.sqrt())
        }
    }
}

/// The ears' zones of a 468-point face in its frame `fr` (its centre on the face's centre line).
fn ears(face: &Face, fr: &Frame) -> [Option<Ear>; 2] {
    let (mid, up, len) = (fr.centre, fr.up, fr.len);
    if face.landmarks.len() != 468 {
        return [None, None];
    }
    EAR_SIDES.map(|id| {
        let p = face.landmarks[id];
        if !(p[0].is_finite() && p[1].is_finite()) {
            return None;
        }
        // Away from the face: across the up axis, toward the side point's side.
        let side = [-up[1], up[0]];
        let off = (p[0] - mid[0]) * side[0] + (p[1] - mid[1]) * side[1];
        let u = if off >= 0.0 {
            side
        } else {
            [-side[0], -side[1]]
        };
        Some(Ear {
            c: [
                p[0] + len * (EAR_OUT * u[0] + EAR_UP * up[0]),
                p[1] + len * (EAR_OUT * u[1] + EAR_UP * up[1]),
            ],
            u,
            v: up,
            ru: EAR_HALF_WIDTH * len,
            rv: EAR_HALF_HEIGHT * len,
        })
    })
}

fn frame(face: &Face) -> Option<Frame> {
    let (top, chin) = if face.landmarks.len() == 468 {
        let (t, c) = (face.landmarks[FOREHEAD], face.landmarks[CHIN]);
        ([t[0], t[1]], [c[0], c[1]])
    } else {
        let b = face.bbox;
        ([b[0] + b[2] / 2.0, b[1]], [b[0] + b[2] / 2.0, b[1] + b[3]])
    };
    let d = [top[0] - chin[0], top[1] - chin[1]];
    let len = (d[0] * d[0] + d[1] * d[1]).sqrt();
    if !len.is_finite() || len < 2.0 || !chin.iter().all(|v| v.is_finite()) {
        return None;
    }
    let up = [d[0] / len, d[1] / len];
    let mid = [(top[0] + chin[0]) / 2.0, (top[1] + chin[1]) / 2.0];
    Some(Frame {
        centre: [mid[0] + 0.2 * len * up[0], mid[1] + 0.2 * len * up[1]],
        up,
        chin,
        len,
    })
}

/// Index of the nearest frame to (x, y), distances in face heights.
fn nearest(frames: &[Option<Frame>], x: f32, y: f32) -> usize {
    let mut best = (usize::MAX, f32::INFINITY);
    for (i, f) in frames.iter().enumerate() {
        if let Some(f) = f {
            let (dx, dy) = (x - f.centre[0], y - f.centre[1]);
            let d = (dx * dx + dy * dy) / (f.len * f.len);
            if d < best.1 {
                best = (i, d);
            }
        }
    }
    best.0
}

/// The head's weight below the chin: 1 above `neck`, 0 below `neck + fade` (face heights).
fn neck_factor(f: &Frame, opts: &GeometryOptions, x: f32, y: f32) -> f32 {
    neck_fade(
        f,
        opts,
        (x - f.chin[0]) * f.up[0] + (y - f.chin[1]) * f.up[1],
    )
}

/// [`neck_factor`] from the pixel's offset from the chin along the face's up axis, in pixels
/// (the full-resolution pass adds a column's and a row's term of it).
#[inline(always)]
fn neck_fade(f: &Frame, opts: &GeometryOptions, along_up: f32) -> f32 {
    let t = -along_up / f.len;
    1.0 - smoothstep(opts.neck, opts.neck + opts.neck_fade.max(1e-3), t)
}

/// The geometry of every head: one [`HeadMaps`] per entry of `faces` (same order), each face with
/// its rasterized maps ([`relight_face::raster::rasterize`]). `matte` is the person matte at the
/// photo's full resolution (`width × height`, soft alpha in [0, 1]); an empty matte (or one of
/// the wrong size) gives heads that are the face masks only, with normals still unit
/// everywhere. Overlapping heads are split by the nearest face (distances in face heights). A
/// face without usable landmarks or box gives empty maps. The weight outside the face mask is
/// the matte; [`head_geometry_in_photo`] makes it the person's share of each pixel's light.
pub fn head_geometry(
    width: u32,
    height: u32,
    matte: &[f32],
    faces: &[(&Face, &FaceMaps)],
    opts: &GeometryOptions,
) -> Vec<HeadMaps> {
    head_geometry_in_photo(width, height, matte, &[], faces, opts)
}

/// [`head_geometry`] with the photo's linear pixels (`width × height`, row-major; empty or of the
/// wrong size: none), from which a pixel the matte says is partly the person weighs the
/// person's share of its light ([`crate::matte::composite`]), not the matte, so that the ratio
/// relights the person and not the background behind a hair strand or an ear's rim.
pub fn head_geometry_in_photo(
    width: u32,
    height: u32,
    matte: &[f32],
    linear: &[[f32; 3]],
    faces: &[(&Face, &FaceMaps)],
    opts: &GeometryOptions,
) -> Vec<HeadMaps> {
    let (w, h) = (width as usize, height as usize);
    let matte = if matte.len() == w * h { matte } else { &[] };
    let linear = if linear.len() == w * h && !matte.is_empty() {
        linear
    } else {
        &[]
    };
    let frames: Vec<Option<Frame>> = faces.iter().map(|(f, _)| frame(f)).collect();
    let person_boxes = if opts.extent == Extent::Person && !matte.is_empty() {
        person_boxes(w, h, matte, &frames)
    } else {
        vec![None; faces.len()]
    };
    (0..faces.len())
        .map(|i| {
            let Some(fr) = frames[i] else {
                return HeadMaps::default();
            };
            let ctx = Ctx {
                w,
                h,
                matte,
                linear,
                frames: &frames,
                me: i,
                fr,
                maps: faces[i].1,
                opts,
                ears: if opts.ears {
                    ears(faces[i].0, &fr)
                        .map(|e| e.and_then(|e| EarMeans::new(e, fr.len, matte, w, h)))
                } else {
                    [None, None]
                },
            };
            let win = match opts.extent {
                Extent::Head => ctx.head_window(),
                Extent::Person => ctx.union_mesh(person_boxes[i]),
            };
            match win {
                Some(win) => ctx.build(win),
                None => HeadMaps::default(),
            }
        })
        .collect()
}

/// Where [`head_geometry`] reads the matte: per face, the bounding box of the box its head is
/// looked for in and the mesh's window; `None` when it reads all of it ([`Extent::Person`]). The matte is needed only
/// there ([`crate::matte::Matting::matte_within`]).
pub fn matte_windows(
    width: u32,
    height: u32,
    faces: &[(&Face, &FaceMaps)],
    opts: &GeometryOptions,
) -> Option<Vec<Window>> {
    if opts.extent == Extent::Person {
        return None;
    }
    let (w, h) = (width as usize, height as usize);
    let mut wins = Vec::with_capacity(faces.len());
    for (face, maps) in faces {
        // The head's window is the bounding box of a part of this box and the mesh's window.
        let mw = maps.window;
        let mut b = [
            mw.x0 as usize,
            mw.y0 as usize,
            (mw.x0 + mw.width) as usize,
            (mw.y0 + mw.height) as usize,
        ];
        if let Some(fr) = frame(face) {
            let s = search_box(&fr, w, h);
            b = if mw.width == 0 || mw.height == 0 {
                s
            } else {
                [
                    b[0].min(s[0]),
                    b[1].min(s[1]),
                    b[2].max(s[2]),
                    b[3].max(s[3]),
                ]
            };
        }
        let (x1, y1) = (b[2].min(w), b[3].min(h));
        if x1 > b[0] && y1 > b[1] {
            wins.push(Window {
                x0: b[0] as u32,
                y0: b[1] as u32,
                width: (x1 - b[0]) as u32,
                height: (y1 - b[1]) as u32,
            });
        }
    }
    Some(wins)
}

/// The box [x0, y0, x1, y1) a head is looked for in: 2.4 face heights around its centre,
/// inside the photo.
fn search_box(f: &Frame, w: usize, h: usize) -> [usize; 4] {
    let half = 1.2 * f.len;
    let x0 = ((f.centre[0] - half).floor().max(0.0) as usize).min(w);
    let y0 = ((f.centre[1] - half).floor().max(0.0) as usize).min(h);
    let x1 = ((f.centre[0] + half).ceil().max(0.0) as usize).min(w);
    let y1 = ((f.centre[1] + half).ceil().max(0.0) as usize).min(h);
    [x0, y0, x1, y1]
}

/// The side, in face heights, of the largest hole in the head's silhouette that is filled
/// ([`fill_holes`]): its area as a square.
const HOLE: f32 = 0.15;

/// Makes active the inactive cells of a `gw × gh` grid that no path of inactive cells
/// (4-connected) joins to the grid's border, in groups of at most `max_cells`: the small holes.
fn fill_holes(active: &mut [bool], gw: usize, gh: usize, max_cells: usize) {
    let mut seen = vec![false; active.len()];
    let (mut stack, mut group) = (Vec::new(), Vec::new());
    for start in 0..active.len() {
        if active[start] || seen[start] {
            continue;
        }
        // One group of inactive cells, and whether it reaches the border.
        group.clear();
        let mut border = false;
        seen[start] = true;
        stack.push(start);
        while let Some(c) = stack.pop() {
            group.push(c);
            let (x, y) = (c % gw, c / gw);
            border |= x == 0 || y == 0 || x + 1 == gw || y + 1 == gh;
            let nb = [
                (x > 0).then(|| c - 1),
                (x + 1 < gw).then(|| c + 1),
                (y > 0).then(|| c - gw),
                (y + 1 < gh).then(|| c + gw),
            ];
            for j in nb.into_iter().flatten() {
                if !active[j] && !seen[j] {
                    seen[j] = true;
                    stack.push(j);
                }
            }
        }
        if !border && group.len() <= max_cells {
            for &c in &group {
                active[c] = true;
            }
        }
    }
}

/// Over how many face heights the head's weight falls to 0 toward an edge of its search box
/// that lies inside the photo ([`box_taper`]).
const BOX_FADE: f32 = 0.15;

/// The head's weight along one axis of its search box `[lo, hi)` at pixel centre `v`: 0 at an
/// edge of the box inside the photo (`0 < lo`, `hi < n`), rising to 1 over `fade` pixels
/// (smooth); 1 at an edge that is the photo's. A matte that reaches past the box — a curtain
/// the model half takes for the person, a wide hat's brim — then fades out before the box
/// instead of ending in a straight line where the head's window ends (kodim04.png at yaw −55: a
/// lilac rectangle on the curtain with a vertical left edge).
fn box_taper(lo: usize, hi: usize, n: usize, fade: f32, v: f32) -> f32 {
    let fade = fade.max(1.0);
    let mut t = 1.0;
    if lo > 0 {
        t *= smoothstep(lo as f32, lo as f32 + fade, v);
    }
    if hi < n {
        t *= 1.0 - smoothstep(hi as f32 - fade, hi as f32, v);
    }
    t
}

/// Per face, the bounding box [x0, y0, x1, y1) of the matte pixels nearest it.
fn person_boxes(
    w: usize,
    h: usize,
    matte: &[f32],
    frames: &[Option<Frame>],
) -> Vec<Option<[usize; 4]>> {
    let mut boxes: Vec<Option<[usize; 4]>> = vec![None; frames.len()];
    let many = frames.iter().flatten().count() > 1;
    let only = frames.iter().position(|f| f.is_some());
    for y in 0..h {
        let row = &matte[y * w..(y + 1) * w];
        for (x, &a) in row.iter().enumerate() {
            if a <= ALPHA_MIN {
                continue;
            }
            let k = if many {
                nearest(frames, x as f32 + 0.5, y as f32 + 0.5)
            } else {
                match only {
                    Some(k) => k,
                    None => return boxes,
                }
            };
            let b = boxes[k].get_or_insert([x, y, x + 1, y + 1]);
            b[0] = b[0].min(x);
            b[1] = b[1].min(y);
            b[2] = b[2].max(x + 1);
            b[3] = b[3].max(y + 1);
        }
    }
    boxes
}

/// Matte values at or below this are background.
const ALPHA_MIN: f32 = 1.0 / 255.0;
/// Matte value from which the face mesh's mask is kept whole (below it, it fades with the matte).
const MATTE_CONFIDENT: f32 = 0.5;
/// Mean matte over the mesh's cells below which the matte is taken to have missed the face.
const MATTE_ON_FACE: f32 = 0.5;

struct Ctx<'a> {
    w: usize,
    h: usize,
    matte: &'a [f32],
    /// The photo's linear pixels, or empty.
    linear: &'a [[f32; 3]],
    frames: &'a [Option<Frame>],
    me: usize,
    fr: Frame,
    maps: &'a FaceMaps,
    opts: &'a GeometryOptions,
    /// The matte's local mean over each ear's zone ([`Ear`]).
    ears: [Option<EarMeans>; 2],
}

/// Coarse-grid fields per node.
#[derive(Clone, Copy, Default)]
struct Node {
    g: f32,
    gx: f32,
    gy: f32,
    ax: f32,
    ay: f32,
    d: f32,
}

impl Ctx<'_> {
    fn many(&self) -> bool {
        self.frames.iter().flatten().count() > 1
    }

    /// How much of the way to 1 an ear's matte `a` at (x, y) is taken ([`Ear`]), in [0, 1]: 0
    /// away from the ears.
    fn ear_lift(&self, x: usize, y: usize, a: f32) -> f32 {
        // Nearly certain pixels are left as they are (a lift of at most 1 − EAR_FULL).
        if a <= EAR_FLOOR || a >= EAR_FULL {
            return 0.0;
        }
        let (fx, fy) = (x as f32 + 0.5, y as f32 + 0.5);
        self.ears
            .iter()
            .flatten()
            .map(|e| e.lift(x, y, fx, fy, a))
            .fold(0.0, f32::max)
    }

    /// The matte at (x, y) as this face's: 0 where another face is nearer.
    fn alpha(&self, x: usize, y: usize, many: bool) -> f32 {
        if self.matte.is_empty() {
            return 0.0;
        }
        let a = self.matte[y * self.w + x];
        if a <= ALPHA_MIN {
            return 0.0;
        }
        if many && nearest(self.frames, x as f32 + 0.5, y as f32 + 0.5) != self.me {
            return 0.0;
        }
        a
    }

    /// The head's window: the matte pixels of this head inside a box of 2.4 face heights around
    /// the head centre ([`search_box`]), above the neck's cut, with the mesh's window.
    fn head_window(&self) -> Option<Window> {
        let f = &self.fr;
        let [x0, y0, x1, y1] = search_box(f, self.w, self.h);
        let many = self.many();
        let mut b: Option<[usize; 4]> = None;
        if !self.matte.is_empty() {
            let of_head = |x: usize, y: usize| {
                self.alpha(x, y, many) > 0.0
                    && neck_factor(f, self.opts, x as f32 + 0.5, y as f32 + 0.5) > 0.0
            };
            for y in y0..y1 {
                // Only the row's first and last pixel of the head can widen the box.
                let Some(l) = (x0..x1).find(|&x| of_head(x, y)) else {
                    continue;
                };
                let r = (l..x1).rev().find(|&x| of_head(x, y)).unwrap_or(l);
                let b = b.get_or_insert([l, y, r + 1, y + 1]);
                b[0] = b[0].min(l);
                b[1] = b[1].min(y);
                b[2] = b[2].max(r + 1);
                b[3] = b[3].max(y + 1);
            }
        }
        self.union_mesh(b)
    }

    /// `b` with the mesh's window, as a window.
    fn union_mesh(&self, b: Option<[usize; 4]>) -> Option<Window> {
        let mw = self.maps.window;
        let m =
            (mw.width > 0 && mw.height > 0 && self.maps.normals.len() == mw_len(&mw)).then(|| {
                [
                    mw.x0 as usize,
                    mw.y0 as usize,
                    (mw.x0 + mw.width) as usize,
                    (mw.y0 + mw.height) as usize,
                ]
            });
        let r = match (b, m) {
            (Some(a), Some(m)) => [
                a[0].min(m[0]),
                a[1].min(m[1]),
                a[2].max(m[2]),
                a[3].max(m[3]),
            ],
            (Some(a), None) | (None, Some(a)) => a,
            (None, None) => return None,
        };
        let r = [r[0], r[1], r[2].min(self.w), r[3].min(self.h)];
        (r[2] > r[0] && r[3] > r[1]).then_some(Window {
            x0: r[0] as u32,
            y0: r[1] as u32,
            width: (r[2] - r[0]) as u32,
            height: (r[3] - r[1]) as u32,
        })
    }

    /// The mesh's maps at photo pixel (x, y): (normal, depth, mask), if the mesh covers it.
    #[inline]
    fn mesh_at(&self, x: usize, y: usize) -> Option<([f32; 3], f32, f32)> {
        let mw = self.maps.window;
        let (mx, my) = (
            x.wrapping_sub(mw.x0 as usize),
            y.wrapping_sub(mw.y0 as usize),
        );
        if mx >= mw.width as usize || my >= mw.height as usize {
            return None;
        }
        let i = my * mw.width as usize + mx;
        let n = *self.maps.normals.get(i)?;
        if n == [0.0; 3] {
            return None;
        }
        Some((
            n,
            self.maps.depth.get(i).copied().unwrap_or(0.0),
            self.maps.mask.get(i).copied().unwrap_or(0.0),
        ))
    }

    fn build(&self, win: Window) -> HeadMaps {
        let opts = self.opts;
        let (ww, wh) = (win.width as usize, win.height as usize);
        let (ox, oy) = (win.x0 as usize, win.y0 as usize);
        let cs = ww.max(wh).div_ceil(opts.grid.max(4)).max(1);
        let (gw, gh) = (ww.div_ceil(cs), wh.div_ceil(cs));
        let nc = gw * gh;
        let many = self.many();
        let mesh_ok = self.maps.normals.len() == mw_len(&self.maps.window);

        // 1. Coarse cells: mean matte, mesh coverage, mean mesh normal and depth.
        let mut alpha = vec![0.0f32; nc];
        let mut count = vec![0u32; nc];
        let mut mcount = vec![0u32; nc];
        let mut mnormal = vec![[0.0f32; 3]; nc];
        let mut mdepth = vec![0.0f32; nc];
        for y in 0..wh {
            let cy = y / cs;
            let py = oy + y;
            let (crow, arow) = (
                &mut count[cy * gw..(cy + 1) * gw],
                &mut alpha[cy * gw..(cy + 1) * gw],
            );
            for (x, (cnt, a)) in (0..ww)
                .step_by(cs)
                .zip(crow.iter_mut().zip(arow.iter_mut()))
            {
                let x1 = (x + cs).min(ww);
                *cnt += (x1 - x) as u32;
                if !self.matte.is_empty() {
                    *a += (ox + x..ox + x1)
                        .map(|px| self.alpha(px, py, many))
                        .sum::<f32>();
                }
            }
        }
        if mesh_ok {
            // The mesh's cells: only its window's pixels can be on it.
            let mw = self.maps.window;
            let (mx0, my0) = (mw.x0 as usize, mw.y0 as usize);
            let (mx1, my1) = (mx0 + mw.width as usize, my0 + mw.height as usize);
            let (px0, px1) = (mx0.max(ox), mx1.min(ox + ww));
            for py in my0.max(oy)..my1.min(oy + wh) {
                let cy = (py - oy) / cs;
                // A cell's columns at a time (no division per pixel).
                let mut px = px0;
                while px < px1 {
                    let cx = (px - ox) / cs;
                    let end = (ox + (cx + 1) * cs).min(px1);
                    let c = cy * gw + cx;
                    for px in px..end {
                        if let Some((n, d, _)) = self.mesh_at(px, py) {
                            mcount[c] += 1;
                            for k in 0..3 {
                                mnormal[c][k] += n[k];
                            }
                            mdepth[c] += d;
                        }
                    }
                    px = end;
                }
            }
        }
        // Does the matte cover the face? (The mean matte over the cells the mesh covers.)
        let (mut on_face, mut face_cells) = (0.0f32, 0usize);
        for c in 0..nc {
            if mcount[c] as f32 >= 0.9 * count[c].max(1) as f32 {
                on_face += alpha[c] / count[c].max(1) as f32;
                face_cells += 1;
            }
        }
        let matte_covers_face = face_cells == 0 || on_face >= MATTE_ON_FACE * face_cells as f32;
        let mut active = vec![false; nc];
        let mut mesh = vec![false; nc];
        for c in 0..nc {
            let n = count[c].max(1) as f32;
            alpha[c] /= n;
            let cover = mcount[c] as f32 / n;
            // The mesh is part of the head whatever the matte says.
            alpha[c] = alpha[c].max(cover);
            active[c] = alpha[c] >= 0.5;
            mesh[c] = cover >= 0.9;
            if mcount[c] > 0 {
                mdepth[c] /= mcount[c] as f32;
            }
        }
        // A hole of a few cells in the silhouette is the matte's noise, not the background seen
        // through the person: inflated around, it was a pit whose slopes turned the normals
        // full circle (kodim04.png at yaw −55: one cell of the curtain at 0.48 among cells at
        // 0.5–0.65, a patch of it split into a light and a dark half).
        let hole = HOLE * self.fr.len / cs as f32;
        fill_holes(&mut active, gw, gh, (hole * hole).ceil() as usize);

        // Silhouette fractions θ for the finest level.
        let theta: Vec<[f32; 4]> = (0..nc)
            .map(|c| {
                let (x, y) = (c % gw, c / gw);
                let nb = [
                    (x > 0).then(|| c - 1),
                    (x + 1 < gw).then(|| c + 1),
                    (y > 0).then(|| c - gw),
                    (y + 1 < gh).then(|| c + gw),
                ];
                nb.map(|j| match j {
                    Some(j) if active[c] && !active[j] => {
                        let (a, b) = (alpha[c], alpha[j]);
                        if a > b {
                            ((a - 0.5) / (a - b)).clamp(0.1, 1.0)
                        } else {
                            1.0
                        }
                    }
                    _ => 1.0,
                })
            })
            .collect();

        // 2. Inflation: Δg = −1 (pixel units) on the active cells.
        let inactive: Vec<bool> = active.iter().map(|a| !a).collect();
        let mut gs = vec![[0.0f32; 1]; nc];
        solve(
            &Grid {
                w: gw,
                h: gh,
                fixed: &inactive,
                theta: Some(&theta),
            },
            &mut gs,
            -((cs * cs) as f32),
            opts.sweeps,
        );
        let mut g: Vec<f32> = gs.iter().map(|v| v[0]).collect();
        // Past the silhouette g goes on linearly below 0, crossing 0 where the matte crosses ½.
        let mut ext = vec![0.0f32; nc];
        let mut next = vec![0u8; nc];
        let mut deepest = 0.0f32;
        for c in 0..nc {
            if !active[c] {
                continue;
            }
            let (x, y) = (c % gw, c / gw);
            let nb = [
                (x > 0).then(|| c - 1),
                (x + 1 < gw).then(|| c + 1),
                (y > 0).then(|| c - gw),
                (y + 1 < gh).then(|| c + gw),
            ];
            for (k, j) in nb.iter().enumerate() {
                if let Some(j) = *j {
                    if !active[j] {
                        let t = theta[c][k];
                        let v = -g[c] * (1.0 - t) / t;
                        ext[j] += v;
                        next[j] += 1;
                    }
                }
            }
        }
        for c in 0..nc {
            if next[c] > 0 {
                g[c] = ext[c] / f32::from(next[c]);
                deepest = deepest.min(g[c]);
            }
        }
        let far = 2.0 * deepest.min(-((cs * cs) as f32));
        // Beyond that ring g goes on harmonically (Δg = 0) down to `far` on the window's border:
        // smooth and sloped everywhere, so the edge-on normals of the matte's unsure pixels past
        // the silhouette (a curtain the model half takes for the person) turn smoothly. A plateau
        // at `far` had no slope there, and its pixels took the radial fallback of `surface` beside
        // cells that had one: square blocks of another light in the relit photo.
        let mut outer = vec![false; nc];
        for c in 0..nc {
            if !active[c] && next[c] == 0 {
                g[c] = far;
                let (x, y) = (c % gw, c / gw);
                outer[c] = x > 0 && y > 0 && x + 1 < gw && y + 1 < gh;
            }
        }
        if outer.iter().any(|&o| o) {
            let keep: Vec<bool> = outer.iter().map(|o| !o).collect();
            let mut gu: Vec<[f32; 1]> = g.iter().map(|&v| [v]).collect();
            solve(
                &Grid {
                    w: gw,
                    h: gh,
                    fixed: &keep,
                    theta: None,
                },
                &mut gu,
                0.0,
                opts.sweeps,
            );
            for (v, u) in g.iter_mut().zip(&gu) {
                *v = u[0];
            }
        }

        // The ellipsoid proxy: moments of the active cells above the chin.
        let ell = self.ellipsoid(&alpha, &active, gw, gh, cs, ox, oy);
        let gsel: Vec<f32> = match (opts.surface, ell) {
            (Surface::Inflation, _) | (_, None) => g.clone(),
            (Surface::Ellipsoid, Some(e)) => e,
            (Surface::Blend, Some(e)) => g.iter().zip(&e).map(|(a, b)| 0.5 * (a + b)).collect(),
        };
        // ∇g by central differences.
        let grad = |f: &[f32], c: usize| -> (f32, f32) {
            let (x, y) = (c % gw, c / gw);
            let d = |a: usize, b: usize, n: usize| (f[b] - f[a]) / (n as f32 * cs as f32);
            let gx = match (x > 0, x + 1 < gw) {
                (true, true) => d(c - 1, c + 1, 2),
                (true, false) => d(c - 1, c, 1),
                (false, true) => d(c, c + 1, 1),
                _ => 0.0,
            };
            let gy = match (y > 0, y + 1 < gh) {
                (true, true) => d(c - gw, c + gw, 2),
                (true, false) => d(c - gw, c, 1),
                (false, true) => d(c, c + gw, 1),
                _ => 0.0,
            };
            (gx, gy)
        };
        let ggrad: Vec<(f32, f32)> = (0..nc).map(|c| grad(&gsel, c)).collect();

        // 3. Depth scale and offset from the mesh: −depth ≈ l + s·√g.
        let (l, s) = fit(&mesh, &mdepth, &gsel);

        // 4. Residuals on the mesh's cells, extended harmonically.
        let mut res = vec![[0.0f32; 3]; nc];
        let mut fixed = inactive.clone();
        let floor = 0.5 * cs as f32;
        for c in 0..nc {
            if !(mesh[c] && active[c]) {
                continue;
            }
            let n = mnormal[c];
            let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt().max(1e-6);
            let nz = (n[2] / len).max(0.2);
            let (mx, my) = (-(n[0] / len) / nz, (n[1] / len) / nz);
            let sq = gsel[c].max(0.0).sqrt().max(floor);
            let (gx, gy) = ggrad[c];
            let (px, py) = (s * gx / (2.0 * sq), s * gy / (2.0 * sq));
            res[c] = [
                (mx - px).clamp(-3.0, 3.0),
                (my - py).clamp(-3.0, 3.0),
                -mdepth[c] - (l + s * gsel[c].max(0.0).sqrt()),
            ];
            fixed[c] = true;
        }
        solve(
            &Grid {
                w: gw,
                h: gh,
                fixed: &fixed,
                theta: Some(&theta),
            },
            &mut res,
            0.0,
            opts.sweeps,
        );
        let nodes: Vec<Node> = (0..nc)
            .map(|c| Node {
                g: gsel[c],
                gx: ggrad[c].0,
                gy: ggrad[c].1,
                ax: res[c][0],
                ay: res[c][1],
                d: res[c][2],
            })
            .collect();

        // 5. Full resolution, a row at a time in blocks of lanes ([`RowPass`]).
        let n = ww * wh;
        let mut normals = vec![[0.0f32, 0.0, 1.0]; n];
        let mut weight = vec![0.0f32; n];
        let mut depth = vec![0.0f32; n];
        // Per column (padded to whole blocks): the bilinear taps, the pixel centre, the neck's
        // term and the taper toward the search box's sides. The head fades out toward its
        // search box's edges (the whole person has no box).
        let padded = ww.next_multiple_of(LANES);
        let sb = search_box(&self.fr, self.w, self.h);
        let fade = BOX_FADE * self.fr.len;
        let f = &self.fr;
        let cols: Vec<Column> = (0..padded)
            .map(|x| {
                let xf = (ox + x) as f32 + 0.5;
                Column {
                    taps: lerp_index(x.min(ww - 1), cs, gw),
                    off: xf - f.centre[0],
                    neck: (xf - f.chin[0]) * f.up[0],
                    taper: box_taper(sb[0], sb[2], self.w, fade, xf),
                }
            })
            .collect();
        // The person's share of a mixed pixel, from the certain pixels within 1/64 of the window.
        let start = oy * self.w + ox;
        let mixing = (!self.linear.is_empty()).then(|| {
            Mixing::new(
                &self.linear[start..],
                &self.matte[start..],
                self.w,
                ww,
                wh,
                (ww.max(wh) / 64).max(4),
            )
        });
        let pass = FullRes {
            ctx: self,
            win,
            cols: &cols,
            mixing: mixing.as_ref(),
            many,
            mesh_ok,
            matte_covers_face,
            l,
            s,
            // Past the silhouette the normals turn from its outward normal to the radial
            // direction over two cells (`surface`).
            reach: 2.0 * cs as f32,
            box_y: (sb[1], sb[3], fade),
        };
        let arch = pulp::Arch::new();
        normals
            .par_chunks_mut(ww)
            .zip(weight.par_chunks_mut(ww))
            .zip(depth.par_chunks_mut(ww))
            .enumerate()
            .for_each_init(
                || vec![Node::default(); gw],
                |row, (y, ((nrow, wrow), drow))| {
                    // Bilinear: between the two rows of nodes first, then along the row.
                    let (y0, y1, fy) = lerp_index(y, cs, gh);
                    for (gx, r) in row.iter_mut().enumerate() {
                        *r = lerp(&nodes[y0 * gw + gx], &nodes[y1 * gw + gx], fy);
                    }
                    arch.dispatch(RowPass {
                        p: &pass,
                        y,
                        nodes: row,
                        normals: nrow,
                        weight: wrow,
                        depth: drow,
                    });
                },
            );
        HeadMaps {
            window: win,
            normals,
            weight,
            depth,
        }
    }

    /// g of the ellipsoid with the second moments of the head's active cells above the chin
    /// (pixel² units, negative outside its ellipse), or None when there are too few.
    #[allow(clippy::too_many_arguments)]
    fn ellipsoid(
        &self,
        alpha: &[f32],
        active: &[bool],
        gw: usize,
        gh: usize,
        cs: usize,
        ox: usize,
        oy: usize,
    ) -> Option<Vec<f32>> {
        if self.opts.surface == Surface::Inflation {
            return None;
        }
        let f = &self.fr;
        let pos = |c: usize| {
            (
                ox as f64 + ((c % gw) * cs) as f64 + 0.5 * cs as f64,
                oy as f64 + ((c / gw) * cs) as f64 + 0.5 * cs as f64,
            )
        };
        let (mut sw, mut sx, mut sy) = (0.0f64, 0.0f64, 0.0f64);
        let (mut sxx, mut sxy, mut syy) = (0.0f64, 0.0f64, 0.0f64);
        for c in 0..gw * gh {
            if !active[c] {
                continue;
            }
            let (x, y) = pos(c);
            let t = -((x - f.chin[0] as f64) * f.up[0] as f64
                + (y - f.chin[1] as f64) * f.up[1] as f64);
            if t > 0.0 {
                continue;
            }
            let a = f64::from(alpha[c]);
            sw += a;
            sx += a * x;
            sy += a * y;
            sxx += a * x * x;
            sxy += a * x * y;
            syy += a * y * y;
        }
        if sw < 8.0 {
            return None;
        }
        let (mx, my) = (sx / sw, sy / sw);
        let (cxx, cxy, cyy) = (
            4.0 * (sxx / sw - mx * mx),
            4.0 * (sxy / sw - mx * my),
            4.0 * (syy / sw - my * my),
        );
        let det = cxx * cyy - cxy * cxy;
        if det.partial_cmp(&1e-9) != Some(std::cmp::Ordering::Greater) {
            return None;
        }
        let (ixx, ixy, iyy) = (cyy / det, -cxy / det, cxx / det);
        let k = det.sqrt() / 4.0;
        Some(
            (0..gw * gh)
                .map(|c| {
                    let (x, y) = pos(c);
                    let (dx, dy) = (x - mx, y - my);
                    (k * (1.0 - (ixx * dx * dx + 2.0 * ixy * dx * dy + iyy * dy * dy))) as f32
                })
                .collect(),
        )
    }
}

/// Pixels of a row that step 5 of [`Ctx::build`] evaluates together: plain arrays whose loops
/// the compiler vectorizes inside `pulp::Arch::dispatch` ([`RowPass`]).
const LANES: usize = 16;

/// Per column of a head's window: what step 5 of [`Ctx::build`] reads there.
struct Column {
    /// The bilinear taps between the coarse grid's nodes.
    taps: (usize, usize, f32),
    /// The pixel centre's offset from the head's centre.
    off: f32,
    /// The column's term of [`neck_factor`]'s distance along the face's up axis.
    neck: f32,
    /// [`box_taper`] along x.
    taper: f32,
}

/// What step 5 of [`Ctx::build`] needs besides the coarse nodes: one head's constants.
struct FullRes<'a> {
    ctx: &'a Ctx<'a>,
    win: Window,
    /// One per column of the window, padded to whole blocks of [`LANES`].
    cols: &'a [Column],
    mixing: Option<&'a Mixing>,
    many: bool,
    mesh_ok: bool,
    matte_covers_face: bool,
    /// The depth fit −depth ≈ l + s·√g.
    l: f32,
    s: f32,
    reach: f32,
    /// The search box's rows [y0, y1) and the taper's length ([`box_taper`]).
    box_y: (usize, usize, f32),
}

/// One row of step 5 of [`Ctx::build`]: the head's weight, normal and depth at every pixel.
/// Per block of [`LANES`] pixels, the lookups (matte, mesh, an ear's lift) are gathered one by
/// one and the arithmetic (the person's share of mixed pixels, the neck's fade, the inflated
/// surface, the blend with the mesh's feather) runs branch-free across the block, every branch
/// computed and the right one selected, so that it gives the same bits as pixel by pixel.
struct RowPass<'a> {
    p: &'a FullRes<'a>,
    /// The row in the window.
    y: usize,
    /// The coarse nodes interpolated to this row, one per grid column.
    nodes: &'a [Node],
    normals: &'a mut [[f32; 3]],
    weight: &'a mut [f32],
    depth: &'a mut [f32],
}

impl pulp::WithSimd for RowPass<'_> {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        self.run();
    }
}

impl RowPass<'_> {
    #[inline(always)]
    fn run(self) {
        let p = self.p;
        let c = p.ctx;
        let (opts, f) = (c.opts, &c.fr);
        let (ox, oy) = (p.win.x0 as usize, p.win.y0 as usize);
        let ww = p.win.width as usize;
        let (y, py) = (self.y, oy + self.y);
        let yf = py as f32 + 0.5;
        let neck_row = opts.extent == Extent::Head;
        let neck_y = (yf - f.chin[1]) * f.up[1];
        let ty = box_taper(p.box_y.0, p.box_y.1, c.h, p.box_y.2, yf);
        let off_y = yf - f.centre[1];
        let ears = c.ears.iter().flatten().any(|e| (e.y0..e.y1).contains(&py));
        // The mesh's columns on this row, if it has any.
        let mw = c.maps.window;
        let (mx0, my0) = (mw.x0 as usize, mw.y0 as usize);
        let mesh_row = p.mesh_ok && py >= my0 && py < my0 + mw.height as usize;
        let mesh_cols = mx0..mx0 + mw.width as usize;
        for x0 in (0..ww).step_by(LANES) {
            let n = LANES.min(ww - x0);
            let px0 = ox + x0;
            let cols = &p.cols[x0..x0 + LANES];
            // Gathered one by one: the matte as this face's, the mesh's maps, an ear's lift.
            let mut a = [0.0f32; LANES];
            for (i, a) in a.iter_mut().enumerate().take(n) {
                *a = c.alpha(px0 + i, py, p.many);
            }
            let mut has = [false; LANES];
            let (mut mnx, mut mny, mut mnz) = ([0.0f32; LANES], [0.0f32; LANES], [0.0f32; LANES]);
            let (mut md, mut mk) = ([0.0f32; LANES], [0.0f32; LANES]);
            if mesh_row && px0 < mesh_cols.end && px0 + n > mesh_cols.start {
                for i in 0..n {
                    if let Some((m, d, k)) = c.mesh_at(px0 + i, py) {
                        has[i] = true;
                        [mnx[i], mny[i], mnz[i]] = m;
                        md[i] = d;
                        mk[i] = k;
                    }
                }
            }
            // The background is nobody's (weight 0: the normals' default, no surface evaluated).
            if a.iter().all(|&v| v == 0.0) && !has.iter().any(|&h| h) {
                self.normals[x0..x0 + n].fill([0.0, 0.0, 1.0]);
                self.weight[x0..x0 + n].fill(0.0);
                self.depth[x0..x0 + n].fill(0.0);
                continue;
            }
            let mut ear = [0.0f32; LANES];
            if ears {
                for i in 0..n {
                    // Off the face mesh only: the mask is the face's own business.
                    if !has[i] {
                        ear[i] = c.ear_lift(px0 + i, py, a[i]);
                    }
                }
            }
            // The person's share of the pixel's light from the matte (the matte elsewhere).
            let mut share = [0.0f32; LANES];
            let mixed = p.mixing.is_some() && a.iter().any(|&v| v > 0.0 && v < 1.0);
            if let (Some(m), true) = (p.mixing, mixed) {
                let row = &c.linear[py * c.w + px0..];
                if n == LANES {
                    m.shares(x0, y, &a, row, &mut share);
                } else {
                    for i in 0..n {
                        share[i] = m.share(x0 + i, y, a[i], &row[i]);
                    }
                }
            }
            let mut wv = [0.0f32; LANES];
            for i in 0..LANES {
                // The share first, then an ear's lift: taken after the share, whose slope in
                // the matte would steepen it.
                let w = if mixed && a[i] > 0.0 && a[i] < 1.0 {
                    share[i]
                } else {
                    a[i]
                };
                let w = if has[i] { w } else { w + (1.0 - w) * ear[i] };
                let neck = neck_fade(f, opts, cols[i].neck + neck_y);
                wv[i] = if neck_row && w > 0.0 {
                    w * (neck * cols[i].taper * ty)
                } else {
                    w
                };
            }
            // The inflated surface, unless the whole block is the mesh's core.
            let (mut sx, mut sy, mut sz) = ([0.0f32; LANES], [0.0f32; LANES], [0.0f32; LANES]);
            let mut sd = [0.0f32; LANES];
            if (0..n).any(|i| !has[i] || mk[i] < 1.0) {
                for i in 0..LANES {
                    let (t0, t1, fx) = cols[i].taps;
                    let q = lerp(&self.nodes[t0], &self.nodes[t1], fx);
                    ([sx[i], sy[i], sz[i]], sd[i]) =
                        surface(&q, p.l, p.s, [cols[i].off, off_y], p.reach);
                }
            }
            let mut out_n = [[0.0f32; 3]; LANES];
            let (mut out_w, mut out_d) = ([0.0f32; LANES], [0.0f32; LANES]);
            for i in 0..LANES {
                let w = wv[i];
                // The mesh's core is the mesh's.
                let k = mk[i];
                let m = [mnx[i], mny[i], mnz[i]];
                let (nv, dv) = if has[i] && k >= 1.0 {
                    (m, md[i])
                } else if !has[i] && w <= 0.0 {
                    ([0.0, 0.0, 1.0], 0.0)
                } else {
                    ([sx[i], sy[i], sz[i]], sd[i])
                };
                // Over the mask's feather, the mesh blended with the surface.
                let b = [0, 1, 2].map(|j| k * m[j] + (1.0 - k) * nv[j]);
                let bl = (b[0] * b[0] + b[1] * b[1] + b[2] * b[2]).sqrt();
                let feather = has[i] && k > 0.0 && k < 1.0;
                let nv = if feather && bl > 1e-6 {
                    b.map(|v| v / bl)
                } else {
                    nv
                };
                let dv = if feather {
                    k * md[i] + (1.0 - k) * dv
                } else {
                    dv
                };
                // The edge to the background follows the matte: the feather of the mesh's
                // mask (a fitted outline, often a few pixels past the cheek) keeps the face
                // whole where the matte is confident and fades with the matte where it is not,
                // so it never draws its own edge on the background. A matte that misses the
                // face is not trusted. Inside the mask's feather the mesh is the face whatever
                // the matte says (a matte can miss the dark half of a face in a dark room).
                let on_mesh = if p.matte_covers_face && k < 1.0 {
                    w.max(k * (w / MATTE_CONFIDENT).min(1.0))
                } else {
                    w.max(k)
                };
                let w = if has[i] { on_mesh } else { w };
                out_n[i] = nv;
                out_w[i] = w.clamp(0.0, 1.0);
                out_d[i] = dv;
            }
            self.normals[x0..x0 + n].copy_from_slice(&out_n[..n]);
            self.weight[x0..x0 + n].copy_from_slice(&out_w[..n]);
            self.depth[x0..x0 + n].copy_from_slice(&out_d[..n]);
        }
    }
}

fn mw_len(w: &Window) -> usize {
    w.width as usize * w.height as usize
}

/// Least-squares fit of −depth ≈ l + s·√g over the mesh's cells; s = 2 (a sphere) when the mesh
/// gives too little to fit or the fit is implausible.
fn fit(mesh: &[bool], mdepth: &[f32], g: &[f32]) -> (f32, f32) {
    let (mut n, mut sq, mut sh, mut sqq, mut sqh) = (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for c in 0..mesh.len() {
        if !mesh[c] || g[c] <= 0.0 {
            continue;
        }
        let q = f64::from(g[c]).sqrt();
        let hm = -f64::from(mdepth[c]);
        n += 1.0;
        sq += q;
        sh += hm;
        sqq += q * q;
        sqh += q * hm;
    }
    if n < 4.0 {
        return (if n > 0.0 { (sh - 2.0 * sq) / n } else { 0.0 } as f32, 2.0);
    }
    let var = sqq - sq * sq / n;
    let mut s = if var > 1e-9 {
        (sqh - sq * sh / n) / var
    } else {
        2.0
    };
    if !(0.5..=6.0).contains(&s) {
        s = s.clamp(0.5, 6.0);
        if !s.is_finite() {
            s = 2.0;
        }
    }
    let l = (sh - s * sq) / n;
    (l as f32, s as f32)
}

/// The inflated surface's unit normal and depth from the interpolated fields `q` (h = l + s√g
/// plus the extended residuals); `off` is the pixel's offset from the head's centre.
///
/// Past the silhouette (g ≤ 0) the normal lies in the image plane. Its direction there goes from
/// the silhouette's outward normal (−∇g) at the silhouette to the direction away from the head's
/// centre at `reach` pixels past it (the distance estimated as −g / |∇g|), so that it turns
/// smoothly however the slope of g turns (around a saddle of g between the head and a shoulder
/// it turns all the way round within a few pixels: a pinwheel of light in the relit photo).
#[inline(always)]
fn surface(q: &Node, l: f32, s: f32, off: [f32; 2], reach: f32) -> ([f32; 3], f32) {
    // Every branch is computed and the right one selected: the full-resolution pass runs it
    // across a block of pixels ([`RowPass`]).
    let r = q.g.max(0.0).sqrt();
    let t = 2.0 * r;
    let nv = [-(t * q.ax + s * q.gx), t * q.ay + s * q.gy, t];
    let rd = {
        let (dx, dy) = (off[0], -off[1]);
        let d = (dx * dx + dy * dy).sqrt().max(1e-6);
        [dx / d, dy / d]
    };
    let past_silhouette = {
        let gl = (q.gx * q.gx + q.gy * q.gy).sqrt();
        let past = if gl > 1e-12 { -q.g / gl } else { f32::INFINITY };
        let w = smoothstep(0.0, reach.max(1e-3), past);
        let sl = (nv[0] * nv[0] + nv[1] * nv[1]).sqrt();
        let sd = if sl > 1e-20 {
            [nv[0] / sl, nv[1] / sl]
        } else {
            rd
        };
        [
            (1.0 - w) * sd[0] + w * rd[0],
            (1.0 - w) * sd[1] + w * rd[1],
            0.0,
        ]
    };
    let nv = if q.g <= 0.0 { past_silhouette } else { nv };
    let len2 = nv[0] * nv[0] + nv[1] * nv[1] + nv[2] * nv[2];
    let inv = len2.sqrt().recip();
    let nv = if len2 > 1e-20 {
        nv.map(|v| v * inv)
    } else {
        [rd[0], rd[1], 0.0]
    };
    (nv, -(l + s * r + q.d))
}

/// a + t (b − a), field by field.
#[inline(always)]
fn lerp(a: &Node, b: &Node, t: f32) -> Node {
    let m = |u: f32, v: f32| u + t * (v - u);
    Node {
        g: m(a.g, b.g),
        gx: m(a.gx, b.gx),
        gy: m(a.gy, b.gy),
        ax: m(a.ax, b.ax),
        ay: m(a.ay, b.ay),
        d: m(a.d, b.d),
    }
}
