//! Diagnose target losses: run a scenario with the stack and, in a time window, print per
//! scan what the LiDAR clustering made of the target and what the tracker did.
//!
//! `cargo run --release -p tagalong-harness --example loss_probe -- SCENARIO SEED PREDICTOR T0 T1 [CONFIG.toml]`

use tagalong_core::{Point2, Twist};
use tagalong_harness::closed_loop::{deliver, target_click};
use tagalong_runtime::{Input, Stack, StackConfig};
use tagalong_sim::{Scenario, SensorPayload, Simulator};
use tagalong_tracking::clustering::Clusterer;

mod common;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).map_or("paper-6", String::as_str);
    let seed: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1);
    let pred = args
        .get(3)
        .and_then(|s| s.parse().ok())
        .unwrap_or(tagalong_prediction::PredictorKind::Map);
    let t0: f64 = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(45.0);
    let t1: f64 = args.get(5).and_then(|s| s.parse().ok()).unwrap_or(52.0);
    let scenario = Scenario::builtin(name).expect("built-in scenario");
    let world = scenario.resolve_world().expect("world");
    let mut sim = Simulator::new(&scenario, world.clone(), seed).expect("sim");
    let base: StackConfig = common::stack_config(args.get(6).map(String::as_str));
    let cfg = StackConfig {
        predictor: pred,
        ..base
    };
    let clusterer = Clusterer::new(cfg.perception.clustering.clone());
    let start = sim.truth().robot.map_from_base;
    let mut stack = Stack::new(cfg, world.grid.clone(), world.topo.clone(), start);
    let mut cmd = Twist::STOP;
    let mut tagged = false;
    let mut last_frame = None;
    let mut next_tick = 0.0;
    let mut last_pose = start;
    while !sim.is_done() && sim.now().secs() < t1 {
        for msg in sim.step(cmd) {
            match msg.payload {
                SensorPayload::Scan(scan) => {
                    let now = sim.now().secs();
                    if now >= t0 {
                        let truth = sim.truth();
                        let tgt = truth.target().map_or(Point2::ZERO, |p| p.position);
                        let cl = clusterer.cluster(&scan, last_pose, &world.grid);
                        let near: Vec<String> = cl
                            .iter()
                            .filter(|c| {
                                c.centre.distance(tgt) < 1.2
                                    || c.points.iter().any(|p| p.distance(tgt) < 0.35)
                            })
                            .map(|c| {
                                format!(
                                    "{:?} c=({:.2},{:.2}) d={:.2} n={} w={:.2} wall={:.2}",
                                    c.kind,
                                    c.centre.x,
                                    c.centre.y,
                                    c.centre.distance(tgt),
                                    c.points.len(),
                                    c.width,
                                    c.wall_fraction
                                )
                            })
                            .collect();
                        let others: Vec<String> = truth
                            .people
                            .iter()
                            .filter(|p| p.id != truth.target_id && p.position.distance(tgt) < 1.5)
                            .map(|p| format!("#{} d={:.2}", p.id, p.position.distance(tgt)))
                            .collect();
                        println!(
                            "  scan {now:.2} tgt=({:.2},{:.2}) beams_on={} obs={} loc_err={:.2} clusters: {near:?} others: {others:?}",
                            tgt.x,
                            tgt.y,
                            truth.target_view.lidar_beams,
                            truth.target_view.observable,
                            last_pose.translation().distance(truth.robot.map_from_base.translation())
                        );
                    }
                    let _ = stack.on_input(Input::Scan(scan));
                }
                other => {
                    if let Some(frame) = deliver(&mut stack, other) {
                        last_frame = Some(frame);
                    }
                }
            }
        }
        let now = sim.now();
        if now.secs() + 1e-9 < next_tick {
            continue;
        }
        next_tick += 0.1;
        let out = stack.tick(now);
        last_pose = out.map_from_base;
        let truth = sim.truth();
        if !tagged {
            if let Some((u, v)) = last_frame
                .as_ref()
                .and_then(|(frame, ct)| target_click(frame, ct, truth.target_id))
            {
                tagged = stack.on_input(Input::TagAtPixel { u, v }).is_ok();
            }
        }
        cmd = out.command;
        if now.secs() >= t0 {
            let tgt = truth.target().map_or(Point2::ZERO, |p| p.position);
            let est = out.target.estimate.as_ref();
            println!(
                "tick {:.1} {:?} img={:?} est_err={:?} lidar_age={:?} cam_age={:?} robot_d={:.2} people_near={:?}",
                now.secs(),
                out.target.state,
                out.target.image_track_id,
                est.map(|e| (e.position.distance(tgt) * 100.0).round() / 100.0),
                out.target.last_lidar_update.map(|t| ((now.secs() - t.secs()) * 100.0).round() / 100.0),
                out.target.last_camera_update.map(|t| ((now.secs() - t.secs()) * 100.0).round() / 100.0),
                truth.robot.map_from_base.translation().distance(tgt),
                stack
                    .perception()
                    .person_tracks()
                    .iter()
                    .filter(|p| p.belief.position().distance(tgt) < 1.5)
                    .map(|p| format!(
                        "#{}{} d={:.2} born={:.1} img={:?} meas={} upd={}",
                        p.id,
                        if Some(p.id) == stack.perception().target_person_id() { "*" } else { "" },
                        p.belief.position().distance(tgt),
                        p.born.secs(),
                        p.image_track_id,
                        p.measured,
                        p.updates
                    ))
                    .collect::<Vec<_>>()
            );
        }
    }
}
