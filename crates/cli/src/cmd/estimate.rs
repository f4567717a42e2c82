//! `relight estimate` (not yet implemented).

/// Flags of `relight estimate`.
#[derive(clap::Args)]
pub struct Args {}

/// Runs `relight estimate`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`relight estimate` is not implemented yet")
}
