//! The 2D LiDAR (paper §III-B: a VLP-16 downsampled to a planar scan): walls from the occupancy
//! grid, people as circles, Gaussian range noise, dropouts.

use crate::truth::{PersonTruth, RobotTruth};
use rand::Rng;
use serde::{Deserialize, Serialize};
use rand_distr::StandardNormal;
use tagalong_core::{LaserScan, OccupancyGrid, Point2, Pose2, Stamp};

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
/// `raycast` for the last few cells; people are exact ray–circle intersections.
#[derive(Debug, Clone)]
pub struct LidarSim {
    cfg: LidarConfig,
    grid: OccupancyGrid,
    /// Per cell, a lower bound (m) on the distance from any point of the cell to any occupied
    /// cell: the centre-to-centre distance field minus one cell diagonal.
    clearance: Vec<f32>,
}

/// Below this clearance (in cells) sphere tracing hands over to the exact grid traversal.
const HANDOVER_CELLS: f64 = 2.0;

impl LidarSim {
    /// Precomputes the clearance field of `grid` (one distance transform).
    pub fn new(cfg: LidarConfig, grid: &OccupancyGrid) -> Self {
        let df = grid.distance_field();
        let diag = (grid.resolution * std::f64::consts::SQRT_2) as f32;
        let clearance = df.distances.iter().map(|&d| (d - diag).max(0.0)).collect();
        Self { cfg, grid: grid.clone(), clearance }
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
        let range_max = if cfg.range_max.is_finite() { cfg.range_max.max(0.0) } else { 30.0 };
        let noise_std = nonneg(cfg.range_noise_std);
        let dropout = if cfg.dropout_prob.is_finite() { cfg.dropout_prob.clamp(0.0, 1.0) } else { 0.0 };
        let mut hits = vec![0usize; people.len()];
        let mut ranges = vec![f32::NAN; beams];
        let map_from_laser =
            robot.map_from_base * Pose2::new(cfg.mount_x, cfg.mount_y, 0.0);
        if map_from_laser.is_finite() {
            let origin = map_from_laser.translation();
            // (range, person index) of the nearest person return per beam.
            let mut person_hit: Vec<(f64, usize)> = vec![(f64::INFINITY, usize::MAX); beams];
            for (k, p) in people.iter().enumerate() {
                self.cast_person(map_from_laser, p, k, range_max, &mut person_hit);
            }
            for (i, r_out) in ranges.iter_mut().enumerate() {
                let angle = map_from_laser.theta + cfg.angle_min + i as f64 * inc;
                let dir = Point2::from_angle(angle);
                let (p_range, p_idx) = person_hit[i];
                let wall = self.trace_wall(origin, dir, angle, p_range.min(range_max));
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

    /// Distance along the ray to the first occupied cell, if within `max_range`.
    fn trace_wall(&self, origin: Point2, dir: Point2, angle: f64, max_range: f64) -> Option<f64> {
        let handover = HANDOVER_CELLS * self.grid.resolution;
        let mut t = 0.0;
        loop {
            if t > max_range {
                return None;
            }
            let p = origin + dir * t;
            match self.clearance_at(p) {
                Some(c) if c > handover => t += c,
                _ => {
                    return self.grid.raycast(p, angle, max_range - t).map(|r| t + r);
                }
            }
        }
    }

    fn clearance_at(&self, p: Point2) -> Option<f64> {
        let c = self.grid.cell_of(p)?;
        Some(self.clearance[c.iy * self.grid.width + c.ix] as f64)
    }
}

fn nonneg(x: f64) -> f64 {
    if x.is_finite() {
        x.max(0.0)
    } else {
        0.0
    }
}
