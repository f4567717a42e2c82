//! The `relight` command-line tool: glue only. Each command parses its flags, calls the library
//! crates and reports. Errors are one line on stderr and a non-zero exit:
//! 1 for errors, 2 for usage errors (clap), 3 when no face was found.

mod alloc;
mod cmd;
mod common;
mod exit;

use clap::{Parser, Subcommand};

#[global_allocator]
static ALLOCATOR: alloc::HugePages = alloc::HugePages;

/// Relight the faces in photographs with radiance environment maps
/// (Wen, Liu & Huang, "Face Relighting with Radiance Environment Maps", MSR-TR-2002-111).
#[derive(Parser)]
#[command(name = "relight", version, about, long_about = None, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// The engine that runs the face models: tract (built in) or onnxruntime (a build with the
    /// `ort` feature, the library from $RELIGHT_ORT_DYLIB).
    #[arg(long, global = true, default_value = "tract", value_name = "ENGINE")]
    backend: relight_face::Backend,
    /// Print where the time went when the command has succeeded: each stage's wall time (decode,
    /// face models, conversion, estimate, matte, ratio, bounds, repair, encode, …), to stderr.
    #[arg(long, global = true)]
    timings: bool,
}

#[derive(Subcommand)]
enum Command {
    /// Print the canonical coefficients of a lighting file or HDR environment.
    Light(cmd::light::Args),
    /// Draw a lighting as a lit sphere (or a lat-long map).
    Sphere(cmd::sphere::Args),
    /// Find the faces in a photo and write their geometry (landmarks, normals, masks, overlay).
    Geometry(cmd::geometry::Args),
    /// Estimate the radiance environment map of each face (eq. 16).
    Estimate(cmd::estimate::Args),
    /// Relight by rotating the estimated environment (eq. 8).
    Rotate(cmd::rotate::Args),
    /// Relight with a lighting file or HDR environment (eq. 13).
    Apply(cmd::apply::Args),
    /// Relight with the lighting of another face photo (eq. 13).
    Transfer(cmd::transfer::Args),
    /// Edit the estimated lighting with lights, ambient, warmth and rotation.
    Edit(cmd::edit::Args),
    /// Relight many photos: folders, globs, manifests.
    Batch(cmd::batch::Args),
    /// Ground-truth benchmarks (Extended Yale B).
    Bench(cmd::bench::Args),
    /// The interactive editor in the browser.
    Studio(cmd::studio::Args),
}

fn main() {
    let cli = Cli::parse();
    relight_face::set_default_backend(cli.backend);
    let profile = cli.timings.then(relight::profile::Profile::start).flatten();
    let result = match cli.command {
        Command::Light(a) => cmd::light::run(a),
        Command::Sphere(a) => cmd::sphere::run(a),
        Command::Geometry(a) => cmd::geometry::run(a),
        Command::Estimate(a) => cmd::estimate::run(a),
        Command::Rotate(a) => cmd::rotate::run(a),
        Command::Apply(a) => cmd::apply::run(a),
        Command::Transfer(a) => cmd::transfer::run(a),
        Command::Edit(a) => cmd::edit::run(a),
        Command::Batch(a) => cmd::batch::run(a),
        Command::Bench(a) => cmd::bench::run(a),
        Command::Studio(a) => cmd::studio::run(a),
    };
    if let (Some(p), Ok(())) = (profile, &result) {
        eprint!("relight: {}", p.finish());
    }
    std::process::exit(exit::report(result));
}
