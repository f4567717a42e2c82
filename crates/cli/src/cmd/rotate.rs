//! `relight rotate` (not yet implemented).

/// Flags of `relight rotate`.
#[derive(clap::Args)]
pub struct Args {}

/// Runs `relight rotate`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`relight rotate` is not implemented yet")
}
