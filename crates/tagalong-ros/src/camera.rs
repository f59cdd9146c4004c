//! The camera on the node: `/camera/image_raw` frames turned into RGB pixels, and the seam
//! through which they reach a detector and embedder that this crate does not link.
//!
//! This crate knows nothing of neural networks (ONNX Runtime is heavy, and a node fed by an
//! external detector needs none). The binary injects a [`CameraFrontEnd`] — on a robot the
//! vision crate's camera worker on its own thread — and the node hands it every frame and
//! takes back, each turn, the detection frames that finished. The node records those as
//! `/tagalong/detections` inputs where it applied them, so a replay feeds the same detections
//! at the same place and never runs the networks.

use crate::msg::Image;
use tagalong_core::{DetectionFrame, Stamp};

/// The largest frame side the node takes, px (an 8K sensor is 7680 wide).
pub const MAX_IMAGE_SIDE: u32 = 8192;
/// The largest frame payload the node takes, bytes (8192 × 8192 × 3 would be 192 MiB).
pub const MAX_IMAGE_BYTES: usize = 64 << 20;

/// One camera frame as 8-bit RGB, row-major, `width × height × 3` bytes.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraImage {
    /// Capture stamp (the message's `header.stamp`), s.
    pub stamp: Stamp,
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<u8>,
}

/// Why a `/camera/image_raw` frame was not used (said on `/tagalong/state`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ImageError {
    #[error("/camera/image_raw: encoding {0:?} is not supported (rgb8, bgr8 or mono8)")]
    Encoding(String),
    #[error("/camera/image_raw: {width}×{height} px: zero, or a side above {MAX_IMAGE_SIDE}")]
    Size { width: u32, height: u32 },
    #[error("/camera/image_raw: step {step} < {needed} bytes per row ({width} px of {encoding})")]
    Step {
        step: u32,
        needed: u64,
        width: u32,
        encoding: String,
    },
    #[error("/camera/image_raw: data is {got} bytes, step × height needs {needed}")]
    Length { got: usize, needed: u64 },
    #[error("/camera/image_raw: {0} bytes is over the {MAX_IMAGE_BYTES}-byte limit")]
    TooLarge(u64),
    #[error("/camera/image_raw: no in-process detector (start the node with a camera model)")]
    NoFrontEnd,
    #[error("camera detector: {0}")]
    FrontEnd(String),
}

/// The pixel layouts the node reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Encoding {
    Rgb8,
    Bgr8,
    Mono8,
}

impl Encoding {
    fn parse(s: &str) -> Option<Self> {
        match s {
            "rgb8" => Some(Self::Rgb8),
            "bgr8" => Some(Self::Bgr8),
            "mono8" | "8UC1" => Some(Self::Mono8),
            _ => None,
        }
    }

    fn bytes_per_pixel(self) -> u64 {
        match self {
            Self::Rgb8 | Self::Bgr8 => 3,
            Self::Mono8 => 1,
        }
    }
}

/// A `/camera/image_raw` message as RGB pixels: encoding, sizes, step and length checked
/// before anything is read (a hostile message gets an error, never a panic or a huge
/// allocation). Row padding (`step` beyond the pixels) is skipped.
pub fn image_of(m: &Image) -> Result<CameraImage, ImageError> {
    let enc =
        Encoding::parse(&m.encoding).ok_or_else(|| ImageError::Encoding(m.encoding.clone()))?;
    let (w, h) = (m.width, m.height);
    if w == 0 || h == 0 || w > MAX_IMAGE_SIDE || h > MAX_IMAGE_SIDE {
        return Err(ImageError::Size {
            width: w,
            height: h,
        });
    }
    let row = u64::from(w) * enc.bytes_per_pixel();
    if u64::from(m.step) < row {
        return Err(ImageError::Step {
            step: m.step,
            needed: row,
            width: w,
            encoding: m.encoding.clone(),
        });
    }
    let needed = u64::from(m.step) * u64::from(h);
    let out_len = u64::from(w) * u64::from(h) * 3;
    if needed.max(out_len) > MAX_IMAGE_BYTES as u64 {
        return Err(ImageError::TooLarge(needed.max(out_len)));
    }
    if (m.data.len() as u64) < needed {
        return Err(ImageError::Length {
            got: m.data.len(),
            needed,
        });
    }
    let (step, row) = (m.step as usize, row as usize);
    let mut rgb = Vec::with_capacity(out_len as usize);
    for r in m.data.chunks_exact(step).take(h as usize) {
        let px = &r[..row];
        match enc {
            Encoding::Rgb8 => rgb.extend_from_slice(px),
            Encoding::Bgr8 => {
                for p in px.chunks_exact(3) {
                    rgb.extend_from_slice(&[p[2], p[1], p[0]]);
                }
            }
            Encoding::Mono8 => {
                for &g in px {
                    rgb.extend_from_slice(&[g, g, g]);
                }
            }
        }
    }
    Ok(CameraImage {
        stamp: crate::convert::stamp_of(m.header.stamp),
        width: w,
        height: h,
        rgb,
    })
}

/// The detector and embedder on the node's camera, injected by the binary. `submit` must
/// return at once (the LiDAR tick never waits on the networks: a busy front end drops its
/// oldest waiting frame); `poll` hands back what finished since the last call.
pub trait CameraFrontEnd: Send {
    /// Hand over one frame.
    fn submit(&mut self, image: CameraImage);
    /// The frames that finished, oldest first: each frame's person boxes with their
    /// embeddings, stamped with the frame's capture stamp, or why the networks failed on it.
    fn poll(&mut self) -> Vec<Result<DetectionFrame, String>>;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::{Header, Time};

    fn msg(encoding: &str, w: u32, h: u32, step: u32, data: Vec<u8>) -> Image {
        Image {
            header: Header::new(Time { sec: 3, nanosec: 0 }, "camera"),
            height: h,
            width: w,
            encoding: encoding.into(),
            is_bigendian: 0,
            step,
            data,
        }
    }

    #[test]
    fn rgb8_bgr8_and_mono8_become_the_same_rgb_and_row_padding_is_skipped() {
        // 2×2, one byte of padding per row.
        let rgb = msg(
            "rgb8",
            2,
            2,
            7,
            vec![1, 2, 3, 4, 5, 6, 0, 7, 8, 9, 10, 11, 12, 0],
        );
        let img = image_of(&rgb).unwrap();
        assert_eq!(img.rgb, (1..=12).collect::<Vec<u8>>());
        assert_eq!((img.width, img.height, img.stamp), (2, 2, Stamp(3.0)));
        let bgr = msg("bgr8", 2, 2, 6, vec![3, 2, 1, 6, 5, 4, 9, 8, 7, 12, 11, 10]);
        assert_eq!(image_of(&bgr).unwrap().rgb, img.rgb);
        let mono = msg("mono8", 2, 1, 2, vec![9, 200]);
        assert_eq!(image_of(&mono).unwrap().rgb, vec![9, 9, 9, 200, 200, 200]);
    }

    #[test]
    fn hostile_frames_are_refused_with_why() {
        let e = image_of(&msg("yuv422", 2, 2, 4, vec![0; 8])).unwrap_err();
        assert!(e.to_string().contains("yuv422"), "{e}");
        let e = image_of(&msg("rgb8", 0, 2, 0, vec![])).unwrap_err();
        assert!(matches!(e, ImageError::Size { .. }), "{e}");
        let e = image_of(&msg("rgb8", 4, 2, 11, vec![0; 22])).unwrap_err();
        assert!(matches!(e, ImageError::Step { needed: 12, .. }), "{e}");
        let e = image_of(&msg("rgb8", 4, 2, 12, vec![0; 23])).unwrap_err();
        assert!(matches!(e, ImageError::Length { needed: 24, .. }), "{e}");
        // A header claiming 8192 × 8192 with a huge step: refused before any allocation.
        let e = image_of(&msg("rgb8", 8192, 8192, u32::MAX, vec![])).unwrap_err();
        assert!(matches!(e, ImageError::TooLarge(_)), "{e}");
        let e = image_of(&msg("rgb8", 9000, 1, 27000, vec![])).unwrap_err();
        assert!(matches!(e, ImageError::Size { .. }), "{e}");
    }
}
