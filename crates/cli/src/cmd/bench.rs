//! `relight bench` (not yet implemented).

/// Flags of `relight bench`.
#[derive(clap::Args)]
pub struct Args {}

/// Runs `relight bench`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`relight bench` is not implemented yet")
}
