//! The [`Engine`] of the program: the relight library (analysis by eq. 16, relighting by the
//! ratio image of eq. 8 / 13 — the code of `relight apply`, HDR projection).

use super::engine::{AnalyzeOptions, Analysis, Engine, Exported, StudioError};
use relight_sh::ShRgb;

/// The relight library behind the studio.
pub struct LibraryEngine {}

impl LibraryEngine {
    /// A new engine (models are loaded on first use).
    pub fn new() -> LibraryEngine {
        LibraryEngine {}
    }
}

impl Engine for LibraryEngine {
    fn analyze(&self, _bytes: &[u8], _opts: &AnalyzeOptions) -> Result<Analysis, StudioError> {
        Err(StudioError::Internal("the relight library is not wired in yet".into()))
    }
    fn export(&self, _a: &Analysis, _face: usize, _sh: &ShRgb) -> Result<Exported, StudioError> {
        Err(StudioError::Internal("the relight library is not wired in yet".into()))
    }
    fn hdr(&self, _b: &[u8], _yaw: f32, _o: &AnalyzeOptions) -> Result<ShRgb, StudioError> {
        Err(StudioError::Internal("the relight library is not wired in yet".into()))
    }
}
