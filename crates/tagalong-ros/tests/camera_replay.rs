//! The node's camera seam end to end without sockets: images through a stand-in front end
//! become recorded detections, operator inputs are recorded in order, and the recording
//! replays exactly. (An integration test: it needs both the node and the replay.)

use tagalong_core::{Detection, DetectionFrame, PixelBox, Pose2, Stamp};
use tagalong_ros::camera::{CameraFrontEnd, CameraImage};
use tagalong_ros::mcap::read_mcap;
use tagalong_ros::msg::*;
use tagalong_ros::node::{NodeOptions, OperatorPort};
use tagalong_ros::node_core::Inbound;
use tagalong_ros::{convert, fixture, replay, topics};
use tagalong_runtime::Input;

/// A stand-in detector: one person, the box of the bright pixels, with a fixed
/// appearance; results come out one frame late (as from a worker thread).
#[derive(Default)]
struct BrightBoxes {
    waiting: Vec<DetectionFrame>,
}

impl CameraFrontEnd for BrightBoxes {
    fn submit(&mut self, img: CameraImage) {
        let (mut x0, mut y0, mut x1, mut y1) = (u32::MAX, u32::MAX, 0, 0);
        for (i, p) in img.rgb.chunks_exact(3).enumerate() {
            if p[0] > 128 {
                let (x, y) = (i as u32 % img.width, i as u32 / img.width);
                (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x + 1), y1.max(y + 1));
            }
        }
        let detections = (x0 < x1)
            .then(|| Detection {
                bbox: PixelBox::new(x0.into(), y0.into(), x1.into(), y1.into()),
                score: 0.9,
                class_id: 0,
                embedding: Some(vec![0.6, 0.8, 0.0, 0.0]),
            })
            .into_iter()
            .collect();
        self.waiting.push(DetectionFrame {
            stamp: img.stamp,
            image_width: img.width,
            image_height: img.height,
            detections,
        });
    }

    fn poll(&mut self) -> Vec<Result<DetectionFrame, String>> {
        let keep = self.waiting.split_off(self.waiting.len().saturating_sub(1));
        std::mem::replace(&mut self.waiting, keep)
            .into_iter()
            .map(Ok)
            .collect()
    }
}

/// A 640×480 `rgb8` frame with a bright person-sized box at (300..340, 180..400).
fn frame(t: Stamp) -> Image {
    let (w, h) = (640u32, 480u32);
    let mut data = vec![20u8; (w * h * 3) as usize];
    for y in 180..400 {
        for x in 300..340 {
            data[((y * w + x) * 3) as usize] = 250;
        }
    }
    Image {
        header: Header::new(convert::time_of(t), "camera"),
        height: h,
        width: w,
        encoding: "rgb8".into(),
        is_bigendian: 0,
        step: w * 3,
        data,
    }
}

#[test]
fn camera_frames_become_recorded_detections_and_operator_inputs_replay_exactly() {
    let world = tagalong_maps::builtin_world("paper").unwrap();
    let opts = NodeOptions {
        live_view: true,
        ..fixture::sim_time_options(world.grid, world.topo, Pose2::new(6.0, 5.0, 0.0))
    };
    let mut node = fixture::recording_loop(&opts, Box::<BrightBoxes>::default());
    let (mut published, mut tagged, mut stopped) = (0, false, false);
    for k in 1..=30 {
        let t = Stamp(k as f64 * 0.1);
        let now = convert::time_of(t);
        for m in [
            Inbound::Odom(fixture::standing_odometry(t)),
            Inbound::Scan(fixture::slanted_wall_scan(t)),
            Inbound::Image(frame(t)),
        ] {
            node.inbound(&m, now).unwrap().unwrap();
        }
        let cam = node.camera(now).unwrap();
        assert!(cam.errors.is_empty(), "{:?}", cam.errors);
        for d in &cam.published {
            // Stamped with the image's capture stamp (one frame late here).
            let captured = convert::time_of(Stamp((k - 1) as f64 * 0.1));
            assert_eq!(d.header.stamp, captured);
            assert_eq!(d.detections.len(), 1);
            assert_eq!(d.detections[0].x_min, 300.0);
        }
        published += cam.published.len();
        if k == 12 {
            // rqt_image_view's click on the box, through the wire's path.
            let click = Inbound::PixelClick(PointStamped {
                header: Header::new(now, "camera"),
                point: Point {
                    x: 320.0,
                    y: 300.0,
                    z: 0.0,
                },
            });
            node.inbound(&click, now).unwrap().unwrap();
            tagged = true;
        }
        if k == 15 {
            node.apply(&Input::OperatorStop).unwrap();
            let e = node
                .apply(&Input::TagAtPixel { u: 5.0, v: 5.0 })
                .unwrap_err();
            assert!(e.to_string().contains("tag"), "{e}");
            stopped = true;
        }
        if k == 25 {
            node.apply(&Input::OperatorResume).unwrap();
        }
        if let Some(out) = node.tick_if_due(now).unwrap() {
            let stack = node.core.stack().unwrap();
            if k > 3 {
                assert!(
                    !stack.perception().image_tracks().is_empty(),
                    "tick {k}: the camera's detections reached the tracker"
                );
                assert!(node.core.latest_image().is_some());
                assert!(node.core.latest_detections().is_some());
            }
            if tagged && k > 12 {
                assert!(out.tick.target.image_track_id.is_some(), "tick {k}");
            }
            if stopped && (15..25).contains(&k) {
                assert_eq!(
                    out.tick.safety,
                    tagalong_planning::SafetyState::OperatorStop,
                    "tick {k}"
                );
            }
        }
    }
    assert_eq!(published, 29);
    assert_eq!(node.summary.ticks, 30);
    let bytes = node.finish(convert::time_of(Stamp(3.05))).unwrap().unwrap();
    let contents = read_mcap(bytes.as_slice()).unwrap();
    let topics_seen = |t: &str| contents.messages.iter().filter(|m| m.topic == t).count();
    assert_eq!(topics_seen(topics::PERSON_DETECTIONS), 29);
    assert_eq!(topics_seen(topics::IMAGE), 0, "raw frames are not recorded");
    // Stop, the refused pixel tag, resume: in the order applied.
    assert_eq!(topics_seen(topics::OPERATOR), 3);
    let r = replay::replay(&contents).unwrap();
    assert!(r.reproduced(), "{:?}", r.first_difference);
    assert_eq!((r.ticks, r.identical), (30, 30));
    let stops = r
        .records
        .iter()
        .filter(|t| t.safety == tagalong_planning::SafetyState::OperatorStop)
        .count();
    assert_eq!(stops, 10, "the replay applied the recorded stop and resume");
}
