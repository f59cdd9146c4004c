//! Contract tests of the predictors on hand-built graphs.

mod common;

use common::*;
use std::f64::consts::{FRAC_PI_2, PI};
use tagalong_core::{CameraIntrinsics, NodeKind, Point2, Pose2, PursuitGoal, Stamp, WalkingSide};
use tagalong_prediction::{
    make_predictor, BeliefPredictor, HypothesisStatus, MapPredictor, Prediction, PredictionConfig,
    Predictor, PredictorKind, PursuitBranch, PursuitMode, PursuitTiming, SearchPhase,
};

fn run_once(
    p: &mut dyn Predictor,
    map: &tagalong_core::TopoMap,
    grid: &tagalong_core::OccupancyGrid,
    lost: &tagalong_prediction::LostTarget,
    robot: Pose2,
    t: f64,
) -> Prediction {
    let cam = CameraIntrinsics::default();
    let o = obs(lost.stamp.0, robot, None, &cam, &[]);
    p.on_lost(lost, map, grid, &o);
    let o = obs(t, robot, None, &cam, &[]);
    p.update(map, grid, &o)
}

#[test]
fn straight_corridor_gives_one_hypothesis() {
    let map = corridor(WalkingSide::Left);
    let lost = lost(0.0, 5.0, 0.5, 0.0, 1.2);
    let mut p = MapPredictor::new(PredictionConfig::default());
    let pred = run_once(
        &mut p,
        &map,
        &open_grid(),
        &lost,
        Pose2::new(2.0, 0.0, 0.0),
        0.1,
    );
    assert_eq!(pred.hypotheses.len(), 1);
    let h = &pred.hypotheses[0];
    assert_eq!(h.lanes, vec![0]);
    assert_eq!(pred.mode, PursuitMode::Pursuing);
    let PursuitGoal::Path { points } = &pred.goal else {
        panic!("map pursues a path: {pred:?}")
    };
    assert_eq!(points, &h.points);
    // Timed at the person's speed: 12 m in 10 s, ending 12 m ahead.
    let last = h.points.last().unwrap();
    assert!((last.position.x - 17.0).abs() < 1e-6, "{last:?}");
    assert!((last.stamp.0 - 10.0).abs() < 1e-6);
}

#[test]
fn lanes_sit_on_the_configured_walking_side() {
    for (side, y) in [(WalkingSide::Left, 0.5), (WalkingSide::Right, -0.5)] {
        let map = corridor(side);
        let lost = lost(0.0, 5.0, 0.0, 0.0, 1.2);
        let mut p = MapPredictor::new(PredictionConfig::default());
        let pred = run_once(
            &mut p,
            &map,
            &open_grid(),
            &lost,
            Pose2::new(2.0, 0.0, 0.0),
            0.1,
        );
        for tp in &pred.hypotheses[0].points {
            assert!((tp.position.y - y).abs() < 1e-9, "{side:?}: {tp:?}");
        }
        // Walking west, the walking line is on the other side of the centre line.
        let lost_w = tagalong_prediction::LostTarget {
            heading: PI,
            ..lost
        };
        let pred = run_once(
            &mut p,
            &map,
            &open_grid(),
            &lost_w,
            Pose2::new(8.0, 0.0, PI),
            0.1,
        );
        let h = &pred.hypotheses[0];
        assert!(
            h.points.iter().all(|tp| (tp.position.y + y).abs() < 1e-9),
            "{side:?} west"
        );
        assert!(h.points.last().unwrap().position.x < 1.0);
    }
}

#[test]
fn search_stops_at_the_length_limit() {
    // A 100 m corridor of 10 m lanes.
    let names: Vec<String> = (0..=10).map(|i| format!("n{i}")).collect();
    let nodes = (0..=10)
        .map(|i| node(&names[i], 10.0 * i as f64, 0.0, NodeKind::Waypoint))
        .collect();
    let pairs: Vec<(&str, &str)> = (0..10)
        .map(|i| (names[i].as_str(), names[i + 1].as_str()))
        .collect();
    let map = build(WalkingSide::Left, nodes, two_way(&pairs));
    let mut cfg = PredictionConfig::default();
    cfg.lanes.max_path_length_m = 12.0;
    cfg.lanes.horizon_s = 100.0;
    let lost = lost(0.0, 3.0, 0.5, 0.0, 1.0);
    let mut p = MapPredictor::new(cfg);
    let pred = run_once(
        &mut p,
        &map,
        &open_grid(),
        &lost,
        Pose2::new(0.0, 0.0, 0.0),
        0.1,
    );
    assert_eq!(pred.hypotheses.len(), 1);
    let h = &pred.hypotheses[0];
    assert_eq!(
        h.lanes,
        vec![0, 2],
        "crosses one node, stops in the second lane"
    );
    let path: f64 = h
        .points
        .windows(2)
        .map(|w| w[0].position.distance(w[1].position))
        .sum();
    assert!((path - 12.0).abs() < 1e-6, "path length {path}");
    // And the horizon caps it too: 1 m/s over 4 s.
    let mut cfg = PredictionConfig::default();
    cfg.lanes.horizon_s = 4.0;
    cfg.lanes.min_speed_mps = 0.5;
    let mut p = MapPredictor::new(cfg);
    let pred = run_once(
        &mut p,
        &map,
        &open_grid(),
        &lost,
        Pose2::new(0.0, 0.0, 0.0),
        0.1,
    );
    let last = pred.hypotheses[0].points.last().unwrap().position;
    assert!((last.x - 7.0).abs() < 1e-6, "{last:?}");
}

#[test]
fn cycles_in_the_graph_do_not_loop_forever() {
    // A one-way square loop and a 6×6 two-way lattice, searched with no length limit to speak of.
    let loop_map = build(
        WalkingSide::Left,
        vec![
            node("a", 0.0, 0.0, NodeKind::Corner),
            node("b", 10.0, 0.0, NodeKind::Corner),
            node("c", 10.0, 10.0, NodeKind::Corner),
            node("d", 0.0, 10.0, NodeKind::Corner),
        ],
        one_way(&[("a", "b"), ("b", "c"), ("c", "d"), ("d", "a")]),
    );
    let mut cfg = PredictionConfig::default();
    cfg.lanes.max_path_length_m = 1e6;
    cfg.lanes.horizon_s = 1e6;
    let lost = lost(0.0, 2.0, 0.5, 0.0, 1.0);
    for kind in [PredictorKind::Map, PredictorKind::Belief] {
        let mut p = make_predictor(kind, &cfg);
        let pred = run_once(
            p.as_mut(),
            &loop_map,
            &open_grid(),
            &lost,
            Pose2::new(0.0, 0.0, 0.0),
            0.1,
        );
        let fwd = pred
            .hypotheses
            .iter()
            .find(|h| h.lanes.first() == Some(&0))
            .unwrap();
        assert_eq!(
            fwd.lanes,
            vec![0, 1, 2],
            "{kind}: around once, stops before the start node"
        );
    }
    let names: Vec<String> = (0..36).map(|i| format!("n{i}")).collect();
    let nodes = (0..36)
        .map(|i| {
            node(
                &names[i],
                5.0 * (i % 6) as f64,
                5.0 * (i / 6) as f64,
                NodeKind::Intersection,
            )
        })
        .collect();
    let mut pairs = Vec::new();
    for i in 0..36 {
        if i % 6 < 5 {
            pairs.push((names[i].as_str(), names[i + 1].as_str()));
        }
        if i / 6 < 5 {
            pairs.push((names[i].as_str(), names[i + 6].as_str()));
        }
    }
    let lattice = build(WalkingSide::Left, nodes, two_way(&pairs));
    let lost = tagalong_prediction::LostTarget {
        position: Point2::new(2.0, 0.5),
        ..lost
    };
    let mut p = MapPredictor::new(cfg.clone());
    let pred = run_once(
        &mut p,
        &lattice,
        &open_grid(),
        &lost,
        Pose2::new(0.0, 0.0, 0.0),
        0.1,
    );
    assert!(!pred.hypotheses.is_empty() && pred.hypotheses.len() <= cfg.lanes.max_hypotheses);
    for h in &pred.hypotheses {
        let mut nodes: Vec<usize> = h.lanes.iter().map(|&l| lattice.lanes[l].to).collect();
        nodes.sort_unstable();
        let n = nodes.len();
        nodes.dedup();
        assert_eq!(nodes.len(), n, "a branch never revisits a node");
    }
}

#[test]
fn heading_against_a_one_way_lane_is_handled() {
    let map = build(
        WalkingSide::Left,
        vec![
            node("a", 0.0, 0.0, NodeKind::End),
            node("b", 20.0, 0.0, NodeKind::End),
        ],
        one_way(&[("a", "b")]),
    );
    // Walking west against the eastbound lane, on the walking side of westbound travel.
    let lost = lost(0.0, 12.0, -0.5, PI, 1.0);
    for kind in [PredictorKind::Map, PredictorKind::Belief] {
        let mut p = make_predictor(kind, &PredictionConfig::default());
        let pred = run_once(
            p.as_mut(),
            &map,
            &open_grid(),
            &lost,
            Pose2::new(15.0, 0.0, PI),
            0.1,
        );
        let h = pred
            .hypotheses
            .iter()
            .max_by(|a, b| a.weight.total_cmp(&b.weight))
            .unwrap();
        assert_eq!(h.lanes, vec![0], "{kind}");
        let (first, last) = (h.points[0].position, h.points.last().unwrap().position);
        assert!(
            last.x < first.x - 5.0,
            "{kind}: follows the heading west, {first:?} → {last:?}"
        );
        assert!(h.points.iter().all(|p| (p.position.y + 0.5).abs() < 1e-9));
    }
}

#[test]
fn t_junction_from_the_stem_gives_the_two_turns() {
    let (map, grid) = tee();
    let lost = lost(0.0, -0.5, -3.0, FRAC_PI_2, 1.2);
    let robot = Pose2::new(-0.5, -8.0, FRAC_PI_2);
    let mut p = MapPredictor::new(PredictionConfig::default());
    let pred = run_once(&mut p, &map, &grid, &lost, robot, 0.1);
    assert_eq!(pred.hypotheses.len(), 2);
    let ends: Vec<Point2> = pred
        .hypotheses
        .iter()
        .map(|h| h.points.last().unwrap().position)
        .collect();
    assert!(
        ends.iter().any(|e| e.x < -5.0) && ends.iter().any(|e| e.x > 5.0),
        "{ends:?}"
    );
    assert!(pred
        .hypotheses
        .iter()
        .all(|h| h.status == HypothesisStatus::Active));
    let mut b = BeliefPredictor::new(PredictionConfig::default());
    let pred = run_once(&mut b, &map, &grid, &lost, robot, 0.1);
    let turns: Vec<f64> = pred
        .hypotheses
        .iter()
        .filter(|h| h.lanes.len() == 2 && h.lanes[0] == 0)
        .map(|h| h.weight)
        .collect();
    assert_eq!(turns.len(), 2);
    assert!(
        (turns[0] - turns[1]).abs() < 1e-12,
        "a T from the stem is 50/50: {turns:?}"
    );
}

/// The person is lost just before the crossing, walking east; the robot is 3.5 m behind.
fn crossing_case(camera_range: f64, kind: PredictorKind) -> Prediction {
    let (map, grid) = crossing();
    let lost = lost(0.0, 9.5, 0.5, 0.0, 1.2);
    let cam = CameraIntrinsics::default();
    let robot = Pose2::new(6.0, 0.0, 0.0);
    let mut o = obs(0.0, robot, None, &cam, &[]);
    o.camera_range_m = camera_range;
    let mut p = make_predictor(kind, &PredictionConfig::default());
    p.on_lost(&lost, &map, &grid, &o);
    o.stamp = Stamp(0.1);
    p.update(&map, &grid, &o)
}

fn straight_of(pred: &Prediction) -> &tagalong_prediction::Hypothesis {
    // Lane 2 is j → e.
    pred.hypotheses
        .iter()
        .find(|h| h.lanes.get(1) == Some(&2))
        .expect("a straight branch")
}

#[test]
fn straight_branch_in_line_of_sight_is_dropped_by_map() {
    let pred = crossing_case(10.0, PredictorKind::Map);
    assert_eq!(pred.hypotheses.len(), 3, "straight, left, right");
    assert_eq!(straight_of(&pred).status, HypothesisStatus::Deprioritised);
    assert_eq!(straight_of(&pred).weight, 0.0);
    let PursuitGoal::Path { points } = &pred.goal else {
        panic!("{pred:?}")
    };
    let end = points.last().unwrap().position;
    assert!(end.y.abs() > 5.0, "the chosen branch turns: {end:?}");
    // Out of the camera's range, the rule does not apply: the straight branch is chosen.
    let far = crossing_case(2.0, PredictorKind::Map);
    assert_eq!(straight_of(&far).status, HypothesisStatus::Active);
    let PursuitGoal::Path { points } = &far.goal else {
        panic!("{far:?}")
    };
    assert!(points.last().unwrap().position.x > 15.0);
}

#[test]
fn straight_branch_in_line_of_sight_is_down_weighted_by_belief() {
    let seen = crossing_case(10.0, PredictorKind::Belief);
    let unseen = crossing_case(2.0, PredictorKind::Belief);
    let (s, u) = (straight_of(&seen), straight_of(&unseen));
    assert_eq!(s.status, HypothesisStatus::Deprioritised);
    assert_eq!(u.status, HypothesisStatus::Active);
    assert!(s.weight < 0.5 * u.weight, "{} vs {}", s.weight, u.weight);
    let total: f64 = seen.hypotheses.iter().map(|h| h.weight).sum();
    assert!((total - 1.0).abs() < 1e-9);
}

/// The T from the stem, the person lost at the mouth; at t = 2 s the robot stands at the
/// junction looking west (`look_west`) or stays in the stem looking north.
fn tee_belief(look_west: bool) -> (Prediction, Prediction) {
    let (map, grid) = tee();
    let lost = lost(0.0, -0.5, -1.5, FRAC_PI_2, 1.2);
    let cam = CameraIntrinsics::default();
    let scan = open_scan(2.0);
    let mut cfg = PredictionConfig::default();
    cfg.viewpoint.robot_speed_mps = 1.0;
    // People here mostly turn left (west).
    cfg.belief.turn_priors.intersection.left = 0.6;
    cfg.belief.turn_priors.intersection.right = 0.15;
    // A well-known walking speed: with the default spread the slowest walkers would still be
    // in the stem beside the robot, outside the camera's view (see
    // `cells_keep_the_walkers_a_look_came_too_early_for`).
    narrow_speeds(&mut cfg);
    let mut p = BeliefPredictor::new(cfg);
    let stem = Pose2::new(-0.3, -3.0, FRAC_PI_2);
    p.on_lost(&lost, &map, &grid, &obs(0.0, stem, None, &cam, &[]));
    // Without a scan, nothing is seen empty.
    let first = if look_west {
        p.update(
            &map,
            &grid,
            &obs(2.0, Pose2::new(0.0, 0.0, PI), Some(&scan), &cam, &[]),
        )
    } else {
        p.update(&map, &grid, &obs(2.0, stem, None, &cam, &[]))
    };
    let then = p.update(&map, &grid, &obs(2.1, stem, None, &cam, &[]));
    (first, then)
}

fn narrow_speeds(cfg: &mut PredictionConfig) {
    cfg.belief.speed_sigma_rel = 0.02;
    cfg.belief.speed_sigma_mps = 0.02;
}

/// A belief predictor that lost, at t = 0, a person walking north up the tee's stem at
/// 1.2 m/s, 1.5 m short of the junction (the robot further down the stem, no scan).
fn lost_in_the_tees_stem(
    cfg: PredictionConfig,
) -> (
    tagalong_core::TopoMap,
    tagalong_core::OccupancyGrid,
    CameraIntrinsics,
    BeliefPredictor,
) {
    let (map, grid) = tee();
    let cam = CameraIntrinsics::default();
    let mut p = BeliefPredictor::new(cfg);
    let lost = lost(0.0, -0.5, -1.5, FRAC_PI_2, 1.2);
    p.on_lost(
        &lost,
        &map,
        &grid,
        &obs(0.0, Pose2::new(-0.3, -3.0, FRAC_PI_2), None, &cam, &[]),
    );
    (map, grid, cam, p)
}

/// Five updates, t = 2.0 … 2.4 s, from the tee's junction facing `heading` with an open scan
/// (nothing there): the last prediction.
fn look_from_junction(
    p: &mut BeliefPredictor,
    map: &tagalong_core::TopoMap,
    grid: &tagalong_core::OccupancyGrid,
    cam: &CameraIntrinsics,
    heading: f64,
) -> Prediction {
    let mut last = None;
    for k in 0..5 {
        let t = 2.0 + 0.1 * k as f64;
        let scan = open_scan(t);
        last = Some(p.update(
            map,
            grid,
            &obs(t, Pose2::new(0.0, 0.0, heading), Some(&scan), cam, &[]),
        ));
    }
    last.expect("five updates")
}

fn branch(pred: &Prediction, west: bool) -> &tagalong_prediction::Hypothesis {
    // Lanes: 0 s→j, 1 j→s, 2 j→w, 3 w→j, 4 j→e, 5 e→j.
    let lane = if west { 2 } else { 4 };
    pred.hypotheses
        .iter()
        .find(|h| h.lanes == vec![0, lane])
        .unwrap()
}

#[test]
fn negative_information_moves_weight_away_from_a_branch_seen_empty() {
    let (looked, _) = tee_belief(true);
    let (blind, _) = tee_belief(false);
    let (lw, le) = (branch(&looked, true).weight, branch(&looked, false).weight);
    let (bw, be) = (branch(&blind, true).weight, branch(&blind, false).weight);
    assert!(
        (bw / be - 4.0).abs() < 1e-9,
        "unseen branches keep their prior 0.6 : 0.15"
    );
    assert!(lw < 0.5 * bw, "west seen empty: {lw} vs {bw}");
    assert!(le > be, "east gains: {le} vs {be}");
    let total: f64 = looked.hypotheses.iter().map(|h| h.weight).sum();
    assert!((total - 1.0).abs() < 1e-9);
    // Seen empty again and again, the west branch is reported so.
    let mut cfg = PredictionConfig::default();
    narrow_speeds(&mut cfg);
    let (map, grid, cam, mut p) = lost_in_the_tees_stem(cfg);
    let last = look_from_junction(&mut p, &map, &grid, &cam, PI);
    assert_eq!(branch(&last, true).status, HypothesisStatus::SeenEmpty);
    assert_eq!(branch(&last, false).status, HypothesisStatus::Active);
}

#[test]
fn the_lidar_sees_the_places_behind_the_camera_empty_when_asked_to() {
    // The robot east of the tee's junction facing further east: both branches (and the
    // person stopped where lost) are behind the camera, within the scan's sight; back down
    // the stem the person is behind the stem's wall. Only with `lidar_range_m` does the 360°
    // scan, which reaches past the branches with nobody near, count as seeing them empty.
    let statuses_after_looking_away = |lidar_range_m: f64| {
        let mut cfg = PredictionConfig::default();
        narrow_speeds(&mut cfg);
        cfg.belief.lidar_range_m = lidar_range_m;
        let (map, grid, cam, mut p) = lost_in_the_tees_stem(cfg);
        let mut last = None;
        for k in 0..5 {
            let t = 2.0 + 0.1 * k as f64;
            let scan = open_scan(t);
            let pose = Pose2::new(2.5, 0.0, 0.0);
            last = Some(p.update(&map, &grid, &obs(t, pose, Some(&scan), &cam, &[])));
        }
        let last = last.expect("five updates");
        let back = last.hypotheses.iter().find(|h| h.lanes == vec![1]).unwrap();
        (
            branch(&last, true).status,
            branch(&last, false).status,
            back.status,
        )
    };
    use HypothesisStatus::{Active, SeenEmpty};
    assert_eq!(
        statuses_after_looking_away(0.0),
        (Active, Active, Active),
        "the camera alone sees none of it"
    );
    assert_eq!(
        statuses_after_looking_away(8.0),
        (SeenEmpty, SeenEmpty, Active),
        "the scan within 8 m sees both branches empty, not what the wall hides"
    );
    // Within 0.5 m of the LiDAR there is none of it to see.
    assert_eq!(statuses_after_looking_away(0.5), (Active, Active, Active));
}

#[test]
fn a_tracked_person_near_the_prediction_blocks_negative_information() {
    let (map, grid) = tee();
    let cam = CameraIntrinsics::default();
    let lost = lost(0.0, -0.5, -1.5, FRAC_PI_2, 1.2);
    // One walking speed: every cell of the west branch is near that person.
    let mut cfg = PredictionConfig::default();
    narrow_speeds(&mut cfg);
    let mut p = BeliefPredictor::new(cfg);
    let scan = open_scan(2.0);
    p.on_lost(
        &lost,
        &map,
        &grid,
        &obs(0.0, Pose2::new(-0.3, -3.0, FRAC_PI_2), None, &cam, &[]),
    );
    let someone = tagalong_core::TrackedPerson {
        id: 7,
        position: Point2::new(-1.5, -0.5),
        heading: PI,
        speed: 1.0,
        position_cov: [0.1, 0.0, 0.1],
        measured: true,
    };
    let people = [someone];
    let pred = p.update(
        &map,
        &grid,
        &obs(2.0, Pose2::new(0.0, 0.0, PI), Some(&scan), &cam, &people),
    );
    assert!((branch(&pred, true).weight - branch(&pred, false).weight).abs() < 1e-12);
}

#[test]
fn pursued_viewpoint_changes_accordingly() {
    let goal_x = |pred: &Prediction| match &pred.goal {
        PursuitGoal::Point { position } => position.x,
        PursuitGoal::Path { points } => points.last().unwrap().position.x,
        g => panic!("unexpected goal {g:?}"),
    };
    let (_, blind) = tee_belief(false);
    let (_, looked) = tee_belief(true);
    assert_eq!(blind.mode, PursuitMode::Pursuing);
    assert!(
        goal_x(&looked) > goal_x(&blind) + 0.3,
        "after the west branch was seen empty the goal moves east: {:?} vs {:?}",
        looked.goal,
        blind.goal
    );
}

#[test]
fn none_holds() {
    let map = corridor(WalkingSide::Left);
    let cfg = PredictionConfig::default();
    let mut p = make_predictor(PredictorKind::None, &cfg);
    assert_eq!(p.name(), "none");
    let lost = lost(0.0, 5.0, 0.5, 0.0, 1.2);
    for t in [0.1, 5.0, 30.0] {
        let pred = run_once(
            p.as_mut(),
            &map,
            &open_grid(),
            &lost,
            Pose2::new(2.0, 0.0, 0.0),
            t,
        );
        assert_eq!(pred.goal, PursuitGoal::Hold);
        assert_eq!(pred.mode, PursuitMode::Waiting);
    }
    let give_up = cfg.lanes.horizon_s + cfg.search.search_timeout_s;
    let pred = run_once(
        p.as_mut(),
        &map,
        &open_grid(),
        &lost,
        Pose2::IDENTITY,
        give_up,
    );
    assert_eq!(
        (pred.goal, pred.mode),
        (PursuitGoal::Hold, PursuitMode::Spent)
    );
}

#[test]
fn cv_extrapolates() {
    let map = corridor(WalkingSide::Left);
    let cfg = PredictionConfig::default();
    let mut p = make_predictor(PredictorKind::Cv, &cfg);
    let lost = lost(100.0, 5.0, 0.5, FRAC_PI_2, 1.0);
    let pred = run_once(
        p.as_mut(),
        &map,
        &open_grid(),
        &lost,
        Pose2::new(2.0, 0.0, 0.0),
        103.0,
    );
    assert_eq!(
        pred.goal,
        PursuitGoal::Point {
            position: Point2::new(5.0, 3.5)
        }
    );
    let prior = pred.prior.unwrap();
    assert_eq!(prior.hypotheses[0].position, Point2::new(5.0, 3.5));
    let s3 = prior.hypotheses[0].sigma;
    // Clamped to the horizon, the spread still growing.
    let pred = run_once(
        p.as_mut(),
        &map,
        &open_grid(),
        &lost,
        Pose2::new(2.0, 0.0, 0.0),
        130.0,
    );
    let PursuitGoal::Point { position } = pred.goal else {
        panic!()
    };
    assert!(
        position.distance(Point2::new(5.0, 10.5)) < 1e-9,
        "{position:?}"
    );
    assert!(pred.prior.unwrap().hypotheses[0].sigma > s3);
}

#[test]
fn output_is_deterministic() {
    let run = || {
        let (map, grid) = crossing();
        let cam = CameraIntrinsics::default();
        let lost = lost(0.0, 9.5, 0.5, 0.0, 1.2);
        let mut p = BeliefPredictor::new(PredictionConfig::default());
        p.on_lost(
            &lost,
            &map,
            &grid,
            &obs(0.0, Pose2::new(6.0, 0.0, 0.0), None, &cam, &[]),
        );
        (1..=20)
            .map(|k| {
                let t = 0.25 * k as f64;
                let scan = open_scan(t);
                let pose = Pose2::new(6.0 + 0.1 * t, 0.0, 0.3 * t);
                p.update(&map, &grid, &obs(t, pose, Some(&scan), &cam, &[]))
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(run(), run());
}

#[test]
fn belief_falls_back_to_a_named_search_and_is_spent() {
    let map = corridor(WalkingSide::Left);
    let cfg = PredictionConfig::default();
    let lost = lost(0.0, 5.0, 0.5, 0.0, 1.2);
    let cam = CameraIntrinsics::default();
    let mut p = BeliefPredictor::new(cfg.clone());
    let robot = Pose2::new(15.0, 3.0, 0.0);
    p.on_lost(&lost, &map, &open_grid(), &obs(0.0, robot, None, &cam, &[]));
    let t_search = cfg.search.pursue_timeout_s;
    let pred = p.update(&map, &open_grid(), &obs(t_search, robot, None, &cam, &[]));
    assert_eq!(pred.mode, PursuitMode::Searching(SearchPhase::GoToLastSeen));
    assert_eq!(
        pred.goal,
        PursuitGoal::Point {
            position: Point2::new(5.0, 0.5)
        }
    );
    let at_last_seen = Pose2::new(5.0, 0.5, 0.0);
    let pred = p.update(
        &map,
        &open_grid(),
        &obs(t_search + 1.0, at_last_seen, None, &cam, &[]),
    );
    assert_eq!(
        (pred.goal, pred.mode),
        (PursuitGoal::Hold, PursuitMode::Searching(SearchPhase::Scan))
    );
    let t_end = t_search + cfg.search.search_timeout_s;
    let pred = p.update(
        &map,
        &open_grid(),
        &obs(t_end, at_last_seen, None, &cam, &[]),
    );
    assert_eq!(pred.mode, PursuitMode::Spent);
}

/// With `belief_pursuit.search_from = "branch_end"` the search's first leg goes on to the end
/// of the branch pursued, where the person would be by now, instead of back to where they
/// were lost.
#[test]
fn belief_can_search_on_from_the_pursued_branch_end() {
    use tagalong_prediction::SearchFrom;
    let map = corridor(WalkingSide::Left);
    let mut cfg = PredictionConfig::default();
    cfg.belief_pursuit.search_from = SearchFrom::BranchEnd;
    let lost = lost(0.0, 5.0, 0.5, 0.0, 1.2);
    let cam = CameraIntrinsics::default();
    let mut p = BeliefPredictor::new(cfg.clone());
    let robot = Pose2::new(4.0, 0.5, 0.0);
    p.on_lost(&lost, &map, &open_grid(), &obs(0.0, robot, None, &cam, &[]));
    let pursued = p.update(&map, &open_grid(), &obs(0.1, robot, None, &cam, &[]));
    let PursuitGoal::Path { points } = &pursued.goal else {
        panic!("pursuing a path first: {:?}", pursued.goal);
    };
    let end = points.last().expect("a path").position;
    let t_search = cfg.search.pursue_timeout_s;
    let pred = p.update(&map, &open_grid(), &obs(t_search, robot, None, &cam, &[]));
    assert_eq!(pred.mode, PursuitMode::Searching(SearchPhase::GoToLastSeen));
    assert_eq!(pred.goal, PursuitGoal::Point { position: end });
    assert!(end.distance(Point2::new(5.0, 0.5)) > 5.0, "{end:?}");
}

#[test]
fn predictor_kind_round_trips_names() {
    for k in PredictorKind::ALL {
        assert_eq!(k.to_string().parse::<PredictorKind>().unwrap(), k);
        assert_eq!(
            make_predictor(k, &PredictionConfig::default()).name(),
            k.as_str()
        );
    }
    assert!("kalman".parse::<PredictorKind>().is_err());
    assert_eq!(PredictorKind::default(), PredictorKind::Belief);
}

#[test]
fn before_any_loss_predictors_wait() {
    let map = corridor(WalkingSide::Left);
    let cam = CameraIntrinsics::default();
    for k in PredictorKind::ALL {
        let mut p = make_predictor(k, &PredictionConfig::default());
        let pred = p.update(
            &map,
            &open_grid(),
            &obs(1.0, Pose2::IDENTITY, None, &cam, &[]),
        );
        assert_eq!(pred, Prediction::waiting(), "{k}");
    }
}

#[test]
fn belief_seen_empty_everywhere_is_spent_and_searches() {
    let map = corridor(WalkingSide::Left);
    let cam = CameraIntrinsics::default();
    let lost = lost(0.0, 5.0, 0.5, 0.0, 1.2);
    let mut p = BeliefPredictor::new(PredictionConfig::default());
    // The robot 4.5 m behind, looking down the corridor: every hypothesis (walked on, turned
    // back, stopped) is in view.
    let robot = Pose2::new(0.5, 0.0, 0.0);
    p.on_lost(&lost, &map, &open_grid(), &obs(0.0, robot, None, &cam, &[]));
    let mut modes = Vec::new();
    for k in 1..=12 {
        let t = 0.1 * k as f64;
        let scan = open_scan(t);
        let pred = p.update(&map, &open_grid(), &obs(t, robot, Some(&scan), &cam, &[]));
        modes.push(pred.mode);
    }
    assert_eq!(modes[0], PursuitMode::Pursuing);
    assert!(p.hypothesis_mass() < PredictionConfig::default().belief.spent_floor);
    assert_eq!(
        modes.last(),
        Some(&PursuitMode::Searching(SearchPhase::GoToLastSeen)),
        "{modes:?}"
    );
}

#[test]
fn config_file_only_overrides_and_rejects_unknown_fields() {
    let cfg: PredictionConfig =
        toml::from_str("[belief]\nmiss_factor = 0.5\n[lanes]\nhorizon_s = 7.0\n").unwrap();
    assert_eq!(cfg.belief.miss_factor, 0.5);
    assert_eq!(cfg.lanes.horizon_s, 7.0);
    let mut expected = PredictionConfig::default();
    expected.belief.miss_factor = 0.5;
    expected.lanes.horizon_s = 7.0;
    assert_eq!(cfg, expected);
    assert!(toml::from_str::<PredictionConfig>("[belief]\nmis_factor = 0.5\n").is_err());
    let kind: std::collections::BTreeMap<String, PredictorKind> =
        toml::from_str("p = \"map\"").unwrap();
    assert_eq!(kind["p"], PredictorKind::Map);
}

#[test]
fn map_hypotheses_score_better_than_cv_when_the_person_turns() {
    use tagalong_core::TimedPoint;
    use tagalong_prediction::quality::{score_loss, QualityConfig};
    // The person walks up the stem's centre line and turns right (east) at the junction.
    let truth: Vec<TimedPoint> = (0..=40)
        .map(|k| {
            let t = 0.25 * k as f64;
            let s = 1.2 * t;
            let p = if s <= 1.5 {
                Point2::new(0.0, -1.5 + s)
            } else {
                Point2::new(s - 1.5, 0.0)
            };
            TimedPoint {
                stamp: Stamp(t),
                position: p,
            }
        })
        .collect();
    let (map, grid) = tee();
    let lost = lost(0.0, -0.5, -1.5, FRAC_PI_2, 1.2);
    let robot = Pose2::new(-0.5, -6.0, FRAC_PI_2);
    let cfg = QualityConfig::default();
    let mut scores = Vec::new();
    for kind in [PredictorKind::Cv, PredictorKind::Map, PredictorKind::Belief] {
        let mut p = make_predictor(kind, &PredictionConfig::default());
        let pred = run_once(p.as_mut(), &map, &grid, &lost, robot, 0.1);
        scores.push(score_loss(&pred.hypotheses, lost.stamp, &truth, &cfg));
    }
    let h5 = |i: usize| scores[i].per_horizon[2].unwrap();
    assert!(
        !h5(0).hit && h5(0).min_fde_m > 5.0,
        "cv goes through the wall: {:?}",
        h5(0)
    );
    for i in [1, 2] {
        // The truth keeps to the centre line, the lanes to the walking side: ≈1.1 m apart.
        assert!(
            h5(i).min_fde_m < 1.5 && h5(i).min_fde_m < 0.25 * h5(0).min_fde_m,
            "{:?}",
            h5(i)
        );
        assert!(h5(i).min_ade_m < h5(0).min_ade_m);
        assert!(scores[i].per_horizon[0].unwrap().hit);
    }
}

/// A scan whose every beam hits something `r` m away (the view ends there).
fn short_scan(stamp: f64, r: f32) -> tagalong_core::LaserScan {
    let mut s = open_scan(stamp);
    s.ranges.iter_mut().for_each(|x| *x = r);
    s
}

/// The person walked east at about 1 m/s; from 2.6 s to 3.0 s the robot looks at the stretch
/// where a 1 m/s walker is due (6.7–8.8 m, its view ends there) and sees nobody. The branch
/// rule takes the whole forward branch as seen empty; the cell filter rules out only the
/// speeds that would have put the person in view, keeps the branch the likeliest, and a
/// slower walker reappearing at 8 m at 5 s is inside its re-acquisition prior.
#[test]
fn cells_keep_the_walkers_a_look_came_too_early_for() {
    use tagalong_prediction::BeliefFilter;
    let map = corridor(WalkingSide::Left);
    let grid = open_grid();
    let cam = CameraIntrinsics::default();
    let lost = lost(0.0, 5.0, 0.5, 0.0, 1.0);
    let robot = Pose2::new(6.2, 0.5, 0.0);
    let run = |filter: BeliefFilter| {
        let mut cfg = PredictionConfig::default();
        cfg.belief.filter = filter;
        let mut p = BeliefPredictor::new(cfg);
        p.on_lost(
            &lost,
            &map,
            &grid,
            &obs(0.0, Pose2::new(2.0, 0.5, 0.0), None, &cam, &[]),
        );
        let forward = |pred: &Prediction| {
            pred.hypotheses
                .iter()
                .filter(|h| h.points.last().is_some_and(|q| q.position.x > 10.0))
                .map(|h| h.weight)
                .sum::<f64>()
        };
        let before = forward(&p.update(
            &map,
            &grid,
            &obs(0.1, Pose2::new(2.0, 0.5, 0.0), None, &cam, &[]),
        ));
        for k in 0..3 {
            let t = 2.6 + 0.2 * k as f64;
            let scan = short_scan(t, 2.6);
            p.update(&map, &grid, &obs(t, robot, Some(&scan), &cam, &[]));
        }
        let late = p.update(&map, &grid, &obs(5.0, robot, None, &cam, &[]));
        (before, forward(&late), late)
    };
    let (cb, cells_forward, cells) = run(BeliefFilter::Cells);
    let (bb, branch_forward, branches) = run(BeliefFilter::Branches);
    assert!(
        cb > 0.5 && bb > 0.5,
        "walking on is likeliest first: {cb} {bb}"
    );
    assert!(
        branch_forward < 0.5 * bb,
        "the branch rule takes the branch as seen empty: {branch_forward} of {bb}"
    );
    assert!(
        cells_forward > 0.6 * cb && cells_forward > 1.5 * branch_forward,
        "the cells keep the slower and faster walkers: {cells_forward} of {cb}"
    );
    let slow = Point2::new(8.0, 0.5);
    let sig = |p: &Prediction| {
        p.prior
            .as_ref()
            .and_then(|pr| pr.nearest_sigmas(slow))
            .unwrap_or(f64::INFINITY)
    };
    assert!(
        sig(&cells) <= 3.0,
        "cells prior covers the slow walker: {}",
        sig(&cells)
    );
    // (The branch rule's prior covers it too, by a σ grown with time: 0.2 m/s.)
    assert!(sig(&branches).is_finite());
    // And where nobody can be (the far end of the corridor), the prior holds nothing.
    let far = cells
        .prior
        .as_ref()
        .unwrap()
        .nearest_sigmas(Point2::new(20.0, 0.5))
        .unwrap();
    assert!(far > 3.0, "{far}");
}

#[test]
fn cell_filter_is_deterministic_and_its_weights_stay_normalised() {
    let (map, grid) = tee();
    let cam = CameraIntrinsics::default();
    let lost = lost(0.0, -0.5, -1.5, FRAC_PI_2, 1.2);
    let go = || {
        let mut p = BeliefPredictor::new(PredictionConfig::default());
        p.on_lost(
            &lost,
            &map,
            &grid,
            &obs(0.0, Pose2::new(-0.3, -3.0, FRAC_PI_2), None, &cam, &[]),
        );
        let mut out = Vec::new();
        for k in 0..20 {
            let t = 0.5 + 0.25 * k as f64;
            let scan = open_scan(t);
            let pred = p.update(
                &map,
                &grid,
                &obs(
                    t,
                    Pose2::new(0.0, -0.5 + 0.05 * k as f64, PI),
                    Some(&scan),
                    &cam,
                    &[],
                ),
            );
            let total: f64 = pred.hypotheses.iter().map(|h| h.weight).sum();
            assert!((total - 1.0).abs() < 1e-9, "{total}");
            if let Some(prior) = &pred.prior {
                let pt: f64 = prior.hypotheses.iter().map(|h| h.weight).sum();
                assert!((pt - 1.0).abs() < 1e-9);
                assert!(prior.hypotheses.iter().all(|h| h.sigma > 0.0));
            }
            let mass: f64 = p.cells().iter().map(|c| c.mass).sum();
            assert!((mass - p.hypothesis_mass()).abs() < 1e-9);
            out.push(pred);
        }
        out
    };
    assert_eq!(go(), go());
}

/// The path the goal hands to the planner.
fn goal_points(pred: &Prediction) -> &[tagalong_core::TimedPoint] {
    match &pred.goal {
        PursuitGoal::Path { points } => points,
        g => panic!("expected a path, got {g:?}"),
    }
}

/// The crossing, the straight branch out of the camera's range (so no rule flags it); people
/// here mostly turn left, so the belief's heaviest branch turns while `map`'s rule (smallest
/// turn) goes straight.
fn left_leaning_crossing(branch: PursuitBranch) -> Prediction {
    let (map, grid) = crossing();
    let lost = lost(0.0, 9.5, 0.5, 0.0, 1.2);
    let cam = CameraIntrinsics::default();
    let robot = Pose2::new(6.0, 0.0, 0.0);
    let mut o = obs(0.0, robot, None, &cam, &[]);
    o.camera_range_m = 2.0;
    let mut cfg = PredictionConfig::default();
    cfg.belief.turn_priors.intersection.left = 0.8;
    cfg.belief_pursuit.branch = branch;
    let mut p = BeliefPredictor::new(cfg);
    p.on_lost(&lost, &map, &grid, &o);
    o.stamp = Stamp(0.1);
    p.update(&map, &grid, &o)
}

#[test]
fn committed_pursuit_starts_on_the_map_rule_branch() {
    let heaviest = left_leaning_crossing(PursuitBranch::Heaviest);
    let committed = left_leaning_crossing(PursuitBranch::Committed);
    // Same belief either way: the switch only changes the goal.
    assert_eq!(heaviest.hypotheses, committed.hypotheses);
    assert_eq!(heaviest.prior, committed.prior);
    let end = |p: &Prediction| goal_points(p).last().unwrap().position;
    assert!(
        end(&heaviest).y.abs() > 5.0,
        "heaviest turns: {:?}",
        end(&heaviest)
    );
    assert!(
        end(&committed).x > 15.0 && end(&committed).y.abs() < 1.5,
        "committed goes straight on: {:?}",
        end(&committed)
    );
}

#[test]
fn committed_pursuit_switches_only_when_its_branch_is_seen_empty() {
    // The T from the stem: both turns are 90°, so the rule takes the lower id.
    let (map, grid) = tee();
    let cam = CameraIntrinsics::default();
    let lost = lost(0.0, -0.5, -1.5, FRAC_PI_2, 1.2);
    let stem = Pose2::new(-0.3, -3.0, FRAC_PI_2);
    let mut cfg = PredictionConfig::default();
    narrow_speeds(&mut cfg);
    cfg.belief_pursuit.branch = PursuitBranch::Committed;
    let mut p = BeliefPredictor::new(cfg);
    p.on_lost(&lost, &map, &grid, &obs(0.0, stem, None, &cam, &[]));
    let first = p.update(&map, &grid, &obs(0.5, stem, None, &cam, &[]));
    let west_first = goal_points(&first).last().unwrap().position.x < 0.0;
    // Look down the committed branch from the junction, again and again: it empties and the
    // pursuit moves to the other turn.
    let heading = if west_first { PI } else { 0.0 };
    let last = look_from_junction(&mut p, &map, &grid, &cam, heading);
    assert_eq!(
        branch(&last, west_first).status,
        HypothesisStatus::SeenEmpty
    );
    let x = goal_points(&last).last().unwrap().position.x;
    assert!(
        (x < 0.0) != west_first,
        "switched to the other turn: end x {x}"
    );
    // While nothing is seen the committed branch is kept, whatever the weights do.
    let mut q = BeliefPredictor::new({
        let mut c = PredictionConfig::default();
        narrow_speeds(&mut c);
        c.belief_pursuit.branch = PursuitBranch::Committed;
        c
    });
    q.on_lost(&lost, &map, &grid, &obs(0.0, stem, None, &cam, &[]));
    let a = q.update(&map, &grid, &obs(0.5, stem, None, &cam, &[]));
    let b = q.update(&map, &grid, &obs(3.0, stem, None, &cam, &[]));
    assert_eq!(
        goal_points(&a).last().unwrap().position,
        goal_points(&b).last().unwrap().position
    );
}

#[test]
fn pursuit_timing_nominal_and_lead() {
    // The tee; people here almost always turn west. At 2 s the robot looks west from the
    // junction once: the west branch's fast walkers are seen empty, its slow ones are still
    // in the stem behind the camera, so its cells' mean speed drops below the lost speed,
    // while the branch stays the heaviest and is pursued.
    let (map, grid) = tee();
    let cam = CameraIntrinsics::default();
    let lost = lost(0.0, -0.5, -1.5, FRAC_PI_2, 1.2);
    let stem = Pose2::new(-0.3, -3.0, FRAC_PI_2);
    let run = |timing: PursuitTiming| {
        let mut cfg = PredictionConfig::default();
        cfg.belief.turn_priors.intersection.left = 0.9;
        cfg.belief.turn_priors.intersection.right = 0.05;
        cfg.belief_pursuit.timing = timing;
        let mut p = BeliefPredictor::new(cfg);
        p.on_lost(&lost, &map, &grid, &obs(0.0, stem, None, &cam, &[]));
        let scan = open_scan(2.0);
        p.update(
            &map,
            &grid,
            &obs(2.0, Pose2::new(0.0, 0.0, PI), Some(&scan), &cam, &[]),
        )
    };
    let (mean, nominal, lead) = (
        run(PursuitTiming::CellMean),
        run(PursuitTiming::Nominal),
        run(PursuitTiming::Lead),
    );
    for p in [&mean, &nominal, &lead] {
        assert!(
            goal_points(p).last().unwrap().position.x < -1.0,
            "west pursued"
        );
    }
    // The speed the goal path is timed with: arc length over the time since the loss.
    let speed = |p: &Prediction| {
        let pts = goal_points(p);
        let arc: f64 = pts
            .windows(2)
            .map(|w| w[0].position.distance(w[1].position))
            .sum();
        arc / (pts.last().unwrap().stamp.0 - lost.stamp.0)
    };
    assert!((speed(&nominal) - 1.2).abs() < 1e-6, "{}", speed(&nominal));
    assert!(
        speed(&mean) < 1.2 - 0.05,
        "cells re-timed it: {}",
        speed(&mean)
    );
    assert!(
        (speed(&lead) - 1.2).abs() < 1e-6,
        "lead never slower: {}",
        speed(&lead)
    );
    // The belief itself does not depend on the timing.
    assert_eq!(mean.hypotheses, nominal.hypotheses);
}
