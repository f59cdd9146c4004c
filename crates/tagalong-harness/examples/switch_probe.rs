//! Classify every ID switch (an episode ≥ 1 s in which the stack's target estimate follows
//! another person, as the bench counts them) by what the stack did just before it.
//!
//! `cargo run --release -p tagalong-harness --example switch_probe -- SCENARIOS SEEDS PREDICTOR [CONFIG.toml] [--seed-offset N] [--verbose]`
//! (SCENARIOS comma-separated, SEEDS a count). One line per switch, then counts per class:
//! - `held/camera`: the target was held; the image track feeding it now shows someone else
//!   while the LiDAR estimate is still on the target (the bench credits the camera's person);
//! - `held/lidar`: the target was held; its LiDAR estimate slid onto someone else;
//! - `coast`: the target was coasting (LiDAR and camera stale) and picked somebody up
//!   without a re-acquisition test (the coasting EKF grabbed a passer-by's cluster);
//! - `reacq`: a new image track passed the re-acquisition test and was someone else
//!   (with its appearance score, position evidence and whether it is a look-alike);
//! - `retag`: the operator's re-tag landed on someone else (should never happen).

use tagalong_core::{Point2, Twist};
use tagalong_harness::closed_loop::{deliver, target_click};
use tagalong_harness::operator::Operator;
use tagalong_runtime::{Input, Stack, StackConfig};
use tagalong_sim::{Scenario, Simulator};
use tagalong_tracking::target::TargetState;

mod common;
use common::ProbeArgs;

#[derive(Debug, Clone)]
struct Sample {
    t: f64,
    state: TargetState,
    img: Option<u64>,
    pid: Option<u64>,
    /// The person the bench credits (camera's person, else nearest within 0.5 m).
    credited: Option<u32>,
    /// The true person behind the matched detection.
    cam_person: Option<u32>,
    /// The true person nearest the LiDAR estimate, and the distance.
    lidar_person: Option<(u32, f64)>,
    observable: bool,
    /// Distance from the estimate to the true target, m.
    d_target: Option<f64>,
    decision: String,
    retagged: bool,
}

fn tracked(s: TargetState) -> bool {
    matches!(
        s,
        TargetState::Tracking | TargetState::LidarOnly | TargetState::Reacquired
    )
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let probe = ProbeArgs::parse(&args, "paper-7");
    let pred = args
        .get(3)
        .and_then(|s| s.parse().ok())
        .unwrap_or(tagalong_prediction::PredictorKind::Map);
    let config = args.get(4).filter(|a| !a.starts_with("--")).cloned();
    let verbose = args.iter().any(|a| a == "--verbose");
    let mut counts: std::collections::BTreeMap<String, usize> = Default::default();
    let mut minutes = 0.0;
    for name in &probe.scenarios {
        for seed in probe.seed_range() {
            let (m, classes) = run(name, seed, pred, config.as_deref(), verbose);
            minutes += m;
            for c in classes {
                *counts.entry(c).or_default() += 1;
            }
        }
    }
    let total: usize = counts.values().sum();
    println!(
        "TOTAL {total} switches in {minutes:.1} min ({:.2} per 20 min)",
        total as f64 * 20.0 / minutes.max(1e-9)
    );
    for (k, v) in &counts {
        println!("  {k}: {v}");
    }
}

fn run(
    name: &str,
    seed: u64,
    pred: tagalong_prediction::PredictorKind,
    config: Option<&str>,
    verbose: bool,
) -> (f64, Vec<String>) {
    let scenario = Scenario::builtin(name).expect("built-in scenario");
    let lookalikes = scenario.crowd.lookalikes as u32;
    let world = scenario.resolve_world().expect("world");
    let mut sim = Simulator::new(&scenario, world.clone(), seed).expect("sim");
    let base: StackConfig = common::stack_config(config);
    let cfg = StackConfig {
        predictor: pred,
        robot: scenario.robot.description(base.robot.control_period_s),
        ..base
    };
    let period = cfg.robot.control_period_s;
    let start = sim.truth().robot.map_from_base;
    let mut stack = Stack::new(cfg, world.grid.clone(), world.topo.clone(), start);
    let eval = tagalong_eval::EvalConfig::default();
    let mut operator = Operator::default();
    let mut cmd = Twist::STOP;
    let mut tagged = false;
    let mut last_frame = None;
    let mut next_tick = 0.0;
    let mut samples: Vec<Sample> = Vec::new();
    while !sim.is_done() {
        for msg in sim.step(cmd) {
            if let Some(frame) = deliver(&mut stack, msg.payload) {
                last_frame = Some(frame);
            }
        }
        let now = sim.now();
        if now.secs() + 1e-9 < next_tick {
            continue;
        }
        next_tick += period;
        let out = stack.tick(now);
        let truth = sim.truth();
        let mut retagged = false;
        let retag_due = tagged
            && operator.due
            && last_frame.as_ref().is_some_and(
                |(_, ct): &(
                    tagalong_core::DetectionFrame,
                    tagalong_sim_sensors::CameraTruth,
                )| { ct.detection_person.contains(&Some(truth.target_id)) },
            );
        if !tagged || retag_due {
            if let Some((frame, ct)) = &last_frame {
                if let Some((u, v)) = target_click(frame, ct, truth.target_id) {
                    let ok = stack.on_input(Input::TagAtPixel { u, v }).is_ok();
                    if ok && tagged {
                        operator.retagged(now.secs());
                        retagged = true;
                    }
                    tagged |= ok;
                }
            }
        }
        cmd = out.command;
        let tgt = truth.target().map_or(Point2::ZERO, |p| p.position);
        let is_tr = tracked(out.target.state);
        let cam_person = match (out.target.matched_detection, &last_frame) {
            (Some(i), Some((_, ct))) => ct.detection_person.get(i).copied().flatten(),
            _ => None,
        };
        let lidar_person = out.target.estimate.as_ref().and_then(|e| {
            truth
                .people
                .iter()
                .map(|p| (p.id, p.position.distance(e.position)))
                .min_by(|a, b| a.1.total_cmp(&b.1))
        });
        let credited = if !is_tr {
            None
        } else if cam_person.is_some() {
            cam_person
        } else {
            lidar_person
                .filter(|&(_, d)| d <= eval.reacquire_radius_m)
                .map(|(p, _)| p)
        };
        let decision = stack
            .perception()
            .last_reacquisition_decisions()
            .iter()
            .map(|(id, d)| {
                format!(
                    "img{id}:a={:.3},{:?},{}",
                    d.appearance,
                    d.position,
                    if d.accepted { "ACC" } else { "rej" }
                )
            })
            .collect::<Vec<_>>()
            .join(" ");
        let s = Sample {
            t: now.secs(),
            state: out.target.state,
            img: out.target.image_track_id,
            pid: stack.perception().target_person_id(),
            credited,
            cam_person,
            lidar_person,
            observable: truth.target_view.observable,
            d_target: out
                .target
                .estimate
                .as_ref()
                .map(|e| (e.position.distance(tgt) * 100.0).round() / 100.0),
            decision,
            retagged,
        };
        if tagged {
            let held = is_tr
                && credited == Some(truth.target_id)
                && out
                    .target
                    .estimate
                    .as_ref()
                    .is_some_and(|e| e.position.distance(tgt) <= eval.reacquire_radius_m);
            operator.observe(s.t, s.observable, held, &eval);
        }
        samples.push(s);
    }
    let minutes = sim.now().secs() / 60.0;
    // Episodes of ≥ 1 s on someone else, after the first hold.
    let target = 0u32;
    let first = samples
        .iter()
        .position(|s| s.credited == Some(target))
        .unwrap_or(samples.len());
    let mut classes = Vec::new();
    let mut k = first;
    while k < samples.len() {
        let wrong = |s: &Sample| s.credited.is_some_and(|p| p != target);
        if !wrong(&samples[k]) {
            k += 1;
            continue;
        }
        let mut m = k;
        while m < samples.len() && wrong(&samples[m]) {
            m += 1;
        }
        let t0 = samples[k].t;
        let t1 = samples.get(m).map_or(t0 + 1.0, |s| s.t);
        if t1 - t0 >= eval.id_switch_min_s - 1e-9 {
            let who = samples[k].credited.unwrap_or(u32::MAX);
            let look = if who >= 1 && who <= lookalikes {
                "lookalike"
            } else {
                "other"
            };
            // What happened in the 10 s before: the last sample holding the target, states.
            let from = samples[..k]
                .iter()
                .rposition(|s| s.credited == Some(target))
                .map_or(first, |i| i + 1);
            let window = &samples[from.max(k.saturating_sub(100))..=k];
            let held_img = samples.get(from.saturating_sub(1)).and_then(|s| s.img);
            let reacq_at = window.iter().rposition(|s| s.decision.contains("ACC"));
            let retag = window.iter().any(|s| s.retagged);
            let gap = t0 - samples[from.saturating_sub(1)].t;
            let s = &samples[k];
            let lidar_on_target = s.lidar_person.is_some_and(|(p, d)| p == target && d <= 0.5);
            let class = if retag {
                "retag".to_string()
            } else if let Some(r) = reacq_at {
                let before = if r > 0 {
                    window[r - 1].state
                } else {
                    window[r].state
                };
                let from_coast = matches!(
                    before,
                    TargetState::Coasting | TargetState::LidarOnly | TargetState::Tracking
                );
                format!(
                    "reacq/{}/{look}",
                    if from_coast {
                        "while-coasting"
                    } else {
                        "after-lost"
                    }
                )
            } else if s.img.is_some()
                && s.img == held_img
                && s.cam_person.is_some_and(|p| p != target)
            {
                format!(
                    "image-track-switched/{}/{look}",
                    if lidar_on_target {
                        "lidar-on-target"
                    } else {
                        "lidar-followed"
                    }
                )
            } else if s.cam_person.is_some_and(|p| p != target) && lidar_on_target {
                format!("held/camera/{look}")
            } else {
                format!("lidar-slid/{look}")
            };
            println!(
                "{name} s{seed} t={t0:.1}-{t1:.1} gap={gap:.1}s {class} who={who} state={:?} img={:?} pid={:?} cam={:?} lidar={:?} obs={}",
                s.state, s.img, s.pid, s.cam_person, s.lidar_person.map(|(p, d)| (p, (d * 100.0).round() / 100.0)), s.observable
            );
            if let Some(r) = reacq_at {
                println!(
                    "    accepted at {:.1} ({:?} before): {}",
                    window[r].t,
                    window[r.saturating_sub(1)].state,
                    window[r].decision
                );
            }
            if verbose {
                for w in &samples
                    [from.saturating_sub(5).max(k.saturating_sub(40))..(k + 3).min(samples.len())]
                {
                    println!(
                        "    {:.1} {:?} img={:?} pid={:?} cam={:?} lidar={:?} d_tgt={:?} obs={}{} {}",
                        w.t,
                        w.state,
                        w.img,
                        w.pid,
                        w.cam_person,
                        w.lidar_person.map(|(p, d)| (p, (d * 100.0).round() / 100.0)),
                        w.d_target,
                        w.observable,
                        if w.retagged { " RETAG" } else { "" },
                        w.decision
                    );
                }
            }
            classes.push(class);
        }
        k = m;
    }
    (minutes, classes)
}
