//! What the simulated sensors hand to the stack, as the real drivers would.

use serde::{Deserialize, Serialize};
use tagalong_core::{DetectionFrame, ImuSample, LaserScan, Stamp, WheelOdometry};
use tagalong_sim_sensors::CameraTruth;

/// A message as the stack receives it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SensorMessage {
    /// When the message reaches the stack: its stamp plus its sensor's `latency_s` (the
    /// camera's, the wheel odometry's, the IMU's; the LiDAR at its stamp).
    pub deliver_at: Stamp,
    pub payload: SensorPayload,
    /// Truth, for evaluation only (the stack must not see it): a `[[faults]]` entry was
    /// active on this sensor when the message was captured, so what it carries is not the
    /// sensor's true reading (frozen, poisoned or mis-stamped).
    #[serde(default)]
    pub faulty: bool,
}

/// What a sensor produced.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum SensorPayload {
    Scan(LaserScan),
    /// The detector's output, and the camera's ground truth. The truth rides along for
    /// evaluation only: the runtime must not hand it to the stack.
    Detections(DetectionFrame, CameraTruth),
    Odometry(WheelOdometry),
    Imu(ImuSample),
}
