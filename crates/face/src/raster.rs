//! Rasterization of a face mesh into per-pixel normals, depth, a soft mask and region labels.
//!
//! The paper's estimation (eq. 16) and relighting (eq. 8, 13) need at every face pixel v the
//! surface normal n(v) in the camera frame; this module produces it from the 468 landmarks
//! [x, y, z] (image pixels, y down, z away from the camera) and the canonical mesh's 898
//! triangles:
//!
//! - **normals**: per-vertex normals are the area-weighted sums of the triangle normals around
//!   each vertex (in image space a front-facing triangle has n_z < 0), turned into the camera
//!   frame (x right, y up, z toward the viewer: (x, −y, −z)); each pixel gets the barycentric
//!   interpolation of its triangle's vertex normals at the pixel centre (x + ½, y + ½),
//!   renormalized (Phong). Orthographic projection, so screen-space barycentrics are exact.
//! - **depth**: interpolated z, the nearest triangle winning (z-buffer).
//! - **regions**: the canonical triangle's label ([`crate::canonical`]).
//! - **mask**: 1 inside the face, falling smoothly to 0 at the face oval (the mesh's only
//!   boundary): smoothstep over a feather of [`RasterOptions::feather`] × the face size, inward,
//!   times the pixel's coverage (box-filtered distance to the oval, anti-aliasing the edge).
//!
//! The maps cover a [`Window`]: the landmarks' bounding box plus one pixel, clipped to the image.
//! Rows are split into bands rasterized in parallel (rayon); each band has its own z-buffer.

mod output;
mod overlay;

pub use output::{mask_gray, normals_rgb, regions_rgb, REGION_PALETTE};
pub use overlay::draw_overlay;

use crate::canonical::{canonical, NUM_LANDMARKS};
use crate::types::{Face, FaceMaps, Window};
use rayon::prelude::*;

/// How to rasterize.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RasterOptions {
    /// Width of the mask's inward feather as a fraction of the face size (the square root of
    /// the area inside the face oval). 0 gives a hard, anti-aliased edge.
    pub feather: f32,
}

impl Default for RasterOptions {
    fn default() -> Self {
        // About 8 px on a 160-px face, 80 px on a 1600-px one: wide enough to hide the seam of
        // a relit face, narrow enough to keep the cheeks at full weight.
        RasterOptions { feather: 0.05 }
    }
}

/// Rows per parallel band.
const BAND: usize = 32;
/// Tolerance on barycentric coordinates, so a pixel centre on an edge shared by two triangles
/// is never missed by both through rounding.
const BARY_EPS: f32 = 1e-5;

/// Face size in pixels: √(area inside the projected face oval). 0 for malformed landmarks.
pub fn face_size(landmarks: &[[f32; 3]]) -> f32 {
    if landmarks.len() != NUM_LANDMARKS {
        return 0.0;
    }
    let oval = &canonical().contours.face_oval;
    let n = oval.len();
    let area: f64 = (0..n)
        .map(|i| {
            let p = landmarks[oval[i] as usize];
            let q = landmarks[oval[(i + 1) % n] as usize];
            p[0] as f64 * q[1] as f64 - q[0] as f64 * p[1] as f64
        })
        .sum::<f64>()
        * 0.5;
    let s = area.abs().sqrt() as f32;
    if s.is_finite() {
        s
    } else {
        0.0
    }
}

/// Unit per-vertex normals in the camera frame (x right, y up, z toward the viewer), area
/// weighted over the 898 triangles, from landmarks in image space (y down, z away).
pub fn vertex_normals(landmarks: &[[f32; 3]]) -> Vec<[f32; 3]> {
    let mesh = canonical();
    let mut acc = vec![[0.0f32; 3]; landmarks.len()];
    if landmarks.len() != NUM_LANDMARKS {
        return acc;
    }
    for t in &mesh.triangles {
        let [a, b, c] = t.map(|i| landmarks[i as usize]);
        let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
        // |u × v| is twice the area: the sum is area weighted.
        let n = [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ];
        for &i in t {
            for k in 0..3 {
                acc[i as usize][k] += n[k];
            }
        }
    }
    acc.iter()
        .map(|n| {
            // Image space (y down, z away) → camera frame (y up, z toward the viewer).
            let c = [n[0], -n[1], -n[2]];
            let l = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
            if l > 0.0 && l.is_finite() {
                [c[0] / l, c[1] / l, c[2] / l]
            } else {
                [0.0, 0.0, 0.0]
            }
        })
        .collect()
}

/// A triangle ready for scan conversion: barycentric and attribute planes a·x + b·y + c in
/// window coordinates.
struct Tri {
    bary: [[f32; 3]; 3],
    /// z, n_x, n_y, n_z planes.
    attr: [[f32; 3]; 4],
    ymin: f32,
    ymax: f32,
    region: u8,
}

fn setup(p: [[f32; 3]; 3], n: [[f32; 3]; 3], region: u8) -> Option<Tri> {
    let [a, b, c] = p;
    let area2 = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
    if area2.is_nan() || area2.abs() <= 1e-12 {
        return None; // edge-on: covers no pixel centre.
    }
    let inv = 1.0 / area2;
    // λ_i(x, y) for the vertex opposite edge (j, k).
    let plane = |j: [f32; 3], k: [f32; 3]| {
        [
            (j[1] - k[1]) * inv,
            (k[0] - j[0]) * inv,
            (j[0] * k[1] - k[0] * j[1]) * inv,
        ]
    };
    let bary = [plane(b, c), plane(c, a), plane(a, b)];
    let combine = |v: [f32; 3]| {
        let mut r = [0.0; 3];
        for (i, l) in bary.iter().enumerate() {
            for k in 0..3 {
                r[k] += l[k] * v[i];
            }
        }
        r
    };
    let attr = [
        combine([a[2], b[2], c[2]]),
        combine([n[0][0], n[1][0], n[2][0]]),
        combine([n[0][1], n[1][1], n[2][1]]),
        combine([n[0][2], n[1][2], n[2][2]]),
    ];
    Some(Tri {
        bary,
        attr,
        ymin: a[1].min(b[1]).min(c[1]),
        ymax: a[1].max(b[1]).max(c[1]),
        region,
    })
}

/// Pixel columns of row-centre `yc` inside the triangle, clipped to [0, width).
fn span(t: &Tri, yc: f32, width: usize) -> Option<(usize, usize)> {
    let (mut lo, mut hi) = (f32::NEG_INFINITY, f32::INFINITY);
    for l in &t.bary {
        let k = l[1] * yc + l[2];
        // λ(x) = l[0]·x + k ≥ −ε.
        if l[0] > 0.0 {
            lo = lo.max((-BARY_EPS - k) / l[0]);
        } else if l[0] < 0.0 {
            hi = hi.min((-BARY_EPS - k) / l[0]);
        } else if k < -BARY_EPS {
            return None;
        }
    }
    // Pixel i has its centre at i + ½.
    let first = (lo - 0.5).ceil().max(0.0);
    let last = (hi - 0.5).floor().min(width as f32 - 1.0);
    if first.is_nan() || last.is_nan() || first > last {
        return None;
    }
    Some((first as usize, last as usize))
}

/// Rasterizes one face (see the module docs). Faces without exactly 468 finite landmarks, and
/// faces wholly outside the image, give maps over an empty window.
pub fn rasterize(
    face: &Face,
    image_width: u32,
    image_height: u32,
    opts: &RasterOptions,
) -> FaceMaps {
    let lm = &face.landmarks;
    if lm.len() != NUM_LANDMARKS || lm.iter().flatten().any(|v| !v.is_finite()) {
        return FaceMaps::default();
    }
    let (mut minx, mut miny, mut maxx, mut maxy) = (f32::MAX, f32::MAX, f32::MIN, f32::MIN);
    for p in lm {
        minx = minx.min(p[0]);
        maxx = maxx.max(p[0]);
        miny = miny.min(p[1]);
        maxy = maxy.max(p[1]);
    }
    // One pixel of margin holds the anti-aliased edge.
    let clip = |v: f32, hi: u32| v.clamp(0.0, hi as f32) as u32;
    let x0 = clip((minx - 1.0).floor(), image_width);
    let x1 = clip((maxx + 1.0).ceil(), image_width);
    let y0 = clip((miny - 1.0).floor(), image_height);
    let y1 = clip((maxy + 1.0).ceil(), image_height);
    if x1 <= x0 || y1 <= y0 {
        return FaceMaps {
            window: Window {
                x0,
                y0,
                width: 0,
                height: 0,
            },
            ..Default::default()
        };
    }
    let window = Window {
        x0,
        y0,
        width: x1 - x0,
        height: y1 - y0,
    };
    let (w, h) = (window.width as usize, window.height as usize);

    let mesh = canonical();
    let vn = vertex_normals(lm);
    let local: Vec<[f32; 3]> = lm
        .iter()
        .map(|p| [p[0] - x0 as f32, p[1] - y0 as f32, p[2]])
        .collect();
    let tris: Vec<Tri> = mesh
        .triangles
        .iter()
        .zip(&mesh.triangle_region)
        .filter_map(|(t, &r)| {
            setup(
                t.map(|i| local[i as usize]),
                t.map(|i| vn[i as usize]),
                r as u8,
            )
        })
        .collect();

    let nbands = h.div_ceil(BAND);
    let mut bins: Vec<Vec<u32>> = vec![Vec::new(); nbands];
    for (i, t) in tris.iter().enumerate() {
        // Rows whose centres can fall inside [ymin, ymax].
        let r0 = ((t.ymin - 0.5).ceil().max(0.0) as usize).min(h);
        let r1 = ((t.ymax - 0.5).floor().min(h as f32 - 1.0)).max(-1.0);
        if r1 < r0 as f32 {
            continue;
        }
        for bin in bins.iter_mut().take(r1 as usize / BAND + 1).skip(r0 / BAND) {
            bin.push(i as u32);
        }
    }

    let feather = opts.feather.max(0.0) * face_size(lm);
    let oval: Vec<[f32; 2]> = mesh
        .contours
        .face_oval
        .iter()
        .map(|&i| [local[i as usize][0], local[i as usize][1]])
        .collect();

    let n = w * h;
    // Runtime dispatch: the span, normalization and distance loops run 8 lanes wide with AVX2.
    let arch = pulp::Arch::new();
    let mut normals = vec![[0.0f32; 3]; n];
    let mut depth = vec![0.0f32; n];
    let mut mask = vec![0.0f32; n];
    let mut region = vec![0u8; n];
    normals
        .par_chunks_mut(BAND * w)
        .zip(depth.par_chunks_mut(BAND * w))
        .zip(mask.par_chunks_mut(BAND * w))
        .zip(region.par_chunks_mut(BAND * w))
        .enumerate()
        .for_each(|(b, (((nrm, dep), msk), reg))| {
            arch.dispatch(Band {
                b,
                nrm,
                dep,
                msk,
                reg,
                bins: &bins,
                tris: &tris,
                w,
                oval: &oval,
                feather,
            })
        });

    FaceMaps {
        window,
        normals,
        depth,
        mask,
        region,
    }
}

/// One band of rows of [`rasterize`], as a [`pulp::WithSimd`] operation: the whole band is
/// compiled inside pulp's `#[target_feature]` function (everything it calls is inlined).
struct Band<'a> {
    b: usize,
    nrm: &'a mut [[f32; 3]],
    dep: &'a mut [f32],
    msk: &'a mut [f32],
    reg: &'a mut [u8],
    bins: &'a [Vec<u32>],
    tris: &'a [Tri],
    w: usize,
    oval: &'a [[f32; 2]],
    feather: f32,
}

impl pulp::WithSimd for Band<'_> {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let Band {
            b,
            nrm,
            dep,
            msk,
            reg,
            bins,
            tris,
            w,
            oval,
            feather,
        } = self;
        let row0 = b * BAND;
        let rows = nrm.len() / w;
        // Visibility first (depth and triangle per pixel), shading once per pixel after:
        // the inner loop stays two stores long, whatever the overdraw.
        let mut zbuf = vec![f32::INFINITY; rows * w];
        let mut tri = vec![u32::MAX; rows * w];
        for &ti in &bins[b] {
            let t = &tris[ti as usize];
            let ra = ((t.ymin - 0.5).ceil().max(row0 as f32) as usize).max(row0);
            let rb = ((t.ymax - 0.5).floor().min((row0 + rows) as f32 - 1.0)).max(-1.0);
            if rb < ra as f32 {
                continue;
            }
            let zp = t.attr[0];
            for row in ra..=rb as usize {
                let yc = row as f32 + 0.5;
                let Some((c0, c1)) = span(t, yc, w) else {
                    continue;
                };
                let base = (row - row0) * w;
                let k = zp[1] * yc + zp[2];
                let mut xc = c0 as f32 + 0.5;
                for (zb, id) in zbuf[base + c0..=base + c1]
                    .iter_mut()
                    .zip(&mut tri[base + c0..=base + c1])
                {
                    let z = zp[0] * xc + k;
                    if z < *zb {
                        *zb = z;
                        *id = ti;
                    }
                    xc += 1.0;
                }
            }
        }
        for r in 0..rows {
            let yc = (row0 + r) as f32 + 0.5;
            let o = r * w;
            for (c, (((n, d), g), (&z, &id))) in nrm[o..o + w]
                .iter_mut()
                .zip(&mut dep[o..o + w])
                .zip(&mut reg[o..o + w])
                .zip(zbuf[o..o + w].iter().zip(&tri[o..o + w]))
                .enumerate()
            {
                if id == u32::MAX {
                    continue;
                }
                let t = &tris[id as usize];
                let xc = c as f32 + 0.5;
                let at = |p: &[f32; 3]| p[0] * xc + p[1] * yc + p[2];
                *n = [at(&t.attr[1]), at(&t.attr[2]), at(&t.attr[3])];
                *d = z;
                *g = t.region;
            }
            // Renormalize the interpolated normals in a loop of its own: branch-free, so
            // it vectorizes (pixels off the mesh stay [0, 0, 0]).
            for n in &mut nrm[o..o + w] {
                let l2 = n[0] * n[0] + n[1] * n[1] + n[2] * n[2];
                let inv = if l2 > 0.0 { 1.0 / l2.sqrt() } else { 0.0 };
                *n = [n[0] * inv, n[1] * inv, n[2] * inv];
            }
        }
        band_mask(msk, &zbuf, w, row0, oval, feather);
    }
}

/// Fills the mask of one band from its coverage (`zbuf` finite) and the distance to the oval.
#[inline(always)]
fn band_mask(
    mask: &mut [f32],
    zbuf: &[f32],
    w: usize,
    row0: usize,
    oval: &[[f32; 2]],
    feather: f32,
) {
    let rows = mask.len() / w;
    // Distances matter up to the feather (ramp) or half a pixel (coverage).
    let reach = feather.max(0.5) + 1.0;
    // Squared distances to the oval, within reach of it.
    let mut dist = vec![f32::INFINITY; mask.len()];
    let m = oval.len();
    for s in 0..m {
        let (a, b) = (oval[s], oval[(s + 1) % m]);
        let (ylo, yhi) = (a[1].min(b[1]) - reach, a[1].max(b[1]) + reach);
        let ra = ((ylo - 0.5).ceil().max(row0 as f32) as usize).max(row0);
        let rb = (yhi - 0.5).floor().min((row0 + rows) as f32 - 1.0);
        if rb < ra as f32 {
            continue;
        }
        let d = [b[0] - a[0], b[1] - a[1]];
        let len2 = d[0] * d[0] + d[1] * d[1];
        let inv_len2 = if len2 > 0.0 { 1.0 / len2 } else { 0.0 };
        for row in ra..=rb as usize {
            let yc = row as f32 + 0.5;
            let Some((lo, hi)) = capsule_row(a, b, reach, yc) else {
                continue;
            };
            let c0 = (lo - 0.5).ceil().max(0.0) as usize;
            let c1 = (hi - 0.5).floor().min(w as f32 - 1.0);
            if c1 < c0 as f32 {
                continue;
            }
            let base = (row - row0) * w;
            let mut px = c0 as f32 + 0.5 - a[0];
            let py = yc - a[1];
            for (slot, &z) in dist[base + c0..=base + c1 as usize]
                .iter_mut()
                .zip(&zbuf[base + c0..=base + c1 as usize])
            {
                // With a feather, pixels off the mesh are 0 whatever their distance.
                if feather > 0.0 && !z.is_finite() {
                    px += 1.0;
                    continue;
                }
                let t = ((px * d[0] + py * d[1]) * inv_len2).clamp(0.0, 1.0);
                let (ex, ey) = (px - t * d[0], py - t * d[1]);
                let e2 = ex * ex + ey * ey;
                if e2 < *slot {
                    *slot = e2;
                }
                px += 1.0;
            }
        }
    }
    for ((m, &z), &d2) in mask.iter_mut().zip(zbuf).zip(&dist) {
        let covered = z.is_finite();
        if feather > 0.0 && !covered {
            *m = 0.0;
            continue;
        }
        let d = d2.sqrt();
        // Signed distance to the edge: positive inside the mesh.
        let sd = if covered { d } else { -d };
        let coverage = (sd + 0.5).clamp(0.0, 1.0);
        let ramp = if feather > 0.0 {
            let t = (sd / feather).clamp(0.0, 1.0);
            t * t * (3.0 - 2.0 * t)
        } else {
            1.0
        };
        *m = coverage * ramp;
    }
}

/// The x-interval where the row y = `yc` crosses the capsule of radius `r` around segment ab
/// (convex, so one interval: the hull of the two end discs' and the middle strip's intervals).
pub(crate) fn capsule_row(a: [f32; 2], b: [f32; 2], r: f32, yc: f32) -> Option<(f32, f32)> {
    let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
    for c in [a, b] {
        let dy = yc - c[1];
        if dy.abs() <= r {
            let dx = (r * r - dy * dy).sqrt();
            lo = lo.min(c[0] - dx);
            hi = hi.max(c[0] + dx);
        }
    }
    let d = [b[0] - a[0], b[1] - a[1]];
    let len = d[0].hypot(d[1]);
    if len > 0.0 {
        let nrm = [-d[1] / len * r, d[0] / len * r];
        let quad = [
            [a[0] + nrm[0], a[1] + nrm[1]],
            [b[0] + nrm[0], b[1] + nrm[1]],
            [b[0] - nrm[0], b[1] - nrm[1]],
            [a[0] - nrm[0], a[1] - nrm[1]],
        ];
        for i in 0..4 {
            let (p, q) = (quad[i], quad[(i + 1) % 4]);
            if (p[1] <= yc) != (q[1] <= yc) {
                let x = p[0] + (yc - p[1]) * (q[0] - p[0]) / (q[1] - p[1]);
                lo = lo.min(x);
                hi = hi.max(x);
            }
        }
    }
    (lo <= hi).then_some((lo, hi))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn capsule_rows_cover_the_capsule() {
        let (a, b, r) = ([10.0, 10.0], [40.0, 25.0], 6.0);
        for yi in 0..80 {
            let y = yi as f32 * 0.5;
            let got = capsule_row(a, b, r, y);
            // Brute force along the row.
            let xs: Vec<f32> = (0..1000)
                .map(|i| i as f32 * 0.06)
                .filter(|&x| {
                    let p = [x - a[0], y - a[1]];
                    let d = [b[0] - a[0], b[1] - a[1]];
                    let t =
                        ((p[0] * d[0] + p[1] * d[1]) / (d[0] * d[0] + d[1] * d[1])).clamp(0.0, 1.0);
                    (p[0] - t * d[0]).hypot(p[1] - t * d[1]) <= r
                })
                .collect();
            match (got, xs.first(), xs.last()) {
                (Some((lo, hi)), Some(&f), Some(&l)) => {
                    assert!(
                        lo <= f + 1e-3 && hi >= l - 1e-3,
                        "y {y}: ({lo}, {hi}) vs ({f}, {l})"
                    );
                    assert!(
                        lo > f - 0.07 && hi < l + 0.07,
                        "y {y}: ({lo}, {hi}) vs ({f}, {l})"
                    );
                }
                (None, None, None) => {}
                // A tangent row: an interval thinner than the brute-force step.
                (Some((lo, hi)), None, None) if hi - lo < 0.13 => {}
                other => panic!("y {y}: {other:?}"),
            }
        }
    }
}
