//! Wheel odometry: the encoders' dead-reckoned pose. Errors are those of a differential drive:
//! per-run wheel scale errors (a common one scales distance; a left/right mismatch bends
//! straight lines) and a track-width error (scales every turn), plus wheel slip whose variance
//! grows with the distance each wheel rolls. So the drift grows with distance travelled, not
//! with time, and a still robot's odometry does not move.

use crate::sanitize::{finite_or_zero, nonneg};
use crate::truth::RobotTruth;
use rand::Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};
use tagalong_core::{Pose2, Stamp, WheelOdometry};

/// Parameters of the wheel-odometry model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OdometryConfig {
    /// Publication rate, Hz. Default 50.
    pub rate_hz: f64,
    /// Std of the wheels' common scale error (tyre radius), drawn once per run (fraction):
    /// the distance error. Default 0.01.
    pub scale_error_std: f64,
    /// Std of the right-minus-left wheel scale mismatch, drawn once per run (fraction): bends
    /// straight lines, so heading drift grows with distance. Default 0.001.
    pub wheel_mismatch_std: f64,
    /// Std of the effective track-width error, drawn once per run (fraction): scales every
    /// rotation. Default 0.02.
    pub track_width_error_std: f64,
    /// Wheel slip: std of each wheel's travelled-distance error per √(metre rolled), m/√m.
    /// Default 0.002 (2 mm after 1 m, 2 cm after 100 m, per wheel).
    pub slip_noise_std: f64,
    /// Distance between the wheels, m. Default 0.65 (paper §IV-A).
    pub track_width: f64,
    /// The driver's delivery latency: a message reaches the stack this long after its
    /// stamp, s. Default 0 (a wheel driver over a serial link: 0.01–0.03, so its messages
    /// arrive after gyro messages stamped later).
    #[serde(default)]
    pub latency_s: f64,
}

impl Default for OdometryConfig {
    fn default() -> Self {
        Self {
            rate_hz: 50.0,
            scale_error_std: 0.01,
            wheel_mismatch_std: 0.001,
            track_width_error_std: 0.02,
            slip_noise_std: 0.002,
            track_width: 0.65,
            latency_s: 0.0,
        }
    }
}

/// The wheel odometer of one run: holds the per-run errors and the integrated pose.
#[derive(Debug, Clone, PartialEq)]
pub struct WheelOdometer {
    cfg: OdometryConfig,
    /// Multiplicative scale of the left and right wheels' readings.
    scale_left: f64,
    scale_right: f64,
    /// Ratio of the true to the assumed track width: the encoders' ω is off by it.
    track_ratio: f64,
    odom_from_base: Pose2,
}

impl WheelOdometer {
    /// Draws the run's wheel scale and track-width errors; the pose starts at identity.
    pub fn new(cfg: OdometryConfig, rng: &mut impl Rng) -> Self {
        let mut draw = |std: f64| {
            let z: f64 = rng.sample(StandardNormal);
            (nonneg(std) * z).clamp(-0.5, 0.5)
        };
        let common = 1.0 + draw(cfg.scale_error_std);
        let mismatch = draw(cfg.wheel_mismatch_std);
        let track_ratio = 1.0 + draw(cfg.track_width_error_std);
        let (scale_left, scale_right) = (
            common * (1.0 - 0.5 * mismatch),
            common * (1.0 + 0.5 * mismatch),
        );
        Self {
            cfg,
            scale_left,
            scale_right,
            track_ratio,
            odom_from_base: Pose2::IDENTITY,
        }
    }

    /// The dead-reckoned pose so far.
    pub fn odom_from_base(&self) -> Pose2 {
        self.odom_from_base
    }

    /// Integrates the robot's true body twist over the last `dt` seconds through the noisy
    /// wheels and reports the message. A non-finite or negative `dt` (time going backwards)
    /// integrates nothing; a non-finite twist reads as standstill.
    pub fn measure(
        &mut self,
        stamp: Stamp,
        robot: &RobotTruth,
        dt: f64,
        rng: &mut impl Rng,
    ) -> WheelOdometry {
        let dt = if dt.is_finite() && dt > 0.0 { dt } else { 0.0 };
        let v = finite_or_zero(robot.twist.v);
        let omega = finite_or_zero(robot.twist.omega);
        let b = if self.cfg.track_width.is_finite() && self.cfg.track_width > 0.01 {
            self.cfg.track_width
        } else {
            0.65
        };
        // True wheel travel over dt (the true track width is the assumed one × track_ratio).
        let half_true = 0.5 * b * self.track_ratio;
        let (sl, sr) = ((v - omega * half_true) * dt, (v + omega * half_true) * dt);
        // What the encoders count: scaled travel plus slip ∝ √distance.
        let slip = nonneg(self.cfg.slip_noise_std);
        let z_l: f64 = rng.sample(StandardNormal);
        let z_r: f64 = rng.sample(StandardNormal);
        let ml = sl * self.scale_left + slip * sl.abs().sqrt() * z_l;
        let mr = sr * self.scale_right + slip * sr.abs().sqrt() * z_r;
        // Differential-drive kinematics with the *assumed* track width.
        let ds = 0.5 * (ml + mr);
        let dtheta = (mr - ml) / b;
        self.odom_from_base = self.odom_from_base * arc_increment(ds, dtheta);
        let (v_meas, omega_meas) = if dt > 0.0 {
            (ds / dt, dtheta / dt)
        } else {
            (0.0, 0.0)
        };
        WheelOdometry {
            stamp,
            odom_from_base: self.odom_from_base,
            v: v_meas,
            omega: omega_meas,
        }
    }
}

/// The body-frame motion of driving an arc of length `ds` while turning `dtheta`.
fn arc_increment(ds: f64, dtheta: f64) -> Pose2 {
    if dtheta.abs() < 1e-9 {
        Pose2::new(ds, 0.0, dtheta)
    } else {
        let r = ds / dtheta;
        Pose2::new(r * dtheta.sin(), r * (1.0 - dtheta.cos()), dtheta)
    }
}
