//! MediaPipe's canonical face mesh and the region of every vertex and triangle.
//!
//! The paper fits "a generic face mesh" to the feature points of a photo (§6) and takes the
//! normals n(v) of eq. 1–2 and 16 from it; this module is that generic mesh: 468 vertices in
//! centimetres (x to the subject's left = image right, y up, z toward the viewer), their UVs,
//! the 898 triangles (closed over the eyes and the mouth), and the 33 landmark ids with weights
//! MediaPipe itself uses for Procrustes fits. Both files are embedded and parsed once.
//!
//! Region labels let estimation use skin only (the paper's eq. 16 assumes a Lambertian surface of
//! one albedo family; eyes, brows, lips and nostrils break that). They are derived from
//! MediaPipe's contour index sets (`face_mesh_regions.json`), whose edges are all edges of the 898
//! triangles, so every triangle lies wholly inside or wholly outside each contour:
//! - **eyes**: the triangles inside an eye contour (the triangles that close the eye opening);
//! - **lips**: the triangles between the outer and the inner lip contour, plus the triangles that
//!   close the mouth inside the inner contour (teeth or a dark mouth when open: not skin either);
//! - **brows**: the band of triangles between the upper and the lower edge line of each brow;
//! - **nostrils**: the triangles spanned by the landmarks around each nostril opening
//!   ([`NOSTRIL_RIGHT`], [`NOSTRIL_LEFT`], found by looking at the mesh from below);
//! - **skin**: everything else.
//!
//! Inside-tests are done in UV space, a flat layout of the mesh without overlaps, so the test of
//! a triangle's centroid against a contour polygon is exact.

use crate::types::Region;
use serde::Deserialize;
use std::sync::OnceLock;

/// Number of vertices (landmarks) of the face mesh.
pub const NUM_LANDMARKS: usize = 468;
/// Number of triangles of the canonical mesh.
pub const NUM_TRIANGLES: usize = 898;

/// Landmarks around the subject's right nostril opening (image left in a frontal photo).
pub const NOSTRIL_RIGHT: [u16; 6] = [79, 238, 20, 60, 75, 166];
/// Landmarks around the subject's left nostril opening (mirror images of [`NOSTRIL_RIGHT`]).
pub const NOSTRIL_LEFT: [u16; 6] = [309, 458, 250, 290, 305, 392];

const CANONICAL_JSON: &str = include_str!("../../../models/mediapipe/canonical_face_model.json");
const REGIONS_JSON: &str = include_str!("../../../models/mediapipe/face_mesh_regions.json");

/// Ordered closed loops (vertex ids) of MediaPipe's contours, as used for region labels and
/// for drawing.
#[derive(Clone, Debug)]
pub struct Contours {
    /// The 36-vertex face oval: the only boundary of the 898-triangle mesh.
    pub face_oval: Vec<u16>,
    /// Subject's right eye opening.
    pub right_eye: Vec<u16>,
    /// Subject's left eye opening.
    pub left_eye: Vec<u16>,
    /// Outer edge of the lips.
    pub lips_outer: Vec<u16>,
    /// Inner edge of the lips (the mouth opening).
    pub lips_inner: Vec<u16>,
    /// Subject's right brow: its lower edge line followed by its upper edge line reversed.
    pub right_brow: Vec<u16>,
    /// Subject's left brow, the same way.
    pub left_brow: Vec<u16>,
    /// The nose lines of `FACEMESH_NOSE` (for drawing only), as edges.
    pub nose_edges: Vec<[u16; 2]>,
}

/// The canonical face mesh with per-vertex and per-triangle regions.
#[derive(Clone, Debug)]
pub struct CanonicalMesh {
    /// 468 vertices in centimetres: x right (subject's left), y up, z toward the viewer.
    pub vertices: Vec<[f32; 3]>,
    /// 468 texture coordinates in [0, 1] (v grows downward).
    pub uv: Vec<[f32; 2]>,
    /// 898 triangles, counter-clockwise seen from the front (normals point out of the face).
    pub triangles: Vec<[u16; 3]>,
    /// MediaPipe's Procrustes landmark basis: (vertex id, weight), 33 entries.
    pub procrustes: Vec<(u16, f32)>,
    /// Region of each triangle.
    pub triangle_region: Vec<Region>,
    /// Region of each vertex: skin only when every triangle around it is skin; otherwise the
    /// (first) non-skin region among its triangles. Conservative for per-vertex estimation.
    pub vertex_region: Vec<Region>,
    /// Each undirected edge of the triangles once, smaller id first.
    pub edges: Vec<[u16; 2]>,
    /// The contour loops.
    pub contours: Contours,
}

#[derive(Deserialize)]
struct CanonicalFile {
    vertices_xyz: Vec<[f32; 3]>,
    uv: Vec<[f32; 2]>,
    triangles: Vec<[u16; 3]>,
    procrustes_landmark_basis: Vec<(u16, f32)>,
}

#[derive(Deserialize)]
#[allow(non_snake_case)]
struct RegionsFile {
    FACEMESH_LIPS: Vec<[u16; 2]>,
    FACEMESH_LEFT_EYE: Vec<[u16; 2]>,
    FACEMESH_RIGHT_EYE: Vec<[u16; 2]>,
    FACEMESH_LEFT_EYEBROW: Vec<[u16; 2]>,
    FACEMESH_RIGHT_EYEBROW: Vec<[u16; 2]>,
    FACEMESH_FACE_OVAL: Vec<[u16; 2]>,
    FACEMESH_NOSE: Vec<[u16; 2]>,
}

/// The canonical mesh, parsed from the embedded files on first use.
pub fn canonical() -> &'static CanonicalMesh {
    static MESH: OnceLock<CanonicalMesh> = OnceLock::new();
    MESH.get_or_init(build)
}

fn build() -> CanonicalMesh {
    // The files are part of the build (checked by this crate's tests), not user input, so a
    // malformed one is a build defect: panicking with the reason is the right answer.
    let file: CanonicalFile =
        serde_json::from_str(CANONICAL_JSON).expect("embedded canonical_face_model.json parses");
    let regions: RegionsFile =
        serde_json::from_str(REGIONS_JSON).expect("embedded face_mesh_regions.json parses");
    assert_eq!(file.vertices_xyz.len(), NUM_LANDMARKS);
    assert_eq!(file.uv.len(), NUM_LANDMARKS);
    assert_eq!(file.triangles.len(), NUM_TRIANGLES);

    let uv = &file.uv;
    let face_oval = single_loop(&regions.FACEMESH_FACE_OVAL);
    let right_eye = single_loop(&regions.FACEMESH_RIGHT_EYE);
    let left_eye = single_loop(&regions.FACEMESH_LEFT_EYE);
    let (lips_outer, lips_inner) = {
        let mut loops = chain(&regions.FACEMESH_LIPS);
        assert_eq!(loops.len(), 2, "lips: two loops");
        loops.sort_by(|a, b| {
            polygon_area(uv, b)
                .abs()
                .total_cmp(&polygon_area(uv, a).abs())
        });
        (loops[0].clone(), loops[1].clone())
    };
    let right_brow = brow_polygon(uv, &regions.FACEMESH_RIGHT_EYEBROW);
    let left_brow = brow_polygon(uv, &regions.FACEMESH_LEFT_EYEBROW);

    let mut nostril = [false; NUM_LANDMARKS];
    for &v in NOSTRIL_RIGHT.iter().chain(NOSTRIL_LEFT.iter()) {
        nostril[v as usize] = true;
    }
    let triangle_region: Vec<Region> = file
        .triangles
        .iter()
        .map(|t| {
            let c = [
                (uv[t[0] as usize][0] + uv[t[1] as usize][0] + uv[t[2] as usize][0]) / 3.0,
                (uv[t[0] as usize][1] + uv[t[1] as usize][1] + uv[t[2] as usize][1]) / 3.0,
            ];
            if inside(uv, &right_eye, c) || inside(uv, &left_eye, c) {
                Region::Eyes
            } else if inside(uv, &lips_outer, c) {
                // Between the contours and inside the inner one (the mouth) alike.
                Region::Lips
            } else if inside(uv, &right_brow, c) || inside(uv, &left_brow, c) {
                Region::Brows
            } else if t.iter().all(|&v| nostril[v as usize]) {
                Region::Nostrils
            } else {
                Region::Skin
            }
        })
        .collect();

    let mut vertex_region = vec![Region::Skin; NUM_LANDMARKS];
    for (t, &r) in file.triangles.iter().zip(&triangle_region) {
        if r != Region::Skin {
            for &v in t {
                if vertex_region[v as usize] == Region::Skin {
                    vertex_region[v as usize] = r;
                }
            }
        }
    }

    let mut edges: Vec<[u16; 2]> = file
        .triangles
        .iter()
        .flat_map(|t| [[t[0], t[1]], [t[1], t[2]], [t[2], t[0]]])
        .map(|[a, b]| [a.min(b), a.max(b)])
        .collect();
    edges.sort_unstable();
    edges.dedup();

    CanonicalMesh {
        vertices: file.vertices_xyz,
        uv: file.uv,
        triangles: file.triangles,
        procrustes: file.procrustes_landmark_basis,
        triangle_region,
        vertex_region,
        edges,
        contours: Contours {
            face_oval,
            right_eye,
            left_eye,
            lips_outer,
            lips_inner,
            right_brow,
            left_brow,
            nose_edges: regions.FACEMESH_NOSE,
        },
    }
}

/// Chains an edge set into its connected paths: closed loops (first vertex not repeated) or
/// open polylines (from one end to the other).
fn chain(edges: &[[u16; 2]]) -> Vec<Vec<u16>> {
    let mut adj: Vec<Vec<u16>> = vec![Vec::new(); NUM_LANDMARKS];
    for &[a, b] in edges {
        adj[a as usize].push(b);
        adj[b as usize].push(a);
    }
    let mut used = vec![false; NUM_LANDMARKS];
    let mut paths = Vec::new();
    // Open polylines first (start at an end), then the remaining loops.
    let ends: Vec<u16> = (0..NUM_LANDMARKS as u16)
        .filter(|&v| adj[v as usize].len() == 1)
        .collect();
    let starts = ends
        .into_iter()
        .chain((0..NUM_LANDMARKS as u16).filter(|&v| adj[v as usize].len() == 2));
    for s in starts {
        if used[s as usize] {
            continue;
        }
        let mut path = vec![s];
        used[s as usize] = true;
        let mut cur = s;
        while let Some(&next) = adj[cur as usize].iter().find(|&&n| !used[n as usize]) {
            used[next as usize] = true;
            path.push(next);
            cur = next;
        }
        paths.push(path);
    }
    paths
}

fn single_loop(edges: &[[u16; 2]]) -> Vec<u16> {
    let loops = chain(edges);
    assert_eq!(loops.len(), 1, "one closed contour");
    loops.into_iter().next().unwrap_or_default()
}

/// A brow is given as two open lines (its lower and its upper edge); the band between them is
/// the polygon of one line followed by the other reversed, joined at their nearer ends.
fn brow_polygon(uv: &[[f32; 2]], edges: &[[u16; 2]]) -> Vec<u16> {
    let lines = chain(edges);
    assert_eq!(lines.len(), 2, "brow: two lines");
    let (a, mut b) = (lines[0].clone(), lines[1].clone());
    let d = |p: u16, q: u16| {
        let (p, q) = (uv[p as usize], uv[q as usize]);
        (p[0] - q[0]).hypot(p[1] - q[1])
    };
    let last = a[a.len() - 1];
    // The polygon goes along `a`, then back along `b` starting from b's end nearer to a's end.
    if d(last, b[0]) < d(last, b[b.len() - 1]) {
        // b starts near a's end: walk it forward.
    } else {
        b.reverse();
    }
    a.into_iter().chain(b).collect()
}

fn polygon_area(uv: &[[f32; 2]], poly: &[u16]) -> f32 {
    let n = poly.len();
    (0..n)
        .map(|i| {
            let p = uv[poly[i] as usize];
            let q = uv[poly[(i + 1) % n] as usize];
            p[0] * q[1] - q[0] * p[1]
        })
        .sum::<f32>()
        * 0.5
}

/// Even-odd point-in-polygon test.
fn inside(uv: &[[f32; 2]], poly: &[u16], p: [f32; 2]) -> bool {
    let n = poly.len();
    let mut c = false;
    for i in 0..n {
        let a = uv[poly[i] as usize];
        let b = uv[poly[(i + 1) % n] as usize];
        if (a[1] > p[1]) != (b[1] > p[1])
            && p[0] < a[0] + (p[1] - a[1]) * (b[0] - a[0]) / (b[1] - a[1])
        {
            c = !c;
        }
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    fn count(r: Region) -> usize {
        canonical()
            .triangle_region
            .iter()
            .filter(|&&x| x == r)
            .count()
    }

    #[test]
    fn sizes() {
        let m = canonical();
        assert_eq!(m.vertices.len(), NUM_LANDMARKS);
        assert_eq!(m.triangles.len(), NUM_TRIANGLES);
        assert_eq!(m.procrustes.len(), 33);
        assert_eq!(m.contours.face_oval.len(), 36);
        assert_eq!(m.contours.right_eye.len(), 16);
        assert_eq!(m.contours.lips_outer.len(), 20);
        assert_eq!(m.contours.lips_inner.len(), 20);
        assert_eq!(m.contours.right_brow.len(), 10);
        // A closed surface with one boundary loop (the oval): V − E + F = 1.
        assert_eq!(
            m.vertices.len() as i64 - m.edges.len() as i64 + m.triangles.len() as i64,
            1
        );
    }

    #[test]
    fn triangles_face_the_viewer() {
        // Nearly all canonical triangles face +z (a handful under the nose and at the sides
        // turn away): the winding is counter-clockwise seen from the front.
        let m = canonical();
        let front = m
            .triangles
            .iter()
            .filter(|t| {
                let [a, b, c] = t.map(|i| m.vertices[i as usize]);
                let (u, v) = ([b[0] - a[0], b[1] - a[1]], [c[0] - a[0], c[1] - a[1]]);
                u[0] * v[1] - u[1] * v[0] > 0.0
            })
            .count();
        assert!(front > 880, "{front} of 898 face the viewer");
    }

    #[test]
    fn region_counts_follow_from_the_contours() {
        // An opening closed by a fan/strip without inner vertices has (loop length − 2)
        // triangles: 14 per eye, 18 for the mouth, 8 per brow band, 4 per nostril hexagon.
        assert_eq!(count(Region::Eyes), 2 * 14);
        assert_eq!(count(Region::Brows), 2 * 8);
        assert_eq!(count(Region::Nostrils), 2 * 4);
        let lips = count(Region::Lips);
        // Mouth (18) plus the lip ring (every ring edge pair and the vertices in between).
        assert!(lips > 18 + 40, "{lips} lip triangles");
        let skin = count(Region::Skin);
        assert_eq!(skin + lips + 28 + 16 + 8, NUM_TRIANGLES);
    }

    #[test]
    fn regions_are_mirror_symmetric() {
        // The canonical mesh is bilaterally symmetric; the labels must be too.
        let m = canonical();
        let mirror: Vec<usize> = (0..NUM_LANDMARKS)
            .map(|i| {
                let p = m.vertices[i];
                (0..NUM_LANDMARKS)
                    .min_by(|&a, &b| {
                        let d = |j: usize| {
                            let q = m.vertices[j];
                            (q[0] + p[0]).powi(2) + (q[1] - p[1]).powi(2) + (q[2] - p[2]).powi(2)
                        };
                        d(a).total_cmp(&d(b))
                    })
                    .unwrap()
            })
            .collect();
        for (r, l) in NOSTRIL_RIGHT.iter().zip(NOSTRIL_LEFT.iter()) {
            assert_eq!(mirror[*r as usize], *l as usize);
        }
        for (i, &j) in mirror.iter().enumerate() {
            assert_eq!(m.vertex_region[i], m.vertex_region[j], "vertex {i}");
        }
    }

    #[test]
    fn known_vertices() {
        let m = canonical();
        // Eye corners lie on the eye contour, so they are not skin; the cheek and forehead are.
        assert_eq!(m.vertex_region[33], Region::Eyes);
        assert_eq!(m.vertex_region[13], Region::Lips);
        assert_eq!(m.vertex_region[105], Region::Brows);
        assert_eq!(m.vertex_region[20], Region::Nostrils);
        for v in [151, 50, 280, 152, 4, 234] {
            assert_eq!(m.vertex_region[v], Region::Skin, "vertex {v}");
        }
    }
}
