//! `relight geometry PHOTO -o DIR`: the face geometry the method works on (the normals n(v) of
//! the paper's eq. 1–2 and 16, the skin mask that chooses the pixels of eq. 16), written out so a
//! person can see what was fitted and other programs can reuse it. Glue only.
//!
//! Writes into DIR (names and fields are read by outside scripts: keep them stable):
//! - `landmarks.json`: `{"version": 1, "image": {"width", "height"}, "faces": [{"bbox": [x, y, w,
//!   h], "score", "landmarks": 468 × [x, y, z]}]}`, image pixels of the upright photo
//!   (`relight::geometry_files`); readable back with `--landmarks`.
//! - `normals.png`: RGB = (n + 1)/2 of the camera-frame normal (x right, y up, z toward the
//!   viewer); black (0, 0, 0) off the faces.
//! - `mask.png`: 8-bit soft face mask (255 inside, feathered edge).
//! - `regions.png`: region labels in the colours of the region palette (`relight::GeometryFiles::regions`).
//! - `overlay.png`: the photo with each face's mesh, contours, box and index drawn on it.

use std::path::{Path, PathBuf};

use anyhow::Context as _;
use relight::{FaceSelect, LandmarkInput, LoadedPhoto, Relighter};

/// Flags of `relight geometry`.
#[derive(clap::Args)]
#[command(after_help = "Examples:
  relight geometry portrait.jpg -o geo/                      (every face: geo/landmarks.json, normals.png, ...)
  relight geometry group.jpg --face 1 -o geo1/               (only face 1; faces are numbered by size from 0)
  relight geometry portrait.jpg --landmarks clicks.json -o geo/   (the manual route: your feature points)
  relight rotate other.jpg --landmarks geo/landmarks.json --yaw 30 -o out.jpg   (reuse for the same pose)

Writes landmarks.json ({\"faces\": [{\"bbox\": [x, y, w, h], \"score\", \"landmarks\": 468 x [x, y, z]}]},
image pixels), normals.png (RGB = (n + 1)/2, camera frame: x right, y up, z toward the viewer),
mask.png (8-bit soft mask), regions.png and overlay.png (the mesh drawn on the photo). The file
formats are in the README (Geometry files).")]
pub struct Args {
    /// The photo (JPEG, PNG, WebP, TIFF, PNM; EXIF orientation is applied).
    pub photo: PathBuf,
    /// Output folder (created if missing).
    #[arg(short, long, value_name = "DIR")]
    pub output: PathBuf,
    /// Use this landmark file (468-point file from `relight geometry`, or feature points)
    /// instead of detecting faces.
    #[arg(long, value_name = "FILE")]
    pub landmarks: Option<PathBuf>,
    /// Only face N (0 = the largest); default: every face.
    #[arg(long, value_name = "N")]
    pub face: Option<usize>,
    /// Overwrite existing output files.
    #[arg(long)]
    pub force: bool,
}

/// The files written into the output folder, in the order they are written.
pub const OUTPUTS: [&str; 5] = [
    "landmarks.json",
    "normals.png",
    "mask.png",
    "regions.png",
    "overlay.png",
];

/// Runs `relight geometry`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let photo = LoadedPhoto::load(&args.photo, None)?;
    let landmarks = match &args.landmarks {
        Some(p) => Some(LandmarkInput::read(p)?),
        None => None,
    };
    let select = args.face.map_or(FaceSelect::All, FaceSelect::Index);
    let relighter = Relighter::for_few_photos();
    let (count, geo) = relighter.geometry(&photo, landmarks.as_ref(), select)?;

    // Refuse before writing anything, so an existing file never leaves a half-written folder.
    std::fs::create_dir_all(&args.output)
        .with_context(|| format!("cannot create output folder {}", args.output.display()))?;
    let mut inputs: Vec<&Path> = vec![&args.photo];
    if let Some(l) = &args.landmarks {
        inputs.push(l);
    }
    let paths: Vec<PathBuf> = OUTPUTS.iter().map(|n| args.output.join(n)).collect();
    for p in &paths {
        relight::check_output(p, &inputs, args.force)?;
    }

    let chosen: Vec<&relight::Geometry> = geo.iter().map(|(_, g)| g).collect();
    let files = relight::geometry_files(&photo, &chosen)?;
    relight::save_text(&files.landmarks_json, &paths[0], &inputs, args.force)?;
    let src = Some(args.photo.as_path());
    relight::save_png(files.normals, &paths[1], &[src], args.force)?;
    relight::save_png(files.mask, &paths[2], &[src], args.force)?;
    relight::save_png(files.regions, &paths[3], &[src], args.force)?;
    relight::save_png(files.overlay, &paths[4], &[src], args.force)?;

    let which = match args.face {
        Some(i) => format!("face {i} of {count}"),
        None if count > 1 => format!("all {count} faces (largest first; pick one with --face N)"),
        None => "1 face".to_string(),
    };
    eprintln!(
        "relight: {}: {which}; wrote {}",
        photo.name(),
        args.output.display()
    );
    Ok(())
}
