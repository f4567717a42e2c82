//! Tests of the whole head's normals (`relight_head::geometry`, issue 13, item 2), the normals the
//! ratio image of the paper's eq. 8/13 uses outside the face mesh: on synthetic spheres and
//! ellipsoids with a disc matte and a mesh patch cut from the truth, where every normal is known.

use relight_face::{Face, FaceMaps, Window};
use relight_head::geometry::{head_geometry, Extent, GeometryOptions, HeadMaps};

const W: usize = 400;
const H: usize = 400;

/// An ellipsoid z = c·√(1 − x²/a² − y²/b²) centred at (cx, cy) (image pixels).
#[derive(Clone, Copy)]
struct Ell {
    cx: f32,
    cy: f32,
    a: f32,
    b: f32,
    c: f32,
}

impl Ell {
    fn q(&self, x: f32, y: f32) -> f32 {
        let (u, v) = ((x - self.cx) / self.a, (y - self.cy) / self.b);
        1.0 - u * u - v * v
    }
    /// True unit normal (camera frame) where inside.
    fn normal(&self, x: f32, y: f32) -> [f32; 3] {
        let q = self.q(x, y).max(1e-9);
        let z = self.c * q.sqrt();
        // ∇ of F = x²/a² + y²/b² + z²/c² (y up in the camera frame).
        let n = [
            (x - self.cx) / (self.a * self.a),
            -(y - self.cy) / (self.b * self.b),
            z / (self.c * self.c),
        ];
        unit(n)
    }
    fn height(&self, x: f32, y: f32) -> f32 {
        self.c * self.q(x, y).max(0.0).sqrt()
    }
    /// Anti-aliased matte (1 px ramp across the ellipse).
    fn matte(&self, m: &mut [f32]) {
        for y in 0..H {
            for x in 0..W {
                let (px, py) = (x as f32 + 0.5, y as f32 + 0.5);
                // Signed distance, roughly: (1 − √(1 − q)) × the mean radius.
                let r = (1.0 - self.q(px, py)).max(0.0).sqrt();
                let d = (1.0 - r) * 0.5 * (self.a + self.b);
                let a = (d + 0.5).clamp(0.0, 1.0);
                m[y * W + x] = m[y * W + x].max(a);
            }
        }
    }
}

fn unit(v: [f32; 3]) -> [f32; 3] {
    let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    [v[0] / l, v[1] / l, v[2] / l]
}

fn angle(a: [f32; 3], b: [f32; 3]) -> f32 {
    (a[0] * b[0] + a[1] * b[1] + a[2] * b[2])
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees()
}

/// A fake face: a mesh patch (an ellipse of radii `pr` around `pc`) with the truth's normals and
/// depth (offset like MediaPipe's), feathered mask; landmarks 10 (forehead) and 152 (chin) at the
/// patch's top and a little under its bottom.
fn fake_face(e: &Ell, pc: [f32; 2], pr: [f32; 2]) -> (Face, FaceMaps) {
    let x0 = (pc[0] - pr[0]).floor() as u32;
    let y0 = (pc[1] - pr[1]).floor() as u32;
    let win = Window {
        x0,
        y0,
        width: (2.0 * pr[0]).ceil() as u32 + 1,
        height: (2.0 * pr[1]).ceil() as u32 + 1,
    };
    let n = (win.width * win.height) as usize;
    let mut maps = FaceMaps {
        window: win,
        normals: vec![[0.0; 3]; n],
        depth: vec![0.0; n],
        mask: vec![0.0; n],
        region: vec![0; n],
    };
    for y in 0..win.height as usize {
        for x in 0..win.width as usize {
            let (px, py) = (
                (win.x0 as usize + x) as f32 + 0.5,
                (win.y0 as usize + y) as f32 + 0.5,
            );
            let (u, v) = ((px - pc[0]) / pr[0], (py - pc[1]) / pr[1]);
            let r = (u * u + v * v).sqrt();
            if r >= 1.0 || e.q(px, py) <= 0.0 {
                continue;
            }
            let i = y * win.width as usize + x;
            maps.normals[i] = e.normal(px, py);
            maps.depth[i] = 40.0 - e.height(px, py);
            let t = ((1.0 - r) / 0.15).clamp(0.0, 1.0);
            maps.mask[i] = t * t * (3.0 - 2.0 * t);
            maps.region[i] = 1;
        }
    }
    let mut landmarks = vec![[pc[0], pc[1], 0.0]; 468];
    landmarks[10] = [pc[0], pc[1] - pr[1], 0.0];
    landmarks[152] = [pc[0], pc[1] + pr[1], 0.0];
    let face = Face {
        bbox: [pc[0] - pr[0], pc[1] - pr[1], 2.0 * pr[0], 2.0 * pr[1]],
        score: 1.0,
        landmarks,
    };
    (face, maps)
}

fn at(m: &HeadMaps, x: usize, y: usize) -> Option<usize> {
    let w = m.window;
    let (lx, ly) = (x.checked_sub(w.x0 as usize)?, y.checked_sub(w.y0 as usize)?);
    (lx < w.width as usize && ly < w.height as usize).then(|| ly * w.width as usize + lx)
}

fn pct(mut v: Vec<f32>, p: f32) -> f32 {
    v.sort_by(f32::total_cmp);
    v[((v.len() - 1) as f32 * p) as usize]
}

fn person() -> GeometryOptions {
    GeometryOptions {
        extent: Extent::Person,
        ..GeometryOptions::default()
    }
}

/// The head of the one face `(face, maps)` in a `W × H` photo with `matte`.
fn one_head(matte: &[f32], face: &Face, maps: &FaceMaps, opts: &GeometryOptions) -> HeadMaps {
    let mut heads = head_geometry(W as u32, H as u32, matte, &[(face, maps)], opts);
    assert_eq!(heads.len(), 1);
    heads.remove(0)
}

struct Errors {
    median: f32,
    p90: f32,
    silhouette_nz: f32,
    across: f32,
    inside: f32,
}

/// Runs the geometry on one ellipsoid with a mesh patch; checks unit length and the mesh's
/// normals inside its mask, and returns the errors off the mesh.
fn run(e: Ell, pc: [f32; 2], pr: [f32; 2]) -> Errors {
    let mut matte = vec![0.0f32; W * H];
    e.matte(&mut matte);
    let (face, maps) = fake_face(&e, pc, pr);
    let m = &one_head(&matte, &face, &maps, &person());
    let mut errs = Vec::new();
    let mut sil = Vec::new();
    for y in 0..H {
        for x in 0..W {
            let Some(i) = at(m, x, y) else { continue };
            let n = m.normals[i];
            let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            assert!(
                (l - 1.0).abs() < 1e-3,
                "normal {n:?} at ({x}, {y}) not unit"
            );
            assert!((0.0..=1.0).contains(&m.weight[i]));
            let (px, py) = (x as f32 + 0.5, y as f32 + 0.5);
            let a = matte[y * W + x];
            let mesh = mesh_at(&maps, x, y);
            if let Some((mn, k)) = mesh {
                if k >= 1.0 {
                    assert_eq!(n, mn, "mesh normal not kept at ({x}, {y})");
                }
                continue;
            }
            if a >= 0.999 && e.q(px, py) > 0.0 {
                errs.push(angle(n, e.normal(px, py)));
            }
            if (0.3..=0.7).contains(&a) {
                sil.push(n[2]);
            }
        }
    }
    // Crease: horizontal neighbours across the mesh's border vs inside the mesh.
    let (mut across, mut inside) = (Vec::new(), Vec::new());
    for y in 0..H {
        for x in 0..W - 1 {
            let (Some(i), Some(j)) = (at(m, x, y), at(m, x + 1, y)) else {
                continue;
            };
            let (a, b) = (mesh_at(&maps, x, y), mesh_at(&maps, x + 1, y));
            let d = angle(m.normals[i], m.normals[j]);
            match (a, b) {
                (Some(_), Some(_)) => inside.push(d),
                (Some(_), None) | (None, Some(_)) => across.push(d),
                _ => {}
            }
        }
    }
    Errors {
        median: pct(errs.clone(), 0.5),
        p90: pct(errs, 0.9),
        silhouette_nz: pct(sil, 0.9),
        across: across.iter().copied().fold(0.0, f32::max),
        inside: inside.iter().copied().fold(0.0, f32::max),
    }
}

fn mesh_at(maps: &FaceMaps, x: usize, y: usize) -> Option<([f32; 3], f32)> {
    let w = maps.window;
    let (lx, ly) = (x.checked_sub(w.x0 as usize)?, y.checked_sub(w.y0 as usize)?);
    if lx >= w.width as usize || ly >= w.height as usize {
        return None;
    }
    let i = ly * w.width as usize + lx;
    (maps.normals[i] != [0.0; 3]).then(|| (maps.normals[i], maps.mask[i]))
}

/// Bounds just above what was measured (sphere: median 2.7°, p90 13.6°, silhouette n_z p90 0.44;
/// ellipsoid: 1.3°, 9.8°, 0.21; no step across the mesh border beyond the inside's).
fn check(name: &str, e: Errors, median: f32, p90: f32) {
    eprintln!(
        "{name}: off-mesh error median {:.2}°, p90 {:.2}°; silhouette n_z p90 {:.3}; largest \
         neighbour angle across the mesh border {:.2}°, inside the mesh {:.2}°",
        e.median, e.p90, e.silhouette_nz, e.across, e.inside
    );
    assert!(e.median < median, "{name}: median {:.2}°", e.median);
    assert!(e.p90 < p90, "{name}: p90 {:.2}°", e.p90);
    assert!(
        e.silhouette_nz < 0.5,
        "{name}: n_z at the silhouette {:.3}",
        e.silhouette_nz
    );
    assert!(
        e.across <= e.inside.max(0.5) * 1.5,
        "{name}: crease at the mesh border: {:.2}° across vs {:.2}° inside",
        e.across,
        e.inside
    );
}

#[test]
fn sphere_with_a_mesh_patch() {
    let e = Ell {
        cx: 200.0,
        cy: 200.0,
        a: 150.0,
        b: 150.0,
        c: 150.0,
    };
    check("sphere", run(e, [200.0, 200.0], [75.0, 90.0]), 3.5, 16.0);
}

#[test]
fn ellipsoid_off_centre_patch() {
    // Taller than wide, shallower than wide (a head's proportions), the patch low and to one side.
    let e = Ell {
        cx: 190.0,
        cy: 200.0,
        a: 130.0,
        b: 170.0,
        c: 110.0,
    };
    check("ellipsoid", run(e, [215.0, 230.0], [65.0, 80.0]), 2.0, 12.0);
}

#[test]
fn empty_matte_gives_the_face_mask() {
    let e = Ell {
        cx: 200.0,
        cy: 200.0,
        a: 150.0,
        b: 150.0,
        c: 150.0,
    };
    let (face, maps) = fake_face(&e, [200.0, 200.0], [75.0, 90.0]);
    for matte in [vec![0.0f32; W * H], Vec::new(), vec![0.5; 7]] {
        let m = &one_head(&matte, &face, &maps, &GeometryOptions::default());
        assert_eq!(m.window, maps.window, "the head is the face's window");
        for (i, (&n, &w)) in m.normals.iter().zip(&m.weight).enumerate() {
            let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            assert!((l - 1.0).abs() < 1e-3, "normal {n:?} not unit");
            assert_eq!(w, maps.mask[i], "weight is the face mask");
            if maps.mask[i] >= 1.0 {
                assert_eq!(n, maps.normals[i]);
            }
        }
    }
    // No face, or a face without landmarks or box: no panic.
    assert!(head_geometry(W as u32, H as u32, &[], &[], &GeometryOptions::default()).is_empty());
    let bad = Face {
        bbox: [f32::NAN; 4],
        score: 1.0,
        landmarks: Vec::new(),
    };
    let heads = head_geometry(
        W as u32,
        H as u32,
        &vec![1.0; W * H],
        &[(&bad, &FaceMaps::default())],
        &GeometryOptions::default(),
    );
    assert_eq!(heads[0].window.width, 0);
}

#[test]
fn two_faces_two_heads_apart() {
    let (w, h) = (W as u32, H as u32);
    let left = Ell {
        cx: 110.0,
        cy: 200.0,
        a: 85.0,
        b: 110.0,
        c: 80.0,
    };
    let right = Ell {
        cx: 285.0,
        cy: 190.0,
        a: 95.0,
        b: 115.0,
        c: 85.0,
    };
    let mut matte = vec![0.0f32; W * H];
    left.matte(&mut matte);
    right.matte(&mut matte);
    let (fa, ma) = fake_face(&left, [110.0, 210.0], [45.0, 55.0]);
    let (fb, mb) = fake_face(&right, [285.0, 200.0], [50.0, 60.0]);
    for opts in [GeometryOptions::default(), person()] {
        let heads = head_geometry(w, h, &matte, &[(&fa, &ma), (&fb, &mb)], &opts);
        assert_eq!(heads.len(), 2);
        let mut both = 0;
        let mut covered = [0usize; 2];
        for y in 0..H {
            for x in 0..W {
                let wa = at(&heads[0], x, y).map_or(0.0, |i| heads[0].weight[i]);
                let wb = at(&heads[1], x, y).map_or(0.0, |i| heads[1].weight[i]);
                if wa > 0.0 && wb > 0.0 {
                    both += 1;
                }
                covered[0] += usize::from(wa > 0.5);
                covered[1] += usize::from(wb > 0.5);
                // Each head is the matte of its own ellipse (the two touch: x ≈ 195).
                if wa > 0.5 {
                    assert!(x < 200, "left head at ({x}, {y})");
                }
                if wb > 0.5 {
                    assert!(x > 185, "right head at ({x}, {y})");
                }
            }
        }
        assert_eq!(both, 0, "{both} pixels in both heads");
        assert!(covered[0] > 20_000 && covered[1] > 20_000, "{covered:?}");
    }
}

#[test]
fn head_extent_stops_below_the_chin() {
    // A head on a tall body: the head's weight ends a little under the chin; the person's does
    // not.
    let e = Ell {
        cx: 200.0,
        cy: 150.0,
        a: 90.0,
        b: 115.0,
        c: 85.0,
    };
    let body = Ell {
        cx: 200.0,
        cy: 420.0,
        a: 190.0,
        b: 170.0,
        c: 120.0,
    };
    let mut matte = vec![0.0f32; W * H];
    e.matte(&mut matte);
    body.matte(&mut matte);
    let (face, maps) = fake_face(&e, [200.0, 160.0], [55.0, 70.0]);
    let chin = 230.0;
    let len = 140.0;
    let head = &one_head(&matte, &face, &maps, &GeometryOptions::default());
    let person = &one_head(&matte, &face, &maps, &person());
    let bottom = head.window.y0 + head.window.height;
    assert!(
        (bottom as f32) < chin + 0.5 * len,
        "head window ends at {bottom}"
    );
    assert!(
        (bottom as f32) > chin + 0.2 * len,
        "head window ends at {bottom}"
    );
    assert_eq!(person.window.y0 + person.window.height, H as u32);
    // The head's weight is the matte well above the chin.
    let i = at(head, 200, 60).unwrap();
    assert!(head.weight[i] > 0.99);
}

#[test]
fn the_edge_to_the_background_follows_the_matte_not_the_mesh() {
    // The feather of the mesh's mask sticks out past the person's outline (the fitted mesh is
    // wider than the cheek): outside the matte nothing is relit, and the mesh adds no edge of
    // its own there. (The mask's core, k = 1, is the face whatever the matte says.)
    let e = Ell {
        cx: 200.0,
        cy: 200.0,
        a: 150.0,
        b: 150.0,
        c: 150.0,
    };
    let outline = Ell { a: 65.0, ..e };
    let (face, maps) = fake_face(&e, [200.0, 200.0], [75.0, 90.0]);
    let mut matte = vec![0.0f32; W * H];
    outline.matte(&mut matte);
    let m = &one_head(&matte, &face, &maps, &GeometryOptions::default());
    let (mut beyond, mut kept) = (0, 0);
    for y in 0..H {
        for x in 0..W {
            let Some(i) = at(m, x, y) else { continue };
            let a = matte[y * W + x];
            let k = mesh_at(&maps, x, y).map(|(_, k)| k);
            let w = m.weight[i];
            if a == 0.0 {
                assert_eq!(w, 0.0, "({x}, {y}): weight {w} outside the matte");
                if k.is_some_and(|k| k > 0.0) {
                    beyond += 1;
                }
            } else {
                assert!(
                    w <= a.max(2.0 * a).min(1.0) + 1e-6,
                    "({x}, {y}): weight {w}, matte {a}"
                );
            }
            if let Some(k) = k {
                if a >= 0.5 {
                    assert!(
                        w >= k - 1e-6,
                        "({x}, {y}): weight {w} under the face mask {k}"
                    );
                    kept += 1;
                }
            }
        }
    }
    eprintln!("{beyond} px of the mesh's mask past the matte, {kept} px kept");
    assert!(
        beyond > 100,
        "the mesh's mask must stick out past the matte ({beyond} px)"
    );
    assert!(kept > 10_000, "{kept}");
}

/// A head left of the photo's centre (the ellipsoid at (170, 200), its mesh patch and matte),
/// with room on its right for what the matte takes for the person beside it.
fn head_left_of_centre() -> (Face, FaceMaps, Vec<f32>) {
    let e = Ell {
        cx: 170.0,
        cy: 200.0,
        a: 90.0,
        b: 120.0,
        c: 90.0,
    };
    let (face, maps) = fake_face(&e, [170.0, 210.0], [60.0, 80.0]);
    let mut matte = vec![0.0f32; W * H];
    e.matte(&mut matte);
    (face, maps, matte)
}

#[test]
fn past_the_silhouette_the_normals_turn_smoothly_over_an_unsure_matte() {
    // kodim04.png: the model takes a pink curtain beside the head for a third of a person, so
    // pixels well past the silhouette (matte < ½) have weight and are relit. Their normals lie
    // in the image plane; they must turn smoothly from pixel to pixel (square blocks of another
    // light were seen there under a side light: cells with a slope of g beside a plateau).
    let (face, maps, mut matte) = head_left_of_centre();
    // The curtain: a third sure (never ½: no part of it is the person's own region), from the
    // head's right to the photo's right edge, uneven so the coarse grid's cells differ.
    for y in 120..360 {
        for x in 200..W {
            let i = y * W + x;
            let wave = 0.08 * ((x as f32 * 0.21).sin() + (y as f32 * 0.17).cos());
            matte[i] = matte[i].max(0.3 + wave);
        }
    }
    let m = &one_head(&matte, &face, &maps, &GeometryOptions::default());
    let (mut pairs, mut worst, mut jumps) = (0usize, 0.0f32, 0usize);
    for y in 0..H - 1 {
        for x in 0..W - 1 {
            let Some(i) = at(m, x, y) else { continue };
            let n = m.normals[i];
            if m.weight[i] <= 0.0 || n[2] != 0.0 {
                continue;
            }
            for (dx, dy) in [(1, 0), (0, 1)] {
                let Some(j) = at(m, x + dx, y + dy) else {
                    continue;
                };
                let nj = m.normals[j];
                if m.weight[j] <= 0.0 || nj[2] != 0.0 {
                    continue;
                }
                let d = angle(n, nj);
                pairs += 1;
                worst = worst.max(d);
                jumps += usize::from(d > 10.0);
            }
        }
    }
    eprintln!(
        "{pairs} pairs of neighbours past the silhouette: largest turn {worst:.1}°, {jumps} over 10°"
    );
    // Measured: before (a plateau of g past the first ring of cells, the radial fallback on it)
    // the largest turn was 59° and 1.1 % of the pairs turned by more than 10°; now 19° and
    // 0.07 % (right beside the silhouette, where the first ring's extended values set the slope).
    assert!(pairs > 5_000, "too few in-plane normals to judge ({pairs})");
    assert!(worst < 25.0, "a turn of {worst:.1}° between neighbours");
    assert!(
        jumps * 1000 <= 2 * pairs,
        "{jumps} of {pairs} neighbours past the silhouette turn by more than 10°"
    );
}

#[test]
fn a_matte_wider_than_the_head_fades_out_before_the_heads_box() {
    // A head under a brim as wide as the photo: the matte runs past the box the head is looked
    // for in (2.4 face heights around its centre, x 80..320 here), so the head's window ends
    // there, across the brim. The weight must reach 0 there smoothly, not end in a straight
    // line at the window's edge (it was 1 up to the edge).
    let e = Ell {
        cx: 200.0,
        cy: 190.0,
        a: 60.0,
        b: 75.0,
        c: 60.0,
    };
    let mut matte = vec![0.0f32; W * H];
    e.matte(&mut matte);
    for y in 170..200 {
        for x in 0..W {
            matte[y * W + x] = 1.0;
        }
    }
    let (face, maps) = fake_face(&e, [200.0, 200.0], [40.0, 50.0]);
    let head = &one_head(&matte, &face, &maps, &GeometryOptions::default());
    let (x0, x1) = (
        head.window.x0 as usize,
        (head.window.x0 + head.window.width) as usize,
    );
    assert!(x0 > 60 && x1 < 340, "window {:?}", head.window);
    for y in [175, 185, 195] {
        let wt: Vec<f32> = (x0..x1)
            .map(|x| head.weight[at(head, x, y).unwrap()])
            .collect();
        let jump = wt
            .windows(2)
            .map(|p| (p[1] - p[0]).abs())
            .fold(0.0, f32::max);
        assert!(
            wt[0] < 0.05 && wt[wt.len() - 1] < 0.05,
            "row {y}: weight {} at the window's left edge, {} at its right",
            wt[0],
            wt[wt.len() - 1]
        );
        assert!(jump < 0.15, "row {y}: the weight jumps by {jump}");
        assert!(
            wt[wt.len() / 2] > 0.99,
            "row {y}: {} at the head",
            wt[wt.len() / 2]
        );
    }
}

#[test]
fn a_small_hole_in_the_matte_is_not_a_pit() {
    // kodim04.png: one coarse cell of a curtain the model takes for the person (0.5–0.65) fell
    // to 0.48, below the silhouette's ½, and the inflation made it a pit: the normals around it
    // turned full circle within a few pixels (a light and a dark half of one patch of the
    // relit curtain). A hole of a few pixels in the matte is its noise: the surface goes over it.
    let (face, maps, mut matte) = head_left_of_centre();
    // The curtain, joined to the head on its right, with a hole of 12 × 12 pixels at 0.3.
    let hole = (300usize, 200usize);
    for y in 100..320 {
        for x in 240..W {
            let i = y * W + x;
            let inside = x.abs_diff(hole.0) < 6 && y.abs_diff(hole.1) < 6;
            matte[i] = matte[i].max(if inside { 0.3 } else { 0.6 });
        }
    }
    let m = &one_head(&matte, &face, &maps, &GeometryOptions::default());
    let mut worst = 0.0f32;
    for y in hole.1 - 20..hole.1 + 20 {
        for x in hole.0 - 20..hole.0 + 20 {
            let (Some(i), Some(j), Some(k)) = (at(m, x, y), at(m, x + 1, y), at(m, x, y + 1))
            else {
                continue;
            };
            worst = worst
                .max(angle(m.normals[i], m.normals[j]))
                .max(angle(m.normals[i], m.normals[k]));
        }
    }
    eprintln!("around the hole: the largest turn between neighbours {worst:.1}°");
    assert!(
        worst < 10.0,
        "the normals turn by {worst:.1}° around the hole"
    );
}
