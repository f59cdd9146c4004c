//! `tagalong ros --serve [ADDR]`: the operator's dashboard on the live node. The node's loop
//! calls this observer each turn (the page's commands become operator inputs, recorded on
//! `/tagalong/operator` and applied in that order, so a replay applies them at the same
//! place) and after each tick (a snapshot for the page, with the real camera frame when the
//! node has the in-process camera, served JPEG-encoded only when a page asks).

use crate::page_commands;
use std::sync::Arc;
use tagalong_core::Stamp;
use tagalong_dashboard::{
    CameraView, Command, Dashboard, EncodedImage, RawFrame, Reply, Scene, Snapshot,
    SnapshotOptions, TagRequest, Timeline,
};
use tagalong_ros::node::{NodeObserver, OperatorPort};
use tagalong_ros::node_core::{InboundError, NodeCore, Outbound};
use tagalong_runtime::Input;

/// JPEG quality of the camera frames the page shows (a 640×480 frame is ~40 KB).
const JPEG_QUALITY: u8 = 80;

/// A camera frame as JPEG (the dashboard's codec).
pub fn jpeg(f: &RawFrame) -> Result<EncodedImage, String> {
    let mut bytes = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, JPEG_QUALITY)
        .encode(&f.rgb, f.width, f.height, image::ExtendedColorType::Rgb8)
        .map_err(|e| e.to_string())?;
    Ok(EncodedImage {
        content_type: "image/jpeg",
        bytes,
    })
}

/// The dashboard beside the node.
pub struct NodeDashboard {
    dash: Dashboard,
    timeline: Timeline,
    scene_set: bool,
    last: Option<Snapshot>,
    /// The stamp of the camera frame last handed to the dashboard, and its URL.
    image: Option<(Stamp, String)>,
    /// The node's clock at the last tick, s (commands are noted at it).
    t: f64,
}

impl NodeDashboard {
    pub fn new(dash: Dashboard) -> Self {
        dash.set_image_encoder(Arc::new(jpeg));
        Self {
            dash,
            timeline: Timeline::new(200),
            scene_set: false,
            last: None,
            image: None,
            t: 0.0,
        }
    }

    fn apply(&mut self, c: Command, port: &mut dyn OperatorPort) -> Reply {
        let t = self.t;
        match c {
            Command::Tag(req) => self.tag(req, port),
            Command::Stop => match port.apply(&Input::OperatorStop) {
                Ok(()) => page_commands::stopped(&mut self.timeline, t),
                Err(e) => Reply::refused(format!("not stopped: {e}")),
            },
            Command::Resume => match port.apply(&Input::OperatorResume) {
                Ok(()) => page_commands::resumed(&mut self.timeline, t),
                Err(e) => Reply::refused(format!("not resumed: {e}")),
            },
            Command::Pause | Command::Play | Command::Step | Command::Rate(_) => Reply::refused(
                "the live node runs on its clock: pause, step and speed are the simulator's",
            ),
        }
    }

    fn tag(&mut self, req: TagRequest, port: &mut dyn OperatorPort) -> Reply {
        let t = self.t;
        let target = |port: &dyn OperatorPort| {
            port.core()
                .stack()
                .and_then(|s| s.perception().target_person_id())
        };
        let before = target(port);
        let (input, what) = match page_commands::tag_input(req, self.last.as_ref()) {
            Ok(x) => x,
            Err(why) => return page_commands::tag_refused(&mut self.timeline, t, why),
        };
        match port.apply(&input) {
            Ok(()) => {
                let now = target(port);
                // Re-tagged: the tag moved off the person who carried it.
                let retagged = matches!(before, Some(b) if now != Some(b));
                page_commands::tagged(&mut self.timeline, t, retagged, now, &what)
            }
            Err(e) => {
                let why = match e {
                    InboundError::Input(e) => page_commands::tag_failure(&e, &what),
                    e => format!("tagged nobody: {e}"),
                };
                page_commands::tag_refused(&mut self.timeline, t, why)
            }
        }
    }
}

impl NodeObserver for NodeDashboard {
    fn turn(&mut self, port: &mut dyn OperatorPort) {
        while let Some(p) = self.dash.try_command() {
            let reply = self.apply(p.command, port);
            p.answer(reply);
        }
    }

    fn ticked(&mut self, core: &NodeCore, out: &Outbound) {
        let Some(stack) = core.stack() else { return };
        if !self.scene_set {
            if let Some(grid) = core.grid() {
                self.dash
                    .set_scene(&Scene::new("tagalong ros", grid, core.topo()));
                self.scene_set = true;
            }
        }
        self.t = out.tick.stamp.secs();
        self.timeline.observe(&out.tick);
        let mut snap = Snapshot::from_tick(&out.tick, &SnapshotOptions::default());
        snap.camera = core.latest_detections().map(|f| {
            let mut view = CameraView::new(f, stack.perception().image_tracks());
            if let Some(img) = core.latest_image() {
                let fresh = self.image.as_ref().is_none_or(|(s, _)| *s != img.stamp);
                if fresh {
                    let url = self.dash.publish_frame(RawFrame {
                        width: img.width,
                        height: img.height,
                        rgb: img.rgb.clone(),
                    });
                    self.image = Some((img.stamp, url));
                }
                view.image_url = self.image.as_ref().map(|(_, u)| u.clone());
            }
            view
        });
        snap.events = self.timeline.recent(60);
        self.dash.publish(&snap);
        self.last = Some(snap);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::{Duration, Instant};
    use tagalong_core::{Detection, DetectionFrame, PixelBox, Pose2};
    use tagalong_dashboard::test_client::{exchange, request};
    use tagalong_dashboard::DashboardConfig;
    use tagalong_planning::SafetyState;
    use tagalong_ros::camera::{CameraFrontEnd, CameraImage};
    use tagalong_ros::convert;
    use tagalong_ros::fixture;
    use tagalong_ros::msg::{Header, Image};
    use tagalong_ros::node::NodeOptions;
    use tagalong_ros::node_core::Inbound;
    use tagalong_ros::topics;

    /// A stand-in detector: one person at a fixed box in every frame.
    struct OnePerson(Vec<DetectionFrame>);

    impl CameraFrontEnd for OnePerson {
        fn submit(&mut self, img: CameraImage) {
            self.0.push(DetectionFrame {
                stamp: img.stamp,
                image_width: img.width,
                image_height: img.height,
                detections: vec![Detection {
                    bbox: PixelBox::new(300.0, 180.0, 340.0, 400.0),
                    score: 0.9,
                    class_id: 0,
                    embedding: Some(vec![0.6, 0.8, 0.0]),
                }],
            });
        }
        fn poll(&mut self) -> Vec<Result<DetectionFrame, String>> {
            self.0.drain(..).map(Ok).collect()
        }
    }

    /// `tagalong ros --serve` without DDS: the node's loop turns in this thread with the
    /// dashboard as its observer, a client thread uses the API over loopback, and the
    /// recording must replay exactly, the page's tag and stop included.
    #[test]
    fn the_node_dashboard_tags_and_stops_and_the_recording_replays_them() {
        let world = tagalong_maps::builtin_world("paper").unwrap();
        let opts = NodeOptions {
            live_view: true,
            ..fixture::sim_time_options(world.grid, world.topo, Pose2::new(6.0, 5.0, 0.0))
        };
        let mut node = fixture::recording_loop(&opts, Box::new(OnePerson(Vec::new())));
        let dash = Dashboard::start(&DashboardConfig {
            addr: "127.0.0.1:0".into(),
            token: None,
        })
        .unwrap();
        let addr = dash.local_addr();
        let mut observer = NodeDashboard::new(dash);
        let client = std::thread::spawn(move || {
            let t0 = Instant::now();
            // Wait until the page would show a confirmed camera track.
            loop {
                assert!(t0.elapsed() < Duration::from_secs(60), "no camera track");
                let (code, body) = request(addr, "GET", "/api/state", &[], "");
                if code == 200 {
                    let s: serde_json::Value = serde_json::from_str(&body).unwrap();
                    let confirmed = s["camera"]["tracks"]
                        .as_array()
                        .is_some_and(|t| t.iter().any(|t| t["confirmed"] == true));
                    if confirmed {
                        break;
                    }
                }
                std::thread::sleep(Duration::from_millis(20));
            }
            let (code, _, body) = exchange(addr, "GET", "/api/camera/image?frame=0", &[], "");
            assert_eq!(code, 200);
            let jpeg = image::load_from_memory(&body).expect("a decodable JPEG");
            assert_eq!((jpeg.width(), jpeg.height()), (640, 480));
            let nobody = request(addr, "POST", "/api/tag", &[], r#"{"pixel": [5, 5]}"#);
            assert_eq!(nobody.0, 422, "{}", nobody.1);
            let tag = request(addr, "POST", "/api/tag", &[], r#"{"pixel": [320, 300]}"#);
            assert_eq!(tag.0, 200, "{}", tag.1);
            std::thread::sleep(Duration::from_millis(300));
            assert_eq!(request(addr, "POST", "/api/stop", &[], "").0, 200);
            std::thread::sleep(Duration::from_millis(300));
            assert_eq!(request(addr, "POST", "/api/resume", &[], "").0, 200);
            let (code, _) = request(addr, "POST", "/api/sim/pause", &[], "");
            assert_eq!(code, 422, "the live node has no pause");
            std::thread::sleep(Duration::from_millis(200));
            let (_, body) = request(addr, "GET", "/api/state", &[], "");
            serde_json::from_str::<serde_json::Value>(&body).unwrap()
        });
        // The node's turns: 10 Hz sim time, a turn every 10 ms of wall time.
        let (w, h) = (640u32, 480u32);
        let mut live = Vec::new();
        let mut k = 0u32;
        while !client.is_finished() || !k.is_multiple_of(10) {
            k += 1;
            assert!(k < 20_000, "the client never finished");
            let t = Stamp(f64::from(k) * 0.01);
            let now = convert::time_of(t);
            if k.is_multiple_of(10) {
                let image = Image {
                    header: Header::new(now, "camera"),
                    height: h,
                    width: w,
                    encoding: "mono8".into(),
                    is_bigendian: 0,
                    step: w,
                    data: vec![((k / 10) % 200) as u8; (w * h) as usize],
                };
                for m in [
                    Inbound::Odom(fixture::standing_odometry(t)),
                    Inbound::Scan(fixture::slanted_wall_scan(t)),
                    Inbound::Image(image),
                ] {
                    node.inbound(&m, now).unwrap().unwrap();
                }
            }
            node.camera(now).unwrap();
            observer.turn(&mut node);
            if let Some(out) = node.tick_if_due(now).unwrap() {
                observer.ticked(&node.core, &out);
                live.push(out.tick.safety);
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let last = client.join().expect("the client's checks");
        assert!(last["target"]["image_track_id"].is_u64(), "{last}");
        let texts: Vec<&str> = last["events"]
            .as_array()
            .unwrap()
            .iter()
            .filter_map(|e| e["text"].as_str())
            .collect();
        assert!(
            texts.iter().any(|t| t.contains("stop pressed")),
            "{texts:?}"
        );
        let stopped = live
            .iter()
            .filter(|s| **s == SafetyState::OperatorStop)
            .count();
        assert!(stopped > 0, "the stop reached the supervisor");
        let bytes = node
            .finish(convert::time_of(Stamp(f64::from(k) * 0.01 + 0.005)))
            .unwrap()
            .unwrap();
        let contents = tagalong_ros::mcap::read_mcap(bytes.as_slice()).unwrap();
        let operator = contents
            .messages
            .iter()
            .filter(|m| m.topic == topics::OPERATOR)
            .count();
        // The refused tag, the tag, stop, resume (the pause never reached the stack).
        assert_eq!(operator, 4);
        let r = tagalong_ros::replay::replay(&contents).unwrap();
        assert!(r.reproduced(), "{:?}", r.first_difference);
        assert_eq!(r.ticks, live.len());
        let replayed_stops = r
            .records
            .iter()
            .filter(|t| t.safety == SafetyState::OperatorStop)
            .count();
        assert_eq!(
            replayed_stops, stopped,
            "the replay applied the page's stop"
        );
        assert!(r.records.iter().any(|t| t.target.image_track_id.is_some()));
    }

    /// The image endpoint's cost on real frames (docs/benchmarks.md): JPEG encode time per
    /// frame and size, and a GET's round trip with a fresh frame each time. A measurement,
    /// not a contract: `cargo test -p tagalong-cli --bin tagalong camera_image_endpoint_cost
    /// -- --ignored --nocapture` (needs vtest.avi in the model cache).
    #[test]
    #[ignore]
    fn camera_image_endpoint_cost() {
        let cache = tagalong_vision::ModelCache::from_env();
        let path = cache.assets().join("vtest.avi");
        if !path.exists() {
            eprintln!("SKIPPED: {} missing", path.display());
            return;
        }
        let mut video = tagalong_vision::frames::VideoFrames::open(&path).unwrap();
        let frames: Vec<RawFrame> = (0..40)
            .map(|_| {
                let f = video.next_frame().unwrap().unwrap();
                RawFrame {
                    width: f.width(),
                    height: f.height(),
                    rgb: f.into_raw(),
                }
            })
            .collect();
        let mut encode_ms = Vec::new();
        let mut bytes = 0usize;
        for f in &frames {
            let t0 = Instant::now();
            bytes += jpeg(f).unwrap().bytes.len();
            encode_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        }
        encode_ms.sort_by(f64::total_cmp);
        let dash = Dashboard::start(&DashboardConfig {
            addr: "127.0.0.1:0".into(),
            token: None,
        })
        .unwrap();
        dash.set_image_encoder(Arc::new(jpeg));
        let mut get_ms = Vec::new();
        for f in frames.iter().take(20) {
            let url = dash.publish_frame(f.clone());
            std::thread::sleep(Duration::from_millis(110));
            let t0 = Instant::now();
            assert_eq!(request(dash.local_addr(), "GET", &url, &[], "").0, 200);
            get_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        }
        get_ms.sort_by(f64::total_cmp);
        let st = dash.stats();
        println!(
            "{}x{} frames: JPEG q{JPEG_QUALITY} encode p50 {:.2} ms, max {:.2} ms, mean size {:.1} KB; \
             GET /api/camera/image (fresh frame) p50 {:.2} ms, max {:.2} ms; {} encodes, mean {:.2} ms",
            frames[0].width,
            frames[0].height,
            encode_ms[encode_ms.len() / 2],
            encode_ms[encode_ms.len() - 1],
            bytes as f64 / frames.len() as f64 / 1024.0,
            get_ms[get_ms.len() / 2],
            get_ms[get_ms.len() - 1],
            st.image_encodes,
            st.image_encode_ns as f64 / st.image_encodes.max(1) as f64 / 1e6,
        );
    }
}
