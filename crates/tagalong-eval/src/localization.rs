//! Localisation error split along and across the robot's true heading. A lag between the
//! estimate and the truth, or an estimator that under-counts distance, shows up as a
//! negative mean signed along-track error; a wall fit that leans shows up across the track.
//! Reads pairs of poses, nothing else.

use serde::{Deserialize, Serialize};
use tagalong_core::{wrap_angle, Pose2};

/// The error of `estimate` against `truth` in the truth's frame: `along` is positive when the
/// estimate is ahead of the robot along its heading, `cross` positive when it is to the
/// robot's left (m); `heading` is `estimate.θ - truth.θ`, wrapped (rad).
pub fn track_error(estimate: Pose2, truth: Pose2) -> (f64, f64, f64) {
    let (s, c) = truth.theta.sin_cos();
    let (dx, dy) = (estimate.x - truth.x, estimate.y - truth.y);
    (
        dx * c + dy * s,
        -dx * s + dy * c,
        wrap_angle(estimate.theta - truth.theta),
    )
}

/// Along-, cross-track and heading statistics of a run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct TrackErrorStats {
    /// Pose pairs scored (non-finite pairs are skipped).
    pub samples: usize,
    /// Mean signed along-track error, m (negative: the estimate trails).
    pub along_mean_m: f64,
    /// Mean absolute along-track error, m.
    pub along_abs_mean_m: f64,
    pub along_rmse_m: f64,
    /// Mean signed cross-track error, m (positive: to the robot's left).
    pub cross_mean_m: f64,
    pub cross_abs_mean_m: f64,
    pub cross_rmse_m: f64,
    /// Mean signed heading error, degrees.
    pub heading_mean_deg: f64,
    pub heading_rmse_deg: f64,
    /// Largest position error, m.
    pub position_max_m: f64,
}

/// Accumulates [`TrackErrorStats`] one `(estimate, truth)` pair at a time.
#[derive(Debug, Clone, Default)]
pub struct TrackErrorAccumulator {
    n: usize,
    sums: [f64; 8],
    max: f64,
}

impl TrackErrorAccumulator {
    pub fn push(&mut self, estimate: Pose2, truth: Pose2) {
        if !(estimate.is_finite() && truth.is_finite()) {
            return;
        }
        let (a, c, h) = track_error(estimate, truth);
        let s = &mut self.sums;
        s[0] += a;
        s[1] += a.abs();
        s[2] += a * a;
        s[3] += c;
        s[4] += c.abs();
        s[5] += c * c;
        s[6] += h;
        s[7] += h * h;
        self.max = self.max.max(a.hypot(c));
        self.n += 1;
    }

    pub fn stats(&self) -> TrackErrorStats {
        if self.n == 0 {
            return TrackErrorStats::default();
        }
        let n = self.n as f64;
        let s = self.sums.map(|v| v / n);
        TrackErrorStats {
            samples: self.n,
            along_mean_m: s[0],
            along_abs_mean_m: s[1],
            along_rmse_m: s[2].sqrt(),
            cross_mean_m: s[3],
            cross_abs_mean_m: s[4],
            cross_rmse_m: s[5].sqrt(),
            heading_mean_deg: s[6].to_degrees(),
            heading_rmse_deg: s[7].sqrt().to_degrees(),
            position_max_m: self.max,
        }
    }
}

/// The statistics of a whole run of `(estimate, truth)` pairs.
pub fn track_error_stats(pairs: impl IntoIterator<Item = (Pose2, Pose2)>) -> TrackErrorStats {
    let mut acc = TrackErrorAccumulator::default();
    for (e, t) in pairs {
        acc.push(e, t);
    }
    acc.stats()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_trailing_estimate_is_negative_along_track_whatever_the_heading() {
        for th in [0.0, 1.0, -2.5, 3.1] {
            let truth = Pose2::new(3.0, -1.0, th);
            // 0.1 m behind and 0.02 m to the left, in the truth's frame.
            let est = truth * Pose2::new(-0.1, 0.02, 0.01);
            let (a, c, h) = track_error(est, truth);
            assert!(
                (a + 0.1).abs() < 1e-12 && (c - 0.02).abs() < 1e-12,
                "{a} {c}"
            );
            assert!((h - 0.01).abs() < 1e-12);
        }
    }

    #[test]
    fn stats_separate_bias_from_noise_and_skip_non_finite_pairs() {
        let truth = Pose2::new(0.0, 0.0, 0.5);
        let pairs = [
            (truth * Pose2::new(-0.1, 0.03, 0.0), truth),
            (truth * Pose2::new(-0.3, -0.03, 0.0), truth),
            (Pose2::new(f64::NAN, 0.0, 0.0), truth),
        ];
        let s = track_error_stats(pairs);
        assert_eq!(s.samples, 2);
        assert!((s.along_mean_m + 0.2).abs() < 1e-12);
        assert!((s.along_rmse_m - (0.05f64).sqrt()).abs() < 1e-12);
        assert!(s.cross_mean_m.abs() < 1e-12 && (s.cross_abs_mean_m - 0.03).abs() < 1e-12);
        assert!((s.position_max_m - 0.3f64.hypot(0.03)).abs() < 1e-12);
        assert_eq!(track_error_stats([]), TrackErrorStats::default());
    }
}
