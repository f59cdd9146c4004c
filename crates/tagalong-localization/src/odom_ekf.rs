//! Planar odometry EKF over wheel odometry and IMU yaw rate (paper §III, the job
//! `robot_localization`'s `ekf_node` does on the robot).
//!
//! State `[x, y, θ, v, ω]` of the base in the odom frame (m, m, rad, m/s, rad/s). Both sensors
//! measure body velocities only, so the pose is the integral of the fused velocities: smooth
//! and continuous, drifting slowly, exactly what the `odom` frame promises (REP 105). AMCL
//! corrects the drift through `map_from_odom`.
//!
//! The filter is a step function: [`OdomEkf`] holds only parameters, [`OdomBelief`] goes in and
//! out. [`OdomFusion`] is the small stateful wrapper that orders stamped messages.

use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};
use tagalong_core::{wrap_angle, ImuSample, Pose2, Stamp, WheelOdometry};

/// State dimension.
const N: usize = 5;
const IX: usize = 0;
const IY: usize = 1;
const ITH: usize = 2;
const IV: usize = 3;
const IW: usize = 4;

pub type StateVector = SVector<f64, N>;
pub type StateMatrix = SMatrix<f64, N, N>;

/// Why a measurement or message was not fused. The belief is left unchanged in every case.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum OdomError {
    /// A measured value or stamp was NaN or infinite.
    #[error("non-finite measurement")]
    NonFinite,
    /// The stamp is older than the newest one already fused (out of order, or time went back).
    #[error("stamp {stamp} s is older than the last fused stamp {last} s")]
    StaleStamp { stamp: f64, last: f64 },
    /// The innovation covariance could not be inverted (degenerate noise parameters).
    #[error("singular innovation covariance")]
    SingularInnovation,
    /// A measured velocity is finite but beyond what a ground robot can do (a corrupted
    /// message: squared, 1e300 m/s overflows the covariance to NaN).
    #[error("{quantity} {value} is beyond the plausible limit {limit}")]
    Implausible {
        quantity: &'static str,
        value: f64,
        limit: f64,
    },
}

/// Noise parameters of the odometry EKF. Process noise follows `robot_localization`'s
/// convention: a diagonal spectral density multiplied by `dt` at every prediction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OdomEkfConfig {
    /// Process noise density of x and y, m²/s. Default 0.05 (`robot_localization` default
    /// `process_noise_covariance`).
    pub process_xy: f64,
    /// Process noise density of θ, rad²/s. Default 0.06 (`robot_localization` yaw).
    pub process_theta: f64,
    /// Process noise density of v, (m/s)²/s. Default 0.025 (`robot_localization` vx).
    pub process_v: f64,
    /// Process noise density of ω, (rad/s)²/s. Default 0.02 (`robot_localization` vyaw).
    pub process_omega: f64,
    /// Wheel forward-speed noise, m/s (1σ). Default 0.05.
    pub wheel_v_sigma: f64,
    /// Wheel yaw-rate noise, rad/s (1σ). Default 0.1: a differential drive's encoder yaw rate
    /// suffers from wheel slip and track-width error, so the IMU is trusted more.
    pub wheel_omega_sigma: f64,
    /// IMU gyro yaw-rate noise, rad/s (1σ). Default 0.02.
    pub imu_yaw_rate_sigma: f64,
    /// Noise of a wheel message that reads zero speed and yaw rate (below
    /// `stationary_threshold`), m/s and rad/s (1σ): a differential drive whose wheels do not turn is not moving, whatever the gyro
    /// says (a zero-velocity update; [`OdomFusion`] also leaves the gyro out until the wheels
    /// turn again). Without it a standing robot turns at the gyro's bias, 0.1° per second
    /// and more, with AMCL's motion gate closed. Default 0.001.
    pub stationary_sigma: f64,
    /// Wheel speed (m/s) and yaw rate (rad/s) below which the wheels count as at rest (an
    /// encoder that counts no tick in a period). Default 1e-4.
    pub stationary_threshold: f64,
    /// Initial variance of every state, in the state's units squared. Default 1e-9
    /// (`robot_localization`'s `initial_estimate_covariance`): the odom frame starts exactly
    /// at the robot.
    pub initial_variance: f64,
    /// Largest plausible forward speed, m/s; a wheel message beyond it is rejected with
    /// [`OdomError::Implausible`]. Default 20.
    pub max_speed: f64,
    /// Largest plausible yaw rate, rad/s, for wheel and gyro alike. Default 20.
    pub max_yaw_rate: f64,
    /// A wheel or IMU message up to this much older than the newest fused one is fused in
    /// its place, the messages after it fused again ([`OdomFusion`]; `robot_localization`'s
    /// `smooth_lagged_data` with `history_length`), s. Two drivers' latencies differ (a gyro
    /// over SPI, the wheels over a serial link 20 ms later), so across the two streams
    /// messages arrive out of stamp order; older than this they are rejected. Default 0.25.
    #[serde(default = "default_reorder_window_s")]
    pub reorder_window_s: f64,
}

fn default_reorder_window_s() -> f64 {
    0.25
}

impl Default for OdomEkfConfig {
    fn default() -> Self {
        Self {
            process_xy: 0.05,
            process_theta: 0.06,
            process_v: 0.025,
            process_omega: 0.02,
            wheel_v_sigma: 0.05,
            wheel_omega_sigma: 0.1,
            imu_yaw_rate_sigma: 0.02,
            stationary_sigma: 0.001,
            stationary_threshold: 1e-4,
            initial_variance: 1e-9,
            max_speed: 20.0,
            max_yaw_rate: 20.0,
            reorder_window_s: default_reorder_window_s(),
        }
    }
}

/// Gaussian belief over `[x, y, θ, v, ω]` in the odom frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OdomBelief {
    /// `[x (m), y (m), θ (rad, wrapped), v (m/s), ω (rad/s)]`
    pub mean: StateVector,
    /// Covariance of `mean`, symmetric positive semi-definite.
    pub cov: StateMatrix,
}

impl OdomBelief {
    /// A robot at rest at `odom_from_base` with variance `variance` on every state.
    pub fn at_rest(odom_from_base: Pose2, variance: f64) -> Self {
        let mean = StateVector::from([
            odom_from_base.x,
            odom_from_base.y,
            odom_from_base.theta,
            0.0,
            0.0,
        ]);
        Self {
            mean,
            cov: StateMatrix::identity() * variance,
        }
    }

    /// The base pose in the odom frame.
    pub fn odom_from_base(&self) -> Pose2 {
        Pose2::new(self.mean[IX], self.mean[IY], self.mean[ITH])
    }

    /// Forward speed, m/s.
    pub fn v(&self) -> f64 {
        self.mean[IV]
    }

    /// Yaw rate, rad/s.
    pub fn omega(&self) -> f64 {
        self.mean[IW]
    }
}

/// The EKF model: parameters only; beliefs are passed in and returned.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdomEkf {
    cfg: OdomEkfConfig,
}

impl OdomEkf {
    pub fn new(cfg: OdomEkfConfig) -> Self {
        Self { cfg }
    }

    pub fn config(&self) -> &OdomEkfConfig {
        &self.cfg
    }

    /// The belief the filter starts from at `odom_from_base`.
    pub fn initial_belief(&self, odom_from_base: Pose2) -> OdomBelief {
        OdomBelief::at_rest(odom_from_base, self.cfg.initial_variance)
    }

    /// Propagate the belief `dt` seconds with the constant-velocity unicycle model, integrated
    /// at the mid-point heading (exact for straight lines, second-order on arcs). A
    /// non-positive or non-finite `dt` returns the prior.
    pub fn predict(&self, b: &OdomBelief, dt: f64) -> OdomBelief {
        if !(dt.is_finite() && dt > 0.0) {
            return *b;
        }
        let m = &b.mean;
        let (v, w) = (m[IV], m[IW]);
        let th_mid = m[ITH] + 0.5 * w * dt;
        let (s, c) = th_mid.sin_cos();
        let mut mean = *m;
        mean[IX] += v * c * dt;
        mean[IY] += v * s * dt;
        mean[ITH] = wrap_angle(m[ITH] + w * dt);

        let mut f = StateMatrix::identity();
        f[(IX, ITH)] = -v * s * dt;
        f[(IX, IV)] = c * dt;
        f[(IX, IW)] = -v * s * dt * dt * 0.5;
        f[(IY, ITH)] = v * c * dt;
        f[(IY, IV)] = s * dt;
        f[(IY, IW)] = v * c * dt * dt * 0.5;
        f[(ITH, IW)] = dt;

        let q = StateMatrix::from_diagonal(&StateVector::from([
            self.cfg.process_xy,
            self.cfg.process_xy,
            self.cfg.process_theta,
            self.cfg.process_v,
            self.cfg.process_omega,
        ])) * dt;
        let cov = symmetrize(f * b.cov * f.transpose() + q);
        debug_assert_psd(&cov);
        OdomBelief { mean, cov }
    }

    /// Fuse a wheel-encoder measurement of the body velocities `v` (m/s) and `omega` (rad/s).
    pub fn update_wheel(
        &self,
        b: &OdomBelief,
        v: f64,
        omega: f64,
    ) -> Result<OdomBelief, OdomError> {
        if !(v.is_finite() && omega.is_finite()) {
            return Err(OdomError::NonFinite);
        }
        plausible("speed (m/s)", v, self.cfg.max_speed)?;
        plausible("yaw rate (rad/s)", omega, self.cfg.max_yaw_rate)?;
        let mut h = SMatrix::<f64, 2, N>::zeros();
        h[(0, IV)] = 1.0;
        h[(1, IW)] = 1.0;
        let stationary = self.at_rest(v, omega);
        let (sv, sw) = if stationary {
            (self.cfg.stationary_sigma, self.cfg.stationary_sigma)
        } else {
            (self.cfg.wheel_v_sigma, self.cfg.wheel_omega_sigma)
        };
        let r =
            SMatrix::<f64, 2, 2>::from_diagonal(&SVector::<f64, 2>::new(sv.powi(2), sw.powi(2)));
        kalman_update(b, SVector::<f64, 2>::new(v, omega), &h, &r)
    }

    /// Fuse a gyro measurement of the yaw rate (rad/s).
    pub fn update_imu(&self, b: &OdomBelief, yaw_rate: f64) -> Result<OdomBelief, OdomError> {
        if !yaw_rate.is_finite() {
            return Err(OdomError::NonFinite);
        }
        plausible("yaw rate (rad/s)", yaw_rate, self.cfg.max_yaw_rate)?;
        let mut h = SMatrix::<f64, 1, N>::zeros();
        h[(0, IW)] = 1.0;
        let r = SMatrix::<f64, 1, 1>::new(self.cfg.imu_yaw_rate_sigma.powi(2));
        kalman_update(b, SVector::<f64, 1>::new(yaw_rate), &h, &r)
    }
}

impl OdomEkf {
    /// Whether wheel readings `v` (m/s), `omega` (rad/s) mean the base is at rest.
    pub fn at_rest(&self, v: f64, omega: f64) -> bool {
        let t = self.cfg.stationary_threshold;
        v.abs() < t && omega.abs() < t
    }
}

fn plausible(quantity: &'static str, value: f64, limit: f64) -> Result<(), OdomError> {
    if value.abs() > limit {
        return Err(OdomError::Implausible {
            quantity,
            value,
            limit,
        });
    }
    Ok(())
}

/// Linear Kalman update with a Joseph-form covariance (keeps P PSD under rounding).
fn kalman_update<const M: usize>(
    b: &OdomBelief,
    z: SVector<f64, M>,
    h: &SMatrix<f64, M, N>,
    r: &SMatrix<f64, M, M>,
) -> Result<OdomBelief, OdomError> {
    let innovation = z - h * b.mean;
    let s = h * b.cov * h.transpose() + r;
    let s_inv = s.try_inverse().ok_or(OdomError::SingularInnovation)?;
    let k = b.cov * h.transpose() * s_inv;
    let mut mean = b.mean + k * innovation;
    mean[ITH] = wrap_angle(mean[ITH]);
    if !mean.iter().all(|x| x.is_finite()) {
        return Err(OdomError::SingularInnovation);
    }
    let i_kh = StateMatrix::identity() - k * h;
    let cov = symmetrize(i_kh * b.cov * i_kh.transpose() + k * r * k.transpose());
    debug_assert_psd(&cov);
    Ok(OdomBelief { mean, cov })
}

fn symmetrize(p: StateMatrix) -> StateMatrix {
    (p + p.transpose()) * 0.5
}

fn debug_assert_psd(p: &StateMatrix) {
    debug_assert!(
        (0..N).all(|i| p[(i, i)] >= 0.0)
            && (p - p.transpose()).abs().max() <= 1e-9 * (1.0 + p.abs().max()),
        "odom covariance not symmetric PSD: {p}"
    );
}

/// Longest gap one prediction of [`OdomFusion`] spans, s (about 11.6 days). Real gaps are
/// far shorter (the stack stops on stale odometry after a fraction of a second); the bound
/// only keeps a hostile clock jump from overflowing the covariance.
pub const MAX_PREDICT_GAP_S: f64 = 1e6;

/// Orders stamped wheel and IMU messages into the EKF: predict to the message's stamp, then
/// update. A message older than the newest fused one but within
/// [`OdomEkfConfig::reorder_window_s`] of it is fused in its place and the later ones fused
/// again, so the belief is the in-order fusion's, bit for bit; older ones, and messages
/// carrying NaN, are rejected and the belief is unchanged, so a hostile stream can never
/// make the pose jump back by more than the window's re-fusion.
#[derive(Debug, Clone, PartialEq)]
pub struct OdomFusion {
    ekf: OdomEkf,
    state: FusionState,
    /// The messages fused within the reorder window, oldest first, each with the state
    /// before it.
    lag: std::collections::VecDeque<Fused>,
}

/// What [`OdomFusion`] carries from one message to the next.
#[derive(Debug, Clone, Copy, PartialEq)]
struct FusionState {
    belief: OdomBelief,
    last_stamp: Option<Stamp>,
    /// The newest wheel message read the wheels at rest.
    at_rest: bool,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum OdomMessage {
    Wheel(WheelOdometry),
    Imu(ImuSample),
}

impl OdomMessage {
    fn stamp(&self) -> Stamp {
        match self {
            OdomMessage::Wheel(m) => m.stamp,
            OdomMessage::Imu(m) => m.stamp,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Fused {
    message: OdomMessage,
    before: FusionState,
}

/// How [`OdomFusion`] took a message.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fusion {
    /// After every message fused so far.
    InOrder,
    /// In its place among the recent ones, the later ones fused again: the belief at and
    /// after `from` changed (wheel poses kept at those stamps are to be replaced,
    /// [`OdomFusion::wheel_poses_since`]).
    Refiltered { from: Stamp },
}

impl OdomFusion {
    /// Start at the odom-frame origin (the odom frame is where the robot booted).
    pub fn new(ekf: OdomEkf) -> Self {
        Self::with_initial_pose(ekf, Pose2::IDENTITY)
    }

    pub fn with_initial_pose(ekf: OdomEkf, odom_from_base: Pose2) -> Self {
        let belief = ekf.initial_belief(odom_from_base);
        Self {
            ekf,
            state: FusionState {
                belief,
                last_stamp: None,
                at_rest: false,
            },
            lag: std::collections::VecDeque::new(),
        }
    }

    /// Fuse the encoder velocities of a wheel odometry message (its integrated pose is ignored:
    /// the EKF integrates the fused velocities itself).
    pub fn push_wheel(&mut self, m: &WheelOdometry) -> Result<Fusion, OdomError> {
        self.push(OdomMessage::Wheel(*m))
    }

    /// Fuse the gyro yaw rate of an IMU sample (`accel_x` is not used). While the wheels
    /// read zero (see [`OdomEkfConfig::stationary_sigma`]) the gyro's reading is its
    /// bias, and only the time is advanced.
    pub fn push_imu(&mut self, m: &ImuSample) -> Result<Fusion, OdomError> {
        self.push(OdomMessage::Imu(*m))
    }

    fn push(&mut self, message: OdomMessage) -> Result<Fusion, OdomError> {
        let stamp = message.stamp();
        let late = matches!(self.state.last_stamp, Some(last) if stamp.is_finite() && stamp < last);
        if !late {
            let before = self.state;
            self.state = self.fused(&before, &message)?;
            self.lag.push_back(Fused { message, before });
            self.forget_old();
            return Ok(Fusion::InOrder);
        }
        // Late: fused after the kept messages of its stamp or older, the rest again, from the
        // state before the first newer one — if that state is not newer than it (the message
        // is not older than what was forgotten).
        let at = self.lag.partition_point(|f| f.message.stamp() <= stamp);
        let window = self.ekf.cfg.reorder_window_s;
        let last = self.state.last_stamp.unwrap_or(stamp);
        let resume = self
            .lag
            .get(at)
            .map(|f| f.before)
            .filter(|b| b.last_stamp.is_none_or(|s| s <= stamp));
        let Some(before) = resume.filter(|_| window > 0.0 && last.since(stamp) <= window) else {
            return Err(OdomError::StaleStamp {
                stamp: stamp.secs(),
                last: last.secs(),
            });
        };
        let mut state = self.fused(&before, &message)?;
        let mut redone = Vec::with_capacity(self.lag.len() - at + 1);
        redone.push(Fused { message, before });
        for f in self.lag.range(at..) {
            // Fused before in this order, so fused again (a failure would leave it out).
            if let Ok(next) = self.fused(&state, &f.message) {
                redone.push(Fused {
                    message: f.message,
                    before: state,
                });
                state = next;
            }
        }
        self.lag.truncate(at);
        self.lag.extend(redone);
        self.state = state;
        self.forget_old();
        Ok(Fusion::Refiltered { from: stamp })
    }

    /// `message` fused after `state` (which is left as it was).
    fn fused(&self, state: &FusionState, message: &OdomMessage) -> Result<FusionState, OdomError> {
        let prior = self.predicted_from(state, message.stamp())?;
        let mut next = *state;
        match message {
            OdomMessage::Wheel(m) => {
                next.belief = self.ekf.update_wheel(&prior, m.v, m.omega)?;
                next.at_rest = self.ekf.at_rest(m.v, m.omega);
            }
            OdomMessage::Imu(m) => {
                if state.at_rest {
                    if !m.yaw_rate.is_finite() {
                        return Err(OdomError::NonFinite);
                    }
                    next.belief = prior;
                } else {
                    next.belief = self.ekf.update_imu(&prior, m.yaw_rate)?;
                }
            }
        }
        next.last_stamp = Some(message.stamp());
        Ok(next)
    }

    /// Keep only the messages within the reorder window of the newest.
    fn forget_old(&mut self) {
        let Some(last) = self.state.last_stamp else {
            return;
        };
        let window = self.ekf.cfg.reorder_window_s;
        // NaN ages (none reach here: stamps are checked) would be forgotten too.
        let within = |age: f64| age <= window;
        while self
            .lag
            .front()
            .is_some_and(|f| !within(last.since(f.message.stamp())))
        {
            self.lag.pop_front();
        }
    }

    /// The fused pose after each wheel message stamped at or after `from` (oldest first):
    /// what a late message changed, for a history of wheel-time poses.
    pub fn wheel_poses_since(&self, from: Stamp) -> impl Iterator<Item = (Stamp, Pose2)> + '_ {
        let n = self.lag.len();
        (0..n).filter_map(move |i| match self.lag[i].message {
            OdomMessage::Wheel(m) if m.stamp >= from => {
                let after = if i + 1 < n {
                    self.lag[i + 1].before.belief
                } else {
                    self.state.belief
                };
                Some((m.stamp, after.odom_from_base()))
            }
            _ => None,
        })
    }

    fn predicted_to(&self, stamp: Stamp) -> Result<OdomBelief, OdomError> {
        self.predicted_from(&self.state, stamp)
    }

    fn predicted_from(&self, state: &FusionState, stamp: Stamp) -> Result<OdomBelief, OdomError> {
        if !stamp.is_finite() {
            return Err(OdomError::NonFinite);
        }
        match state.last_stamp {
            None => Ok(state.belief),
            Some(last) if stamp < last => Err(OdomError::StaleStamp {
                stamp: stamp.secs(),
                last: last.secs(),
            }),
            // A gap longer than MAX_PREDICT_GAP_S (a hostile stamp of 1e300 s) is predicted
            // over that bound: beyond it the covariance's dt² terms overflow to inf/NaN.
            Some(last) => Ok(self
                .ekf
                .predict(&state.belief, stamp.since(last).min(MAX_PREDICT_GAP_S))),
        }
    }

    /// The fused belief at the last fused stamp.
    pub fn belief(&self) -> &OdomBelief {
        &self.state.belief
    }

    /// The stamp of the newest fused message, if any.
    pub fn stamp(&self) -> Option<Stamp> {
        self.state.last_stamp
    }

    /// The fused, smooth base pose in the odom frame at the last fused stamp.
    pub fn odom_from_base(&self) -> Pose2 {
        self.state.belief.odom_from_base()
    }

    /// The pose extrapolated at the fused velocities to `stamp`, at most `max_s` seconds past
    /// the last fused message (a stalled odometry stream must not carry the pose away);
    /// stamps before the last fused one return the last fused pose. The stack asks for its
    /// tick time and a scan's capture time: the newest wheel message is up to one period
    /// (20 ms at 50 Hz) old, which would otherwise read as the estimate trailing the robot.
    pub fn odom_from_base_extrapolated(&self, stamp: Stamp, max_s: f64) -> Pose2 {
        match self.state.last_stamp {
            Some(last) if stamp.is_finite() && stamp > last => {
                let dt = stamp.since(last).min(max_s.max(0.0));
                self.odom_from_base_at(last.offset(dt))
            }
            _ => self.odom_from_base(),
        }
    }

    /// The pose extrapolated to `stamp` (e.g. a scan's capture time) without changing the
    /// filter; stamps before the last fused one return the last fused pose.
    pub fn odom_from_base_at(&self, stamp: Stamp) -> Pose2 {
        self.predicted_to(stamp)
            .unwrap_or(self.state.belief)
            .odom_from_base()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn predict_with_zero_dt_returns_prior() {
        let ekf = OdomEkf::new(OdomEkfConfig::default());
        let b = ekf.initial_belief(Pose2::new(1.0, 2.0, 0.3));
        assert_eq!(ekf.predict(&b, 0.0), b);
        assert_eq!(ekf.predict(&b, f64::NAN), b);
        assert_eq!(ekf.predict(&b, -1.0), b);
    }

    #[test]
    fn prediction_grows_covariance() {
        let ekf = OdomEkf::new(OdomEkfConfig::default());
        let b = ekf.initial_belief(Pose2::IDENTITY);
        let p = ekf.predict(&b, 0.1);
        assert!(p.cov.trace() > b.cov.trace());
    }

    #[test]
    fn update_shrinks_velocity_variance() {
        let ekf = OdomEkf::new(OdomEkfConfig::default());
        let b = ekf.predict(&ekf.initial_belief(Pose2::IDENTITY), 1.0);
        let u = ekf.update_wheel(&b, 0.5, 0.0).unwrap();
        assert!(u.cov[(IV, IV)] < b.cov[(IV, IV)]);
        assert!(u.v() > 0.0);
    }

    #[test]
    fn nan_measurement_is_a_typed_error() {
        let ekf = OdomEkf::new(OdomEkfConfig::default());
        let b = ekf.initial_belief(Pose2::IDENTITY);
        assert_eq!(
            ekf.update_wheel(&b, f64::NAN, 0.0),
            Err(OdomError::NonFinite)
        );
        assert_eq!(ekf.update_imu(&b, f64::INFINITY), Err(OdomError::NonFinite));
    }

    #[test]
    fn extrapolation_reaches_the_asked_stamp_but_no_further_than_its_cap() {
        let mut f = OdomFusion::new(OdomEkf::new(OdomEkfConfig::default()));
        for k in 0..200 {
            let m = WheelOdometry {
                stamp: Stamp(k as f64 * 0.02),
                odom_from_base: Pose2::IDENTITY,
                v: 1.0,
                omega: 0.0,
            };
            f.push_wheel(&m).unwrap();
        }
        let last = f.odom_from_base();
        let v = f.belief().v();
        let ahead = f.odom_from_base_extrapolated(Stamp(3.98 + 0.015), 0.1);
        assert!(
            (ahead.x - last.x - 0.015 * v).abs() < 1e-9,
            "{ahead:?} vs {last:?}"
        );
        let capped = f.odom_from_base_extrapolated(Stamp(100.0), 0.1);
        assert!((capped.x - last.x - 0.1 * v).abs() < 1e-9);
        assert_eq!(f.odom_from_base_extrapolated(Stamp(1.0), 0.1), last);
    }

    #[test]
    fn wheels_at_rest_keep_a_biased_gyro_from_turning_the_robot() {
        let mut f = OdomFusion::new(OdomEkf::new(OdomEkfConfig::default()));
        // 100 s standing still: wheels read exactly 0 at 50 Hz, the gyro 0.002 rad/s of bias
        // at 100 Hz.
        for k in 0..10_000 {
            let stamp = Stamp(k as f64 * 0.01);
            if k % 2 == 0 {
                let m = WheelOdometry {
                    stamp,
                    odom_from_base: Pose2::IDENTITY,
                    v: 0.0,
                    omega: 0.0,
                };
                f.push_wheel(&m).unwrap();
            }
            f.push_imu(&ImuSample {
                stamp,
                yaw_rate: 0.002,
                accel_x: 0.0,
            })
            .unwrap();
        }
        // The bias alone would have turned it 0.2 rad (11°).
        let th = f.odom_from_base().theta;
        assert!(th.abs() < 0.2 * 0.01, "turned {th} rad standing still");
    }

    #[test]
    fn absurd_finite_velocities_are_a_typed_error() {
        let ekf = OdomEkf::new(OdomEkfConfig::default());
        let b = ekf.initial_belief(Pose2::IDENTITY);
        assert!(matches!(
            ekf.update_wheel(&b, 1e300, 0.0),
            Err(OdomError::Implausible { value, .. }) if value == 1e300
        ));
        assert!(matches!(
            ekf.update_wheel(&b, 0.5, -1e300),
            Err(OdomError::Implausible { .. })
        ));
        assert!(matches!(
            ekf.update_imu(&b, 1e300),
            Err(OdomError::Implausible { .. })
        ));
        assert!(ekf.update_wheel(&b, 2.0, 1.0).is_ok());
    }

    #[test]
    fn config_round_trips_and_rejects_unknown_fields() {
        let cfg: OdomEkfConfig = serde_json::from_str(r#"{"wheel_v_sigma": 0.1}"#).unwrap();
        assert_eq!(cfg.wheel_v_sigma, 0.1);
        assert_eq!(
            cfg.imu_yaw_rate_sigma,
            OdomEkfConfig::default().imu_yaw_rate_sigma
        );
        assert!(serde_json::from_str::<OdomEkfConfig>(r#"{"bogus": 1}"#).is_err());
    }

    /// A 2 s drive: wheel messages at 50 Hz, IMU at 100 Hz, on distinct stamps, in stamp
    /// order.
    fn drive_messages() -> Vec<OdomMessage> {
        let mut v = Vec::new();
        for k in 0..100 {
            let t = k as f64 * 0.02 + 0.001;
            v.push(OdomMessage::Wheel(WheelOdometry {
                stamp: Stamp(t),
                odom_from_base: Pose2::IDENTITY,
                v: 0.3 + 0.001 * k as f64,
                omega: 0.2,
            }));
        }
        for k in 0..200 {
            v.push(OdomMessage::Imu(ImuSample {
                stamp: Stamp(k as f64 * 0.01 + 0.004),
                yaw_rate: 0.21 + 0.0005 * (k % 7) as f64,
                accel_x: 0.0,
            }));
        }
        v.sort_by(|a, b| a.stamp().secs().total_cmp(&b.stamp().secs()));
        v
    }

    fn fuse_all(msgs: impl IntoIterator<Item = OdomMessage>) -> (OdomFusion, usize) {
        let mut f = OdomFusion::new(OdomEkf::new(OdomEkfConfig::default()));
        let mut late = 0;
        for m in msgs {
            let r = match m {
                OdomMessage::Wheel(w) => f.push_wheel(&w),
                OdomMessage::Imu(i) => f.push_imu(&i),
            };
            late += usize::from(matches!(r.unwrap(), Fusion::Refiltered { .. }));
        }
        (f, late)
    }

    /// The wheels' driver 30 ms behind the gyro's: every wheel message arrives after IMU
    /// messages stamped later. Each is fused in its place, and the belief and the wheel-time
    /// poses are the in-order fusion's, bit for bit (they were all rejected before the
    /// reorder window).
    #[test]
    fn wheel_messages_arriving_late_are_fused_in_their_place() {
        let msgs = drive_messages();
        let (in_order, none) = fuse_all(msgs.iter().copied());
        assert_eq!(none, 0);
        let mut arrivals: Vec<(f64, OdomMessage)> = msgs
            .iter()
            .map(|m| match m {
                OdomMessage::Wheel(w) => (w.stamp.secs() + 0.03, *m),
                OdomMessage::Imu(i) => (i.stamp.secs(), *m),
            })
            .collect();
        arrivals.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (delayed, late) = fuse_all(arrivals.into_iter().map(|(_, m)| m));
        assert!(late >= 90, "{late} messages came late");
        assert_eq!(delayed.belief(), in_order.belief());
        assert_eq!(delayed.stamp(), in_order.stamp());
        let poses = |f: &OdomFusion| f.wheel_poses_since(Stamp(1.8)).collect::<Vec<_>>();
        assert_eq!(poses(&delayed), poses(&in_order));
        assert_eq!(poses(&in_order).len(), 10);
    }

    #[test]
    fn a_message_older_than_the_window_or_carrying_nan_is_rejected_and_changes_nothing() {
        let (mut f, _) = fuse_all(drive_messages());
        let before = f.clone();
        let old = WheelOdometry {
            stamp: Stamp(2.0 - 0.3),
            odom_from_base: Pose2::IDENTITY,
            v: 5.0,
            omega: 0.0,
        };
        assert!(matches!(
            f.push_wheel(&old),
            Err(OdomError::StaleStamp { .. })
        ));
        let nan = ImuSample {
            stamp: Stamp(1.95),
            yaw_rate: f64::NAN,
            accel_x: 0.0,
        };
        assert_eq!(f.push_imu(&nan), Err(OdomError::NonFinite));
        assert_eq!(f, before);
        // Within the window it is taken.
        let recent = WheelOdometry {
            stamp: Stamp(1.95),
            ..old
        };
        assert_eq!(
            f.push_wheel(&recent),
            Ok(Fusion::Refiltered { from: Stamp(1.95) })
        );
        assert!(f.belief().v() > before.belief().v());
        // With no window, late is stale as before.
        let mut none = OdomFusion::new(OdomEkf::new(OdomEkfConfig {
            reorder_window_s: 0.0,
            ..OdomEkfConfig::default()
        }));
        for m in drive_messages() {
            let _ = match m {
                OdomMessage::Wheel(w) => none.push_wheel(&w),
                OdomMessage::Imu(i) => none.push_imu(&i),
            };
        }
        assert!(matches!(
            none.push_wheel(&recent),
            Err(OdomError::StaleStamp { .. })
        ));
    }

    proptest! {
        #[test]
        fn hostile_streams_never_panic_and_keep_covariance_psd(
            msgs in proptest::collection::vec(
                (any::<bool>(), -1.0..2.0f64, prop_oneof![Just(f64::NAN), Just(f64::INFINITY), -3.0..3.0f64], -2.0..2.0f64),
                1..60)
        ) {
            let mut f = OdomFusion::new(OdomEkf::new(OdomEkfConfig::default()));
            let mut t = 0.0;
            for (wheel, dt, a, b) in msgs {
                t += dt;
                let stamp = Stamp(t);
                let _ = if wheel {
                    f.push_wheel(&WheelOdometry { stamp, odom_from_base: Pose2::IDENTITY, v: a, omega: b })
                } else {
                    f.push_imu(&ImuSample { stamp, yaw_rate: a, accel_x: b })
                };
                let p = f.belief().cov;
                prop_assert!(f.odom_from_base().is_finite());
                prop_assert!((0..N).all(|i| p[(i, i)] >= 0.0));
                prop_assert!(p.cholesky().is_some() || p.symmetric_eigenvalues().min() > -1e-9);
            }
        }
    }

    proptest! {
        /// Any arrival order in which no message is later than the window gives the in-order
        /// fusion's belief bit for bit.
        #[test]
        fn any_arrival_within_the_window_is_the_in_order_fusion(
            delays in proptest::collection::vec(0.0..0.2f64, 300)
        ) {
            let msgs = drive_messages();
            let (in_order, _) = fuse_all(msgs.iter().copied());
            let mut arrivals: Vec<(f64, OdomMessage)> = msgs
                .iter()
                .zip(&delays)
                .map(|(m, d)| (m.stamp().secs() + d, *m))
                .collect();
            arrivals.sort_by(|a, b| a.0.total_cmp(&b.0));
            let (shuffled, _) = fuse_all(arrivals.into_iter().map(|(_, m)| m));
            prop_assert_eq!(shuffled.belief(), in_order.belief());
        }
    }
}
