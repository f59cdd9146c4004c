//! The node over real DDS sockets, in a network namespace of its own: the test re-executes
//! itself under `unshare -n` (loopback only, multicast on), so discovery never leaves the
//! machine. If the namespace cannot be made the test fails; `TAGALONG_SKIP_DDS=1` skips it.

use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tagalong_core::{LaserScan, Pose2, Stamp};
use tagalong_ros::convert;
use tagalong_ros::fixture;
use tagalong_ros::msg::*;
use tagalong_ros::node::{self, NodeOptions};
use tagalong_ros::topics::{self, Qos, Wire};
use tagalong_runtime::TickRecord;

/// Run `test` in a fresh network namespace (re-executing this test binary there).
fn in_network_namespace(name: &str, test: impl FnOnce()) {
    if std::env::var_os("TAGALONG_IN_NETNS").is_some() {
        // Loopback up with multicast, and no other interface (scripts/ros/lo_up.py: an
        // ioctl, so no iproute2 is needed).
        let script = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scripts/ros/lo_up.py");
        let ok = Command::new("python3")
            .arg(script)
            .status()
            .is_ok_and(|s| s.success());
        assert!(ok, "{script} failed inside the namespace");
        test();
        return;
    }
    if std::env::var("TAGALONG_SKIP_DDS").as_deref() == Ok("1") {
        eprintln!("{name}: SKIPPED (TAGALONG_SKIP_DDS=1)");
        return;
    }
    let exe = std::env::current_exe().unwrap();
    let status = Command::new("unshare")
        .arg("-n")
        .arg("--")
        .arg(&exe)
        .args(["--exact", name, "--nocapture", "--test-threads=1"])
        .env("TAGALONG_IN_NETNS", "1")
        .status();
    match status {
        Ok(s) if s.success() => {}
        Ok(s) => panic!(
            "{name} failed inside its network namespace, or `unshare -n` could not make one \
             ({s}); a DDS test never runs on the host network (TAGALONG_SKIP_DDS=1 skips it)"
        ),
        Err(e) => panic!("cannot run `unshare -n` ({e}); TAGALONG_SKIP_DDS=1 skips DDS tests"),
    }
}

#[test]
fn the_node_ticks_on_clock_publishes_cmd_vel_and_its_recording_replays_exactly() {
    in_network_namespace(
        "the_node_ticks_on_clock_publishes_cmd_vel_and_its_recording_replays_exactly",
        || {
            let world = tagalong_maps::builtin_world("paper").unwrap();
            let dir =
                std::env::temp_dir().join(format!("tagalong-ros-wire-{}", std::process::id()));
            std::fs::create_dir_all(&dir).unwrap();
            let rec = dir.join("node.mcap");
            let start = Pose2::new(2.0, 2.0, 0.0);
            let opts = NodeOptions {
                record: Some(rec.clone()),
                domain_id: 42,
                ..fixture::sim_time_options(world.grid, world.topo, start)
            };
            let stop = Arc::new(AtomicBool::new(false));
            let node = {
                let stop = Arc::clone(&stop);
                std::thread::spawn(move || node::run(opts, None, &mut node::NoObserver, &stop))
            };

            let wire = Wire::new(42).unwrap();
            let clock = wire
                .writer::<Clock>(topics::CLOCK, Qos::SensorData)
                .unwrap();
            let odom = wire
                .writer::<Odometry>(topics::ODOM, Qos::SensorData)
                .unwrap();
            let scan = wire
                .writer::<LaserScanMsg>(topics::SCAN, Qos::SensorData)
                .unwrap();
            let mut cmd = wire
                .reader::<TwistMsg>(topics::CMD_VEL, Qos::Default)
                .unwrap();
            let mut records = wire
                .reader::<StringMsg>(topics::RECORD, Qos::Default)
                .unwrap();

            // Discovery: /clock at 0 until the node's first tick answers.
            let t0 = Instant::now();
            let mut got: Vec<TickRecord> = Vec::new();
            while got.is_empty() {
                assert!(
                    t0.elapsed() < Duration::from_secs(30),
                    "the node never answered"
                );
                clock.write(Clock::default()).unwrap();
                std::thread::sleep(Duration::from_millis(50));
                got.extend(
                    records
                        .take()
                        .iter()
                        .filter_map(|m| serde_json::from_str(&m.data).ok()),
                );
            }
            let mut commands = cmd.take().len();
            // 3 s of sim time at 10 Hz: odometry and a scan, then /clock; wait for each tick.
            for k in 1..=30 {
                let t = Stamp(k as f64 * 0.1);
                odom.write(fixture::standing_odometry(t)).unwrap();
                scan.write(convert::scan_msg(&LaserScan {
                    stamp: t,
                    angle_min: -1.5,
                    angle_increment: 0.01,
                    range_min: 0.1,
                    range_max: 20.0,
                    ranges: vec![5.0; 300],
                }))
                .unwrap();
                std::thread::sleep(Duration::from_millis(5));
                clock
                    .write(Clock {
                        clock: convert::time_of(t),
                    })
                    .unwrap();
                let wait = Instant::now();
                loop {
                    assert!(wait.elapsed() < Duration::from_secs(5), "no tick at {t:?}");
                    commands += cmd.take().len();
                    let new: Vec<TickRecord> = records
                        .take()
                        .iter()
                        .filter_map(|m| serde_json::from_str(&m.data).ok())
                        .collect();
                    got.extend(new);
                    if got
                        .last()
                        .is_some_and(|r| (r.stamp.secs() - t.secs()).abs() < 1e-6)
                    {
                        break;
                    }
                    std::thread::sleep(Duration::from_millis(1));
                }
            }
            stop.store(true, Ordering::Relaxed);
            let summary = node.join().unwrap().unwrap();
            // The stop's zero twist reaches the reader too.
            std::thread::sleep(Duration::from_millis(100));
            commands += cmd.take().len();
            assert!(summary.ticks >= 31, "{summary:?}");
            assert!(
                commands as u64 >= summary.ticks,
                "{commands} commands, {summary:?}"
            );
            // Each tick at a published clock value, in order.
            assert!(got.windows(2).all(|w| w[0].stamp < w[1].stamp));

            let contents =
                tagalong_ros::mcap::read_mcap(std::fs::File::open(&rec).unwrap()).unwrap();
            assert!(contents.complete, "the recording was closed cleanly");
            let report = tagalong_ros::replay::replay(&contents).unwrap();
            assert_eq!(report.ticks as u64, summary.ticks);
            assert!(report.reproduced(), "{:?}", report.first_difference);
            assert!(report.inputs >= 60, "{} inputs replayed", report.inputs);
            let _ = std::fs::remove_dir_all(&dir);
        },
    );
}

/// A stand-in detector for the node's camera seam: one person per frame, at once.
struct OneBox(Vec<tagalong_core::DetectionFrame>);

impl tagalong_ros::camera::CameraFrontEnd for OneBox {
    fn submit(&mut self, img: tagalong_ros::camera::CameraImage) {
        // The frame's first pixel says where the box is, so the test sees its pixels came through.
        let x = f64::from(img.rgb[0]);
        self.0.push(tagalong_core::DetectionFrame {
            stamp: img.stamp,
            image_width: img.width,
            image_height: img.height,
            detections: vec![tagalong_core::Detection {
                bbox: tagalong_core::PixelBox::new(x, 100.0, x + 40.0, 300.0),
                score: 0.9,
                class_id: 0,
                embedding: Some(vec![1.0, 0.0]),
            }],
        });
    }
    fn poll(&mut self) -> Vec<Result<tagalong_core::DetectionFrame, String>> {
        self.0.drain(..).map(Ok).collect()
    }
}

#[test]
fn camera_images_over_dds_come_back_as_detections_with_their_stamps() {
    in_network_namespace(
        "camera_images_over_dds_come_back_as_detections_with_their_stamps",
        || {
            let world = tagalong_maps::builtin_world("paper").unwrap();
            let opts = NodeOptions {
                domain_id: 43,
                ..fixture::sim_time_options(world.grid, world.topo, Pose2::new(2.0, 2.0, 0.0))
            };
            let stop = Arc::new(AtomicBool::new(false));
            let node = {
                let stop = Arc::clone(&stop);
                std::thread::spawn(move || {
                    let cam: Box<dyn tagalong_ros::camera::CameraFrontEnd> =
                        Box::new(OneBox(Vec::new()));
                    node::run(opts, Some(cam), &mut node::NoObserver, &stop)
                })
            };
            let wire = Wire::new(43).unwrap();
            let images = wire
                .writer::<Image>(topics::IMAGE, Qos::SensorData)
                .unwrap();
            let mut dets = wire
                .reader::<PersonDetections>(topics::PERSON_DETECTIONS, Qos::SensorData)
                .unwrap();
            // 640×480 rgb8 (921 600 bytes: many RTPS fragments) and 320×240 bgr8, until some
            // of each come back (best effort: a frame may be lost, never garbled).
            let t0 = Instant::now();
            let mut seen = Vec::new();
            let mut k = 0u32;
            while !(seen.iter().any(|(w, _, _)| *w == 640)
                && seen.iter().any(|(w, _, _)| *w == 320))
            {
                assert!(
                    t0.elapsed() < Duration::from_secs(30),
                    "no detections came back: {seen:?}"
                );
                k += 1;
                let (w, h, enc) = if k % 2 == 0 {
                    (640u32, 480u32, "rgb8")
                } else {
                    (320, 240, "bgr8")
                };
                let x = (k % 200) as u8;
                let mut data = vec![0u8; (w * h * 3) as usize];
                // The first pixel's red channel is x in both layouts.
                data[if enc == "bgr8" { 2 } else { 0 }] = x;
                images
                    .write(Image {
                        header: Header::new(Time { sec: 1, nanosec: k }, "camera"),
                        height: h,
                        width: w,
                        encoding: enc.into(),
                        is_bigendian: 0,
                        step: w * 3,
                        data,
                    })
                    .unwrap();
                std::thread::sleep(Duration::from_millis(50));
                for d in dets.take() {
                    let box_x = d.detections.first().map_or(-1.0, |b| b.x_min);
                    seen.push((d.image_width, d.header.stamp.nanosec, box_x));
                }
            }
            for (w, nanosec, x) in &seen {
                // Each came from the frame sent with that stamp, its pixels intact.
                assert_eq!(*x, f64::from((nanosec % 200) as u8), "{w}: {seen:?}");
            }
            stop.store(true, Ordering::Relaxed);
            node.join().unwrap().unwrap();
        },
    );
}

/// A lockstep simulator sends a control period's IMU messages (ten at 100 Hz) at once, and a
/// reader busy ticking takes them late: the high-rate streams' QoS keeps such a burst whole
/// (keep last 5 kept its last 5 and lost a third of the IMU over a run).
#[test]
fn a_burst_of_imu_messages_arrives_whole() {
    in_network_namespace("a_burst_of_imu_messages_arrives_whole", || {
        let tx = Wire::new(44).unwrap();
        let rx = Wire::new(44).unwrap();
        let imu = tx.writer::<Imu>(topics::IMU, Qos::SensorStream).unwrap();
        let mut reader = rx.reader::<Imu>(topics::IMU, Qos::SensorStream).unwrap();
        let t0 = Instant::now();
        while imu.matched() == 0 {
            assert!(
                t0.elapsed() < Duration::from_secs(30),
                "the reader never matched"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        // Discovery done both ways before the burst (best effort keeps nothing for a reader
        // the writer does not know yet).
        std::thread::sleep(Duration::from_millis(500));
        const BURST: usize = 40;
        for k in 0..BURST {
            let sample = tagalong_core::ImuSample {
                stamp: Stamp::from_secs(1.0 + 0.01 * k as f64),
                yaw_rate: 0.1,
                accel_x: 0.0,
            };
            imu.write(convert::imu_msg(&sample)).unwrap();
        }
        // Taken only after the whole burst is in (a reader busy elsewhere meanwhile).
        std::thread::sleep(Duration::from_millis(500));
        let got = reader.take();
        let stamps: Vec<f64> = got
            .iter()
            .map(|m| m.header.stamp.sec as f64 + 1e-9 * m.header.stamp.nanosec as f64)
            .collect();
        assert_eq!(got.len(), BURST, "{stamps:?}");
        assert!(
            stamps.windows(2).all(|w| w[0] < w[1]),
            "out of order: {stamps:?}"
        );
    });
}
