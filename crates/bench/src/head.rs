//! Ground truth for the whole head (issue 13, item 6): the Lee Perry-Smith head scan of the
//! reference data, rendered with its real albedo and its true normals under directional lights
//! with ambient (E(n) = a + c · max(0, n · d), so the light is not band-limited), saved as the
//! 8-bit sRGB PNG a camera would give, and relit by the pipeline a user gets — detector, face
//! mesh, estimate (eq. 16), the head's matte and normals where the region asks for them, the
//! ratio image (eq. 8 for rotation, eq. 13 for transfer), the bound and the §5.1 repair — then
//! compared with the render under the target light.
//!
//! Scored over three sets of pixels of the scan: the **whole head** (every pixel the scan
//! covers above the shoulders: face, forehead, scalp, ears, neck), the **face** (inside the face mesh's mask) and the
//! **rest of the head** (the whole head outside that mask), each beside the identity (the input
//! photo left as it is). The Yale B bench cannot see the rest of the head: it measures inside the
//! mask only.
//!
//! The render has no cast shadows (the scan is rasterized, not ray traced), so what this measures
//! is the ratio image's attached shading, its edges and its geometry, not shadowing.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::Context as _;
use relight::{
    estimate_face_with, relight_faces, target, AnalyzeOptions, BackMode, EstimateOptions,
    FaceAnalysis, FaceMaps, FaceShape, Geometry, Keep, Limits, LinearImage, LoadedPhoto,
    NormalsMode, RelightJob, RelightOptions, RelightRegion, Relighter, Rotation, ShadowsMode,
    Transfer,
};
use relight_testdata::headscan::{self, Head};
use serde::Serialize;

use crate::metrics::psnr;

/// Linear grey of the background behind the head.
pub const BACKGROUND: f32 = 0.18;
/// Yaw steps of the rotation task, degrees.
pub const YAWS: [f32; 6] = [-55.0, -35.0, -20.0, 20.0, 35.0, 55.0];
/// The regions compared: the face alone and the whole head.
pub const REGIONS: [RelightRegion; 2] = [RelightRegion::Face, RelightRegion::Head];

/// One light of the benchmark: a directional light with ambient.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Light {
    /// Its name in the report.
    pub name: &'static str,
    /// Degrees toward the image's right (0: from the camera).
    pub azimuth: f32,
    /// Degrees up.
    pub elevation: f32,
    /// Linear colour of the directional part.
    pub colour: [f32; 3],
    /// Linear colour of the ambient part.
    pub ambient: [f32; 3],
}

/// The lights every photo of the benchmark is rendered under.
pub const LIGHTS: [Light; 5] = [
    Light {
        name: "key left",
        azimuth: -45.0,
        elevation: 20.0,
        colour: [0.8, 0.75, 0.7],
        ambient: [0.18, 0.18, 0.19],
    },
    Light {
        name: "key right",
        azimuth: 45.0,
        elevation: 15.0,
        colour: [0.72, 0.74, 0.8],
        ambient: [0.2, 0.19, 0.18],
    },
    Light {
        name: "front",
        azimuth: 0.0,
        elevation: 25.0,
        colour: [0.7, 0.7, 0.7],
        ambient: [0.25, 0.25, 0.25],
    },
    Light {
        name: "side left",
        azimuth: -70.0,
        elevation: 5.0,
        colour: [0.85, 0.7, 0.55],
        ambient: [0.12, 0.12, 0.13],
    },
    Light {
        name: "top",
        azimuth: 10.0,
        elevation: 55.0,
        colour: [0.7, 0.72, 0.75],
        ambient: [0.2, 0.2, 0.2],
    },
];

impl Light {
    /// The unit direction toward the light, camera frame (x right, y up, z to the viewer).
    pub fn direction(&self) -> [f32; 3] {
        let (a, e) = (self.azimuth.to_radians(), self.elevation.to_radians());
        [a.sin() * e.cos(), e.sin(), a.cos() * e.cos()]
    }

    /// The irradiance at normal `n` with the light coming from `d`.
    fn irradiance(&self, d: [f32; 3], n: [f32; 3]) -> [f32; 3] {
        let c = (n[0] * d[0] + n[1] * d[1] + n[2] * d[2]).max(0.0);
        [0, 1, 2].map(|k| self.ambient[k] + self.colour[k] * c)
    }
}

/// PSNR (dB, linear values, peak 1) over the three sets of pixels.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct Areas {
    /// Every pixel the scan covers.
    pub whole: f64,
    /// Inside the face mesh's mask.
    pub face: f64,
    /// The whole head outside the face mesh's mask.
    pub rest: f64,
}

/// One comparison: a relit photo against the render under the target light.
#[derive(Clone, Debug, Serialize)]
pub struct Case {
    /// `transfer` or `rotation`.
    pub task: &'static str,
    /// The light of the input photo.
    pub from: &'static str,
    /// The light of the target: another light's name, or the yaw in degrees.
    pub to: String,
    /// `face` or `head`.
    pub region: &'static str,
    /// The relit photo's PSNR.
    pub relit: Areas,
    /// The input photo's PSNR (the identity).
    pub identity: Areas,
}

/// The medians of one task and region.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// `transfer`, `rotation`, or `rotation yaw ±D`.
    pub task: String,
    /// `face` or `head`.
    pub region: &'static str,
    /// How many cases.
    pub n: usize,
    /// Median PSNR of the relit photos.
    pub relit: Areas,
    /// Median PSNR of the identity.
    pub identity: Areas,
}

impl Summary {
    /// The header of the table [`Summary`]'s `Display` rows make.
    pub const HEADER: &'static str =
        "task                 region    n |  whole   face   rest |  id.wh  id.fc  id.rs";
}

impl std::fmt::Display for Summary {
    /// One row of the table: task, region, cases, then the relit and the identity medians.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{:<20} {:<6} {:>4} | {:>6.2} {:>6.2} {:>6.2} | {:>6.2} {:>6.2} {:>6.2}",
            self.task,
            self.region,
            self.n,
            self.relit.whole,
            self.relit.face,
            self.relit.rest,
            self.identity.whole,
            self.identity.face,
            self.identity.rest
        )
    }
}

/// Everything a run measured.
#[derive(Clone, Debug, Serialize)]
pub struct HeadRun {
    /// Side of the rendered photo, pixels.
    pub size: usize,
    /// Pixels of the whole head, of the face and of the rest of the head.
    pub pixels: [usize; 3],
    /// The lights.
    pub lights: Vec<Light>,
    /// The rotation task's back assumption.
    pub rotation_back: &'static str,
    /// Whether the scan's true normals stood in for the pipeline's ([`HeadOptions::scan_normals`]).
    pub scan_normals: bool,
    /// The face's normals ([`HeadOptions::normals`]).
    pub normals: &'static str,
    /// The face's own shadows ([`HeadOptions::shadows`]).
    pub shadows: &'static str,
    /// The face's normals against the scan's over the face's skin (mask ≥ 0.5, every rendered
    /// photo's analysis pooled): median and 90th percentile, degrees.
    pub normal_error_deg: [f64; 2],
    /// Every comparison.
    pub cases: Vec<Case>,
    /// Medians per task and region, then per rotation step.
    pub summaries: Vec<Summary>,
}

/// The run's options.
#[derive(Clone, Debug)]
pub struct HeadOptions {
    /// Side of the rendered photo in pixels.
    pub size: usize,
    /// The relighting options (repair, bound), as for the relighting commands.
    pub relight: RelightOptions,
    /// A diagnostic: the scan's true normals in place of the pipeline's (the face mesh's for the
    /// estimate, the head geometry's for the ratio), so that what is left is the method's own
    /// error and the difference to a normal run the geometry's share.
    pub scan_normals: bool,
    /// The face's normals: the mesh's or refined from the rendered photo's shading.
    pub normals: NormalsMode,
    /// The face's own shadows (the render has none: this measures what modelling them costs
    /// a photo without cast shadows).
    pub shadows: ShadowsMode,
    /// The back assumption (§6) of the rotation task; `relight rotate`'s default is dark.
    /// (Transfer uses `relight transfer`'s, none.)
    pub rotation_back: BackMode,
    /// Write each case as a PNG into this folder (which must exist): the input photo, the relit
    /// photo and the target render side by side.
    pub save: Option<std::path::PathBuf>,
}

impl Default for HeadOptions {
    fn default() -> Self {
        HeadOptions {
            size: 640,
            relight: RelightOptions::default(),
            scan_normals: false,
            normals: NormalsMode::Mesh,
            shadows: ShadowsMode::Off,
            rotation_back: BackMode::Dark,
            save: None,
        }
    }
}

/// Renders, relights and scores the scan in the folder `scan`.
pub fn run(relighter: &Relighter, scan: &Path, opts: &HeadOptions) -> anyhow::Result<HeadRun> {
    let head = headscan::load(scan, opts.size)?;
    let n = opts.size;
    let photos: Vec<LoadedPhoto> = LIGHTS
        .iter()
        .map(|l| photo(&head, n, |x| l.irradiance(l.direction(), x)))
        .collect::<anyhow::Result<_>>()?;
    // The backs of the commands' defaults: none for `relight transfer`, dark for `relight rotate`.
    let analyze = |p: &LoadedPhoto, back: BackMode| -> anyhow::Result<FaceAnalysis> {
        let mut faces = relighter.analyze(
            p,
            &AnalyzeOptions {
                back,
                region: RelightRegion::Head,
                normals: opts.normals,
                shadows: opts.shadows,
                ..AnalyzeOptions::default()
            },
        )?;
        anyhow::ensure!(
            faces.len() == 1,
            "{} faces found in the rendered head (expected 1)",
            faces.len()
        );
        let a = faces.remove(0);
        if opts.scan_normals {
            return with_scan_normals(p, &a, &head, back, opts.shadows);
        }
        Ok(a)
    };
    let for_transfer: Vec<FaceAnalysis> = photos
        .iter()
        .map(|p| analyze(p, BackMode::None))
        .collect::<anyhow::Result<_>>()
        .context("analyzing the rendered head")?;
    // The same geometry (mesh, matte, head) estimated again under the rotation's back.
    let for_rotation: Vec<FaceAnalysis> = photos
        .iter()
        .zip(&for_transfer)
        .map(|(p, a)| {
            let g = Geometry {
                face: a.face.clone(),
                maps: a.maps.clone(),
            };
            let eopts = EstimateOptions {
                back: opts.rotation_back,
                ..EstimateOptions::default()
            };
            // The maps are the analysis's (refined already where asked): only the shadows.
            let shape = FaceShape {
                normals: NormalsMode::Mesh,
                shadows: opts.shadows,
            };
            let mut b = estimate_face_with(p, &g, &eopts, shape)?;
            b.region_maps.clone_from(&a.region_maps);
            Ok(b)
        })
        .collect::<anyhow::Result<_>>()
        .context("estimating the rendered head")?;
    let sets = Sets::new(&head, &for_transfer[0]);
    let normal_error_deg = normal_error(&head, &for_transfer);

    let mut cases = Vec::new();
    for (i, (from, photo_i)) in LIGHTS.iter().zip(&photos).enumerate() {
        for (j, to) in LIGHTS.iter().enumerate() {
            if i == j {
                continue;
            }
            let truth = &photos[j].linear;
            let target = target::transferred(
                &for_transfer[i],
                &for_transfer[j].estimate.sh,
                Keep::default(),
            );
            let identity = sets.score(&photo_i.linear, truth);
            for region in REGIONS {
                let out = relit(photo_i, &for_transfer[i], region, target, &opts.relight)?;
                let name = format!("transfer {} to {} {}", from.name, to.name, region.name());
                save(opts, &name, [&photo_i.linear, &out, truth])?;
                cases.push(Case {
                    task: "transfer",
                    from: from.name,
                    to: to.name.to_string(),
                    region: region.name(),
                    relit: sets.score(&out, truth),
                    identity,
                });
            }
        }
        for yaw in YAWS {
            let rot = Rotation::new(yaw, 0.0, 0.0)?;
            let d = rot.turn(from.direction());
            let truth = photo(&head, n, |x| from.irradiance(d, x))?.linear;
            let a = &for_rotation[i];
            let target = target::rotated(&a.estimate, rot);
            let identity = sets.score(&photo_i.linear, &truth);
            for region in REGIONS {
                let out = relit(photo_i, a, region, target, &opts.relight)?;
                let name = format!("rotation {} yaw {yaw:+} {}", from.name, region.name());
                save(opts, &name, [&photo_i.linear, &out, &truth])?;
                cases.push(Case {
                    task: "rotation",
                    from: from.name,
                    to: format!("{yaw:+}"),
                    region: region.name(),
                    relit: sets.score(&out, &truth),
                    identity,
                });
            }
        }
    }
    let summaries = summarize(&cases);
    Ok(HeadRun {
        size: n,
        pixels: [sets.whole.len(), sets.face.len(), sets.rest.len()],
        lights: LIGHTS.to_vec(),
        scan_normals: opts.scan_normals,
        normals: opts.normals.name(),
        shadows: opts.shadows.name(),
        normal_error_deg,
        rotation_back: opts.rotation_back.name(),
        cases,
        summaries,
    })
}

/// `--save`: the input, the relit photo and the target side by side as `NAME.png` (spaces as
/// dashes) in the folder of [`HeadOptions::save`], if any.
fn save(opts: &HeadOptions, name: &str, images: [&LinearImage; 3]) -> anyhow::Result<()> {
    let Some(dir) = &opts.save else {
        return Ok(());
    };
    let (w, h) = (images[0].width, images[0].height);
    let sheet = image::RgbImage::from_fn(3 * w, h, |x, y| {
        srgb8(images[(x / w) as usize].data[(y * w + x % w) as usize])
    });
    let path = dir.join(format!("{}.png", name.replace(' ', "-")));
    relight::save_png(sheet, &path, &[], true)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// The median and 90th percentile of the angle between the analyses' face normals and the
/// scan's, over the face's skin (mask ≥ 0.5) where the scan covers the pixel.
fn normal_error(head: &Head, analyses: &[FaceAnalysis]) -> [f64; 2] {
    let n = head.n;
    let mut deg = Vec::new();
    for a in analyses {
        let m = &a.maps;
        let w = m.window;
        for (i, nrm) in m.normals.iter().enumerate() {
            let (x, y) = (
                w.x0 as usize + i % w.width as usize,
                w.y0 as usize + i / w.width as usize,
            );
            if m.mask[i] < 0.5 || m.region[i] != relight::Region::Skin as u8 {
                continue;
            }
            if x < n && y < n && head.covered[y * n + x] {
                let t = head.normals[y * n + x];
                let c = (nrm[0] * t[0] + nrm[1] * t[1] + nrm[2] * t[2]).clamp(-1.0, 1.0);
                deg.push(f64::from(c.acos().to_degrees()));
            }
        }
    }
    if deg.is_empty() {
        return [f64::NAN; 2];
    }
    deg.sort_by(f64::total_cmp);
    let q = |p: f64| deg[((deg.len() - 1) as f64 * p).round() as usize];
    [q(0.5), q(0.9)]
}

/// The analysis `a` with the scan's normals wherever the scan covers a pixel of its maps (the
/// face's and the head's), the map estimated again from them.
fn with_scan_normals(
    photo: &LoadedPhoto,
    a: &FaceAnalysis,
    head: &Head,
    back: BackMode,
    shadows: ShadowsMode,
) -> anyhow::Result<FaceAnalysis> {
    let n = head.n;
    let put = |maps: &mut FaceMaps| {
        let w = maps.window;
        for (i, nrm) in maps.normals.iter_mut().enumerate() {
            let (x, y) = (
                w.x0 as usize + i % w.width as usize,
                w.y0 as usize + i / w.width as usize,
            );
            if x < n && y < n && head.covered[y * n + x] && *nrm != [0.0; 3] {
                *nrm = head.normals[y * n + x];
            }
        }
    };
    let mut g = Geometry {
        face: a.face.clone(),
        maps: a.maps.clone(),
    };
    put(&mut g.maps);
    let eopts = EstimateOptions {
        back,
        ..EstimateOptions::default()
    };
    let shape = FaceShape {
        normals: NormalsMode::Mesh,
        shadows,
    };
    let mut b = estimate_face_with(photo, &g, &eopts, shape)?;
    b.index = a.index;
    b.faces_found = a.faces_found;
    b.region_maps = a.region_maps.clone().map(|mut m| {
        put(&mut m);
        m
    });
    Ok(b)
}

/// The medians per task and region, then per rotation step and region.
fn summarize(cases: &[Case]) -> Vec<Summary> {
    let mut groups: BTreeMap<(u8, String, &'static str), Vec<&Case>> = BTreeMap::new();
    for c in cases {
        let order = u8::from(c.task == "rotation");
        groups
            .entry((order, c.task.to_string(), c.region))
            .or_default()
            .push(c);
        if c.task == "rotation" {
            groups
                .entry((2, format!("rotation yaw {}", c.to), c.region))
                .or_default()
                .push(c);
        }
    }
    let median = |v: &mut Vec<f64>| -> f64 {
        v.sort_by(f64::total_cmp);
        let k = v.len();
        if k % 2 == 1 {
            v[k / 2]
        } else {
            (v[k / 2 - 1] + v[k / 2]) / 2.0
        }
    };
    let areas = |cs: &[&Case], pick: fn(&Case) -> Areas| -> Areas {
        let mut w: Vec<f64> = cs.iter().map(|c| pick(c).whole).collect();
        let mut f: Vec<f64> = cs.iter().map(|c| pick(c).face).collect();
        let mut r: Vec<f64> = cs.iter().map(|c| pick(c).rest).collect();
        Areas {
            whole: median(&mut w),
            face: median(&mut f),
            rest: median(&mut r),
        }
    };
    let mut out: Vec<Summary> = groups
        .into_iter()
        .map(|((_, task, region), cs)| Summary {
            task,
            region,
            n: cs.len(),
            relit: areas(&cs, |c| c.relit),
            identity: areas(&cs, |c| c.identity),
        })
        .collect();
    // Rotation steps in the order of YAWS, not of their names.
    out.sort_by(|a, b| {
        let key = |s: &Summary| {
            s.task
                .strip_prefix("rotation yaw ")
                .and_then(|y| y.parse::<f32>().ok())
                .unwrap_or(f32::NEG_INFINITY)
        };
        let rank = |s: &Summary| match s.task.as_str() {
            "transfer" => 0,
            "rotation" => 1,
            _ => 2,
        };
        (rank(a), key(a))
            .partial_cmp(&(rank(b), key(b)))
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    out
}

/// The photo relit toward `target` over `region`.
fn relit(
    photo: &LoadedPhoto,
    a: &FaceAnalysis,
    region: RelightRegion,
    target: relight::ShRgb,
    opts: &RelightOptions,
) -> anyhow::Result<LinearImage> {
    let face_only;
    let analysis = if region == RelightRegion::Face {
        // The same analysis without the head's maps is what `--region face` analyzes.
        face_only = FaceAnalysis {
            region_maps: None,
            ..a.clone()
        };
        &face_only
    } else {
        a
    };
    let jobs = [RelightJob { analysis, target }];
    Ok(relight_faces(photo, &jobs, opts)?.image)
}

/// The head under the irradiance `e` on a grey background, as the 8-bit sRGB PNG a camera would
/// give, decoded like any photo.
fn photo(head: &Head, n: usize, e: impl Fn([f32; 3]) -> [f32; 3]) -> anyhow::Result<LoadedPhoto> {
    let lin = head.render(e);
    let img = image::RgbImage::from_fn(n as u32, n as u32, |x, y| {
        let i = y as usize * n + x as usize;
        srgb8(if head.covered[i] {
            lin[i]
        } else {
            [BACKGROUND; 3]
        })
    });
    let mut png = Vec::new();
    image::DynamicImage::ImageRgb8(img)
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .context("encoding the rendered head")?;
    Ok(LoadedPhoto::decode(&png, &Limits::default(), None)?)
}

/// The first row of the shoulders: the scan is a bust, and its shoulders and chest are not the
/// head. Below the widest row of the head (at the ears) the silhouette narrows to the neck; the
/// shoulders begin where it is again wider than 1.5 × the neck's narrowest row.
fn neck_base(head: &Head) -> usize {
    let n = head.n;
    let width: Vec<usize> = (0..n)
        .map(|y| {
            head.covered[y * n..(y + 1) * n]
                .iter()
                .filter(|&&c| c)
                .count()
        })
        .collect();
    let Some(top) = width.iter().position(|&w| w > 0) else {
        return n;
    };
    // The head's widest row within its first 45 % of the scan's height (the bust is taller than
    // the head), then the narrowest row below it before the silhouette widens past the head.
    let rows = width.len() - top;
    let head_rows = top..top + rows * 45 / 100;
    let widest = head_rows.clone().max_by_key(|&y| width[y]).unwrap_or(top);
    let mut neck = widest;
    for y in widest..n {
        if width[y] < width[neck] {
            neck = y;
        }
        if width[y] > width[widest] {
            break;
        }
    }
    (neck..n)
        .find(|&y| width[y] * 2 > width[neck] * 3)
        .unwrap_or(n)
}

/// A linear pixel as the 8-bit sRGB a camera writes (clipped to [0, 1]).
fn srgb8(v: [f32; 3]) -> image::Rgb<u8> {
    image::Rgb(v.map(|c| (Transfer::Srgb.from_linear(c.clamp(0.0, 1.0)) * 255.0).round() as u8))
}

/// The three sets of pixels, as photo indices, and their masks.
struct Sets {
    whole: Vec<usize>,
    face: Vec<usize>,
    rest: Vec<usize>,
    masks: [Vec<f32>; 3],
}

impl Sets {
    fn new(head: &Head, a: &FaceAnalysis) -> Sets {
        let n = head.n;
        let mut in_face = vec![false; n * n];
        let w = a.maps.window;
        for (i, &m) in a.maps.mask.iter().enumerate() {
            let (x, y) = (
                w.x0 as usize + i % w.width as usize,
                w.y0 as usize + i / w.width as usize,
            );
            if m >= crate::metrics::INSIDE && x < n && y < n {
                in_face[y * n + x] = true;
            }
        }
        let bottom = neck_base(head);
        let whole: Vec<usize> = (0..bottom * n).filter(|&p| head.covered[p]).collect();
        let (face, rest): (Vec<usize>, Vec<usize>) = whole.iter().partition(|&&p| in_face[p]);
        let mask = |sel: &[usize]| {
            let mut m = vec![0.0f32; n * n];
            for &p in sel {
                m[p] = 1.0;
            }
            m
        };
        let masks = [mask(&whole), mask(&face), mask(&rest)];
        Sets {
            whole,
            face,
            rest,
            masks,
        }
    }

    fn score(&self, out: &LinearImage, truth: &LinearImage) -> Areas {
        let p = |m: &[f32]| psnr(&out.data, &truth.data, m).unwrap_or(f64::NAN);
        Areas {
            whole: p(&self.masks[0]),
            face: p(&self.masks[1]),
            rest: p(&self.masks[2]),
        }
    }
}
