//! The small data types that pass between stages: tracked people (tracking → planning,
//! prediction), pursuit goals (following / prediction → planner) and the re-acquisition prior
//! (prediction → tracking). Plain data, so every stage can be tested alone.

use crate::geometry::Point2;
use crate::time::Stamp;
use serde::{Deserialize, Serialize};

/// A person as the tracker estimates them, in the map frame (the per-person EKF's state).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackedPerson {
    /// The tracker's id for this person (stable while the track lives).
    pub id: u64,
    /// Map frame, m.
    pub position: Point2,
    /// Heading of motion, rad.
    pub heading: f64,
    /// Speed along `heading`, m/s.
    pub speed: f64,
    /// Position covariance [xx, xy, yy], m².
    pub position_cov: [f64; 3],
    /// Whether a LiDAR cluster updated this track in the latest scan.
    pub measured: bool,
}

impl TrackedPerson {
    /// Velocity vector, m/s.
    pub fn velocity(&self) -> Point2 {
        Point2::from_angle(self.heading) * self.speed
    }

    /// Constant-velocity position `dt` seconds ahead.
    pub fn predict_position(&self, dt: f64) -> Point2 {
        self.position + self.velocity() * dt
    }
}

/// A point with the time at which the pursued person is expected there.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TimedPoint {
    pub stamp: Stamp,
    /// Map frame, m.
    pub position: Point2,
}

/// What the planner is asked to pursue.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum PursuitGoal {
    /// Stand still (target stopped, freezing baseline, or no goal at all).
    Hold,
    /// Follow a visible person: keep `standoff` metres behind `position` (map frame), facing
    /// them. `velocity` lets the planner lead a moving target.
    Follow {
        position: Point2,
        velocity: Point2,
        standoff: f64,
    },
    /// Drive to a point (map frame), e.g. the constant-velocity coast of a lost target.
    Point { position: Point2 },
    /// Pursue a predicted path of timed points; the planner tracks the path and aims for the
    /// point due at the current time plus its lookahead.
    Path { points: Vec<TimedPoint> },
}

/// A point with a weight and a spread, one hypothesis of where the target may be.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WeightedPoint {
    /// Map frame, m.
    pub position: Point2,
    /// Non-negative weight; the set's weights sum to 1.
    pub weight: f64,
    /// Standard deviation of the position, m.
    pub sigma: f64,
}

/// Where the lost target could be now, handed by the predictor to the tracker's
/// re-acquisition check: a mixture of isotropic Gaussians.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ReacquisitionPrior {
    pub hypotheses: Vec<WeightedPoint>,
}

impl ReacquisitionPrior {
    /// Mixture density at `p` (1/m²). Zero when there are no hypotheses.
    pub fn density(&self, p: Point2) -> f64 {
        self.hypotheses
            .iter()
            .map(|h| {
                let s2 = (h.sigma * h.sigma).max(1e-6);
                h.weight * (-(p - h.position).norm_squared() / (2.0 * s2)).exp()
                    / (std::f64::consts::TAU * s2)
            })
            .sum()
    }

    /// Mahalanobis-like distance to the nearest hypothesis, in that hypothesis' sigmas.
    pub fn nearest_sigmas(&self, p: Point2) -> Option<f64> {
        self.hypotheses
            .iter()
            .filter(|h| h.weight > 0.0)
            .map(|h| p.distance(h.position) / h.sigma.max(1e-3))
            .min_by(|a, b| a.total_cmp(b))
    }
}
