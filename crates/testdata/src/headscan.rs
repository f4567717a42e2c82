//! The Lee Perry-Smith head scan of the reference data (`data/heads/lee-perry-smith`: a glTF mesh
//! with UVs and an albedo map, CC BY 3.0, not redistributed), rasterized orthographically with its
//! true (interpolated vertex) normals and its albedo: synthetic ground truth with a real albedo.
//! Rendering is the paper's eq. 16 per pixel, albedo × E(n). Used by the ratio stage's tests, the
//! head geometry's tests, the pipeline's geometry test and `relight bench head`.

use std::path::Path;

/// Where the scan lies inside the reference data.
pub const SCAN: &str = "data/heads/lee-perry-smith";

/// A scan folder that could not be read: one line saying which file and why.
#[derive(Debug)]
pub struct ScanError(pub String);

impl std::fmt::Display for ScanError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ScanError {}

/// The sRGB decoding of an 8-bit value to linear light (the albedo map is sRGB); written out here
/// so that the ground truth does not lean on the decoding it checks.
fn srgb_to_linear(v: u8) -> f32 {
    let c = f32::from(v) / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

fn unit(v: [f32; 3]) -> [f32; 3] {
    let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    if l > 0.0 {
        [v[0] / l, v[1] / l, v[2] / l]
    } else {
        [0.0, 0.0, 1.0]
    }
}

/// The head rasterized orthographically along −z (it faces +z, y up): per pixel the unit normal,
/// the linear albedo and whether the mesh covers it.
pub struct Head {
    /// Side of the square image.
    pub n: usize,
    /// Unit normal per pixel (+z where not covered).
    pub normals: Vec<[f32; 3]>,
    /// Linear albedo per pixel.
    pub albedo: Vec<[f32; 3]>,
    /// Whether the mesh covers the pixel.
    pub covered: Vec<bool>,
}

/// The head rasterized on a `size`² grid, from the reference data's
/// `data/heads/lee-perry-smith` as [`crate::shared`] finds it (`None`: skipped). Panics when the
/// files are there but cannot be read.
pub fn rasterize(size: usize) -> Option<Head> {
    let dir = crate::shared(SCAN)?;
    Some(load(&dir, size).unwrap_or_else(|e| panic!("{e}")))
}

/// The head of the scan folder `dir` (`LeePerrySmith.glb` and `Map-COL.jpg`) rasterized on a
/// `size`² grid (`size` from 16 to 8192).
pub fn load(dir: &Path, size: usize) -> Result<Head, ScanError> {
    if !(16..=8192).contains(&size) {
        return Err(ScanError(format!("size {size} is not in 16..=8192")));
    }
    let read = |name: &str| {
        let p = dir.join(name);
        std::fs::read(&p).map_err(|e| ScanError(format!("cannot read {}: {e}", p.display())))
    };
    let (glb, jpg) = (read("LeePerrySmith.glb")?, read("Map-COL.jpg")?);
    let bad = |what: &str| ScanError(format!("{}: {what}", dir.display()));
    let tex = image::load_from_memory_with_format(&jpg, image::ImageFormat::Jpeg)
        .map_err(|e| bad(&format!("Map-COL.jpg: {e}")))?
        .to_rgb8();
    let lin: Vec<f32> = (0..=255u8).map(srgb_to_linear).collect();
    let gltf = gltf::Gltf::from_slice(&glb).map_err(|e| bad(&format!("LeePerrySmith.glb: {e}")))?;
    let blob = gltf
        .blob
        .as_deref()
        .ok_or_else(|| bad("glb without binary chunk"))?;
    let mesh = gltf
        .meshes()
        .next()
        .ok_or_else(|| bad("glb without a mesh"))?;
    let prim = mesh
        .primitives()
        .next()
        .ok_or_else(|| bad("mesh without a primitive"))?;
    let reader = prim.reader(|_| Some(blob));
    let pos: Vec<[f32; 3]> = reader
        .read_positions()
        .ok_or_else(|| bad("no positions"))?
        .collect();
    let nrm: Vec<[f32; 3]> = reader
        .read_normals()
        .ok_or_else(|| bad("no normals"))?
        .collect();
    let uv: Vec<[f32; 2]> = reader
        .read_tex_coords(0)
        .ok_or_else(|| bad("no texture coordinates"))?
        .into_f32()
        .collect();
    let idx: Vec<u32> = reader
        .read_indices()
        .ok_or_else(|| bad("no indices"))?
        .into_u32()
        .collect();
    if tex.width() == 0 || tex.height() == 0 || nrm.len() != pos.len() || uv.len() != pos.len() {
        return Err(bad("inconsistent mesh or empty texture"));
    }
    if idx.iter().any(|&i| i as usize >= pos.len()) {
        return Err(bad("an index past the vertices"));
    }
    let (mut lo, mut hi) = ([f32::MAX; 2], [f32::MIN; 2]);
    for p in &pos {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let span = (hi[0] - lo[0]).max(hi[1] - lo[1]) * 1.02;
    let (cx, cy) = ((lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0);
    let to_px = |p: [f32; 3]| -> [f32; 2] {
        [
            ((p[0] - cx) / span + 0.5) * size as f32,
            (0.5 - (p[1] - cy) / span) * size as f32,
        ]
    };
    let mut depth = vec![f32::MIN; size * size];
    let mut normals = vec![[0.0f32, 0.0, 1.0]; size * size];
    let mut uvs = vec![[0.0f32; 2]; size * size];
    let mut covered = vec![false; size * size];
    for t in idx.chunks_exact(3) {
        let (a, b, c) = (t[0] as usize, t[1] as usize, t[2] as usize);
        let (pa, pb, pc) = (to_px(pos[a]), to_px(pos[b]), to_px(pos[c]));
        let area = (pb[0] - pa[0]) * (pc[1] - pa[1]) - (pb[1] - pa[1]) * (pc[0] - pa[0]);
        if area.abs() < 1e-12 {
            continue;
        }
        let x0 = pa[0].min(pb[0]).min(pc[0]).floor().max(0.0) as usize;
        let x1 = (pa[0].max(pb[0]).max(pc[0]).ceil() as usize).min(size - 1);
        let y0 = pa[1].min(pb[1]).min(pc[1]).floor().max(0.0) as usize;
        let y1 = (pa[1].max(pb[1]).max(pc[1]).ceil() as usize).min(size - 1);
        for y in y0..=y1 {
            for x in x0..=x1 {
                let (px, py) = (x as f32 + 0.5, y as f32 + 0.5);
                let wa = ((pb[0] - px) * (pc[1] - py) - (pb[1] - py) * (pc[0] - px)) / area;
                let wb = ((pc[0] - px) * (pa[1] - py) - (pc[1] - py) * (pa[0] - px)) / area;
                let wc = 1.0 - wa - wb;
                if wa < 0.0 || wb < 0.0 || wc < 0.0 {
                    continue;
                }
                let z = wa * pos[a][2] + wb * pos[b][2] + wc * pos[c][2];
                let i = y * size + x;
                if z <= depth[i] {
                    continue;
                }
                depth[i] = z;
                let n = [0, 1, 2].map(|k| wa * nrm[a][k] + wb * nrm[b][k] + wc * nrm[c][k]);
                normals[i] = unit(n);
                uvs[i] = [0, 1].map(|k| wa * uv[a][k] + wb * uv[b][k] + wc * uv[c][k]);
                covered[i] = true;
            }
        }
    }
    let (tw, th) = (tex.width() as usize, tex.height() as usize);
    let albedo = uvs
        .iter()
        .map(|&[u, v]| {
            // Bilinear at (u, 1 − v), in linear light.
            let fx = (u.clamp(0.0, 1.0) * tw as f32 - 0.5).clamp(0.0, (tw - 1) as f32);
            let fy = ((1.0 - v).clamp(0.0, 1.0) * th as f32 - 0.5).clamp(0.0, (th - 1) as f32);
            let (ix, iy) = (fx as usize, fy as usize);
            let (ax, ay) = (fx - ix as f32, fy - iy as f32);
            let (jx, jy) = ((ix + 1).min(tw - 1), (iy + 1).min(th - 1));
            let px =
                |x: usize, y: usize, ch: usize| lin[tex.get_pixel(x as u32, y as u32)[ch] as usize];
            [0, 1, 2].map(|ch| {
                (1.0 - ay) * ((1.0 - ax) * px(ix, iy, ch) + ax * px(jx, iy, ch))
                    + ay * ((1.0 - ax) * px(ix, jy, ch) + ax * px(jx, jy, ch))
            })
        })
        .collect();
    Ok(Head {
        n: size,
        normals,
        albedo,
        covered,
    })
}

impl Head {
    /// The face region: covered pixels facing the camera (the back and sides of the head, ears
    /// and neck at grazing angles are out), as a 0/1 mask.
    pub fn mask(&self) -> Vec<f32> {
        self.covered
            .iter()
            .zip(&self.normals)
            .map(|(&c, n)| if c && n[2] > 0.25 { 1.0 } else { 0.0 })
            .collect()
    }

    /// `albedo × f(n)` per covered pixel (the paper's eq. 16 with the irradiance `f`), black
    /// where the mesh does not cover.
    pub fn render(&self, f: impl Fn([f32; 3]) -> [f32; 3]) -> Vec<[f32; 3]> {
        self.normals
            .iter()
            .zip(&self.albedo)
            .zip(&self.covered)
            .map(|((&n, a), &c)| {
                if !c {
                    return [0.0; 3];
                }
                let e = f(n);
                [a[0] * e[0], a[1] * e[1], a[2] * e[2]]
            })
            .collect()
    }
}
