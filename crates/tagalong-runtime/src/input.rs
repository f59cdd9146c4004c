//! What goes into the stack: one typed [`Input`] per sensor message or operator command, in
//! the stack's own domain types (an adapter converts ROS messages, log records or the
//! simulator's payloads), and [`InputError`], why one was not used.

use tagalong_core::{DetectionFrame, ImuSample, LaserScan, Pose2, Stamp, WheelOdometry};
use tagalong_localization::OdomError;
use tagalong_tracking::tagging::TagError;

/// One input to the stack: a sensor message or an operator command, in the stack's own
/// domain types (an adapter converts ROS messages, log records or the simulator's payloads).
#[derive(Debug, Clone, PartialEq)]
pub enum Input {
    /// A planar LiDAR scan (base frame).
    Scan(LaserScan),
    /// A 3-D LiDAR sweep, points (x, y, z) in the laser frame, m: flattened to a planar scan
    /// by height band and angular bin (`StackConfig.cloud`, paper §III-B's VLP-16) and used
    /// as a scan.
    PointCloud { stamp: Stamp, points: Vec<[f32; 3]> },
    /// Wheel odometry.
    Odometry(WheelOdometry),
    /// A gyro/accelerometer sample.
    Imu(ImuSample),
    /// One camera frame's person detections.
    Detections(DetectionFrame),
    /// The operator tags an image track by its id (a dashboard that shows the tracks).
    TagImageTrack(u64),
    /// The operator clicks pixel (u, v): the smallest confirmed box containing it is tagged.
    TagAtPixel { u: f64, v: f64 },
    /// The operator picks a LiDAR-tracked person by its id (`TrackedPerson::id`, as a
    /// dashboard or RViz markers show them): the camera box on that person is tagged.
    TagPerson(u64),
    /// The operator clicks a map point (RViz's "Publish Point", a dashboard's map), map frame,
    /// m: the person seen by the camera nearest it within 1.5 m is tagged.
    TagAtMap { x: f64, y: f64 },
    /// The operator gives the robot's pose (RViz's "2D Pose Estimate"): AMCL restarts around
    /// it with `StackConfig.initial_pose_sigma`.
    InitialPose { map_from_base: Pose2 },
    /// The operator stops the robot (a dashboard's stop button): from the next tick the
    /// safety supervisor sends zero (`SafetyState::OperatorStop`) until [`Input::OperatorResume`].
    /// Perception, localisation and prediction keep running.
    OperatorStop,
    /// The operator releases an [`Input::OperatorStop`]; the other safety rules still apply.
    OperatorResume,
}

/// Why an input was not used. The stack's state is unchanged in every case; the count of
/// rejected inputs also appears in the next [`TickRecord`] (`rejected_inputs`).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum InputError {
    /// Non-finite or implausible stamp (beyond ±`MAX_STAMP_S`), non-finite angles, or
    /// unusable range limits.
    #[error("scan rejected: unusable header (stamp, angles or range limits)")]
    Scan,
    /// The point cloud's stamp is not finite or beyond ±`MAX_STAMP_S`.
    #[error("point cloud rejected: non-finite or implausible stamp")]
    PointCloud,
    #[error("odometry rejected: {0}")]
    Odometry(OdomError),
    #[error("IMU sample rejected: {0}")]
    Imu(OdomError),
    /// The frame's stamp is not finite or beyond ±`MAX_STAMP_S`.
    #[error("detection frame rejected: non-finite or implausible stamp")]
    Detections,
    #[error("tag failed: {0}")]
    Tag(TagError),
    /// The initial pose is not finite.
    #[error("initial pose rejected: not finite")]
    InitialPose,
}
