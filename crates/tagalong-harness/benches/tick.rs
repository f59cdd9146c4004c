//! The whole `Stack::tick` on paper-11 (the paper's densest scene, §IV-C) with realistic
//! messages. The simulator drives the closed loop for a warm-up and on for a recording; the
//! log (messages, the operator's tag, tick times) is then replayed into a fresh stack, which
//! is deterministic, so the replayed stack reaches the recorded state. The benchmark times
//! successive ticks of the recorded part, each after its control period's messages, and
//! rebuilds the warmed-up stack (untimed) when the recording runs out.

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use std::time::{Duration, Instant};
use tagalong_core::{Pose2, Stamp, Twist};
use tagalong_harness::closed_loop::to_input;
use tagalong_maps::World;
use tagalong_runtime::{Input, Stack, StackConfig};
use tagalong_sim::{Scenario, SensorPayload, Simulator};

/// Warm-up of the closed loop before the benchmarked ticks, s (sim time).
const WARM_UP_S: f64 = 20.0;
/// Recorded (benchmarked) control periods after the warm-up.
const RECORDED_S: f64 = 10.0;

/// What happened to the stack, in order.
enum Event {
    Message(SensorPayload),
    Tag(f64, f64),
    Tick(Stamp),
}

struct Log {
    world: World,
    start: Pose2,
    /// Events up to and including the last warm-up tick.
    warm_up: Vec<Event>,
    /// After the warm-up: each control period's events, ending with its tick.
    batches: Vec<Vec<Event>>,
}

fn apply(stack: &mut Stack, e: &Event) {
    match e {
        Event::Message(m) => {
            let (input, _) = to_input(m.clone());
            let _ = stack.on_input(input);
        }
        Event::Tag(u, v) => {
            let _ = stack.on_input(Input::TagAtPixel { u: *u, v: *v });
        }
        Event::Tick(now) => {
            black_box(stack.tick(*now));
        }
    }
}

/// Run paper-11 in closed loop with the stack driving and log everything it was given.
fn record(seed: u64) -> Log {
    let mut scenario = Scenario::builtin("paper-11").expect("built-in");
    scenario.duration_s = WARM_UP_S + RECORDED_S;
    let world = scenario.resolve_world().expect("world");
    let mut sim = Simulator::new(&scenario, world.clone(), seed).expect("simulator");
    let start = sim.truth().robot.map_from_base;
    let cfg = StackConfig::default();
    let period = cfg.robot.control_period_s;
    let mut stack = Stack::new(cfg, world.grid.clone(), world.topo.clone(), start);
    let (mut cmd, mut next_tick, mut tagged) = (Twist::STOP, 0.0, false);
    let mut events = Vec::new();
    let mut warm_up = None;
    let mut batches = Vec::new();
    while !sim.is_done() {
        for m in sim.step(cmd) {
            let tag = match (&m.payload, tagged) {
                (SensorPayload::Detections(f, truth), false) => {
                    let target = sim.truth().target_id;
                    truth
                        .detection_person
                        .iter()
                        .position(|&p| p == Some(target))
                        .map(|i| f.detections[i].bbox.center())
                }
                _ => None,
            };
            let e = Event::Message(m.payload);
            apply(&mut stack, &e);
            events.push(e);
            if let Some((u, v)) = tag {
                tagged = stack.on_input(Input::TagAtPixel { u, v }).is_ok();
                events.push(Event::Tag(u, v));
            }
        }
        let now = sim.now();
        if now.secs() + 1e-9 < next_tick {
            continue;
        }
        next_tick += period;
        cmd = stack.tick(now).command;
        events.push(Event::Tick(now));
        if now.secs() < WARM_UP_S {
            continue;
        }
        if warm_up.is_none() {
            warm_up = Some(std::mem::take(&mut events));
        } else {
            batches.push(std::mem::take(&mut events));
        }
    }
    assert!(tagged, "the operator tagged the target");
    Log {
        world,
        start,
        warm_up: warm_up.expect("ran past the warm-up"),
        batches,
    }
}

fn warmed_up(log: &Log) -> Stack {
    let mut stack = Stack::new(
        StackConfig::default(),
        log.world.grid.clone(),
        log.world.topo.clone(),
        log.start,
    );
    for e in &log.warm_up {
        apply(&mut stack, e);
    }
    stack
}

fn bench_tick(c: &mut Criterion) {
    let log = record(7);
    println!(
        "paper-11: {} warm-up events, {} recorded ticks",
        log.warm_up.len(),
        log.batches.len()
    );
    let mut stack = warmed_up(&log);
    let mut cursor = 0;
    c.bench_function("stack_tick_paper11", |b| {
        b.iter_custom(|iters| {
            let mut timed = Duration::ZERO;
            for _ in 0..iters {
                if cursor == log.batches.len() {
                    stack = warmed_up(&log);
                    cursor = 0;
                }
                let (tick, messages) = log.batches[cursor].split_last().expect("a tick");
                for e in messages {
                    apply(&mut stack, e);
                }
                let t0 = Instant::now();
                apply(&mut stack, tick);
                timed += t0.elapsed();
                cursor += 1;
            }
            timed
        })
    });
}

criterion_group!(benches, bench_tick);
criterion_main!(benches);
