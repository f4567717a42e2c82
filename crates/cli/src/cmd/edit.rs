//! `relight edit PHOTO [--add-light DIR:COLOR:INTENSITY]... [--ambient X] [--warmth K]
//! [--rotate YAW[,PITCH[,ROLL]]] -o OUT`: edits a person can think in, applied to each face's
//! estimated radiance environment map (the paper's §7 "interactive lighting editing" by changing
//! coefficients), then relit by the ratio image (eq. 13).
//!
//! Units are relative to the face as photographed, so the same edit means the same on a dark and
//! a bright photo: a light of intensity 1 adds, on the part of the face it faces, as much light as
//! the face's current mean brightness; `--ambient 0.2` adds a fifth of it everywhere. Lights are
//! tinted by the face's own skin colour (the map includes albedo, eq. 16) times COLOR.

use std::path::PathBuf;

use relight::{target, AddLight, Edit, RelightJob, Relighter, Rotation};

use crate::common::{self, InputArgs, OutputArgs};

/// Flags of `relight edit`.
#[derive(clap::Args)]
#[command(after_help = "Examples:
  relight edit portrait.jpg --add-light -1,0.3,1:white:0.8 -o edited.jpg
  relight edit portrait.jpg --add-light 1,0,0.5:#ffd0a0:1.2 --ambient 0.1 --warmth 0.3 -o edited.jpg
  relight edit portrait.jpg --rotate 20,5 --ambient -0.1 -o edited.jpg

DIR is x,y,z in the camera frame (x image-right, y up, z toward the viewer), the direction the
light comes FROM; COLOR is a name (white, warm, cool, red, green, blue) or #rrggbb; INTENSITY as above.
--warmth K > 0 shifts the light toward orange, K < 0 toward blue (about 1 = strong).")]
pub struct Args {
    /// The photo.
    pub photo: PathBuf,
    /// Add a directional light DIR:COLOR:INTENSITY (repeatable).
    #[arg(
        long = "add-light",
        value_name = "DIR:COLOR:INTENSITY",
        allow_hyphen_values = true
    )]
    pub add_light: Vec<AddLight>,
    /// Add (or, negative, remove) uniform light, in units of the face's mean brightness.
    #[arg(long, allow_hyphen_values = true, value_name = "X")]
    pub ambient: Option<f32>,
    /// Warm (K > 0) or cool (K < 0) the light.
    #[arg(long, allow_hyphen_values = true, value_name = "K")]
    pub warmth: Option<f32>,
    /// Rotate the environment: `YAW[,PITCH[,ROLL]]` in degrees (as `relight rotate`).
    #[arg(long, allow_hyphen_values = true, value_name = "YAW[,PITCH[,ROLL]]")]
    pub rotate: Option<Rotation>,
    #[command(flatten)]
    pub input: InputArgs,
    #[command(flatten)]
    pub output: OutputArgs,
}

/// Runs `relight edit`.
pub fn run(args: Args) -> anyhow::Result<()> {
    args.output.precheck(&[args.photo.as_path()])?;
    let edit = Edit {
        add_lights: args.add_light.clone(),
        ambient: args.ambient,
        warmth: args.warmth,
        rotation: args.rotate,
    };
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
            target: target::edited(f, &edit),
        })
        .collect();
    common::relight_and_write(&mut photo, &jobs, &args.output)?;
    Ok(())
}
