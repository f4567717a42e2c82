//! `relight rotate PHOTO --yaw DEG [--pitch DEG] [--roll DEG] -o OUT`: relight every face by
//! rotating its estimated radiance environment map (the paper's eq. 8 and §6), in the rotation
//! convention of the lighting core: yaw is right-handed about the camera's +y axis (a light in
//! front of the face moves toward the image's right for positive yaw), pitch about +x (a frontal
//! light moves up for positive pitch), roll about +z (counter-clockwise in the image).

use std::path::PathBuf;

use relight::{target, RelightJob, Relighter, Rotation};

use crate::common::{self, InputArgs, OutputArgs};

/// Flags of `relight rotate`.
#[derive(clap::Args)]
#[command(after_help = "Examples:
  relight rotate portrait.jpg --yaw 30 -o rotated.jpg
  relight rotate portrait.jpg --yaw -45 --pitch 10 --back dark -o rotated.jpg --sphere spheres.png
  relight rotate portrait.jpg --sequence -90:90:5 --inset -o turn.gif
  relight rotate portrait.jpg --sequence 0:360:10 --fps 24 -o turn.mp4      (MP4 and WebP need ffmpeg)
  relight rotate portrait.jpg --sequence -90:90:15 -o frames/               (a folder of PNG frames)

--sequence renders the paper's Figs. 5 and 7: one frame per yaw from START to END (inclusive) in steps of
STEP degrees, the environment turning around the face (pitch and roll stay as given).")]
pub struct Args {
    /// The photo.
    pub photo: PathBuf,
    /// Rotation of the environment about the camera's vertical axis, degrees.
    #[arg(
        long,
        allow_hyphen_values = true,
        value_name = "DEG",
        required_unless_present = "sequence",
        conflicts_with = "sequence"
    )]
    pub yaw: Option<f32>,
    /// Rotation about the camera's horizontal axis, degrees.
    #[arg(
        long,
        default_value_t = 0.0,
        allow_hyphen_values = true,
        value_name = "DEG"
    )]
    pub pitch: f32,
    /// Rotation about the viewing axis, degrees.
    #[arg(
        long,
        default_value_t = 0.0,
        allow_hyphen_values = true,
        value_name = "DEG"
    )]
    pub roll: f32,
    /// An animation instead of one photo: yaws START:END:STEP in degrees, written to OUT as
    /// .gif, .webp or .mp4 (the last two through ffmpeg), or a folder of PNG frames.
    #[arg(long, value_name = "START:END:STEP", allow_hyphen_values = true)]
    pub sequence: Option<Sequence>,
    /// Frames per second of the animation.
    #[arg(long, default_value_t = 12.0, requires = "sequence")]
    pub fps: f32,
    /// Draw each frame's rotated lit sphere in the corner of the frame.
    #[arg(long, requires = "sequence")]
    pub inset: bool,
    /// Longest side of the animation's frames in pixels (the photo is scaled down to it; 0 keeps
    /// the full resolution).
    #[arg(long, default_value_t = 720, requires = "sequence", value_name = "PX")]
    pub max_side: u32,
    #[command(flatten)]
    pub input: InputArgs,
    #[command(flatten)]
    pub output: OutputArgs,
}

/// `--sequence START:END:STEP`.
#[derive(Clone, Debug, PartialEq)]
pub struct Sequence {
    start: f32,
    end: f32,
    step: f32,
}

impl std::str::FromStr for Sequence {
    type Err = String;
    fn from_str(s: &str) -> Result<Sequence, String> {
        let v: Vec<f32> = s
            .split(':')
            .map(|p| {
                p.trim()
                    .parse::<f32>()
                    .map_err(|_| format!("`{p}` is not a number of degrees"))
            })
            .collect::<Result<_, _>>()?;
        let [start, end, step] = v[..] else {
            return Err(format!("`{s}`: expected START:END:STEP, e.g. -90:90:5"));
        };
        if !(start.is_finite() && end.is_finite() && step.is_finite()) || step == 0.0 {
            return Err(format!("`{s}`: STEP must be a non-zero number"));
        }
        if (end - start) * step < 0.0 {
            return Err(format!("`{s}`: STEP goes away from END"));
        }
        let n = ((end - start) / step).floor() as i64 + 1;
        if n > 10_000 {
            return Err(format!("`{s}`: {n} frames; at most 10000"));
        }
        Ok(Sequence { start, end, step })
    }
}

impl Sequence {
    /// The yaws, START to END inclusive.
    fn yaws(&self) -> Vec<f32> {
        let n = ((self.end - self.start) / self.step + 1e-4).floor() as usize + 1;
        (0..n).map(|i| self.start + i as f32 * self.step).collect()
    }
}

/// Runs `relight rotate`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if let Some(seq) = &args.sequence {
        return run_sequence(&args, seq);
    }
    args.output.precheck(&[args.photo.as_path()])?;
    let yaw = args.yaw.expect("clap requires --yaw without --sequence");
    let rotation = Rotation::new(yaw, args.pitch, args.roll)?;
    let relighter = Relighter::for_few_photos();
    let (mut photo, faces) = common::load_and_analyze(
        &relighter,
        &args.photo,
        &args.input,
        relight::BackMode::Dark,
    )?;
    common::say_faces(&faces, faces.first().map_or(0, |f| f.faces_found));
    let jobs = rotate_frame(&faces, rotation);
    common::relight_and_write(&mut photo, &jobs, &args.output)?;
    Ok(())
}

/// The jobs of one rotated frame: every face's map rotated by `rotation`.
pub fn rotate_frame(faces: &[relight::FaceAnalysis], rotation: Rotation) -> Vec<RelightJob<'_>> {
    faces
        .iter()
        .map(|f| RelightJob {
            analysis: f,
            target: target::rotated(&f.estimate, rotation),
        })
        .collect()
}

/// `--sequence`: one relit frame per yaw, streamed into the animation writer.
fn run_sequence(args: &Args, seq: &Sequence) -> anyhow::Result<()> {
    use anyhow::Context as _;
    let out = &args.output.output;
    if out == std::path::Path::new("-") {
        anyhow::bail!("--sequence writes a file or a folder; `-o -` is for single photos");
    }
    if args.output.save_outliers.is_some() || args.output.sphere.is_some() {
        anyhow::bail!(
            "--save-outliers and --sphere are for a single relit photo, not --sequence \
             (--inset draws each frame's sphere)"
        );
    }
    relight::check_output(out, &[args.photo.as_path()], args.output.force)?;
    let mut writer = relight::AnimWriter::create(out, args.fps, args.output.force)
        .with_context(|| format!("cannot write {}", out.display()))?;
    let relighter = Relighter::for_few_photos();
    let (photo, faces) = common::load_and_analyze(
        &relighter,
        &args.photo,
        &args.input,
        relight::BackMode::Dark,
    )?;
    common::say_faces(&faces, faces.first().map_or(0, |f| f.faces_found));
    let yaws = seq.yaws();
    let bar = indicatif::ProgressBar::new(yaws.len() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} frames  {per_sec}  ETA {eta}",
        )
        .expect("valid template"),
    );
    let opts = args.output.relight_options();
    for yaw in yaws {
        let rotation = Rotation::new(yaw, args.pitch, args.roll)?;
        let jobs = rotate_frame(&faces, rotation);
        let relit = relight::relight_faces(&photo, &jobs, &opts)?;
        let mut frame = photo.encode(&relit)?.to_rgb8();
        let (w, h) = frame.dimensions();
        if args.max_side > 0 && w.max(h) > args.max_side {
            let k = args.max_side as f32 / w.max(h) as f32;
            let (nw, nh) = (
                ((w as f32 * k).round() as u32).max(1),
                ((h as f32 * k).round() as u32).max(1),
            );
            frame = image::imageops::resize(&frame, nw, nh, image::imageops::FilterType::Triangle);
        }
        if args.inset {
            if let Some(first) = jobs.first() {
                draw_inset(&mut frame, &first.target)?;
            }
        }
        writer
            .push(&frame)
            .with_context(|| format!("cannot write {}", out.display()))?;
        bar.inc(1);
    }
    bar.finish_and_clear();
    writer
        .finish()
        .with_context(|| format!("cannot write {}", out.display()))?;
    eprintln!("relight: wrote {}", out.display());
    Ok(())
}

/// The rotated radiance environment map as a lit sphere in the frame's lower right corner.
fn draw_inset(frame: &mut image::RgbImage, sh: &relight::ShRgb) -> anyhow::Result<()> {
    let size = (frame.width().min(frame.height()) / 4).clamp(16, 256);
    let pic = relight::sphere::sphere_image(sh, size, relight::sphere::Exposure::Auto { ev: 0.0 })
        .map_err(|e| anyhow::anyhow!("drawing the inset sphere: {e}"))?;
    let (x0, y0) = (
        frame.width().saturating_sub(size + 4),
        frame.height().saturating_sub(size + 4),
    );
    for (x, y, p) in pic.enumerate_pixels() {
        let (fx, fy) = (x0 + x, y0 + y);
        if fx < frame.width() && fy < frame.height() {
            frame.put_pixel(fx, fy, *p);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::Sequence;

    #[test]
    fn sequences_are_inclusive_and_validated() {
        let s: Sequence = "-90:90:45".parse().unwrap();
        assert_eq!(s.yaws(), vec![-90.0, -45.0, 0.0, 45.0, 90.0]);
        let s: Sequence = "30:0:-10".parse().unwrap();
        assert_eq!(s.yaws(), vec![30.0, 20.0, 10.0, 0.0]);
        assert!("0:90:0".parse::<Sequence>().is_err());
        assert!("0:90:-5".parse::<Sequence>().is_err());
        assert!("0:90".parse::<Sequence>().is_err());
        assert!("0:1000000:0.001".parse::<Sequence>().is_err());
    }
}
