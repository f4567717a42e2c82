//! The second half of the pipeline: every face relit by the ratio image (eq. 8 and 13) in linear
//! light, blended through its soft mask, with the low-dynamic-range repair of §5.1 where the
//! ratio would amplify quantization noise or clipping; and the lit spheres that show a lighting
//! before and after (the insets of the paper's Fig. 5).

use relight_repair::RepairMode;
use relight_sh::ShRgb;

use crate::{profile, Error, FaceAnalysis, LinearImage, LoadedPhoto, Result, Window};

/// One face and the map it is relit toward.
#[derive(Clone, Copy, Debug)]
pub struct RelightJob<'a> {
    /// The analyzed face (its geometry and estimated map E).
    pub analysis: &'a FaceAnalysis,
    /// The target map E′.
    pub target: ShRgb,
}

impl<'a> RelightJob<'a> {
    /// One job per face, `faces[k]` toward `targets[k]` (the shorter list decides).
    pub fn pairs(faces: &'a [FaceAnalysis], targets: &[ShRgb]) -> Vec<RelightJob<'a>> {
        faces
            .iter()
            .zip(targets)
            .map(|(analysis, t)| RelightJob {
                analysis,
                target: *t,
            })
            .collect()
    }
}

/// Options of [`relight_faces`]. `Default` gives the values documented on each field.
#[derive(Clone, Debug)]
pub struct RelightOptions {
    /// The §5.1 repair: `Auto` repairs when pixels whose colour the ratio cannot carry cover a
    /// meaningful part of the face ([`RelightOptions::auto_rule`]).
    pub repair: RepairMode,
    /// When `Auto` repairs.
    pub auto_rule: relight_repair::AutoRule,
    /// Outlier detection thresholds.
    pub outliers: relight_repair::OutlierOptions,
    /// Texture synthesis parameters (seeded: deterministic).
    pub synthesis: relight_repair::RepairOptions,
    /// The ratio's guard and limits.
    pub ratio: relight_ratio::RatioOptions,
    /// The bound on brightening where the map is wrong about a pixel
    /// ([`relight_ratio::bound_ratio_local`]): the quantile of the face's implied albedo that is the
    /// brightest plausible one ([`FaceAnalysis::max_albedo`]; default
    /// [`relight_ratio::MAX_ALBEDO_QUANTILE`], 0.99). `None`: eq. 13 unbounded (and no
    /// [`RelightOptions::folds`] bound either).
    pub albedo_bound: Option<f32>,
    /// Bound the ratio at the face's creases and folds (the lips' line, the nostrils' wings),
    /// [`relight_ratio::bound_folds`] from a [`relight_ratio::fold_guide`] (default true; only
    /// with an albedo bound).
    pub folds: bool,
    /// Re-render the skin's specular highlights for the new light
    /// ([`relight_ratio::relight_highlights`]) instead of scaling them by the diffuse ratio
    /// (default true).
    pub highlights: bool,
}

impl Default for RelightOptions {
    fn default() -> Self {
        RelightOptions {
            repair: RepairMode::default(),
            auto_rule: Default::default(),
            outliers: Default::default(),
            synthesis: Default::default(),
            ratio: Default::default(),
            albedo_bound: Some(relight_ratio::MAX_ALBEDO_QUANTILE),
            highlights: true,
            folds: true,
        }
    }
}

/// What happened to one face.
#[derive(Clone, Debug, PartialEq)]
pub struct RelitFace {
    /// The face's number in the photo.
    pub index: usize,
    /// Share of the face's skin pixels found to be outliers (§5.1), 0..1 (0 with repair off).
    pub outlier_share: f32,
    /// Whether the repair ran and changed pixels.
    pub repaired: bool,
    /// Pixels the repair re-synthesized.
    pub repaired_pixels: usize,
    /// The repair's full report.
    pub repair: relight_repair::RepairReport,
    /// The outliers found in the face's window (`None` with repair off).
    pub outliers: Option<relight_repair::OutlierMask>,
    /// The face's window in the photo (where [`RelitFace::outliers`] lies).
    pub window: Window,
}

/// The relit photo: linear pixels (the input's outside the faces), and a report per face.
#[derive(Clone, Debug)]
pub struct Relit {
    /// The relit photo, linear, the input's size.
    pub image: LinearImage,
    /// One entry per job, in order.
    pub faces: Vec<RelitFace>,
}

impl Relit {
    /// The outliers of every face (§5.1) as an 8-bit grey image of the photo's size: 255 where a
    /// pixel was found to be an outlier, 0 elsewhere (`--save-outliers`). `None` when the repair
    /// was off, so no outliers were looked for.
    pub fn outlier_image(&self) -> Option<image::GrayImage> {
        if self.faces.iter().all(|f| f.outliers.is_none()) {
            return None;
        }
        let mut img = image::GrayImage::new(self.image.width, self.image.height);
        for face in &self.faces {
            let Some(mask) = &face.outliers else { continue };
            let win = face.window;
            for (i, v) in mask.to_gray8().into_iter().enumerate() {
                let (x, y) = (
                    win.x0 + (i % mask.width) as u32,
                    win.y0 + (i / mask.width) as u32,
                );
                if v != 0 && x < img.width() && y < img.height() {
                    img.put_pixel(x, y, image::Luma([v]));
                }
            }
        }
        Some(img)
    }
}

/// Relights every face of `photo` toward its target (eq. 8/13): I′ = I · E′(n)/E(n) inside each
/// face's window, blended by its soft mask, I + m · (I′ − I); where outliers call for it,
/// repaired first (§5.1). Faces are processed in order on the same image, so overlapping faces
/// compose. Pixels outside every mask keep their exact input values.
pub fn relight_faces(
    photo: &LoadedPhoto,
    jobs: &[RelightJob<'_>],
    opts: &RelightOptions,
) -> Result<Relit> {
    relight_faces_into(photo, photo.linear.clone(), jobs, opts)
}

/// [`relight_faces`] onto `image`: the photo's own linear pixels, moved in by a caller that does not
/// need them again (`std::mem::replace(&mut photo.linear, LinearImage::new(0, 0))`), so the
/// photo is not copied (a 12-megapixel photo is 150 MB of linear pixels). `photo` gives the
/// rest (its size, bit depth and format).
///
/// # Errors
/// As [`relight_faces`]; [`Error::Invalid`] when `image` is not the photo's size.
pub fn relight_faces_into(
    photo: &LoadedPhoto,
    mut image: LinearImage,
    jobs: &[RelightJob<'_>],
    opts: &RelightOptions,
) -> Result<Relit> {
    let (w, h) = (photo.photo.width(), photo.photo.height());
    if (image.width, image.height) != (w, h) || image.data.len() != w as usize * h as usize {
        return Err(Error::Invalid(format!(
            "relight: the linear image is {}×{}, the photo {w}×{h}",
            image.width, image.height
        )));
    }
    let mut faces = Vec::with_capacity(jobs.len());
    let quant = crate::io::quantization(photo);
    for job in jobs {
        faces.push(relight_face(&mut image, job, opts, quant)?);
    }
    Ok(Relit { image, faces })
}

fn relight_face(
    image: &mut LinearImage,
    job: &RelightJob<'_>,
    opts: &RelightOptions,
    quant: relight_repair::Quantization,
) -> Result<RelitFace> {
    let a = job.analysis;
    // The region relit: the face's maps, or its head's (`AnalyzeOptions::region`).
    let maps = a.relit_maps();
    let win = maps.window;
    let (w, h) = (win.width as usize, win.height as usize);
    let stride = image.width as usize;
    let old = &a.estimate.sh;
    let mut ratio = profile::stage("ratio (eq. 8 / 13)", || {
        relight_ratio::ratio_image((w, h), &maps.normals, old, &job.target, &opts.ratio)
    })?;
    if let Some(shadows) = &a.shadows {
        let relief = relief_of(a);
        profile::stage("shadows (eq. 8 / 13)", || {
            let (before, after) = (shadows.shares(old), shadows.shares(&job.target));
            relight_ratio::shadow_ratio(
                &mut ratio,
                &maps.normals,
                (w, h),
                |x, y, n| {
                    let (lx, ly, m) = relief(x, y)?;
                    Some((before.at(lx, ly, n, m), after.at(lx, ly, n, m)))
                },
                &opts.ratio,
            )
        })?;
    }
    let original = crate::analyze::window_pixels(image, maps);
    // Highlights first: the bound below then caps a re-rendered highlight like any pixel.
    // The face's own window inside the region's: the highlights, the fold bounds and the repair
    // act on the face's labels, which exist only there (the whole window for the face region).
    let face = Sub::face_in(win, a.maps.window);
    if opts.highlights {
        profile::stage("highlights", || {
            face.edit(&mut ratio, |part| {
                relight_ratio::relight_highlights(
                    part,
                    &face.take(&original),
                    &face.take(&maps.normals),
                    &face.take(&highlight_skin(maps)),
                    old,
                    &job.target,
                    opts.ratio.guard,
                )
            })
        })?;
    }
    if let Some(q) = opts.albedo_bound {
        let _bound = profile::Timer::new("albedo bound");
        // ρ_max from the face's own skin, whatever the region relit.
        let face_pixels = if a.region_maps.is_some() {
            std::borrow::Cow::Owned(crate::analyze::window_pixels(image, &a.maps))
        } else {
            std::borrow::Cow::Borrowed(&original)
        };
        if let Some(rho) = a.max_albedo_of(&face_pixels, opts.ratio.guard, q) {
            // Skin, the nostrils and the brows, and beyond the face (ears, neck, hair under a
            // head region): no albedo there is brighter than the face's brightest plausible
            // skin. The nostrils are skin in a cavity and the brows darker hair, but the mesh's
            // normals there point down, where a low light's E′ is bright and E dark: unbounded,
            // obama2.jpg's nostrils under sunset.exr came out 22× brighter, brighter than the
            // bounded skin around them (an orange rim; docs/notes/head.md, item 5). The inflated normals of a head region turn edge-on at
            // the silhouette, where E is small and the ratio large. Teeth and the whites of the
            // eyes (in the lips' and eyes' labels) are brighter than skin: not bounded.
            let classes = bound_classes(a);
            let local = relight_ratio::LocalMean::new(&original, &classes, w, h, albedo_cell(a));
            relight_ratio::bound_ratio_local(
                &mut ratio,
                &original,
                &classes,
                &local,
                &maps.normals,
                &job.target,
                rho,
            )?;
        }
    }
    if opts.albedo_bound.is_some() && opts.folds {
        profile::stage("fold bound", || {
            let guide = fold_guide_of(&face, &face.take(&original), maps);
            face.edit(&mut ratio, |part| {
                relight_ratio::bound_folds(part, &guide, (old, &job.target, &opts.ratio))
            })
        })?;
    }
    if opts.repair == RepairMode::Off {
        let _blend = profile::Timer::new("blend");
        relight_ratio::apply_ratio(
            &mut image.data,
            stride,
            (win.x0 as usize, win.y0 as usize, w, h),
            &ratio,
            &maps.mask,
        )?;
        return Ok(RelitFace {
            index: a.index,
            outlier_share: 0.0,
            repaired: false,
            repaired_pixels: 0,
            repair: relight_repair::RepairReport {
                mode: RepairMode::Off,
                ..Default::default()
            },
            outliers: None,
            window: win,
        });
    }
    // The §5.1 repair acts on the face's skin only: over a head it runs on the face's part of
    // the window, as it does when the face alone is relit (the same window, so the same
    // pyramid), not on the whole head's, which costs 5× as much at 12 MP.
    let repair = profile::Timer::new("repair (§5.1)");
    let sub = face;
    let normals = sub.take(&maps.normals);
    let shading: Vec<[f32; 3]> = normals.iter().map(|&n| old.eval(n)).collect();
    // The new map at each pixel: the repair synthesizes albedo × E′ where the ratio has no
    // information (E′/E with E near zero would give black or noise there).
    let new_shading: Vec<[f32; 3]> = normals
        .iter()
        .map(|&n| job.target.eval(n).map(|v| v.max(0.0)))
        .collect();
    // The estimate's robust weights lined up with the repair's window (0 off the face).
    let weights = crate::analyze::paste_into(&a.estimate.weights, a.maps.window, sub.window(win));
    // I′ = I · ratio over the repair's window (the rest of a head's is made as it is blended).
    let (sub_original, sub_ratio) = (sub.take(&original), sub.take(&ratio));
    let mut relit: Vec<[f32; 3]> = sub_original
        .iter()
        .zip(sub_ratio.iter())
        .map(|(p, r)| [p[0] * r[0], p[1] * r[1], p[2] * r[2]])
        .collect();
    let outcome = {
        let (mask, region) = (sub.take(&maps.mask), sub.take(&maps.region));
        let input = relight_repair::RepairInput::new(
            sub.w,
            sub.h,
            &sub_original,
            &relit,
            &sub_ratio,
            &shading,
            &mask,
            &region,
        )
        .with_robust_weights(&weights)
        .with_new_shading(&new_shading)
        .with_quantization(quant);
        relight_repair::run(
            &input,
            opts.repair,
            &opts.outliers,
            &opts.synthesis,
            &opts.auto_rule,
        )?
    };
    drop((sub_original, sub_ratio));
    outcome.repaired.apply(&mut relit);
    drop(repair);
    let blend = profile::Timer::new("blend");
    // Blend through the soft mask: I + m (I′ − I); m ≤ 0 leaves the pixel bit for bit.
    for row in 0..h {
        let y = win.y0 as usize + row;
        for col in 0..w {
            let i = row * w + col;
            let m = maps.mask[i];
            if m <= 0.0 {
                continue;
            }
            let v = match sub.local(col, row) {
                Some(k) => relit[k],
                None => {
                    let (p, r) = (original[i], ratio[i]);
                    [p[0] * r[0], p[1] * r[1], p[2] * r[2]]
                }
            };
            if !v.iter().all(|v| v.is_finite()) {
                continue;
            }
            let m = m.min(1.0);
            let px = &mut image.data[y * stride + win.x0 as usize + col];
            for ch in 0..3 {
                px[ch] += m * (v[ch] - px[ch]);
            }
        }
    }
    drop(blend);
    let r = outcome.report;
    // The outliers in the relit window, as the report promises.
    let outliers = outcome.outliers.map(|mut m| {
        if !sub.whole {
            let from = sub.window(win);
            m.channels = crate::analyze::paste_into(&m.channels, from, win);
            m.causes = crate::analyze::paste_into(&m.causes, from, win);
            (m.width, m.height) = (w, h);
        }
        m
    });
    Ok(RelitFace {
        index: a.index,
        outlier_share: r.outlier_share,
        repaired: r.applied,
        repaired_pixels: r.repaired_pixels,
        repair: r,
        outliers,
        window: win,
    })
}

/// The [`relight_ratio::FoldGuide`] of the face's window `face` inside the region's maps `maps`
/// (`original`: that window's pixels): creases among the face's skin, lips, nostrils and brows
/// (the eyes keep their ratio), the lips and the nostrils its folded features. Over the face's own
/// window (the labels the bounds read exist only there; at 12 MP the head's window is several
/// times the face's).
fn fold_guide_of(
    face: &Sub,
    original: &[[f32; 3]],
    maps: &crate::FaceMaps,
) -> relight_ratio::FoldGuide {
    use crate::Region;
    let normals = face.take(&maps.normals);
    let region = face.take(&maps.region);
    let is = |set: &[Region]| -> Vec<bool> {
        region
            .iter()
            .map(|&r| set.iter().any(|&s| r == s as u8))
            .collect()
    };
    let own = is(&[Region::Skin, Region::Lips, Region::Nostrils, Region::Brows]);
    let feature = is(&[Region::Lips, Region::Nostrils]);
    let skin = is(&[Region::Skin]);
    let side = face.w.max(face.h);
    relight_ratio::fold_guide(
        &relight_ratio::FoldPixels {
            original,
            normals: &normals,
            face: &own,
            feature: &feature,
            skin: &skin,
        },
        (face.w, face.h),
        (side / 100).max(3),
        (side / 20).max(6),
    )
}

/// The fold bounds' guide of a face ([`relight_ratio::FoldGuide`], per pixel of the face's own
/// window `a.maps.window` inside the window it is relit over, with the photo's own pixels): what [`RelightOptions::folds`] needs
/// beyond the new light, for a preview that bounds per pixel as [`relight_faces`] does (the
/// studio's shader: [`relight_ratio::bound_folds`] per pixel).
///
/// # Errors
/// [`Error::Invalid`] when `linear` is not the photo the analysis was made on.
pub fn fold_guide(linear: &LinearImage, a: &FaceAnalysis) -> Result<relight_ratio::FoldGuide> {
    let maps = a.relit_maps();
    let rw = maps.window;
    inside(linear, rw, "folds")?;
    let face = Sub::face_in(rw, a.maps.window);
    let original = crate::analyze::rect_pixels(linear, face.window(rw));
    Ok(fold_guide_of(&face, &original, maps))
}

/// The classes of the relit window's pixels for the albedo bound's local mean
/// ([`relight_ratio::LocalMean`]): 0 where the bound does not apply ([`albedo_bounded`]), else
/// the pixel's region label + 1 (skin, nostrils, brows and what lies beyond the face pooled
/// apart).
fn bound_classes(a: &FaceAnalysis) -> Vec<u8> {
    let beyond_face = a.region_maps.is_some();
    a.relit_maps()
        .region
        .iter()
        .map(|&r| {
            if albedo_bounded(r, beyond_face) {
                r.saturating_add(1)
            } else {
                0
            }
        })
        .collect()
}

/// The cell of the albedo bound's local mean ([`relight_ratio::LocalMean`]): 1/50 of the
/// face's own window (its longer side), at least 2 pixels: wider than a pore or a highlight's
/// streak, narrower than an eyelid whose normal is wrong.
fn albedo_cell(a: &FaceAnalysis) -> usize {
    let fw = a.maps.window;
    (fw.width.max(fw.height) as usize / 50).max(2)
}

/// What the albedo bound judges each pixel of the relit window by, `Ī`
/// ([`relight_ratio::LocalMean::reference`] of the photo's pixels, over
/// [`FaceAnalysis::relit_maps`]' window, row-major), for a preview that bounds per pixel as
/// [`relight_faces`] does (the studio's shader).
///
/// # Errors
/// [`Error::Invalid`] when `linear` is not the photo the analysis was made on.
pub fn albedo_reference(linear: &LinearImage, a: &FaceAnalysis) -> Result<Vec<[f32; 3]>> {
    let maps = a.relit_maps();
    inside(linear, maps.window, "albedo bound")?;
    let (w, h) = (maps.window.width as usize, maps.window.height as usize);
    let original = crate::analyze::window_pixels(linear, maps);
    let classes = bound_classes(a);
    Ok(
        relight_ratio::LocalMean::new(&original, &classes, w, h, albedo_cell(a))
            .reference(&original, &classes),
    )
}

/// Where a face's own relief shades the window it is relit over (`relit_maps`): for pixel
/// `(x, y)` of that window, the pixel of the face's own window and the face's mask there, which
/// fades the relief out so that the region's ratio outside the face mesh (and the transition to
/// it) is untouched; `None` where the mask is 0 or the pixel is outside the face's window.
fn relief_of(a: &FaceAnalysis) -> impl Fn(usize, usize) -> Option<(usize, usize, f32)> + Sync + '_ {
    let face = Sub::face_in(a.relit_maps().window, a.maps.window);
    let fw = a.maps.window.width as usize;
    move |x, y| {
        let i = face.local(x, y)?;
        let (lx, ly) = (i % face.w, i / face.w);
        let m = a.maps.mask[ly * fw + lx].clamp(0.0, 1.0);
        (m > 0.0).then_some((lx, ly, m))
    }
}

/// What a preview needs to cast a face's own shadows per pixel as [`relight_faces`] does
/// ([`shadow_planes`]): the parts that do not depend on the new light, and the occlusion's cells
/// to find the new light's share from.
#[derive(Clone, Debug, PartialEq)]
pub struct ShadowPlanes {
    /// Soft or hard ([`crate::FaceShadows::mode`]).
    pub mode: crate::ShadowsMode,
    /// Per pixel of the window the face is relit over (`FaceAnalysis::relit_maps`), row-major:
    /// the face's mask that fades its relief (0 where the ratio keeps its smooth value), the
    /// share of the photo's own map's light the pixel receives (`v_old` of
    /// [`relight_ratio::shadow_ratio`], [`crate::LightShares::at`]) and the pixel's place on the
    /// occlusion's grid ([`relight_shape::Occlusion::cell_place`]).
    pub pixels: Vec<[f32; 4]>,
    /// The grid's columns and rows.
    pub cells: (usize, usize),
    /// `O` of each cell, row-major ([`relight_shape::Occlusion::cell_values`]): the order-2
    /// transfer's hidden part, for [`relight_ratio::visibility`].
    pub occlusion: Vec<[f32; relight_sh::SH_COUNT]>,
    /// Horizons a cell.
    pub azimuths: usize,
    /// Each cell's horizon angles ([`relight_shape::Occlusion::horizon_angles`]), for a hard
    /// light's share ([`relight_shape::Occlusion::light`] with [`crate::PENUMBRA`]).
    pub horizons: Vec<f32>,
    /// The hard light's angular radius, radians ([`crate::PENUMBRA`]).
    pub penumbra: f32,
    /// The least share of the photo's light the ratio divides by
    /// ([`relight_ratio::LEAST_VISIBLE`]).
    pub least_visible: f32,
}

/// The planes of a face's own shadows ([`ShadowPlanes`]) for a preview that casts them as the
/// export does (the studio's shader); `None` for an analysis without shadows.
pub fn shadow_planes(a: &FaceAnalysis) -> Option<ShadowPlanes> {
    use rayon::prelude::*;
    let shadows = a.shadows.as_ref()?;
    let maps = a.relit_maps();
    let w = maps.window.width as usize;
    let before = shadows.shares(&a.estimate.sh);
    let relief = relief_of(a);
    let occ = &shadows.occlusion;
    let pixels = maps
        .normals
        .par_iter()
        .enumerate()
        .map(|(i, &n)| {
            if !(n[0] + n[1] + n[2]).is_finite() {
                return [0.0; 4];
            }
            match relief(i % w.max(1), i / w.max(1)) {
                Some((lx, ly, m)) => {
                    let (cx, cy) = occ.cell_place(lx, ly);
                    [m, before.at(lx, ly, n, m), cx, cy]
                }
                None => [0.0; 4],
            }
        })
        .collect();
    Some(ShadowPlanes {
        mode: shadows.mode,
        pixels,
        cells: occ.cell_count(),
        occlusion: occ.cell_values().to_vec(),
        azimuths: occ.azimuths(),
        horizons: occ.horizon_angles(),
        penumbra: crate::PENUMBRA,
        least_visible: relight_ratio::LEAST_VISIBLE,
    })
}

/// A rectangle of a region's window (row-major): the face's part of a head's maps.
#[derive(Clone, Copy, Debug)]
struct Sub {
    x0: usize,
    y0: usize,
    w: usize,
    h: usize,
    /// The region window's width.
    stride: usize,
    /// Whether it is the whole window (then [`Sub::take`] borrows).
    whole: bool,
}

impl Sub {
    /// The face's window `fw` within the region's `rw` (which contains it).
    fn face_in(rw: Window, fw: Window) -> Sub {
        let x0 = fw.x0.saturating_sub(rw.x0).min(rw.width) as usize;
        let y0 = fw.y0.saturating_sub(rw.y0).min(rw.height) as usize;
        let w = (fw.width as usize).min(rw.width as usize - x0);
        let h = (fw.height as usize).min(rw.height as usize - y0);
        let stride = rw.width as usize;
        Sub {
            x0,
            y0,
            w,
            h,
            stride,
            whole: x0 == 0 && y0 == 0 && w == stride && h == rw.height as usize,
        }
    }

    /// Index in this rectangle of pixel (x, y) of the region's window, if it lies inside.
    #[inline]
    fn local(&self, x: usize, y: usize) -> Option<usize> {
        let (lx, ly) = (x.wrapping_sub(self.x0), y.wrapping_sub(self.y0));
        (lx < self.w && ly < self.h).then(|| ly * self.w + lx)
    }

    /// This rectangle of a map of the region's window.
    fn take<'a, T: Copy>(&self, v: &'a [T]) -> std::borrow::Cow<'a, [T]> {
        if self.whole {
            return std::borrow::Cow::Borrowed(v);
        }
        let mut out = Vec::with_capacity(self.w * self.h);
        for y in self.y0..self.y0 + self.h {
            let row = y * self.stride + self.x0;
            out.extend_from_slice(&v[row..row + self.w]);
        }
        std::borrow::Cow::Owned(out)
    }

    /// Runs `f` on this rectangle of `v`: in place when it is the whole window, else on a copy
    /// written back.
    fn edit<T: Copy, R>(&self, v: &mut [T], f: impl FnOnce(&mut [T]) -> R) -> R {
        if self.whole {
            return f(v);
        }
        let mut part = self.take(v).into_owned();
        let r = f(&mut part);
        self.put(&part, v);
        r
    }

    /// Writes `part` (this rectangle's values) back into `v`.
    fn put<T: Copy>(&self, part: &[T], v: &mut [T]) {
        for (r, y) in (self.y0..self.y0 + self.h).enumerate() {
            let row = y * self.stride + self.x0;
            v[row..row + self.w].copy_from_slice(&part[r * self.w..(r + 1) * self.w]);
        }
    }

    /// This rectangle in the photo, for a region window `rw`.
    fn window(&self, rw: Window) -> Window {
        Window {
            x0: rw.x0 + self.x0 as u32,
            y0: rw.y0 + self.y0 as u32,
            width: self.w as u32,
            height: self.h as u32,
        }
    }
}

/// The pixels whose highlights [`RelightOptions::highlights`] re-renders: the face's skin.
fn highlight_skin(maps: &crate::FaceMaps) -> Vec<bool> {
    maps.region
        .iter()
        .map(|&r| r == crate::Region::Skin as u8)
        .collect()
}

/// The photo's specular highlight at every pixel of the face's own window (`a.maps.window`,
/// inside the window `a` is relit over, [`FaceAnalysis::relit_maps`]; the skin it is found on
/// lies there): the whiteness above ordinary skin that
/// [`RelightOptions::highlights`] re-renders with the light of its mirror direction
/// ([`relight_ratio::highlight_amounts`]), linear, 0 where there is none; with the photo's own
/// pixels, as the first face relit sees them. For a preview that relights per pixel as
/// [`relight_faces`] does (the studio's shader): there a channel's highlight is
/// `sp = min(amount, I)`, relit by [`relight_ratio::specular_ratio`], the rest by the diffuse
/// ratio.
///
/// # Errors
/// [`Error::Invalid`] when `linear` is not the photo the analysis was made on.
pub fn highlight_amounts(linear: &LinearImage, a: &FaceAnalysis) -> Result<Vec<f32>> {
    let maps = a.relit_maps();
    let rw = maps.window;
    inside(linear, rw, "highlights")?;
    let sub = Sub::face_in(rw, a.maps.window);
    let original = crate::analyze::rect_pixels(linear, sub.window(rw));
    let (amounts, _) = relight_ratio::highlight_amounts(
        &original,
        &sub.take(&maps.normals),
        &sub.take(&highlight_skin(maps)),
        &a.estimate.sh,
    )?;
    Ok(amounts)
}

/// `Err` when the face's window `win` is not inside the photo `linear` (an analysis of another).
fn inside(linear: &LinearImage, win: Window, what: &str) -> Result<()> {
    if win.x0 + win.width > linear.width || win.y0 + win.height > linear.height {
        return Err(Error::Invalid(format!(
            "{what}: the face's window reaches past the {}×{} photo",
            linear.width, linear.height
        )));
    }
    Ok(())
}

/// Whether the albedo bound ([`relight_ratio::bound_ratio`]) applies to a pixel of region `r`:
/// the labels whose albedo is never above the face skin's (skin, nostrils, brows; `Outside`
/// too when the region relit reaches beyond the face). The studio's preview bounds the same
/// pixels, so that preview = export.
pub fn albedo_bounded(r: u8, beyond_face: bool) -> bool {
    use crate::Region;
    r == Region::Skin as u8
        || r == Region::Nostrils as u8
        || r == Region::Brows as u8
        || (beyond_face && r == Region::Outside as u8)
}
