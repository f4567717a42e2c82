//! Writes the person matte's models as tract NNEF archives next to their ONNX files:
//! `selfie_segmentation.nnef.tar` and `selfie_segmentation_landscape.nnef.tar`, the embedded
//! form (`relight_head::matte::decluttered_nnef`; docs/notes/matte.md). Run by
//! `scripts/models/make_models.sh` after the ONNX conversion:
//!
//!     cargo run --release -p relight-head --example export_nnef -- models/mediapipe

use relight_head::matte::{decluttered_nnef, MatteModel};

fn main() {
    let dir = std::path::PathBuf::from(
        std::env::args()
            .nth(1)
            .unwrap_or_else(|| "models/mediapipe".into()),
    );
    for model in [MatteModel::General, MatteModel::Landscape] {
        let onnx = dir.join(format!("{}.onnx", model.name()));
        let out = dir.join(format!("{}.nnef.tar", model.name()));
        let run = || -> Result<(), String> {
            let bytes = std::fs::read(&onnx).map_err(|e| format!("{}: {e}", onnx.display()))?;
            let tar = decluttered_nnef(model, &bytes).map_err(|e| e.to_string())?;
            // Written beside and renamed, so a failed run leaves no partial archive.
            let tmp = out.with_extension("tar.part");
            std::fs::write(&tmp, &tar).map_err(|e| format!("{}: {e}", tmp.display()))?;
            std::fs::rename(&tmp, &out).map_err(|e| format!("{}: {e}", out.display()))?;
            println!("{} ({} bytes)", out.display(), tar.len());
            Ok(())
        };
        if let Err(e) = run() {
            eprintln!("export_nnef: {e}");
            std::process::exit(1);
        }
    }
}
