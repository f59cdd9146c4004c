//! Hostile inputs never panic: NaN and infinite states, poses, stamps, scans and people.

mod common;

use common::*;
use proptest::prelude::*;
use tagalong_core::{CameraIntrinsics, LaserScan, Point2, Pose2, Stamp, TrackedPerson};
use tagalong_prediction::{
    make_predictor, LostTarget, Observation, PredictionConfig, PredictorKind,
};

fn wild() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -40.0..40.0f64,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(0.0),
    ]
}

fn wild_range() -> impl Strategy<Value = f32> {
    prop_oneof![
        4 => 0.0..30.0f32,
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(-1.0f32),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn nan_inputs_never_panic(
        state in prop::array::uniform6(wild()),
        poses in prop::collection::vec(prop::array::uniform4(wild()), 1..5),
        ranges in prop::collection::vec(wild_range(), 0..40),
        scan_header in prop::array::uniform3(wild()),
        person in prop::array::uniform3(wild()),
        kind in 0usize..4,
    ) {
        let (map, grid) = crossing();
        let cam = CameraIntrinsics::default();
        let lost = LostTarget {
            stamp: Stamp(state[0]),
            position: Point2::new(state[1], state[2]),
            heading: state[3],
            speed: state[4],
            position_cov: [state[5], 0.0, state[5]],
        };
        let people = [TrackedPerson {
            id: 1,
            position: Point2::new(person[0], person[1]),
            heading: person[2],
            speed: person[2],
            position_cov: [0.1, 0.0, 0.1],
            measured: true,
        }];
        let mut p = make_predictor(PredictorKind::ALL[kind], &PredictionConfig::default());
        let first = poses[0];
        let o = Observation {
            stamp: Stamp(first[0]),
            map_from_base: Pose2::new(first[1], first[2], first[3]),
            scan: None,
            camera: &cam,
            camera_range_m: 10.0,
            people: &people,
        };
        p.on_lost(&lost, &map, &grid, &o);
        for (k, q) in poses.iter().enumerate() {
            let scan = LaserScan {
                stamp: Stamp(q[0]),
                angle_min: scan_header[0],
                angle_increment: scan_header[1].abs() * 0.01,
                range_min: 0.1,
                range_max: scan_header[2],
                ranges: ranges.clone(),
            };
            let o = Observation {
                stamp: Stamp(if k % 2 == 0 { q[0] } else { state[0] + k as f64 }),
                map_from_base: Pose2::new(q[1], q[2], q[3]),
                scan: Some(&scan),
                camera: &cam,
                camera_range_m: if k == 2 { f64::NAN } else { 10.0 },
                people: &people,
            };
            let pred = p.update(&map, &grid, &o);
            if !pred.hypotheses.is_empty() {
                let total: f64 = pred.hypotheses.iter().map(|h| h.weight).sum();
                prop_assert!((total - 1.0).abs() < 1e-9, "weights sum to {total}");
                prop_assert!(pred.hypotheses.iter().all(|h| h.weight >= 0.0));
            }
            if let Some(prior) = &pred.prior {
                let total: f64 = prior.hypotheses.iter().map(|h| h.weight).sum();
                prop_assert!((total - 1.0).abs() < 1e-9);
                prop_assert!(prior.hypotheses.iter().all(|h| h.position.is_finite() && h.sigma.is_finite()));
            }
        }
    }

    #[test]
    fn belief_weights_stay_normalised_on_sane_inputs(
        x in 0.0..30.0f64, y in -1.0..1.0f64, heading in -3.2..3.2f64, speed in 0.0..2.5f64,
        rx in 0.0..30.0f64, rth in -3.2..3.2f64,
    ) {
        let (map, grid) = crossing();
        let cam = CameraIntrinsics::default();
        let lost = LostTarget { stamp: Stamp(0.0), position: Point2::new(x, y), heading, speed, position_cov: [0.1, 0.0, 0.1] };
        let mut p = make_predictor(PredictorKind::Belief, &PredictionConfig::default());
        p.on_lost(&lost, &map, &grid, &obs(0.0, Pose2::new(rx, 0.0, rth), None, &cam, &[]));
        for k in 1..6 {
            let t = 0.5 * k as f64;
            let scan = open_scan(t);
            let pred = p.update(&map, &grid, &obs(t, Pose2::new(rx, 0.0, rth), Some(&scan), &cam, &[]));
            prop_assert!(!pred.hypotheses.is_empty());
            let total: f64 = pred.hypotheses.iter().map(|h| h.weight).sum();
            prop_assert!((total - 1.0).abs() < 1e-9);
        }
    }
}
