//! `relight bench head --scan DIR [--json FILE]`: ground truth for the whole head — the head
//! scan rendered under directional lights with ambient, relit by transfer (eq. 13) and rotation
//! (eq. 8) with `--region face` and `--region head`, scored over the whole head, the face mask
//! and the rest of the head beside the identity. The protocol is `relight_bench::head`; this
//! module parses the flags and prints.

use std::path::PathBuf;
use std::time::Instant;

use relight::{BackMode, NormalsMode, RelightOptions, Relighter, RepairMode, ShadowsMode};
use relight_bench::head::{self, HeadOptions, HeadRun, Summary};

use crate::common::{back_parser, normals_parser, shadows_parser, AlbedoBound, RepairArg};

/// Flags of `relight bench head`.
#[derive(clap::Args)]
pub struct HeadArgs {
    /// The head scan's folder (`LeePerrySmith.glb`, `Map-COL.jpg`).
    #[arg(
        long,
        value_name = "DIR",
        default_value = "../shared/data/heads/lee-perry-smith"
    )]
    pub scan: PathBuf,
    /// Side of the rendered photos in pixels.
    #[arg(long, value_name = "PX", default_value_t = 640)]
    pub size: usize,
    /// The §5.1 repair on the relit photos.
    #[arg(long, value_enum, default_value_t = RepairArg::Auto, value_name = "MODE")]
    pub repair: RepairArg,
    /// The bound on implausible brightening, as for the relighting commands.
    #[arg(long, default_value = "0.99", value_name = "Q|off")]
    pub albedo_bound: AlbedoBound,
    /// A diagnostic: the scan's true normals in place of the pipeline's (the face mesh's and the
    /// head geometry's); the difference to a normal run is the geometry's share of the error.
    #[arg(long)]
    pub scan_normals: bool,
    /// The face's normals, as for the relighting commands (`--normals`).
    #[arg(long, value_parser = normals_parser(), default_value = "mesh", value_name = "MODE")]
    pub normals: NormalsMode,
    /// The face's own shadows, as for the relighting commands (`--shadows`).
    #[arg(long, value_parser = shadows_parser(), default_value = "off", value_name = "MODE")]
    pub shadows: ShadowsMode,
    /// The back assumption of the rotation task, as `relight rotate --back`.
    #[arg(long, value_parser = back_parser(), default_value = "dark", value_name = "MODE")]
    pub back: BackMode,
    /// Write every case as a PNG into this folder (created if missing): the input, the relit
    /// photo and the target render side by side.
    #[arg(long, value_name = "DIR")]
    pub save: Option<PathBuf>,
    /// Write every case and the medians as JSON.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Overwrite --json if it exists.
    #[arg(long)]
    pub force: bool,
}

/// Runs `relight bench head`.
pub fn run(args: HeadArgs) -> anyhow::Result<()> {
    let start = Instant::now();
    if let Some(j) = &args.json {
        relight::check_output(j, &[], args.force)?;
    }
    let relighter = Relighter::with_models()?;
    let opts = HeadOptions {
        size: args.size,
        relight: RelightOptions {
            repair: RepairMode::from(args.repair),
            albedo_bound: args.albedo_bound.0,
            ..RelightOptions::default()
        },
        scan_normals: args.scan_normals,
        normals: args.normals,
        shadows: args.shadows,
        rotation_back: args.back,
        save: args.save.clone(),
    };
    if let Some(dir) = &args.save {
        std::fs::create_dir_all(dir)
            .map_err(|e| anyhow::anyhow!("cannot create {}: {e}", dir.display()))?;
    }
    let run = head::run(&relighter, &args.scan, &opts)?;
    print_table(&run, start.elapsed().as_secs_f64());
    if let Some(j) = &args.json {
        let text = serde_json::to_string_pretty(&run)? + "\n";
        relight::save_text(&text, j, &[], args.force)?;
    }
    Ok(())
}

fn print_table(run: &HeadRun, elapsed: f64) {
    println!(
        "head scan {}², {} lights, {} cases, {} normals, shadows {}, rotation back {}; pixels: whole head {}, face {}, rest of head {}; {elapsed:.1} s",
        run.size,
        run.lights.len(),
        run.cases.len(),
        if run.scan_normals { "the scan's" } else { "the pipeline's" },
        run.shadows,
        run.rotation_back,
        run.pixels[0],
        run.pixels[1],
        run.pixels[2]
    );
    println!(
        "the face's normals ({}) against the scan's over the face's skin: median {:.1}°, 90th percentile {:.1}°",
        run.normals, run.normal_error_deg[0], run.normal_error_deg[1]
    );
    println!("medians, PSNR dB on linear values (peak 1); identity: the input photo unchanged");
    println!("{}", Summary::HEADER);
    for s in &run.summaries {
        println!("{s}");
    }
}
