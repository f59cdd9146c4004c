//! Why does offline prediction quality not become closed-loop re-acquisition? Run a suite's
//! cases with the stack and, for every scored occlusion event, read the trace at the moment
//! the person reappeared and at the first time the stack took someone as the target again:
//!
//! - `engaged`: the predictor was steering (the stack did not think it still held the target);
//! - `covered`: the re-acquisition prior had the true person within the gate (3 σ of a
//!   hypothesis) when they reappeared; `mass1m`: the hypotheses' weight within 1 m of them;
//! - `in_fov`: the true person inside the camera's field of view (±hfov/2, ≤ 12 m, true pose);
//! - `accepted`: who the stack took next — the target (within 1 m of the truth) or someone
//!   else, and whether that one was inside the prior.
//!
//! `cargo run --release -p tagalong-harness --example event_probe -- SUITE SEEDS OFFSET
//! PREDICTOR[,PREDICTOR…] [CONFIG.toml]` prints one line per event and a table of counts.

use tagalong_core::{Point2, ReacquisitionPrior};
use tagalong_eval::events::{EventOutcome, OcclusionEvent};
use tagalong_harness::closed_loop::{run_scenario, RunOptions, TraceSample};
use tagalong_harness::pool::run_parallel;
use tagalong_harness::suites::suite_cases;
use tagalong_prediction::PredictorKind;
use tagalong_runtime::StackConfig;
use tagalong_tracking::target::TargetState;

const GATE_SIGMAS: f64 = 3.0;

#[derive(Default, Clone, Copy)]
struct Counts {
    events: usize,
    success: usize,
    held_at_start: usize,
    engaged: usize,
    covered: usize,
    covered_success: usize,
    uncovered_success: usize,
    in_fov: usize,
    in_fov_success: usize,
    next_target: usize,
    next_other_in_prior: usize,
    next_other_outside_prior: usize,
    next_other_no_prior: usize,
    next_none: usize,
    held_success: usize,
    held_engaged_covered: usize,
    covered_nothing_taken: usize,
    not_held_failed: usize,
}

impl Counts {
    fn add(&mut self, o: &Counts) {
        self.events += o.events;
        self.success += o.success;
        self.held_at_start += o.held_at_start;
        self.engaged += o.engaged;
        self.covered += o.covered;
        self.covered_success += o.covered_success;
        self.uncovered_success += o.uncovered_success;
        self.in_fov += o.in_fov;
        self.in_fov_success += o.in_fov_success;
        self.next_target += o.next_target;
        self.next_other_in_prior += o.next_other_in_prior;
        self.next_other_outside_prior += o.next_other_outside_prior;
        self.next_other_no_prior += o.next_other_no_prior;
        self.next_none += o.next_none;
        self.held_success += o.held_success;
        self.held_engaged_covered += o.held_engaged_covered;
        self.covered_nothing_taken += o.covered_nothing_taken;
        self.not_held_failed += o.not_held_failed;
    }
}

fn held(s: TargetState) -> bool {
    matches!(
        s,
        TargetState::Tracking | TargetState::LidarOnly | TargetState::Reacquired
    )
}

fn in_fov(s: &TraceSample, hfov: f64, range: f64) -> bool {
    let q = s.robot.inverse() * s.target;
    q.norm() <= range && q.angle().abs() <= 0.5 * hfov
}

fn covers(prior: Option<&ReacquisitionPrior>, p: Point2) -> Option<bool> {
    prior.map(|pr| pr.nearest_sigmas(p).is_some_and(|s| s <= GATE_SIGMAS))
}

/// The last prior handed in at or before index `i`.
fn prior_before(trace: &[TraceSample], i: usize) -> Option<&ReacquisitionPrior> {
    trace[..=i]
        .iter()
        .rev()
        .take(10)
        .find_map(|s| s.tick.prediction.as_ref().and_then(|p| p.prior.as_ref()))
}

fn probe(ev: &OcclusionEvent, trace: &[TraceSample], hfov: f64, c: &mut Counts) -> String {
    c.events += 1;
    let success = ev.is_success();
    c.success += usize::from(success);
    c.held_at_start += usize::from(ev.held_at_start);
    let Some(end) = ev.end else {
        return String::new();
    };
    let Some(i) = trace.iter().position(|s| s.t >= end - 1e-9) else {
        return String::new();
    };
    let at = &trace[i];
    let engaged = at.tick.prediction.is_some();
    c.engaged += usize::from(engaged);
    let prior = prior_before(trace, i);
    let cov = covers(prior, at.target);
    if cov == Some(true) {
        c.covered += 1;
        c.covered_success += usize::from(success);
    } else {
        c.uncovered_success += usize::from(success);
    }
    let mass1m: f64 = at.tick.prediction.as_ref().map_or(0.0, |p| {
        p.hypotheses
            .iter()
            .filter(|h| {
                h.position_at(tagalong_core::Stamp(at.t))
                    .is_some_and(|q| q.distance(at.target) <= 1.0)
            })
            .map(|h| h.weight)
            .sum()
    });
    let fov = in_fov(at, hfov, 12.0);
    c.in_fov += usize::from(fov);
    c.in_fov_success += usize::from(fov && success);
    // The next take-over after the event start: a held sample after a non-held one.
    let start = trace.iter().position(|s| s.t >= ev.start).unwrap_or(0);
    let horizon = end + 10.0;
    let mut next = "none".to_string();
    let mut seen_unheld = false;
    for j in start..trace.len() {
        let s = &trace[j];
        if s.t > horizon {
            break;
        }
        if !held(s.tick.target.state) {
            seen_unheld = true;
            continue;
        }
        if !seen_unheld {
            continue;
        }
        let Some(est) = s.target_estimate() else {
            continue;
        };
        if est.distance(s.target) <= 1.0 {
            next = "target".into();
            c.next_target += 1;
        } else {
            match covers(prior_before(trace, j.saturating_sub(1)), est) {
                Some(true) => {
                    next = "other_in_prior".into();
                    c.next_other_in_prior += 1;
                }
                Some(false) => {
                    next = "other_outside_prior".into();
                    c.next_other_outside_prior += 1;
                }
                None => {
                    next = "other_no_prior".into();
                    c.next_other_no_prior += 1;
                }
            }
        }
        break;
    }
    if next == "none" {
        c.next_none += 1;
        c.covered_nothing_taken += usize::from(cov == Some(true));
    }
    if ev.held_at_start {
        c.held_success += usize::from(success);
        c.held_engaged_covered += usize::from(engaged && cov == Some(true));
    } else {
        c.not_held_failed += usize::from(!success);
    }
    let outcome = match ev.outcome {
        EventOutcome::Reacquired { .. } => "ok".to_string(),
        _ => format!("{:?}", ev.failure),
    };
    // The mode the predictor was in when the person reappeared, and how far behind the
    // robot was when the event began (the pursuit gains or loses ground in between).
    let mode = at
        .tick
        .prediction
        .as_ref()
        .map_or("-".to_string(), |p| format!("{:?}", p.mode));
    let dist_start = trace
        .get(start)
        .map_or(f64::NAN, |s| s.robot.translation().distance(s.target));
    format!(
        "t={:.1}-{:.1} held_at_start={} engaged={} mode={} covered={:?} mass1m={:.2} in_fov={} \
         dist_start={:.1} dist={:.1} state={:?} next={} outcome={}",
        ev.start,
        end,
        ev.held_at_start,
        engaged,
        mode,
        cov,
        mass1m,
        fov,
        dist_start,
        ev.robot_distance_at_end_m.unwrap_or(f64::NAN),
        at.tick.target.state,
        next,
        outcome
    )
}

mod common;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let suite = args.get(1).map_or("generated", String::as_str);
    let seeds: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(4);
    let offset: u64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(0);
    let kinds: Vec<PredictorKind> = args
        .get(4)
        .map_or("belief", String::as_str)
        .split(',')
        .map(|k| k.parse().expect("predictor name"))
        .collect();
    let base: StackConfig = common::stack_config(args.get(5).map(String::as_str));
    let cases = suite_cases(suite, seeds, offset).expect("built-in suite");
    let workers: usize = std::env::var("PROBE_JOBS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2);
    let jobs: Vec<(PredictorKind, usize)> = kinds
        .iter()
        .flat_map(|&k| (0..cases.len()).map(move |i| (k, i)))
        .collect();
    // One run per job on the pool; each returns its events' lines and counts.
    let results = run_parallel(
        &jobs,
        workers,
        |&(kind, i)| {
            let case = &cases[i];
            let mut opts = RunOptions::new(case.seed, kind);
            opts.stack = StackConfig {
                predictor: kind,
                ..base.clone()
            };
            opts.trace_period_s = 0.1;
            let out = run_scenario(&case.scenario, &opts, &mut |_| {}).expect("run");
            let hfov = case.scenario.sensors.camera.intrinsics.hfov();
            let mut c = Counts::default();
            let lines: Vec<String> = out
                .timeline_score
                .events
                .iter()
                .filter(|e| e.is_scored())
                .map(|ev| {
                    let line = probe(ev, &out.trace, hfov, &mut c);
                    format!("{kind} {} seed {}: {line}", case.scenario.name, case.seed)
                })
                .collect();
            (lines, c)
        },
        |_, _| {},
    );
    let mut table: Vec<(PredictorKind, Counts)> =
        kinds.iter().map(|&k| (k, Counts::default())).collect();
    for (&(kind, _), r) in jobs.iter().zip(results) {
        let (lines, c) = r.expect("job");
        for l in lines {
            println!("{l}");
        }
        if let Some((_, t)) = table.iter_mut().find(|(k, _)| *k == kind) {
            t.add(&c);
        }
    }
    println!(
        "\n| predictor | scored events | re-acquired | held at start | predictor engaged at \
         reappearance | prior covered the person (re-acquired) | not covered: re-acquired | \
         person in camera FOV (re-acquired) | next take-over: target / other in prior / other \
         outside prior / other, no prior / none | held at start: re-acquired / engaged and \
         covered | covered, nobody taken | failed, began not held (cascade) |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    for (k, c) in table {
        println!(
            "| {k} | {} | {} | {} | {} | {} ({}) | {} | {} ({}) | {} / {} / {} / {} / {} | {} / {} | {} | {} |",
            c.events,
            c.success,
            c.held_at_start,
            c.engaged,
            c.covered,
            c.covered_success,
            c.uncovered_success,
            c.in_fov,
            c.in_fov_success,
            c.next_target,
            c.next_other_in_prior,
            c.next_other_outside_prior,
            c.next_other_no_prior,
            c.next_none,
            c.held_success,
            c.held_engaged_covered,
            c.covered_nothing_taken,
            c.not_held_failed
        );
    }
}
