//! Real-time factor of the simulator (brief: `paper-11`, 60 s simulated, ≥ 200× real time).

use criterion::{criterion_group, criterion_main, Criterion};
use std::time::Instant;
use tagalong_core::{Twist, VelocityLimits};
use tagalong_sim::{Scenario, Simulator, TruthFollower};

fn run(scenario: &Scenario, world: &tagalong_maps::World, following: bool) -> usize {
    let mut sim = Simulator::new(scenario, world.clone(), 1).expect("scenario");
    let mut driver = TruthFollower::new(&world.grid, VelocityLimits::default());
    let mut messages = 0;
    let steps = (60.0 / sim.dt()).round() as usize;
    for _ in 0..steps {
        let cmd = if following { driver.command(sim.truth()) } else { Twist::STOP };
        messages += sim.step(cmd).len();
    }
    messages
}

fn bench(c: &mut Criterion) {
    let scenario = Scenario::builtin("paper-11").expect("builtin");
    let world = scenario.resolve_world().expect("world");
    for (label, following) in [("zero command", false), ("following", true)] {
        let t0 = Instant::now();
        let n = run(&scenario, &world, following);
        let wall = t0.elapsed().as_secs_f64();
        println!("paper-11 60 s {label}: {wall:.3} s wall, {:.0}x real time, {n} messages", 60.0 / wall);
    }
    let mut g = c.benchmark_group("paper-11 60 s");
    g.sample_size(10);
    g.bench_function("zero command", |b| b.iter(|| run(&scenario, &world, false)));
    g.bench_function("following", |b| b.iter(|| run(&scenario, &world, true)));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
