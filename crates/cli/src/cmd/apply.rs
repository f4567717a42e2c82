//! `relight apply PHOTO LIGHT -o OUT`: relight every face with a lighting file (coefficients,
//! lights, or an HDR environment with yaw) or an `.hdr`/`.exr` environment directly, by the ratio
//! image of eq. 13 with E′ the given lighting. `--intensity auto` (default) keeps each face's mean
//! brightness, so the absolute scale of an HDR cannot blow the exposure.

use std::path::PathBuf;

use anyhow::Context as _;
use relight::{target, Intensity, RelightJob, Relighter};

use crate::common::{self, InputArgs, OutputArgs};

/// Flags of `relight apply`.
#[derive(clap::Args)]
#[command(after_help = "Examples:
  relight apply portrait.jpg studio.json -o lit.jpg
  relight apply portrait.jpg sunset.exr --intensity auto -o lit.jpg
  relight apply portrait.jpg rembrandt.json --intensity 1.5 -o lit.jpg --sphere spheres.png")]
pub struct Args {
    /// The photo.
    pub photo: PathBuf,
    /// A lighting JSON file, or an `.hdr` / `.exr` lat-long environment.
    pub light: PathBuf,
    /// `auto` keeps each face's mean brightness; a number multiplies the lighting as given
    /// (a coefficient file is in photo units: 1.0 = the photo's white).
    #[arg(long, default_value = "auto", value_name = "auto|VALUE")]
    pub intensity: Intensity,
    #[command(flatten)]
    pub input: InputArgs,
    #[command(flatten)]
    pub output: OutputArgs,
}

/// Runs `relight apply`.
pub fn run(args: Args) -> anyhow::Result<()> {
    args.output
        .precheck(&[args.photo.as_path(), args.light.as_path()])?;
    let light = relight::lighting::load_lighting(&args.light)
        .with_context(|| format!("reading lighting {}", args.light.display()))?;
    let relighter = Relighter::for_few_photos();
    let (mut photo, faces) = common::load_and_analyze(
        &relighter,
        &args.photo,
        &args.input,
        relight::BackMode::Dark,
    )?;
    common::say_faces(&faces, faces.first().map_or(0, |f| f.faces_found));
    let jobs: Vec<RelightJob<'_>> = faces
        .iter()
        .map(|f| RelightJob {
            analysis: f,
            target: target::applied(f, &light, args.intensity),
        })
        .collect();
    common::relight_and_write(&mut photo, &jobs, &args.output)?;
    Ok(())
}
