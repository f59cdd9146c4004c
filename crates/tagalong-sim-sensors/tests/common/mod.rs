//! Known-geometry worlds for the sensor tests and benches (the maps crate is not used here so
//! the tests pin exact wall positions).
#![allow(dead_code)]

use tagalong_core::{CellIndex, OccupancyGrid, OccupancyState, Point2, Pose2, Twist};
use tagalong_sim_sensors::{PersonTruth, RobotTruth};

pub const RES: f64 = 0.05;

/// A 20 m × 3 m corridor: walls are the border cells, so the free interior spans
/// x ∈ [0.05, 19.95), y ∈ [0.05, 2.95).
pub fn straight_corridor() -> OccupancyGrid {
    let mut g = OccupancyGrid::new(400, 60, RES, Pose2::IDENTITY, OccupancyState::Free);
    for ix in 0..400 {
        g.set(CellIndex { ix, iy: 0 }, OccupancyState::Occupied);
        g.set(CellIndex { ix, iy: 59 }, OccupancyState::Occupied);
    }
    for iy in 0..60 {
        g.set(CellIndex { ix: 0, iy }, OccupancyState::Occupied);
        g.set(CellIndex { ix: 399, iy }, OccupancyState::Occupied);
    }
    g
}

/// A `paper`-like T junction, 42 m × 20 m: a main corridor x ∈ [1, 41], y ∈ [0.5, 3.0] and a
/// side corridor x ∈ [20, 22.5], y ∈ [3.0, 18] branching north from it. Everything else is wall.
pub fn t_junction() -> OccupancyGrid {
    let mut g = OccupancyGrid::new(840, 400, RES, Pose2::IDENTITY, OccupancyState::Occupied);
    carve(&mut g, 1.0, 0.5, 41.0, 3.0);
    carve(&mut g, 20.0, 3.0, 22.5, 18.0);
    g
}

/// Mark the cells whose centres lie in `[x0, x1) × [y0, y1)` free.
pub fn carve(g: &mut OccupancyGrid, x0: f64, y0: f64, x1: f64, y1: f64) {
    for iy in 0..g.height {
        for ix in 0..g.width {
            let c = g.cell_center(CellIndex { ix, iy });
            if c.x >= x0 && c.x < x1 && c.y >= y0 && c.y < y1 {
                g.set(CellIndex { ix, iy }, OccupancyState::Free);
            }
        }
    }
}

pub fn robot_at(x: f64, y: f64, theta: f64) -> RobotTruth {
    RobotTruth {
        map_from_base: Pose2::new(x, y, theta),
        twist: Twist::STOP,
    }
}

pub fn person(id: u32, x: f64, y: f64) -> PersonTruth {
    let mut appearance = vec![0.0f32; 128];
    appearance[(id as usize) % 128] = 1.0;
    PersonTruth {
        id,
        position: Point2::new(x, y),
        velocity: Point2::ZERO,
        radius: 0.22,
        height: 1.75,
        appearance,
        is_target: id == 0,
        entries: 0,
    }
}

/// Eleven people scattered along the T junction's main corridor ahead of a robot at (8, 1.75).
pub fn crowd_of_eleven() -> Vec<PersonTruth> {
    (0..11u32)
        .map(|i| {
            let x = 10.0 + 1.3 * i as f64;
            let y = if i % 2 == 0 { 1.2 } else { 2.3 };
            person(i, x, y)
        })
        .collect()
}
