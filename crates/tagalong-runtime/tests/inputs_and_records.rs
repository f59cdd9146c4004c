//! Contracts of `Stack::on_input` and `TickRecord`: a rejected input says why and is counted
//! in the next record; a failed tag returns its `TagError`; a new initial pose moves the
//! belief; a record survives a JSON round trip unchanged (it can be recorded and replayed).

use tagalong_core::{ImuSample, LaserScan, Point2, Pose2, Stamp, WheelOdometry};
use tagalong_localization::OdomError;
use tagalong_maps::fixture::corridor_topo;
use tagalong_runtime::{Input, InputError, Stack, StackConfig, TickRecord};
use tagalong_tracking::perception::synthetic::{self, World};
use tagalong_tracking::tagging::TagError;

/// The synthetic corridor's messages at `t` (s) into `s`, from a robot standing at `start`:
/// still wheel odometry, the camera's detections, the LiDAR scan.
fn feed_standing(s: &mut Stack, world: &mut World, t: f64, start: Pose2) {
    let _ = s.on_input(Input::Odometry(WheelOdometry {
        stamp: Stamp(t),
        odom_from_base: Pose2::default(),
        v: 0.0,
        omega: 0.0,
    }));
    let (frame, _) = world.frame(t, start, &[]);
    let _ = s.on_input(Input::Detections(frame));
    let _ = s.on_input(Input::Scan(world.scan(t, start, &[])));
}

fn stack(world: &World) -> Stack {
    Stack::new(
        StackConfig::default(),
        world.grid.clone(),
        corridor_topo(),
        Pose2::new(1.0, 0.0, 0.0),
    )
}

#[test]
fn rejected_inputs_return_their_reason_and_are_counted_once() {
    let world = World::corridor(1, 3);
    let mut s = stack(&world);
    let odom = |t: f64| WheelOdometry {
        stamp: Stamp(t),
        odom_from_base: Pose2::default(),
        v: 0.0,
        omega: 0.0,
    };
    assert_eq!(s.on_input(Input::Odometry(odom(1.0))), Ok(()));
    // Time going backwards.
    assert!(matches!(
        s.on_input(Input::Odometry(odom(0.5))),
        Err(InputError::Odometry(OdomError::StaleStamp { .. }))
    ));
    let imu = ImuSample {
        stamp: Stamp(1.0),
        yaw_rate: f64::NAN,
        accel_x: 0.0,
    };
    assert_eq!(
        s.on_input(Input::Imu(imu)),
        Err(InputError::Imu(OdomError::NonFinite))
    );
    let scan = LaserScan {
        stamp: Stamp(f64::NAN),
        angle_min: 0.0,
        angle_increment: 0.01,
        range_min: 0.1,
        range_max: 10.0,
        ranges: vec![1.0; 10],
    };
    assert_eq!(s.on_input(Input::Scan(scan)), Err(InputError::Scan));
    assert_eq!(
        s.on_input(Input::TagAtPixel {
            u: f64::NAN,
            v: 1.0
        }),
        Err(InputError::Tag(TagError::NonFinitePixel))
    );
    assert_eq!(
        s.on_input(Input::TagImageTrack(42)),
        Err(InputError::Tag(TagError::UnknownTrack(42)))
    );
    let r = s.tick(Stamp(1.1));
    assert_eq!(
        (
            r.rejected_inputs.odometry,
            r.rejected_inputs.imu,
            r.rejected_inputs.scans,
            r.rejected_inputs.tags
        ),
        (1, 1, 1, 2)
    );
    assert_eq!(r.rejected_inputs.total(), 5);
    // Counted once: the next tick starts from zero.
    assert_eq!(s.tick(Stamp(1.2)).rejected_inputs.total(), 0);
}

#[test]
fn an_initial_pose_moves_the_belief_and_a_non_finite_one_is_refused() {
    let world = World::corridor(1, 3);
    let mut s = stack(&world);
    let before = s.tick(Stamp(0.1)).map_from_base;
    assert!(before.translation().distance(Point2::new(1.0, 0.0)) < 0.5);
    assert_eq!(
        s.on_input(Input::InitialPose {
            map_from_base: Pose2::new(f64::NAN, 0.0, 0.0)
        }),
        Err(InputError::InitialPose)
    );
    assert_eq!(s.set_initial_pose(Pose2::new(10.0, 0.5, 0.0)), Ok(()));
    let after = s.tick(Stamp(0.2)).map_from_base;
    assert!(
        after.translation().distance(Point2::new(10.0, 0.5)) < 0.5,
        "{after:?}"
    );
}

#[test]
fn a_tick_record_round_trips_through_json_with_the_planners_samples() {
    let mut world = World::corridor(1, 3);
    let mut s = stack(&world);
    let start = Pose2::new(1.0, 0.0, 0.0);
    let mut last = None;
    let mut tagged = false;
    for k in 1..=30 {
        let t = 0.1 * k as f64;
        if k > 10 && !tagged {
            // Click on the walker's box, as the operator would (then the planner samples).
            let p = start.inverse() * world.walkers[0].at(t);
            if let Some((u, v)) = synthetic::project(&world.camera, p, 0.3) {
                tagged = s.on_input(Input::TagAtPixel { u, v: v - 5.0 }).is_ok();
            }
        }
        feed_standing(&mut s, &mut world, t, start);
        last = Some(s.tick(Stamp(t)));
    }
    assert!(tagged, "the walker was tagged");
    let r = last.expect("ticks");
    assert!(
        !r.plan.sampled.is_empty(),
        "the planner's candidates are recorded"
    );
    assert!(r
        .plan
        .sampled
        .iter()
        .any(|c| !c.scores.is_empty() && !c.trajectory.is_empty()));
    let json = serde_json::to_string(&r).expect("serialise");
    let back: TickRecord = serde_json::from_str(&json).expect("deserialise");
    assert_eq!(back, r);
    let small = r.plan.clone().without_samples();
    assert!(small.sampled.is_empty() && small.chosen == r.plan.chosen);
    assert_eq!(r.plan.clone_without_samples(), small);
    let plain = TickRecord {
        plan: small,
        ..r.clone()
    };
    assert_eq!(r.clone_without_samples(), plain);
}

#[test]
fn a_stack_told_not_to_record_samples_records_what_without_samples_leaves() {
    // Two stacks on the same inputs, one recording every candidate and one only the chosen:
    // tick for tick the second's record is the first's without its samples.
    let mut world_a = World::corridor(1, 3);
    let mut world_b = World::corridor(1, 3);
    let (mut a, mut b) = (stack(&world_a), stack(&world_b));
    b.set_record_samples(false);
    let start = Pose2::new(1.0, 0.0, 0.0);
    let mut tagged = false;
    let mut chosen = 0;
    for k in 1..=30 {
        let t = 0.1 * k as f64;
        if k > 10 && !tagged {
            let p = start.inverse() * world_a.walkers[0].at(t);
            if let Some((u, v)) = synthetic::project(&world_a.camera, p, 0.3) {
                let click = Input::TagAtPixel { u, v: v - 5.0 };
                tagged = a.on_input(click.clone()).is_ok();
                assert_eq!(b.on_input(click).is_ok(), tagged);
            }
        }
        feed_standing(&mut a, &mut world_a, t, start);
        feed_standing(&mut b, &mut world_b, t, start);
        let (ra, rb) = (a.tick(Stamp(t)), b.tick(Stamp(t)));
        chosen += usize::from(ra.plan.chosen.is_some());
        assert!(rb.plan.sampled.is_empty());
        assert_eq!(rb, ra.clone_without_samples(), "tick {k}");
    }
    assert!(tagged && chosen > 0, "the planner chose candidates");
}

#[test]
fn non_physical_detections_are_dropped_at_the_input_edge() {
    use tagalong_core::{Detection, DetectionFrame, PixelBox};
    let world = World::corridor(1, 3);
    let mut s = stack(&world);
    let det = |bbox: PixelBox, score: f64| Detection {
        bbox,
        score,
        class_id: 0,
        embedding: None,
    };
    let good = PixelBox::from_tlwh(600.0, 200.0, 60.0, 200.0);
    let frame = DetectionFrame {
        stamp: Stamp(0.05),
        image_width: 1280,
        image_height: 720,
        detections: vec![
            det(good, 0.9),
            // Far outside the image, absurdly large, a NaN score, a score above 1.
            det(PixelBox::from_tlwh(1e300, 0.0, 10.0, 10.0), 0.9),
            det(PixelBox::from_tlwh(0.0, 0.0, 60.0, 1e300), 0.9),
            det(PixelBox::from_tlwh(100.0, 200.0, 60.0, 200.0), f64::NAN),
            det(PixelBox::from_tlwh(300.0, 200.0, 60.0, 200.0), 7.0),
        ],
    };
    s.on_input(Input::Detections(frame))
        .expect("the frame itself is valid");
    s.tick(Stamp(0.1));
    let tracks = s.perception().deepsort().tracks();
    assert_eq!(tracks.len(), 1, "only the physical box starts a track");
    assert_eq!(tracks[0].last_box, good);
}

/// A tick after an absurd clock jump (found by the `stack_inputs` fuzz target: a tick at
/// ≈ 1e300 s with a person tracked): the person EKF is never predicted across a jump (its
/// covariance would overflow); the robot stops.
#[test]
fn a_tick_after_an_absurd_clock_jump_prunes_people_instead_of_overflowing() {
    let mut world = World::corridor(1, 3);
    let mut s = stack(&world);
    let start = Pose2::new(1.0, 0.0, 0.0);
    for k in 1..=20 {
        let t = 0.1 * k as f64;
        let (frame, _) = world.frame(t, start, &[]);
        let _ = s.on_input(Input::Detections(frame));
        let _ = s.on_input(Input::Scan(world.scan(t, start, &[])));
        s.tick(Stamp(t));
    }
    assert!(
        !s.perception().people().is_empty(),
        "the walker is tracked before the jump"
    );
    // Beyond MAX_STAMP_S perception does not move at all; the robot stops (stale inputs).
    for now in [1e300, f64::MAX] {
        let r = s.tick(Stamp(now));
        assert_eq!(r.command, tagalong_core::Twist::STOP);
    }
    // A jump within it (a year): coasted in two steps, so the tracks are pruned.
    let r = s.tick(Stamp(3.2e7));
    assert!(r.people.is_empty(), "tracks pruned after the jump");
    assert_eq!(r.command, tagalong_core::Twist::STOP);
}

/// Drive the synthetic corridor for `ticks` ticks from tick `from`, tagging the walker once
/// it is in view, with `before(k)` handing in operator inputs before tick k.
fn drive(
    s: &mut Stack,
    world: &mut World,
    ticks: std::ops::RangeInclusive<usize>,
    mut before: impl FnMut(usize, &mut Stack),
) -> Vec<TickRecord> {
    let start = Pose2::new(1.0, 0.0, 0.0);
    let mut out = Vec::new();
    for k in ticks {
        let t = 0.1 * k as f64;
        if k > 10 && s.perception().target_person_id().is_none() {
            let p = start.inverse() * world.walkers[0].at(t);
            if let Some((u, v)) = synthetic::project(&world.camera, p, 0.3) {
                let _ = s.on_input(Input::TagAtPixel { u, v: v - 5.0 });
            }
        }
        before(k, s);
        feed_standing(s, world, t, start);
        out.push(s.tick(Stamp(t)));
    }
    out
}

#[test]
fn the_operators_stop_zeros_the_command_through_the_supervisor_until_resumed() {
    use tagalong_planning::SafetyState;
    let mut world = World::corridor(1, 3);
    let mut s = stack(&world);
    let records = drive(&mut s, &mut world, 1..=60, |k, s| {
        if k == 35 {
            assert_eq!(s.on_input(Input::OperatorStop), Ok(()));
        }
        if k == 45 {
            assert_eq!(s.on_input(Input::OperatorResume), Ok(()));
        }
    });
    let moving = |r: &TickRecord| r.command.v.abs() + r.command.omega.abs() > 1e-6;
    // The walker is followed before the stop: the planner commands motion.
    assert!(
        records[20..34].iter().any(moving),
        "the robot moves before the stop"
    );
    for r in &records[34..44] {
        assert_eq!(r.safety, SafetyState::OperatorStop, "at {}", r.stamp.secs());
        assert_eq!(r.command, tagalong_core::Twist::STOP);
        // Perception keeps running while stopped.
        assert!(r.target.estimate.is_some(), "the target is still tracked");
    }
    assert!(records[44..]
        .iter()
        .all(|r| r.safety != SafetyState::OperatorStop));
    assert!(
        records[44..].iter().any(moving),
        "the robot moves after resume"
    );
    assert!(!s.operator_stopped());
}

/// `ticks` camera frames and scans of `world` from a robot standing at (1, 0); returns the
/// last stamp.
fn see_the_walkers(s: &mut Stack, world: &mut World, ticks: u32) -> f64 {
    let start = Pose2::new(1.0, 0.0, 0.0);
    let mut t = 0.0;
    for k in 1..=ticks {
        t = 0.1 * f64::from(k);
        let (frame, _) = world.frame(t, start, &[]);
        let _ = s.on_input(Input::Detections(frame));
        let _ = s.on_input(Input::Scan(world.scan(t, start, &[])));
        s.tick(Stamp(t));
    }
    t
}

#[test]
fn a_map_click_tags_the_person_nearest_it_and_a_click_on_nobody_says_why() {
    let mut world = World::corridor(3, 3);
    let mut s = stack(&world);
    let t = see_the_walkers(&mut s, &mut world, 12);
    assert_eq!(
        s.on_input(Input::TagAtMap {
            x: f64::NAN,
            y: 0.0
        }),
        Err(InputError::Tag(TagError::NonFinitePoint))
    );
    // Far from both walkers: refused, with the distance to the nearest.
    let far = s.on_input(Input::TagAtMap { x: 25.0, y: -1.0 });
    match far {
        Err(InputError::Tag(TagError::NoPersonNearPoint {
            radius_m,
            nearest_m: Some(d),
            ..
        })) => assert!(radius_m == 1.5 && d > 1.5, "{far:?}"),
        other => panic!("expected NoPersonNearPoint, got {other:?}"),
    }
    assert!(!s.perception().target().estimate.is_some());
    // A click 0.6 m beside walker 2 (5 m ahead of walker 0) tags walker 2, not walker 0.
    let w1 = world.walkers[2].at(t);
    assert_eq!(
        s.on_input(Input::TagAtMap {
            x: w1.x + 0.6,
            y: w1.y
        }),
        Ok(())
    );
    let est = s.perception().target().estimate.expect("target tracked");
    let w0 = world.walkers[0].at(t);
    assert!(
        est.position.distance(w1) < 0.5 && est.position.distance(w0) > 1.0,
        "target at {:?}, walker 2 at {w1:?}, walker 0 at {w0:?}",
        est.position
    );
}

#[test]
fn a_person_picked_by_its_lidar_id_becomes_the_target_under_that_id() {
    let mut world = World::corridor(3, 3);
    let mut s = stack(&world);
    let t = see_the_walkers(&mut s, &mut world, 12);
    assert_eq!(
        s.on_input(Input::TagPerson(9999)),
        Err(InputError::Tag(TagError::UnknownPerson(9999)))
    );
    let w2 = world.walkers[2].at(t);
    let person = s
        .perception()
        .people()
        .into_iter()
        .min_by(|a, b| a.position.distance(w2).total_cmp(&b.position.distance(w2)))
        .expect("people tracked");
    assert!(person.position.distance(w2) < 0.5);
    assert_eq!(s.on_input(Input::TagPerson(person.id)), Ok(()));
    assert_eq!(s.perception().target_person_id(), Some(person.id));
}

/// The robot drives down the corridor; one stack gets every message in stamp order, the other
/// gets the wheel odometry 30 ms late (its driver's latency), after gyro messages stamped
/// later. The late ones are fused in their place: none is rejected, and the localisation ends
/// where the in-order stack's does. Without the reorder window each of them was stale.
#[test]
fn wheel_odometry_arriving_after_later_imu_messages_is_not_lost() {
    let run = |latency: f64, window: f64| -> (u32, Pose2) {
        let mut world = World::corridor(0, 3);
        let mut cfg = StackConfig::default();
        cfg.odometry.reorder_window_s = window;
        let start = Pose2::new(1.0, 0.0, 0.0);
        let mut s = Stack::new(cfg, world.grid.clone(), corridor_topo(), start);
        let v = 0.3;
        let at = |t: f64| Pose2::new(1.0 + v * t, 0.0, 0.0);
        // (arrival, order, input): wheel at 50 Hz, IMU at 100 Hz, scans and ticks at 10 Hz.
        let mut events: Vec<(f64, u8, Option<Input>)> = Vec::new();
        for k in 1..=150 {
            let t = k as f64 * 0.02 - 0.003;
            let m = WheelOdometry {
                stamp: Stamp(t),
                odom_from_base: Pose2::new(v * t, 0.0, 0.0),
                v,
                omega: 0.0,
            };
            events.push((t + latency, 0, Some(Input::Odometry(m))));
        }
        for k in 1..=300 {
            let t = k as f64 * 0.01 - 0.001;
            let m = ImuSample {
                stamp: Stamp(t),
                yaw_rate: 0.0,
                accel_x: 0.0,
            };
            events.push((t, 0, Some(Input::Imu(m))));
        }
        for k in 1..=30 {
            let t = k as f64 * 0.1;
            events.push((t, 1, None));
        }
        events.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let (mut rejected, mut last) = (0, start);
        for (t, _, input) in events {
            match input {
                Some(i) => {
                    let _ = s.on_input(i);
                }
                None => {
                    let _ = s.on_input(Input::Scan(world.scan(t, at(t), &[])));
                    let r = s.tick(Stamp(t));
                    rejected += r.rejected_inputs.odometry;
                    last = r.map_from_base;
                }
            }
        }
        (rejected, last)
    };
    let (none, in_order) = run(0.0, 0.25);
    assert_eq!(none, 0);
    let (rejected, late) = run(0.03, 0.25);
    assert_eq!(rejected, 0, "late wheel messages rejected");
    assert!(
        late.translation().distance(in_order.translation()) < 0.01,
        "{late:?} vs {in_order:?}"
    );
    let (stale, _) = run(0.03, 0.0);
    assert!(stale > 100, "without the window: {stale} rejected");
}
