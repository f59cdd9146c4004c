//! The one configuration of the stack: every stage's typed parameters nested in one struct.
//! Defaults live in code (each stage's `Default`); a TOML file only overrides what it names,
//! and unknown keys are errors.

use crate::look::LookConfig;
use serde::{Deserialize, Serialize};
use tagalong_core::RobotDescription;
use tagalong_localization::{AmclConfig, OdomEkfConfig};
use tagalong_planning::{DwaConfig, SafetyConfig};
use tagalong_prediction::{PredictionConfig, PredictorKind};
use tagalong_tracking::cloud_to_scan::CloudToScanConfig;
use tagalong_tracking::perception::PerceptionConfig;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StackConfig {
    /// The robot: footprint, limits and control period (the stack ticks every
    /// `robot.control_period_s`), read by the planner and the safety supervisor. Default
    /// `RobotDescription::default()` (0.45 m, 0.4 m/s, 1.5 rad/s, 0.1 s).
    pub robot: RobotDescription,
    /// Which lost-target predictor drives the pursuit. Default `belief`.
    pub predictor: PredictorKind,
    /// Farthest distance at which the detector finds a person, m (for the predictors'
    /// visibility reasoning). Default 12.
    pub camera_range_m: f64,
    /// Initial pose uncertainty given to AMCL (σx, σy in m, σθ in rad). Default (0.1, 0.1, 0.05).
    pub initial_pose_sigma: [f64; 3],
    /// Seed of the stack's own RNG (AMCL); the simulator's seed is separate.
    pub rng_seed: u64,
    pub perception: PerceptionConfig,
    /// How a 3-D point cloud ([`crate::Input::PointCloud`]) is flattened to a planar scan.
    pub cloud: CloudToScanConfig,
    pub odometry: OdomEkfConfig,
    pub amcl: AmclConfig,
    /// The local planner, its critics and the following behaviour (`planner.follow`).
    pub planner: DwaConfig,
    pub safety: SafetyConfig,
    pub prediction: PredictionConfig,
    /// Turning to look at who might be the target while it is lost (off by default).
    pub look: LookConfig,
}

impl Default for StackConfig {
    fn default() -> Self {
        Self {
            robot: RobotDescription::default(),
            predictor: PredictorKind::Belief,
            camera_range_m: 12.0,
            initial_pose_sigma: [0.1, 0.1, 0.05],
            rng_seed: 7,
            perception: PerceptionConfig::default(),
            cloud: CloudToScanConfig::default(),
            odometry: OdomEkfConfig::default(),
            amcl: AmclConfig::default(),
            planner: DwaConfig::default(),
            safety: SafetyConfig::default(),
            prediction: PredictionConfig::default(),
            look: LookConfig::default(),
        }
    }
}

/// A configuration file could not be used.
#[derive(Debug, thiserror::Error)]
#[error("{origin}: {message}")]
pub struct ConfigError {
    pub origin: String,
    pub message: String,
}

impl StackConfig {
    /// Parse a TOML override file (`origin` names it in errors).
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ConfigError> {
        toml::from_str(text).map_err(|e| ConfigError {
            origin: origin.to_string(),
            message: e.to_string(),
        })
    }

    /// The planner's configuration with the robot description filled in.
    pub fn planner_config(&self) -> DwaConfig {
        DwaConfig {
            robot: self.robot,
            ..self.planner
        }
    }

    /// The safety supervisor's configuration with the robot description filled in.
    pub fn safety_config(&self) -> SafetyConfig {
        SafetyConfig {
            robot: self.robot,
            ..self.safety
        }
    }

    /// The full configuration as TOML (every default spelled out).
    pub fn to_toml_string(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_default()
    }
}
