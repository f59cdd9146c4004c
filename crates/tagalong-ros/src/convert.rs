//! Message ↔ domain conversions: ROS 2 messages in, the stack's [`Input`]s out; the stack's
//! [`TickRecord`] in, ROS 2 messages out. Pure functions; hostile messages (NaN, wrong sizes,
//! truncated point clouds) come back as a [`ConvertError`] naming the field.

use crate::msg::*;
use tagalong_core::{
    Detection, DetectionFrame, ImuSample, LaserScan, OccupancyGrid, OccupancyState, PixelBox,
    Point2, Pose2, PursuitGoal, Stamp, Twist, WheelOdometry,
};
use tagalong_runtime::{Input, TickRecord};
use tagalong_tracking::target::TargetState;

/// Frame names tagalong uses (REP 105).
pub mod frames {
    pub const MAP: &str = "map";
    pub const ODOM: &str = "odom";
    pub const BASE: &str = "base_link";
    pub const LASER: &str = "laser";
    pub const CAMERA: &str = "camera";
}

/// Why a message could not become an input.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConvertError {
    #[error("{topic}: field `{field}`: {problem}")]
    Field {
        topic: &'static str,
        field: &'static str,
        problem: String,
    },
}

fn bad(topic: &'static str, field: &'static str, problem: impl Into<String>) -> ConvertError {
    ConvertError::Field {
        topic,
        field,
        problem: problem.into(),
    }
}

/// A ROS time as the stack's stamp, s. Replay depends on this being the one conversion used
/// (the recorded log time in ns goes back through [`time_from_nanos`] and here).
pub fn stamp_of(t: Time) -> Stamp {
    Stamp(f64::from(t.sec) + f64::from(t.nanosec) * 1e-9)
}

/// A stamp as a ROS time (non-finite or out-of-range stamps saturate; nanoseconds rounded).
pub fn time_of(s: Stamp) -> Time {
    let secs = s.secs();
    if !secs.is_finite() {
        return Time::default();
    }
    let whole = secs.floor().clamp(f64::from(i32::MIN), f64::from(i32::MAX));
    let nanos = ((secs - whole) * 1e9).round().clamp(0.0, 999_999_999.0);
    Time {
        sec: whole as i32,
        nanosec: nanos as u32,
    }
}

/// Nanoseconds since the epoch (MCAP's log time) of a ROS time (negative times saturate at 0).
pub fn nanos_of(t: Time) -> u64 {
    (i64::from(t.sec).max(0) as u64) * 1_000_000_000 + u64::from(t.nanosec)
}

/// The ROS time of MCAP nanoseconds.
pub fn time_from_nanos(ns: u64) -> Time {
    Time {
        sec: (ns / 1_000_000_000).min(i32::MAX as u64) as i32,
        nanosec: (ns % 1_000_000_000) as u32,
    }
}

/// Yaw of a quaternion, rad (the planar robot's heading).
pub fn yaw_of(q: Quaternion) -> f64 {
    (2.0 * (q.w * q.z + q.x * q.y)).atan2(1.0 - 2.0 * (q.y * q.y + q.z * q.z))
}

/// A rotation about z as a quaternion.
pub fn quaternion_of_yaw(yaw: f64) -> Quaternion {
    Quaternion {
        x: 0.0,
        y: 0.0,
        z: (yaw / 2.0).sin(),
        w: (yaw / 2.0).cos(),
    }
}

pub fn pose2_of(p: &Pose) -> Pose2 {
    Pose2::new(p.position.x, p.position.y, yaw_of(p.orientation))
}

pub fn pose_of(p: Pose2) -> Pose {
    Pose {
        position: Point {
            x: p.x,
            y: p.y,
            z: 0.0,
        },
        orientation: quaternion_of_yaw(p.theta),
    }
}

/// `/scan`: the scan, taken to be in the base frame (a laser mounted at `base_link`).
pub fn scan_input(m: &LaserScanMsg) -> Input {
    Input::Scan(LaserScan {
        stamp: stamp_of(m.header.stamp),
        angle_min: f64::from(m.angle_min),
        angle_increment: f64::from(m.angle_increment),
        range_min: f64::from(m.range_min),
        range_max: f64::from(m.range_max),
        ranges: m.ranges.clone(),
    })
}

/// `/odom`: wheel odometry (pose in `odom`, twist in `base_link`).
pub fn odometry_input(m: &Odometry) -> Input {
    Input::Odometry(WheelOdometry {
        stamp: stamp_of(m.header.stamp),
        odom_from_base: pose2_of(&m.pose.pose),
        v: m.twist.twist.linear.x,
        omega: m.twist.twist.angular.z,
    })
}

/// `/imu/data`: the gyro's yaw rate and the forward acceleration.
pub fn imu_input(m: &Imu) -> Input {
    Input::Imu(ImuSample {
        stamp: stamp_of(m.header.stamp),
        yaw_rate: m.angular_velocity.z,
        accel_x: m.linear_acceleration.x,
    })
}

/// `/initialpose`: AMCL restarts around the pose.
pub fn initial_pose_input(m: &PoseWithCovarianceStamped) -> Input {
    Input::InitialPose {
        map_from_base: pose2_of(&m.pose.pose),
    }
}

/// `/tagalong/tag`: an image track id.
pub fn tag_input(m: &Int32) -> Result<Input, ConvertError> {
    u64::try_from(m.data)
        .map(Input::TagImageTrack)
        .map_err(|_| bad("/tagalong/tag", "data", "a track id is not negative"))
}

/// `/clicked_point` (rviz's Publish Point, frame `map`): tag the tracked person nearest the
/// point (within 1.5 m, the stack's rule).
pub fn clicked_point_input(m: &PointStamped) -> Result<Input, ConvertError> {
    let (x, y) = (m.point.x, m.point.y);
    if !(x.is_finite() && y.is_finite()) {
        return Err(bad("/clicked_point", "point", "not finite"));
    }
    if !m.header.frame_id.is_empty() && m.header.frame_id != frames::MAP {
        return Err(bad(
            "/clicked_point",
            "header.frame_id",
            format!("{:?}: only `map` clicks can tag", m.header.frame_id),
        ));
    }
    Ok(Input::TagAtMap { x, y })
}

/// `/camera/image_raw_mouse_left`: a click in pixel coordinates (rqt_image_view).
pub fn pixel_click_input(m: &PointStamped) -> Result<Input, ConvertError> {
    let (u, v) = (m.point.x, m.point.y);
    if !(u.is_finite() && v.is_finite()) {
        return Err(bad(
            "/camera/image_raw_mouse_left",
            "point",
            "pixel not finite",
        ));
    }
    Ok(Input::TagAtPixel { u, v })
}

/// `/points`: the x, y, z fields of a cloud (float32 or float64, either endianness).
pub fn point_cloud_input(m: &PointCloud2) -> Result<Input, ConvertError> {
    const T: &str = "/points";
    let field = |name: &str| {
        m.fields
            .iter()
            .find(|f| f.name == name)
            .ok_or_else(|| bad(T, "fields", format!("no `{name}` field")))
    };
    let (fx, fy, fz) = (field("x")?, field("y")?, field("z")?);
    let step = m.point_step as usize;
    let n = (m.width as usize)
        .checked_mul(m.height as usize)
        .ok_or_else(|| bad(T, "width", "width × height overflows"))?;
    let row_step = m.row_step as usize;
    let rows = m.height as usize;
    let width = m.width as usize;
    let read = |offset: usize, datatype: u8| -> Option<f32> {
        match datatype {
            POINT_FIELD_FLOAT32 => {
                let b: [u8; 4] = m.data.get(offset..offset + 4)?.try_into().ok()?;
                Some(if m.is_bigendian {
                    f32::from_be_bytes(b)
                } else {
                    f32::from_le_bytes(b)
                })
            }
            POINT_FIELD_FLOAT64 => {
                let b: [u8; 8] = m.data.get(offset..offset + 8)?.try_into().ok()?;
                Some(if m.is_bigendian {
                    f64::from_be_bytes(b)
                } else {
                    f64::from_le_bytes(b)
                } as f32)
            }
            _ => None,
        }
    };
    for f in [fx, fy, fz] {
        if f.datatype != POINT_FIELD_FLOAT32 && f.datatype != POINT_FIELD_FLOAT64 {
            return Err(bad(T, "fields", format!("`{}` is not a float", f.name)));
        }
    }
    let mut points = Vec::with_capacity(n.min(1 << 20));
    for r in 0..rows {
        for c in 0..width {
            let base = r
                .checked_mul(row_step)
                .and_then(|o| o.checked_add(c.checked_mul(step)?))
                .ok_or_else(|| bad(T, "row_step", "offset overflows"))?;
            let p = (|| {
                Some([
                    read(base.checked_add(fx.offset as usize)?, fx.datatype)?,
                    read(base.checked_add(fy.offset as usize)?, fy.datatype)?,
                    read(base.checked_add(fz.offset as usize)?, fz.datatype)?,
                ])
            })()
            .ok_or_else(|| bad(T, "data", "shorter than width × height points"))?;
            points.push(p);
        }
    }
    Ok(Input::PointCloud {
        stamp: stamp_of(m.header.stamp),
        points,
    })
}

/// The image size of `/camera/camera_info`, px.
pub fn camera_size(m: &CameraInfo) -> Result<(u32, u32), ConvertError> {
    if m.width == 0 || m.height == 0 {
        return Err(bad("/camera/camera_info", "width", "zero image size"));
    }
    Ok((m.width, m.height))
}

/// COCO's class index of a person, the class the stack follows.
pub const PERSON_CLASS: u32 = 0;

/// `/detections`: one camera frame's boxes (pixel centre and size), with the image size from
/// `/camera/camera_info`. A hypothesis `class_id` of `person` or a number (COCO index) is
/// kept; the best-scoring hypothesis names the class.
pub fn detections_input(m: &Detection2DArray, image: (u32, u32)) -> Input {
    let detections = m
        .detections
        .iter()
        .filter_map(|d| {
            let best = d
                .results
                .iter()
                .max_by(|a, b| a.hypothesis.score.total_cmp(&b.hypothesis.score));
            let (class_id, score) = match best {
                Some(h) => {
                    let class = match h.hypothesis.class_id.as_str() {
                        "person" => PERSON_CLASS,
                        s => s.parse().ok()?,
                    };
                    (class, h.hypothesis.score)
                }
                None => (PERSON_CLASS, 1.0),
            };
            let (cx, cy) = (d.bbox.center.position.x, d.bbox.center.position.y);
            let (w, h) = (d.bbox.size_x, d.bbox.size_y);
            Some(Detection {
                bbox: PixelBox::new(cx - w / 2.0, cy - h / 2.0, cx + w / 2.0, cy + h / 2.0),
                score,
                class_id,
                embedding: None,
            })
        })
        .collect();
    Input::Detections(DetectionFrame {
        stamp: stamp_of(m.header.stamp),
        image_width: image.0,
        image_height: image.1,
        detections,
    })
}

/// `/tagalong/detections`: a frame with its embeddings, as the stack's detection frame.
pub fn person_detections_input(m: &PersonDetections) -> Result<Input, ConvertError> {
    if m.image_width == 0 || m.image_height == 0 {
        return Err(bad(
            "/tagalong/detections",
            "image_width",
            "zero image size",
        ));
    }
    Ok(Input::Detections(DetectionFrame {
        stamp: stamp_of(m.header.stamp),
        image_width: m.image_width,
        image_height: m.image_height,
        detections: m
            .detections
            .iter()
            .map(|d| Detection {
                bbox: PixelBox::new(d.x_min, d.y_min, d.x_max, d.y_max),
                score: d.score,
                class_id: d.class_id,
                embedding: (!d.embedding.is_empty()).then(|| d.embedding.clone()),
            })
            .collect(),
    }))
}

/// A detection frame with its embeddings as `/tagalong/detections`.
pub fn person_detections_msg(frame: &DetectionFrame) -> PersonDetections {
    PersonDetections {
        header: Header::new(time_of(frame.stamp), frames::CAMERA),
        image_width: frame.image_width,
        image_height: frame.image_height,
        detections: frame
            .detections
            .iter()
            .map(|d| PersonDetection {
                x_min: d.bbox.x_min,
                y_min: d.bbox.y_min,
                x_max: d.bbox.x_max,
                y_max: d.bbox.y_max,
                score: d.score,
                class_id: d.class_id,
                embedding: d.embedding.clone().unwrap_or_default(),
            })
            .collect(),
    }
}

/// A detection frame as `/detections` (the simulator's camera, or a test).
pub fn detections_msg(frame: &DetectionFrame) -> Detection2DArray {
    let header = Header::new(time_of(frame.stamp), frames::CAMERA);
    Detection2DArray {
        detections: frame
            .detections
            .iter()
            .enumerate()
            .map(|(i, d)| {
                let (cx, cy) = d.bbox.center();
                Detection2D {
                    header: header.clone(),
                    results: vec![ObjectHypothesisWithPose {
                        hypothesis: ObjectHypothesis {
                            class_id: d.class_id.to_string(),
                            score: d.score,
                        },
                        pose: PoseWithCovariance::default(),
                    }],
                    bbox: BoundingBox2D {
                        center: VisionPose2D {
                            position: VisionPoint2D { x: cx, y: cy },
                            theta: 0.0,
                        },
                        size_x: d.bbox.width(),
                        size_y: d.bbox.height(),
                    },
                    id: i.to_string(),
                }
            })
            .collect(),
        header,
    }
}

pub fn scan_msg(s: &LaserScan) -> LaserScanMsg {
    let n = s.ranges.len().max(1) as f64;
    LaserScanMsg {
        header: Header::new(time_of(s.stamp), frames::LASER),
        angle_min: s.angle_min as f32,
        angle_max: (s.angle_min + s.angle_increment * (n - 1.0)) as f32,
        angle_increment: s.angle_increment as f32,
        time_increment: 0.0,
        scan_time: 0.0,
        range_min: s.range_min as f32,
        range_max: s.range_max as f32,
        ranges: s.ranges.clone(),
        intensities: Vec::new(),
    }
}

pub fn odometry_msg(o: &WheelOdometry) -> Odometry {
    Odometry {
        header: Header::new(time_of(o.stamp), frames::ODOM),
        child_frame_id: frames::BASE.into(),
        pose: PoseWithCovariance {
            pose: pose_of(o.odom_from_base),
            covariance: Fixed::default(),
        },
        twist: TwistWithCovariance {
            twist: twist_msg(Twist::new(o.v, o.omega)),
            covariance: Fixed::default(),
        },
    }
}

pub fn imu_msg(i: &ImuSample) -> Imu {
    let mut orientation_covariance = Fixed::default();
    // REP 145: -1 in the first element says there is no orientation estimate.
    orientation_covariance.0[0] = -1.0;
    Imu {
        header: Header::new(time_of(i.stamp), frames::BASE),
        orientation: Quaternion::default(),
        orientation_covariance,
        angular_velocity: Vector3 {
            x: 0.0,
            y: 0.0,
            z: i.yaw_rate,
        },
        angular_velocity_covariance: Fixed::default(),
        linear_acceleration: Vector3 {
            x: i.accel_x,
            y: 0.0,
            z: 0.0,
        },
        linear_acceleration_covariance: Fixed::default(),
    }
}

pub fn twist_msg(t: Twist) -> TwistMsg {
    TwistMsg {
        linear: Vector3 {
            x: t.v,
            y: 0.0,
            z: 0.0,
        },
        angular: Vector3 {
            x: 0.0,
            y: 0.0,
            z: t.omega,
        },
    }
}

/// `/cmd_vel` as the base's command (a non-finite component stops the base).
pub fn twist_of(m: &TwistMsg) -> Twist {
    let t = Twist::new(m.linear.x, m.angular.z);
    if t.is_finite() {
        t
    } else {
        Twist::STOP
    }
}

/// The grid as `/map` (occupied 100, free 0, unknown -1, row-major from the origin cell).
pub fn grid_msg(g: &OccupancyGrid, stamp: Time) -> OccupancyGridMsg {
    OccupancyGridMsg {
        header: Header::new(stamp, frames::MAP),
        info: MapMetaData {
            map_load_time: stamp,
            resolution: g.resolution as f32,
            width: g.width as u32,
            height: g.height as u32,
            origin: pose_of(g.origin),
        },
        data: g
            .cells
            .iter()
            .map(|c| match c {
                OccupancyState::Free => 0,
                OccupancyState::Occupied => 100,
                OccupancyState::Unknown => -1,
            })
            .collect(),
    }
}

/// `/map` as a grid, with map_server's default thresholds (≥ 65 occupied, ≤ 19 free).
pub fn grid_of(m: &OccupancyGridMsg) -> Result<OccupancyGrid, ConvertError> {
    const T: &str = "/map";
    let (w, h) = (m.info.width as usize, m.info.height as usize);
    let res = f64::from(m.info.resolution);
    if !(res.is_finite() && res > 0.0) {
        return Err(bad(T, "info.resolution", "not a positive number"));
    }
    if w.checked_mul(h) != Some(m.data.len()) || w == 0 {
        return Err(bad(
            T,
            "data",
            format!("{} cells for a {w}×{h} grid", m.data.len()),
        ));
    }
    if w * h > tagalong_core::MAX_GRID_CELLS {
        return Err(bad(T, "info.width", "grid too large"));
    }
    let origin = pose2_of(&m.info.origin);
    if !origin.is_finite() {
        return Err(bad(T, "info.origin", "not finite"));
    }
    let mut g = OccupancyGrid::new(w, h, res, origin, OccupancyState::Unknown);
    for (cell, &v) in g.cells.iter_mut().zip(&m.data) {
        *cell = match v {
            v if v < 0 => OccupancyState::Unknown,
            v if v >= 65 => OccupancyState::Occupied,
            v if v <= 19 => OccupancyState::Free,
            _ => OccupancyState::Unknown,
        };
    }
    Ok(g)
}

/// Whether the stack holds the target (camera or LiDAR measure it).
pub fn holds_target(state: TargetState) -> bool {
    matches!(
        state,
        TargetState::Tracking | TargetState::LidarOnly | TargetState::Reacquired
    )
}

/// `/tagalong/target`: the target's estimate while it is held or coasting, else the point
/// the predictor pursues; None when untagged or nothing is pursued.
pub fn target_msg(r: &TickRecord) -> Option<PoseStamped> {
    let header = Header::new(time_of(r.stamp), frames::MAP);
    if let Some(e) = &r.target.estimate {
        return Some(PoseStamped {
            header,
            pose: pose_of(Pose2::from_parts(e.position, e.heading)),
        });
    }
    let p: Point2 = match &r.goal {
        PursuitGoal::Hold => return None,
        PursuitGoal::Follow { position, .. } | PursuitGoal::Point { position } => *position,
        PursuitGoal::Path { points } => points.last()?.position,
    };
    Some(PoseStamped {
        header,
        pose: pose_of(Pose2::from_parts(p, 0.0)),
    })
}

/// `/tagalong/state`: one line a person reads (target state, safety, plan outcome).
pub fn state_text(r: &TickRecord) -> String {
    let target = match (&r.target.estimate, r.target.image_track_id) {
        (Some(e), Some(id)) => format!(
            "{:?} (image track {id}) at ({:.2}, {:.2})",
            r.target.state, e.position.x, e.position.y
        ),
        (Some(e), None) => format!(
            "{:?} at ({:.2}, {:.2})",
            r.target.state, e.position.x, e.position.y
        ),
        _ => format!("{:?}", r.target.state),
    };
    let mode = r
        .prediction
        .as_ref()
        .map(|p| {
            format!(
                " predicting {:?} ({} hypotheses)",
                p.mode,
                p.hypotheses.len()
            )
        })
        .unwrap_or_default();
    format!(
        "t={:.2} target {target}{mode}; safety {:?}; plan {:?}; cmd v={:.2} m/s ω={:.2} rad/s",
        r.stamp.secs(),
        r.safety,
        r.plan.outcome,
        r.command.v,
        r.command.omega
    )
}

/// `/tf`: map → odom.
pub fn tf_msg(map_from_odom: Pose2, stamp: Time) -> TfMessage {
    TfMessage {
        transforms: vec![TransformStamped {
            header: Header::new(stamp, frames::MAP),
            child_frame_id: frames::ODOM.into(),
            transform: Transform {
                translation: Vector3 {
                    x: map_from_odom.x,
                    y: map_from_odom.y,
                    z: 0.0,
                },
                rotation: quaternion_of_yaw(map_from_odom.theta),
            },
        }],
    }
}

fn color(r: f32, g: f32, b: f32) -> ColorRgba {
    ColorRgba { r, g, b, a: 0.9 }
}

fn point3(p: Point2, z: f64) -> Point {
    Point { x: p.x, y: p.y, z }
}

/// `/tagalong/markers`: everyone tracked (cylinders with their ids), the target (red), the
/// predictor's hypotheses and the chosen trajectory (line strips). Each array starts with a
/// DELETEALL so markers of people who left disappear.
pub fn markers_msg(r: &TickRecord) -> MarkerArray {
    let header = Header::new(time_of(r.stamp), frames::MAP);
    let base = |ns: &str, id: i32, kind: i32| Marker {
        header: header.clone(),
        ns: ns.into(),
        id,
        kind,
        action: marker::ADD,
        pose: pose_of(Pose2::IDENTITY),
        scale: Vector3 {
            x: 0.05,
            y: 0.05,
            z: 0.05,
        },
        ..Default::default()
    };
    let mut markers = vec![Marker {
        action: marker::DELETEALL,
        ..base("", 0, 0)
    }];
    let target_id = r.target.estimate.as_ref().map(|e| e.id);
    for p in &r.people {
        let id = i32::try_from(p.id).unwrap_or(i32::MAX);
        let is_target = Some(p.id) == target_id;
        markers.push(Marker {
            pose: pose_of(Pose2::new(p.position.x, p.position.y, 0.0)),
            scale: Vector3 {
                x: 0.5,
                y: 0.5,
                z: 1.7,
            },
            color: if is_target {
                color(0.9, 0.1, 0.1)
            } else {
                color(0.2, 0.4, 0.9)
            },
            ..base("people", id, marker::CYLINDER)
        });
        markers.push(Marker {
            pose: pose_of(Pose2::new(p.position.x, p.position.y, 0.0)),
            scale: Vector3 {
                x: 0.0,
                y: 0.0,
                z: 0.3,
            },
            color: color(1.0, 1.0, 1.0),
            text: format!("{}", p.id),
            ..base("ids", id, marker::TEXT_VIEW_FACING)
        });
    }
    if let Some(e) = &r.target.estimate {
        markers.push(Marker {
            pose: pose_of(Pose2::from_parts(e.position, e.heading)),
            scale: Vector3 {
                x: 0.6,
                y: 0.1,
                z: 0.1,
            },
            color: color(0.9, 0.1, 0.1),
            ..base("target", 0, marker::ARROW)
        });
    }
    if let Some(pred) = &r.prediction {
        for (i, h) in pred.hypotheses.iter().enumerate() {
            markers.push(Marker {
                points: h
                    .points
                    .iter()
                    .map(|tp| point3(tp.position, 0.05))
                    .collect(),
                color: ColorRgba {
                    a: (0.3 + 0.7 * h.weight) as f32,
                    ..color(1.0, 0.6, 0.0)
                },
                ..base("hypotheses", i as i32, marker::LINE_STRIP)
            });
        }
    }
    if let Some(c) = &r.plan.chosen {
        markers.push(Marker {
            points: c
                .trajectory
                .iter()
                .map(|p| point3(p.translation(), 0.02))
                .collect(),
            color: color(0.1, 0.8, 0.2),
            ..base("trajectory", 0, marker::LINE_STRIP)
        });
    }
    MarkerArray { markers }
}

/// `/tagalong/operator`: a recorded operator input back as the stack's input.
pub fn operator_input(m: &OperatorInput) -> Result<Input, ConvertError> {
    const T: &str = "/tagalong/operator";
    let point = || {
        if m.x.is_finite() && m.y.is_finite() {
            Ok((m.x, m.y))
        } else {
            Err(bad(T, "x", "not finite"))
        }
    };
    Ok(match m.kind {
        OperatorInput::TAG_PERSON => Input::TagPerson(m.id),
        OperatorInput::TAG_IMAGE_TRACK => Input::TagImageTrack(m.id),
        OperatorInput::TAG_PIXEL => {
            let (u, v) = point()?;
            Input::TagAtPixel { u, v }
        }
        OperatorInput::TAG_MAP => {
            let (x, y) = point()?;
            Input::TagAtMap { x, y }
        }
        OperatorInput::STOP => Input::OperatorStop,
        OperatorInput::RESUME => Input::OperatorResume,
        k => return Err(bad(T, "kind", format!("unknown kind {k}"))),
    })
}

/// An operator's input as `/tagalong/operator` (None: not an operator input).
pub fn operator_msg(input: &Input, now: Time) -> Option<OperatorInput> {
    let m = |kind, id, x, y| OperatorInput {
        header: Header::new(now, frames::MAP),
        kind,
        id,
        x,
        y,
    };
    Some(match *input {
        Input::TagPerson(id) => m(OperatorInput::TAG_PERSON, id, 0.0, 0.0),
        Input::TagImageTrack(id) => m(OperatorInput::TAG_IMAGE_TRACK, id, 0.0, 0.0),
        Input::TagAtPixel { u, v } => m(OperatorInput::TAG_PIXEL, 0, u, v),
        Input::TagAtMap { x, y } => m(OperatorInput::TAG_MAP, 0, x, y),
        Input::OperatorStop => m(OperatorInput::STOP, 0, 0.0, 0.0),
        Input::OperatorResume => m(OperatorInput::RESUME, 0, 0.0, 0.0),
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_survive_the_trip_through_ros_time_and_mcap_nanos() {
        for t in [
            Time { sec: 0, nanosec: 0 },
            Time {
                sec: 12,
                nanosec: 100_000_000,
            },
            Time {
                sec: 1_700_000_000,
                nanosec: 999_999_999,
            },
        ] {
            assert_eq!(time_from_nanos(nanos_of(t)), t);
            // f64 seconds keep ~0.2 µs at Unix times: the replay never relies on this trip.
            let back = stamp_of(time_of(stamp_of(t)));
            assert!((back.secs() - stamp_of(t).secs()).abs() < 1e-6);
        }
        assert_eq!(
            time_of(Stamp(12.1)),
            Time {
                sec: 12,
                nanosec: 100_000_000
            }
        );
        assert_eq!(time_of(Stamp(f64::NAN)), Time::default());
        assert_eq!(time_of(Stamp(-1.5)).sec, -2);
    }

    #[test]
    fn a_pose_and_a_yaw_round_trip() {
        for yaw in [0.0, 1.0, -2.5, 3.1] {
            let p = Pose2::new(1.5, -2.0, yaw);
            let back = pose2_of(&pose_of(p));
            assert!((back.x - 1.5).abs() < 1e-12 && (back.theta - yaw).abs() < 1e-12);
        }
    }

    #[test]
    fn odometry_and_scan_become_the_stacks_inputs() {
        let o = WheelOdometry {
            stamp: Stamp(3.25),
            odom_from_base: Pose2::new(1.0, 2.0, 0.5),
            v: 0.3,
            omega: -0.2,
        };
        match odometry_input(&odometry_msg(&o)) {
            Input::Odometry(back) => {
                assert_eq!(back.stamp, o.stamp);
                assert_eq!((back.v, back.omega), (0.3, -0.2));
                assert!((back.odom_from_base.theta - 0.5).abs() < 1e-12);
            }
            other => panic!("{other:?}"),
        }
        let s = LaserScan {
            stamp: Stamp(1.5),
            angle_min: -1.5,
            angle_increment: 0.25,
            range_min: 0.1,
            range_max: 20.0,
            ranges: vec![1.0, f32::NAN, 2.0],
        };
        match scan_input(&scan_msg(&s)) {
            Input::Scan(back) => {
                assert_eq!(back.ranges.len(), 3);
                assert_eq!(back.angle_min, -1.5);
                assert_eq!(back.stamp, s.stamp);
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_command_maps_to_linear_x_and_angular_z_and_nan_stops() {
        let m = twist_msg(Twist::new(0.4, -0.7));
        assert_eq!((m.linear.x, m.angular.z), (0.4, -0.7));
        assert_eq!(twist_of(&m), Twist::new(0.4, -0.7));
        let mut bad = m;
        bad.linear.x = f64::NAN;
        assert_eq!(twist_of(&bad), Twist::STOP);
    }

    fn cloud(points: &[[f32; 3]], bigendian: bool) -> PointCloud2 {
        let mut data = Vec::new();
        for p in points {
            for v in p {
                data.extend_from_slice(&if bigendian {
                    v.to_be_bytes()
                } else {
                    v.to_le_bytes()
                });
            }
            data.extend_from_slice(&[0; 4]); // an intensity the stack ignores
        }
        let f = |name: &str, offset| PointField {
            name: name.into(),
            offset,
            datatype: POINT_FIELD_FLOAT32,
            count: 1,
        };
        PointCloud2 {
            header: Header::default(),
            height: 1,
            width: points.len() as u32,
            fields: vec![f("x", 0), f("y", 4), f("z", 8)],
            is_bigendian: bigendian,
            point_step: 16,
            row_step: 16 * points.len() as u32,
            data,
            is_dense: true,
        }
    }

    #[test]
    fn a_point_cloud_reads_its_xyz_fields_and_rejects_a_short_buffer() {
        let pts = [[1.0, 2.0, 0.5], [-3.0, 0.25, 1.0]];
        for be in [false, true] {
            match point_cloud_input(&cloud(&pts, be)).unwrap() {
                Input::PointCloud { points, .. } => assert_eq!(points, pts.to_vec()),
                other => panic!("{other:?}"),
            }
        }
        let mut short = cloud(&pts, false);
        short.data.truncate(20);
        assert!(point_cloud_input(&short).is_err());
        let mut no_z = cloud(&pts, false);
        no_z.fields.pop();
        assert!(point_cloud_input(&no_z).is_err());
        let mut huge = cloud(&pts, false);
        huge.width = u32::MAX;
        huge.height = u32::MAX;
        assert!(point_cloud_input(&huge).is_err());
    }

    #[test]
    fn detections_keep_their_boxes_and_classes() {
        let frame = DetectionFrame {
            stamp: Stamp(2.0),
            image_width: 640,
            image_height: 480,
            detections: vec![Detection {
                bbox: PixelBox::new(100.0, 50.0, 140.0, 250.0),
                score: 0.8,
                class_id: 0,
                embedding: None,
            }],
        };
        match detections_input(&detections_msg(&frame), (640, 480)) {
            Input::Detections(back) => assert_eq!(back, frame),
            other => panic!("{other:?}"),
        }
        let mut m = detections_msg(&frame);
        m.detections[0].results[0].hypothesis.class_id = "dog?".into();
        match detections_input(&m, (640, 480)) {
            Input::Detections(back) => assert!(back.detections.is_empty()),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn person_detections_keep_their_embeddings() {
        let frame = DetectionFrame {
            stamp: Stamp(2.5),
            image_width: 640,
            image_height: 480,
            detections: vec![Detection {
                bbox: PixelBox::new(100.0, 50.0, 140.0, 250.0),
                score: 0.8,
                class_id: 0,
                embedding: Some(vec![0.5, -0.25, 1.0]),
            }],
        };
        let m = person_detections_msg(&frame);
        let back: PersonDetections = from_cdr(&to_cdr(&m)).unwrap();
        assert_eq!(person_detections_input(&back), Ok(Input::Detections(frame)));
        let mut zero = m;
        zero.image_width = 0;
        assert!(person_detections_input(&zero).is_err());
    }

    #[test]
    fn a_grid_round_trips_through_map_and_a_bad_map_is_refused() {
        let mut g =
            OccupancyGrid::new(4, 3, 0.05, Pose2::new(-1.0, 2.0, 0.0), OccupancyState::Free);
        g.cells[5] = OccupancyState::Occupied;
        g.cells[7] = OccupancyState::Unknown;
        let back = grid_of(&grid_msg(&g, Time::default())).unwrap();
        assert_eq!(back.cells, g.cells);
        assert_eq!((back.width, back.height), (4, 3));
        let mut m = grid_msg(&g, Time::default());
        m.data.pop();
        assert!(grid_of(&m).is_err());
        let mut m = grid_msg(&g, Time::default());
        m.info.resolution = f32::NAN;
        assert!(grid_of(&m).is_err());
    }

    #[test]
    fn a_map_click_tags_at_its_point_and_other_frames_are_refused() {
        let mut m = PointStamped {
            header: Header::new(Time::default(), "map"),
            point: Point {
                x: 3.0,
                y: -1.0,
                z: 0.0,
            },
        };
        assert_eq!(
            clicked_point_input(&m),
            Ok(Input::TagAtMap { x: 3.0, y: -1.0 })
        );
        m.header.frame_id = "base_link".into();
        assert!(clicked_point_input(&m).is_err());
        m.header.frame_id = "map".into();
        m.point.x = f64::NAN;
        assert!(clicked_point_input(&m).is_err());
    }

    #[test]
    fn a_negative_track_id_is_refused() {
        assert!(tag_input(&Int32 { data: -1 }).is_err());
        assert_eq!(tag_input(&Int32 { data: 4 }), Ok(Input::TagImageTrack(4)));
    }
}
