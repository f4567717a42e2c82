//! `relight transfer` (not yet implemented).

/// Flags of `relight transfer`.
#[derive(clap::Args)]
pub struct Args {}

/// Runs `relight transfer`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`relight transfer` is not implemented yet")
}
