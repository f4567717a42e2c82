//! The textures the editor's shader relights from: the photo and, for each face, its normals and
//! soft mask, at screen resolution (longest side ≤ 2048 px by default).
//!
//! The shader computes the paper's ratio image I′ = I · E′(n)/E(n) (eq. 8 / 13) per pixel, so it
//! needs I (the photo, 8-bit sRGB, linearized in the shader with the same curve as the Rust code),
//! n (camera-frame normals) and the blend mask. A photo larger than the preview is reduced by an
//! integer box filter in linear light; at factor 1 the preview is the photo itself, byte for byte
//! for an 8-bit sRGB input, so the shader and `relight apply` see the same data.

use rayon::prelude::*;

use super::engine::Analysis;

/// The preview of one face: normals and mask over a window of the preview image.
pub struct FacePreview {
    /// Window in preview pixels: x0, y0, width, height.
    pub window: [u32; 4],
    /// `width × height` texels of [nx, ny, nz, mask], row-major, top row first.
    pub texels: Vec<[f32; 4]>,
    /// `width × height` shares of the pixels the ratio's bound applies to (skin, nostrils,
    /// brows: [`relight::albedo_bounded`], as in the export): 0 or 1 at factor 1, the
    /// box-filtered share otherwise.
    pub skin: Vec<f32>,
    /// `width × height` specular highlights (linear, [`relight::highlight_amounts`]): the
    /// photo's at factor 1, their box-filtered mean otherwise.
    pub highlights: Vec<f32>,
    /// `width × height` texels of the fold bound's crease guide ([`relight::FoldGuide`]: the
    /// smooth surface's normal, how much of a crease) and as many of its feature guide (normal,
    /// share), zero where there is none: the photo's at factor 1; the normals averaged and
    /// renormalized, the shares averaged otherwise.
    pub crease: Vec<[f32; 4]>,
    /// See [`FacePreview::crease`].
    pub feature: Vec<[f32; 4]>,
    /// `width × height` texels of the albedo bound's local mean `Ī` ([`relight::albedo_reference`]:
    /// r, g, b, and 1 where there is one, 0 where each pixel is bounded by itself): the photo's
    /// at factor 1, the mean over each preview pixel's area otherwise.
    pub local: Vec<[f32; 4]>,
    /// `width × height` texels of the face's own shadows ([`relight::ShadowPlanes::pixels`]:
    /// the mask that fades the relief, the share of the photo's own light the pixel receives,
    /// its place on the occlusion's grid), zero where the ratio keeps its smooth value: the
    /// photo's at factor 1; otherwise the fade averaged over each preview pixel's area, the rest
    /// over its pixels that have a relief.
    pub shade: Vec<[f32; 4]>,
}

/// The preview of a photo, or of a part of it (a view at 100 %: [`build_rect`]).
pub struct Preview {
    /// Preview width.
    pub width: u32,
    /// Preview height.
    pub height: u32,
    /// Full-resolution pixels per preview pixel, along each axis.
    pub factor: u32,
    /// Where the preview's first pixel is, in preview pixels of the whole photo at this factor
    /// (0, 0 for the whole photo).
    pub origin: [u32; 2],
    /// 8-bit sRGB RGBA (alpha 255), row-major, top row first.
    pub rgba: Vec<u8>,
    /// One per face of the analysis, same order; windows relative to `origin`.
    pub faces: Vec<FacePreview>,
}

/// The reduction factor that brings the longest side to at most `side`.
pub fn factor_for(width: u32, height: u32, side: u32) -> u32 {
    let longest = width.max(height).max(1);
    longest.div_ceil(side.max(1)).max(1)
}

/// The size of the whole photo at reduction `k`.
pub fn size_at(a: &Analysis, k: u32) -> (u32, u32) {
    (a.width.div_ceil(k), a.height.div_ceil(k))
}

/// Builds the preview of `a` with the longest side at most `side`.
pub fn build(a: &Analysis, side: u32) -> Preview {
    let k = factor_for(a.width, a.height, side);
    let (pw, ph) = size_at(a, k);
    build_rect(a, k, [0, 0, pw, ph])
}

/// The preview of `a` at reduction `k` over `rect` = [x0, y0, x1, y1] in pixels of the whole
/// photo at that reduction (clamped to it): the same pixels and maps as [`build`]'s at the
/// same factor, cut out. At `k = 1` the photo's own pixels, for a view at 100 %.
pub fn build_rect(a: &Analysis, k: u32, rect: [u32; 4]) -> Preview {
    let k = k.max(1);
    let (fw, fh) = size_at(a, k);
    let [x0, y0] = [rect[0].min(fw), rect[1].min(fh)];
    let [x1, y1] = [rect[2].clamp(x0, fw), rect[3].clamp(y0, fh)];
    let (w, h) = (a.width as usize, a.height as usize);
    let pw = (x1 - x0) as usize;
    let ph = (y1 - y0) as usize;
    let ku = k as usize;
    let encode = relight::Encoder8::new(relight::Transfer::Srgb);
    let mut rgba = vec![0u8; pw * ph * 4];
    // Rows in parallel: a 12-megapixel photo is 150 MB of f32 to average. Each pixel's sum runs
    // over its block's rows, then its columns.
    if pw > 0 {
        // The columns the row's blocks cover.
        let (cx0, cx1) = (x0 as usize * ku, (x1 as usize * ku).min(w));
        rgba.par_chunks_mut(pw * 4).enumerate().for_each_init(
            || (Vec::new(), vec![[0.0f32; 3]; pw]),
            |(scratch, sums), (ry, row)| {
                let py = ry + y0 as usize;
                let ys = py * ku..((py + 1) * ku).min(h);
                sums.fill([0.0; 3]);
                for y in ys.clone() {
                    a.linear.add_runs(y * w + cx0, cx1 - cx0, ku, sums, scratch);
                }
                for (rx, (o, sum)) in row.chunks_exact_mut(4).zip(sums.iter()).enumerate() {
                    let px = rx + x0 as usize;
                    let cols = ((px + 1) * ku).min(w) - px * ku;
                    let n = (ys.len() * cols).max(1) as f32;
                    for c in 0..3 {
                        o[c] = encode.encode(sum[c] / n);
                    }
                    o[3] = 255;
                }
            },
        );
    }
    let faces = a
        .faces
        .iter()
        .enumerate()
        .map(|(i, f)| {
            let maps = a.maps.face_maps(i);
            let mut p = face_preview(maps, f.beyond_face, k, [x0, y0, x1, y1]);
            let wi = p.window;
            let at = [wi[0] + x0, wi[1] + y0, wi[2], wi[3]];
            let fw = f.face_window;
            p.highlights = mean_preview(&f.highlights, fw, k, at);
            (p.crease, p.feature) = (
                fold_preview(&f.folds.crease, fw, k, at),
                fold_preview(&f.folds.feature, fw, k, at),
            );
            p.local = local_preview(&f.local, maps.window, k, at);
            p.shade = f
                .shadows
                .as_ref()
                .map(|s| shade_preview(&s.pixels, maps.window, k, at))
                .unwrap_or_else(|| vec![[0.0; 4]; (at[2] * at[3]) as usize]);
            p
        })
        .collect();
    Preview {
        width: pw as u32,
        height: ph as u32,
        factor: k,
        origin: [x0, y0],
        rgba,
        faces,
    }
}

fn face_preview(m: &relight::FaceMaps, beyond_face: bool, k: u32, rect: [u32; 4]) -> FacePreview {
    let win = m.window;
    let x0 = (win.x0 / k).max(rect[0]);
    let y0 = (win.y0 / k).max(rect[1]);
    let x1 = (win.x0 + win.width).div_ceil(k).min(rect[2]);
    let y1 = (win.y0 + win.height).div_ceil(k).min(rect[3]);
    let (ww, wh) = (x1.saturating_sub(x0), y1.saturating_sub(y0));
    let mut texels = vec![[0.0f32; 4]; (ww * wh) as usize];
    let mut skin = vec![0.0f32; (ww * wh) as usize];
    let area = (k * k) as f32;
    for py in y0..y1 {
        for px in x0..x1 {
            let mut nsum = [0.0f32; 3];
            let mut msum = 0.0f32;
            let mut ssum = 0.0f32;
            for y in py * k..(py + 1) * k {
                for x in px * k..(px + 1) * k {
                    if x < win.x0
                        || y < win.y0
                        || x >= win.x0 + win.width
                        || y >= win.y0 + win.height
                    {
                        continue;
                    }
                    let i = ((y - win.y0) * win.width + (x - win.x0)) as usize;
                    let nn = m.normals[i];
                    nsum[0] += nn[0];
                    nsum[1] += nn[1];
                    nsum[2] += nn[2];
                    msum += m.mask[i];
                    ssum += f32::from(u8::from(relight::albedo_bounded(m.region[i], beyond_face)));
                }
            }
            skin[((py - y0) * ww + (px - x0)) as usize] = ssum / area;
            let len = (nsum[0] * nsum[0] + nsum[1] * nsum[1] + nsum[2] * nsum[2]).sqrt();
            let t = &mut texels[((py - y0) * ww + (px - x0)) as usize];
            if k == 1 {
                // Factor 1: the maps themselves, untouched, so preview and export agree exactly.
                *t = [nsum[0], nsum[1], nsum[2], msum];
            } else if len > 1e-6 {
                *t = [nsum[0] / len, nsum[1] / len, nsum[2] / len, msum / area];
            }
        }
    }
    FacePreview {
        window: [
            if ww > 0 { x0 - rect[0] } else { 0 },
            if wh > 0 { y0 - rect[1] } else { 0 },
            ww,
            wh,
        ],
        texels,
        skin,
        highlights: Vec::new(),
        crease: Vec::new(),
        feature: Vec::new(),
        local: Vec::new(),
        shade: Vec::new(),
    }
}

/// The albedo bound's reference over `mw` (the maps' window, full-resolution pixels) at
/// reduction `k`, over the preview window `at` = [x0, y0, w, h] (preview pixels of the whole
/// photo): per preview pixel the mean over the full-resolution pixels of its area inside `mw`
/// (the value itself at factor 1), with 1 in the fourth channel; zeros where it covers none, and
/// everywhere for values of another length (the preview then bounds each pixel by itself).
fn local_preview(values: &[[f32; 3]], mw: relight::Window, k: u32, at: [u32; 4]) -> Vec<[f32; 4]> {
    area_sums(values, mw, k, at)
        .into_iter()
        .map(|(sum, n)| match n {
            0 => [0.0; 4],
            1 => [sum[0], sum[1], sum[2], 1.0],
            _ => {
                let d = n as f32;
                [sum[0] / d, sum[1] / d, sum[2] / d, 1.0]
            }
        })
        .collect()
}

/// The shadows' plane ([`relight::ShadowPlanes::pixels`], over `mw`, the maps' window) at
/// reduction `k` over the preview window `at` = [x0, y0, w, h] (preview pixels of the whole
/// photo): per preview pixel the fade averaged over its area and the old light's share and the
/// grid's place averaged over the pixels of its area that have a relief (fade > 0); the values
/// themselves at factor 1.
fn shade_preview(plane: &[[f32; 4]], mw: relight::Window, k: u32, at: [u32; 4]) -> Vec<[f32; 4]> {
    if k == 1 {
        return area_sums(plane, mw, k, at)
            .into_iter()
            .map(|(v, _)| v)
            .collect();
    }
    // Each pixel's rest counted by whether it has a relief: [fade, v·s, cx·s, cy·s, s].
    let marked: Vec<[f32; 5]> = plane
        .iter()
        .map(|&[m, v, cx, cy]| {
            let s = f32::from(u8::from(m > 0.0));
            [m, v * s, cx * s, cy * s, s]
        })
        .collect();
    let area = (k * k) as f32;
    area_sums(&marked, mw, k, at)
        .into_iter()
        .map(|(v, _)| {
            if v[4] > 0.0 {
                [v[0] / area, v[1] / v[4], v[2] / v[4], v[3] / v[4]]
            } else {
                [0.0; 4]
            }
        })
        .collect()
}

/// Per preview pixel of the window `at` = [x0, y0, w, h] (preview pixels of the whole photo at
/// reduction `k`): the sum of `values` (over `fw`, full-resolution pixels) under it, added in
/// row order, and how many there were. Values of another length: nothing under any.
fn area_sums<const N: usize>(
    values: &[[f32; N]],
    fw: relight::Window,
    k: u32,
    at: [u32; 4],
) -> Vec<([f32; N], u32)> {
    let [ax, ay, aw, ah] = at;
    let mut out = vec![([0.0f32; N], 0u32); (aw * ah) as usize];
    if values.len() != fw.width as usize * fw.height as usize {
        return out;
    }
    for py in 0..ah {
        for px in 0..aw {
            let (sum, n) = &mut out[(py * aw + px) as usize];
            for y in (ay + py) * k..(ay + py + 1) * k {
                for x in (ax + px) * k..(ax + px + 1) * k {
                    if x >= fw.x0 && y >= fw.y0 && x < fw.x0 + fw.width && y < fw.y0 + fw.height {
                        let v = values[((y - fw.y0) * fw.width + (x - fw.x0)) as usize];
                        for c in 0..N {
                            sum[c] += v[c];
                        }
                        *n += 1;
                    }
                }
            }
        }
    }
    out
}

/// Values over `fw` (full-resolution pixels) at reduction `k`, over the preview window `at` =
/// [x0, y0, w, h] (preview pixels of the whole photo): per preview pixel the mean over its area
/// (0 outside `fw`; the value itself at factor 1). Values of another length: zeros.
fn mean_preview(values: &[f32], fw: relight::Window, k: u32, at: [u32; 4]) -> Vec<f32> {
    let area = (k * k) as f32;
    area_sums(values.as_chunks::<1>().0, fw, k, at)
        .into_iter()
        .map(|(sum, _)| sum[0] / area)
        .collect()
}

/// A fold guide over `fw` (full-resolution pixels) at reduction `k`, over the preview window
/// `at` = [x0, y0, w, h] (preview pixels of the whole photo): per preview pixel the normals of
/// the full-resolution pixels under it summed and renormalized, the shares averaged over its
/// area; zero where none has a normal. Empty guide: zeros.
fn fold_preview(guide: &[[f32; 4]], fw: relight::Window, k: u32, at: [u32; 4]) -> Vec<[f32; 4]> {
    let area = (k * k) as f32;
    area_sums(guide, fw, k, at)
        .into_iter()
        .map(|(g, _)| {
            let len = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
            if len <= 1e-6 {
                [0.0; 4]
            } else if k == 1 {
                // Factor 1: the guide itself, so preview and export agree exactly.
                g
            } else {
                [g[0] / len, g[1] / len, g[2] / len, g[3] / area]
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn factor_brings_the_longest_side_under_the_limit() {
        assert_eq!(factor_for(512, 512, 2048), 1);
        assert_eq!(factor_for(2048, 100, 2048), 1);
        assert_eq!(factor_for(2049, 100, 2048), 2);
        assert_eq!(factor_for(4000, 3000, 2048), 2);
        assert_eq!(factor_for(100, 9000, 2048), 5);
    }
}
