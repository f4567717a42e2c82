//! `relight sphere LIGHT -o sphere.png`: a lighting drawn as the lit sphere of Wen, Liu & Huang's
//! Fig. 5 insets (the radiance environment map `I_sphere(n)` of eq. 2 / 16 on a white diffuse
//! sphere seen from the camera), or with `--latlong` unrolled as a lat-long map. Glue only: the
//! picture is drawn by `relight::sphere` and written atomically by `relight::save_image`.

use std::path::PathBuf;

use relight::sphere::{latlong_image, sphere_image, Exposure};

/// Flags of `relight sphere`.
#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  relight sphere studio.exr -o studio.png\n  relight sphere lighting.json -o sphere.png --size 512 --exposure -1\n  relight sphere studio.exr -o studio-latlong.png --latlong"
)]
pub struct Args {
    /// A JSON lighting file (docs/lighting.md) or an .hdr / .exr lat-long environment.
    pub light: PathBuf,
    /// The picture to write (PNG, or any format relight writes, by extension).
    #[arg(short, long, value_name = "FILE")]
    pub output: PathBuf,
    /// Side of the sphere picture in pixels (the lat-long view is 2·N × N).
    #[arg(long, value_name = "N", default_value_t = 256,
          value_parser = clap::value_parser!(u32).range(1..=i64::from(relight::sphere::MAX_SIZE)))]
    pub size: u32,
    /// Fixed exposure in stops: radiance × 2^EV, so at 0 relight's 1.0 (the photo's white) is
    /// white. Default: auto exposure (the brightest channel on the picture is white).
    #[arg(long, value_name = "EV", allow_hyphen_values = true, value_parser = finite_ev)]
    pub exposure: Option<f32>,
    /// Draw the lat-long view instead of the sphere.
    #[arg(long)]
    pub latlong: bool,
    /// Overwrite the output file if it exists.
    #[arg(long)]
    pub force: bool,
}

/// `--exposure`: a finite number of stops (a usage error otherwise).
fn finite_ev(s: &str) -> Result<f32, String> {
    match s.parse::<f32>() {
        Ok(v) if v.is_finite() && v.abs() <= 64.0 => Ok(v),
        Ok(v) => Err(format!("{v} is not a number of stops between -64 and 64")),
        Err(e) => Err(e.to_string()),
    }
}

/// Runs `relight sphere`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let sh = relight::lighting::load_lighting(&args.light)?;
    let exposure = match args.exposure {
        Some(ev) => Exposure::Fixed { ev },
        None => Exposure::Auto { ev: 0.0 },
    };
    let img = if args.latlong {
        latlong_image(&sh, args.size, exposure)?
    } else {
        sphere_image(&sh, args.size, exposure)?
    };
    relight::save_image(img, &args.output, &[args.light.as_path()], args.force)?;
    Ok(())
}
