//! Flags every relighting command shares (`--landmarks`, `--face`, `--gamma`/`--linear`, `--back`,
//! `-o`, `--force`, `--sphere`, `--repair`) and the steps they share: load the photo, analyze its
//! faces (eq. 16), relight (eq. 8/13), write the outputs. Glue only; the work is in `relight`.

use std::path::{Path, PathBuf};

use anyhow::Context as _;
use relight::{
    AnalyzeOptions, BackMode, FaceAnalysis, FaceSelect, LandmarkInput, LoadedPhoto, NormalsMode,
    RelightJob, RelightOptions, RelightRegion, Relighter, RepairMode, ShRgb, ShadowsMode, Transfer,
};

/// How the face's geometry is found, and how pixels become linear.
#[derive(clap::Args, Debug, Clone)]
pub struct InputArgs {
    /// Face geometry from a file instead of the detector: a 468-point landmark file written by
    /// `relight geometry`, or a feature-point JSON (image position + mesh landmark index).
    #[arg(long, value_name = "FILE")]
    pub landmarks: Option<PathBuf>,
    /// Use only face N (0 = the first, largest-first as found). Default: every face.
    #[arg(long, value_name = "N")]
    pub face: Option<usize>,
    /// Decode pixels with a pure power law of this exponent instead of sRGB.
    #[arg(long, value_name = "G", conflicts_with = "linear")]
    pub gamma: Option<f32>,
    /// The pixels are already linear (scientific data such as the Yale B crops). Without
    /// --gamma or --linear, 8-bit photos are decoded as sRGB and 16-bit and float ones as linear.
    #[arg(long)]
    pub linear: bool,
    /// What the environment does behind the face (§6): auto (the paper's rule: dark when the
    /// light is mostly frontal, symmetric when mostly from the sides), symmetric, dark, none,
    /// light (the back one distant light with ambient gives, fitted to the face).
    /// Default: dark, except for transfer: none, as both maps are evaluated only at the face's
    /// own normals there. Each default is the one that measured best on Extended Yale B
    /// (`relight bench yale`); light measures best on the head scan (`relight bench head`),
    /// whose renders have ambient light. The numbers are in docs/notes/estimation.md.
    #[arg(long, value_parser = back_parser(), value_name = "MODE")]
    pub back: Option<BackMode>,
    /// What is relit around each face: face (the face mesh's mask), head (also forehead, hair,
    /// ears and neck, up to the person matte's edge) or person (everything under the matte).
    /// The light is always estimated from the face's skin.
    #[arg(long, value_parser = region_parser(), default_value = "head", value_name = "REGION")]
    pub region: RelightRegion,
    /// The face's normals: mesh (the face mesh's, smooth) or refined (the mesh's refined from
    /// the photo's own shading under the first estimate of its light, then the light
    /// estimated again).
    #[arg(long, value_parser = normals_parser(), default_value = "mesh", value_name = "MODE")]
    pub normals: NormalsMode,
    /// The face's own shadows, from its depth, in the estimate and in the relight: off (the
    /// smooth shading of its normals), soft (what the relief hides of the whole environment,
    /// order-2 transfer vectors) or hard (the shadows the nose, brows and chin cast from the
    /// light's main direction, with a soft edge).
    #[arg(long, value_parser = shadows_parser(), default_value = "off", value_name = "MODE")]
    pub shadows: ShadowsMode,
}

/// Where the relit photo goes.
#[derive(clap::Args, Debug, Clone)]
pub struct OutputArgs {
    /// The relit photo; `-` writes it to stdout (in the input's format). Keeps the input's
    /// format, bit depth, EXIF and ICC profile; pixels outside the face are unchanged.
    #[arg(short = 'o', long = "output", value_name = "OUT")]
    pub output: PathBuf,
    /// Overwrite OUT (and --sphere FILE) if they exist. An input is never overwritten.
    #[arg(long)]
    pub force: bool,
    /// Write the photo as it was and the relit photo side by side into OUT (8-bit, before on
    /// the left), to compare at a glance, instead of the relit photo alone.
    #[arg(long)]
    pub beside: bool,
    /// Also write the lighting before and after as lit spheres side by side (PNG), one row per face.
    #[arg(long, value_name = "FILE")]
    pub sphere: Option<PathBuf>,
    /// The §5.1 repair of pixels the ratio cannot relight (near black, saturated, or one channel
    /// out of line with the others): auto turns it on when such pixels cover at least 5 % of the
    /// face's skin.
    #[arg(long, value_enum, default_value_t = RepairArg::Auto, value_name = "MODE")]
    pub repair: RepairArg,
    /// Also write the outliers of the §5.1 repair as an 8-bit grey PNG of the photo's size
    /// (255 = a pixel the repair would re-synthesize: too dark, saturated or not Lambertian).
    /// Not with --repair off.
    #[arg(long, value_name = "FILE")]
    pub save_outliers: Option<PathBuf>,
    /// Where the map is wrong about a pixel (an implied albedo I/E(n) no skin has: a mesh
    /// normal facing away from the light over an eyelid or under the nose), a brightening
    /// light may make it no brighter than the face's brightest plausible skin under the new
    /// light: this quantile of the face's implied albedo (default 0.99); creases (the lips'
    /// line, the nostrils' wings) no brighter than the skin around them; `off` = eq. 13 as is.
    #[arg(long, default_value = "0.99", value_name = "Q|off")]
    pub albedo_bound: AlbedoBound,
    /// The skin's specular highlights: relight (separated from the diffuse colour and re-lit by
    /// the light they mirror, so they dim where the new light no longer makes them) or scale
    /// (multiplied by the diffuse ratio like the rest of the skin, the paper's eq. 13 as is).
    #[arg(long, value_enum, default_value_t = HighlightsArg::Relight, value_name = "MODE")]
    pub highlights: HighlightsArg,
    /// The face's creases and folds (the lips' line, the nostrils' wings, where the mesh's
    /// normals fold and the ratio spikes): bound (no brighter than the smooth surface around
    /// them) or off (eq. 13 as is there; also off with --albedo-bound off).
    #[arg(long, value_enum, default_value_t = FoldsArg::Bound, value_name = "MODE")]
    pub folds: FoldsArg,
}

/// `--albedo-bound`: a quantile in (0, 1], or `off`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AlbedoBound(pub Option<f32>);

impl std::str::FromStr for AlbedoBound {
    type Err = String;
    fn from_str(s: &str) -> Result<AlbedoBound, String> {
        if s == "off" {
            return Ok(AlbedoBound(None));
        }
        match s.parse::<f32>() {
            Ok(q) if q > 0.0 && q <= 1.0 => Ok(AlbedoBound(Some(q))),
            _ => Err(format!("`{s}`: expected a quantile in (0, 1] or off")),
        }
    }
}

/// A flag's value: one of `all` by its name, each listed in `--help` with its one-line
/// description (the library's mode enums: `ALL`, `name`, `describe`).
fn named<T: Copy + Send + Sync + 'static, const N: usize>(
    all: [T; N],
    name: fn(T) -> &'static str,
    describe: fn(T) -> &'static str,
) -> impl clap::builder::TypedValueParser<Value = T> {
    use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser as _};
    PossibleValuesParser::new(all.map(|v| PossibleValue::new(name(v)).help(describe(v)))).map(
        move |s| {
            all.into_iter()
                .find(|&v| name(v) == s)
                .expect("one of the possible values")
        },
    )
}

/// `--region`: the names of [`RelightRegion`].
pub fn region_parser() -> impl clap::builder::TypedValueParser<Value = RelightRegion> {
    named(
        RelightRegion::ALL,
        RelightRegion::name,
        RelightRegion::describe,
    )
}

/// `--normals`: the names of [`NormalsMode`].
pub fn normals_parser() -> impl clap::builder::TypedValueParser<Value = NormalsMode> {
    named(NormalsMode::ALL, NormalsMode::name, NormalsMode::describe)
}

/// `--shadows`: the names of [`ShadowsMode`].
pub fn shadows_parser() -> impl clap::builder::TypedValueParser<Value = ShadowsMode> {
    named(ShadowsMode::ALL, ShadowsMode::name, ShadowsMode::describe)
}

/// `--back`: the names of [`BackMode`] (`BackMode::ALL`).
pub fn back_parser() -> impl clap::builder::TypedValueParser<Value = BackMode> {
    named(BackMode::ALL, BackMode::name, BackMode::describe)
}

/// `--highlights`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum HighlightsArg {
    /// Separate the highlights and re-render them for the new light.
    Relight,
    /// Scale them by the diffuse ratio (eq. 13 as is).
    Scale,
}

/// `--folds`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum FoldsArg {
    /// Bound the ratio at the face's creases and folds.
    Bound,
    /// Leave it as eq. 13 gives it.
    Off,
}

/// `--repair`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum RepairArg {
    /// On when pixels too dark, saturated or off in one channel cover at least 5 % of the skin; repairs those only (face paint and make-up keep their colour).
    Auto,
    /// Always repair every outlier (also pixels off the skin's model in all channels: shadows, creases, paint).
    On,
    /// Never repair.
    Off,
}

impl From<RepairArg> for RepairMode {
    fn from(r: RepairArg) -> RepairMode {
        match r {
            RepairArg::Auto => RepairMode::Auto,
            RepairArg::On => RepairMode::On,
            RepairArg::Off => RepairMode::Off,
        }
    }
}

impl InputArgs {
    /// The radiometric transfer these flags ask for; `None` = the photo's default (sRGB for
    /// 8-bit photos, linear for 16-bit and float ones).
    pub fn transfer(&self) -> anyhow::Result<Option<Transfer>> {
        if self.linear {
            return Ok(Some(Transfer::Linear));
        }
        match self.gamma {
            Some(g) => Ok(Some(Transfer::gamma(g).context("--gamma")?)),
            None => Ok(None),
        }
    }

    /// The `--back` given, or this command's default.
    pub fn back_or(&self, default: BackMode) -> BackMode {
        self.back.unwrap_or(default)
    }

    /// Analysis options from these flags; `default_back` is the command's default `--back`.
    pub fn analyze_options(&self, default_back: BackMode) -> anyhow::Result<AnalyzeOptions> {
        let landmarks = match &self.landmarks {
            Some(p) => Some(LandmarkInput::read(p)?),
            None => None,
        };
        Ok(AnalyzeOptions {
            landmarks,
            face: match self.face {
                Some(i) => FaceSelect::Index(i),
                None => FaceSelect::All,
            },
            back: self.back_or(default_back),
            region: self.region,
            normals: self.normals,
            shadows: self.shadows,
        })
    }
}

impl OutputArgs {
    /// Checks, before any work, that the outputs can be written: not an input, not existing
    /// without --force. (The final write checks again, atomically.)
    pub fn precheck(&self, inputs: &[&Path]) -> anyhow::Result<()> {
        if self.save_outliers.is_some() && self.repair == RepairArg::Off {
            anyhow::bail!(
                "--save-outliers needs --repair auto or on (with off no outliers are looked for)"
            );
        }
        let mut outs = vec![self.output.as_path()];
        outs.extend(self.sphere.as_deref());
        outs.extend(self.save_outliers.as_deref());
        for out in outs {
            relight::check_output(out, inputs, self.force)?;
        }
        Ok(())
    }

    /// Relight options from these flags.
    pub fn relight_options(&self) -> RelightOptions {
        RelightOptions {
            repair: self.repair.into(),
            albedo_bound: self.albedo_bound.0,
            highlights: self.highlights == HighlightsArg::Relight,
            folds: self.folds == FoldsArg::Bound,
            ..RelightOptions::default()
        }
    }
}

/// Loads the photo and analyzes its faces; a photo without a face is `relight::Error::NoFace` (exit 3).
pub fn load_and_analyze(
    relighter: &Relighter,
    path: &Path,
    input: &InputArgs,
    default_back: BackMode,
) -> anyhow::Result<(LoadedPhoto, Vec<FaceAnalysis>)> {
    let transfer = input.transfer()?;
    let photo = relight::profile::stage("decode", || {
        relight::load(path, &relight::Limits::default())
    })?;
    let opts = input.analyze_options(default_back)?;
    // The faces found while the photo is converted to linear light.
    Ok(relighter.load_and_analyze(photo, transfer, &opts)?)
}

/// Tells the user which faces a command worked on when there were several.
pub fn say_faces(faces: &[FaceAnalysis], total_found: usize) {
    if total_found > 1 {
        let which: Vec<String> = faces.iter().map(|f| f.index.to_string()).collect();
        eprintln!(
            "relight: {total_found} faces found; relighting face(s) {} (pick one with --face N)",
            which.join(", ")
        );
    }
}

/// Relights every analyzed face to its target and writes the photo (and the spheres). Takes the
/// photo's linear pixels (relit in place, not copied: 150 MB at 12 megapixels); `photo.linear`
/// is empty afterwards.
pub fn relight_and_write(
    photo: &mut LoadedPhoto,
    jobs: &[RelightJob<'_>],
    out: &OutputArgs,
) -> anyhow::Result<relight::Relit> {
    let linear = std::mem::replace(&mut photo.linear, relight::LinearImage::new(0, 0));
    let relit = relight::relight_faces_into(photo, linear, jobs, &out.relight_options())?;
    let photo = &*photo;
    if let Some(sphere) = &out.sphere {
        let pairs: Vec<(ShRgb, ShRgb)> = jobs
            .iter()
            .map(|j| (j.analysis.estimate.sh, j.target))
            .collect();
        let img = relight::sphere_sheet(&pairs, 256);
        relight::save_png(img, sphere, &[photo.path()], out.force)
            .with_context(|| format!("writing {}", sphere.display()))?;
    }
    if let Some(path) = &out.save_outliers {
        // `precheck` refused --repair off, so the mask exists.
        if let Some(img) = relit.outlier_image() {
            relight::save_png(img, path, &[photo.path()], out.force)
                .with_context(|| format!("writing {}", path.display()))?;
        }
    }
    if out.beside {
        let img = photo.before_after(&relit)?;
        if out.output == Path::new("-") {
            // No extension to choose a format by: PNG.
            relight::save_png(img, &out.output, &[photo.path()], out.force)?;
        } else {
            let inputs: Vec<&Path> = photo.path().into_iter().collect();
            relight::save_image(img, &out.output, &inputs, out.force)?;
        }
    } else {
        relight::save_like(photo, &relit, &out.output, out.force)?;
    }
    Ok(relit)
}

#[cfg(test)]
mod tests {
    use super::AlbedoBound;

    #[test]
    fn albedo_bound_is_a_quantile_or_off() {
        assert_eq!("off".parse::<AlbedoBound>(), Ok(AlbedoBound(None)));
        assert_eq!("0.99".parse::<AlbedoBound>(), Ok(AlbedoBound(Some(0.99))));
        assert_eq!("1".parse::<AlbedoBound>(), Ok(AlbedoBound(Some(1.0))));
        for bad in ["0", "1.5", "-0.2", "NaN", "x", ""] {
            assert!(bad.parse::<AlbedoBound>().is_err(), "{bad:?} accepted");
        }
    }
}
