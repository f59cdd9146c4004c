//! The 2D LiDAR (paper §III-B: a VLP-16 downsampled to a planar scan): walls from the occupancy
//! grid, people as circles, Gaussian range noise, dropouts.

use crate::sanitize::nonneg;
use crate::trace::WallTracer;
use crate::truth::{PersonTruth, RobotTruth};
use rand::Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};
use tagalong_core::{DistanceField, LaserScan, OccupancyGrid, Point2, Pose2, Stamp};

/// Parameters of the LiDAR model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LidarConfig {
    /// Scan rate, Hz. Default 10.
    pub rate_hz: f64,
    /// Beams per 360° scan. Default 720 (0.5° increment).
    pub beams: usize,
    /// Angle of the first beam in the laser frame, rad. Default −π.
    pub angle_min: f64,
    /// Minimum valid range, m. Default 0.1.
    pub range_min: f64,
    /// Maximum range, m: no return within it reads `+inf`. Default 30.
    pub range_max: f64,
    /// Std of the Gaussian range noise, m. Default 0.01.
    pub range_noise_std: f64,
    /// Probability that a beam reads NaN (invalid). Default 0.005.
    pub dropout_prob: f64,
    /// Laser position in the base frame, forward of the base, m. Default 0.
    pub mount_x: f64,
    /// Laser position in the base frame, left of the base, m. Default 0.
    pub mount_y: f64,
}

impl Default for LidarConfig {
    fn default() -> Self {
        Self {
            rate_hz: 10.0,
            beams: 720,
            angle_min: -std::f64::consts::PI,
            range_min: 0.1,
            range_max: 30.0,
            range_noise_std: 0.01,
            dropout_prob: 0.005,
            mount_x: 0.0,
            mount_y: 0.0,
        }
    }
}

/// What the scan saw, for evaluation: how many beams returned from each person.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct LidarTruth {
    /// `(person id, beams)` for every person passed in, in input order.
    pub hits_per_person: Vec<(u32, usize)>,
}

/// The LiDAR model over one static map. Walls are found by sphere tracing over a
/// conservative clearance field (big steps through free space), then an exact Amanatides–Woo
/// traversal for the last few cells ([`crate::trace`]); people are exact ray–circle
/// intersections.
#[derive(Debug, Clone)]
pub struct LidarSim {
    cfg: LidarConfig,
    walls: WallTracer,
}

impl LidarSim {
    /// Precomputes the clearance field of `grid` (one distance transform).
    pub fn new(cfg: LidarConfig, grid: &OccupancyGrid) -> Self {
        Self::with_distance_field(cfg, grid, &grid.distance_field())
    }

    /// [`LidarSim::new`] with `grid`'s distance field already built (`grid.distance_field()`,
    /// shared with the other models of one world); a field that does not
    /// [fit](DistanceField::fits) `grid` is not used.
    pub fn with_distance_field(cfg: LidarConfig, grid: &OccupancyGrid, df: &DistanceField) -> Self {
        Self {
            cfg,
            walls: WallTracer::with_distance_field(grid, df),
        }
    }

    pub fn config(&self) -> &LidarConfig {
        &self.cfg
    }

    /// Angle between beams, rad.
    pub fn angle_increment(&self) -> f64 {
        std::f64::consts::TAU / self.cfg.beams.max(1) as f64
    }

    /// One scan taken at `stamp` from the robot's true pose. Beam `i` points at
    /// `angle_min + i·increment` in the laser frame (base frame, offset by the mount). Ranges:
    /// true range + N(0, σ); `+inf` without a return within `range_max`; NaN for a dropout or
    /// a non-finite robot pose. People with non-finite position or radius are ignored.
    pub fn scan(
        &self,
        stamp: Stamp,
        robot: &RobotTruth,
        people: &[PersonTruth],
        rng: &mut impl Rng,
    ) -> (LaserScan, LidarTruth) {
        let cfg = &self.cfg;
        let beams = cfg.beams;
        let inc = self.angle_increment();
        let range_max = if cfg.range_max.is_finite() {
            cfg.range_max.max(0.0)
        } else {
            30.0
        };
        let noise_std = nonneg(cfg.range_noise_std);
        let dropout = if cfg.dropout_prob.is_finite() {
            cfg.dropout_prob.clamp(0.0, 1.0)
        } else {
            0.0
        };
        let mut hits = vec![0usize; people.len()];
        let mut ranges = vec![f32::NAN; beams];
        let map_from_laser = robot.map_from_base * Pose2::new(cfg.mount_x, cfg.mount_y, 0.0);
        if map_from_laser.is_finite() {
            let origin = map_from_laser.translation();
            // (range, person index) of the nearest person return per beam.
            let mut person_hit: Vec<(f64, usize)> = vec![(f64::INFINITY, usize::MAX); beams];
            for (k, p) in people.iter().enumerate() {
                self.cast_person(map_from_laser, p, k, range_max, &mut person_hit);
            }
            // Beam directions in the grid frame by rotating the first one (no sin/cos per beam).
            let start = self.walls.grid_point(origin);
            let first = map_from_laser.theta + cfg.angle_min;
            let (mut dy, mut dx) = self.walls.grid_angle(first).sin_cos();
            let (si, ci) = inc.sin_cos();
            for (i, r_out) in ranges.iter_mut().enumerate() {
                let (p_range, p_idx) = person_hit[i];
                let reach = p_range.min(range_max);
                let wall = match start {
                    Some((gx, gy)) => self.walls.cast_in_grid(gx, gy, dx, dy, reach),
                    None => self.walls.cast(origin, first + i as f64 * inc, reach),
                };
                (dx, dy) = (dx * ci - dy * si, dx * si + dy * ci);
                let (range, who) = match wall {
                    Some(w) if w <= p_range => (Some(w), None),
                    _ if p_range <= range_max => (Some(p_range), Some(p_idx)),
                    _ => (None, None),
                };
                // Draw both numbers for every beam so one beam's fate never shifts another's.
                let u: f64 = rng.gen();
                let z: f64 = rng.sample(StandardNormal);
                *r_out = match range {
                    _ if u < dropout => f32::NAN,
                    Some(r) => {
                        if let Some(k) = who {
                            hits[k] += 1;
                        }
                        (r + noise_std * z).max(0.0) as f32
                    }
                    None => f32::INFINITY,
                };
            }
        }
        let scan = LaserScan {
            stamp,
            angle_min: cfg.angle_min,
            angle_increment: inc,
            range_min: cfg.range_min,
            range_max,
            ranges,
        };
        let truth = LidarTruth {
            hits_per_person: people.iter().zip(&hits).map(|(p, &h)| (p.id, h)).collect(),
        };
        (scan, truth)
    }

    /// Intersects the beams that can reach person `p` with its circle and keeps, per beam,
    /// the nearest person range.
    fn cast_person(
        &self,
        map_from_laser: Pose2,
        p: &PersonTruth,
        k: usize,
        range_max: f64,
        best: &mut [(f64, usize)],
    ) {
        let beams = best.len();
        if beams == 0 || !p.position.is_finite() || !(p.radius.is_finite() && p.radius > 0.0) {
            return;
        }
        let rel = map_from_laser.inverse() * p.position;
        let d = rel.norm();
        // Inside the body (or too far to matter): no sensible return.
        if d <= p.radius || d - p.radius > range_max {
            return;
        }
        let inc = self.angle_increment();
        let half = (p.radius / d).asin();
        let bearing = rel.angle();
        let first = ((bearing - half - self.cfg.angle_min) / inc).ceil() as i64;
        let last = ((bearing + half - self.cfg.angle_min) / inc).floor() as i64;
        for j in first..=last {
            let i = j.rem_euclid(beams as i64) as usize;
            let dir = Point2::from_angle(self.cfg.angle_min + j as f64 * inc);
            // |t·dir − rel|² = r² → t = dir·rel − √((dir·rel)² − |rel|² + r²)
            let b = dir.dot(rel);
            let disc = b * b - d * d + p.radius * p.radius;
            if disc < 0.0 || b <= 0.0 {
                continue;
            }
            let t = b - disc.sqrt();
            if t > 0.0 && t < best[i].0 {
                best[i] = (t, k);
            }
        }
    }
}
