//! # tagalong-ros-sim
//!
//! The simulator as the robot on the wire (`tagalong sim --ros`): the harness's closed loop
//! runs unchanged, with a [`WireBrain`] in the stack's place. It publishes what the robot's
//! drivers would (`/scan`, `/odom`, `/imu/data`, `/detections` + `/camera/camera_info`,
//! `/clock`, `/map`, the operator's `/initialpose`), and answers each control tick with what
//! the node on the wire sent back: its `/cmd_vel`, and its tick record (`/tagalong/record`),
//! from which the harness evaluates as it does in process.
//!
//! Lockstep on sim time: at each control tick the bridge paces to real time (`rate`), sends
//! the sensor messages of the steps since the last tick and `/clock`, and waits for the
//! node's tick at that time. Sim time never runs ahead of the node, so a slow machine slows
//! the run instead of changing it; what crosses the wire in which order is still up to DDS.

use std::path::PathBuf;
use std::time::{Duration, Instant};
use tagalong_core::{OccupancyGrid, Pose2, Stamp, Twist};
use tagalong_harness::Brain;
use tagalong_ros::convert;
use tagalong_ros::msg::*;
use tagalong_ros::node::Recorder;
use tagalong_ros::topics::{self, Qos, Reader, Wire, WireError, Writer};
use tagalong_runtime::{Input, InputError, TickRecord};
use tagalong_sim::TruthFrame;

/// How the bridge runs.
#[derive(Debug, Clone)]
pub struct BridgeOptions {
    /// Sim seconds per wall second; 0 runs as fast as the node answers. Default 1.
    pub rate: f64,
    pub domain_id: u16,
    /// How long to wait for the node at the start, wall s. Default 60.
    pub connect_timeout_s: f64,
    /// How long to wait for one tick's answer before counting it missed (the base then
    /// gets a zero twist for that period), wall s. Default 2.
    pub tick_timeout_s: f64,
    /// Publish the target's true position on `/sim/target_truth` (a test operator's eyes).
    pub publish_truth: bool,
    pub record: Option<PathBuf>,
}

impl Default for BridgeOptions {
    fn default() -> Self {
        Self {
            rate: 1.0,
            domain_id: 0,
            connect_timeout_s: 60.0,
            tick_timeout_s: 2.0,
            publish_truth: true,
            record: None,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    #[error(transparent)]
    Wire(#[from] WireError),
    #[error("no `tagalong ros --use-sim-time` answered on domain {domain} within {secs} s")]
    NoNode { domain: u16, secs: f64 },
    #[error(transparent)]
    Record(#[from] tagalong_ros::node::NodeError),
}

/// What the bridge saw, for the run's report.
#[derive(Debug, Clone, Default)]
pub struct BridgeStats {
    pub ticks: u64,
    /// Ticks the node did not answer within `tick_timeout_s`.
    pub missed: u64,
    /// Wall time from a scan's publication to the next `/cmd_vel` received, µs.
    pub scan_to_cmd_us: Vec<f64>,
}

struct Out {
    scan: Writer<LaserScanMsg>,
    odom: Writer<Odometry>,
    imu: Writer<Imu>,
    camera_info: Writer<CameraInfo>,
    person_detections: Writer<PersonDetections>,
    clock: Writer<Clock>,
    map: Writer<OccupancyGridMsg>,
    initial_pose: Writer<PoseWithCovarianceStamped>,
    pixel: Writer<PointStamped>,
    click: Writer<PointStamped>,
    tag: Writer<Int32>,
    truth: Writer<PointStamped>,
}

/// The stack's place in the closed loop, taken by a node on the wire.
pub struct WireBrain {
    opts: BridgeOptions,
    _wire: Wire,
    out: Out,
    cmd_vel: Reader<TwistMsg>,
    records: Reader<StringMsg>,
    queued: Vec<Input>,
    last: TickRecord,
    wall_start: Option<(Instant, f64)>,
    scan_sent: Option<Instant>,
    rec: Option<Recorder>,
    now: Time,
    period_s: f64,
    pub stats: BridgeStats,
}

impl WireBrain {
    /// Join the domain, publish `/map`, give the robot's true start pose on `/initialpose`
    /// (the operator's "2D Pose Estimate", once the node's reader is matched), and wait for
    /// the node's first tick (the bridge sends `/clock` at 0 until it answers).
    pub fn connect(
        grid: &OccupancyGrid,
        start: Pose2,
        period_s: f64,
        opts: BridgeOptions,
    ) -> Result<Self, BridgeError> {
        let wire = Wire::new(opts.domain_id)?;
        let out = Out {
            scan: wire.writer(topics::SCAN, Qos::SensorData)?,
            odom: wire.writer(topics::ODOM, Qos::SensorStream)?,
            imu: wire.writer(topics::IMU, Qos::SensorStream)?,
            camera_info: wire.writer(topics::CAMERA_INFO, Qos::SensorData)?,
            person_detections: wire.writer(topics::PERSON_DETECTIONS, Qos::SensorData)?,
            clock: wire.writer(topics::CLOCK, Qos::SensorData)?,
            map: wire.writer(topics::MAP, Qos::Latched)?,
            initial_pose: wire.writer(topics::INITIAL_POSE, Qos::Default)?,
            pixel: wire.writer(topics::PIXEL_CLICK, Qos::Default)?,
            click: wire.writer(topics::CLICKED_POINT, Qos::Default)?,
            tag: wire.writer(topics::TAG, Qos::Default)?,
            truth: wire.writer(topics::SIM_TARGET_TRUTH, Qos::Default)?,
        };
        let cmd_vel: Reader<TwistMsg> = wire.reader(topics::CMD_VEL, Qos::Default)?;
        let mut records: Reader<StringMsg> = wire.reader(topics::RECORD, Qos::Default)?;
        let mut rec = match &opts.record {
            Some(p) => Some(Recorder::create(p.clone())?),
            None => None,
        };
        let map = convert::grid_msg(grid, Time::default());
        out.map.write(map.clone())?;
        if let Some(r) = &mut rec {
            r.message(topics::MAP, &map, Time::default())?;
        }
        let t0 = Instant::now();
        while out.initial_pose.matched() == 0 {
            if t0.elapsed().as_secs_f64() > opts.connect_timeout_s {
                return Err(BridgeError::NoNode {
                    domain: opts.domain_id,
                    secs: opts.connect_timeout_s,
                });
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let mut pose = PoseWithCovarianceStamped {
            header: Header::new(Time::default(), convert::frames::MAP),
            ..Default::default()
        };
        pose.pose.pose = convert::pose_of(start);
        out.initial_pose.write(pose.clone())?;
        if let Some(r) = &mut rec {
            r.message(topics::INITIAL_POSE, &pose, Time::default())?;
        }
        // The pose is on its way before the first /clock makes the node tick.
        std::thread::sleep(Duration::from_millis(200));
        let first = loop {
            if t0.elapsed().as_secs_f64() > opts.connect_timeout_s {
                return Err(BridgeError::NoNode {
                    domain: opts.domain_id,
                    secs: opts.connect_timeout_s,
                });
            }
            out.clock.write(Clock::default())?;
            std::thread::sleep(Duration::from_millis(50));
            if let Some(r) = records
                .take()
                .into_iter()
                .rev()
                .find_map(|m| serde_json::from_str::<TickRecord>(&m.data).ok())
            {
                break r;
            }
        };
        Ok(Self {
            opts,
            _wire: wire,
            out,
            cmd_vel,
            records,
            queued: Vec::new(),
            last: first,
            wall_start: None,
            scan_sent: None,
            rec,
            now: Time::default(),
            period_s,
            stats: BridgeStats::default(),
        })
    }

    /// Send an operator's pose estimate.
    pub fn send_initial_pose(&mut self, map_from_base: Pose2) -> Result<(), BridgeError> {
        let mut m = PoseWithCovarianceStamped {
            header: Header::new(self.now, convert::frames::MAP),
            ..Default::default()
        };
        m.pose.pose = convert::pose_of(map_from_base);
        self.out.initial_pose.write(m.clone())?;
        self.record(topics::INITIAL_POSE, &m);
        Ok(())
    }

    /// Close the recording (if any).
    pub fn finish(&mut self) -> Result<(), BridgeError> {
        // A zero twist is the node's job; the bridge only stops sending.
        if let Some(r) = self.rec.take() {
            r.finish()?;
        }
        Ok(())
    }

    fn record<M: RosMessage>(&mut self, topic: &str, m: &M) {
        if let Some(r) = &mut self.rec {
            let _ = r.message(topic, m, self.now);
        }
    }

    fn send(&mut self, input: Input) {
        // A publish error on loopback is not expected; a lost message is what the node's
        // staleness checks are for, so the run goes on.
        match input {
            Input::Scan(s) => {
                let m = convert::scan_msg(&s);
                let _ = self.out.scan.write(m.clone());
                self.scan_sent.get_or_insert_with(Instant::now);
                self.record(topics::SCAN, &m);
            }
            Input::Odometry(o) => {
                let m = convert::odometry_msg(&o);
                let _ = self.out.odom.write(m.clone());
                self.record(topics::ODOM, &m);
            }
            Input::Imu(i) => {
                let m = convert::imu_msg(&i);
                let _ = self.out.imu.write(m.clone());
                self.record(topics::IMU, &m);
            }
            Input::Detections(f) => {
                let info = CameraInfo {
                    header: Header::new(convert::time_of(f.stamp), convert::frames::CAMERA),
                    width: f.image_width,
                    height: f.image_height,
                    distortion_model: "plumb_bob".into(),
                    ..Default::default()
                };
                let _ = self.out.camera_info.write(info.clone());
                self.record(topics::CAMERA_INFO, &info);
                // The simulated camera's frames carry appearance embeddings (as the
                // in-process detector and embedder's do), which vision_msgs cannot: they go
                // on /tagalong/detections.
                let p = convert::person_detections_msg(&f);
                let _ = self.out.person_detections.write(p.clone());
                self.record(topics::PERSON_DETECTIONS, &p);
            }
            Input::TagAtPixel { u, v } => {
                let m = PointStamped {
                    header: Header::new(self.now, convert::frames::CAMERA),
                    point: Point { x: u, y: v, z: 0.0 },
                };
                let _ = self.out.pixel.write(m.clone());
                self.record(topics::PIXEL_CLICK, &m);
            }
            Input::TagAtMap { x, y } => {
                let m = PointStamped {
                    header: Header::new(self.now, convert::frames::MAP),
                    point: Point { x, y, z: 0.0 },
                };
                let _ = self.out.click.write(m.clone());
                self.record(topics::CLICKED_POINT, &m);
            }
            Input::TagImageTrack(id) => {
                let m = Int32 {
                    data: i32::try_from(id).unwrap_or(i32::MAX),
                };
                let _ = self.out.tag.write(m);
                self.record(topics::TAG, &m);
            }
            Input::InitialPose { map_from_base } => {
                let _ = self.send_initial_pose(map_from_base);
            }
            // The simulator has no 3-D LiDAR; a cloud would go on /points.
            Input::PointCloud { .. } => {}
            // Dashboard commands (tag a LiDAR person by id, stop, resume) have no topic on
            // the wire yet; the simulated operator never sends them.
            Input::TagPerson(_) | Input::OperatorStop | Input::OperatorResume => {}
        }
    }
}

impl Brain for WireBrain {
    fn on_input(&mut self, input: Input) -> Result<(), InputError> {
        // Operator commands go out at once; sensor messages at the next tick's time.
        match input {
            Input::TagAtPixel { .. }
            | Input::TagAtMap { .. }
            | Input::TagImageTrack(_)
            | Input::InitialPose { .. } => self.send(input),
            other => self.queued.push(other),
        }
        Ok(())
    }

    fn before_tick(&mut self, now: Stamp, truth: &TruthFrame) {
        self.now = convert::time_of(now);
        if self.opts.rate > 0.0 {
            let (wall0, sim0) = *self.wall_start.get_or_insert((Instant::now(), now.secs()));
            let due =
                wall0 + Duration::from_secs_f64(((now.secs() - sim0) / self.opts.rate).max(0.0));
            if let Some(wait) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
        }
        for input in std::mem::take(&mut self.queued) {
            self.send(input);
        }
        if self.opts.publish_truth {
            if let Some(t) = truth.target() {
                let m = PointStamped {
                    header: Header::new(self.now, convert::frames::MAP),
                    point: Point {
                        x: t.position.x,
                        y: t.position.y,
                        z: 0.0,
                    },
                };
                let _ = self.out.truth.write(m.clone());
                self.record(topics::SIM_TARGET_TRUTH, &m);
            }
        }
    }

    fn tick(&mut self, now: Stamp) -> TickRecord {
        let clock = Clock {
            clock: convert::time_of(now),
        };
        let _ = self.out.clock.write(clock);
        self.record(topics::CLOCK, &clock);
        self.stats.ticks += 1;
        let half = self.period_s / 2.0;
        let answered = |r: &TickRecord| (r.stamp.secs() - now.secs()).abs() < half;
        let t0 = Instant::now();
        let mut got_cmd = false;
        loop {
            for c in self.cmd_vel.take() {
                self.record(topics::CMD_VEL, &c);
                if let Some(sent) = self.scan_sent.take() {
                    self.stats
                        .scan_to_cmd_us
                        .push(sent.elapsed().as_secs_f64() * 1e6);
                }
                got_cmd = true;
            }
            for m in self.records.take() {
                if let Ok(r) = serde_json::from_str::<TickRecord>(&m.data) {
                    self.last = r;
                }
            }
            if answered(&self.last) && got_cmd {
                return self.last.clone();
            }
            if answered(&self.last) && t0.elapsed().as_secs_f64() > 0.05 {
                // The record came, its /cmd_vel was lost or already taken: the record's
                // command is the same value.
                return self.last.clone();
            }
            if t0.elapsed().as_secs_f64() > self.opts.tick_timeout_s {
                self.stats.missed += 1;
                return TickRecord {
                    stamp: now,
                    command: Twist::STOP,
                    ..self.last.clone()
                };
            }
            std::thread::sleep(Duration::from_micros(200));
        }
    }
}
