//! The paper's per-person EKF (§III-B-2), as a step function: state `[x, y, θ, v]` in the map
//! frame (m, m, rad, m/s), unicycle prediction, position-only measurements from LiDAR
//! clusters.
//!
//! Q scaling: the paper gives `Q = diag(0.05, 0.05, 0.1, 0.1)` per step. We apply
//! `Q · (Δt / Δt_ref)` with `Δt_ref = 0.1 s`, the 10 Hz scan period, so one scan period adds
//! exactly the paper's Q, any split of an interval into steps adds the same noise, and coasting
//! over a long gap grows the uncertainty linearly in time.

use nalgebra::{Matrix2, Matrix2x4, Matrix4, Vector2, Vector4};
use serde::{Deserialize, Serialize};
use tagalong_core::{wrap_angle, Point2, Stamp};
use thiserror::Error;

/// Errors of the EKF update.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum EkfError {
    #[error("measurement is not finite")]
    NonFiniteMeasurement,
    #[error("innovation covariance is not invertible")]
    SingularInnovation,
}

/// EKF parameters (paper §III-B-2 unless noted).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PersonEkfConfig {
    /// Initial covariance diagonal `[x m², y m², θ rad², v (m/s)²]`. Default 0.1·I.
    pub p0_diag: [f64; 4],
    /// Process noise per `dt_ref`, same units. Default (0.05, 0.05, 0.1, 0.1).
    pub q_diag: [f64; 4],
    /// Period the paper's Q refers to, s. Default 0.1 (10 Hz scans).
    pub dt_ref: f64,
    /// Measurement noise `[x m², y m²]`. Default (0.1, 0.1).
    pub r_diag: [f64; 2],
    /// Reset to the camera projection when the prediction is farther than this, m. Default 1.0.
    pub reset_distance: f64,
    /// Covariance diagonal after such a reset. Default (0.5, 0.5, π², 0.5).
    pub reset_cov_diag: [f64; 4],
    /// Prune a track after this long without a LiDAR update, s. Default 5.0.
    pub prune_after: f64,
    /// Cap on the speed inferred from the first two measurements, m/s. Default 2.5 (ours).
    pub max_init_speed: f64,
}

impl Default for PersonEkfConfig {
    fn default() -> Self {
        Self {
            p0_diag: [0.1; 4],
            q_diag: [0.05, 0.05, 0.1, 0.1],
            dt_ref: 0.1,
            r_diag: [0.1, 0.1],
            reset_distance: 1.0,
            reset_cov_diag: [0.5, 0.5, std::f64::consts::PI.powi(2), 0.5],
            prune_after: 5.0,
            max_init_speed: 2.5,
        }
    }
}

/// Gaussian belief over `[x, y, θ, v]`.
#[derive(Debug, Clone, PartialEq)]
pub struct PersonBelief {
    pub mean: Vector4<f64>,
    pub cov: Matrix4<f64>,
}

impl PersonBelief {
    pub fn position(&self) -> Point2 {
        Point2::new(self.mean[0], self.mean[1])
    }

    pub fn heading(&self) -> f64 {
        self.mean[2]
    }

    pub fn speed(&self) -> f64 {
        self.mean[3]
    }

    /// Position covariance `[xx, xy, yy]`, m².
    pub fn position_cov(&self) -> [f64; 3] {
        [self.cov[(0, 0)], self.cov[(0, 1)], self.cov[(1, 1)]]
    }

    /// Whether the covariance is symmetric and positive semi-definite (within tolerance).
    pub fn cov_is_valid(&self) -> bool {
        let c = &self.cov;
        let sym = (c - c.transpose()).abs().max() <= 1e-9 * (1.0 + c.abs().max());
        sym && c.iter().all(|x| x.is_finite())
            && c.symmetric_eigenvalues()
                .iter()
                .all(|&l| l >= -1e-9 * (1.0 + c.abs().max()))
    }
}

/// The filter: parameters only; beliefs go in and come out.
#[derive(Debug, Clone, PartialEq)]
pub struct PersonEkf {
    pub params: PersonEkfConfig,
}

fn symmetrize(m: Matrix4<f64>) -> Matrix4<f64> {
    0.5 * (m + m.transpose())
}

impl PersonEkf {
    pub fn new(params: PersonEkfConfig) -> Self {
        Self { params }
    }

    /// A newborn track at `z`: heading 0, speed 0, `P0`.
    pub fn init(&self, z: Point2) -> PersonBelief {
        PersonBelief {
            mean: Vector4::new(z.x, z.y, 0.0, 0.0),
            cov: Matrix4::from_diagonal(&Vector4::from(self.params.p0_diag)),
        }
    }

    /// The second measurement of a track: heading and speed from the displacement
    /// `first → second` over `dt` s (speed capped), covariance `P0` (paper: "moderate
    /// confidence").
    pub fn init_from_two(&self, first: Point2, second: Point2, dt: f64) -> PersonBelief {
        let mut b = self.init(second);
        let d = second - first;
        if dt.is_finite() && dt > 1e-3 && d.is_finite() {
            b.mean[2] = d.angle();
            b.mean[3] = (d.norm() / dt).min(self.params.max_init_speed);
        }
        b
    }

    /// Unicycle prediction over `dt` s: `x += v cosθ Δt, y += v sinθ Δt`, `P = F P Fᵀ +
    /// Q·Δt/Δt_ref`. A non-positive or non-finite `dt` returns the belief unchanged.
    pub fn predict(&self, b: &PersonBelief, dt: f64) -> PersonBelief {
        if !(dt.is_finite() && dt > 0.0) {
            return b.clone();
        }
        let (x, y, th, v) = (b.mean[0], b.mean[1], b.mean[2], b.mean[3]);
        let (s, c) = th.sin_cos();
        let mean = Vector4::new(x + v * c * dt, y + v * s * dt, th, v);
        let f = Matrix4::new(
            1.0,
            0.0,
            -v * s * dt,
            c * dt,
            0.0,
            1.0,
            v * c * dt,
            s * dt,
            0.0,
            0.0,
            1.0,
            0.0,
            0.0,
            0.0,
            0.0,
            1.0,
        );
        let q =
            Matrix4::from_diagonal(&Vector4::from(self.params.q_diag)) * (dt / self.params.dt_ref);
        let cov = symmetrize(f * b.cov * f.transpose() + q);
        let out = PersonBelief { mean, cov };
        debug_assert!(
            out.cov_is_valid(),
            "predict broke the covariance: {:?}",
            out.cov
        );
        out
    }

    /// `H P Hᵀ + R` for the position measurement.
    pub fn innovation_cov(&self, b: &PersonBelief) -> Matrix2<f64> {
        b.cov.fixed_view::<2, 2>(0, 0).into_owned()
            + Matrix2::from_diagonal(&Vector2::from(self.params.r_diag))
    }

    /// Squared Mahalanobis distance of a position measurement (∞ when not computable).
    pub fn mahalanobis2(&self, b: &PersonBelief, z: Point2) -> f64 {
        let s = self.innovation_cov(b);
        let d = Vector2::new(z.x - b.mean[0], z.y - b.mean[1]);
        match s.try_inverse() {
            Some(si) if d.iter().all(|x| x.is_finite()) => (d.transpose() * si * d)[0],
            _ => f64::INFINITY,
        }
    }

    /// Position update (Joseph form, symmetrised). A negative speed is folded into the
    /// heading (`θ + π`, `|v|`) so the state stays a unicycle.
    pub fn update(&self, b: &PersonBelief, z: Point2) -> Result<PersonBelief, EkfError> {
        if !z.is_finite() {
            return Err(EkfError::NonFiniteMeasurement);
        }
        let h = Matrix2x4::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0);
        let r = Matrix2::from_diagonal(&Vector2::from(self.params.r_diag));
        let s = self.innovation_cov(b);
        let si = s.try_inverse().ok_or(EkfError::SingularInnovation)?;
        let k = b.cov * h.transpose() * si;
        let y = Vector2::new(z.x - b.mean[0], z.y - b.mean[1]);
        let mut mean = b.mean + k * y;
        let ikh = Matrix4::identity() - k * h;
        let mut cov = symmetrize(ikh * b.cov * ikh.transpose() + k * r * k.transpose());
        if mean[3] < 0.0 {
            mean[3] = -mean[3];
            mean[2] += std::f64::consts::PI;
            let j = Matrix4::from_diagonal(&Vector4::new(1.0, 1.0, 1.0, -1.0));
            cov = j * cov * j;
        }
        mean[2] = wrap_angle(mean[2]);
        if mean.iter().any(|x| !x.is_finite()) || cov.iter().any(|x| !x.is_finite()) {
            return Err(EkfError::SingularInnovation);
        }
        let out = PersonBelief { mean, cov };
        debug_assert!(
            out.cov_is_valid(),
            "update broke the covariance: {:?}",
            out.cov
        );
        Ok(out)
    }

    /// The 1 m rule: if the camera's projection is farther than `reset_distance` from the
    /// prediction, the belief restarts there with the inflated covariance (heading and speed
    /// kept). `None` when no reset is due (or the projection is not finite).
    pub fn reset_if_drifted(&self, b: &PersonBelief, camera: Point2) -> Option<PersonBelief> {
        if !camera.is_finite() || b.position().distance(camera) <= self.params.reset_distance {
            return None;
        }
        let mean = Vector4::new(camera.x, camera.y, b.mean[2], b.mean[3]);
        Some(PersonBelief {
            mean,
            cov: Matrix4::from_diagonal(&Vector4::from(self.params.reset_cov_diag)),
        })
    }

    /// Whether a track last updated by LiDAR at `last_lidar` is pruned at `now` (at exactly
    /// `prune_after` seconds it is).
    pub fn is_pruned(&self, last_lidar: Stamp, now: Stamp) -> bool {
        now.since(last_lidar) >= self.params.prune_after
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    fn ekf() -> PersonEkf {
        PersonEkf::new(PersonEkfConfig::default())
    }

    #[test]
    fn coasting_grows_covariance() {
        let f = ekf();
        let mut b = f.init_from_two(Point2::new(0.0, 0.0), Point2::new(0.1, 0.0), 0.1);
        let mut last = b.cov.trace();
        for _ in 0..50 {
            b = f.predict(&b, 0.1);
            assert!(b.cov.trace() > last);
            last = b.cov.trace();
        }
        // Linear in time: the position variance added by Q alone over 5 s is 0.05·50 = 2.5 m².
        assert!(b.cov[(0, 0)] > 2.5);
    }

    #[test]
    fn q_scaling_is_independent_of_the_step_split() {
        let f = ekf();
        let b = PersonBelief {
            mean: Vector4::new(0.0, 0.0, 0.0, 0.0),
            cov: Matrix4::identity() * 0.1,
        };
        let once = f.predict(&b, 1.0);
        let mut many = b.clone();
        for _ in 0..10 {
            many = f.predict(&many, 0.1);
        }
        // With v = 0 the Jacobian has no position/velocity coupling beyond `c dt`, so compare
        // the heading and speed variances, which only accumulate Q.
        assert!((once.cov[(2, 2)] - many.cov[(2, 2)]).abs() < 1e-12);
        assert!((once.cov[(2, 2)] - (0.1 + 0.1 * 10.0)).abs() < 1e-12);
    }

    #[test]
    fn reset_fires_exactly_past_one_metre() {
        let f = ekf();
        let b = f.init(Point2::new(0.0, 0.0));
        assert!(f.reset_if_drifted(&b, Point2::new(0.99, 0.0)).is_none());
        assert!(f.reset_if_drifted(&b, Point2::new(1.0, 0.0)).is_none());
        let r = f
            .reset_if_drifted(&b, Point2::new(1.0 + 1e-9, 0.0))
            .unwrap();
        assert_eq!(r.position(), Point2::new(1.0 + 1e-9, 0.0));
        assert_eq!(r.cov[(2, 2)], std::f64::consts::PI.powi(2));
    }

    #[test]
    fn prune_at_five_seconds_exactly() {
        let f = ekf();
        assert!(!f.is_pruned(Stamp(100.0), Stamp(104.999)));
        assert!(f.is_pruned(Stamp(100.0), Stamp(105.0)));
    }

    #[test]
    fn non_finite_measurement_is_rejected() {
        let f = ekf();
        let b = f.init(Point2::new(0.0, 0.0));
        assert_eq!(
            f.update(&b, Point2::new(f64::NAN, 0.0)),
            Err(EkfError::NonFiniteMeasurement)
        );
        assert_eq!(
            f.update(&b, Point2::new(0.0, f64::INFINITY)),
            Err(EkfError::NonFiniteMeasurement)
        );
    }

    /// A walker at 1 m/s along x, measured at 10 Hz with noise of the filter's own R (σ =
    /// √0.1 = 0.32 m per axis). Bound derived from the position sub-filter alone: with
    /// q = 0.05 and r = 0.1 per step the steady-state prior variance solves
    /// P⁻² − qP⁻ − qr = 0 → P⁻ = 0.1, posterior P⁺ = P⁻r/(P⁻+r) = 0.05 m² per axis, i.e. a 2D
    /// RMS of √0.1 = 0.316 m; the true walker has no position noise, so the filter must do at
    /// least that well. Measured over 20 seeds × 60 s: 0.287 m (raw measurements 0.447 m).
    #[test]
    fn straight_walker_is_tracked_with_steady_state_error() {
        let f = ekf();
        let noise = Normal::new(0.0, 0.1f64.sqrt()).unwrap();
        let (mut se, mut raw_se, mut n, mut speed_err) = (0.0, 0.0, 0usize, 0.0);
        for seed in 0..20 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let truth = |t: f64| Point2::new(t, 2.0);
            let z = |t: f64, rng: &mut ChaCha8Rng| {
                truth(t) + Point2::new(noise.sample(rng), noise.sample(rng))
            };
            let z0 = z(0.0, &mut rng);
            let z1 = z(0.1, &mut rng);
            let mut b = f.init_from_two(z0, z1, 0.1);
            for k in 2..600 {
                let t = k as f64 * 0.1;
                b = f.predict(&b, 0.1);
                let zk = z(t, &mut rng);
                b = f.update(&b, zk).unwrap();
                if k >= 100 {
                    se += b.position().distance(truth(t)).powi(2);
                    raw_se += zk.distance(truth(t)).powi(2);
                    speed_err += (b.speed() - 1.0).abs();
                    n += 1;
                }
            }
        }
        let rms = (se / n as f64).sqrt();
        let raw = (raw_se / n as f64).sqrt();
        println!(
            "steady-state rms {rms:.3} m, raw {raw:.3} m, mean |v err| {:.3}",
            speed_err / n as f64
        );
        assert!(rms < 0.1f64.sqrt(), "rms {rms}");
        assert!(rms < 0.7 * raw);
    }

    proptest! {
        #[test]
        fn covariance_stays_symmetric_psd_over_long_random_runs(seed in any::<u64>()) {
            let f = ekf();
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let u = rand_distr::Uniform::new(0.0, 1.0);
            let mut b = f.init(Point2::new(0.0, 0.0));
            for _ in 0..300 {
                let dt = u.sample(&mut rng) * 0.5;
                b = f.predict(&b, dt);
                if u.sample(&mut rng) < 0.7 {
                    let z = b.position() + Point2::new(u.sample(&mut rng) * 2.0 - 1.0, u.sample(&mut rng) * 2.0 - 1.0);
                    b = f.update(&b, z).unwrap();
                }
                prop_assert!(b.cov_is_valid(), "{:?}", b.cov);
                prop_assert!(b.mean.iter().all(|x| x.is_finite()));
            }
        }
    }
}
