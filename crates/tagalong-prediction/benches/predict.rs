//! One prediction (on_lost + update) on a paper-like 60 m × 40 m corridor graph and on a
//! 100 × 100 lattice of 10 000 nodes (both built here, no map files).

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use tagalong_core::{
    CameraIntrinsics, CellIndex, NodeKind, OccupancyGrid, OccupancyState, Point2, Pose2, Stamp,
    TopoMap, WalkingSide,
};
use tagalong_prediction::{
    lanes, make_predictor, LostTarget, Observation, PredictionConfig, PredictorKind,
};

#[path = "../tests/common/mod.rs"]
mod common;
use common::{node, open_scan, two_way};

/// A ring of corridors 60 m × 40 m with a cross through the middle: four corners, four T
/// junctions, one X junction; 2 m corridors on a 0.05 m grid.
fn paper_like() -> (TopoMap, OccupancyGrid) {
    use NodeKind::*;
    let spec = [
        ("c00", 0.0, 0.0, Corner),
        ("t10", 30.0, 0.0, Intersection),
        ("c20", 60.0, 0.0, Corner),
        ("t01", 0.0, 20.0, Intersection),
        ("x11", 30.0, 20.0, Intersection),
        ("t21", 60.0, 20.0, Intersection),
        ("c02", 0.0, 40.0, Corner),
        ("t12", 30.0, 40.0, Intersection),
        ("c22", 60.0, 40.0, Corner),
    ];
    let nodes = spec.iter().map(|&(n, x, y, k)| node(n, x, y, k)).collect();
    let pairs = [
        ("c00", "t10"),
        ("t10", "c20"),
        ("c20", "t21"),
        ("t21", "c22"),
        ("c22", "t12"),
        ("t12", "c02"),
        ("c02", "t01"),
        ("t01", "c00"),
        ("t10", "x11"),
        ("x11", "t12"),
        ("t01", "x11"),
        ("x11", "t21"),
    ];
    let lanes = two_way(&pairs);
    let map = TopoMap::build(WalkingSide::Left, nodes, lanes, None).expect("valid map");
    let res = 0.05;
    let (x0, y0) = (-2.0, -2.0);
    let (w, h) = ((64.0 / res) as usize, (44.0 / res) as usize);
    let mut grid = OccupancyGrid::new(w, h, res, Pose2::new(x0, y0, 0.0), OccupancyState::Occupied);
    for iy in 0..h {
        for ix in 0..w {
            let c = CellIndex { ix, iy };
            let p = grid.cell_center(c);
            let on_x = [0.0, 20.0, 40.0].iter().any(|&y| (p.y - y).abs() <= 1.0)
                && p.x >= -1.0
                && p.x <= 61.0;
            let on_y = [0.0, 30.0, 60.0].iter().any(|&x| (p.x - x).abs() <= 1.0)
                && p.y >= -1.0
                && p.y <= 41.0;
            if on_x || on_y {
                grid.set(c, OccupancyState::Free);
            }
        }
    }
    (map, grid)
}

/// 100 × 100 intersections 3 m apart, two-way lanes (39 600), over a free 0.25 m grid.
fn lattice() -> (TopoMap, OccupancyGrid) {
    let n = 100;
    let name = |i: usize, j: usize| format!("n{i}_{j}");
    let mut nodes = Vec::with_capacity(n * n);
    let mut lanes = Vec::new();
    for j in 0..n {
        for i in 0..n {
            nodes.push(node(
                &name(i, j),
                3.0 * i as f64,
                3.0 * j as f64,
                NodeKind::Intersection,
            ));
            if i + 1 < n {
                lanes.extend(two_way(&[(&name(i, j), &name(i + 1, j))]));
            }
            if j + 1 < n {
                lanes.extend(two_way(&[(&name(i, j), &name(i, j + 1))]));
            }
        }
    }
    let map = TopoMap::build(WalkingSide::Left, nodes, lanes, None).expect("valid lattice");
    let grid = OccupancyGrid::new(
        1200,
        1200,
        0.25,
        Pose2::new(-1.0, -1.0, 0.0),
        OccupancyState::Free,
    );
    (map, grid)
}

fn bench_predict(c: &mut Criterion) {
    let cam = CameraIntrinsics::default();
    let scan = open_scan(0.5);
    let cfg = PredictionConfig::default();
    let cases = [
        // Lost just before the X junction, walking east, the robot 4 m behind.
        (
            "paper",
            paper_like(),
            Point2::new(29.0, 20.5),
            Pose2::new(25.0, 20.0, 0.0),
        ),
        (
            "lattice",
            lattice(),
            Point2::new(148.0, 150.5),
            Pose2::new(145.0, 150.0, 0.0),
        ),
    ];
    for (label, (map, grid), at, robot) in &cases {
        for kind in [PredictorKind::Map, PredictorKind::Belief] {
            let lost = LostTarget {
                stamp: Stamp(0.0),
                position: *at,
                heading: 0.0,
                speed: 1.2,
                position_cov: [0.05, 0.0, 0.05],
            };
            c.bench_function(&format!("{kind}/{label}/on_lost+update"), |b| {
                let mut p = make_predictor(kind, &cfg);
                b.iter(|| {
                    let o0 = Observation {
                        stamp: Stamp(0.0),
                        map_from_base: *robot,
                        scan: None,
                        camera: &cam,
                        camera_range_m: 10.0,
                        people: &[],
                    };
                    p.on_lost(black_box(&lost), map, grid, &o0);
                    let o1 = Observation {
                        stamp: Stamp(0.5),
                        scan: Some(&scan),
                        ..o0
                    };
                    black_box(p.update(map, grid, &o1))
                })
            });
        }
    }
    // The pieces, on the lattice: locating the lane, and the BFS with sampling (no sight).
    let (map, grid) = &cases[1].1;
    let at = cases[1].2;
    c.bench_function("lanes/lattice/locate", |b| {
        b.iter(|| black_box(lanes::locate(map, black_box(at), Some(0.0), &cfg.lanes)))
    });
    let lost = LostTarget {
        stamp: Stamp(0.0),
        position: at,
        heading: 0.0,
        speed: 1.2,
        position_cov: [0.05, 0.0, 0.05],
    };
    let index = tagalong_prediction::index::LaneIndex::build(map, 10.0);
    c.bench_function("lanes/lattice/index_build", |b| {
        b.iter(|| black_box(tagalong_prediction::index::LaneIndex::build(map, 10.0)))
    });
    c.bench_function("lanes/lattice/map_candidates", |b| {
        b.iter(|| {
            black_box(lanes::map_candidates(
                &lost,
                map,
                grid,
                None,
                &cfg,
                Some(&index),
                true,
            ))
        })
    });
    let start = lanes::locate(map, at, Some(0.0), &cfg.lanes).expect("on a lane");
    c.bench_function("lanes/lattice/search_branches", |b| {
        b.iter(|| {
            black_box(lanes::search_branches(
                map,
                &start,
                12.0,
                &cfg.belief.turn_priors,
                &cfg.lanes,
            ))
        })
    });
    // Steady state: one more update of an existing belief.
    let (map, grid) = paper_like();
    let lost = LostTarget {
        stamp: Stamp(0.0),
        position: Point2::new(29.0, 20.5),
        heading: 0.0,
        speed: 1.2,
        position_cov: [0.05, 0.0, 0.05],
    };
    let mut p = make_predictor(PredictorKind::Belief, &cfg);
    let o0 = Observation {
        stamp: Stamp(0.0),
        map_from_base: Pose2::new(25.0, 20.0, 0.0),
        scan: None,
        camera: &cam,
        camera_range_m: 10.0,
        people: &[],
    };
    p.on_lost(&lost, &map, &grid, &o0);
    let mut t = 0.0;
    c.bench_function("belief/paper/update", |b| {
        b.iter(|| {
            t += 1e-6;
            let o = Observation {
                stamp: Stamp(0.5 + t),
                scan: Some(&scan),
                ..o0
            };
            black_box(p.update(&map, &grid, &o))
        })
    });
}

criterion_group!(benches, bench_predict);
criterion_main!(benches);
