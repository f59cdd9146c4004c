//! Hand-built maps, grids and observations for the contract tests.
#![allow(dead_code)]

use tagalong_core::{
    CameraIntrinsics, CellIndex, LaneSpec, LaserScan, NodeKind, OccupancyGrid, OccupancyState,
    Point2, Pose2, Stamp, TopoMap, TopoNode, TrackedPerson, WalkingSide,
};
use tagalong_prediction::{LostTarget, Observation};

pub fn node(name: &str, x: f64, y: f64, kind: NodeKind) -> TopoNode {
    TopoNode {
        name: name.into(),
        position: Point2::new(x, y),
        kind,
    }
}

/// Lanes both ways between each pair, 2 m wide.
pub fn two_way(pairs: &[(&str, &str)]) -> Vec<LaneSpec> {
    pairs
        .iter()
        .flat_map(|&(a, b)| {
            [
                LaneSpec {
                    from: a.into(),
                    to: b.into(),
                    width: 2.0,
                },
                LaneSpec {
                    from: b.into(),
                    to: a.into(),
                    width: 2.0,
                },
            ]
        })
        .collect()
}

pub fn one_way(pairs: &[(&str, &str)]) -> Vec<LaneSpec> {
    pairs
        .iter()
        .map(|&(a, b)| LaneSpec {
            from: a.into(),
            to: b.into(),
            width: 2.0,
        })
        .collect()
}

pub fn build(side: WalkingSide, nodes: Vec<TopoNode>, lanes: Vec<LaneSpec>) -> TopoMap {
    TopoMap::build(side, nodes, lanes, None).expect("valid test map")
}

/// A grid of walls at 0.1 m covering [x0, x1] × [y0, y1], with free rectangles carved out.
pub fn walled_grid(
    x0: f64,
    y0: f64,
    x1: f64,
    y1: f64,
    free: &[(f64, f64, f64, f64)],
) -> OccupancyGrid {
    let res = 0.1;
    let w = ((x1 - x0) / res).ceil() as usize;
    let h = ((y1 - y0) / res).ceil() as usize;
    let mut g = OccupancyGrid::new(w, h, res, Pose2::new(x0, y0, 0.0), OccupancyState::Occupied);
    for iy in 0..h {
        for ix in 0..w {
            let c = CellIndex { ix, iy };
            let p = g.cell_center(c);
            if free
                .iter()
                .any(|&(ax, ay, bx, by)| p.x >= ax && p.x <= bx && p.y >= ay && p.y <= by)
            {
                g.set(c, OccupancyState::Free);
            }
        }
    }
    g
}

/// An empty 1×1 free grid: every ray leaves it at once, so everything is in line of sight.
pub fn open_grid() -> OccupancyGrid {
    OccupancyGrid::new(
        1,
        1,
        0.1,
        Pose2::new(-1000.0, -1000.0, 0.0),
        OccupancyState::Free,
    )
}

/// A full-circle scan with no returns (nothing within 30 m).
pub fn open_scan(stamp: f64) -> LaserScan {
    let n = 720;
    LaserScan {
        stamp: Stamp(stamp),
        angle_min: -std::f64::consts::PI,
        angle_increment: std::f64::consts::TAU / n as f64,
        range_min: 0.1,
        range_max: 30.0,
        ranges: vec![f32::INFINITY; n],
    }
}

pub fn lost(t: f64, x: f64, y: f64, heading: f64, speed: f64) -> LostTarget {
    LostTarget {
        stamp: Stamp(t),
        position: Point2::new(x, y),
        heading,
        speed,
        position_cov: [0.05, 0.0, 0.05],
    }
}

pub fn obs<'a>(
    t: f64,
    pose: Pose2,
    scan: Option<&'a LaserScan>,
    camera: &'a CameraIntrinsics,
    people: &'a [TrackedPerson],
) -> Observation<'a> {
    Observation {
        stamp: Stamp(t),
        map_from_base: pose,
        scan,
        camera,
        camera_range_m: 10.0,
        people,
    }
}

/// A straight two-way corridor from (0, 0) to (30, 0).
pub fn corridor(side: WalkingSide) -> TopoMap {
    build(
        side,
        vec![
            node("a", 0.0, 0.0, NodeKind::End),
            node("b", 30.0, 0.0, NodeKind::End),
        ],
        two_way(&[("a", "b")]),
    )
}

/// An X junction at (10, 0): west end W (0, 0), east end E (30, 0), north N (10, 10), south
/// S (10, −10); all two-way, 2 m wide. The grid has 2 m corridors along the lanes.
pub fn crossing() -> (TopoMap, OccupancyGrid) {
    let map = build(
        WalkingSide::Left,
        vec![
            node("w", 0.0, 0.0, NodeKind::End),
            node("j", 10.0, 0.0, NodeKind::Intersection),
            node("e", 30.0, 0.0, NodeKind::End),
            node("n", 10.0, 10.0, NodeKind::End),
            node("s", 10.0, -10.0, NodeKind::End),
        ],
        two_way(&[("w", "j"), ("j", "e"), ("j", "n"), ("j", "s")]),
    );
    let grid = walled_grid(
        -2.0,
        -12.0,
        32.0,
        12.0,
        &[(-1.0, -1.0, 31.0, 1.0), (9.0, -11.0, 11.0, 11.0)],
    );
    (map, grid)
}

/// A T junction entered from its stem: stem S (0, −10) → J (0, 0), bar W (−10, 0) – E (10, 0).
pub fn tee() -> (TopoMap, OccupancyGrid) {
    let map = build(
        WalkingSide::Left,
        vec![
            node("s", 0.0, -10.0, NodeKind::End),
            node("j", 0.0, 0.0, NodeKind::Intersection),
            node("w", -10.0, 0.0, NodeKind::End),
            node("e", 10.0, 0.0, NodeKind::End),
        ],
        two_way(&[("s", "j"), ("j", "w"), ("j", "e")]),
    );
    let grid = walled_grid(
        -12.0,
        -12.0,
        12.0,
        2.0,
        &[(-1.0, -11.0, 1.0, 1.0), (-11.0, -1.0, 11.0, 1.0)],
    );
    (map, grid)
}
