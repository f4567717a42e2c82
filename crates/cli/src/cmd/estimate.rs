//! `relight estimate PHOTO [--json FILE]`: the radiance environment map of every face (eq. 16),
//! as JSON. The field names are read by outside scripts: keep them stable.

use std::path::PathBuf;

use anyhow::Context as _;
use relight::Relighter;

use crate::common::{self, InputArgs};

/// Flags of `relight estimate`.
#[derive(clap::Args)]
#[command(after_help = "Examples:
  relight estimate portrait.jpg
  relight estimate portrait.jpg --json light.json --sphere light.png
  relight estimate yaleB01_P00A+000E+00.pgm --linear --face 0")]
pub struct Args {
    /// The photo.
    pub photo: PathBuf,
    #[command(flatten)]
    pub input: InputArgs,
    /// Write the JSON here instead of stdout (`-` is stdout).
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Also draw each face's estimated lighting as a lit sphere (PNG, one per row).
    #[arg(long, value_name = "FILE")]
    pub sphere: Option<PathBuf>,
    /// Overwrite --json / --sphere files that exist.
    #[arg(long)]
    pub force: bool,
}

/// Runs `relight estimate`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let inputs = [args.photo.as_path()];
    for out in [&args.json, &args.sphere].into_iter().flatten() {
        if out.as_os_str() != "-" {
            relight::check_output(out, &inputs, args.force)?;
        }
    }
    let relighter = Relighter::for_few_photos();
    // An estimate relights nothing: the head's matte and geometry are not needed.
    let input = InputArgs {
        region: relight::RelightRegion::Face,
        ..args.input.clone()
    };
    let (photo, faces) =
        common::load_and_analyze(&relighter, &args.photo, &input, relight::BackMode::Dark)?;
    let report = relight::report::estimate_json(&photo, &faces);
    let text = serde_json::to_string_pretty(&report).context("serializing the estimate")? + "\n";
    if let Some(sphere) = &args.sphere {
        let pairs: Vec<_> = faces
            .iter()
            .map(|f| (f.estimate.sh, f.estimate.sh))
            .collect();
        let img = relight::sphere_sheet(&pairs, 256);
        relight::save_png(img, sphere, &[Some(args.photo.as_path())], args.force)?;
    }
    match &args.json {
        Some(p) if p.as_os_str() != "-" => relight::save_text(&text, p, &inputs, args.force)?,
        _ => {
            use std::io::Write as _;
            let mut out = std::io::stdout().lock();
            out.write_all(text.as_bytes())?;
            out.flush()?;
        }
    }
    Ok(())
}
