//! `relight batch` (not yet implemented).

/// Flags of `relight batch`.
#[derive(clap::Args)]
pub struct Args {}

/// Runs `relight batch`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`relight batch` is not implemented yet")
}
