//! `StackConfig::validate` against hostile values in every numeric field of `tagalong
//! config`'s output: NaN, −1, 0, 1e300 and a huge integer. Each either fails naming that
//! field (at parse or at validation), or is legal and then the stack runs a bounded second
//! of hand-made messages without panicking.

use std::time::{Duration, Instant};
use tagalong_core::{ImuSample, Pose2, Stamp, TopoMap, WheelOdometry};
use tagalong_maps::fixture::corridor_topo;
use tagalong_runtime::{Input, Stack, StackConfig};
use tagalong_tracking::perception::synthetic::World;

/// Every numeric leaf of the default configuration: (path, TOML key path, is integer).
fn numeric_leaves(v: &toml::Value, path: &mut Vec<String>, out: &mut Vec<(Vec<String>, bool)>) {
    match v {
        toml::Value::Table(t) => {
            for (k, item) in t {
                path.push(k.clone());
                numeric_leaves(item, path, out);
                path.pop();
            }
        }
        toml::Value::Array(items) => {
            for (i, item) in items.iter().enumerate() {
                path.push(format!("[{i}]"));
                numeric_leaves(item, path, out);
                path.pop();
            }
        }
        toml::Value::Integer(_) => out.push((path.clone(), true)),
        toml::Value::Float(_) => out.push((path.clone(), false)),
        _ => {}
    }
}

fn dotted(path: &[String]) -> String {
    let mut s = String::new();
    for p in path {
        if !p.starts_with('[') && !s.is_empty() {
            s.push('.');
        }
        s.push_str(p);
    }
    s
}

fn set(v: &mut toml::Value, path: &[String], x: toml::Value) {
    let mut cur = v;
    for p in path {
        cur = if let Some(i) = p.strip_prefix('[').and_then(|r| r.strip_suffix(']')) {
            &mut cur.as_array_mut().expect("array")[i.parse::<usize>().expect("index")]
        } else {
            cur.as_table_mut().expect("table").get_mut(p).expect("key")
        };
    }
    *cur = x;
}

/// One simulated second of messages into a stack built from `cfg`; true when it finished.
fn bounded_run(cfg: StackConfig, world: &mut World, topo: &TopoMap) -> bool {
    let start = Pose2::new(1.0, 0.0, 0.0);
    let mut stack = Stack::new(cfg, world.grid.clone(), topo.clone(), start);
    for k in 1..=10 {
        let t = 0.1 * k as f64;
        let _ = stack.on_input(Input::Odometry(WheelOdometry {
            stamp: Stamp(t),
            odom_from_base: Pose2::default(),
            v: 0.0,
            omega: 0.0,
        }));
        let _ = stack.on_input(Input::Imu(ImuSample {
            stamp: Stamp(t),
            yaw_rate: 0.0,
            accel_x: 0.0,
        }));
        let (frame, _) = world.frame(t, start, &[]);
        let _ = stack.on_input(Input::Detections(frame));
        let _ = stack.on_input(Input::Scan(world.scan(t, start, &[])));
        let _ = stack.on_input(Input::TagAtPixel { u: 640.0, v: 500.0 });
        let out = stack.tick(Stamp(t));
        assert!(out.command.v.is_finite() && out.command.omega.is_finite());
    }
    true
}

#[test]
fn every_numeric_field_rejects_hostile_values_by_name_or_runs_bounded() {
    let default = StackConfig::default();
    assert_eq!(default.validate(), Ok(()), "the defaults are valid");
    let base: toml::Value = toml::from_str(&default.to_toml_string()).expect("own output parses");
    let mut leaves = Vec::new();
    numeric_leaves(&base, &mut Vec::new(), &mut leaves);
    assert!(leaves.len() > 150, "{} numeric fields", leaves.len());
    let mut world = World::corridor(1, 3);
    let topo = corridor_topo();
    let (mut rejected, mut ran) = (0, 0);
    for (path, is_int) in &leaves {
        let field = dotted(path);
        let key = path
            .iter()
            .rev()
            .find(|p| !p.starts_with('['))
            .expect("a key")
            .clone();
        let bad: Vec<toml::Value> = if *is_int {
            [-1, 0, 1_000_000_000_000, i64::MAX]
                .map(toml::Value::Integer)
                .to_vec()
        } else {
            [f64::NAN, -1.0, 0.0, 1e300]
                .map(toml::Value::Float)
                .to_vec()
        };
        for x in bad {
            let mut v = base.clone();
            set(&mut v, path, x.clone());
            let text = toml::to_string(&v).expect("serialise");
            match StackConfig::from_toml_str(&text, "test.toml") {
                Err(e) => {
                    // A value of the wrong kind for the field (−1 for a count): the parse
                    // error names the key.
                    assert!(
                        e.to_string().contains(&key),
                        "{field} = {x}: parse error does not name it: {e}"
                    );
                    rejected += 1;
                }
                Ok(cfg) => match cfg.validate() {
                    Err(e) => {
                        assert_eq!(e.field, field, "{field} = {x}: {e}");
                        rejected += 1;
                    }
                    Ok(()) => {
                        let t0 = Instant::now();
                        assert!(bounded_run(cfg, &mut world, &topo));
                        assert!(
                            t0.elapsed() < Duration::from_secs(20),
                            "{field} = {x}: one second took {:?}",
                            t0.elapsed()
                        );
                        ran += 1;
                    }
                },
            }
        }
    }
    assert!(
        rejected > 3 * leaves.len(),
        "{rejected} rejected, {ran} legal and run"
    );
}

#[test]
fn the_error_names_the_field_and_its_range() {
    let mut cfg = StackConfig::default();
    cfg.amcl.max_particles = 10_000_000;
    let e = cfg.validate().expect_err("ten million particles");
    assert_eq!(e.field, "amcl.max_particles");
    assert!(e.to_string().contains("100000"), "{e}");
    let mut cfg = StackConfig::default();
    cfg.perception.ekf.q_diag[2] = f64::NAN;
    assert_eq!(
        cfg.validate().map_err(|e| e.field),
        Err("perception.ekf.q_diag[2]".to_string())
    );
    let mut cfg = StackConfig::default();
    cfg.amcl.min_particles = cfg.amcl.max_particles + 1;
    assert_eq!(
        cfg.validate().map_err(|e| e.field),
        Err("amcl.min_particles".to_string())
    );
}
