//! Pictures of worlds and runs (SVG, via tagalong-viz).

use tagalong_core::Point2;
use tagalong_eval::run_metrics::RunMetrics;
use tagalong_eval::TimelineScore;
use tagalong_harness::{RunOutput, TraceSample};
use tagalong_maps::World;
use tagalong_viz::{Scene, Style};

const ROBOT: &str = "#D55E00";
const TARGET: &str = "#009E73";
const OTHERS: &str = "#999999";
const LANES: &str = "#56B4E9";
const HYP: &str = "#CC79A7";

/// Consecutive runs of `pts` whose steps are shorter than `max_step` metres.
fn split_at_jumps(pts: &[Point2], max_step: f64) -> Vec<&[Point2]> {
    let mut out = Vec::new();
    let mut start = 0;
    for i in 1..pts.len() {
        if pts[i].distance(pts[i - 1]) > max_step {
            out.push(&pts[start..i]);
            start = i;
        }
    }
    if start < pts.len() {
        out.push(&pts[start..]);
    }
    out
}

pub fn world_picture(world: &World) -> String {
    let mut s = Scene::for_grid(&world.grid, 16.0);
    s.title(&format!(
        "world {}: {} nodes, {} lanes (walking side {:?})",
        world.name,
        world.topo.nodes.len(),
        world.topo.lanes.len(),
        world.topo.walking_side
    ));
    s.draw_lanes(&world.topo, LANES);
    s.to_svg()
}

/// The whole run: lanes, other people's traces (faint), the target's true path, the robot's
/// true path, and where the target was lost (with the first hypotheses of each loss).
pub fn run_picture(world: &World, run: &RunOutput, title: &str) -> String {
    let mut s = Scene::for_grid(&world.grid, 16.0);
    s.title(title);
    s.draw_lanes(&world.topo, LANES);
    let n_people = run.trace.iter().map(|t| t.people.len()).max().unwrap_or(0);
    for k in 0..n_people {
        let pts: Vec<Point2> = run
            .trace
            .iter()
            .filter_map(|t| t.people.get(k).copied())
            .collect();
        // A person who left the view is respawned elsewhere: break the line at the jump.
        for piece in split_at_jumps(&pts, 2.0) {
            s.polyline(piece, &Style::new(OTHERS, 0.06).opacity(0.35));
        }
    }
    let target: Vec<Point2> = run.trace.iter().map(|t| t.target).collect();
    s.polyline(&target, &Style::new(TARGET, 0.12));
    let robot: Vec<Point2> = run.trace.iter().map(|t| t.robot.translation()).collect();
    s.polyline(&robot, &Style::new(ROBOT, 0.12));
    // The first hypotheses of each loss, and where the target was when it became unobservable.
    let mut was_lost = false;
    for t in &run.trace {
        let hypotheses = t.hypothesis_paths();
        let lost = !hypotheses.is_empty();
        if lost && !was_lost {
            for h in &hypotheses {
                s.polyline(h, &Style::new(HYP, 0.08).opacity(0.8).dashed());
            }
            s.ring(t.target, 0.35, HYP, 0.08);
        }
        was_lost = lost;
    }
    if let (Some(first), Some(last)) = (run.trace.first(), run.trace.last()) {
        s.circle(first.robot.translation(), 0.45, ROBOT, 0.5);
        s.circle(last.robot.translation(), 0.45, ROBOT, 0.9);
        s.circle(last.target, 0.25, TARGET, 0.9);
    }
    s.legend("robot (true path)", ROBOT);
    s.legend("target (true path)", TARGET);
    s.legend("other people", OTHERS);
    s.legend("walking lanes", LANES);
    s.legend("hypotheses at each loss", HYP);
    s.to_svg()
}

/// Zoomed pictures of a few occlusion events (preferring the last predictor's runs, which is
/// the default `belief`): the robot's and target's paths from 5 s before to 15 s after the
/// loss, and the hypotheses when the prediction started.
///
/// `trace_of` gives a run's trace: the one kept in memory, or — for a bench merged from shards,
/// which keep no traces — the same run simulated again (runs are deterministic, so it is the
/// same trace). It is asked only for the runs whose events are drawn.
pub fn write_event_pictures(
    out: &std::path::Path,
    scenarios: &[tagalong_sim::Scenario],
    runs: &[(&RunMetrics, &TimelineScore)],
    trace_of: &dyn Fn(usize) -> anyhow::Result<Vec<TraceSample>>,
    max_events: usize,
) -> anyhow::Result<()> {
    use anyhow::Context;
    let dir = out.join("events");
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut written = 0;
    let mut order: Vec<usize> = (0..runs.len()).collect();
    order.sort_by_key(|&i| std::cmp::Reverse(runs[i].0.predictor));
    for i in order {
        let (metrics, timeline_score) = runs[i];
        if written >= max_events || !timeline_score.events.iter().any(|e| e.is_scored()) {
            continue;
        }
        let Some(scn) = scenarios.iter().find(|s| s.name == metrics.scenario) else {
            continue;
        };
        let Ok(world) = scn.resolve_world() else {
            continue;
        };
        let trace = trace_of(i)?;
        for ev in timeline_score.events.iter().filter(|e| e.is_scored()) {
            if written >= max_events {
                return Ok(());
            }
            let seg: Vec<_> = trace
                .iter()
                .filter(|t| t.t >= ev.start - 5.0 && t.t <= ev.start + 15.0)
                .collect();
            if seg.len() < 2 {
                continue;
            }
            let pts: Vec<Point2> = seg
                .iter()
                .flat_map(|t| [t.robot.translation(), t.target])
                .collect();
            let (mut min, mut max) = (pts[0], pts[0]);
            for p in &pts {
                min = Point2::new(min.x.min(p.x), min.y.min(p.y));
                max = Point2::new(max.x.max(p.x), max.y.max(p.y));
            }
            let pad = 4.0;
            let mut s = Scene::for_grid(&world.grid, 40.0);
            s.set_view(min - Point2::new(pad, pad), max + Point2::new(pad, pad));
            s.title(&format!(
                "{} seed {} {}: occlusion at {:.1} s for {:.1} s → {:?}",
                metrics.scenario,
                metrics.seed,
                metrics.predictor,
                ev.start,
                ev.duration,
                ev.outcome
            ));
            s.draw_lanes(&world.topo, LANES);
            if let Some(first_lost) = seg
                .iter()
                .find(|t| t.t >= ev.start && !t.hypothesis_paths().is_empty())
            {
                for h in &first_lost.hypothesis_paths() {
                    s.polyline(h, &Style::new(HYP, 0.08).opacity(0.8).dashed());
                }
            }
            let target: Vec<Point2> = seg.iter().map(|t| t.target).collect();
            s.polyline(&target, &Style::new(TARGET, 0.1));
            let robot: Vec<Point2> = seg.iter().map(|t| t.robot.translation()).collect();
            s.polyline(&robot, &Style::new(ROBOT, 0.1));
            let est: Vec<Point2> = seg.iter().filter_map(|t| t.target_estimate()).collect();
            for e in est.iter().step_by(3) {
                s.circle(*e, 0.05, "#000000", 0.5);
            }
            if let Some(at) = seg.iter().find(|t| t.t >= ev.start) {
                s.ring(at.target, 0.35, HYP, 0.06);
                s.circle(at.robot.translation(), 0.45, ROBOT, 0.3);
            }
            s.legend("robot", ROBOT);
            s.legend("target (truth)", TARGET);
            s.legend("target estimate", "#000000");
            s.legend("hypotheses at loss", HYP);
            let name = format!(
                "{}-s{}-{}-t{:.0}.svg",
                metrics.scenario, metrics.seed, metrics.predictor, ev.start
            );
            std::fs::write(dir.join(&name), s.to_svg())
                .with_context(|| format!("writing {}", dir.join(&name).display()))?;
            written += 1;
        }
    }
    Ok(())
}
