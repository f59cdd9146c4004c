//! What the robot can see: the static line of sight behind the occlusion rule (§III-D), and
//! the stricter "seen clearly and empty" test behind the belief's negative information
//! (camera FOV and range, a scan beam reaching past the point, nobody tracked near it).

use crate::config::{BeliefConfig, LaneSearchConfig, OcclusionConfig};
use crate::predictor::Observation;
use crate::seg::Seg;
use tagalong_core::{wrap_angle, LaserScan, OccupancyGrid, Point2, Pose2, TopoMap, TrackedPerson};

/// The camera's position in the map and how far it finds people.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sight {
    /// Camera centre, map frame, m.
    pub eye: Point2,
    /// m
    pub range: f64,
}

impl Sight {
    /// `None` when the pose or the range is not usable.
    pub fn from_observation(obs: &Observation) -> Option<Sight> {
        let map_from_camera = obs.map_from_base * obs.camera.base_from_camera_planar();
        let eye = map_from_camera.translation();
        (eye.is_finite() && obs.camera_range_m.is_finite() && obs.camera_range_m > 0.0).then_some(
            Sight {
                eye,
                range: obs.camera_range_m,
            },
        )
    }

    /// Within range and with no wall of the static map in between. The robot can turn, so
    /// the camera's FOV does not limit this.
    pub fn sees(&self, grid: &OccupancyGrid, p: Point2) -> bool {
        p.is_finite() && self.eye.distance(p) <= self.range && grid.line_of_sight(self.eye, p)
    }
}

/// The occlusion rule's test: whether the first `check_length_m` of `seg` after its start
/// node lie in the robot's clear line of sight (at least `visible_fraction` of its points).
pub fn continuation_in_sight(
    map: &TopoMap,
    grid: &OccupancyGrid,
    sight: &Sight,
    seg: Seg,
    occlusion: &OcclusionConfig,
    lanes: &LaneSearchConfig,
) -> bool {
    let (a, b) = seg.line(map);
    let len = a.distance(b);
    let check = len.min(occlusion.check_length_m.max(0.0));
    let spacing = lanes.point_spacing_m.max(0.05);
    let n = ((check / spacing).ceil() as usize).clamp(1, 400);
    let seen = (0..=n)
        .filter(|&k| sight.sees(grid, a.lerp(b, (k as f64 * check / n as f64) / len)))
        .count();
    seen as f64 >= occlusion.visible_fraction * (n + 1) as f64
}

/// The negative-information test of one observation.
#[derive(Debug, Clone)]
pub struct EmptinessTest<'a> {
    camera_from_map: Pose2,
    base_from_map: Pose2,
    eye: Point2,
    /// The LiDAR's position (the base's origin: the scan is in the base frame), map frame.
    lidar: Point2,
    half_fov: f64,
    range: f64,
    min_range: f64,
    lidar_range: f64,
    scan: &'a LaserScan,
    people: &'a [TrackedPerson],
    grid: &'a OccupancyGrid,
    gate: f64,
}

impl<'a> EmptinessTest<'a> {
    /// `None` when nothing can be concluded from this observation: no scan or a scan with a
    /// broken header, a non-finite pose or camera range.
    pub fn new(obs: &Observation<'a>, grid: &'a OccupancyGrid, cfg: &BeliefConfig) -> Option<Self> {
        let scan = obs
            .scan
            .filter(|s| s.header_is_sane() && !s.ranges.is_empty())?;
        let map_from_camera = obs.map_from_base * obs.camera.base_from_camera_planar();
        let half_fov = 0.5 * obs.camera.hfov() - cfg.fov_margin_deg.to_radians();
        let ok = obs.map_from_base.is_finite()
            && map_from_camera.is_finite()
            && obs.camera_range_m.is_finite()
            && obs.camera_range_m > 0.0
            && half_fov.is_finite()
            && half_fov > 0.0;
        ok.then(|| EmptinessTest {
            camera_from_map: map_from_camera.inverse(),
            base_from_map: obs.map_from_base.inverse(),
            eye: map_from_camera.translation(),
            lidar: obs.map_from_base.translation(),
            half_fov,
            range: obs.camera_range_m,
            min_range: cfg.min_view_distance_m,
            lidar_range: cfg.lidar_range_m,
            scan,
            people: obs.people,
            grid,
            gate: cfg.person_gate_m,
        })
    }

    /// Whether the robot sees `p` clearly and nobody is there: inside the camera's FOV and
    /// range (or, with `lidar_range_m`, within that distance of the LiDAR at any bearing),
    /// the scan beams toward it reach past it, no wall in between, and no tracked person
    /// within the gate. Points it cannot see are never "empty".
    pub fn seen_empty(&self, p: Point2) -> bool {
        if !p.is_finite() {
            return false;
        }
        let q = self.camera_from_map * p;
        let d = q.norm();
        let in_camera = d >= self.min_range && d <= self.range && q.angle().abs() <= self.half_fov;
        let p_in_base = self.base_from_map * p;
        let in_lidar = !in_camera && self.lidar_range > 0.0 && p_in_base.norm() <= self.lidar_range;
        if !(in_camera || in_lidar) {
            return false;
        }
        if !self.scan_reaches_past(p_in_base) {
            return false;
        }
        let from = if in_camera { self.eye } else { self.lidar };
        if !self.grid.line_of_sight(from, p) {
            return false;
        }
        !self
            .people
            .iter()
            .any(|o| o.position.is_finite() && o.position.distance(p) <= self.gate)
    }

    /// The beam toward `p_in_base` and its two neighbours all end beyond it (a return
    /// farther away, or no return within `range_max`).
    fn scan_reaches_past(&self, p_in_base: Point2) -> bool {
        let s = self.scan;
        let d = p_in_base.norm();
        if d > s.range_max {
            return false;
        }
        let rel = wrap_angle(p_in_base.angle() - s.angle_min);
        let rel = if rel < -0.5 * s.angle_increment {
            rel + std::f64::consts::TAU
        } else {
            rel
        };
        let fi = (rel / s.angle_increment).round();
        if !fi.is_finite() || fi < 0.0 || fi >= s.ranges.len() as f64 {
            return false;
        }
        let i = fi as usize;
        let lo = i.saturating_sub(1);
        let hi = (i + 1).min(s.ranges.len() - 1);
        (lo..=hi).all(|j| {
            let r = s.ranges[j] as f64;
            let reach = if r == f64::INFINITY {
                s.range_max
            } else if r.is_finite() && r >= s.range_min {
                r.min(s.range_max)
            } else {
                return false; // NaN or below range_min: we do not know
            };
            reach >= d
        })
    }
}
