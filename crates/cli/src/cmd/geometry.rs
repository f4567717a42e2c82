//! `relight geometry` (not yet implemented).

/// Flags of `relight geometry`.
#[derive(clap::Args)]
pub struct Args {}

/// Runs `relight geometry`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`relight geometry` is not implemented yet")
}
