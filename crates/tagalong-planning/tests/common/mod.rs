//! Shared helpers for the planner's tests: a kinematic loop where the base executes the
//! command exactly, and obstacle builders.
#![allow(dead_code)]

use tagalong_core::{Point2, Pose2, TrackedPerson, Twist};
use tagalong_planning::dwa::roll_out;

/// The base after executing `cmd` for `dt` seconds (perfect unicycle).
pub fn step(pose: Pose2, cmd: Twist, dt: f64) -> Pose2 {
    let mut out = Vec::new();
    roll_out(pose, cmd, dt, 1, &mut out);
    out[1]
}

/// Points every `spacing` metres along the segment a–b.
pub fn wall(a: Point2, b: Point2, spacing: f64) -> Vec<Point2> {
    let n = (a.distance(b) / spacing).ceil().max(1.0) as usize;
    (0..=n).map(|i| a.lerp(b, i as f64 / n as f64)).collect()
}

/// A ring of points (a person's legs as a scan sees them).
pub fn ring(c: Point2, r: f64, n: usize) -> Vec<Point2> {
    (0..n)
        .map(|i| c + Point2::from_angle(i as f64 * std::f64::consts::TAU / n as f64) * r)
        .collect()
}

pub fn person(id: u64, position: Point2, heading: f64, speed: f64) -> TrackedPerson {
    TrackedPerson {
        id,
        position,
        heading,
        speed,
        position_cov: [0.01, 0.0, 0.01],
        measured: true,
    }
}

/// Smallest distance from the footprint centre at `p` to any finite point.
pub fn nearest(p: Point2, points: &[Point2]) -> f64 {
    points
        .iter()
        .filter(|q| q.is_finite())
        .map(|q| q.distance(p))
        .fold(f64::INFINITY, f64::min)
}
