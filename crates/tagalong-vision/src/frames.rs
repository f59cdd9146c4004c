//! Frame sources: image files / folders (sorted by name), and video files decoded by the
//! `ffmpeg` command into raw RGB frames on a pipe; and writing an annotated frame back.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Stdio};

pub use image::RgbImage;

use crate::error::{Result, VisionError};

const IMAGE_EXTENSIONS: [&str; 5] = ["jpg", "jpeg", "png", "bmp", "ppm"];

fn has_ext(p: &Path, exts: &[&str]) -> bool {
    p.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| exts.iter().any(|x| x.eq_ignore_ascii_case(e)))
}

/// Image files named on the command line or inside the folders named (not recursive), in
/// the order given, each folder's files sorted by name.
pub fn list_images(inputs: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for p in inputs {
        if p.is_dir() {
            let mut files: Vec<PathBuf> = std::fs::read_dir(p)
                .map_err(|source| VisionError::Io {
                    path: p.clone(),
                    source,
                })?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| f.is_file() && has_ext(f, &IMAGE_EXTENSIONS))
                .collect();
            files.sort();
            out.extend(files);
        } else if p.is_file() {
            out.push(p.clone());
        } else {
            return Err(VisionError::NotAnImageOrFolder { path: p.clone() });
        }
    }
    Ok(out)
}

/// Decode an image file into RGB.
pub fn load_rgb(path: &Path) -> Result<RgbImage> {
    image::open(path)
        .map(|img| img.to_rgb8())
        .map_err(|e| VisionError::ImageDecode {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })
}

/// Write `img` to `path` (the format from the extension).
pub fn save_rgb(img: &RgbImage, path: &Path) -> Result<()> {
    img.save(path).map_err(|e| VisionError::ImageWrite {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })
}

/// A video decoded by `ffmpeg -f rawvideo -pix_fmt rgb24`.
pub struct VideoFrames {
    path: PathBuf,
    child: Child,
    stdout: ChildStdout,
    pub width: u32,
    pub height: u32,
    /// Frames per second from the container, if known.
    pub fps: Option<f64>,
    /// Frame count from the container, if known.
    pub frame_count: Option<u64>,
}

fn parse_rate(s: &str) -> Option<f64> {
    let (a, b) = s.split_once('/').unwrap_or((s, "1"));
    let (a, b): (f64, f64) = (a.trim().parse().ok()?, b.trim().parse().ok()?);
    (b > 0.0 && a > 0.0).then_some(a / b)
}

impl VideoFrames {
    pub fn open(path: &Path) -> Result<Self> {
        let video = |reason: String| VisionError::Video {
            path: path.to_path_buf(),
            reason,
        };
        let probe = Command::new("ffprobe")
            .args(["-v", "error", "-select_streams", "v:0", "-show_entries"])
            .arg("stream=width,height,r_frame_rate,nb_frames")
            .args(["-of", "default=noprint_wrappers=1"])
            .arg(path)
            .output()
            .map_err(|e| video(format!("running ffprobe (apt-get install ffmpeg): {e}")))?;
        if !probe.status.success() {
            return Err(video(format!(
                "ffprobe failed: {}",
                String::from_utf8_lossy(&probe.stderr)
            )));
        }
        let text = String::from_utf8_lossy(&probe.stdout);
        let field = |k: &str| {
            text.lines()
                .find_map(|l| l.strip_prefix(k).and_then(|v| v.strip_prefix('=')))
        };
        let width: u32 = field("width")
            .and_then(|v| v.parse().ok())
            .ok_or_else(|| video("no video width".into()))?;
        let height: u32 = field("height")
            .and_then(|v| v.parse().ok())
            .ok_or_else(|| video("no video height".into()))?;
        let fps = field("r_frame_rate").and_then(parse_rate);
        let frame_count = field("nb_frames").and_then(|v| v.parse().ok());
        let mut child = Command::new("ffmpeg")
            .args(["-v", "error", "-nostdin", "-i"])
            .arg(path)
            .args(["-f", "rawvideo", "-pix_fmt", "rgb24", "-"])
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .map_err(|e| video(format!("running ffmpeg (apt-get install ffmpeg): {e}")))?;
        let stdout = child
            .stdout
            .take()
            .ok_or_else(|| video("ffmpeg has no stdout".into()))?;
        Ok(Self {
            path: path.to_path_buf(),
            child,
            stdout,
            width,
            height,
            fps,
            frame_count,
        })
    }

    /// The next frame, `None` at the end of the stream.
    pub fn next_frame(&mut self) -> Result<Option<RgbImage>> {
        let mut buf = vec![0u8; (self.width * self.height * 3) as usize];
        let mut filled = 0;
        while filled < buf.len() {
            let n = self
                .stdout
                .read(&mut buf[filled..])
                .map_err(|source| VisionError::Io {
                    path: self.path.clone(),
                    source,
                })?;
            if n == 0 {
                break;
            }
            filled += n;
        }
        if filled < buf.len() {
            return Ok(None);
        }
        Ok(RgbImage::from_raw(self.width, self.height, buf))
    }
}

impl Drop for VideoFrames {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Whether a path looks like a video for ffmpeg rather than an image or a folder.
pub fn is_video(p: &Path) -> bool {
    p.is_file()
        && has_ext(
            p,
            &["avi", "mp4", "mkv", "mov", "webm", "mpg", "mpeg", "m4v"],
        )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_rates_parse_as_fractions() {
        assert_eq!(parse_rate("10/1"), Some(10.0));
        assert!((parse_rate("30000/1001").unwrap() - 29.97).abs() < 0.01);
        assert_eq!(parse_rate("0/0"), None);
        assert_eq!(parse_rate("x"), None);
    }

    #[test]
    fn missing_inputs_are_typed_errors_naming_the_path() {
        let missing = PathBuf::from("/nonexistent/tagalong/frame.png");
        match list_images(std::slice::from_ref(&missing)) {
            Err(VisionError::NotAnImageOrFolder { path }) => assert_eq!(path, missing),
            other => panic!("{other:?}"),
        }
        match load_rgb(&missing) {
            Err(VisionError::ImageDecode { path, .. }) => assert_eq!(path, missing),
            other => panic!("{other:?}"),
        }
    }
}
