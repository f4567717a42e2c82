//! `relight rotate PHOTO --yaw DEG [--pitch DEG] [--roll DEG] -o OUT`: relight every face by
//! rotating its estimated radiance environment map (the paper's eq. 8 and §6), in the rotation
//! convention of the lighting core: yaw is right-handed about the camera's +y axis (a light in
//! front of the face moves toward the image's right for positive yaw), pitch about +x (a frontal
//! light moves up for positive pitch), roll about +z (counter-clockwise in the image).

use std::path::PathBuf;

use relight::{target, RelightJob, Relighter, Rotation};

use crate::common::{self, InputArgs, OutputArgs};

/// Flags of `relight rotate`.
#[derive(clap::Args)]
#[command(after_help = "Examples:
  relight rotate portrait.jpg --yaw 30 -o rotated.jpg
  relight rotate portrait.jpg --yaw -45 --pitch 10 --back dark -o rotated.jpg --sphere spheres.png")]
pub struct Args {
    /// The photo.
    pub photo: PathBuf,
    /// Rotation of the environment about the camera's vertical axis, degrees.
    #[arg(long, allow_hyphen_values = true, value_name = "DEG")]
    pub yaw: f32,
    /// Rotation about the camera's horizontal axis, degrees.
    #[arg(
        long,
        default_value_t = 0.0,
        allow_hyphen_values = true,
        value_name = "DEG"
    )]
    pub pitch: f32,
    /// Rotation about the viewing axis, degrees.
    #[arg(
        long,
        default_value_t = 0.0,
        allow_hyphen_values = true,
        value_name = "DEG"
    )]
    pub roll: f32,
    // Hook for `--sequence START:END:STEP` (issue 6): a sequence renders one `Rotation` per frame
    // with this same per-frame code (`rotate_frame`), and writes the frames with an encoder.
    #[command(flatten)]
    pub input: InputArgs,
    #[command(flatten)]
    pub output: OutputArgs,
}

/// Runs `relight rotate`.
pub fn run(args: Args) -> anyhow::Result<()> {
    args.output.precheck(&[args.photo.as_path()])?;
    let rotation = Rotation::new(args.yaw, args.pitch, args.roll)?;
    let relighter = Relighter::new();
    let (photo, faces) = common::load_and_analyze(&relighter, &args.photo, &args.input)?;
    common::say_faces(&faces, faces.first().map_or(0, |f| f.faces_found));
    let jobs = rotate_frame(&faces, rotation);
    common::relight_and_write(&photo, &jobs, &args.output)?;
    Ok(())
}

/// The jobs of one rotated frame: every face's map rotated by `rotation`.
pub fn rotate_frame(faces: &[relight::FaceAnalysis], rotation: Rotation) -> Vec<RelightJob<'_>> {
    faces
        .iter()
        .map(|f| RelightJob {
            analysis: f,
            target: target::rotated(&f.estimate, rotation),
        })
        .collect()
}
