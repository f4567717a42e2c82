//! `relight edit` (not yet implemented).

/// Flags of `relight edit`.
#[derive(clap::Args)]
pub struct Args {}

/// Runs `relight edit`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`relight edit` is not implemented yet")
}
