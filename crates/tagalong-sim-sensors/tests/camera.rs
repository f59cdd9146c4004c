mod common;

use common::*;
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;
use tagalong_core::{CameraIntrinsics, OccupancyGrid, OccupancyState, Point2, Pose2, Stamp, Twist};
use tagalong_sim_sensors::{visible_fraction, CameraConfig, CameraSim, PersonTruth, RobotTruth};

fn open_floor() -> OccupancyGrid {
    OccupancyGrid::new(
        600,
        400,
        RES,
        Pose2::new(-5.0, -10.0, 0.0),
        OccupancyState::Free,
    )
}

/// A camera that never misses and never hallucinates, without jitter.
fn perfect() -> CameraConfig {
    CameraConfig {
        miss_prob_near: 0.0,
        miss_prob_far: 0.0,
        occluded_detect_factor: 1.0,
        false_positives_per_frame: 0.0,
        box_jitter_px: 0.0,
        ..CameraConfig::default()
    }
}

#[test]
fn box_height_matches_focal_length_times_height_over_distance() {
    let cfg = CameraConfig {
        intrinsics: CameraIntrinsics {
            pitch: 0.0,
            ..Default::default()
        },
        ..perfect()
    };
    let cam = cfg.intrinsics;
    let sim = CameraSim::new(cfg, &open_floor());
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for d in [3.0, 5.0, 8.0] {
        // Person straight ahead at range d from the camera (mounted 0.2 m forward of the base).
        let p = PersonTruth {
            height: 1.7,
            ..person(0, d + cam.mount_x, 0.0)
        };
        let (_, truth) = sim.capture(
            Stamp(0.0),
            &robot_at(0.0, 0.0, 0.0),
            std::slice::from_ref(&p),
            &mut rng,
        );
        let b = truth.people[0].true_box.expect("box");
        // The nearest rim is at d − r: the box spans f·h/(d − r) px, ≈ f·h/d.
        let expect = cam.fy * p.height / (d - p.radius);
        assert!(
            (b.height() - expect).abs() / expect < 0.03,
            "d {d}: {} vs {expect}",
            b.height()
        );
        assert!((b.height() - cam.fy * p.height / d).abs() / (cam.fy * p.height / d) < 0.08);
        let expect_w = cam.fx * 2.0 * p.radius / d;
        assert!(
            (b.width() - expect_w).abs() / expect_w < 0.1,
            "width {} vs {expect_w}",
            b.width()
        );
        // Centred horizontally; the feet below the principal point.
        assert!((b.center().0 - cam.cx).abs() < 1.0);
        assert!(b.y_max > cam.cy);
    }
}

#[test]
fn pitch_moves_people_up_in_the_image() {
    let level = CameraConfig {
        intrinsics: CameraIntrinsics {
            pitch: 0.0,
            ..Default::default()
        },
        ..perfect()
    };
    let pitched = CameraConfig {
        intrinsics: CameraIntrinsics {
            pitch: 0.1,
            ..Default::default()
        },
        ..perfect()
    };
    let p = [person(0, 5.0, 0.0)];
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let a = CameraSim::new(level, &open_floor())
        .capture(Stamp(0.0), &robot_at(0.0, 0.0, 0.0), &p, &mut rng)
        .1;
    let b = CameraSim::new(pitched, &open_floor())
        .capture(Stamp(0.0), &robot_at(0.0, 0.0, 0.0), &p, &mut rng)
        .1;
    let (ya, yb) = (
        a.people[0].true_box.unwrap().y_max,
        b.people[0].true_box.unwrap().y_max,
    );
    // Looking down by 0.1 rad shifts points near the axis up by ≈ f·tan(0.1) ≈ 91 px.
    assert!(ya - yb > 60.0, "feet at {ya} level vs {yb} pitched");
}

#[test]
fn person_behind_the_camera_or_out_of_view_gives_no_box() {
    let sim = CameraSim::new(perfect(), &open_floor());
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let people = [
        person(0, -3.0, 0.0),
        person(1, 2.0, 3.0),
        person(2, 0.0, -4.0),
    ];
    for _ in 0..50 {
        let (frame, truth) = sim.capture(Stamp(0.0), &robot_at(0.0, 0.0, 0.0), &people, &mut rng);
        assert!(frame.detections.is_empty());
        for v in &truth.people {
            assert!(!v.in_fov && v.true_box.is_none() && !v.detected, "{v:?}");
            assert_eq!(v.visible_fraction, 0.0);
        }
    }
}

#[test]
fn fully_visible_person_is_detected_with_a_unit_embedding() {
    let sim = CameraSim::new(
        CameraConfig {
            false_positives_per_frame: 0.0,
            ..CameraConfig::default()
        },
        &open_floor(),
    );
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let people = [person(3, 4.0, 0.5)];
    let mut hits = 0;
    for k in 0..400 {
        let (frame, truth) =
            sim.capture(Stamp(k as f64), &robot_at(0.0, 0.0, 0.0), &people, &mut rng);
        assert!((truth.people[0].visible_fraction - 1.0).abs() < 1e-12);
        assert_eq!(frame.detections.len(), truth.detection_person.len());
        for (d, who) in frame.detections.iter().zip(&truth.detection_person) {
            assert_eq!(*who, Some(3));
            assert!(d.bbox.is_finite() && d.bbox.area() > 0.0 && (0.0..=1.0).contains(&d.score));
            let e = d.embedding.as_ref().unwrap();
            let n: f64 = e.iter().map(|&x| (x as f64).powi(2)).sum::<f64>().sqrt();
            assert!((n - 1.0).abs() < 1e-4 && e.len() == 128);
            // Jittered box stays near the true one.
            assert!(d.bbox.iou(&truth.people[0].true_box.unwrap()) > 0.6);
            hits += 1;
        }
    }
    // Miss probability ≈ 0.03 + 0.22·(2/10) ≈ 0.074 at 3.8 m.
    let rate = hits as f64 / 400.0;
    assert!((rate - 0.926).abs() < 0.04, "detection rate {rate}");
}

#[test]
fn person_beyond_max_range_is_not_detected() {
    let sim = CameraSim::new(perfect(), &open_floor());
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let (frame, truth) = sim.capture(
        Stamp(0.0),
        &robot_at(0.0, 0.0, 0.0),
        &[person(0, 14.0, 0.0)],
        &mut rng,
    );
    assert!(truth.people[0].in_fov && truth.people[0].visible_fraction > 0.9);
    assert!(frame.detections.is_empty() && !truth.people[0].detected);
}

#[test]
fn person_behind_a_corner_is_not_detected_and_has_visible_fraction_zero() {
    let grid = t_junction();
    let sim = CameraSim::new(perfect(), &grid);
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let robot = robot_at(14.0, 1.25, 0.0);
    // Up the side corridor, inside the field of view but behind its corner wall.
    let hidden = person(0, 21.25, 5.0);
    let seen = person(1, 19.0, 1.75);
    let people = [hidden, seen];
    let (frame, truth) = sim.capture(Stamp(0.0), &robot, &people, &mut rng);
    assert!(
        truth.people[0].in_fov,
        "the corner hides it, not the frame edge"
    );
    assert_eq!(truth.people[0].visible_fraction, 0.0);
    assert_eq!(
        visible_fraction(&sim.config().intrinsics, &grid, &robot, &people, 0),
        0.0
    );
    assert!(!truth.people[0].detected);
    assert_eq!(truth.detection_person, vec![Some(1)]);
    assert_eq!(frame.detections.len(), 1);
}

#[test]
fn person_half_hidden_behind_another_is_half_visible() {
    let cam = CameraIntrinsics::default();
    let grid = open_floor();
    let robot = robot_at(0.0, 0.0, 0.0);
    // Target straight ahead 5 m from the camera; occluder at 2.5 m whose right edge sits on the
    // target's centre bearing.
    let (dt, dn, r): (f64, f64, f64) = (5.0, 2.5, 0.22);
    let target = person(0, cam.mount_x + dt, 0.0);
    let bearing = (r / dn).asin();
    let occluder = PersonTruth {
        height: 1.8,
        ..person(1, cam.mount_x + dn * bearing.cos(), dn * bearing.sin())
    };
    let vf = visible_fraction(&cam, &grid, &robot, &[target.clone(), occluder.clone()], 0);
    assert!((vf - 0.5).abs() < 0.1, "visible fraction {vf}");
    assert_eq!(
        visible_fraction(&cam, &grid, &robot, &[target, occluder], 1),
        1.0
    );
}

#[test]
fn box_is_truncated_at_the_image_edge() {
    let sim = CameraSim::new(perfect(), &open_floor());
    let cam = sim.config().intrinsics;
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    // At the edge of the field of view: half the body outside the image.
    let d = 3.0;
    let half_fov = 0.5 * cam.hfov();
    let p = person(0, cam.mount_x + d * half_fov.cos(), -d * half_fov.sin());
    let (frame, truth) = sim.capture(Stamp(0.0), &robot_at(0.0, 0.0, 0.0), &[p], &mut rng);
    let v = &truth.people[0];
    let b = v.true_box.unwrap();
    assert!(v.in_fov && (b.x_max - cam.width as f64).abs() < 1e-9);
    // Cut by the image border is not hidden: a detector still finds a half-imaged person.
    assert!(v.visible_fraction > 0.9, "{}", v.visible_fraction);
    for det in &frame.detections {
        assert!(det.bbox.x_max <= cam.width as f64 && det.bbox.x_min >= 0.0);
        assert!(det.bbox.y_max <= cam.height as f64 && det.bbox.y_min >= 0.0);
    }
}

#[test]
fn false_positives_come_at_the_configured_rate_and_are_labelled() {
    let cfg = CameraConfig {
        false_positives_per_frame: 0.5,
        ..CameraConfig::default()
    };
    let sim = CameraSim::new(cfg, &open_floor());
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let mut n = 0;
    for k in 0..2000 {
        let (frame, truth) = sim.capture(Stamp(k as f64), &robot_at(0.0, 0.0, 0.0), &[], &mut rng);
        assert!(truth.detection_person.iter().all(Option::is_none));
        for d in &frame.detections {
            assert!(d.bbox.area() > 0.0 && d.bbox.x_max <= 1280.0 && d.bbox.y_max <= 720.0);
            assert!(d.embedding.is_some());
        }
        n += frame.detections.len();
    }
    let rate = n as f64 / 2000.0;
    assert!(
        (rate - 0.5).abs() < 0.06,
        "false positives per frame {rate}"
    );
}

#[test]
fn same_seed_gives_the_same_frame() {
    let sim = CameraSim::new(
        CameraConfig {
            false_positives_per_frame: 1.0,
            ..CameraConfig::default()
        },
        &t_junction(),
    );
    let people = crowd_of_eleven();
    let robot = robot_at(8.0, 1.75, 0.0);
    let a = sim.capture(
        Stamp(2.0),
        &robot,
        &people,
        &mut ChaCha8Rng::seed_from_u64(9),
    );
    let b = sim.capture(
        Stamp(2.0),
        &robot,
        &people,
        &mut ChaCha8Rng::seed_from_u64(9),
    );
    assert_eq!(a, b);
    assert!(a.1.people.iter().filter(|v| v.detected).count() >= 2);
    assert_eq!(a.0.stamp, Stamp(2.0));
}

#[test]
fn crowd_occludes_the_people_behind() {
    let sim = CameraSim::new(perfect(), &t_junction());
    let people = crowd_of_eleven();
    let robot = robot_at(8.0, 1.75, 0.0);
    let (_, truth) = sim.capture(
        Stamp(0.0),
        &robot,
        &people,
        &mut ChaCha8Rng::seed_from_u64(10),
    );
    let vf: Vec<f64> = truth.people.iter().map(|v| v.visible_fraction).collect();
    // The nearest (1.9 m) has its head above the image; the next two are in full view.
    assert!(
        vf[0] > 0.6 && vf[1] > 0.9 && vf[2] > 0.9,
        "front of the crowd {vf:?}"
    );
    assert!(vf.iter().any(|&f| f < 0.5), "someone is hidden {vf:?}");
}

#[test]
fn capture_agrees_with_the_free_visible_fraction() {
    let grid = t_junction();
    let sim = CameraSim::new(perfect(), &grid);
    let cam = sim.config().intrinsics;
    let mut people = crowd_of_eleven();
    people.push(person(20, 21.25, 5.0));
    people.push(person(21, 21.0, 3.5));
    for (x, th) in [(8.0, 0.0), (14.0, 0.3), (18.0, 0.9), (30.0, PI)] {
        let robot = robot_at(x, 1.75, th);
        let (_, truth) = sim.capture(
            Stamp(0.0),
            &robot,
            &people,
            &mut ChaCha8Rng::seed_from_u64(12),
        );
        for (i, v) in truth.people.iter().enumerate() {
            let free = visible_fraction(&cam, &grid, &robot, &people, i);
            assert_eq!(v.visible_fraction, free, "{x} {i}");
            assert_eq!(sim.visible_fraction(&robot, &people, i), free, "{x} {i}");
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn hostile_truth_never_panics(
        rx in prop_oneof![Just(f64::NAN), Just(f64::INFINITY), -5.0..30.0f64],
        th in prop_oneof![Just(f64::NAN), -PI..PI],
        px in prop_oneof![Just(f64::NAN), Just(f64::NEG_INFINITY), -5.0..30.0f64],
        radius in prop_oneof![Just(f64::NAN), Just(0.0), Just(-1.0), Just(f64::INFINITY), 0.0..3.0f64],
        height in prop_oneof![Just(f64::NAN), Just(0.0), Just(f64::INFINITY), 0.0..3.0f64],
        nan_embedding in any::<bool>(),
    ) {
        let sim = CameraSim::new(CameraConfig::default(), &t_junction());
        let robot = RobotTruth { map_from_base: Pose2::new(rx, 1.75, th), twist: Twist::new(f64::NAN, 0.0) };
        let mut odd = PersonTruth { position: Point2::new(px, 1.5), radius, height, ..person(0, 0.0, 0.0) };
        if nan_embedding {
            odd.appearance = vec![f32::NAN; 3];
        }
        let people = vec![odd, person(1, 10.0, 1.5)];
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let (frame, truth) = sim.capture(Stamp(f64::NAN), &robot, &people, &mut rng);
        prop_assert_eq!(truth.people.len(), 2);
        prop_assert_eq!(frame.detections.len(), truth.detection_person.len());
        for v in &truth.people {
            prop_assert!((0.0..=1.0).contains(&v.visible_fraction));
        }
        for d in &frame.detections {
            prop_assert!(d.bbox.is_finite() && d.score.is_finite());
            prop_assert!(d.embedding.as_ref().unwrap().iter().all(|x| x.is_finite()));
        }
        for i in 0..3 {
            let f = visible_fraction(&sim.config().intrinsics, &t_junction(), &robot, &people, i);
            prop_assert!((0.0..=1.0).contains(&f));
        }
    }
}
