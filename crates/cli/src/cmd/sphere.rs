//! `relight sphere` (not yet implemented).

/// Flags of `relight sphere`.
#[derive(clap::Args)]
pub struct Args {}

/// Runs `relight sphere`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`relight sphere` is not implemented yet")
}
