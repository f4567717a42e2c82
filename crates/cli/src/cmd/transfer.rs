//! `relight transfer PHOTO --from REF -o OUT`: relight every face of PHOTO with the light of a
//! face in another photo (the paper's eq. 13: I′ = I · E_ref(n) / E(n)).
//!
//! The paper's caveat: E_ref carries the reference person's average skin albedo, so the transfer
//! is faithful only when the two people have similar skin colours; otherwise the photo takes on
//! the reference's skin tone and brightness. `--keep-colour` and `--keep-brightness` remove that:
//! they rescale E_ref so the face keeps its own mean colour and/or brightness, moving only the
//! light's shape (direction, softness, shadows).

use std::path::PathBuf;

use relight::{target, AnalyzeOptions, FaceSelect, Keep, LandmarkInput, RelightJob, Relighter};

use crate::common::{self, InputArgs, OutputArgs};
use relight::BackMode;

/// Flags of `relight transfer`.
#[derive(clap::Args)]
#[command(after_help = "Examples:
  relight transfer portrait.jpg --from reference.jpg -o lit.jpg
  relight transfer portrait.jpg --from reference.jpg --keep-colour --keep-brightness -o lit.jpg
  relight transfer a.pgm --from b.pgm --linear --landmarks a.json --ref-landmarks a.json -o out.pgm")]
pub struct Args {
    /// The photo to relight.
    pub photo: PathBuf,
    /// The reference photo whose lighting is copied.
    #[arg(long, value_name = "REF")]
    pub from: PathBuf,
    /// Geometry of the reference from a landmark file instead of the detector.
    #[arg(long, value_name = "FILE")]
    pub ref_landmarks: Option<PathBuf>,
    /// Use face N of the reference (default: its first face).
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub ref_face: usize,
    /// Keep the photo's own mean skin colour (for people whose skin differs from the reference's).
    #[arg(long, alias = "keep-color")]
    pub keep_colour: bool,
    /// Keep the photo's own mean face brightness.
    #[arg(long)]
    pub keep_brightness: bool,
    #[command(flatten)]
    pub input: InputArgs,
    #[command(flatten)]
    pub output: OutputArgs,
}

/// Runs `relight transfer`.
pub fn run(args: Args) -> anyhow::Result<()> {
    args.output
        .precheck(&[args.photo.as_path(), args.from.as_path()])?;
    let relighter = Relighter::for_few_photos();
    let ref_opts = AnalyzeOptions {
        landmarks: match &args.ref_landmarks {
            Some(p) => Some(LandmarkInput::read(p)?),
            None => None,
        },
        face: FaceSelect::Index(args.ref_face),
        back: args.input.back_or(BackMode::None),
        // The reference only gives its light: its face's estimate is all that is used.
        region: relight::RelightRegion::Face,
        normals: args.input.normals,
        shadows: args.input.shadows,
    };
    // Two photos and the models: the models load while both photos decode, then the two
    // photos are analyzed side by side (loading is most of this command's wall time).
    let needs_models = args.input.landmarks.is_none() || ref_opts.landmarks.is_none();
    let (models, photos) = rayon::join(
        || {
            if needs_models {
                relighter.load_models()
            } else {
                Ok(())
            }
        },
        || {
            rayon::join(
                || -> anyhow::Result<_> {
                    Ok(relight::LoadedPhoto::load(
                        &args.photo,
                        args.input.transfer()?,
                    )?)
                },
                // The reference is decoded the same way as the photo (same --gamma / --linear).
                || -> anyhow::Result<_> {
                    Ok(relight::LoadedPhoto::load(
                        &args.from,
                        args.input.transfer()?,
                    )?)
                },
            )
        },
    );
    let (mut photo, reference) = (photos.0?, photos.1?);
    models?;
    let opts = args.input.analyze_options(BackMode::None)?;
    let (faces, ref_faces) = rayon::join(
        || relighter.analyze(&photo, &opts),
        || relighter.analyze(&reference, &ref_opts),
    );
    let faces = faces?;
    common::say_faces(&faces, faces.first().map_or(0, |f| f.faces_found));
    let ref_faces = ref_faces?;
    let light = ref_faces[0].estimate.sh;
    let keep = Keep {
        colour: args.keep_colour,
        brightness: args.keep_brightness,
    };
    let jobs: Vec<RelightJob<'_>> = faces
        .iter()
        .map(|f| RelightJob {
            analysis: f,
            target: target::transferred(f, &light, keep),
        })
        .collect();
    common::relight_and_write(&mut photo, &jobs, &args.output)?;
    Ok(())
}
