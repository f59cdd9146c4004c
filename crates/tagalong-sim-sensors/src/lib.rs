//! # tagalong-sim-sensors
//!
//! Simulated sensors: each model takes the simulator's ground truth ([`truth`]) and a seeded
//! RNG and emits exactly the messages the real robot's drivers produce (`tagalong_core`'s
//! `LaserScan`, `DetectionFrame`, `WheelOdometry`, `ImuSample`). The models know nothing of the
//! estimators, the runtime or the crowd: the noise simulated here is the *true* noise, kept
//! apart from the filters' assumed noise, and no model reads a clock or a file.

pub mod appearance;
pub mod camera;
pub mod imu;
pub mod lidar;
pub mod odometry;
mod sanitize;
mod trace;
pub mod truth;
pub mod validate;

pub use appearance::{AppearanceModel, EmbeddingConfig};
pub use camera::{visible_fraction, CameraConfig, CameraSim, CameraTruth, PersonView};
pub use imu::{ImuConfig, ImuSim};
pub use lidar::{LidarConfig, LidarSim, LidarTruth};
pub use odometry::{OdometryConfig, WheelOdometer};
pub use truth::{PersonTruth, RobotTruth};
pub use validate::SensorConfigError;

use serde::{Deserialize, Serialize};

/// Every sensor model's parameters, as one TOML table (`[sensors]`) that only overrides.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SensorsConfig {
    pub lidar: LidarConfig,
    pub camera: CameraConfig,
    pub odometry: OdometryConfig,
    pub imu: ImuConfig,
}
