//! `relight bench yale --data DIR [--json FILE]`: the Extended Yale B ground truth — T1
//! transfer (the paper's eq. 13), T2 rotation (eq. 8, Fig. 6), T3 light direction — run by
//! `relight_bench::yale` (geometry once per subject on its frontal photo, the crops decoded as
//! linear, every back assumption of §6), printed here as a table of medians and written as JSON.

use std::path::PathBuf;
use std::time::Instant;

use relight::{
    BackMode, FaceShape, NormalsMode, RelightOptions, RelightRegion, Relighter, RepairMode,
    ShadowsMode,
};
use relight_bench::yale::{self, Report, Run, Summaries, Summary, BACKS};

use crate::common::{normals_parser, region_parser, shadows_parser, AlbedoBound, RepairArg};

/// Flags of `relight bench yale`.
#[derive(clap::Args)]
pub struct YaleArgs {
    /// The data folder: `manifest.csv` and `yaleBNN/` subfolders.
    #[arg(long, value_name = "DIR")]
    pub data: PathBuf,
    /// Write the full results (every case) as JSON.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Overwrite --json if it exists.
    #[arg(long)]
    pub force: bool,
    /// Only these subjects (comma-separated ids as in the manifest, e.g. 01,02).
    #[arg(long, value_delimiter = ',', value_name = "IDS")]
    pub subjects: Vec<String>,
    /// The §5.1 repair on the relit photos.
    #[arg(long, value_enum, default_value_t = RepairArg::Auto, value_name = "MODE")]
    pub repair: RepairArg,
    /// The bound on implausible brightening, as for the relighting commands.
    #[arg(long, default_value = "0.99", value_name = "Q|off")]
    pub albedo_bound: AlbedoBound,
    /// What is relit, as for the relighting commands (the head's maps from the frontal photo).
    #[arg(long, value_parser = region_parser(), default_value = "head", value_name = "REGION")]
    pub region: RelightRegion,
    /// The face's normals, as for the relighting commands (refined: each photo's own).
    #[arg(long, value_parser = normals_parser(), default_value = "mesh", value_name = "MODE")]
    pub normals: NormalsMode,
    /// The face's own shadows, as for the relighting commands (`--shadows`).
    #[arg(long, value_parser = shadows_parser(), default_value = "off", value_name = "MODE")]
    pub shadows: ShadowsMode,
}

/// Runs `relight bench yale`.
pub fn run(args: YaleArgs) -> anyhow::Result<()> {
    let start = Instant::now();
    if let Some(j) = &args.json {
        relight::check_output(j, &[], args.force)?;
    }
    let subjects = yale::read_manifest(&args.data, &args.subjects)?;
    let relighter = Relighter::with_models()?;
    let ropts = RelightOptions {
        repair: RepairMode::from(args.repair),
        albedo_bound: args.albedo_bound.0,
        ..RelightOptions::default()
    };
    let mut warn = |m: &str| eprintln!("relight: bench yale: {m}");
    let run = Run::subjects(
        &relighter,
        &args.data,
        &subjects,
        &ropts,
        (
            args.region,
            FaceShape {
                normals: args.normals,
                shadows: args.shadows,
            },
        ),
        &mut warn,
    );
    let elapsed = start.elapsed().as_secs_f64();
    let sums = Summaries::of(&run);
    print_table(&args, &run, &sums, elapsed);
    let all_failed = run.all_failed();
    if let Some(j) = &args.json {
        let repair = format!("{:?}", args.repair).to_lowercase();
        let report = Report::new(run, sums, &args.data, &repair, elapsed);
        let text = serde_json::to_string_pretty(&report)? + "\n";
        relight::save_text(&text, j, &[], args.force)?;
    }
    if all_failed {
        anyhow::bail!("no subject could be benchmarked");
    }
    Ok(())
}

/// The medians of every task, one row each, and the T3 and nearly-black lines.
fn print_table(args: &YaleArgs, run: &Run, sums: &Summaries, elapsed: f64) {
    println!(
        "Extended Yale B (cropped), {} subject(s), {} photos used, linear decoding, repair {:?}, region {}, normals {}, shadows {}, {:.1} s",
        run.subjects_benchmarked(),
        run.photos_used,
        args.repair,
        args.region.name(),
        args.normals.name(),
        args.shadows.name(),
        elapsed
    );
    println!(
        "medians inside the face mask (PSNR dB on linear values, peak 1); crop: PSNR over the whole crop"
    );
    println!(
        "{:<28} {:>5} {:>8} {:>7} {:>9} | {:>9} {:>8} | {:>9} {:>8} | {:>6} {:>7}",
        "task",
        "n",
        "PSNR",
        "SSIM",
        "siMSE",
        "ident.PSNR",
        "SSIM",
        "gain PSNR",
        "SSIM",
        "crop",
        "id.crop"
    );
    // T1 under every back assumption; the main row is `relight transfer`'s default, none.
    row("T1 transfer (back none)", &sums.t1);
    for back in BACKS.iter().filter(|b| **b != BackMode::None) {
        let name = format!("T1 transfer, back {}", back.name());
        row(&name, &sums.t1_by_back[back.name()]);
    }
    for back in BACKS {
        let name = format!("T2 rotation, back {}", back.name());
        row(&name, &sums.t2_by_back[back.name()]);
    }
    // Per step with `relight rotate`'s default, dark.
    for (delta, s) in &sums.t2_dark_by_step {
        row(&format!("  T2 dark, Δ = {delta:+}°"), s);
    }
    println!(
        "T3 light direction: n {}, median error {:.1}° (clamped-cosine fit), {:.1}° (l = 1 band of the 9-term map)",
        run.t3.len(),
        sums.t3_median_deg.unwrap_or(f64::NAN),
        sums.t3_map_median_deg.unwrap_or(f64::NAN)
    );
    if let Some((b, p)) = &sums.t2_best_back {
        println!("T2: best back assumption by median PSNR: {b} ({p:.2} dB)");
    }
    if !run.nearly_black.is_empty() {
        let n: usize = run.nearly_black.values().map(Vec::len).sum();
        println!(
            "left out as nearly black (fewer than {:.0}% of face pixels at or above {:.1}/255): {n} photo(s)",
            yale::MIN_LIT_SHARE * 100.0,
            yale::DARK_LEVEL * 255.0
        );
    }
}

/// One row of the table: a task's medians, or `0` cases.
fn row(name: &str, s: &Option<Summary>) {
    let Some(s) = s else {
        println!("{name:<28}     0");
        return;
    };
    println!(
        "{:<28} {:>5} {:>8.2} {:>7.3} {:>9.5} | {:>10.2} {:>8.3} | {:>9.2} {:>8.3} | {:>6.2} {:>7.2}",
        name,
        s.n,
        s.psnr,
        s.ssim,
        s.si_mse,
        s.identity_psnr,
        s.identity_ssim,
        s.gain_psnr,
        s.gain_ssim,
        s.crop_psnr,
        s.identity_crop_psnr
    );
}
