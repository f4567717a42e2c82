//! Animations of relit frames: the rotation sequences of the paper's Figs. 5 and 7 written as an
//! animated GIF, an animated WebP or MP4 (both through `ffmpeg` when it is installed), or a folder
//! of PNG frames. Frames are streamed: a long sequence of a large photo never sits in memory.
//!
//! Writing is atomic like [`crate::save`]: frames go to a temporary file (or folder) beside the
//! target, renamed into place by [`AnimWriter::finish`]; dropping an unfinished writer removes it.

use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

use image::codecs::gif::{GifEncoder, Repeat};
use image::{Delay, Frame, RgbImage};

use crate::PhotoError;

/// Where the frames of an animation go.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AnimFormat {
    /// Animated GIF (written by `image`; 256 colours per frame).
    Gif,
    /// Animated WebP (through `ffmpeg`'s libwebp encoder).
    WebP,
    /// H.264 MP4 (through `ffmpeg`).
    Mp4,
    /// A folder of numbered PNG frames (`frame_0000.png`, ...).
    Frames,
}

impl AnimFormat {
    /// The format a path asks for: `.gif`, `.webp`, `.mp4`; a path ending in `/` or without an
    /// extension is a folder of frames.
    pub fn for_path(path: &Path) -> Result<AnimFormat, PhotoError> {
        if path.as_os_str().to_string_lossy().ends_with('/') {
            return Ok(AnimFormat::Frames);
        }
        match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase) {
            None => Ok(AnimFormat::Frames),
            Some(e) if e == "gif" => Ok(AnimFormat::Gif),
            Some(e) if e == "webp" => Ok(AnimFormat::WebP),
            Some(e) if e == "mp4" => Ok(AnimFormat::Mp4),
            Some(e) => Err(PhotoError::Unsupported {
                name: path.display().to_string(),
                message: format!(
                    "`.{e}` is not an animation format: use .gif, .webp, .mp4, or a folder for PNG frames"
                ),
            }),
        }
    }
}

/// A buffered file the GIF encoder writes through, kept reachable so that after the encoder is
/// dropped (which writes the GIF trailer) the buffer can be flushed and its error seen.
#[derive(Clone)]
struct SharedFile(std::sync::Arc<std::sync::Mutex<BufWriter<std::fs::File>>>);

impl Write for SharedFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap_or_else(|p| p.into_inner()).write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.0.lock().unwrap_or_else(|p| p.into_inner()).flush()
    }
}

enum Sink {
    Gif(Box<GifEncoder<SharedFile>>, SharedFile),
    Ffmpeg { child: Child, size: (u32, u32) },
    Frames { count: usize },
}

/// Streams frames into an animation file or folder.
pub struct AnimWriter {
    target: PathBuf,
    temp: PathBuf,
    format: AnimFormat,
    fps: f32,
    sink: Option<Sink>,
    finished: bool,
}

/// Whether `ffmpeg` can be run.
pub fn ffmpeg_available() -> bool {
    Command::new("ffmpeg")
        .arg("-version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .map(|s| s.success())
        .unwrap_or(false)
}

impl AnimWriter {
    /// Starts an animation at `path` (format from [`AnimFormat::for_path`]) at `fps` frames per
    /// second. Refuses an existing target unless `force`; refuses WebP and MP4 with a clear message
    /// when `ffmpeg` is not installed.
    pub fn create(path: &Path, fps: f32, force: bool) -> Result<AnimWriter, PhotoError> {
        let format = AnimFormat::for_path(path)?;
        if !(fps.is_finite() && fps > 0.0 && fps <= 120.0) {
            return Err(PhotoError::Parameter(format!(
                "frame rate {fps} must be in (0, 120]"
            )));
        }
        let target = PathBuf::from(path.to_string_lossy().trim_end_matches('/'));
        if target.exists() && !force {
            return Err(PhotoError::Exists { path: target });
        }
        if matches!(format, AnimFormat::WebP | AnimFormat::Mp4) && !ffmpeg_available() {
            return Err(PhotoError::Unsupported {
                name: target.display().to_string(),
                message: "writing WebP and MP4 animations needs ffmpeg, which is not installed \
                          (install it, e.g. `apt-get install ffmpeg`, or write a .gif or a folder of frames)"
                    .into(),
            });
        }
        let dir = match target.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let name = target
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let temp = dir.join(format!(".{name}.part-{}", std::process::id()));
        Ok(AnimWriter {
            target,
            temp,
            format,
            fps,
            sink: None,
            finished: false,
        })
    }

    /// The format being written.
    pub fn format(&self) -> AnimFormat {
        self.format
    }

    /// Appends a frame. Every frame must have the size of the first.
    pub fn push(&mut self, frame: &RgbImage) -> Result<(), PhotoError> {
        let io = |path: &Path, e: std::io::Error| PhotoError::Io {
            path: path.to_path_buf(),
            source: e,
        };
        if self.sink.is_none() {
            self.sink = Some(match self.format {
                AnimFormat::Gif => {
                    let f = std::fs::File::create(&self.temp).map_err(|e| io(&self.temp, e))?;
                    let file = SharedFile(std::sync::Arc::new(std::sync::Mutex::new(
                        BufWriter::new(f),
                    )));
                    let mut enc = GifEncoder::new_with_speed(file.clone(), 10);
                    enc.set_repeat(Repeat::Infinite).map_err(|e| {
                        PhotoError::from_image(&self.target.display().to_string(), e)
                    })?;
                    Sink::Gif(Box::new(enc), file)
                }
                AnimFormat::WebP | AnimFormat::Mp4 => {
                    let (w, h) = frame.dimensions();
                    let mut cmd = Command::new("ffmpeg");
                    cmd.args([
                        "-hide_banner",
                        "-loglevel",
                        "error",
                        "-y",
                        "-f",
                        "rawvideo",
                        "-pix_fmt",
                        "rgb24",
                    ])
                    .args([
                        "-s",
                        &format!("{w}x{h}"),
                        "-r",
                        &format!("{}", self.fps),
                        "-i",
                        "-",
                    ]);
                    if self.format == AnimFormat::Mp4 {
                        // yuv420p needs even sizes; pad by one pixel when odd.
                        cmd.args([
                            "-vf",
                            "pad=ceil(iw/2)*2:ceil(ih/2)*2",
                            "-c:v",
                            "libx264",
                            "-pix_fmt",
                            "yuv420p",
                        ])
                        .args([
                            "-crf",
                            "18",
                            "-movflags",
                            "+faststart",
                            "-f",
                            "mp4",
                        ]);
                    } else {
                        cmd.args([
                            "-c:v",
                            "libwebp_anim",
                            "-lossless",
                            "0",
                            "-q:v",
                            "90",
                            "-loop",
                            "0",
                            "-f",
                            "webp",
                        ]);
                    }
                    let child = cmd
                        .arg(&self.temp)
                        .stdin(Stdio::piped())
                        .stdout(Stdio::null())
                        .stderr(Stdio::piped())
                        .spawn()
                        .map_err(|e| io(Path::new("ffmpeg"), e))?;
                    Sink::Ffmpeg {
                        child,
                        size: (w, h),
                    }
                }
                AnimFormat::Frames => {
                    std::fs::create_dir_all(&self.temp).map_err(|e| io(&self.temp, e))?;
                    Sink::Frames { count: 0 }
                }
            });
        }
        let name = self.target.display().to_string();
        match self.sink.as_mut().expect("sink created above") {
            Sink::Gif(enc, _) => {
                let rgba = image::DynamicImage::ImageRgb8(frame.clone()).into_rgba8();
                let delay = Delay::from_numer_denom_ms((1000.0 / self.fps).round() as u32, 1);
                enc.encode_frame(Frame::from_parts(rgba, 0, 0, delay))
                    .map_err(|e| PhotoError::from_image(&name, e))?;
            }
            Sink::Ffmpeg { child, size } => {
                if frame.dimensions() != *size {
                    return Err(PhotoError::Parameter(format!(
                        "frame is {}×{}, the animation is {}×{}",
                        frame.width(),
                        frame.height(),
                        size.0,
                        size.1
                    )));
                }
                let stdin = child.stdin.as_mut().expect("stdin piped");
                stdin
                    .write_all(frame.as_raw())
                    .map_err(|e| io(Path::new("ffmpeg"), e))?;
            }
            Sink::Frames { count } => {
                let path = self.temp.join(format!("frame_{:04}.png", *count));
                frame
                    .save_with_format(&path, image::ImageFormat::Png)
                    .map_err(|e| PhotoError::from_image(&name, e))?;
                *count += 1;
            }
        }
        Ok(())
    }

    /// Finishes the animation and moves it into place.
    pub fn finish(mut self) -> Result<(), PhotoError> {
        let io = |path: &Path, e: std::io::Error| PhotoError::Io {
            path: path.to_path_buf(),
            source: e,
        };
        let name = self.target.display().to_string();
        match self.sink.take() {
            None => {
                return Err(PhotoError::Parameter(
                    "an animation needs at least one frame".into(),
                ))
            }
            Some(Sink::Gif(enc, mut file)) => {
                drop(enc); // writes the trailer
                file.flush().map_err(|e| io(&self.temp, e))?;
            }
            Some(Sink::Ffmpeg { mut child, .. }) => {
                drop(child.stdin.take());
                let out = child
                    .wait_with_output()
                    .map_err(|e| io(Path::new("ffmpeg"), e))?;
                if !out.status.success() {
                    let msg = String::from_utf8_lossy(&out.stderr);
                    let first = msg
                        .lines()
                        .find(|l| !l.trim().is_empty())
                        .unwrap_or("failed")
                        .to_string();
                    return Err(PhotoError::Encode {
                        name,
                        message: format!("ffmpeg: {first}"),
                    });
                }
            }
            Some(Sink::Frames { .. }) => {}
        }
        if self.target.is_dir() {
            std::fs::remove_dir_all(&self.target).map_err(|e| io(&self.target, e))?;
        }
        std::fs::rename(&self.temp, &self.target).map_err(|e| io(&self.target, e))?;
        self.finished = true;
        Ok(())
    }
}

impl Drop for AnimWriter {
    fn drop(&mut self) {
        if self.finished {
            return;
        }
        if let Some(Sink::Ffmpeg { mut child, .. }) = self.sink.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
        if self.temp.is_dir() {
            let _ = std::fs::remove_dir_all(&self.temp);
        } else {
            let _ = std::fs::remove_file(&self.temp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(v: u8) -> RgbImage {
        RgbImage::from_fn(16, 12, |x, y| {
            image::Rgb([v, (x * 10) as u8, (y * 20) as u8])
        })
    }

    #[test]
    fn gif_has_every_frame_and_no_temp_file_is_left() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("spin.gif");
        let mut w = AnimWriter::create(&path, 10.0, false).unwrap();
        for v in [0u8, 80, 160, 240] {
            w.push(&frame(v)).unwrap();
        }
        w.finish().unwrap();
        let dec = image::codecs::gif::GifDecoder::new(std::io::BufReader::new(
            std::fs::File::open(&path).unwrap(),
        ))
        .unwrap();
        use image::AnimationDecoder as _;
        let frames = dec.into_frames().collect_frames().unwrap();
        assert_eq!(frames.len(), 4);
        assert_eq!(
            std::fs::read_dir(dir.path()).unwrap().count(),
            1,
            "only the gif remains"
        );
    }

    #[test]
    fn frames_folder_and_refusals() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("frames");
        let mut w = AnimWriter::create(&path, 24.0, false).unwrap();
        w.push(&frame(1)).unwrap();
        w.push(&frame(2)).unwrap();
        w.finish().unwrap();
        assert!(path.join("frame_0001.png").is_file());
        assert!(matches!(
            AnimWriter::create(&path, 24.0, false),
            Err(PhotoError::Exists { .. })
        ));
        assert!(AnimWriter::create(&dir.path().join("x.bmp"), 24.0, false).is_err());
        assert!(AnimWriter::create(&dir.path().join("x.gif"), 0.0, false).is_err());
    }

    #[test]
    fn an_abandoned_writer_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("spin.gif");
        {
            let mut w = AnimWriter::create(&path, 10.0, false).unwrap();
            w.push(&frame(3)).unwrap();
        }
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }
}
