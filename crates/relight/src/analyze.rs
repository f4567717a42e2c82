//! Finding each face's geometry and estimating its radiance environment map: the first half of
//! the paper's pipeline (§4, eq. 16, with the §6 back-hemisphere assumption). The geometry comes
//! from the face models, or from a landmark file (the paper's manual route: user feature points
//! fitted with a generic face mesh, or a 468-point file written by `relight geometry`).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use relight_envmap::{BackMode, Estimate, EstimateOptions};
use relight_face::{Face, FaceFinder, FaceMaps, ModelLoading, Region, Window};
use relight_head::matte::{MatteError, Matting};
use relight_head::{head_geometry_in_photo, matte_windows, Extent, GeometryOptions, HeadMaps};

use crate::{profile, Error, LinearImage, LoadedPhoto, PartialPhoto, Photo, Result, Transfer};

/// Loads the face models once and analyzes photos. Cheap to create: the models are loaded on the
/// first photo that needs detection (a landmark file needs none). Shareable across threads.
#[derive(Debug, Default)]
pub struct Relighter {
    /// The models, or why they failed to load; loaded once even when several threads ask at
    /// the same time (the others wait).
    finder: OnceLock<std::result::Result<FaceFinder, relight_face::FaceError>>,
    loading: ModelLoading,
    /// The person matte's models, loaded on the first photo relit beyond the face.
    matting: OnceLock<std::result::Result<Matting, MatteError>>,
}

/// Which faces to analyze.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum FaceSelect {
    /// Every face found (largest first).
    #[default]
    All,
    /// Only face `i` (0 = the largest).
    Index(usize),
}

/// A landmark file's bytes and where they came from (for messages).
#[derive(Clone, Debug)]
pub struct LandmarkInput {
    /// The file name, for messages.
    pub path: PathBuf,
    /// Its contents.
    pub bytes: Vec<u8>,
}

impl LandmarkInput {
    /// Reads a landmark file (a 468-point file or feature points; see `relight_face::landmarks_file`).
    pub fn read(path: &Path) -> Result<LandmarkInput> {
        // Landmark files are small; refuse anything that is clearly not one before reading it.
        const MAX: u64 = 64 << 20;
        let meta = std::fs::metadata(path).map_err(|e| Error::Landmarks {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        if meta.len() > MAX {
            return Err(Error::Landmarks {
                path: path.to_path_buf(),
                message: format!("{} bytes is too large for a landmark file", meta.len()),
            });
        }
        let bytes = std::fs::read(path).map_err(|e| Error::Landmarks {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        Ok(LandmarkInput {
            path: path.to_path_buf(),
            bytes,
        })
    }
}

/// Which pixels the ratio image relights around each face (the estimation trusts only face
/// skin in every case).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum RelightRegion {
    /// The face mesh's soft mask only.
    Face,
    /// The whole head (the default): face, forehead, hair, ears and neck, with normals from
    /// `relight-head` (the mesh where it is, a surface inflated from the person matte
    /// elsewhere); the edge to the background follows the matte.
    #[default]
    Head,
    /// Everything under the person matte nearest this face: the head, shoulders and clothes.
    Person,
}

impl RelightRegion {
    /// Every region, in the order the command line lists them.
    pub const ALL: [RelightRegion; 3] = [
        RelightRegion::Face,
        RelightRegion::Head,
        RelightRegion::Person,
    ];

    /// The lower-case name used on the command line ("face", "head", "person").
    pub fn name(self) -> &'static str {
        match self {
            RelightRegion::Face => "face",
            RelightRegion::Head => "head",
            RelightRegion::Person => "person",
        }
    }

    /// Parses [`RelightRegion::name`].
    pub fn from_name(s: &str) -> Option<RelightRegion> {
        RelightRegion::ALL.into_iter().find(|r| r.name() == s)
    }

    /// One line saying what the region is, for a command line's help.
    pub fn describe(self) -> &'static str {
        match self {
            RelightRegion::Face => "The face mesh's soft mask only",
            RelightRegion::Head => {
                "The whole head: face, forehead, hair, ears and neck, up to the person matte's edge"
            }
            RelightRegion::Person => {
                "Everything under the person matte: head, shoulders and clothes"
            }
        }
    }
}

/// How to analyze a photo. `Default`: detect every face, [`BackMode::Auto`], region face.
#[derive(Clone, Debug)]
pub struct AnalyzeOptions {
    /// Geometry from a landmark file instead of the detector.
    pub landmarks: Option<LandmarkInput>,
    /// Which faces.
    pub face: FaceSelect,
    /// The §6 assumption behind the face.
    pub back: BackMode,
    /// Which pixels around each face are relit.
    pub region: RelightRegion,
    /// The face's normals: the mesh's, or refined from the photo's shading.
    pub normals: NormalsMode,
    /// The face's own shadows: off (the smooth irradiance `E(n)` of eq. 16 and 8), soft or hard
    /// ([`ShadowsMode`]: from the face's depth, in the estimate and in the ratio).
    pub shadows: ShadowsMode,
}

impl Default for AnalyzeOptions {
    fn default() -> Self {
        AnalyzeOptions {
            landmarks: None,
            face: FaceSelect::All,
            back: BackMode::Auto,
            region: RelightRegion::Head,
            normals: NormalsMode::Mesh,
            shadows: ShadowsMode::Off,
        }
    }
}

/// Whether the face's own shadows are modelled, and how.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum ShadowsMode {
    /// The smooth irradiance `E(n_p)` of eq. 16 and eq. 8/13: no pixel is hidden from any light.
    #[default]
    Off,
    /// What the face's depth hides of each pixel's sky as order-2 transfer vectors
    /// ([`relight_shape::occlusion`], Sloan et al. 2002): `E(p) = Σ c_i (Y_i(n) − O_i(p))` —
    /// soft, as an order-2 light's lobe is broad.
    Soft,
    /// The map's dominant distant light ([`relight_ratio::DominantLight`]) hidden where it lies
    /// below the face's horizon ([`relight_shape::Occlusion::light`], a penumbra of
    /// [`PENUMBRA`]): `E(p) = E(n) − β max(n · d, 0) (1 − V(p, d))` — the nose's and the brows'
    /// cast shadows under a side light.
    Hard,
}

/// The dominant light's angular radius for [`ShadowsMode::Hard`], radians (about 6°): the
/// shadow's edge is spread over twice this, about what the mesh's depth is sure of.
pub const PENUMBRA: f32 = 0.1;

impl ShadowsMode {
    /// Every mode, in the order the CLI lists them.
    pub const ALL: [ShadowsMode; 3] = [ShadowsMode::Off, ShadowsMode::Soft, ShadowsMode::Hard];

    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            ShadowsMode::Off => "off",
            ShadowsMode::Soft => "soft",
            ShadowsMode::Hard => "hard",
        }
    }

    /// One line for `--help`.
    pub fn describe(self) -> &'static str {
        match self {
            ShadowsMode::Off => "no cast shadows: the smooth irradiance of the face's normals",
            ShadowsMode::Soft => {
                "what the face's relief hides of the whole environment (order-2 transfer vectors), soft"
            }
            ShadowsMode::Hard => {
                "the shadows the nose, brows and chin cast from the light's main direction, with a soft edge"
            }
        }
    }

    /// The mode of a name.
    pub fn from_name(s: &str) -> Option<ShadowsMode> {
        ShadowsMode::ALL.into_iter().find(|m| m.name() == s)
    }
}

/// A face's own relief as it shades the face ([`ShadowsMode::Soft`] or [`ShadowsMode::Hard`]):
/// computed once per analysis from the face mesh's depth over the face's window, used by its
/// estimate (eq. 16) and by every relight of it (eq. 8, 13).
#[derive(Clone, Debug, PartialEq)]
pub struct FaceShadows {
    /// Soft or hard.
    pub mode: ShadowsMode,
    /// What the depth hides of each pixel's sky, and each cell's horizons.
    pub occlusion: relight_shape::Occlusion,
}

impl FaceShadows {
    /// The share of `sh`'s light each pixel of the face's window receives.
    pub fn shares(&self, sh: &relight_sh::ShRgb) -> LightShares<'_> {
        let hard = (self.mode == ShadowsMode::Hard)
            .then(|| relight_ratio::DominantLight::of(sh))
            .flatten()
            .map(|l| (l, self.occlusion.light(l.direction, PENUMBRA)));
        LightShares {
            hidden: &self.occlusion,
            sh: *sh,
            hard,
        }
    }
}

/// The share of one map's light each pixel of a face's window receives under its own relief
/// ([`FaceShadows::shares`]).
pub struct LightShares<'a> {
    hidden: &'a relight_shape::Occlusion,
    sh: relight_sh::ShRgb,
    hard: Option<(relight_ratio::DominantLight, relight_shape::LightVisibility)>,
}

impl LightShares<'_> {
    /// At pixel `(x, y)` of the face's window with unit normal `n`, its relief counted `fade`
    /// (the face's mask: 0 leaves the pixel in full view), 0..1: the order-2 transfer's
    /// ([`relight_ratio::visibility`]) or the dominant light's ([`relight_ratio::lit_share`]).
    pub fn at(&self, x: usize, y: usize, n: [f32; 3], fade: f32) -> f32 {
        match &self.hard {
            Some((light, vis)) => {
                let seen = 1.0 - fade * (1.0 - vis.at(x, y));
                relight_ratio::lit_share(&self.sh, light, n, seen)
            }
            None => {
                let o = self.hidden.at(x, y).map(|v| v * fade);
                relight_ratio::visibility(&self.sh, n, &o)
            }
        }
    }
}

/// Which of the face's own geometry an estimate uses ([`estimate_face_with`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct FaceShape {
    /// The mesh's normals or refined ones.
    pub normals: NormalsMode,
    /// The face's own shadows or none.
    pub shadows: ShadowsMode,
}

/// Where a face's normals come from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum NormalsMode {
    /// The face mesh's, smooth (every person the same face).
    #[default]
    Mesh,
    /// The mesh's, refined from the photo's own shading under the first estimate
    /// (`relight_shape::refine`), then the light estimated again with them (eq. 16).
    Refined,
}

impl NormalsMode {
    /// Every mode, in the order the CLI lists them.
    pub const ALL: [NormalsMode; 2] = [NormalsMode::Mesh, NormalsMode::Refined];

    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            NormalsMode::Mesh => "mesh",
            NormalsMode::Refined => "refined",
        }
    }

    /// One line for `--help`.
    pub fn describe(self) -> &'static str {
        match self {
            NormalsMode::Mesh => "the face mesh's normals, smooth",
            NormalsMode::Refined => {
                "the mesh's normals refined from the photo's own shading (shape from shading)"
            }
        }
    }

    /// The mode of a name.
    pub fn from_name(s: &str) -> Option<NormalsMode> {
        NormalsMode::ALL.into_iter().find(|m| m.name() == s)
    }
}

/// One face's geometry: the mesh and its rasterized maps (normals, mask, regions).
#[derive(Clone, Debug)]
pub struct Geometry {
    /// The 468-point mesh in image pixels.
    pub face: Face,
    /// Normals, depth, soft mask and regions over the face's window.
    pub maps: FaceMaps,
}

/// One analyzed face.
#[derive(Clone, Debug)]
pub struct FaceAnalysis {
    /// Its number among the faces found (0 = the largest), as `--face N` counts.
    pub index: usize,
    /// How many faces the photo has (found or given).
    pub faces_found: usize,
    /// The mesh.
    pub face: Face,
    /// The rasterized geometry.
    pub maps: FaceMaps,
    /// The radiance environment map (eq. 16) with its residual, pixels, weights and back mode.
    pub estimate: Estimate,
    /// The maps the ratio image relights over when the region is larger than the face
    /// ([`RelightRegion::Head`] or [`RelightRegion::Person`]): the head's window, normals and
    /// matte weight, with the face's region labels pasted in; the normals are those the ratio
    /// is evaluated at, limited to the cone the light was fitted on (see `region_maps`); the
    /// blend weight is the person's share of each pixel's light
    /// ([`relight_head::matte::composite`]).
    /// `None`: the face's own maps.
    pub region_maps: Option<FaceMaps>,
    /// The face's own relief as it shades the face ([`ShadowsMode::Soft`] or
    /// [`ShadowsMode::Hard`]; `None` with shadows off). The estimate was made with it and the
    /// ratio uses it.
    pub shadows: Option<FaceShadows>,
}

impl FaceAnalysis {
    /// The maps the ratio image works over: [`FaceAnalysis::region_maps`] if any, else the
    /// face's own.
    pub fn relit_maps(&self) -> &FaceMaps {
        self.region_maps.as_ref().unwrap_or(&self.maps)
    }

    /// Mean of `sh` evaluated over this face's estimation pixels (skin inside the mask), weighted
    /// by the mask: the face's brightness and colour under that map.
    pub fn mean_under(&self, sh: &relight_sh::ShRgb) -> [f32; 3] {
        mean_under(&self.maps, sh)
    }

    /// The brightest plausible albedo of this face, `ρ_max` of the ratio's bound
    /// ([`relight_ratio::bound_ratio`]): the `quantile` of the implied albedo `I / E(n)` over
    /// the skin the estimation trusted (final robust weight ≥ 0.5), with `E` guarded like the
    /// ratio (`guard`, [`relight_ratio::RatioOptions::guard`]). `None` when no pixel qualifies.
    pub fn max_albedo(&self, linear: &LinearImage, guard: f32, quantile: f32) -> Option<f32> {
        self.max_albedo_of(&window_pixels(linear, &self.maps), guard, quantile)
    }

    /// [`FaceAnalysis::max_albedo`] from the window's pixels (row-major over
    /// `self.maps.window`).
    pub(crate) fn max_albedo_of(
        &self,
        window_pixels: &[[f32; 3]],
        guard: f32,
        quantile: f32,
    ) -> Option<f32> {
        let trust: Vec<bool> = self.estimate.weights.iter().map(|&w| w >= 0.5).collect();
        if trust.len() != window_pixels.len() {
            return None;
        }
        let sh = &self.estimate.sh;
        relight_ratio::max_albedo(
            window_pixels,
            &self.maps.normals,
            &trust,
            sh,
            relight_ratio::guard_floor(sh, guard),
            quantile,
        )
    }
}

pub(crate) fn mean_under(maps: &FaceMaps, sh: &relight_sh::ShRgb) -> [f32; 3] {
    let (mut acc, mut wsum) = ([0.0f64; 3], 0.0f64);
    for i in 0..maps.normals.len() {
        let m = maps.mask[i];
        if m <= 0.0 || maps.region[i] != Region::Skin as u8 {
            continue;
        }
        let v = sh.eval(maps.normals[i]);
        for ch in 0..3 {
            acc[ch] += f64::from(m) * f64::from(v[ch].max(0.0));
        }
        wsum += f64::from(m);
    }
    if wsum == 0.0 {
        return [0.0; 3];
    }
    [
        (acc[0] / wsum) as f32,
        (acc[1] / wsum) as f32,
        (acc[2] / wsum) as f32,
    ]
}

impl Relighter {
    /// A relighter; the face models load on first use, fully optimized
    /// ([`ModelLoading::Optimized`]: the fastest per photo, for many photos).
    pub fn new() -> Relighter {
        Relighter::default()
    }

    /// A relighter for one or two photos: the models load in about half the time and give the
    /// same results, detection runs a little slower ([`ModelLoading::Quick`]).
    pub fn for_few_photos() -> Relighter {
        Relighter {
            finder: OnceLock::new(),
            loading: ModelLoading::Quick,
            matting: OnceLock::new(),
        }
    }

    /// A relighter with the models loaded now (to time loading, or fail early).
    pub fn with_models() -> Result<Relighter> {
        let r = Relighter::new();
        r.load_models()?;
        Ok(r)
    }

    /// Loads the face models now if they are not loaded yet (e.g. on one thread while another
    /// decodes the photos).
    pub fn load_models(&self) -> Result<()> {
        self.finder().map(|_| ())
    }

    /// Loads the person matte's portrait model now if it is not loaded yet (a whole-head
    /// relight needs it; a server warms up with it so that its first photo does not wait).
    pub fn load_matte(&self) -> Result<()> {
        Ok(self
            .matting()?
            .load(relight_head::matte::MatteModel::General)?)
    }

    fn finder(&self) -> Result<&FaceFinder> {
        let load = || profile::stage("face models (load)", || FaceFinder::load(self.loading));
        match self.finder.get_or_init(load) {
            Ok(f) => Ok(f),
            Err(e) => Err(e.clone().into()),
        }
    }

    fn matting(&self) -> Result<&Matting> {
        match self.matting.get_or_init(Matting::new) {
            Ok(m) => Ok(m),
            Err(e) => Err(e.clone().into()),
        }
    }

    /// The faces of a photo: detected, or read from the landmark file. Empty = no face.
    pub fn faces(
        &self,
        photo: &LoadedPhoto,
        landmarks: Option<&LandmarkInput>,
    ) -> Result<Vec<Face>> {
        self.faces_in(&photo.photo, landmarks)
    }

    /// [`Relighter::faces`] of the decoded photo (the detector reads its 8-bit values, not the
    /// linear ones).
    fn faces_in(&self, photo: &Photo, landmarks: Option<&LandmarkInput>) -> Result<Vec<Face>> {
        let (w, h) = (photo.width(), photo.height());
        match landmarks {
            Some(l) => crate::io::faces_from_landmarks(l, w, h),
            None => {
                let finder = self.finder()?;
                profile::stage("faces (detect + mesh)", || {
                    Ok(finder.find_faces(&photo.rgb8())?)
                })
            }
        }
    }

    /// [`LoadedPhoto::from_photo`] and [`Relighter::analyze`] in less time: the faces are found
    /// (from the 8-bit photo) while the photo is converted to linear light, which a large
    /// photo's analysis otherwise waits for.
    pub fn load_and_analyze(
        &self,
        photo: Photo,
        transfer: Option<Transfer>,
        opts: &AnalyzeOptions,
    ) -> Result<(LoadedPhoto, Vec<FaceAnalysis>)> {
        let transfer = transfer.unwrap_or_else(|| Transfer::default_for(&photo));
        // Beyond the face the person matte's model is needed too: loaded meanwhile (its
        // optimization, ≈ 130 ms, is otherwise waited for after the estimate). A failure to load
        // is reported where the matte is made.
        let matte_model = (opts.region != RelightRegion::Face).then(|| {
            let (w, h) = (photo.width(), photo.height());
            move |m: &Matting| m.load(m.model_for(w, h))
        });
        let ((linear, ()), found) = rayon::join(
            || {
                rayon::join(
                    || profile::stage("to linear", || photo.to_linear(transfer)),
                    || {
                        if let (Some(load), Ok(m)) = (matte_model, self.matting()) {
                            let _ = profile::stage("person matte (model load)", || load(m));
                        }
                    },
                )
            },
            || self.faces_in(&photo, opts.landmarks.as_ref()),
        );
        let loaded = LoadedPhoto {
            photo,
            transfer,
            linear,
        };
        let faces = self.analyze_found(&loaded, found?, opts)?;
        Ok((loaded, faces))
    }

    /// A first look at a photo, for showing a large one at once: its faces found and each
    /// estimated (eq. 16) as [`Relighter::load_and_analyze`] does — the same faces, maps and
    /// estimates, bit for bit — with the photo converted to linear light only over the faces'
    /// windows, which is all the estimate reads. The maps are the face's own whatever
    /// `opts.region` says; [`PartialPhoto::to_loaded`] and [`Relighter::add_region_maps`] give
    /// the rest when it is needed.
    pub fn first_look(
        &self,
        photo: Photo,
        transfer: Option<Transfer>,
        opts: &AnalyzeOptions,
    ) -> Result<(PartialPhoto, Vec<FaceAnalysis>)> {
        let transfer = transfer.unwrap_or_else(|| Transfer::default_for(&photo));
        let found = self.faces_in(&photo, opts.landmarks.as_ref())?;
        let (count, geo) = geometry_of(&photo, found, opts.face)?;
        let windows: Vec<[u32; 4]> = geo
            .iter()
            .map(|(_, g)| {
                let w = g.maps.window;
                [w.x0, w.y0, w.width, w.height]
            })
            .collect();
        let linear = profile::stage("to linear (the faces' windows)", || {
            photo.to_linear_within(transfer, &windows)
        });
        let loaded = LoadedPhoto {
            photo,
            transfer,
            linear,
        };
        let faces = estimate_all(&loaded, count, geo, opts)?;
        Ok((PartialPhoto::from_windowed(loaded), faces))
    }

    /// How many faces the photo has, and the selected ones with their rasterized maps, in the
    /// photo's numbering.
    /// `Err(NoFace)` when there is none, `Err(NoSuchFace)` when `select` asks for a missing one.
    pub fn geometry(
        &self,
        photo: &LoadedPhoto,
        landmarks: Option<&LandmarkInput>,
        select: FaceSelect,
    ) -> Result<(usize, Vec<(usize, Geometry)>)> {
        geometry_of(&photo.photo, self.faces(photo, landmarks)?, select)
    }

    /// Finds (or reads) the selected faces and estimates each one's radiance environment map.
    pub fn analyze(&self, photo: &LoadedPhoto, opts: &AnalyzeOptions) -> Result<Vec<FaceAnalysis>> {
        self.analyze_found(photo, self.faces(photo, opts.landmarks.as_ref())?, opts)
    }

    /// [`Relighter::analyze`] of faces already found.
    fn analyze_found(
        &self,
        photo: &LoadedPhoto,
        faces: Vec<Face>,
        opts: &AnalyzeOptions,
    ) -> Result<Vec<FaceAnalysis>> {
        let (found, geo) = geometry_of(&photo.photo, faces, opts.face)?;
        let mut faces = estimate_all(photo, found, geo, opts)?;
        if opts.region != RelightRegion::Face {
            self.add_region_maps(photo, opts.region, &mut faces)?;
        }
        Ok(faces)
    }

    /// The head (or person) maps of every face ([`FaceAnalysis::region_maps`]): one person
    /// matte of the photo, then the geometry of each head from it and the face's mesh
    /// (`relight-head`). Nothing for [`RelightRegion::Face`]. [`Relighter::analyze`] calls it;
    /// a caller that estimates with a known geometry ([`estimate_face`]) calls it itself.
    pub fn add_region_maps(
        &self,
        photo: &LoadedPhoto,
        region: RelightRegion,
        faces: &mut [FaceAnalysis],
    ) -> Result<()> {
        if region == RelightRegion::Face {
            return Ok(());
        }
        let (w, h) = (photo.photo.width(), photo.photo.height());
        let pairs: Vec<(&Face, &FaceMaps)> = faces.iter().map(|f| (&f.face, &f.maps)).collect();
        let opts = GeometryOptions {
            extent: if region == RelightRegion::Person {
                Extent::Person
            } else {
                Extent::Head
            },
            ..GeometryOptions::default()
        };
        // The matte at full resolution only where the heads' geometry reads it.
        let within = matte_windows(w, h, &pairs, &opts);
        let matting = self.matting()?;
        let matte = profile::stage("person matte", || {
            matting.matte_within(&photo.photo.rgb8(), within.as_deref())
        })?;
        let heads = profile::stage("head geometry", || {
            head_geometry_in_photo(w, h, &matte.alpha, &photo.linear.data, &pairs, &opts)
        });
        for (f, head) in faces.iter_mut().zip(heads) {
            if head.window.width == 0 || head.window.height == 0 {
                continue;
            }
            let maps = region_maps(&f.maps, head, &f.estimate.sh);
            f.region_maps = Some(maps);
        }
        Ok(())
    }
}

/// The face's maps grown to its head: the head's window, normals, depth and matte weight as the
/// blend mask, and the face's region labels (skin, eyes, ...) where the face is, so that the
/// ratio's bound and the §5.1 repair still act on the face's skin only.
///
/// The normals are limited to the cone of the face's skin normals ([`fitted_cone`]): eq. 16
/// fits the map on those normals only, and past them (the head's silhouette, where the
/// inflated normals turn edge-on, the jaw's and the neck's far side) both maps of the ratio
/// E′(n)/E(n) are extrapolations, small and unrelated per channel, whose quotient made dark and
/// coloured rims. There the ratio is the one at the cone's edge in the same azimuth. Measured
/// on the head scan (`relight bench head`, docs/notes/head.md): the rest of the head 24.44 →
/// 25.79 dB on transfer and 21.68 → 23.10 on rotation. Within the cone, a normal at which the
/// photo's own map `old` says nothing is tilted toward the viewer until it does
/// ([`limit_to_informed`]).
fn region_maps(face: &FaceMaps, head: HeadMaps, old: &relight_sh::ShRgb) -> FaceMaps {
    let hw = head.window;
    // Region::Outside is 0, the default of u8.
    let region = paste_into(&face.region, face.window, hw);
    let mut normals = head.normals;
    if let Some(z0) = fitted_cone(face) {
        limit_to_cone(&mut normals, z0);
    }
    profile::stage("informed normals", || {
        limit_to_informed(&mut normals, &head.weight, old)
    });
    FaceMaps {
        window: hw,
        normals,
        depth: head.depth,
        mask: head.weight,
        region,
    }
}

/// Share of the face's skin whose normals may lie outside the cone that [`fitted_cone`] returns.
const CONE_QUANTILE: f32 = 0.05;

/// The cone of normals the face's light was fitted on: the [`CONE_QUANTILE`] quantile of `n_z`
/// over the face's skin (mask ≥ 0.5). `None` when the face has no skin pixels.
fn fitted_cone(face: &FaceMaps) -> Option<f32> {
    let mut z: Vec<f32> = face
        .normals
        .iter()
        .zip(face.region.iter().zip(face.mask.iter()))
        .filter(|(n, (r, m))| **r == Region::Skin as u8 && **m >= 0.5 && n[2].is_finite())
        .map(|(n, _)| n[2])
        .collect();
    if z.is_empty() {
        return None;
    }
    let k = ((z.len() as f32 * CONE_QUANTILE) as usize).min(z.len() - 1);
    let (_, q, _) = z.select_nth_unstable_by(k, |a, b| a.total_cmp(b));
    Some(*q)
}

/// Tilts every normal outside the cone `n_z ≥ z0` onto the cone's edge, keeping its azimuth.
fn limit_to_cone(normals: &mut [[f32; 3]], z0: f32) {
    let r0 = (1.0 - z0 * z0).max(0.0).sqrt();
    for n in normals.iter_mut() {
        if n[2] < z0 {
            let h = (n[0] * n[0] + n[1] * n[1]).sqrt();
            if h > 1e-6 {
                *n = [n[0] / h * r0, n[1] / h * r0, z0];
            }
        }
    }
}

/// Share of the old map's mean over the front hemisphere that its irradiance must reach, in every
/// channel, at a normal the ratio is evaluated at ([`limit_to_informed`]).
const INFORMED: f32 = 0.1;

/// Tilts every normal (of a pixel with weight) at which the photo's own map `old` is below
/// [`INFORMED`] × its front-hemisphere mean in some channel toward the viewer (+z), just far
/// enough that it is not. Within the fitted cone, in the azimuths no light came from (an
/// earlobe's or a jaw's underside under a top light), an order-2 map goes through zero and below:
/// there E(n) says nothing, and the ratio E′(n)/E(n) was 0 (black) or the new map over the guard's
/// floor, per channel (a dark earlobe with a green rim, obama2.jpg at yaw −55).
fn limit_to_informed(normals: &mut [[f32; 3]], weight: &[f32], old: &relight_sh::ShRgb) {
    use rayon::prelude::*;
    // The threshold as the guard's floor is taken (never below 1e-6), per channel.
    let least = relight_ratio::guard_floor(old, INFORMED);
    let poly = relight_sh::eval::Polynomial::new(old);
    if !informed_lanes(&poly, &least, &[[0.0], [0.0], [1.0]])[0] {
        return;
    }
    // Lanes of normals side by side (the compiler vectorizes the straight loops over them): the
    // same operations per normal as one at a time, so the same values.
    normals
        .par_chunks_mut(4096)
        .zip(weight.par_chunks(4096))
        .for_each(|(normals, weight)| {
            for (ns, ws) in normals.chunks_mut(LANES).zip(weight.chunks(LANES)) {
                let mut v = [[0.0f32; LANES]; 3];
                let mut todo = [false; LANES];
                for (l, (n, &w)) in ns.iter().zip(ws).enumerate() {
                    todo[l] = w > 0.0 && n.iter().all(|c| c.is_finite());
                    for k in 0..3 {
                        v[k][l] = n[k];
                    }
                }
                let ok = informed_lanes(&poly, &least, &v);
                for l in 0..LANES {
                    todo[l] &= !ok[l];
                }
                if !todo.iter().any(|&t| t) {
                    continue;
                }
                // Bisection on the share of the way to +z: `hi` informed, `lo` not.
                let (mut lo, mut hi) = ([0.0f32; LANES], [1.0f32; LANES]);
                for _ in 0..12 {
                    let mid: [f32; LANES] = std::array::from_fn(|l| 0.5 * (lo[l] + hi[l]));
                    let ok = informed_lanes(&poly, &least, &toward_z(&v, &mid));
                    for l in 0..LANES {
                        if ok[l] {
                            hi[l] = mid[l];
                        } else {
                            lo[l] = mid[l];
                        }
                    }
                }
                let t = toward_z(&v, &hi);
                for (l, n) in ns.iter_mut().enumerate() {
                    if todo[l] {
                        *n = [t[0][l], t[1][l], t[2][l]];
                    }
                }
            }
        });
}

/// Normals [`limit_to_informed`] handles side by side.
const LANES: usize = 8;

/// Whether the map `poly` reaches `least` in every channel at each lane's normal `n`
/// (structure of arrays; lanes of a short last chunk hold zeros and are ignored by the caller).
#[inline(always)]
fn informed_lanes<const L: usize>(
    poly: &relight_sh::eval::Polynomial,
    least: &[f32; 3],
    n: &[[f32; L]; 3],
) -> [bool; L] {
    let e = poly.eval_lanes(n);
    std::array::from_fn(|l| (e[0][l] >= least[0]) & (e[1][l] >= least[1]) & (e[2][l] >= least[2]))
}

/// Each lane's normal `n` taken the share `t` of the way to +z, renormalized.
#[inline(always)]
fn toward_z<const L: usize>(n: &[[f32; L]; 3], t: &[f32; L]) -> [[f32; L]; 3] {
    let mut v = [[0.0f32; L]; 3];
    for l in 0..L {
        let a = [
            (1.0 - t[l]) * n[0][l],
            (1.0 - t[l]) * n[1][l],
            (1.0 - t[l]) * n[2][l] + t[l],
        ];
        let len = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
        for k in 0..3 {
            v[k][l] = a[k] / len;
        }
    }
    v
}

/// `values` over `from`'s window placed into `to`'s window (`T::default()` elsewhere): per-pixel
/// data of the face (its region labels, the estimate's robust weights) lined up with the
/// region's maps.
pub(crate) fn paste_into<T: Copy + Default>(values: &[T], from: Window, to: Window) -> Vec<T> {
    let mut out = vec![T::default(); to.width as usize * to.height as usize];
    for row in 0..from.height {
        let y = from.y0 + row;
        if y < to.y0 || y >= to.y0 + to.height {
            continue;
        }
        for col in 0..from.width {
            let x = from.x0 + col;
            if x < to.x0 || x >= to.x0 + to.width {
                continue;
            }
            out[((y - to.y0) * to.width + (x - to.x0)) as usize] =
                values[(row * from.width + col) as usize];
        }
    }
    out
}

/// Estimates the radiance environment map of one face whose geometry is known (found once and
/// reused, e.g. for photos taken in the same pose). Uses skin pixels inside the mask, weighted by
/// the mask, as the prior weights of the robust fit (eq. 16).
pub fn estimate_face(
    photo: &LoadedPhoto,
    geometry: &Geometry,
    opts: &EstimateOptions,
) -> Result<FaceAnalysis> {
    estimate_geometry(photo, geometry.clone(), opts, FaceShape::default())
}

/// [`estimate_face`] with the face's own geometry: its normals refined from the photo's shading
/// first ([`NormalsMode::Refined`]), its own shadows ([`ShadowsMode::Soft`], [`ShadowsMode::Hard`]).
pub fn estimate_face_with(
    photo: &LoadedPhoto,
    geometry: &Geometry,
    opts: &EstimateOptions,
    shape: FaceShape,
) -> Result<FaceAnalysis> {
    estimate_geometry(photo, geometry.clone(), opts, shape)
}

/// How many faces the photo has, and the selected ones of `faces` with their rasterized maps,
/// in the photo's numbering ([`Relighter::geometry`]).
fn geometry_of(
    photo: &Photo,
    faces: Vec<Face>,
    select: FaceSelect,
) -> Result<(usize, Vec<(usize, Geometry)>)> {
    if faces.is_empty() {
        return Err(Error::NoFace(photo.name()));
    }
    let count = faces.len();
    let chosen: Vec<(usize, Face)> = match select {
        FaceSelect::All => faces.into_iter().enumerate().collect(),
        FaceSelect::Index(i) if i < count => {
            vec![(i, faces.into_iter().nth(i).expect("checked"))]
        }
        FaceSelect::Index(index) => {
            return Err(Error::NoSuchFace {
                name: photo.name(),
                index,
                count,
            })
        }
    };
    let (w, h) = (photo.width(), photo.height());
    let geo = chosen
        .into_iter()
        .map(|(i, face)| {
            let maps = profile::stage("raster", || crate::io::rasterize(&face, w, h));
            (i, Geometry { face, maps })
        })
        .collect();
    Ok((count, geo))
}

/// Eq. 16 for each face of `geo` (of `found` in the photo), with `opts`' back assumption and
/// normals.
fn estimate_all(
    photo: &LoadedPhoto,
    found: usize,
    geo: Vec<(usize, Geometry)>,
    opts: &AnalyzeOptions,
) -> Result<Vec<FaceAnalysis>> {
    let eopts = EstimateOptions {
        back: opts.back,
        ..EstimateOptions::default()
    };
    geo.into_iter()
        .map(|(index, g)| {
            let shape = FaceShape {
                normals: opts.normals,
                shadows: opts.shadows,
            };
            let mut a = estimate_geometry(photo, g, &eopts, shape)?;
            a.index = index;
            a.faces_found = found;
            Ok(a)
        })
        .collect()
}

/// [`estimate_face`] keeping `geometry`'s maps (a 12-megapixel photo's face has tens of
/// megabytes of them: not copied).
fn estimate_geometry(
    photo: &LoadedPhoto,
    geometry: Geometry,
    opts: &EstimateOptions,
    shape: FaceShape,
) -> Result<FaceAnalysis> {
    let mut maps = geometry.maps;
    let size = (maps.window.width as usize, maps.window.height as usize);
    let (rgb, prior) = face_samples(&photo.linear, &maps);
    let fit = |rgb: &[[f32; 3]], normals: &[[f32; 3]]| {
        profile::stage("estimate (eq. 16)", || {
            relight_envmap::estimate(rgb, normals, &prior, opts)
        })
    };
    let mut estimate = fit(&rgb, &maps.normals)?;
    if shape.normals == NormalsMode::Refined {
        // The first estimate's weights (the skin prior × the robust fit's: highlights, cast
        // shadows and beard at 0) are the shading's weights; then eq. 16 again.
        let shading = relight_shape::Shading {
            rgb: &rgb,
            normals: &maps.normals,
            weights: &estimate.weights,
            size,
        };
        let refined = profile::stage("refine normals", || {
            relight_shape::refine_normals(
                &shading,
                &estimate.sh,
                &relight_shape::RefineOptions::default(),
            )
        });
        maps.normals = refined.map_err(|e| Error::Invalid(e.to_string()))?;
        estimate = fit(&rgb, &maps.normals)?;
    }
    let shadows = match shape.shadows {
        ShadowsMode::Off => None,
        mode => {
            let occlusion = profile::stage("shadows (transfer)", || {
                relight_shape::occlusion(
                    &maps.depth,
                    &maps.normals,
                    size,
                    &relight_shape::ShadowOptions::default(),
                )
            })
            .map_err(|e| Error::Invalid(e.to_string()))?;
            let shadows = FaceShadows { mode, occlusion };
            // Eq. 16 with the shadowed irradiance: each pixel brought to what it would be with
            // its whole sky in view under the last estimate, `I / v`, and the map fitted again
            // (a fixed point: a face that is exactly `ρ E(p)` is one; the estimator's robust,
            // back-constrained fit is kept as it is).
            for _ in 0..SHADOW_ROUNDS {
                let lit = in_full_view(&rgb, &maps.normals, &prior, size, &shadows, &estimate.sh);
                estimate = fit(&lit, &maps.normals)?;
            }
            Some(shadows)
        }
    };
    Ok(FaceAnalysis {
        index: 0,
        faces_found: 1,
        face: geometry.face,
        maps,
        estimate,
        region_maps: None,
        shadows,
    })
}

/// Rounds of the shadowed estimate's fixed point ([`ShadowsMode::Soft`], [`ShadowsMode::Hard`]).
const SHADOW_ROUNDS: usize = 2;

/// Each pixel as it would be with its whole sky in view under `sh`: `I / v` with `v` the grey
/// share of `E(n)` the pixel still receives ([`FaceShadows::shares`], the same as the ratio's, at
/// least [`relight_ratio::LEAST_VISIBLE`]); pixels without a surface, and those the estimate
/// does not read (`weights` not above 0: eq. 16 skips them), as they are.
fn in_full_view(
    rgb: &[[f32; 3]],
    normals: &[[f32; 3]],
    weights: &[f32],
    (w, _h): (usize, usize),
    shadows: &FaceShadows,
    sh: &relight_sh::ShRgb,
) -> Vec<[f32; 3]> {
    use rayon::prelude::*;
    let shares = shadows.shares(sh);
    rgb.par_iter()
        .zip(normals)
        .zip(weights)
        .enumerate()
        .with_min_len(4096)
        .map(|(i, ((&c, &n), &weight))| {
            let len2 = n[0] * n[0] + n[1] * n[1] + n[2] * n[2];
            if weight.is_nan() || weight <= 0.0 || len2.is_nan() || len2 <= 0.25 {
                return c;
            }
            let v = shares.at(i % w.max(1), i / w.max(1), n, 1.0);
            c.map(|ch| ch / v.max(relight_ratio::LEAST_VISIBLE))
        })
        .collect()
}

/// The photo's linear pixels over the maps' window, row-major.
pub(crate) fn window_pixels(linear: &relight_photo::LinearImage, maps: &FaceMaps) -> Vec<[f32; 3]> {
    rect_pixels(linear, maps.window)
}

/// The pixels of `win` (inside the photo), row-major.
pub(crate) fn rect_pixels(linear: &relight_photo::LinearImage, win: Window) -> Vec<[f32; 3]> {
    let mut rgb = Vec::with_capacity(win.width as usize * win.height as usize);
    for row in 0..win.height {
        let start = (win.y0 + row) as usize * linear.width as usize + win.x0 as usize;
        rgb.extend_from_slice(&linear.data[start..start + win.width as usize]);
    }
    rgb
}

/// The window's pixels and prior weights (mask on skin, 0 elsewhere), one per window pixel so
/// the estimate's per-pixel weights line up with the maps (and their normals).
pub(crate) fn face_samples(
    linear: &relight_photo::LinearImage,
    maps: &FaceMaps,
) -> (Vec<[f32; 3]>, Vec<f32>) {
    let rgb = window_pixels(linear, maps);
    let n = rgb.len();
    let mut prior = Vec::with_capacity(n);
    for i in 0..n {
        let skin = maps.region[i] == Region::Skin as u8;
        prior.push(if skin {
            maps.mask[i].clamp(0.0, 1.0)
        } else {
            0.0
        });
    }
    (rgb, prior)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`limit_to_informed`] one normal at a time, as it was written first.
    fn one_at_a_time(normals: &mut [[f32; 3]], weight: &[f32], old: &relight_sh::ShRgb) {
        let least = relight_ratio::guard_floor(old, INFORMED);
        let poly = relight_sh::eval::Polynomial::new(old);
        let informed = |n: [f32; 3]| {
            let e = poly.eval(n);
            (0..3).all(|c| e[c] >= least[c])
        };
        if !informed([0.0, 0.0, 1.0]) {
            return;
        }
        let toward = |n: [f32; 3], t: f32| {
            let v = [(1.0 - t) * n[0], (1.0 - t) * n[1], (1.0 - t) * n[2] + t];
            let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            v.map(|c| c / l)
        };
        for (n, &w) in normals.iter_mut().zip(weight) {
            if w <= 0.0 || !n.iter().all(|v| v.is_finite()) || informed(*n) {
                continue;
            }
            let (mut lo, mut hi) = (0.0f32, 1.0f32);
            for _ in 0..12 {
                let mid = 0.5 * (lo + hi);
                if informed(toward(*n, mid)) {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            *n = toward(*n, hi);
        }
    }

    #[test]
    fn informed_normals_side_by_side_are_the_one_at_a_time_values_bit_for_bit() {
        // A light from above: its map is weak or below 0 for normals that point down.
        let mut old = relight_sh::ShRgb::ZERO;
        old.0[0] = [1.0, 0.8, 0.6];
        old.0[1] = [0.9, 0.7, 0.5];
        old.0[2] = [0.4, 0.3, 0.2];
        old.0[6] = [-0.2, -0.1, -0.1];
        let mut seed = 7u32;
        let mut next = || {
            seed = seed.wrapping_mul(1664525).wrapping_add(1013904223);
            (seed >> 8) as f32 / (1 << 24) as f32 * 2.0 - 1.0
        };
        // 1003 normals (not a multiple of the lanes), some without weight, one not finite.
        let mut normals: Vec<[f32; 3]> = (0..1003)
            .map(|_| {
                let v = [next(), next(), next().abs()];
                let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt().max(1e-3);
                v.map(|c| c / l)
            })
            .collect();
        normals[17] = [f32::NAN, 0.0, 1.0];
        let weight: Vec<f32> = (0..normals.len())
            .map(|i| if i % 7 == 3 { 0.0 } else { 1.0 })
            .collect();
        let mut want = normals.clone();
        one_at_a_time(&mut want, &weight, &old);
        let before = normals.clone();
        limit_to_informed(&mut normals, &weight, &old);
        let moved = before.iter().zip(&want).filter(|(a, b)| a != b).count();
        assert!(
            moved > 50,
            "only {moved} normals were tilted: the test sees too little"
        );
        for (i, (a, b)) in normals.iter().zip(&want).enumerate() {
            assert_eq!(a.map(f32::to_bits), b.map(f32::to_bits), "normal {i}");
        }
    }

    /// A face that is exactly `ρ Σ c_i (Y_i(n) − O_i(p))` (a bump like a nose on a plane, a
    /// grey light from the upper right): fitted on its pixels as they are, eq. 16 mistakes the
    /// bump's shadow for the light; brought to full view and fitted again (what
    /// [`ShadowsMode::Soft`] does), it comes closer to `ρ c`.
    #[test]
    fn the_shadowed_fit_comes_closer_to_the_light_the_smooth_fit_misreads() {
        let n = 96usize;
        let height = |x: f32, y: f32| {
            let r2 = (x - 48.0).powi(2) + (y - 48.0).powi(2);
            20.0 * (-r2 / (2.0 * 10.0 * 10.0)).exp()
        };
        let mut depth = Vec::with_capacity(n * n);
        let mut normals = Vec::with_capacity(n * n);
        for y in 0..n {
            for x in 0..n {
                let (fx, fy) = (x as f32, y as f32);
                depth.push(100.0 - height(fx, fy));
                // Height toward the viewer; rows run down, the camera's y up.
                let hx = (height(fx + 0.5, fy) - height(fx - 0.5, fy)) as f64;
                let hy = (height(fx, fy - 0.5) - height(fx, fy + 0.5)) as f64;
                let l = (hx * hx + hy * hy + 1.0).sqrt();
                normals.push([(-hx / l) as f32, (-hy / l) as f32, (1.0 / l) as f32]);
            }
        }
        let hidden = relight_shape::occlusion(
            &depth,
            &normals,
            (n, n),
            &relight_shape::ShadowOptions::default(),
        )
        .unwrap();
        assert!(
            hidden.occluded_share() > 0.05,
            "{}",
            hidden.occluded_share()
        );
        let shadows = FaceShadows {
            mode: ShadowsMode::Soft,
            occlusion: hidden.clone(),
        };
        let colour = [1.0f32, 0.85, 0.7];
        let mut light = relight_sh::ShRgb::ZERO;
        for (i, v) in [(0, 0.9f32), (1, 0.35), (2, 0.5), (3, 0.45)] {
            light.0[i] = colour.map(|c| c * v);
        }
        let rho = 0.6f32;
        let rgb: Vec<[f32; 3]> = (0..n * n)
            .map(|i| {
                let (y, o) = (relight_sh::basis(normals[i]), hidden.at(i % n, i / n));
                std::array::from_fn(|ch| {
                    let e: f32 = (0..9).map(|k| light.0[k][ch] * (y[k] - o[k])).sum();
                    rho * e
                })
            })
            .collect();
        let prior = vec![1.0f32; n * n];
        let opts = EstimateOptions {
            back: BackMode::None,
            ..EstimateOptions::default()
        };
        // What a relight sees of a map: its irradiance at the face's own normals (the plane's
        // single normal leaves most coefficients to the fit's ridge), RMS against ρ E(n).
        let error = |sh: &relight_sh::ShRgb| {
            let mut sum = 0.0f64;
            for nrm in &normals {
                let y = relight_sh::basis(*nrm);
                for ch in 0..3 {
                    let d: f32 = (0..9)
                        .map(|k| (sh.0[k][ch] - rho * light.0[k][ch]) * y[k])
                        .sum();
                    sum += f64::from(d * d);
                }
            }
            (sum / (3 * normals.len()) as f64).sqrt() as f32
        };
        // The fit's own floor (its ridge, its thresholds): the same face with nothing hidden.
        let unshadowed: Vec<[f32; 3]> = normals
            .iter()
            .map(|&nrm| {
                let y = relight_sh::basis(nrm);
                std::array::from_fn(|ch| rho * (0..9).map(|k| light.0[k][ch] * y[k]).sum::<f32>())
            })
            .collect();
        let floor = error(
            &relight_envmap::estimate(&unshadowed, &normals, &prior, &opts)
                .unwrap()
                .sh,
        );
        let mut est = relight_envmap::estimate(&rgb, &normals, &prior, &opts).unwrap();
        let smooth = error(&est.sh);
        for _ in 0..SHADOW_ROUNDS {
            let lit = in_full_view(&rgb, &normals, &prior, (n, n), &shadows, &est.sh);
            est = relight_envmap::estimate(&lit, &normals, &prior, &opts).unwrap();
        }
        let shadowed = error(&est.sh);
        eprintln!(
            "RMS error of E(n): smooth fit {smooth:.5}, shadowed {shadowed:.5}, floor {floor:.5}"
        );
        assert!(
            smooth > 100.0 * floor,
            "the bump's shadow should mislead the smooth fit: {smooth} against {floor}"
        );
        // Measured: 0.00264 → 0.00220 after the two rounds (0.00109 after ten: the fixed point
        // is slow, and pixels whose hidden light is negative, kept at full view, stay off).
        assert!(
            shadowed < 0.85 * smooth,
            "shadowed fit {shadowed} against the smooth fit's {smooth}"
        );
    }
}
