//! Test world for the localisation tests: a small building (cross-shaped corridors, three
//! rooms with doors, a hall with pillars, furniture placed asymmetrically) so that no two
//! places look alike, a simulated LiDAR on core's `raycast` with its own noise, and a
//! unicycle driver whose odometry drifts. The simulator's truth and noise live here, apart
//! from the filters' assumed models.
#![allow(dead_code)]

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use tagalong_core::{
    wrap_angle, CellIndex, LaserScan, OccupancyGrid, OccupancyState, Point2, Pose2, Stamp,
};

pub const RES: f64 = 0.05;

/// Fill the axis-aligned box `[x0, x1] × [y0, y1]` (map frame, m) with `state`.
pub fn fill(g: &mut OccupancyGrid, x0: f64, y0: f64, x1: f64, y1: f64, state: OccupancyState) {
    let mut y = y0;
    while y <= y1 + 1e-9 {
        let mut x = x0;
        while x <= x1 + 1e-9 {
            if let Some(c) = g.cell_of(Point2::new(x, y)) {
                g.set(c, state);
            }
            x += g.resolution * 0.5;
        }
        y += g.resolution * 0.5;
    }
}

fn wall(g: &mut OccupancyGrid, x0: f64, y0: f64, x1: f64, y1: f64) {
    fill(g, x0, y0, x1, y1, OccupancyState::Occupied);
}

fn clear(g: &mut OccupancyGrid, x0: f64, y0: f64, x1: f64, y1: f64) {
    fill(g, x0, y0, x1, y1, OccupancyState::Free);
}

/// The 15 m × 10 m building. Grid origin at (-1, -1) so map and grid frames differ.
///
/// ```text
///  y=10 +--------------+--+-----------------+
///       | room A  [==] |  |     room B   [] |
///  y=6  +--- ---+------+  +------ ---+------+
///       |        horizontal corridor        |
///  y=4  +--+ +--+------+  +-----+      [ ]  |
///       | room C  []   |  |  hall   o   o   |
///  y=0  +--------------+--+-----------------+
///      x=0            x=6  x=8             x=15
/// ```
pub fn building() -> OccupancyGrid {
    let mut g = OccupancyGrid::new(
        340,
        240,
        RES,
        Pose2::new(-1.0, -1.0, 0.0),
        OccupancyState::Unknown,
    );
    clear(&mut g, 0.0, 0.0, 15.0, 10.0);
    let t = 0.1;
    // Outer walls.
    wall(&mut g, -t, -t, 15.0 + t, 0.0);
    wall(&mut g, -t, 10.0, 15.0 + t, 10.0 + t);
    wall(&mut g, -t, -t, 0.0, 10.0 + t);
    wall(&mut g, 15.0, -t, 15.0 + t, 10.0 + t);
    // Corridor walls with doors (y = 4 and y = 6), vertical corridor x ∈ [6, 8].
    wall(&mut g, 0.0, 6.0, 2.0, 6.0 + t);
    wall(&mut g, 3.0, 6.0, 6.0, 6.0 + t);
    wall(&mut g, 8.0, 6.0, 10.0, 6.0 + t);
    wall(&mut g, 11.0, 6.0, 15.0, 6.0 + t);
    wall(&mut g, 0.0, 4.0 - t, 1.0, 4.0);
    wall(&mut g, 1.8, 4.0 - t, 6.0, 4.0);
    wall(&mut g, 8.0, 4.0 - t, 11.0, 4.0);
    wall(&mut g, 6.0, 6.0, 6.0 + t, 10.0);
    wall(&mut g, 8.0 - t, 6.0, 8.0, 10.0);
    wall(&mut g, 6.0, 0.0, 6.0 + t, 4.0);
    wall(&mut g, 8.0 - t, 0.0, 8.0, 4.0);
    // Furniture and pillars.
    wall(&mut g, 3.5, 8.5, 5.0, 9.2); // table in room A
    wall(&mut g, 13.8, 8.6, 14.4, 9.4); // cabinet in room B
    wall(&mut g, 2.5, 1.0, 3.0, 1.5); // box in room C
    wall(&mut g, 10.0, 1.8, 10.4, 2.2); // pillar
    wall(&mut g, 12.5, 1.2, 12.9, 1.6); // pillar
    wall(&mut g, 13.0, 3.0, 14.0, 3.4); // bench in the hall
    wall(&mut g, 4.0, 4.05, 4.3, 4.35); // bin against the corridor wall
    g
}

/// A plain straight corridor, 60 m × 2 m, with no features within the LiDAR's range of its
/// middle: ambiguous along its axis.
pub fn plain_corridor() -> OccupancyGrid {
    let mut g = OccupancyGrid::new(
        1240,
        60,
        RES,
        Pose2::new(-1.0, -0.5, 0.0),
        OccupancyState::Unknown,
    );
    clear(&mut g, 0.0, 0.0, 60.0, 2.0);
    wall(&mut g, -0.1, -0.1, 60.1, 0.0);
    wall(&mut g, -0.1, 2.0, 60.1, 2.1);
    g
}

/// A circular obstacle that is not in the map (a person), m.
#[derive(Debug, Clone, Copy)]
pub struct Disc {
    pub center: Point2,
    pub radius: f64,
}

/// The true LiDAR: `n` beams over 360°, range noise `sigma` (m), a fraction `dropout` of
/// beams NaN, no return as `inf`; people occlude the walls.
pub struct Lidar {
    pub beams: usize,
    pub range_max: f64,
    pub sigma: f64,
    pub dropout: f64,
}

impl Default for Lidar {
    fn default() -> Self {
        Self {
            beams: 360,
            range_max: 12.0,
            sigma: 0.01,
            dropout: 0.02,
        }
    }
}

impl Lidar {
    pub fn scan(
        &self,
        g: &OccupancyGrid,
        map_from_base: Pose2,
        people: &[Disc],
        stamp: f64,
        rng: &mut ChaCha8Rng,
    ) -> LaserScan {
        let inc = std::f64::consts::TAU / self.beams as f64;
        let angle_min = -std::f64::consts::PI;
        let ranges = (0..self.beams)
            .map(|i| {
                let a = angle_min + i as f64 * inc;
                let world_a = map_from_base.theta + a;
                let from = map_from_base.translation();
                let mut r = g
                    .raycast(from, world_a, self.range_max)
                    .unwrap_or(f64::INFINITY);
                for d in people {
                    if let Some(t) = ray_disc(from, world_a, d) {
                        r = r.min(t);
                    }
                }
                if rng.gen::<f64>() < self.dropout {
                    return f32::NAN;
                }
                if r.is_finite() {
                    let noisy = r + self.sigma * rng.sample::<f64, _>(StandardNormal);
                    noisy.clamp(0.05, self.range_max - 1e-3) as f32
                } else {
                    f32::INFINITY
                }
            })
            .collect();
        LaserScan {
            stamp: Stamp(stamp),
            angle_min,
            angle_increment: inc,
            range_min: 0.05,
            range_max: self.range_max,
            ranges,
        }
    }
}

fn ray_disc(from: Point2, angle: f64, d: &Disc) -> Option<f64> {
    let dir = Point2::from_angle(angle);
    let oc = from - d.center;
    let b = oc.dot(dir);
    let c = oc.norm_squared() - d.radius * d.radius;
    let disc = b * b - c;
    if disc < 0.0 {
        return None;
    }
    let t = -b - disc.sqrt();
    (t > 0.0).then_some(t)
}

/// A unicycle that visits waypoints (looping), with drifting wheel odometry: a 2 % speed
/// scale error, a 0.01 rad/s yaw-rate bias and white noise on both.
pub struct Driver {
    pub truth: Pose2,
    pub odom: Pose2,
    pub waypoints: Vec<Point2>,
    pub next: usize,
    pub speed: f64,
    pub t: f64,
}

impl Driver {
    pub fn new(start: Pose2, waypoints: Vec<Point2>) -> Self {
        Self {
            truth: start,
            odom: Pose2::new(0.3, -0.2, 0.4),
            waypoints,
            next: 0,
            speed: 0.5,
            t: 0.0,
        }
    }

    /// Advance `dt` seconds.
    pub fn step(&mut self, dt: f64, rng: &mut ChaCha8Rng) {
        let target = self.waypoints[self.next];
        let to = target - self.truth.translation();
        if to.norm() < 0.25 {
            self.next = (self.next + 1) % self.waypoints.len();
        }
        let e = wrap_angle(to.angle() - self.truth.theta);
        let w = (2.0 * e).clamp(-1.0, 1.0);
        let v = self.speed * e.cos().max(0.0).powi(2);
        self.truth = integrate(self.truth, v, w, dt);
        let v_meas = v * 1.02 + 0.01 * rng.sample::<f64, _>(StandardNormal);
        let w_meas = w + 0.01 + 0.01 * rng.sample::<f64, _>(StandardNormal);
        self.odom = integrate(self.odom, v_meas, w_meas, dt);
        self.t += dt;
    }
}

pub fn integrate(p: Pose2, v: f64, w: f64, dt: f64) -> Pose2 {
    let th = p.theta + 0.5 * w * dt;
    Pose2::new(
        p.x + v * th.cos() * dt,
        p.y + v * th.sin() * dt,
        wrap_angle(p.theta + w * dt),
    )
}

/// A loop through the corridors and into room B and the hall.
pub fn building_loop() -> Vec<Point2> {
    [
        (3.0, 5.0),
        (7.0, 5.0),
        (7.0, 8.5),
        (7.0, 5.0),
        (10.5, 5.0),
        (10.5, 8.0),
        (12.5, 8.0),
        (10.5, 7.5),
        (10.5, 5.0),
        (12.0, 5.0),
        (12.0, 3.0),
        (11.0, 2.5),
        (12.0, 4.5),
        (7.0, 5.0),
        (1.5, 5.0),
    ]
    .iter()
    .map(|&(x, y)| Point2::new(x, y))
    .collect()
}

pub fn pose_error(est: Pose2, truth: Pose2) -> (f64, f64) {
    (
        est.translation().distance(truth.translation()),
        wrap_angle(est.theta - truth.theta).abs(),
    )
}

/// Unused-cell guard for the grid builder: every free cell must be inside the walls.
pub fn count(g: &OccupancyGrid, s: OccupancyState) -> usize {
    (0..g.height)
        .flat_map(|iy| (0..g.width).map(move |ix| CellIndex { ix, iy }))
        .filter(|&c| g.get(c) == s)
        .count()
}
