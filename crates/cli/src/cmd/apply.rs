//! `relight apply` (not yet implemented).

/// Flags of `relight apply`.
#[derive(clap::Args)]
pub struct Args {}

/// Runs `relight apply`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`relight apply` is not implemented yet")
}
