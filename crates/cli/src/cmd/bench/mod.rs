//! `relight bench`: the benchmarks, one module each; the protocols and their measures are in
//! `relight_bench`, this module parses the flags and prints.
//!
//! * [`yale`]: ground truth anyone can run, on the Extended Yale Face Database B (cropped;
//!   Georghiades, Belhumeur & Kriegman, PAMI 2001; Lee, Ho & Kriegman, PAMI 2005): T1 transfer
//!   (eq. 13), T2 rotation (eq. 8, the paper's Fig. 6), T3 light direction.
//! * [`head`]: the whole head's ground truth on the reference data's head scan: transfer and
//!   rotation with `--region face` and `--region head`, scored over the whole head, the face
//!   and the rest of the head.
//! * [`batch`]: the throughput of `relight batch` on ~1-megapixel JPEGs against decoding and
//!   re-encoding the same photos, and the time of each stage (decode, detect, mesh, raster,
//!   estimate (eq. 16), ratio (eq. 8), repair (§5.1), encode).

pub mod batch;
pub mod head;
pub mod yale;

pub use batch::BatchBenchArgs;
pub use head::HeadArgs;
pub use yale::YaleArgs;

/// Flags of `relight bench`.
#[derive(clap::Args)]
#[command(after_help = "Examples:
  relight bench yale --data ../shared/data/yale-b --json yale.json
  relight bench head --scan ../shared/data/heads/lee-perry-smith
  relight bench batch --faces ../shared/data/faces --photos 64")]
pub struct Args {
    #[command(subcommand)]
    pub bench: Bench,
}

/// The benchmarks.
#[derive(clap::Subcommand)]
pub enum Bench {
    /// Extended Yale B (cropped): transfer, rotation and light-direction ground truth.
    #[command(after_help = "Example:
  relight bench yale --data ../shared/data/yale-b --json yale.json
  relight bench yale --data ../shared/data/yale-b --subjects 01,02 --repair off")]
    Yale(YaleArgs),
    /// The head scan rendered under known lights: the whole head, the face and the rest of the
    /// head relit by transfer and rotation, against the render under the target light.
    #[command(after_help = "Example:
  relight bench head --scan ../shared/data/heads/lee-perry-smith --json head.json")]
    Head(HeadArgs),
    /// Throughput of `relight batch` on ~1-megapixel JPEGs against decoding and re-encoding alone.
    #[command(after_help = "Example:
  relight bench batch --faces ../shared/data/faces --photos 64 --json batch.json

Makes ~1 MP JPEGs from the face photos, then per round times (a) decoding and re-encoding them
(same loader, encoder, atomic save and threads as the batch) and (b) `relight batch --yaw DEG`
over them, and prints photos/s and the ratio b/a; then times each stage on one thread.")]
    Batch(BatchBenchArgs),
}

/// Runs `relight bench`.
pub fn run(args: Args) -> anyhow::Result<()> {
    match args.bench {
        Bench::Yale(a) => yale::run(a),
        Bench::Head(a) => head::run(a),
        Bench::Batch(a) => batch::run(a),
    }
}
