//! Before/after sheets of the whole head relit (issue 13, item 7): each committable photo of the
//! reference data as it is, rotated by yaw −55° and +55° (eq. 8, `relight rotate`, back dark),
//! and under two Poly Haven HDRs (eq. 13, `relight apply`), all through the library as the
//! commands run it (the default region, the whole head), in one row of whole photos.
//!
//! ```text
//! cargo run --release -p relight --example head_sheets [SHARED_DIR [OUT_DIR [HEIGHT [NORMALS [SHADOWS]]]]]
//! ```
//! SHARED_DIR defaults to `../shared` (or `$RELIGHT_SHARED`), OUT_DIR to `relight-head-sheets` in
//! the system's temporary folder (the committed sheets: `-- ../shared docs/img/head`), HEIGHT
//! (each panel's height in the sheet, the photo scaled to it; 0 = full size) to 720, NORMALS
//! (`--normals`: mesh or refined) to mesh (the refined sheets: `-- ../shared docs/img/shape 720
//! refined`), SHADOWS (`--shadows`: off, soft or hard) to off (the shadow sheets: `-- ../shared
//! docs/img/shadows 720 mesh hard`). Writes `<photo>.jpg` per photo; docs/notes/head.md and
//! docs/notes/shape.md say what was seen in them.

use std::error::Error;
use std::path::{Path, PathBuf};

use relight::{
    relight_faces, target, AnalyzeOptions, BackMode, Intensity, LoadedPhoto, NormalsMode,
    RelightJob, RelightOptions, Relighter, Rotation, ShadowsMode,
};

type Res<T> = Result<T, Box<dyn Error>>;

/// The committable photos (../shared/README.md: "yes").
const PHOTOS: [&str; 4] = ["astronaut.png", "obama.jpg", "obama2.jpg", "biden.jpg"];
/// The two HDRs: a low warm sun, and a cool night street.
const HDRS: [&str; 2] = ["sunset.exr", "night.exr"];

fn main() {
    if let Err(e) = run() {
        eprintln!("head_sheets: {e}");
        std::process::exit(1);
    }
}

fn run() -> Res<()> {
    let mut args = std::env::args().skip(1);
    let shared = args
        .next()
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("RELIGHT_SHARED").map(PathBuf::from))
        .unwrap_or_else(|| PathBuf::from("../shared"));
    let out = args
        .next()
        .map(PathBuf::from)
        .unwrap_or_else(|| std::env::temp_dir().join("relight-head-sheets"));
    let height: u32 = args.next().map(|h| h.parse()).transpose()?.unwrap_or(720);
    let normals = match args.next() {
        None => NormalsMode::Mesh,
        Some(n) => NormalsMode::from_name(&n).ok_or(format!("normals {n:?}: mesh or refined"))?,
    };
    let shadows = match args.next() {
        None => ShadowsMode::Off,
        Some(s) => ShadowsMode::from_name(&s).ok_or(format!("shadows {s:?}: off, soft or hard"))?,
    };
    std::fs::create_dir_all(&out)?;
    let relighter = Relighter::new();
    let hdrs = HDRS
        .iter()
        .map(|h| relight::lighting::load_lighting(&shared.join("data/hdr/pmndrs").join(h)))
        .collect::<Result<Vec<_>, _>>()?;
    for name in PHOTOS {
        let photo = LoadedPhoto::load(&shared.join("data/faces").join(name), None)?;
        let faces = relighter.analyze(
            &photo,
            &AnalyzeOptions {
                back: BackMode::Dark,
                normals,
                shadows,
                ..AnalyzeOptions::default()
            },
        )?;
        let mut panels = vec![photo.photo.rgb8().into_owned()];
        for yaw in [-55.0f32, 55.0] {
            let turn = Rotation::new(yaw, 0.0, 0.0)?;
            let jobs: Vec<RelightJob<'_>> = faces
                .iter()
                .map(|a| RelightJob {
                    analysis: a,
                    target: target::rotated(&a.estimate, turn),
                })
                .collect();
            panels.push(relit_rgb8(&photo, &jobs)?);
        }
        for light in &hdrs {
            let jobs: Vec<RelightJob<'_>> = faces
                .iter()
                .map(|a| RelightJob {
                    analysis: a,
                    target: target::applied(a, light, Intensity::Auto),
                })
                .collect();
            panels.push(relit_rgb8(&photo, &jobs)?);
        }
        let stem = Path::new(name).file_stem().unwrap_or_default();
        let path = out.join(stem).with_extension("jpg");
        sheet(&panels, height).save(&path)?;
        println!("{}: {} face(s) → {}", name, faces.len(), path.display());
    }
    Ok(())
}

fn relit_rgb8(photo: &LoadedPhoto, jobs: &[RelightJob<'_>]) -> Res<image::RgbImage> {
    let relit = relight_faces(photo, jobs, &RelightOptions::default())?;
    Ok(photo.encode(&relit)?.to_rgb8())
}

/// The panels in one row, each scaled to `height` (0: as they are), 8 px white gaps.
fn sheet(panels: &[image::RgbImage], height: u32) -> image::RgbImage {
    let scaled: Vec<image::RgbImage> = panels
        .iter()
        .map(|p| {
            if height == 0 || height >= p.height() {
                return p.clone();
            }
            let w = (u64::from(p.width()) * u64::from(height) / u64::from(p.height())) as u32;
            image::imageops::resize(p, w.max(1), height, image::imageops::FilterType::Lanczos3)
        })
        .collect();
    let gap = 8;
    let h = scaled.iter().map(|p| p.height()).max().unwrap_or(1);
    let w: u32 = scaled.iter().map(|p| p.width() + gap).sum::<u32>() - gap;
    let mut out = image::RgbImage::from_pixel(w, h, image::Rgb([255, 255, 255]));
    let mut x = 0;
    for p in &scaled {
        image::imageops::replace(&mut out, p, i64::from(x), 0);
        x += p.width() + gap;
    }
    out
}
