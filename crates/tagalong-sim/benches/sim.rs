//! Real-time factor of the simulator (brief: `paper-11`, 60 s simulated, ≥ 200× real time).

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use std::time::Instant;
use tagalong_core::{Twist, VelocityLimits};
use tagalong_sim::{Scenario, Simulator, TruthFollower};

fn setup(scenario: &Scenario, world: &tagalong_maps::World) -> (Simulator, TruthFollower) {
    let sim = Simulator::new(scenario, world.clone(), 1).expect("scenario");
    (
        sim,
        TruthFollower::new(&world.grid, VelocityLimits::default()),
    )
}

/// 60 s of simulated time; returns the number of sensor messages.
fn run((mut sim, mut driver): (Simulator, TruthFollower), following: bool) -> usize {
    let mut messages = 0;
    let steps = (60.0 / sim.dt()).round() as usize;
    for _ in 0..steps {
        let cmd = if following {
            driver.command(sim.truth())
        } else {
            Twist::STOP
        };
        messages += sim.step(cmd).len();
    }
    messages
}

fn bench(c: &mut Criterion) {
    let scenario = Scenario::builtin("paper-11").expect("builtin");
    let world = scenario.resolve_world().expect("world");
    let t0 = Instant::now();
    let _ = setup(&scenario, &world);
    println!(
        "paper-11 setup (distance fields, spawns): {:.3} s",
        t0.elapsed().as_secs_f64()
    );
    for (label, following) in [("zero command", false), ("following", true)] {
        let state = setup(&scenario, &world);
        let t0 = Instant::now();
        let n = run(state, following);
        let wall = t0.elapsed().as_secs_f64();
        println!(
            "paper-11 60 s {label}: {wall:.3} s wall, {:.0}x real time, {n} messages",
            60.0 / wall
        );
    }
    let mut g = c.benchmark_group("paper-11 60 s");
    g.sample_size(10);
    for (label, following) in [("zero command", false), ("following", true)] {
        g.bench_function(label, |b| {
            b.iter_batched(
                || setup(&scenario, &world),
                |s| run(s, following),
                BatchSize::LargeInput,
            )
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
