//! The refinement must hold when the map is not the world, as with a real map_server map:
//! walls drawn a cell off in places, a ragged edge, and furniture in the world that is not in
//! the map. The world's scans come from the true building; AMCL gets a damaged copy.

mod common;

use common::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tagalong_core::{CellIndex, OccupancyGrid, OccupancyState, Point2, Pose2};
use tagalong_localization::{Amcl, AmclConfig};

/// The building as a careless mapper would have drawn it: every occupied cell that borders
/// free space is, with probability 0.3, moved one cell into the free side or erased.
fn damaged(truth: &OccupancyGrid, rng: &mut ChaCha8Rng) -> OccupancyGrid {
    let mut g = truth.clone();
    for iy in 1..truth.height - 1 {
        for ix in 1..truth.width - 1 {
            let c = CellIndex { ix, iy };
            if truth.get(c) != OccupancyState::Occupied || rng.gen::<f64>() > 0.3 {
                continue;
            }
            let free_side =
                [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)]
                    .into_iter()
                    .find(|&(dx, dy)| {
                        let n = CellIndex {
                            ix: (ix as i64 + dx) as usize,
                            iy: (iy as i64 + dy) as usize,
                        };
                        truth.get(n) == OccupancyState::Free
                    });
            if let Some((dx, dy)) = free_side {
                let n = CellIndex {
                    ix: (ix as i64 + dx) as usize,
                    iy: (iy as i64 + dy) as usize,
                };
                if rng.gen::<bool>() {
                    g.set(n, OccupancyState::Occupied);
                } else {
                    g.set(c, OccupancyState::Free);
                }
            }
        }
    }
    g
}

/// The world: the building plus boxes and shelves the map does not have.
fn cluttered(truth: &OccupancyGrid) -> OccupancyGrid {
    let mut g = truth.clone();
    for &(x0, y0, x1, y1) in &[
        (4.6, 4.05, 5.0, 4.3),
        (9.0, 5.7, 9.6, 5.95),
        (13.0, 5.7, 13.4, 5.95),
        (1.0, 8.0, 1.6, 8.4),
        (11.2, 3.0, 11.5, 3.3),
    ] {
        fill(&mut g, x0, y0, x1, y1, OccupancyState::Occupied);
    }
    g
}

fn rmse(refine: bool, seed: u64) -> (f64, f64) {
    let building = building();
    let world = cluttered(&building);
    let mut map_rng = ChaCha8Rng::seed_from_u64(seed + 50);
    let map = damaged(&building, &mut map_rng);
    let mut cfg = AmclConfig::default();
    cfg.refine.enabled = refine;
    let mut amcl = Amcl::new(cfg, &map);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut world_rng = ChaCha8Rng::seed_from_u64(seed + 1);
    let start = Pose2::new(1.5, 5.0, 0.0);
    let mut driver = Driver::new(start, building_loop());
    let lidar = Lidar::default();
    amcl.init_pose(start, [0.01, 0.01, 0.002], &mut rng);
    let (mut d2, mut a2, mut n) = (0.0, 0.0, 0usize);
    for k in 0..1200 {
        driver.step(0.1, &mut world_rng);
        let people = [Disc {
            center: driver.truth * Point2::new(1.2, 0.3),
            radius: 0.25,
        }];
        let scan = lidar.scan(&world, driver.truth, &people, driver.t, &mut world_rng);
        let before = amcl.sensor_updates();
        let est = amcl.update(driver.odom, &scan, &mut rng);
        if amcl.sensor_updates() > before && k > 30 {
            let (d, a) = pose_error(est.map_from_base, driver.truth);
            d2 += d * d;
            a2 += a * a;
            n += 1;
        }
    }
    ((d2 / n as f64).sqrt(), (a2 / n as f64).sqrt())
}

#[test]
fn the_refinement_holds_on_a_damaged_map_with_unmapped_clutter() {
    for seed in [1, 2] {
        let (on, on_a) = rmse(true, seed);
        let (off, off_a) = rmse(false, seed);
        eprintln!(
            "seed {seed}: refinement {on:.3} m {:.2}°, without {off:.3} m {:.2}°",
            on_a.to_degrees(),
            off_a.to_degrees()
        );
        assert!(on < 0.03, "seed {seed}: RMSE {on} m with the refinement");
        assert!(
            on_a < 2f64.to_radians(),
            "seed {seed}: heading RMSE {on_a} rad"
        );
        assert!(
            on < off + 0.01,
            "seed {seed}: refinement {on} m vs {off} m without"
        );
    }
}
