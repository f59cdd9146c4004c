//! What the LiDAR people tracker did around a few people, tick by tick, with the truth-following
//! driver: each named person's true position and speed, and every track within 1.5 m of them
//! (id, position, speed and heading, position σ, whether the latest scan updated it and with
//! which cluster centre, confirmed or tentative, bound image id), the nearest true person
//! beside each track's cluster. For reading the identity switches `crowd_probe --switches`
//! lists.
//!
//! `cargo run --release -p tagalong-harness --example pair_probe -- SCENARIO SEED T0 T1 PERSON[,PERSON…] [CONFIG.toml]`
//! (PERSON: the simulator's person id, the low 32 bits of `crowd_probe`'s `p…` numbers).

use tagalong_eval::run_metrics::Driver;
use tagalong_harness::closed_loop::{LoopControl, LoopView};
use tagalong_harness::{run_scenario_observed, RunOptions};
use tagalong_prediction::PredictorKind;
use tagalong_runtime::StackConfig;

mod common;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let usage = "pair_probe SCENARIO SEED T0 T1 PERSON[,PERSON…] [CONFIG.toml]";
    let arg = |i: usize| args.get(i).unwrap_or_else(|| panic!("usage: {usage}"));
    let scenario = common::scenario_named(arg(1));
    let seed: u64 = arg(2).parse().expect("seed");
    let (t0, t1): (f64, f64) = (arg(3).parse().expect("T0"), arg(4).parse().expect("T1"));
    let who: Vec<u32> = arg(5)
        .split(',')
        .map(|s| s.parse().expect("person id"))
        .collect();
    let base: StackConfig = common::stack_config(args.get(6).map(String::as_str));
    let mut opts = RunOptions::new(seed, PredictorKind::Belief);
    opts.driver = Driver::Truth;
    opts.stack = StackConfig {
        predictor: PredictorKind::Belief,
        ..base
    };
    opts.duration_s = Some(t1);
    let mut observer = |v: LoopView<'_>| {
        let t = v.truth.stamp.secs();
        if t + 1e-9 < t0 {
            return LoopControl::Continue;
        }
        let robot = v.truth.robot.map_from_base.translation();
        let nearest_person = |p: tagalong_core::Point2| {
            v.truth
                .people
                .iter()
                .map(|q| (q.id, q.position.distance(p)))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map_or("-".to_string(), |(id, d)| format!("p{id}@{d:.2}"))
        };
        let mut line = format!("{t:6.1}");
        let mut shown = std::collections::BTreeSet::new();
        for &id in &who {
            let Some(p) = v.truth.people.iter().find(|p| p.id == id) else {
                continue;
            };
            line += &format!(
                " | p{id} ({:.2},{:.2}) v={:.2} r={:.1}",
                p.position.x,
                p.position.y,
                p.velocity.norm(),
                p.position.distance(robot)
            );
            for tr in v.stack.perception().person_tracks() {
                let q = tr.belief.position();
                if q.distance(p.position) > 1.5 || !shown.insert(tr.id) {
                    continue;
                }
                let sigma = (0.5 * (tr.belief.cov[(0, 0)] + tr.belief.cov[(1, 1)])).sqrt();
                let z = tr
                    .last_z
                    .filter(|_| tr.measured)
                    .map_or("coast".to_string(), |z| {
                        format!("z=({:.2},{:.2})~{}", z.x, z.y, nearest_person(z))
                    });
                line += &format!(
                    "\n        #{}{} ({:.2},{:.2}) s={:.2} h={:.2} σ={:.2} {z} img={:?} near={}",
                    tr.id,
                    if tr.confirmed { "" } else { "?" },
                    q.x,
                    q.y,
                    tr.belief.speed(),
                    tr.belief.heading(),
                    sigma,
                    tr.image_track_id,
                    nearest_person(q)
                );
            }
        }
        println!("{line}");
        LoopControl::Continue
    };
    run_scenario_observed(&scenario, &opts, &mut |_| {}, &mut observer).expect("run");
}
