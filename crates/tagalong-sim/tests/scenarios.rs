//! Scenario files: built-ins round-trip through TOML, bad input errors name file, field and
//! problem, and no input makes the parser panic.

use proptest::prelude::*;
use tagalong_sim::{Scenario, ScenarioError, Simulator};

#[test]
fn every_builtin_round_trips_through_toml() {
    for name in Scenario::builtin_names() {
        let s = Scenario::builtin(name).unwrap();
        let text = s.to_toml_string();
        let back = Scenario::from_toml_str(&text, &format!("{name}.toml"))
            .unwrap_or_else(|e| panic!("{name}: {e}\n{text}"));
        assert_eq!(back, s, "{name} did not round-trip");
    }
    assert!(Scenario::builtin("nope").is_none());
}

#[test]
fn every_builtin_builds_a_simulator() {
    for name in Scenario::builtin_names() {
        let s = Scenario::builtin(name).unwrap();
        let world = s.resolve_world().unwrap_or_else(|e| panic!("{name}: {e}"));
        let mut sim = Simulator::new(&s, world, 1).unwrap_or_else(|e| panic!("{name}: {e}"));
        sim.step(tagalong_core::Twist::STOP);
        assert_eq!(sim.truth().people.len(), s.crowd.count + 1);
    }
}

#[test]
fn an_empty_file_is_the_default_scenario() {
    assert_eq!(
        Scenario::from_toml_str("", "empty.toml").unwrap(),
        Scenario::default()
    );
}

#[test]
fn bad_values_name_file_field_and_problem() {
    let e = Scenario::from_toml_str("[target]\npace_mps = -1\n", "paper-x.toml").unwrap_err();
    assert_eq!(
        e.to_string(),
        "paper-x.toml: target.pace_mps: must be positive, got -1"
    );
    let e = Scenario::from_toml_str("[crowd]\ncount = 2\nlookalikes = 3\n", "a.toml").unwrap_err();
    assert!(
        e.to_string()
            .starts_with("a.toml: crowd.lookalikes: cannot exceed"),
        "{e}"
    );
    let e = Scenario::from_toml_str("[physics]\ndt_s = 0.5\n", "b.toml").unwrap_err();
    assert_eq!(
        e.to_string(),
        "b.toml: physics.dt_s: must be in [0.0001, 0.1], got 0.5"
    );
}

#[test]
fn unknown_fields_and_wrong_types_are_parse_errors_naming_the_field() {
    let e = Scenario::from_toml_str("[target]\npace = 0.3\n", "c.toml").unwrap_err();
    assert!(matches!(e, ScenarioError::Parse { .. }));
    let msg = e.to_string();
    assert!(
        msg.starts_with("c.toml: target.pace: unknown field `pace`"),
        "{msg}"
    );
    let e = Scenario::from_toml_str("[target]\npace_mps = \"fast\"\n", "d.toml").unwrap_err();
    assert!(
        e.to_string()
            .starts_with("d.toml: target.pace_mps: invalid type"),
        "{e}"
    );
    let e = Scenario::from_toml_str("[world]\nkind = \"moon\"\n", "e.toml").unwrap_err();
    assert!(e.to_string().starts_with("e.toml: world"), "{e}");
}

#[test]
fn world_specific_errors_name_the_field() {
    let text = "[world]\nkind = \"corridor\"\nlength_m = 20.0\nwidth_m = 2.4\n[target]\nstart_node = \"X9\"\n";
    let s = Scenario::from_toml_str(text, "f.toml").unwrap();
    let e = Simulator::new(&s, s.resolve_world().unwrap(), 0)
        .err()
        .unwrap();
    assert!(
        e.to_string()
            .contains("target.start_node: unknown node \"X9\""),
        "{e}"
    );
}

#[test]
fn load_reads_a_file_and_reports_missing_ones() {
    let dir = std::env::temp_dir().join(format!("tagalong-sim-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("mine.toml");
    std::fs::write(
        &path,
        Scenario::builtin("paper-4").unwrap().to_toml_string(),
    )
    .unwrap();
    assert_eq!(
        Scenario::load(&path).unwrap(),
        Scenario::builtin("paper-4").unwrap()
    );
    let e = Scenario::load(&dir.join("missing.toml")).unwrap_err();
    assert!(e.to_string().contains("missing.toml"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

fn mutate(text: &str, pos: usize, byte: u8, cut: bool) -> String {
    let mut bytes = text.as_bytes().to_vec();
    if bytes.is_empty() {
        return String::new();
    }
    let i = pos % bytes.len();
    if cut {
        bytes.truncate(i);
    } else {
        bytes[i] = byte;
    }
    String::from_utf8_lossy(&bytes).into_owned()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn random_text_never_panics(text in ".{0,400}") {
        let _ = Scenario::from_toml_str(&text, "random.toml");
    }

    #[test]
    fn mutated_scenarios_never_panic(which in 0usize..7, pos in 0usize..100_000, byte in any::<u8>(), cut in any::<bool>()) {
        let name = Scenario::builtin_names()[which];
        let text = Scenario::builtin(name).unwrap().to_toml_string();
        let bad = mutate(&text, pos, byte, cut);
        if let Err(e) = Scenario::from_toml_str(&bad, "mutated.toml") {
            prop_assert!(e.to_string().starts_with("mutated.toml: "));
        }
    }

    #[test]
    fn hostile_numbers_are_rejected_not_panicked_on(v in prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(-1.0e300), -10.0..10.0f64], field in 0usize..6) {
        let key = ["duration_s", "target.pace_mps", "crowd.speed_mean_mps", "physics.dt_s", "robot.footprint_radius_m", "target.erratic.weave_period_s"][field];
        let (table, k) = key.rsplit_once('.').map_or(("", key), |(t, k)| (t, k));
        let num = if v.is_nan() { "nan".to_string() } else if v.is_infinite() { "inf".to_string() } else { format!("{v:?}") };
        let text = if table.is_empty() { format!("{k} = {num}\n") } else { format!("[{table}]\n{k} = {num}\n") };
        if let Ok(s) = Scenario::from_toml_str(&text, "n.toml") {
            let world = tagalong_sim::corridor_world(20.0, 2.4).unwrap();
            let mut s = s;
            s.world = tagalong_sim::WorldRef::Corridor { length_m: 20.0, width_m: 2.4 };
            if let Ok(mut sim) = Simulator::new(&s, world, 0) {
                for _ in 0..20 { sim.step(tagalong_core::Twist::STOP); }
            }
        }
    }
}

#[test]
fn the_documented_example_parses_and_runs() {
    let doc = include_str!("../../../docs/scenarios.md");
    let start = doc.find("```toml\n").unwrap() + "```toml\n".len();
    let end = start + doc[start..].find("```").unwrap();
    let s = Scenario::from_toml_str(&doc[start..end], "docs/scenarios.md").unwrap();
    assert_eq!(s.crowd.count, 6);
    assert_eq!(s.target.erratic.corner_burst_prob, 0.8);
    let mut sim = Simulator::new(&s, s.resolve_world().unwrap(), 3).unwrap();
    for _ in 0..100 {
        sim.step(tagalong_core::Twist::STOP);
    }
    assert_eq!(sim.truth().people.len(), 7);
}

/// A crowd member who strays beyond the respawn radius comes back out of sight under the
/// same id: `entries` counts the comings-back (a new person to any tracker), changes exactly
/// when the person jumps, and never for the target.
#[test]
fn a_respawn_counts_as_a_new_entry() {
    let s = Scenario::builtin("paper-11").unwrap();
    let world = s.resolve_world().unwrap();
    let mut sim = Simulator::new(&s, world, 3).unwrap();
    let mut last: Vec<_> = sim.truth().people.clone();
    let mut jumps = 0;
    // The robot stands still for 120 s while the crowd walks off and comes back.
    for _ in 0..(120.0 / s.physics.dt_s) as usize {
        sim.step(tagalong_core::Twist::STOP);
        let now = &sim.truth().people;
        for (before, after) in last.iter().zip(now) {
            assert_eq!(before.id, after.id);
            let jumped = before.position.distance(after.position) > 1.0;
            assert_eq!(
                after.entries,
                before.entries + u32::from(jumped),
                "person {}: entries {} → {}, moved {:.2} m",
                after.id,
                before.entries,
                after.entries,
                before.position.distance(after.position)
            );
            jumps += usize::from(jumped);
        }
        last = now.clone();
    }
    assert!(jumps > 0, "nobody came back in 120 s");
    assert!(last.iter().all(|p| !p.is_target || p.entries == 0));
}

/// Walkers reaching a dead end turn back. The lane back runs beside the lane in, and its
/// look-ahead point comes level with a walker half a look-ahead from the end: taking the lane
/// back only nearer than that, a walker whose corridor is narrow (1.8 m here) stood there for
/// good. The dead ends lie in the open, clear of any wall that might push them on.
#[test]
fn walkers_turn_back_at_a_dead_end_in_the_open() {
    use tagalong_core::{LaneSpec, NodeKind, Point2, TopoMap, TopoNode, WalkingSide};
    let text = "[world]\nkind = \"corridor\"\nlength_m = 18.0\nwidth_m = 6.0\n\
        [robot.start]\nkind = \"pose\"\nx = 9.0\ny = 2.5\ntheta = 0.0\n\
        [target.erratic]\nstop_rate_per_min = 0.0\nturn_back_rate_per_min = 0.0\n\
        [crowd]\ncount = 4\nstop_rate_per_min = 0.0\nturn_back_rate_per_min = 0.0\n";
    let s = Scenario::from_toml_str(text, "dead-end.toml").unwrap();
    let mut world = s.resolve_world().unwrap();
    let node = |name: &str, x: f64| TopoNode {
        name: name.into(),
        position: Point2::new(x, 0.0),
        kind: NodeKind::End,
    };
    let lane = |a: &str, b: &str| LaneSpec {
        from: a.into(),
        to: b.into(),
        width: 1.8,
    };
    world.topo = TopoMap::build(
        WalkingSide::Left,
        vec![node("A", 4.0), node("B", 14.0)],
        vec![lane("A", "B"), lane("B", "A")],
        Some(&world.grid),
    )
    .unwrap();
    for seed in 1..=3 {
        let mut sim = Simulator::new(&s, world.clone(), seed).unwrap();
        let n = sim.truth().people.len();
        let steps_per_5s = (5.0 / s.physics.dt_s) as usize;
        // The crowd (the target walks at 0.3 m/s and stops to let the robot be).
        let crowd: Vec<usize> = (0..n)
            .filter(|&i| !sim.truth().people[i].is_target)
            .collect();
        assert_eq!(crowd.len(), 4);
        let mut walked = vec![0.0f64; n];
        let mut turns = vec![0usize; n];
        let mut last_dx = vec![0.0f64; n];
        // 90 s with the robot standing by the wall, out of the way: a walker at 1 m/s does
        // several 10 m lengths.
        for step in 1..=18 * steps_per_5s {
            let before: Vec<_> = sim.truth().people.iter().map(|p| p.position).collect();
            sim.step(tagalong_core::Twist::STOP);
            for (i, p) in sim.truth().people.iter().enumerate() {
                walked[i] += p.position.distance(before[i]);
                let dx = p.position.x - before[i].x;
                if dx.abs() > 3e-3 {
                    turns[i] += usize::from(dx * last_dx[i] < 0.0);
                    last_dx[i] = dx;
                }
            }
            if step % steps_per_5s == 0 {
                for &i in &crowd {
                    let p = &sim.truth().people[i];
                    // Standing at the end, a walker only sways (≈ 0.1 m in 5 s).
                    assert!(
                        walked[i] > 1.5,
                        "seed {seed}, {:.0} s: person {} walked {:.2} m in 5 s, at {:?}",
                        step as f64 * s.physics.dt_s,
                        p.id,
                        walked[i],
                        p.position
                    );
                }
                walked.iter_mut().for_each(|w| *w = 0.0);
            }
        }
        assert!(
            crowd.iter().all(|&i| turns[i] >= 2),
            "seed {seed}: turns {turns:?}"
        );
    }
}
