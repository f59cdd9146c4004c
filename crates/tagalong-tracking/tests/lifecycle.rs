//! Contract tests of the LiDAR people tracker on synthetic scans: only people become person
//! tracks, a person is confirmed promptly, a partly seen body's centre is its centre, and
//! identities hold through crossings.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use tagalong_core::{CellIndex, OccupancyGrid, OccupancyState, Point2, Pose2, Stamp};
use tagalong_tracking::body::fit_body;
use tagalong_tracking::clustering::synthetic::{corridor, scan};
use tagalong_tracking::clustering::{Clusterer, ClusteringConfig};
use tagalong_tracking::lifecycle::TrackLifecycleConfig;
use tagalong_tracking::people::{FusionConfig, PeopleTracker};
use tagalong_tracking::person_ekf::{PersonEkf, PersonEkfConfig};

fn tracker(lifecycle: TrackLifecycleConfig) -> PeopleTracker {
    PeopleTracker::new(
        PersonEkf::new(PersonEkfConfig::default()),
        FusionConfig {
            lifecycle,
            ..Default::default()
        },
    )
}

/// A 3 m wide corridor (walls at y = ±1.5) with door recesses 1 m wide and 0.3 m deep in the
/// upper wall every 3 m, carved as in the simulator's worlds.
fn corridor_with_recesses() -> OccupancyGrid {
    let mut g = corridor(20.0, 3.4);
    // corridor(…, 3.4) has one-cell walls at its border; thicken the upper wall to 0.5 m and
    // carve the recesses into it.
    let res = g.resolution;
    for ix in 0..g.width {
        for iy in 0..g.height {
            let p = g.cell_center(CellIndex { ix, iy });
            let upper = p.y >= 1.2;
            let recess = (p.y < 1.5)
                && [2.0, 5.0, 8.0, 11.0, 14.0]
                    .iter()
                    .any(|&x0| (p.x - x0).abs() <= 0.5);
            if upper && !recess {
                g.set(CellIndex { ix, iy }, OccupancyState::Occupied);
            }
        }
    }
    let _ = res;
    g
}

#[test]
fn a_door_recess_seen_for_a_minute_with_pose_error_never_becomes_a_person_track() {
    let g = corridor_with_recesses();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let noise = Normal::new(0.0, 0.01).unwrap();
    let clusterer = Clusterer::new(ClusteringConfig::default());
    let run = |lifecycle: TrackLifecycleConfig, rng: &mut ChaCha8Rng| {
        let mut pt = tracker(lifecycle);
        let mut max_people = 0;
        let mut born = 0;
        for k in 0..600 {
            let t = k as f64 * 0.1;
            // The robot drives slowly back and forth along the corridor; the localisation
            // lags 0.2 m along-track and 0.05 m across, so the map sits off under the scan.
            let x = 6.0 + 3.0 * (t * 0.1).sin();
            let truth = Pose2::new(x, -0.3, 0.0);
            let estimate = Pose2::new(x - 0.2, -0.25, 0.01);
            let mut s = scan(&g, truth, &[], 720, |_| noise.sample(rng));
            s.stamp = Stamp(t);
            let cl = clusterer.cluster(&s, estimate, &g);
            pt.update(Stamp(t), &cl, &[], &|_| false);
            max_people = max_people.max(pt.people().len());
            born = born.max(pt.tracks().iter().map(|t| t.id).max().unwrap_or(0));
        }
        (max_people, born)
    };
    // The set-up is a real trap: without the lifecycle the wall features become people.
    let (paper_people, _) = run(
        TrackLifecycleConfig {
            enabled: false,
            ..Default::default()
        },
        &mut rng,
    );
    assert!(
        paper_people > 0,
        "set-up: the paper's births make people of the recesses"
    );
    let (people, hypotheses) = run(TrackLifecycleConfig::default(), &mut rng);
    assert_eq!(
        people, 0,
        "a recess became a person ({hypotheses} hypotheses)"
    );
}

#[test]
fn a_person_standing_still_in_the_open_is_confirmed_after_confirm_hits_scans() {
    let g = corridor(20.0, 4.0);
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let noise = Normal::new(0.0, 0.01).unwrap();
    let clusterer = Clusterer::new(ClusteringConfig::default());
    let lc = TrackLifecycleConfig::default();
    let n = lc.confirm_hits as usize;
    let mut pt = tracker(lc);
    let robot = Pose2::new(0.0, 0.0, 0.0);
    let person = Point2::new(6.0, 0.7);
    for k in 0..n {
        let t = k as f64 * 0.1;
        let mut s = scan(&g, robot, &[(person, 0.22)], 720, |_| {
            noise.sample(&mut rng)
        });
        s.stamp = Stamp(t);
        let cl = clusterer.cluster(&s, robot, &g);
        pt.update(Stamp(t), &cl, &[], &|_| false);
        if k + 1 < n {
            assert!(pt.people().is_empty(), "confirmed after {} scans", k + 1);
        }
    }
    let people = pt.people();
    assert_eq!(people.len(), 1, "confirmed after {n} scans");
    assert!(people[0].position.distance(person) < 0.05, "{people:?}");
}

#[test]
fn a_half_seen_bodys_centre_is_within_4_cm_of_the_true_centre() {
    // Bodies of radius 0.20–0.25 m at 2–6 m, seen whole or with one half hidden (an occluder
    // cuts the arc at its middle); the default clustering estimates the radius too.
    let g = OccupancyGrid::new(
        10,
        10,
        0.05,
        Pose2::new(100.0, 100.0, 0.0),
        OccupancyState::Free,
    );
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let noise = Normal::new(0.0, 0.01).unwrap();
    let cfg = ClusteringConfig::default();
    let clusterer = Clusterer::new(cfg.clone());
    let mut worst: f64 = 0.0;
    for k in 0..24 {
        let r = 0.20 + 0.05 * (k % 6) as f64 / 5.0;
        let c = Point2::from_angle(0.3 * k as f64) * (2.0 + 4.0 * (k % 4) as f64 / 3.0);
        let s = scan(&g, Pose2::IDENTITY, &[(c, r)], 720, |_| {
            noise.sample(&mut rng)
        });
        let cl = clusterer.cluster(&s, Pose2::IDENTITY, &g);
        assert_eq!(cl.len(), 1);
        let pts = &cl[0].points;
        let half: Vec<Point2> = if k % 2 == 0 {
            pts[..pts.len().div_ceil(2)].to_vec()
        } else {
            pts[pts.len() / 2..].to_vec()
        };
        for arc in [pts.as_slice(), half.as_slice()] {
            if arc.len() < 3 {
                continue;
            }
            let (centre, _) = fit_body(
                arc,
                Point2::ZERO,
                cfg.body_radius,
                cfg.body_radius_min,
                cfg.body_radius_max,
            );
            let e = centre.distance(c);
            worst = worst.max(e);
        }
    }
    println!("worst centre error {worst:.3} m");
    assert!(worst < 0.04, "worst centre error {worst:.3} m");
}

#[test]
fn two_people_crossing_keep_their_ids() {
    // Two people walk toward each other along a corridor, 0.5 m apart across it, seen by a
    // robot standing at its end: at the crossing the nearer hides the farther for a few
    // scans. The track on each person keeps its id, and no third person appears.
    let g = corridor(20.0, 4.0);
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let noise = Normal::new(0.0, 0.01).unwrap();
    let clusterer = Clusterer::new(ClusteringConfig::default());
    let mut pt = tracker(TrackLifecycleConfig::default());
    let robot = Pose2::new(0.0, 0.1, 0.0);
    let mut ids: Option<(u64, u64)> = None;
    for k in 0..80 {
        let t = k as f64 * 0.1;
        let a = Point2::new(3.0 + 1.0 * t, -0.2);
        let b = Point2::new(11.0 - 1.0 * t, 0.3);
        let mut s = scan(&g, robot, &[(a, 0.22), (b, 0.22)], 720, |_| {
            noise.sample(&mut rng)
        });
        s.stamp = Stamp(t);
        let cl = clusterer.cluster(&s, robot, &g);
        pt.update(Stamp(t), &cl, &[], &|_| false);
        let people = pt.people();
        assert!(people.len() <= 2, "t = {t}: {people:?}");
        if k < 10 {
            continue;
        }
        let on = |p: Point2| {
            people
                .iter()
                .filter(|q| q.position.distance(p) < 0.5)
                .min_by(|x, y| x.position.distance(p).total_cmp(&y.position.distance(p)))
                .map(|q| q.id)
        };
        if let (Some(ia), Some(ib)) = (on(a), on(b)) {
            if ia != ib {
                if let Some(prev) = ids {
                    assert_eq!(prev, (ia, ib), "ids swapped at t = {t}");
                }
                ids = Some((ia, ib));
            }
        }
    }
    assert!(ids.is_some());
    let last = ids.unwrap();
    assert_ne!(last.0, last.1);
}
