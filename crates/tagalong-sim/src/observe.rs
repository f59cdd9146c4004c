//! Whether the target could be seen (the ground truth behind occlusion events): by the camera
//! (in view, in range, visible enough) or by the LiDAR (at least 3 beams on the body).

use serde::{Deserialize, Serialize};
use tagalong_core::{OccupancyGrid, Point2, Pose2};
use tagalong_sim_sensors::{visible_fraction, CameraConfig, LidarConfig, PersonTruth, RobotTruth};

/// LiDAR beams needed on the target's body for it to count as observable.
pub const MIN_LIDAR_BEAMS: usize = 3;

/// How well the stack's sensors could see the target at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TargetObservability {
    /// The body's centre lies inside the camera's horizontal field of view, in front of it.
    pub in_camera_fov: bool,
    /// Share of the body the camera sees, in [0, 1] (the sensors crate's `visible_fraction`).
    pub camera_visible_fraction: f64,
    /// LiDAR beams that would hit the body first (before walls and other people).
    pub lidar_beams: usize,
    /// Camera would detect it (in view, in range, visible fraction ≥ its minimum) or at least
    /// [`MIN_LIDAR_BEAMS`] beams hit it.
    pub observable: bool,
}

/// Distance along a ray (origin `o`, unit direction `u`) to a circle, if it hits.
fn ray_circle(o: Point2, u: Point2, c: Point2, r: f64) -> Option<f64> {
    let oc = c - o;
    let along = oc.dot(u);
    let perp2 = oc.norm_squared() - along * along;
    let r2 = r * r;
    if perp2 > r2 {
        return None;
    }
    let t = along - (r2 - perp2).sqrt();
    (t >= 0.0).then_some(t)
}

/// Beams of the configured LiDAR that hit person `index` before anything else: only the
/// beams within the body's angular span are traced, so this costs a few dozen short rays.
pub fn lidar_beams_on(
    cfg: &LidarConfig,
    grid: &OccupancyGrid,
    robot: &RobotTruth,
    people: &[PersonTruth],
    index: usize,
) -> usize {
    let Some(me) = people.get(index) else {
        return 0;
    };
    if cfg.beams == 0 || !me.position.is_finite() || !robot.map_from_base.is_finite() {
        return 0;
    }
    let laser = robot.map_from_base * Pose2::new(cfg.mount_x, cfg.mount_y, 0.0);
    let o = laser.translation();
    let rel = me.position - o;
    let d = rel.norm();
    if d <= me.radius || d - me.radius > cfg.range_max {
        return 0;
    }
    let inc = std::f64::consts::TAU / cfg.beams as f64;
    let half = (me.radius / d).asin();
    let bearing = rel.angle() - laser.theta;
    let lo = ((bearing - half - cfg.angle_min) / inc).ceil() as i64;
    let hi = ((bearing + half - cfg.angle_min) / inc).floor() as i64;
    let mut count = 0;
    for k in lo..=hi {
        let i = k.rem_euclid(cfg.beams as i64);
        let angle = laser.theta + cfg.angle_min + i as f64 * inc;
        let u = Point2::from_angle(angle);
        let Some(t) = ray_circle(o, u, me.position, me.radius) else {
            continue;
        };
        if t < cfg.range_min || t > cfg.range_max {
            continue;
        }
        let hidden = people.iter().enumerate().any(|(j, p)| {
            j != index && ray_circle(o, u, p.position, p.radius).is_some_and(|tj| tj < t)
        });
        if hidden || grid.raycast(o, angle, t).is_some() {
            continue;
        }
        count += 1;
    }
    count
}

/// The target's observability from the robot's true pose.
pub fn target_observability(
    camera: &CameraConfig,
    lidar: &LidarConfig,
    grid: &OccupancyGrid,
    robot: &RobotTruth,
    people: &[PersonTruth],
    index: usize,
) -> TargetObservability {
    let Some(me) = people.get(index) else {
        return TargetObservability::default();
    };
    let cam = &camera.intrinsics;
    let cam_pose = robot.map_from_base * cam.base_from_camera_planar();
    let rel = cam_pose.inverse() * me.position;
    let in_camera_fov = rel.x > 0.0 && rel.y.atan2(rel.x).abs() <= 0.5 * cam.hfov();
    let in_range = rel.norm() <= camera.max_range_m;
    let camera_visible_fraction = if in_camera_fov && in_range {
        let f = visible_fraction(cam, grid, robot, people, index);
        if f.is_finite() {
            f.clamp(0.0, 1.0)
        } else {
            0.0
        }
    } else {
        0.0
    };
    let lidar_beams = lidar_beams_on(lidar, grid, robot, people, index);
    let camera_sees = in_camera_fov
        && in_range
        && camera_visible_fraction >= camera.min_visible_fraction
        && camera_visible_fraction > 0.0;
    TargetObservability {
        in_camera_fov,
        camera_visible_fraction,
        lidar_beams,
        observable: camera_sees || lidar_beams >= MIN_LIDAR_BEAMS,
    }
}
