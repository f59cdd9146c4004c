//! The IMU (paper §IV-A: an Xsens MTi) reduced to its gyro z axis and forward accelerometer.
//! The gyro has a per-run turn-on bias, a bias random walk and white noise, so a still robot
//! reads a non-zero mean yaw rate that the estimator must not integrate blindly.

use crate::sanitize::{finite_or_zero, nonneg};
use crate::truth::RobotTruth;
use rand::Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};
use tagalong_core::{ImuSample, Stamp};

/// Parameters of the IMU model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImuConfig {
    /// Sample rate, Hz. Default 100.
    pub rate_hz: f64,
    /// Gyro white noise per sample, rad/s. Default 0.003.
    pub gyro_noise_std: f64,
    /// Std of the gyro's turn-on bias, drawn once per run, rad/s. Default 0.002.
    pub bias_std: f64,
    /// Gyro bias random walk, rad/s/√s. Default 1e-4.
    pub bias_walk: f64,
    /// Accelerometer white noise per sample, m/s². Default 0.05.
    pub accel_noise_std: f64,
    /// The driver's delivery latency: a sample reaches the stack this long after its
    /// stamp, s. Default 0.
    #[serde(default)]
    pub latency_s: f64,
}

impl Default for ImuConfig {
    fn default() -> Self {
        Self {
            rate_hz: 100.0,
            gyro_noise_std: 0.003,
            bias_std: 0.002,
            bias_walk: 1e-4,
            accel_noise_std: 0.05,
            latency_s: 0.0,
        }
    }
}

/// The IMU of one run: holds its current gyro bias and the last forward speed (for the
/// accelerometer's finite difference).
#[derive(Debug, Clone, PartialEq)]
pub struct ImuSim {
    cfg: ImuConfig,
    bias: f64,
    last_v: Option<f64>,
}

impl ImuSim {
    /// Draws the run's turn-on gyro bias.
    pub fn new(cfg: ImuConfig, rng: &mut impl Rng) -> Self {
        let z: f64 = rng.sample(StandardNormal);
        let bias = nonneg(cfg.bias_std) * z;
        Self {
            cfg,
            bias,
            last_v: None,
        }
    }

    /// The current true gyro bias, rad/s (ground truth for tests and evaluation).
    pub fn gyro_bias(&self) -> f64 {
        self.bias
    }

    /// One sample, `dt` seconds after the previous one: walks the bias, then reads the true
    /// yaw rate plus bias and noise, and the forward acceleration as the finite difference of
    /// the true speed plus noise. A non-finite or non-positive `dt` walks nothing and reads
    /// zero acceleration; a non-finite twist reads as standstill.
    pub fn measure(
        &mut self,
        stamp: Stamp,
        robot: &RobotTruth,
        dt: f64,
        rng: &mut impl Rng,
    ) -> ImuSample {
        let dt = if dt.is_finite() && dt > 0.0 { dt } else { 0.0 };
        let v = finite_or_zero(robot.twist.v);
        let omega = finite_or_zero(robot.twist.omega);
        let z_walk: f64 = rng.sample(StandardNormal);
        let z_gyro: f64 = rng.sample(StandardNormal);
        let z_acc: f64 = rng.sample(StandardNormal);
        self.bias += nonneg(self.cfg.bias_walk) * dt.sqrt() * z_walk;
        let yaw_rate = omega + self.bias + nonneg(self.cfg.gyro_noise_std) * z_gyro;
        let accel_true = match self.last_v {
            Some(v0) if dt > 0.0 => (v - v0) / dt,
            _ => 0.0,
        };
        self.last_v = Some(v);
        let accel_x = accel_true + nonneg(self.cfg.accel_noise_std) * z_acc;
        ImuSample {
            stamp,
            yaw_rate,
            accel_x,
        }
    }
}
