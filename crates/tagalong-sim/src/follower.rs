//! An oracle driver that follows the target with perfect knowledge of the truth: a baseline
//! for tests, benchmarks and "how good could it be" runs. It is not the paper's planner.

use crate::simulator::TruthFrame;
use crate::walls::WallField;
use std::collections::VecDeque;
use std::sync::Arc;
use tagalong_core::{DistanceField, OccupancyGrid, Point2, Twist, VelocityLimits};

/// Pure pursuit along the target's true trail (breadcrumbs pushed away from walls so the
/// footprint fits), slowing to keep `gap_m` of trail between robot and target.
#[derive(Debug, Clone)]
pub struct TruthFollower {
    field: WallField,
    trail: VecDeque<Point2>,
    limits: VelocityLimits,
    /// Trail distance to keep behind the target, m. Default 1.8.
    pub gap_m: f64,
    /// Pure-pursuit look-ahead along the trail, m. Default 0.6.
    pub lookahead_m: f64,
    /// Breadcrumbs are kept at least this far from walls, m. Default 0.55.
    pub wall_margin_m: f64,
}

impl TruthFollower {
    pub fn new(grid: &OccupancyGrid, limits: VelocityLimits) -> Self {
        Self::with_distance_field(grid, limits, Arc::new(grid.distance_field()))
    }

    /// [`TruthFollower::new`] with `grid`'s distance field already built (the one the
    /// simulator of the same world reads); a field that does not
    /// [fit](DistanceField::fits) `grid` is not used.
    pub fn with_distance_field(
        grid: &OccupancyGrid,
        limits: VelocityLimits,
        field: Arc<DistanceField>,
    ) -> Self {
        Self {
            field: WallField::new(grid, field),
            trail: VecDeque::new(),
            limits,
            gap_m: 1.8,
            lookahead_m: 0.6,
            wall_margin_m: 0.55,
        }
    }

    /// The command for this truth frame.
    pub fn command(&mut self, truth: &TruthFrame) -> Twist {
        let Some(target) = truth.target() else {
            return Twist::STOP;
        };
        let mut crumb = target.position;
        for _ in 0..3 {
            let d = self.field.distance(crumb);
            if d >= self.wall_margin_m {
                break;
            }
            crumb = crumb + self.field.away_from_walls(crumb) * (self.wall_margin_m - d);
        }
        if self.trail.back().is_none_or(|&b| b.distance(crumb) > 0.1) {
            self.trail.push_back(crumb);
        }
        let pose = truth.robot.map_from_base;
        let here = pose.translation();
        // Drop crumbs the robot has reached (keep the nearest as the trail's start).
        while self.trail.len() > 1 && self.trail[0].distance(here) < 0.35 {
            self.trail.pop_front();
        }
        if self.trail.len() > 400 {
            let nearest = (0..self.trail.len())
                .min_by(|&a, &b| {
                    self.trail[a]
                        .distance(here)
                        .total_cmp(&self.trail[b].distance(here))
                })
                .unwrap_or(0);
            self.trail.drain(..nearest);
        }
        let remaining: f64 = here.distance(self.trail[0])
            + self
                .trail
                .iter()
                .zip(self.trail.iter().skip(1))
                .map(|(a, b)| a.distance(*b))
                .sum::<f64>();
        let mut goal = *self.trail.back().unwrap_or(&crumb);
        let mut acc = here.distance(self.trail[0]);
        if acc >= self.lookahead_m {
            goal = self.trail[0];
        } else {
            for (a, b) in self.trail.iter().zip(self.trail.iter().skip(1)) {
                let seg = a.distance(*b);
                if acc + seg >= self.lookahead_m {
                    goal = a.lerp(*b, (self.lookahead_m - acc) / seg.max(1e-9));
                    break;
                }
                acc += seg;
            }
        }
        let rel = pose.inverse() * goal;
        let bearing = rel.y.atan2(rel.x);
        let omega = (2.0 * bearing).clamp(-self.limits.omega_max, self.limits.omega_max);
        let slack = remaining - self.gap_m;
        let mut v = (0.8 * slack).clamp(0.0, self.limits.v_max);
        if bearing.abs() > 0.8 {
            v = 0.0;
        } else {
            v *= (1.0 - bearing.abs() / 0.8).max(0.0);
        }
        // Slow down in tight spots so a brush with a wall does not stop the run.
        let clearance = self.field.distance(here) - 0.45;
        if clearance < 0.1 {
            v = v.min(0.1);
        }
        self.limits.clamp(Twist::new(v, omega))
    }
}
