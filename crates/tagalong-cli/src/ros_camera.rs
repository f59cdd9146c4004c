//! The ROS 2 node's in-process camera: `tagalong-ros`'s [`CameraFrontEnd`] seam filled with
//! tagalong-vision's detector and embedder on their own thread ([`CameraWorker`], dropping the
//! oldest waiting frame so the LiDAR tick never waits on the networks). Here, not in
//! `tagalong-ros`, so that the node's crate does not link ONNX Runtime.

use crate::vision_cmd::ModelOptions;
use anyhow::{Context, Result};
use std::path::PathBuf;
use tagalong_core::DetectionFrame;
use tagalong_ros::camera::{CameraFrontEnd, CameraImage};
use tagalong_vision::frames::RgbImage;
use tagalong_vision::models::ModelCache;
use tagalong_vision::{Backpressure, CameraJob, CameraWorker, Detector, Embedder, Networks};

/// The camera options of `tagalong ros` (each but `--camera` needs `--camera`).
#[derive(clap::Args, Clone, Debug, Default)]
pub struct RosCameraArgs {
    /// Run `/camera/image_raw` (rgb8, bgr8 or mono8) through the in-process detector and
    /// embedder (the fetched models, as `tagalong track`); their detections are published
    /// and recorded on `/tagalong/detections`. `/detections` and `/tagalong/detections`
    /// from the wire are then not read.
    #[arg(long)]
    pub camera: bool,
    /// With --camera: a YOLOv8-format ONNX detector (default: the fetched one).
    #[arg(long, requires = "camera")]
    pub camera_model: Option<PathBuf>,
    /// With --camera: the fetched detector's input side, 640, 480 or 416.
    #[arg(long, requires = "camera")]
    pub camera_input_size: Option<u32>,
    /// With --camera: the fetched detector's precision, float32 or int8.
    #[arg(long, requires = "camera")]
    pub camera_precision: Option<tagalong_vision::Precision>,
    /// With --camera: a TOML overriding `[detector]` and `[embedder]` (as `track --config`).
    #[arg(long, requires = "camera")]
    pub camera_config: Option<PathBuf>,
}

/// The detector and embedder on a worker thread.
pub struct WorkerFrontEnd {
    worker: CameraWorker,
    seq: u64,
}

impl WorkerFrontEnd {
    /// The networks `a` names (defaults: the fetched models in the cache).
    pub fn open(a: &RosCameraArgs) -> Result<Self> {
        let models = ModelOptions {
            model: a.camera_model.clone(),
            input_size: a.camera_input_size,
            precision: a.camera_precision,
            config: a.camera_config.clone(),
            ..ModelOptions::default()
        };
        let config = models.resolve()?;
        Self::with_cache(config.detector, config.embedder, &ModelCache::from_env())
    }

    pub fn with_cache(
        detector: tagalong_vision::DetectorConfig,
        embedder: tagalong_vision::EmbedderConfig,
        cache: &ModelCache,
    ) -> Result<Self> {
        let detector = Detector::new(detector, cache).context("--camera: the detector")?;
        let embedder = Embedder::new(embedder, cache).context("--camera: the embedder")?;
        let worker = CameraWorker::spawn(
            Networks {
                detector,
                embedder: Some(embedder),
            },
            1,
            Backpressure::DropOldest,
        );
        Ok(Self { worker, seq: 0 })
    }
}

impl CameraFrontEnd for WorkerFrontEnd {
    fn submit(&mut self, image: CameraImage) {
        // `image_of` made exactly width × height × 3 bytes, so this cannot fail.
        let Some(rgb) = RgbImage::from_raw(image.width, image.height, image.rgb) else {
            return;
        };
        self.seq += 1;
        self.worker.submit(CameraJob {
            seq: self.seq,
            stamp: image.stamp,
            image: rgb,
        });
    }

    fn poll(&mut self) -> Vec<Result<DetectionFrame, String>> {
        let mut out = Vec::new();
        while let Some(r) = self.worker.try_next() {
            out.push(
                r.map(|o| DetectionFrame {
                    stamp: o.stamp,
                    image_width: o.image.width(),
                    image_height: o.image.height(),
                    detections: o.detections(),
                })
                .map_err(|e| e.to_string()),
            );
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::{Duration, Instant};
    use tagalong_core::{Pose2, Stamp};
    use tagalong_ros::convert;
    use tagalong_ros::fixture;
    use tagalong_ros::msg::{Header, Image, Point, PointStamped};
    use tagalong_ros::node_core::Inbound;
    use tagalong_vision::frames::VideoFrames;

    /// The cache when the models, ONNX Runtime and vtest.avi are there; else SKIPPED (a
    /// failure with `TAGALONG_REQUIRE_MODELS`), as tagalong-vision's real-model tests do.
    fn fetched(what: &str) -> Option<ModelCache> {
        let cache = ModelCache::from_env();
        let needed = [
            cache.detector(),
            cache.embedder(),
            cache.ort_library(),
            cache.assets().join("vtest.avi"),
        ];
        let missing: Vec<_> = needed.iter().filter(|p| !p.exists()).collect();
        if missing.is_empty() {
            return Some(cache);
        }
        let msg = format!("{what}: missing {missing:?}; run `tagalong models fetch --test-assets`");
        if std::env::var_os("TAGALONG_REQUIRE_MODELS").is_some() {
            panic!("{msg}");
        }
        eprintln!("SKIPPED: {msg}");
        None
    }

    /// A video frame as the `bgr8` Image a ROS camera driver publishes.
    fn bgr8(img: &RgbImage, t: Stamp) -> Image {
        let data = img
            .as_raw()
            .chunks_exact(3)
            .flat_map(|p| [p[2], p[1], p[0]])
            .collect();
        Image {
            header: Header::new(convert::time_of(t), "camera"),
            height: img.height(),
            width: img.width(),
            encoding: "bgr8".into(),
            is_bigendian: 0,
            step: img.width() * 3,
            data,
        }
    }

    #[test]
    fn vtest_frames_on_image_raw_give_people_and_a_pixel_click_tags_one() {
        let Some(cache) = fetched("vtest_frames_on_image_raw_give_people") else {
            return;
        };
        let front = WorkerFrontEnd::with_cache(Default::default(), Default::default(), &cache)
            .expect("the fetched networks");
        let world = tagalong_maps::builtin_world("paper").unwrap();
        let opts = fixture::sim_time_options(world.grid, world.topo, Pose2::new(6.0, 5.0, 0.0));
        let mut node = fixture::recording_loop(&opts, Box::new(front));
        let mut video = VideoFrames::open(&cache.assets().join("vtest.avi")).unwrap();
        let mut people_per_frame = Vec::new();
        for k in 1..=6 {
            let t = Stamp(k as f64 * 0.1);
            let now = convert::time_of(t);
            let img = video.next_frame().unwrap().expect("a frame of vtest.avi");
            node.inbound(&Inbound::Image(bgr8(&img, t)), now)
                .unwrap()
                .unwrap();
            // Wait for the worker (a test; the node itself never waits).
            let t0 = Instant::now();
            let mut got = Vec::new();
            while got.is_empty() && t0.elapsed() < Duration::from_secs(60) {
                std::thread::sleep(Duration::from_millis(5));
                let turn = node.camera(now).unwrap();
                assert!(turn.errors.is_empty(), "{:?}", turn.errors);
                got = turn.published;
            }
            assert_eq!(got.len(), 1, "frame {k}: one detection message per frame");
            assert_eq!(got[0].header.stamp, now, "stamped with the image's stamp");
            assert!(got[0].detections.iter().all(|d| d.embedding.len() > 100));
            people_per_frame.push(got[0].detections.len());
            node.tick_if_due(now).unwrap();
        }
        assert!(
            people_per_frame.iter().all(|&n| n >= 3),
            "vtest.avi shows several walkers in every frame: {people_per_frame:?}"
        );
        let stack = node.core.stack().unwrap();
        let track = stack
            .perception()
            .image_tracks()
            .iter()
            .filter(|t| t.confirmed)
            .min_by(|a, b| a.bbox.area().total_cmp(&b.bbox.area()))
            .copied()
            .expect("a confirmed image track after six frames");
        let (u, v) = track.bbox.center();
        let now = convert::time_of(Stamp(0.65));
        let click = Inbound::PixelClick(PointStamped {
            header: Header::new(now, "camera"),
            point: Point { x: u, y: v, z: 0.0 },
        });
        node.inbound(&click, now).unwrap().expect("the click tags");
        let out = node
            .tick_if_due(convert::time_of(Stamp(0.7)))
            .unwrap()
            .expect("a tick");
        assert_eq!(out.tick.target.image_track_id, Some(track.id));
        // The recording holds the detections, so its replay needs no networks.
        let bytes = node.finish(convert::time_of(Stamp(0.75))).unwrap().unwrap();
        let contents = tagalong_ros::mcap::read_mcap(bytes.as_slice()).unwrap();
        let r = tagalong_ros::replay::replay(&contents).unwrap();
        assert!(r.reproduced(), "{:?}", r.first_difference);
        assert_eq!(r.ticks, 7);
    }
}
