//! Snapshots and the timeline built from a real stack's ticks (the synthetic corridor): the
//! target's track id is one of the people's ids, the sampled rollouts are thinned, the
//! operator's stop shows as the safety state and on the timeline, the camera view carries
//! the frame's boxes and the image tracks.

use tagalong_core::{Pose2, Stamp, WheelOdometry};
use tagalong_dashboard::snapshot::{CameraView, EventKind, Scene, SnapshotOptions, Timeline};
use tagalong_dashboard::Snapshot;
use tagalong_maps::fixture::corridor_topo;
use tagalong_runtime::{Input, Stack, StackConfig};
use tagalong_tracking::perception::synthetic::{self, World};

#[test]
fn snapshots_of_a_running_stack_name_the_target_among_the_people_and_the_timeline_follows() {
    let mut world = World::corridor(1, 3);
    let topo = corridor_topo();
    let scene = Scene::new("corridor", &world.grid, &topo);
    assert_eq!(scene.cells.chars().count(), scene.width * scene.height);
    assert!(scene.cells.contains('#') && scene.cells.contains('.'));
    assert_eq!(scene.lanes.len(), 1);

    let start = Pose2::new(1.0, 0.0, 0.0);
    let mut s = Stack::new(StackConfig::default(), world.grid.clone(), topo, start);
    let mut timeline = Timeline::default();
    let opts = SnapshotOptions::default();
    let mut snaps = Vec::new();
    let mut camera = None;
    for k in 1..=50 {
        let t = 0.1 * k as f64;
        if k == 11 {
            let p = start.inverse() * world.walkers[0].at(t);
            let (u, v) = synthetic::project(&world.camera, p, 0.3).expect("in view");
            s.on_input(Input::TagAtPixel { u, v: v - 5.0 })
                .expect("tagged");
        }
        if k == 30 {
            s.on_input(Input::OperatorStop).unwrap();
        }
        if k == 40 {
            s.on_input(Input::OperatorResume).unwrap();
        }
        let _ = s.on_input(Input::Odometry(WheelOdometry {
            stamp: Stamp(t),
            odom_from_base: Pose2::default(),
            v: 0.0,
            omega: 0.0,
        }));
        let (frame, _) = world.frame(t, start, &[]);
        let _ = s.on_input(Input::Detections(frame.clone()));
        let _ = s.on_input(Input::Scan(world.scan(t, start, &[])));
        let tick = s.tick(Stamp(t));
        timeline.observe(&tick);
        let mut snap = Snapshot::from_tick(&tick, &opts);
        snap.camera = Some(CameraView::new(&frame, s.perception().image_tracks()));
        snap.events = timeline.recent(50);
        assert!(snap.plan.sampled.len() <= opts.max_sampled);
        assert!(snap.plan.sampled_total >= snap.plan.sampled.len());
        camera = snap.camera.clone();
        snaps.push(snap);
    }
    let last = snaps.last().unwrap();
    let id = last.target.track_id.expect("the target has a person track");
    assert_eq!(last.target.state, "tracking");
    let p = last
        .people
        .iter()
        .find(|p| p.id == id)
        .expect("the target is among the people");
    assert!(p.is_target);
    assert_eq!(last.people.iter().filter(|p| p.is_target).count(), 1);
    assert!(
        last.plan.sampled_total > opts.max_sampled,
        "the planner sampled"
    );
    assert!(snaps[29..39]
        .iter()
        .all(|s| s.safety.state == "operator_stop" && s.command == [0.0, 0.0]));
    let kinds: Vec<EventKind> = last.events.iter().map(|e| e.kind).collect();
    assert_eq!(
        kinds,
        vec![EventKind::Tagged, EventKind::Stopped, EventKind::Resumed],
        "{:?}",
        last.events
    );
    let cam = camera.expect("camera");
    assert!(!cam.detections.is_empty());
    assert!(cam.tracks.iter().any(|t| t.is_target && t.confirmed));
    // The JSON has the API's names.
    let v: serde_json::Value = serde_json::to_value(last).unwrap();
    for key in [
        "t", "robot", "safety", "target", "people", "plan", "camera", "events",
    ] {
        assert!(v.get(key).is_some(), "{key}");
    }
    assert!(v["target"]["track_id"].is_u64() && v["people"][0]["id"].is_u64());
}

#[test]
fn the_timeline_names_losses_and_reacquisitions_and_keeps_the_newest() {
    use tagalong_tracking::target::TargetState;
    let mut world = World::corridor(1, 3);
    let start = Pose2::new(1.0, 0.0, 0.0);
    let topo = corridor_topo();
    let mut s = Stack::new(StackConfig::default(), world.grid.clone(), topo, start);
    let (frame, _) = world.frame(0.1, start, &[]);
    let _ = s.on_input(Input::Detections(frame));
    let mut tick = s.tick(Stamp(0.1));
    let mut tl = Timeline::new(3);
    for (k, st) in [
        TargetState::Untagged,
        TargetState::Tracking,
        TargetState::Coasting,
        TargetState::Lost,
        TargetState::Searching,
        TargetState::Reacquired,
    ]
    .into_iter()
    .enumerate()
    {
        tick.stamp = Stamp(k as f64);
        tick.target.state = st;
        tl.observe(&tick);
    }
    let kinds: Vec<EventKind> = tl.recent(10).iter().map(|e| e.kind).collect();
    assert_eq!(
        kinds,
        vec![EventKind::Lost, EventKind::Searching, EventKind::Reacquired],
        "the newest three"
    );
}
