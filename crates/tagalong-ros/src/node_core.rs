//! The node without its sockets: messages in, in the order they were taken from the wire;
//! ticks at the times the node's clock gives; messages out. The DDS loop ([`crate::node`])
//! and the replay ([`crate::replay`]) drive this same type, so a replay that feeds it the
//! recorded inputs in their recorded order, ticking where the recording ticked, reproduces
//! the node exactly (the stack is deterministic given its inputs and tick times).

use crate::camera::{self, CameraFrontEnd, CameraImage, ImageError};
use crate::convert::{self, ConvertError};
use crate::msg::*;
use tagalong_core::{DetectionFrame, OccupancyGrid, Pose2, Stamp, TopoMap};
use tagalong_runtime::{InputError, Stack, StackConfig, TickRecord};

/// One message taken from the wire.
#[derive(Debug, Clone, PartialEq)]
pub enum Inbound {
    Scan(LaserScanMsg),
    Points(PointCloud2),
    Odom(Odometry),
    Imu(Imu),
    CameraInfo(CameraInfo),
    Detections(Detection2DArray),
    PersonDetections(PersonDetections),
    /// A raw camera frame for the in-process detector and embedder (not recorded: the
    /// detections it yields are, as [`Inbound::PersonDetections`]).
    Image(Image),
    /// An operator input from the node's dashboard (recorded on `/tagalong/operator`).
    Operator(OperatorInput),
    InitialPose(PoseWithCovarianceStamped),
    ClickedPoint(PointStamped),
    Tag(Int32),
    PixelClick(PointStamped),
    Map(OccupancyGridMsg),
    Clock(Clock),
}

/// Why an inbound message changed nothing (published on `/tagalong/state`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InboundError {
    #[error(transparent)]
    Convert(#[from] ConvertError),
    #[error(transparent)]
    Input(#[from] InputError),
    #[error("/detections before any /camera/camera_info: the image size is unknown")]
    NoCameraInfo,
    #[error(transparent)]
    Image(#[from] ImageError),
    #[error("not an operator input (a tag, stop or resume)")]
    NotOperator,
    #[error("not applied: recording it failed ({0})")]
    NotRecorded(String),
    #[error("no map yet (neither --map nor /map): {0} dropped")]
    NoMap(&'static str),
}

/// What one tick publishes.
#[derive(Debug, Clone)]
pub struct Outbound {
    pub cmd_vel: TwistMsg,
    pub target: Option<PoseStamped>,
    pub state: StringMsg,
    pub markers: MarkerArray,
    pub tf: TfMessage,
    /// The tick's record (sampled candidates dropped) as JSON.
    pub record: StringMsg,
    /// The record itself.
    pub tick: TickRecord,
}

/// The node's state between messages.
pub struct NodeCore {
    cfg: StackConfig,
    topo: TopoMap,
    start: Pose2,
    stack: Option<Stack>,
    grid: Option<OccupancyGrid>,
    camera_size: Option<(u32, u32)>,
    /// Whether `/tagalong/detections` (with embeddings) arrived: `/detections` is then
    /// ignored, or each frame would count twice.
    with_embeddings: bool,
    /// The in-process detector and embedder for `/camera/image_raw` (None in a replay).
    camera: Option<Box<dyn CameraFrontEnd>>,
    /// Keep the newest camera frame and detection frame (for a live view; off: no copy per
    /// frame).
    keep_image: bool,
    latest_image: Option<CameraImage>,
    /// The newest detection frame the stack took (for a live view).
    latest_detections: Option<DetectionFrame>,
}

impl NodeCore {
    /// A node on `grid` (from `--map`), or waiting for `/map` when None.
    pub fn new(cfg: StackConfig, grid: Option<OccupancyGrid>, topo: TopoMap, start: Pose2) -> Self {
        let mut core = Self {
            cfg,
            topo,
            start,
            stack: None,
            grid: None,
            camera_size: None,
            with_embeddings: false,
            camera: None,
            keep_image: false,
            latest_image: None,
            latest_detections: None,
        };
        if let Some(g) = grid {
            core.start_stack(g);
        }
        core
    }

    fn start_stack(&mut self, grid: OccupancyGrid) {
        self.stack = Some(Stack::new(
            self.cfg.clone(),
            grid.clone(),
            self.topo.clone(),
            self.start,
        ));
        self.grid = Some(grid);
    }

    /// The map the stack runs on (None while there is none).
    pub fn grid(&self) -> Option<&OccupancyGrid> {
        self.grid.as_ref()
    }

    pub fn topo(&self) -> &TopoMap {
        &self.topo
    }

    /// With the in-process camera: `/camera/image_raw` frames go to `front_end`, and
    /// [`NodeCore::take_camera_detections`] hands back what it made of them.
    pub fn with_camera(mut self, front_end: Box<dyn CameraFrontEnd>) -> Self {
        self.camera = Some(front_end);
        self
    }

    /// Keep a copy of the newest camera frame ([`NodeCore::latest_image`]) and detection
    /// frame ([`NodeCore::latest_detections`]) for a live view.
    pub fn keep_live_view(mut self, keep: bool) -> Self {
        self.keep_image = keep;
        self
    }

    pub fn has_camera(&self) -> bool {
        self.camera.is_some()
    }

    /// The newest `/camera/image_raw` frame (with [`NodeCore::keep_live_view`]).
    pub fn latest_image(&self) -> Option<&CameraImage> {
        self.latest_image.as_ref()
    }

    /// The newest detection frame the stack took, from any camera source (with
    /// [`NodeCore::keep_live_view`]).
    pub fn latest_detections(&self) -> Option<&DetectionFrame> {
        self.latest_detections.as_ref()
    }

    /// The stack (None while there is no map).
    pub fn stack(&self) -> Option<&Stack> {
        self.stack.as_ref()
    }

    /// What the camera front end finished since the last call, as `/tagalong/detections`
    /// messages stamped with their frames' capture stamps. The caller records each and hands
    /// it back through [`NodeCore::on_message`], so the live node and a replay of its
    /// recording take the very same inputs.
    pub fn take_camera_detections(&mut self) -> Vec<Result<PersonDetections, ImageError>> {
        let Some(cam) = self.camera.as_mut() else {
            return Vec::new();
        };
        cam.poll()
            .into_iter()
            .map(|r| {
                r.map(|f| convert::person_detections_msg(&f))
                    .map_err(ImageError::FrontEnd)
            })
            .collect()
    }

    pub fn has_map(&self) -> bool {
        self.stack.is_some()
    }

    pub fn config(&self) -> &StackConfig {
        &self.cfg
    }

    /// Hand one message to the stack. `/clock` changes nothing here (the caller's clock
    /// reads it); a `/map` while a map is loaded is ignored (the node's map is fixed once
    /// the stack runs).
    pub fn on_message(&mut self, m: &Inbound) -> Result<(), InboundError> {
        let input = match m {
            Inbound::Clock(_) => return Ok(()),
            Inbound::Map(msg) => {
                if self.stack.is_none() {
                    self.start_stack(convert::grid_of(msg)?);
                }
                return Ok(());
            }
            Inbound::CameraInfo(ci) => {
                self.camera_size = Some(convert::camera_size(ci)?);
                return Ok(());
            }
            Inbound::Scan(s) => convert::scan_input(s),
            Inbound::Points(p) => convert::point_cloud_input(p)?,
            Inbound::Odom(o) => convert::odometry_input(o),
            Inbound::Imu(i) => convert::imu_input(i),
            Inbound::Detections(_) if self.with_embeddings => return Ok(()),
            Inbound::Detections(d) => {
                let size = self.camera_size.ok_or(InboundError::NoCameraInfo)?;
                convert::detections_input(d, size)
            }
            Inbound::PersonDetections(d) => {
                self.with_embeddings = true;
                convert::person_detections_input(d)?
            }
            Inbound::Image(msg) => {
                let cam = self.camera.as_mut().ok_or(ImageError::NoFrontEnd)?;
                let image = camera::image_of(msg)?;
                if self.keep_image {
                    self.latest_image = Some(image.clone());
                }
                cam.submit(image);
                return Ok(());
            }
            Inbound::Operator(o) => convert::operator_input(o)?,
            Inbound::InitialPose(p) => convert::initial_pose_input(p),
            Inbound::ClickedPoint(p) => convert::clicked_point_input(p)?,
            Inbound::Tag(t) => convert::tag_input(t)?,
            Inbound::PixelClick(p) => convert::pixel_click_input(p)?,
        };
        let stack = self.stack.as_mut().ok_or(InboundError::NoMap(kind(m)))?;
        let frame = match &input {
            tagalong_runtime::Input::Detections(f) if self.keep_image => Some(f.clone()),
            _ => None,
        };
        stack.on_input(input)?;
        if frame.is_some() {
            self.latest_detections = frame;
        }
        Ok(())
    }

    /// One control cycle at `now` (None while there is no map).
    pub fn tick(&mut self, now: Time) -> Option<Outbound> {
        let stack = self.stack.as_mut()?;
        let record = stack.tick(convert::stamp_of(now));
        let tf = convert::tf_msg(stack.map_from_odom(), now);
        let small = record.clone_without_samples();
        Some(Outbound {
            cmd_vel: convert::twist_msg(record.command),
            target: convert::target_msg(&record),
            state: StringMsg {
                data: convert::state_text(&record),
            },
            markers: convert::markers_msg(&small),
            tf,
            record: StringMsg {
                data: serde_json::to_string(&small).unwrap_or_default(),
            },
            tick: small,
        })
    }
}

fn kind(m: &Inbound) -> &'static str {
    match m {
        Inbound::Scan(_) => "scan",
        Inbound::Points(_) => "point cloud",
        Inbound::Odom(_) => "odometry",
        Inbound::Imu(_) => "IMU sample",
        Inbound::CameraInfo(_) => "camera info",
        Inbound::Detections(_) => "detections",
        Inbound::PersonDetections(_) => "person detections",
        Inbound::Image(_) => "camera image",
        Inbound::Operator(_) => "operator input",
        Inbound::InitialPose(_) => "initial pose",
        Inbound::ClickedPoint(_) => "clicked point",
        Inbound::Tag(_) => "tag",
        Inbound::PixelClick(_) => "pixel click",
        Inbound::Map(_) => "map",
        Inbound::Clock(_) => "clock",
    }
}

/// When the node ticks: every control period of its clock (sim time or wall time). The first
/// reading ticks at once; a clock that jumps back (a simulator restarted) or far ahead starts
/// the schedule again from it.
#[derive(Debug, Clone, Default)]
pub struct TickSchedule {
    next: Option<Stamp>,
}

impl TickSchedule {
    /// Whether a tick is due at `now`, period in s. A clock within 1 µs of the due time
    /// counts as due (a simulator's `k × period` and this schedule's sum of periods differ
    /// by rounding).
    pub fn due(&mut self, now: Stamp, period_s: f64) -> bool {
        let now_slack = now.offset(1e-6);
        match self.next {
            Some(next) if now_slack < next => {
                if next.since(now) > 2.0 * period_s {
                    // The clock went back: tick now and schedule from here.
                    self.next = Some(now.offset(period_s));
                    return true;
                }
                false
            }
            Some(next) if now.since(next) < period_s - 1e-9 => {
                self.next = Some(next.offset(period_s));
                true
            }
            _ => {
                self.next = Some(now.offset(period_s));
                true
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper_topo() -> TopoMap {
        tagalong_maps::builtin_world("paper").unwrap().topo
    }

    #[test]
    fn the_schedule_ticks_every_period_and_restarts_after_a_jump() {
        let mut s = TickSchedule::default();
        let ticks: Vec<f64> = (0..50)
            .map(|i| i as f64 * 0.02)
            .filter(|&t| s.due(Stamp(t), 0.1))
            .collect();
        assert_eq!(ticks.len(), 10, "{ticks:?}");
        assert!(s.due(Stamp(5.0), 0.1), "far ahead: ticks at once");
        assert!(!s.due(Stamp(5.05), 0.1));
        assert!(s.due(Stamp(0.0), 0.1), "the clock went back: ticks at once");
    }

    #[test]
    fn without_a_map_inputs_are_refused_and_a_map_message_starts_the_stack() {
        let mut core = NodeCore::new(StackConfig::default(), None, paper_topo(), Pose2::IDENTITY);
        let odom = Inbound::Odom(Odometry::default());
        assert_eq!(core.on_message(&odom), Err(InboundError::NoMap("odometry")));
        assert!(core.tick(Time::default()).is_none());
        let grid = OccupancyGrid::new(
            40,
            40,
            0.1,
            Pose2::new(-2.0, -2.0, 0.0),
            tagalong_core::OccupancyState::Free,
        );
        core.on_message(&Inbound::Map(convert::grid_msg(&grid, Time::default())))
            .unwrap();
        assert!(core.has_map());
        core.on_message(&odom).unwrap();
        let out = core.tick(Time { sec: 1, nanosec: 0 }).unwrap();
        // Untagged and without scans: the safety supervisor stops the robot.
        assert_eq!((out.cmd_vel.linear.x, out.cmd_vel.angular.z), (0.0, 0.0));
        assert!(out.target.is_none());
        let back: TickRecord = serde_json::from_str(&out.record.data).unwrap();
        assert_eq!(back.stamp, Stamp(1.0));
    }

    #[test]
    fn a_click_on_nobody_says_why() {
        let world = tagalong_maps::builtin_world("paper").unwrap();
        let mut core = NodeCore::new(
            StackConfig::default(),
            Some(world.grid),
            world.topo,
            Pose2::new(6.0, 5.0, 0.0),
        );
        let click = Inbound::ClickedPoint(PointStamped {
            header: Header::new(Time::default(), "map"),
            point: Point {
                x: 8.0,
                y: 5.0,
                z: 0.0,
            },
        });
        let err = core.on_message(&click).unwrap_err();
        assert!(matches!(err, InboundError::Input(_)), "{err:?}");
        assert!(err.to_string().contains("tag"), "{err}");
    }

    #[test]
    fn detections_need_the_camera_size_first() {
        let mut core = NodeCore::new(StackConfig::default(), None, paper_topo(), Pose2::IDENTITY);
        let d = Inbound::Detections(Detection2DArray::default());
        assert_eq!(core.on_message(&d), Err(InboundError::NoCameraInfo));
        let bad = Inbound::CameraInfo(CameraInfo::default());
        assert!(core.on_message(&bad).is_err());
    }
}
