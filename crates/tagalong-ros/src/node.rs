//! `tagalong ros`: the node's DDS loop. Each turn takes every message that arrived (in a
//! fixed topic order), records it, hands it to the [`NodeCore`], then ticks when the clock
//! (`/clock` with `use_sim_time`, else the wall clock) says a control period has passed, and
//! publishes and records what the tick produced. On stop: a zero twist, the recording closed.
//!
//! The loop is an adapter at the edge: it reads the wall clock (to tick without sim time,
//! and to sleep between turns) and sockets; the stack never sees either.

use crate::camera::CameraFrontEnd;
use crate::convert;
use crate::mcap::McapWriter;
use crate::msg::*;
use crate::node_core::{Inbound, InboundError, NodeCore, Outbound, TickSchedule};
use crate::topics::{self, Qos, Reader, Wire, WireError, Writer};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration as WallDuration, SystemTime, UNIX_EPOCH};
use tagalong_core::{OccupancyGrid, Pose2, TopoMap};
use tagalong_runtime::{Input, StackConfig};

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
    /// Keep the newest camera frame and detections for a live view (the dashboard).
    pub live_view: bool,
}

impl NodeOptions {
    /// The core these options describe: on the map (or waiting for `/map`), keeping the
    /// live view when asked, with `camera` as the in-process camera when given.
    pub fn core(&self, camera: Option<Box<dyn CameraFrontEnd>>) -> NodeCore {
        let core = NodeCore::new(
            self.config.clone(),
            self.grid.clone(),
            self.topo.clone(),
            self.start,
        )
        .keep_live_view(self.live_view);
        match camera {
            Some(c) => core.with_camera(c),
            None => core,
        }
    }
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

/// The recorder: every message in and out, as CDR, in the order the node handled them (to a
/// file on the node; to memory in tests).
pub struct Recorder<W: Write = BufWriter<File>> {
    path: PathBuf,
    writer: McapWriter<W>,
}

impl Recorder {
    pub fn create(path: PathBuf) -> Result<Self, NodeError> {
        let err = |source| NodeError::Record {
            path: path.clone(),
            source,
        };
        let file = File::create(&path).map_err(err)?;
        Recorder::to_writer(BufWriter::new(file), path)
    }
}

impl<W: Write> Recorder<W> {
    /// A recording into `out`; `name` names it in errors.
    pub fn to_writer(out: W, name: PathBuf) -> Result<Self, NodeError> {
        match McapWriter::new(out, "tagalong") {
            Ok(writer) => Ok(Self { path: name, writer }),
            Err(source) => Err(NodeError::Record { path: name, source }),
        }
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

    /// Close the recording (its summary and footer) and hand back the writer.
    pub fn finish(self) -> Result<W, NodeError> {
        let path = self.path;
        self.writer
            .finish()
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
        Inbound::Image(_) => topics::IMAGE,
        Inbound::Operator(_) => topics::OPERATOR,
        Inbound::InitialPose(_) => topics::INITIAL_POSE,
        Inbound::ClickedPoint(_) => topics::CLICKED_POINT,
        Inbound::Tag(_) => topics::TAG,
        Inbound::PixelClick(_) => topics::PIXEL_CLICK,
        Inbound::Map(_) => topics::MAP,
        Inbound::Clock(_) => topics::CLOCK,
    }
}

/// Record an inbound message under its topic. Raw camera frames are not recorded (tens of
/// MB a second): the detections the node made of them are, where it applied them.
pub fn record_inbound<W: Write>(
    rec: &mut Recorder<W>,
    m: &Inbound,
    now: Time,
) -> Result<(), NodeError> {
    let t = inbound_topic(m);
    match m {
        Inbound::Image(_) => Ok(()),
        Inbound::Operator(x) => rec.message(t, x, now),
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
        topics::OPERATOR => from_cdr(data).map(Inbound::Operator),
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
    /// External detectors' topics (None with the in-process camera: it is the detector, and
    /// it publishes `/tagalong/detections` itself).
    detections: Option<Reader<Detection2DArray>>,
    person_detections: Option<Reader<PersonDetections>>,
    /// `/camera/image_raw`, with the in-process camera only.
    image: Option<Reader<Image>>,
    initial_pose: Reader<PoseWithCovarianceStamped>,
    clicked: Reader<PointStamped>,
    tag: Reader<Int32>,
    pixel: Reader<PointStamped>,
    map: Option<Reader<OccupancyGridMsg>>,
    clock: Option<Reader<Clock>>,
}

impl Readers {
    fn new(wire: &Wire, opts: &NodeOptions, camera: bool) -> Result<Self, WireError> {
        Ok(Self {
            scan: wire.reader(topics::SCAN, Qos::SensorData)?,
            points: wire.reader(topics::POINTS, Qos::SensorData)?,
            odom: wire.reader(topics::ODOM, Qos::SensorStream)?,
            imu: wire.reader(topics::IMU, Qos::SensorStream)?,
            camera_info: wire.reader(topics::CAMERA_INFO, Qos::SensorData)?,
            detections: match camera {
                false => Some(wire.reader(topics::DETECTIONS, Qos::SensorData)?),
                true => None,
            },
            person_detections: match camera {
                false => Some(wire.reader(topics::PERSON_DETECTIONS, Qos::SensorData)?),
                true => None,
            },
            image: match camera {
                true => Some(wire.reader(topics::IMAGE, Qos::SensorData)?),
                false => None,
            },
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
        if let Some(r) = &mut self.detections {
            v.extend(r.take().into_iter().map(Inbound::Detections));
        }
        if let Some(r) = &mut self.person_detections {
            v.extend(r.take().into_iter().map(Inbound::PersonDetections));
        }
        if let Some(r) = &mut self.image {
            v.extend(r.take().into_iter().map(Inbound::Image));
        }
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
        Inbound::Image(x) => Some(x.header.stamp),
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
    /// What the in-process camera detected (with the camera only).
    person_detections: Option<Writer<PersonDetections>>,
}

impl Writers {
    fn new(wire: &Wire, camera: bool) -> Result<Self, WireError> {
        Ok(Self {
            person_detections: match camera {
                true => Some(wire.writer(topics::PERSON_DETECTIONS, Qos::SensorData)?),
                false => None,
            },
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

/// A live operator beside the node (the CLI's dashboard): each turn it may apply inputs
/// through an [`OperatorPort`], and after each tick it sees what the tick produced.
pub trait NodeObserver {
    /// Once per turn, after the wire's messages and the camera's detections, before the
    /// tick (if one is due).
    fn turn(&mut self, _port: &mut dyn OperatorPort) {}
    /// After a tick, with the node's core (the stack, the newest camera frame and detections).
    fn ticked(&mut self, _core: &NodeCore, _out: &Outbound) {}
}

/// No operator beside the node.
pub struct NoObserver;
impl NodeObserver for NoObserver {}

/// How an operator's input reaches the stack: recorded on `/tagalong/operator` and applied
/// in the order given, so a replay applies it at the same place among the other inputs.
pub trait OperatorPort {
    /// Apply one operator input (a tag in any form, stop, resume); Err says why it changed
    /// nothing (a tag of nobody, a non-operator input).
    fn apply(&mut self, input: &Input) -> Result<(), InboundError>;
    fn core(&self) -> &NodeCore;
}

/// The node's turn-by-turn logic without sockets: the DDS loop ([`run`]) drives it with the
/// wire's messages, and tests drive it directly (recording to memory).
pub struct NodeLoop<W: Write = BufWriter<File>> {
    pub core: NodeCore,
    rec: Option<Recorder<W>>,
    schedule: TickSchedule,
    period_s: f64,
    pub summary: NodeSummary,
    /// The node's clock now (what inputs are recorded at).
    now: Time,
    /// A recording failure inside [`OperatorPort::apply`], reported by the next call that
    /// returns a [`NodeError`].
    record_error: Option<NodeError>,
}

impl<W: Write> NodeLoop<W> {
    /// A loop over `core`, recording to `rec` (the configuration, lane map, start pose and
    /// grid written first as attachments).
    pub fn new(
        opts: &NodeOptions,
        core: NodeCore,
        mut rec: Option<Recorder<W>>,
    ) -> Result<Self, NodeError> {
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
        Ok(Self {
            core,
            rec,
            schedule: TickSchedule::default(),
            period_s: opts.config.robot.control_period_s,
            summary: NodeSummary::default(),
            now: Time::default(),
            record_error: None,
        })
    }

    fn check(&mut self) -> Result<(), NodeError> {
        self.record_error.take().map_or(Ok(()), Err)
    }

    /// Record an output message.
    pub fn record<M: RosMessage>(
        &mut self,
        topic: &str,
        m: &M,
        now: Time,
    ) -> Result<(), NodeError> {
        match &mut self.rec {
            Some(r) => r.message(topic, m, now),
            None => Ok(()),
        }
    }

    /// One message from the wire at the node's clock `now`: recorded, handed to the core.
    /// The inner error says why it changed nothing.
    pub fn inbound(
        &mut self,
        m: &Inbound,
        now: Time,
    ) -> Result<Result<(), InboundError>, NodeError> {
        self.now = now;
        self.summary.inputs += 1;
        if let Some(r) = &mut self.rec {
            record_inbound(r, m, now)?;
        }
        let r = self.core.on_message(m);
        if r.is_err() {
            self.summary.rejected += 1;
        }
        Ok(r)
    }

    /// The camera front end's finished frames: each recorded as a `/tagalong/detections`
    /// input and applied, as if it had come from the wire. Returns the messages (to
    /// publish) and the front end's failures (to say on `/tagalong/state`).
    /// `now` is the node's clock this turn: operator inputs applied after it are recorded at
    /// it.
    pub fn camera(&mut self, now: Time) -> Result<CameraTurn, NodeError> {
        self.now = now;
        let mut turn = CameraTurn::default();
        for r in self.core.take_camera_detections() {
            match r {
                Ok(msg) => {
                    let m = Inbound::PersonDetections(msg);
                    if let Err(e) = self.inbound(&m, now)? {
                        turn.errors.push(e.to_string());
                    }
                    if let Inbound::PersonDetections(msg) = m {
                        turn.published.push(msg);
                    }
                }
                Err(e) => turn.errors.push(e.to_string()),
            }
        }
        Ok(turn)
    }

    /// Tick if the clock says a control period has passed.
    pub fn tick_if_due(&mut self, now: Time) -> Result<Option<Outbound>, NodeError> {
        self.check()?;
        self.now = now;
        if !(self.core.has_map() && self.schedule.due(convert::stamp_of(now), self.period_s)) {
            return Ok(None);
        }
        let Some(out) = self.core.tick(now) else {
            return Ok(None);
        };
        self.summary.ticks += 1;
        if let Some(r) = &mut self.rec {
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
        Ok(Some(out))
    }

    /// The shutdown: the state line and a zero twist recorded; the recording closed.
    pub fn finish(mut self, now: Time) -> Result<Option<W>, NodeError> {
        self.check()?;
        let state = StringMsg {
            data: SHUTDOWN_STATE.to_string(),
        };
        self.record(topics::STATE, &state, now)?;
        let zero = convert::twist_msg(tagalong_core::Twist::STOP);
        self.record(topics::CMD_VEL, &zero, now)?;
        self.rec.map(Recorder::finish).transpose()
    }
}

impl<W: Write> OperatorPort for NodeLoop<W> {
    fn apply(&mut self, input: &Input) -> Result<(), InboundError> {
        let Some(msg) = convert::operator_msg(input, self.now) else {
            return Err(InboundError::NotOperator);
        };
        match self.inbound(&Inbound::Operator(msg), self.now) {
            Ok(r) => r,
            Err(e) => {
                // Not applied: what the node does must be what its recording says.
                let why = InboundError::NotRecorded(e.to_string());
                self.record_error = Some(e);
                Err(why)
            }
        }
    }

    fn core(&self) -> &NodeCore {
        &self.core
    }
}

/// What one turn's camera results were.
#[derive(Debug, Default)]
pub struct CameraTurn {
    /// The detection messages applied (to publish on `/tagalong/detections`).
    pub published: Vec<PersonDetections>,
    /// Why frames gave nothing.
    pub errors: Vec<String>,
}

/// Run the node until `stop` is set, with the in-process camera when `camera` is given and
/// an operator beside it when `observer` is more than [`NoObserver`]. Publishes a zero
/// twist and closes the recording before returning.
pub fn run(
    opts: NodeOptions,
    camera: Option<Box<dyn CameraFrontEnd>>,
    observer: &mut dyn NodeObserver,
    stop: &AtomicBool,
) -> Result<NodeSummary, NodeError> {
    let wire = Wire::new(opts.domain_id)?;
    let with_camera = camera.is_some();
    let mut readers = Readers::new(&wire, &opts, with_camera)?;
    let writers = Writers::new(&wire, with_camera)?;
    let rec = match &opts.record {
        Some(p) => Some(Recorder::create(p.clone())?),
        None => None,
    };
    let mut node = NodeLoop::new(&opts, opts.core(camera), rec)?;
    let mut sim_now: Option<Time> = None;
    if let Some(g) = &opts.grid {
        let m = convert::grid_msg(g, wall_time());
        writers.map.write(m.clone())?;
        // An output here (the replay takes the exact grid from the attachment).
        node.record(topics::MAP, &m, Time::default())?;
    }
    let clock = |sim_now: Option<Time>| match opts.use_sim_time {
        true => sim_now.unwrap_or_default(),
        false => wall_time(),
    };
    let publish_state = |w: &Writers, node: &mut NodeLoop, text: String, now: Time| {
        let m = StringMsg { data: text };
        let _ = w.state.write(m.clone());
        let _ = node.record(topics::STATE, &m, now);
    };
    while !stop.load(Ordering::Relaxed) {
        let batch = readers.take();
        let idle = batch.is_empty();
        for m in &batch {
            if let Inbound::Clock(c) = m {
                sim_now = Some(c.clock);
            }
            let now = clock(sim_now);
            if let Err(e) = node.inbound(m, now)? {
                let interactive = matches!(
                    m,
                    Inbound::ClickedPoint(_)
                        | Inbound::Tag(_)
                        | Inbound::PixelClick(_)
                        | Inbound::Image(_)
                );
                if interactive || !node.core.has_map() {
                    publish_state(&writers, &mut node, e.to_string(), now);
                }
            }
        }
        let now = clock(sim_now);
        let cam = node.camera(now)?;
        if let Some(w) = &writers.person_detections {
            for m in cam.published {
                w.write(m)?;
            }
        }
        for e in cam.errors {
            publish_state(&writers, &mut node, e, now);
        }
        observer.turn(&mut node);
        let due_now = match opts.use_sim_time {
            true => sim_now,
            false => Some(now),
        };
        if let Some(now) = due_now {
            if let Some(out) = node.tick_if_due(now)? {
                publish(&writers, &out)?;
                observer.ticked(&node.core, &out);
            }
        }
        if idle {
            std::thread::sleep(WallDuration::from_micros(500));
        }
    }
    // Stop: the base gets a zero twist, the recording is closed.
    let now = clock(sim_now);
    let _ = writers.state.write(StringMsg {
        data: SHUTDOWN_STATE.to_string(),
    });
    writers
        .cmd_vel
        .write(convert::twist_msg(tagalong_core::Twist::STOP))?;
    let summary = node.summary;
    // Give reliable readers a moment to take the last twist before the participant goes.
    std::thread::sleep(WallDuration::from_millis(200));
    node.finish(now)?;
    Ok(summary)
}

fn publish(w: &Writers, out: &Outbound) -> Result<(), NodeError> {
    w.cmd_vel.write(out.cmd_vel)?;
    if let Some(t) = &out.target {
        w.target.write(t.clone())?;
    }
    w.state.write(out.state.clone())?;
    w.markers.write(out.markers.clone())?;
    w.tf.write(out.tf.clone())?;
    w.record.write(out.record.clone())?;
    Ok(())
}
