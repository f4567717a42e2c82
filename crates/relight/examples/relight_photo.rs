//! The library API end to end: load a photo, find its faces, estimate each face's radiance
//! environment map (eq. 16), turn the light 35° around the face (eq. 8) and save the relit photo
//! in the input's own format.
//!
//! ```text
//! cargo run --release -p relight --example relight_photo -- [IN] [OUT] [YAW]
//! ```
//! IN defaults to the repository's sample `data/astronaut.png`, OUT to
//! `relight-example.png` in the system's temporary folder (overwritten), YAW to 35 degrees.

use std::path::PathBuf;

use relight::{
    save_like, target, AnalyzeOptions, LoadedPhoto, RelightJob, RelightOptions, Relighter, Rotation,
};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args_os().skip(1);
    let input = args.next().map(PathBuf::from).unwrap_or_else(|| {
        PathBuf::from(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../data/astronaut.png"
        ))
    });
    let output = args
        .next()
        .map(PathBuf::from)
        .unwrap_or_else(|| std::env::temp_dir().join("relight-example.png"));
    let yaw: f32 = match args.next() {
        Some(y) => y.to_string_lossy().parse()?,
        None => 35.0,
    };

    // 1. Load: decoded upright, converted to linear light (sRGB for an 8-bit photo).
    let photo = LoadedPhoto::load(&input, None)?;
    println!(
        "{}: {}×{}",
        photo.name(),
        photo.photo.width(),
        photo.photo.height()
    );

    // 2. Find the faces and estimate each one's radiance environment map.
    let relighter = Relighter::new();
    let faces = relighter.analyze(&photo, &AnalyzeOptions::default())?;
    for f in &faces {
        let d = f.estimate.light_direction;
        println!(
            "face {}: bbox {:?}, {} pixels, residual {:.4}, light from ({:.2}, {:.2}, {:.2}), back {}",
            f.index,
            f.face.bbox.map(|v| v.round()),
            f.estimate.pixels,
            f.estimate.residual,
            d[0],
            d[1],
            d[2],
            f.estimate.back.name()
        );
    }

    // 3. Rotate each face's environment and relight by the ratio image.
    let turn = Rotation::new(yaw, 0.0, 0.0)?;
    let jobs: Vec<RelightJob> = faces
        .iter()
        .map(|f| RelightJob {
            analysis: f,
            target: target::rotated(&f.estimate, turn),
        })
        .collect();
    let relit = relight::relight_faces(&photo, &jobs, &RelightOptions::default())?;

    // 4. Save like the input (format from OUT's extension, bit depth, EXIF, ICC), atomically.
    save_like(&photo, &relit, &output, true)?;
    println!("light turned {yaw}°: wrote {}", output.display());
    Ok(())
}
