//! `relight studio` (not yet implemented).

/// Flags of `relight studio`.
#[derive(clap::Args)]
pub struct Args {}

/// Runs `relight studio`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`relight studio` is not implemented yet")
}
