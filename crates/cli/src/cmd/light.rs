//! `relight light` (not yet implemented).

/// Flags of `relight light`.
#[derive(clap::Args)]
pub struct Args {}

/// Runs `relight light`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`relight light` is not implemented yet")
}
