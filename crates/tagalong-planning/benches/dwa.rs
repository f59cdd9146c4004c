//! One DWA cycle as the robot runs it: 20 × 20 samples, 11 people, a 720-beam scan of a
//! 2.4 m corridor with the people's legs in it, and a static-map distance field; crowded
//! (every candidate rejected) and clear ahead, each with the short circuit on and off.

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use tagalong_core::{
    CellIndex, OccupancyGrid, OccupancyState, Point2, Pose2, PursuitGoal, Stamp, TrackedPerson,
    Twist,
};
use tagalong_planning::{Dwa, DwaConfig, PlannerInput};

/// Ray-cast a 720-beam, 360° scan from `origin` against the corridor walls (y = ±1.2) and
/// circles of radius 0.2 m around each person; returns the hits in the map frame.
fn corridor_scan(origin: Point2, people: &[TrackedPerson]) -> Vec<Point2> {
    let mut pts = Vec::with_capacity(720);
    for i in 0..720 {
        let a = -std::f64::consts::PI + i as f64 * std::f64::consts::TAU / 720.0;
        let d = Point2::from_angle(a);
        let mut best = 12.0f64;
        if d.y.abs() > 1e-9 {
            let t = ((if d.y > 0.0 { 1.2 } else { -1.2 }) - origin.y) / d.y;
            best = best.min(t);
        }
        for p in people {
            let oc = origin - p.position;
            let b = oc.dot(d);
            let disc = b * b - (oc.norm_squared() - 0.04);
            if disc >= 0.0 {
                let t = -b - disc.sqrt();
                if t > 0.0 {
                    best = best.min(t);
                }
            }
        }
        if best < 12.0 {
            pts.push(origin + d * best);
        }
    }
    pts
}

/// 11 people along the corridor from `x0` on, alternately at y = ±0.6, some walking towards
/// the robot.
fn people_from(x0: f64) -> Vec<TrackedPerson> {
    (0..11)
        .map(|i| TrackedPerson {
            id: i,
            position: Point2::new(x0 + 0.7 * i as f64, if i % 2 == 0 { 0.6 } else { -0.6 }),
            heading: if i % 3 == 0 {
                std::f64::consts::PI
            } else {
                0.0
            },
            speed: 0.3 + 0.1 * (i % 4) as f64,
            position_cov: [0.05, 0.0, 0.05],
            measured: true,
        })
        .collect()
}

fn bench_dwa(c: &mut Criterion) {
    let mut grid = OccupancyGrid::new(
        400,
        60,
        0.05,
        Pose2::new(-5.0, -1.5, 0.0),
        OccupancyState::Free,
    );
    for ix in 0..400 {
        for iy in [5, 54] {
            grid.set(CellIndex { ix, iy }, OccupancyState::Occupied);
        }
    }
    let field = grid.distance_field();
    // Crowded: the nearest legs are inside the footprint's padding and every candidate is
    // rejected (the stress case). Clear: the crowd starts 2.5 m ahead, most candidates are
    // admissible (as in the closed loop, where ~92 % are).
    for (scene, x0) in [("", 1.0), ("_clear", 2.5)] {
        let people = people_from(x0);
        let scan = corridor_scan(Point2::ZERO, &people);
        let point = PursuitGoal::Point {
            position: Point2::new(6.0, 0.0),
        };
        let follow = PursuitGoal::Follow {
            position: people[2].position,
            velocity: people[2].velocity(),
            standoff: 1.2,
        };
        // The default (short-circuit evaluation) and, in the same run, every candidate
        // judged in full.
        let cases = [
            ("dwa_cycle_point_goal", &point, true),
            ("dwa_cycle_follow", &follow, true),
            ("dwa_cycle_point_goal_full", &point, false),
            ("dwa_cycle_follow_full", &follow, false),
        ];
        for (name, goal, short_circuit) in cases {
            let mut dwa = Dwa::new(DwaConfig {
                short_circuit,
                ..DwaConfig::default()
            });
            let input = PlannerInput {
                stamp: Stamp(1.0),
                map_from_base: Pose2::IDENTITY,
                current: Twist::new(0.25, 0.1),
                goal,
                obstacles_in_map: &scan,
                static_map: Some(&field),
                people: &people,
            };
            c.bench_function(&format!("{name}{scene}"), |b| {
                b.iter(|| {
                    let plan = dwa.plan(black_box(&input));
                    let cmd = plan.command;
                    dwa.recycle(plan);
                    cmd
                })
            });
        }
    }
}

criterion_group!(benches, bench_dwa);
criterion_main!(benches);
