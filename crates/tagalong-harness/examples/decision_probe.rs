//! Why was the target not taken back? Run one scenario with the stack and, on every camera
//! frame in a time window, print the target's state and bindings and each re-acquisition
//! verdict (appearance, position evidence, distractor margin) next to the true person behind
//! the candidate's box (`T` = the target, `p7` = person 7, `fp` = a false positive).
//! The probe sees the stack once a tick (10 Hz) and the camera runs faster: when two frames
//! arrive within one tick, only the second one's verdicts are printed.
//!
//! `cargo run --release -p tagalong-harness --example decision_probe -- SCENARIO SEED
//! PREDICTOR T0 T1 [CONFIG.toml]`; with `PROBE_TRUTH=1` in the environment the truth driver
//! drives (the robot's path of `--driver truth`), otherwise the stack.

use tagalong_harness::closed_loop::{run_scenario_observed, LoopControl, RunOptions};
use tagalong_runtime::StackConfig;

mod common;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let usage = "decision_probe SCENARIO SEED PREDICTOR T0 T1 [CONFIG.toml]";
    let arg = |i: usize| args.get(i).unwrap_or_else(|| panic!("usage: {usage}"));
    let scenario = common::scenario_named(arg(1));
    let seed: u64 = arg(2).parse().expect("seed");
    let kind = arg(3).parse().expect("predictor name");
    let (t0, t1): (f64, f64) = (arg(4).parse().expect("T0"), arg(5).parse().expect("T1"));
    let base: StackConfig = common::stack_config(args.get(6).map(String::as_str));
    let mut opts = RunOptions::new(seed, kind);
    opts.stack = StackConfig {
        predictor: kind,
        ..base
    };
    if std::env::var_os("PROBE_TRUTH").is_some() {
        opts.driver = tagalong_harness::closed_loop::Driver::Truth;
    }
    opts.duration_s = Some(t1);
    run_scenario_observed(&scenario, &opts, &mut |_| {}, &mut |view| {
        let t = view.tick.stamp.secs();
        let Some((frame, truth)) = view.frame else {
            return LoopControl::Continue;
        };
        if t < t0 {
            return LoopControl::Continue;
        }
        let p = view.stack.perception();
        let target = view.truth.target_id;
        let who = |det: Option<usize>| match det.and_then(|i| truth.detection_person.get(i)) {
            Some(Some(id)) if *id == target => "T".to_string(),
            Some(Some(id)) => format!("p{id}"),
            Some(None) => "fp".to_string(),
            None => "-".to_string(),
        };
        let r = &view.tick.target;
        let held_by = who(r.matched_detection);
        let tv = truth.people.iter().find(|v| v.id == target);
        let seen = tv.map_or("?".to_string(), |v| {
            format!(
                "fov={} vis={:.2} det={}",
                u8::from(v.in_fov),
                v.visible_fraction,
                u8::from(v.detected)
            )
        });
        let truth_at = view.truth.people[target as usize].position;
        let est = r.estimate.as_ref().map_or("-".to_string(), |e| {
            format!(
                "pid{} err {:.1} m{}",
                e.id,
                e.position.distance(truth_at),
                if e.measured { "" } else { " (coast)" }
            )
        });
        println!(
            "{t:7.2} {:?} img={:?} cam={held_by} est={est} target {seen} dets={}",
            r.state,
            r.image_track_id,
            frame.detections.len()
        );
        for (id, d) in p.last_reacquisition_decisions() {
            let det = p.deepsort().track(*id).and_then(|tr| tr.matched_detection);
            println!(
                "        cand img{id} ({}) app {:.3} pos {:?} ok={} margin {} -> {}",
                who(det),
                d.appearance,
                d.position,
                d.position_ok,
                d.margin.map_or("-".to_string(), |m| format!("{m:+.3}")),
                if d.accepted { "ACCEPT" } else { "reject" }
            );
        }
        LoopControl::Continue
    })
    .expect("run");
}
