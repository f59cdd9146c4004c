//! Ground truth of the simulated world at one instant, as the sensor models see it. None of
//! this ever reaches the stack except through a sensor model.

use serde::{Deserialize, Serialize};
use tagalong_core::{Point2, Pose2, Twist};

/// The robot's true state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RobotTruth {
    /// True pose of the base in the map frame.
    pub map_from_base: Pose2,
    /// True body velocity (forward m/s, yaw rate rad/s).
    pub twist: Twist,
}

/// One person's true state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PersonTruth {
    /// Stable ground-truth id (0-based, unique within a run).
    pub id: u32,
    /// Centre of the body in the map frame, m.
    pub position: Point2,
    /// Velocity in the map frame, m/s.
    pub velocity: Point2,
    /// Body radius as seen by the LiDAR (a cylinder at scan height), m. Typically 0.2–0.25.
    pub radius: f64,
    /// Body height, m (sets the camera box height). Typically 1.6–1.9.
    pub height: f64,
    /// The person's true appearance: a unit vector the camera's embedder observes noisily.
    pub appearance: Vec<f32>,
    /// Whether this is the tagged target.
    pub is_target: bool,
    /// Times this person has re-entered the scene: a crowd member who strays beyond the
    /// respawn radius is put back somewhere out of the robot's sight, under the same `id` (and
    /// appearance); put back more than 1 m from where they were, that is a new person to any
    /// tracker (the tracking metrics score each entry as its own trajectory). 0 at the start.
    #[serde(default)]
    pub entries: u32,
}
