//! `relight light FILE [--json]`: the canonical coefficients of a lighting — a JSON lighting file
//! or an `.hdr` / `.exr` environment — as the radiance environment map of Wen, Liu & Huang eq. 16
//! (albedo 1, camera frame, relight's units). Glue only: `relight::lighting` loads and computes.
//!
//! Text output (for people): a table of the 9 coefficients and a summary. `--json` output (read by
//! outside scripts: keep it stable) is a valid version-1 lighting file:
//! `{"version": 1, "sh": [[r, g, b] × 9], "summary": {...}}` where `summary` holds
//! `direction` ([x, y, z] unit vector toward the dominant light, or null), `color` (average colour,
//! largest channel 1), `mean` (average radiance over all normals, RGB), `ambient` (darkest
//! radiance any normal sees, RGB, ≥ 0), `concentration` (0 = light from everywhere, 1 = one
//! directional light), `min_radiance` (the minimum over the sphere, RGB; negative = not
//! physical). Reading the file back ignores `summary`.

use std::io::Write as _;
use std::path::PathBuf;

use anyhow::Context as _;
use relight::lighting::{canonical_json, check_nonnegative, summarize};

/// Flags of `relight light`.
#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  relight light studio.exr\n  relight light key-and-fill.json --json > lighting.json"
)]
pub struct Args {
    /// A JSON lighting file (docs/lighting.md) or an .hdr / .exr lat-long environment.
    pub file: PathBuf,
    /// Print JSON ({"version": 1, "sh": [[r, g, b] × 9], "summary": {...}}) instead of a table.
    #[arg(long)]
    pub json: bool,
}

const NAMES: [&str; 9] = [
    "0,0", "1,-1", "1,0", "1,1", "2,-2", "2,-1", "2,0", "2,1", "2,2",
];

/// Runs `relight light`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let sh = relight::lighting::load_lighting(&args.file)?;
    let mut out = String::new();
    if args.json {
        out.push_str(&canonical_json(&sh));
    } else {
        let s = summarize(&sh);
        let check = check_nonnegative(&sh);
        out.push_str(&format!(
            "# {}: radiance environment map, 9 SH coefficients (l <= 2), camera frame (x right, y up, z toward viewer), albedo 1\n",
            args.file.display()
        ));
        out.push_str(&format!(
            "{:>6} {:>12} {:>12} {:>12}\n",
            "l,m", "red", "green", "blue"
        ));
        for (name, c) in NAMES.iter().zip(sh.0.iter()) {
            out.push_str(&format!(
                "{name:>6} {:>12.6} {:>12.6} {:>12.6}\n",
                c[0], c[1], c[2]
            ));
        }
        match s.direction {
            Some(d) => out.push_str(&format!(
                "direction      ({:+.3}, {:+.3}, {:+.3})  {}\n",
                d[0],
                d[1],
                d[2],
                describe(d)
            )),
            None => out.push_str("direction      none (light from everywhere alike)\n"),
        }
        out.push_str(&format!(
            "color          ({:.3}, {:.3}, {:.3})\n",
            s.color[0], s.color[1], s.color[2]
        ));
        out.push_str(&format!(
            "mean           ({:.4}, {:.4}, {:.4})\n",
            s.mean[0], s.mean[1], s.mean[2]
        ));
        out.push_str(&format!(
            "ambient        ({:.4}, {:.4}, {:.4})\n",
            s.ambient[0], s.ambient[1], s.ambient[2]
        ));
        out.push_str(&format!("concentration  {:.3}\n", s.concentration));
        let physical = if check.is_nonnegative(0.0) {
            "physical"
        } else {
            "NEGATIVE somewhere: not physical"
        };
        out.push_str(&format!(
            "min radiance   ({:.4}, {:.4}, {:.4})  {physical}\n",
            check.min[0], check.min[1], check.min[2]
        ));
    }
    let mut stdout = std::io::stdout().lock();
    stdout
        .write_all(out.as_bytes())
        .context("writing to stdout")?;
    stdout.flush().context("writing to stdout")?;
    Ok(())
}

/// "from the upper left, in front" in the viewer's terms (image left/right, up/down, front/back).
fn describe(d: [f32; 3]) -> String {
    let mut parts = Vec::new();
    let side = |v: f32, pos: &'static str, neg: &'static str| {
        if v > 0.38 {
            Some(pos)
        } else if v < -0.38 {
            Some(neg)
        } else {
            None
        }
    };
    if let Some(p) = side(d[1], "above", "below") {
        parts.push(p);
    }
    if let Some(p) = side(d[0], "image right", "image left") {
        parts.push(p);
    }
    if let Some(p) = side(d[2], "front", "behind") {
        parts.push(p);
    }
    if parts.is_empty() {
        "(mixed)".into()
    } else {
        format!("from {}", parts.join(", "))
    }
}
