//! `tagalong ros`: the node's DDS loop. Each turn takes every message that arrived (in a
//! fixed topic order), records it, hands it to the [`NodeCore`], then ticks when the clock
//! (`/clock` with `use_sim_time`, else the wall clock) says a control period has passed, and
//! publishes and records what the tick produced. On stop: a zero twist, the recording closed.
//!
//! The loop is an adapter at the edge: it reads the wall clock (to tick without sim time,
//! and to sleep between turns) and sockets; the stack never sees either.

use crate::convert;
use crate::mcap::McapWriter;
use crate::msg::*;
use crate::node_core::{Inbound, NodeCore, Outbound, TickSchedule};
use crate::topics::{self, Qos, Reader, Wire, WireError, Writer};
use std::fs::File;
use std::io::BufWriter;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration as WallDuration, SystemTime, UNIX_EPOCH};
use tagalong_core::{OccupancyGrid, Pose2, TopoMap};
use tagalong_runtime::StackConfig;

/// How to run the node.
#[derive(Debug, Clone)]
pub struct NodeOptions {
    pub config: StackConfig,
    /// The map from `--map` (also published on `/map`); None: taken from `/map`.
    pub grid: Option<OccupancyGrid>,
    pub topo: TopoMap,
    /// AMCL's start pose until `/initialpose` arrives.
    pub start: Pose2,
    /// Tick on `/clock` rather than the wall clock.
    pub use_sim_time: bool,
    pub record: Option<PathBuf>,
    /// DDS domain (`ROS_DOMAIN_ID`).
    pub domain_id: u16,
}

/// Why the node stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    #[error(transparent)]
    Wire(#[from] WireError),
    #[error("recording {path}: {source}")]
    Record {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// What the node did, for its exit line.
#[derive(Debug, Clone, Copy, Default)]
pub struct NodeSummary {
    pub inputs: u64,
    pub rejected: u64,
    pub ticks: u64,
}

/// Attachment names of a recording (read back by the replay).
pub mod attachment {
    pub const CONFIG: &str = "tagalong/config.json";
    pub const TOPO: &str = "tagalong/topo.json";
    /// The `--map` grid exactly as the stack got it (a `/map` message rounds its resolution
    /// to f32).
    pub const GRID: &str = "tagalong/grid.json";
    pub const START: &str = "tagalong/start_pose.json";
}

/// The recorder: every message in and out, as CDR, in the order the node handled them.
pub struct Recorder {
    path: PathBuf,
    writer: McapWriter<BufWriter<File>>,
}

impl Recorder {
    pub fn create(path: PathBuf) -> Result<Self, NodeError> {
        let err = |source| NodeError::Record {
            path: path.clone(),
            source,
        };
        let file = File::create(&path).map_err(err)?;
        let writer = McapWriter::new(BufWriter::new(file), "tagalong").map_err(err)?;
        Ok(Self { path, writer })
    }

    fn err(&self, source: std::io::Error) -> NodeError {
        NodeError::Record {
            path: self.path.clone(),
            source,
        }
    }

    pub fn message<M: RosMessage>(
        &mut self,
        topic: &str,
        m: &M,
        now: Time,
    ) -> Result<(), NodeError> {
        let data = crate::msg::to_cdr(m);
        let t = convert::nanos_of(now);
        let def = M::DEF;
        self.writer
            .channel(topic, def.name, &def.ros2msg_schema())
            .and_then(|_| self.writer.message(topic, t, t, &data))
            .map_err(|e| self.err(e))
    }

    pub fn attachment(&mut self, name: &str, data: &[u8]) -> Result<(), NodeError> {
        self.writer
            .attachment(name, "application/json", 0, data)
            .map_err(|e| self.err(e))
    }

    pub fn finish(self) -> Result<(), NodeError> {
        let path = self.path;
        self.writer
            .finish()
            .map(|_| ())
            .map_err(|source| NodeError::Record { path, source })
    }
}

/// The topic of an inbound message.
pub fn inbound_topic(m: &Inbound) -> &'static str {
    match m {
        Inbound::Scan(_) => topics::SCAN,
        Inbound::Points(_) => topics::POINTS,
        Inbound::Odom(_) => topics::ODOM,
        Inbound::Imu(_) => topics::IMU,
        Inbound::CameraInfo(_) => topics::CAMERA_INFO,
        Inbound::Detections(_) => topics::DETECTIONS,
        Inbound::PersonDetections(_) => topics::PERSON_DETECTIONS,
        Inbound::InitialPose(_) => topics::INITIAL_POSE,
        Inbound::ClickedPoint(_) => topics::CLICKED_POINT,
        Inbound::Tag(_) => topics::TAG,
        Inbound::PixelClick(_) => topics::PIXEL_CLICK,
        Inbound::Map(_) => topics::MAP,
        Inbound::Clock(_) => topics::CLOCK,
    }
}

/// Record an inbound message under its topic.
pub fn record_inbound(rec: &mut Recorder, m: &Inbound, now: Time) -> Result<(), NodeError> {
    let t = inbound_topic(m);
    match m {
        Inbound::Scan(x) => rec.message(t, x, now),
        Inbound::Points(x) => rec.message(t, x, now),
        Inbound::Odom(x) => rec.message(t, x, now),
        Inbound::Imu(x) => rec.message(t, x, now),
        Inbound::CameraInfo(x) => rec.message(t, x, now),
        Inbound::Detections(x) => rec.message(t, x, now),
        Inbound::PersonDetections(x) => rec.message(t, x, now),
        Inbound::InitialPose(x) => rec.message(t, x, now),
        Inbound::ClickedPoint(x) | Inbound::PixelClick(x) => rec.message(t, x, now),
        Inbound::Tag(x) => rec.message(t, x, now),
        Inbound::Map(x) => rec.message(t, x, now),
        Inbound::Clock(x) => rec.message(t, x, now),
    }
}

/// Decode a recorded inbound message by its topic (None: not an input topic).
pub fn decode_inbound(topic: &str, data: &[u8]) -> Option<Result<Inbound, CdrError>> {
    let r = match topic {
        topics::SCAN => from_cdr(data).map(Inbound::Scan),
        topics::POINTS => from_cdr(data).map(Inbound::Points),
        topics::ODOM => from_cdr(data).map(Inbound::Odom),
        topics::IMU => from_cdr(data).map(Inbound::Imu),
        topics::CAMERA_INFO => from_cdr(data).map(Inbound::CameraInfo),
        topics::DETECTIONS => from_cdr(data).map(Inbound::Detections),
        topics::PERSON_DETECTIONS => from_cdr(data).map(Inbound::PersonDetections),
        topics::INITIAL_POSE => from_cdr(data).map(Inbound::InitialPose),
        topics::CLICKED_POINT => from_cdr(data).map(Inbound::ClickedPoint),
        topics::TAG => from_cdr(data).map(Inbound::Tag),
        topics::PIXEL_CLICK => from_cdr(data).map(Inbound::PixelClick),
        topics::MAP => from_cdr(data).map(Inbound::Map),
        topics::CLOCK => from_cdr(data).map(Inbound::Clock),
        _ => return None,
    };
    Some(r)
}

/// The state line published when the node stops (the replay stops ticking at it).
pub const SHUTDOWN_STATE: &str = "shutdown: zero twist";

struct Readers {
    scan: Reader<LaserScanMsg>,
    points: Reader<PointCloud2>,
    odom: Reader<Odometry>,
    imu: Reader<Imu>,
    camera_info: Reader<CameraInfo>,
    detections: Reader<Detection2DArray>,
    person_detections: Reader<PersonDetections>,
    initial_pose: Reader<PoseWithCovarianceStamped>,
    clicked: Reader<PointStamped>,
    tag: Reader<Int32>,
    pixel: Reader<PointStamped>,
    map: Option<Reader<OccupancyGridMsg>>,
    clock: Option<Reader<Clock>>,
}

impl Readers {
    fn new(wire: &Wire, opts: &NodeOptions) -> Result<Self, WireError> {
        Ok(Self {
            scan: wire.reader(topics::SCAN, Qos::SensorData)?,
            points: wire.reader(topics::POINTS, Qos::SensorData)?,
            odom: wire.reader(topics::ODOM, Qos::SensorData)?,
            imu: wire.reader(topics::IMU, Qos::SensorData)?,
            camera_info: wire.reader(topics::CAMERA_INFO, Qos::SensorData)?,
            detections: wire.reader(topics::DETECTIONS, Qos::SensorData)?,
            person_detections: wire.reader(topics::PERSON_DETECTIONS, Qos::SensorData)?,
            initial_pose: wire.reader(topics::INITIAL_POSE, Qos::Default)?,
            clicked: wire.reader(topics::CLICKED_POINT, Qos::Default)?,
            tag: wire.reader(topics::TAG, Qos::Default)?,
            pixel: wire.reader(topics::PIXEL_CLICK, Qos::Default)?,
            map: match opts.grid {
                None => Some(wire.reader(topics::MAP, Qos::Latched)?),
                Some(_) => None,
            },
            clock: match opts.use_sim_time {
                true => Some(wire.reader(topics::CLOCK, Qos::SensorData)?),
                false => None,
            },
        })
    }

    /// Everything that arrived: `/clock`, the map and camera info first, then the sensor
    /// messages in the
    /// order of their stamps (a turn can hold several topics' messages; the odometry filter
    /// wants them in time order, as they were taken), then operator commands.
    fn take(&mut self) -> Vec<Inbound> {
        let mut v = self.take_by_topic();
        v.sort_by_key(|m| match sensor_stamp(m) {
            None if matches!(
                m,
                Inbound::Clock(_) | Inbound::Map(_) | Inbound::CameraInfo(_)
            ) =>
            {
                (0, Time::default())
            }
            Some(t) => (1, t),
            None => (2, Time::default()),
        });
        v
    }

    fn take_by_topic(&mut self) -> Vec<Inbound> {
        let mut v = Vec::new();
        if let Some(c) = &mut self.clock {
            v.extend(c.take().into_iter().map(Inbound::Clock));
        }
        if let Some(m) = &mut self.map {
            v.extend(m.take().into_iter().map(Inbound::Map));
        }
        v.extend(self.odom.take().into_iter().map(Inbound::Odom));
        v.extend(self.imu.take().into_iter().map(Inbound::Imu));
        v.extend(self.scan.take().into_iter().map(Inbound::Scan));
        v.extend(self.points.take().into_iter().map(Inbound::Points));
        v.extend(self.camera_info.take().into_iter().map(Inbound::CameraInfo));
        v.extend(self.detections.take().into_iter().map(Inbound::Detections));
        v.extend(
            self.person_detections
                .take()
                .into_iter()
                .map(Inbound::PersonDetections),
        );
        v.extend(
            self.initial_pose
                .take()
                .into_iter()
                .map(Inbound::InitialPose),
        );
        v.extend(self.clicked.take().into_iter().map(Inbound::ClickedPoint));
        v.extend(self.tag.take().into_iter().map(Inbound::Tag));
        v.extend(self.pixel.take().into_iter().map(Inbound::PixelClick));
        v
    }
}

/// The stamp of a sensor message (None: clock, map, camera info or an operator command).
fn sensor_stamp(m: &Inbound) -> Option<Time> {
    match m {
        Inbound::Scan(x) => Some(x.header.stamp),
        Inbound::Points(x) => Some(x.header.stamp),
        Inbound::Odom(x) => Some(x.header.stamp),
        Inbound::Imu(x) => Some(x.header.stamp),
        Inbound::Detections(x) => Some(x.header.stamp),
        Inbound::PersonDetections(x) => Some(x.header.stamp),
        _ => None,
    }
}

struct Writers {
    cmd_vel: Writer<TwistMsg>,
    target: Writer<PoseStamped>,
    state: Writer<StringMsg>,
    markers: Writer<MarkerArray>,
    record: Writer<StringMsg>,
    tf: Writer<TfMessage>,
    map: Writer<OccupancyGridMsg>,
}

impl Writers {
    fn new(wire: &Wire) -> Result<Self, WireError> {
        Ok(Self {
            cmd_vel: wire.writer(topics::CMD_VEL, Qos::Default)?,
            target: wire.writer(topics::TARGET, Qos::Default)?,
            state: wire.writer(topics::STATE, Qos::Default)?,
            markers: wire.writer(topics::MARKERS, Qos::Default)?,
            record: wire.writer(topics::RECORD, Qos::Default)?,
            tf: wire.writer(topics::TF, Qos::Default)?,
            map: wire.writer(topics::MAP, Qos::Latched)?,
        })
    }
}

fn wall_time() -> Time {
    let d = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap_or_default();
    Time {
        sec: d.as_secs().min(i32::MAX as u64) as i32,
        nanosec: d.subsec_nanos(),
    }
}

/// Run the node until `stop` is set. Publishes a zero twist and closes the recording before
/// returning.
pub fn run(opts: NodeOptions, stop: &AtomicBool) -> Result<NodeSummary, NodeError> {
    let wire = Wire::new(opts.domain_id)?;
    let mut readers = Readers::new(&wire, &opts)?;
    let writers = Writers::new(&wire)?;
    let mut rec = match &opts.record {
        Some(p) => Some(Recorder::create(p.clone())?),
        None => None,
    };
    if let Some(r) = &mut rec {
        let cfg = serde_json::to_vec(&opts.config).unwrap_or_default();
        r.attachment(attachment::CONFIG, &cfg)?;
        r.attachment(
            attachment::TOPO,
            &serde_json::to_vec(&opts.topo).unwrap_or_default(),
        )?;
        r.attachment(
            attachment::START,
            &serde_json::to_vec(&opts.start).unwrap_or_default(),
        )?;
        if let Some(g) = &opts.grid {
            r.attachment(attachment::GRID, &serde_json::to_vec(g).unwrap_or_default())?;
        }
    }
    let period = opts.config.robot.control_period_s;
    let mut core = NodeCore::new(
        opts.config.clone(),
        opts.grid.clone(),
        opts.topo.clone(),
        opts.start,
    );
    let mut schedule = TickSchedule::default();
    let mut summary = NodeSummary::default();
    let mut sim_now: Option<Time> = None;
    if let Some(g) = &opts.grid {
        let m = convert::grid_msg(g, wall_time());
        writers.map.write(m.clone())?;
        if let Some(r) = &mut rec {
            // An output here (the replay takes the exact grid from the attachment).
            r.message(topics::MAP, &m, Time::default())?;
        }
    }
    let publish_state = |w: &Writers, rec: &mut Option<Recorder>, text: String, now: Time| {
        let m = StringMsg { data: text };
        let _ = w.state.write(m.clone());
        if let Some(r) = rec {
            let _ = r.message(topics::STATE, &m, now);
        }
    };
    while !stop.load(Ordering::Relaxed) {
        let batch = readers.take();
        let idle = batch.is_empty();
        for m in &batch {
            if let Inbound::Clock(c) = m {
                sim_now = Some(c.clock);
            }
            let now = if opts.use_sim_time {
                sim_now.unwrap_or_default()
            } else {
                wall_time()
            };
            summary.inputs += 1;
            if let Some(r) = &mut rec {
                record_inbound(r, m, now)?;
            }
            if let Err(e) = core.on_message(m) {
                summary.rejected += 1;
                let interactive = matches!(
                    m,
                    Inbound::ClickedPoint(_) | Inbound::Tag(_) | Inbound::PixelClick(_)
                );
                if interactive || !core.has_map() {
                    publish_state(&writers, &mut rec, e.to_string(), now);
                }
            }
        }
        let now = if opts.use_sim_time {
            sim_now
        } else {
            Some(wall_time())
        };
        if let Some(now) = now {
            if core.has_map() && schedule.due(convert::stamp_of(now), period) {
                if let Some(out) = core.tick(now) {
                    summary.ticks += 1;
                    publish(&writers, &mut rec, &out, now)?;
                }
            }
        }
        if idle {
            std::thread::sleep(WallDuration::from_micros(500));
        }
    }
    // Stop: the base gets a zero twist, the recording is closed.
    let now = if opts.use_sim_time {
        sim_now.unwrap_or_default()
    } else {
        wall_time()
    };
    publish_state(&writers, &mut rec, SHUTDOWN_STATE.to_string(), now);
    let zero = convert::twist_msg(tagalong_core::Twist::STOP);
    writers.cmd_vel.write(zero)?;
    if let Some(r) = &mut rec {
        r.message(topics::CMD_VEL, &zero, now)?;
    }
    // Give reliable readers a moment to take the last twist before the participant goes.
    std::thread::sleep(WallDuration::from_millis(200));
    if let Some(r) = rec {
        r.finish()?;
    }
    Ok(summary)
}

fn publish(
    w: &Writers,
    rec: &mut Option<Recorder>,
    out: &Outbound,
    now: Time,
) -> Result<(), NodeError> {
    w.cmd_vel.write(out.cmd_vel)?;
    if let Some(t) = &out.target {
        w.target.write(t.clone())?;
    }
    w.state.write(out.state.clone())?;
    w.markers.write(out.markers.clone())?;
    w.tf.write(out.tf.clone())?;
    w.record.write(out.record.clone())?;
    if let Some(r) = rec {
        // /cmd_vel first: the replay ticks where it finds one.
        r.message(topics::CMD_VEL, &out.cmd_vel, now)?;
        if let Some(t) = &out.target {
            r.message(topics::TARGET, t, now)?;
        }
        r.message(topics::STATE, &out.state, now)?;
        r.message(topics::MARKERS, &out.markers, now)?;
        r.message(topics::TF, &out.tf, now)?;
        r.message(topics::RECORD, &out.record, now)?;
    }
    Ok(())
}
