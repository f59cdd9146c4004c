//! Decompose the LiDAR people tracker's CLEAR-MOT errors and the target's error while
//! visible, with the truth-following driver (the robot's path the same for every version).
//!
//! `cargo run --release -p tagalong-harness --example crowd_probe -- SCENARIOS SEEDS [CONFIG.toml] [--seed-offset N] [--series]`
//! (SCENARIOS comma-separated, SEEDS a count; predictor `belief`). Per scenario:
//! - MOTA's parts as fractions of the ground-truth count (everyone with ≥ 3 beams on them,
//!   sampled at 5 Hz, as the bench does): FN, FP, ID switches;
//! - every FN classified by what the tracker had near that person: a tentative track
//!   (≤ 0.5 m), a confirmed track 0.5–1 m away (offset), another visible person within 0.6 m
//!   (two bodies in one cluster), else nothing, inside or outside the camera's view;
//! - every FP: on a person the LiDAR does not see (< 3 beams: a coasting track on an occluded
//!   person), beside a person already matched (a duplicate), 0.5–1 m from a person (offset),
//!   or a ghost (> 1 m from anyone);
//! - the target estimate while the target is visible and tracked: RMS distance to the true
//!   target, and the share of samples where it lies within 0.5 m of another person, nearer to
//!   them than to the target, plus the RMS over the samples on the target.
//!
//! With `--series`, one line per visible sample with the target error above 0.3 m.

use std::collections::BTreeMap;
use tagalong_core::Point2;
use tagalong_eval::mot::{self, MotFrame};
use tagalong_eval::run_metrics::Driver;
use tagalong_harness::closed_loop::{LoopControl, LoopView};
use tagalong_harness::{run_scenario_observed, RunOptions};
use tagalong_prediction::PredictorKind;
use tagalong_runtime::StackConfig;
use tagalong_sim::{lidar_beams_on, Scenario, Simulator};
use tagalong_tracking::target::TargetState;

mod common;
use common::ProbeArgs;

#[derive(Default)]
struct Tally {
    runs: Vec<mot::MotSummary>,
    /// The same with only the hypotheses measured within 0.5 s.
    runs_seen: Vec<mot::MotSummary>,
    /// IDF1 of the seen hypotheses under oracle relabellings (how much of the IDF1 loss each
    /// cause explains): a new track takes the id of its person's previous track when that
    /// one was pruned (`prune`); also when it still coasted (`prune+dup`); every matched
    /// hypothesis carries its person's id (`perfect`: the detection-limited bound).
    oracle_idf1: BTreeMap<&'static str, Vec<f64>>,
    /// Identity-layer links (`perception.identity`): right (both ids last matched to the same
    /// person), wrong, unscored (one side never matched).
    links: [usize; 3],
    fn_class: BTreeMap<&'static str, usize>,
    fp_class: BTreeMap<&'static str, usize>,
    /// FP and TP hypotheses by the age of their last LiDAR update.
    fp_age: BTreeMap<&'static str, usize>,
    tp_age: BTreeMap<&'static str, usize>,
    /// ID switches (of the per-frame matching below) by what became of the previous track
    /// and where the new one came from.
    sw_class: BTreeMap<String, usize>,
    gt: usize,
    tgt_n: usize,
    tgt_sq: f64,
    tgt_on_other: usize,
    tgt_on_target_sq: f64,
    tgt_on_target_n: usize,
    tgt_far: usize,
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let probe = ProbeArgs::parse(&args, "paper-11");
    let config = args.get(3).filter(|a| !a.starts_with("--")).cloned();
    let series = args.iter().any(|a| a == "--series");
    let switches = args.iter().any(|a| a == "--switches");
    let base: StackConfig = common::stack_config(config.as_deref());
    println!("| scenario | MOTA | FN | FP | IDSW | IDF1 | FN: tentative / offset / merged / none in view / none outside | FP: occluded person / duplicate / offset / ghost | target RMSE visible | on another person | RMSE on target | > 0.5 m, on nobody |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    for name in &probe.scenarios {
        let mut tally = Tally::default();
        for seed in probe.seed_range() {
            run(name, seed, &base, &mut tally, series, switches);
        }
        let g = tally.gt.max(1) as f64;
        let (fnn, fp, idsw): (usize, usize, usize) = tally.runs.iter().fold((0, 0, 0), |a, m| {
            (
                a.0 + m.false_negatives,
                a.1 + m.false_positives,
                a.2 + m.id_switches,
            )
        });
        let mota = 1.0 - (fnn + fp + idsw) as f64 / g;
        let idf1 = tally.runs.iter().map(|m| m.idf1).sum::<f64>() / tally.runs.len() as f64;
        let c = |m: &BTreeMap<&str, usize>, k: &str| *m.get(k).unwrap_or(&0) as f64 / g;
        let tn = tally.tgt_n.max(1) as f64;
        println!(
            "| {name} | {mota:.2} | {:.3} | {:.3} | {:.3} | {idf1:.2} | {:.3} / {:.3} / {:.3} / {:.3} / {:.3} | {:.3} / {:.3} / {:.3} / {:.3} | {:.2} m | {:.1} % | {:.2} m | {:.1} % |",
            fnn as f64 / g,
            fp as f64 / g,
            idsw as f64 / g,
            c(&tally.fn_class, "tentative"),
            c(&tally.fn_class, "offset"),
            c(&tally.fn_class, "merged"),
            c(&tally.fn_class, "none-in-view"),
            c(&tally.fn_class, "none-outside"),
            c(&tally.fp_class, "occluded"),
            c(&tally.fp_class, "duplicate"),
            c(&tally.fp_class, "offset"),
            c(&tally.fp_class, "ghost"),
            (tally.tgt_sq / tn).sqrt(),
            100.0 * tally.tgt_on_other as f64 / tn,
            (tally.tgt_on_target_sq / tally.tgt_on_target_n.max(1) as f64).sqrt(),
            100.0 * tally.tgt_far as f64 / tn,
        );
        let ages = |m: &BTreeMap<&str, usize>| {
            m.iter()
                .map(|(k, n)| format!("{k}: {:.3}", *n as f64 / g))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let (sf, sp, si) = tally.runs_seen.iter().fold((0, 0, 0), |a, m| {
            (
                a.0 + m.false_negatives,
                a.1 + m.false_positives,
                a.2 + m.id_switches,
            )
        });
        let sidf1 =
            tally.runs_seen.iter().map(|m| m.idf1).sum::<f64>() / tally.runs_seen.len() as f64;
        println!(
            "  {name} seen ≤ 0.5 s only: MOTA {:.2} FN {:.3} FP {:.3} IDSW {:.3} IDF1 {sidf1:.2}",
            1.0 - (sf + sp + si) as f64 / g,
            sf as f64 / g,
            sp as f64 / g,
            si as f64 / g
        );
        for (k, v) in &tally.oracle_idf1 {
            println!(
                "  {name} oracle IDF1 {k}: {:.2}",
                v.iter().sum::<f64>() / v.len().max(1) as f64
            );
        }
        println!(
            "  {name} identity links right / wrong / unscored: {} / {} / {}",
            tally.links[0], tally.links[1], tally.links[2]
        );
        for (k, n) in &tally.sw_class {
            println!("  {name} switch {k}: {n}");
        }
        println!("  {name} FP by LiDAR age (per GT): {}", ages(&tally.fp_age));
        println!("  {name} TP by LiDAR age (per GT): {}", ages(&tally.tp_age));
    }
}

fn run(name: &str, seed: u64, base: &StackConfig, tally: &mut Tally, series: bool, switches: bool) {
    let scenario = Scenario::builtin(name).expect("built-in scenario");
    let world = scenario.resolve_world().expect("world");
    let lidar = Simulator::new(&scenario, world.clone(), seed)
        .expect("sim")
        .sensors_config()
        .lidar
        .clone();
    let mut opts = RunOptions::new(seed, PredictorKind::Belief);
    opts.driver = Driver::Truth;
    opts.stack = StackConfig {
        predictor: PredictorKind::Belief,
        ..base.clone()
    };
    let cam = base.perception.camera;
    let mut next_mot = 0.0;
    let mut frames: Vec<MotFrame<Point2>> = Vec::new();
    let mut frames_seen: Vec<MotFrame<Point2>> = Vec::new();
    // Per true person: last matched track id and the time of that match.
    let mut last_hyp: BTreeMap<u64, (u64, f64)> = BTreeMap::new();
    // Oracle relabellings (see `Tally::oracle_idf1`): hypothesis id → canonical id.
    let mut canon_prune: BTreeMap<u64, u64> = BTreeMap::new();
    let mut canon_dup: BTreeMap<u64, u64> = BTreeMap::new();
    let mut ever_matched: std::collections::BTreeSet<u64> = Default::default();
    let mut frames_oracle: [Vec<MotFrame<Point2>>; 3] = Default::default();
    // Per hypothesis: frames matched to each person (the `track-majority` oracle) and the
    // person it was last matched to.
    let mut hyp_gt: BTreeMap<u64, BTreeMap<u64, usize>> = BTreeMap::new();
    let mut last_gt: BTreeMap<u64, u64> = BTreeMap::new();
    let mut links_seen = 0usize;
    let mut link_tally = [0usize; 3];
    let mut observer = |v: LoopView<'_>| {
        let truth = v.truth;
        let now = truth.stamp.secs();
        // The target while visible and tracked (as the bench's `target_rmse_visible_m`).
        let tracked = matches!(
            v.tick.target.state,
            TargetState::Tracking | TargetState::LidarOnly | TargetState::Reacquired
        );
        if tracked && truth.target_view.observable {
            if let (Some(e), Some(tp)) = (&v.tick.target.estimate, truth.target()) {
                let d = e.position.distance(tp.position);
                let other = truth
                    .people
                    .iter()
                    .filter(|p| p.id != truth.target_id)
                    .map(|p| p.position.distance(e.position))
                    .fold(f64::INFINITY, f64::min);
                tally.tgt_n += 1;
                tally.tgt_sq += d * d;
                if other < d && other <= 0.5 {
                    tally.tgt_on_other += 1;
                } else if d <= 0.5 {
                    tally.tgt_on_target_sq += d * d;
                    tally.tgt_on_target_n += 1;
                } else {
                    tally.tgt_far += 1;
                }
                if series && d > 0.3 {
                    println!(
                        "  {name} s{seed} t={now:.1} state={:?} d_target={d:.2} d_other={other:.2} pid={:?}",
                        v.tick.target.state,
                        v.stack.perception().target_person_id()
                    );
                }
            }
        }
        if now + 1e-9 < next_mot {
            return LoopControl::Continue;
        }
        next_mot += 0.2;
        let robot = truth.robot;
        let beams: Vec<usize> = (0..truth.people.len())
            .map(|i| lidar_beams_on(&lidar, &world.grid, &robot, &truth.people, i))
            .collect();
        let gt: Vec<(u64, Point2)> = (0..truth.people.len())
            .filter(|&i| beams[i] >= 3)
            .map(|i| {
                (
                    tagalong_harness::closed_loop::mot_id(&truth.people[i]),
                    truth.people[i].position,
                )
            })
            .collect();
        let hyp: Vec<(u64, Point2)> = v.tick.people.iter().map(|p| (p.id, p.position)).collect();
        // A per-frame matching (≤ 0.5 m) for the classes; the counts come from
        // `mot::evaluate` over the whole run.
        let matched = frame_matching(&gt, &hyp, &last_hyp);
        let tracks = v.stack.perception().person_tracks();
        let links = v.stack.perception().identity().links();
        for l in &links[links_seen..] {
            match (last_gt.get(&l.from), last_gt.get(&l.to)) {
                (Some(a), Some(b)) if a == b => link_tally[0] += 1,
                (Some(_), Some(_)) => link_tally[1] += 1,
                _ => link_tally[2] += 1,
            }
        }
        links_seen = links.len();
        for &(gi, hi) in &matched {
            *hyp_gt
                .entry(hyp[hi].0)
                .or_default()
                .entry(gt[gi].0)
                .or_default() += 1;
            last_gt.insert(hyp[hi].0, gt[gi].0);
            let (gid, hid) = (gt[gi].0, hyp[hi].0);
            if ever_matched.insert(hid) {
                if let Some(&(old, _)) = last_hyp.get(&gid) {
                    let pruned = !tracks.iter().any(|t| t.id == old);
                    let c = *canon_dup.get(&old).unwrap_or(&old);
                    canon_dup.insert(hid, c);
                    if pruned {
                        let c = *canon_prune.get(&old).unwrap_or(&old);
                        canon_prune.insert(hid, c);
                    }
                }
            }
            if let Some(&(old, t_old)) = last_hyp.get(&gid) {
                if old != hid {
                    let gap = now - t_old;
                    let old_state = match tracks.iter().find(|t| t.id == old) {
                        None => "old pruned",
                        Some(t) if t.last_lidar.is_some_and(|l| truth.stamp.since(l) <= 0.15) => {
                            "old measured"
                        }
                        Some(_) => "old coasting",
                    };
                    let new_age = tracks
                        .iter()
                        .find(|t| t.id == hid)
                        .map_or(f64::NAN, |t| truth.stamp.since(t.born));
                    let new_from = if new_age <= gap + 0.5 {
                        "new born in gap"
                    } else if last_hyp.values().any(|&(h, _)| h == hid) {
                        "new was another's"
                    } else {
                        "new older"
                    };
                    let gap_class = if gap <= 0.25 {
                        "gap 0"
                    } else if gap <= 2.0 {
                        "gap ≤2s"
                    } else {
                        "gap >2s"
                    };
                    if switches {
                        let g = gt[gi].1;
                        let old_at = tracks
                            .iter()
                            .find(|t| t.id == old)
                            .map_or(f64::NAN, |t| t.belief.position().distance(g));
                        let (other, d_other) = gt
                            .iter()
                            .filter(|(o, _)| *o != gid)
                            .map(|(o, p)| (*o, p.distance(g)))
                            .min_by(|a, b| a.1.total_cmp(&b.1))
                            .unwrap_or((u64::MAX, f64::NAN));
                        let was = last_hyp
                            .iter()
                            .find(|(_, &(h, _))| h == hid)
                            .map_or("-".to_string(), |(p, (_, t))| format!("p{p}@{t:.1}"));
                        let gi_truth = truth
                            .people
                            .iter()
                            .position(|p| tagalong_harness::closed_loop::mot_id(p) == gid);
                        let (range, nbeams) = gi_truth.map_or((f64::NAN, 0), |i| {
                            (
                                truth.people[i]
                                    .position
                                    .distance(robot.map_from_base.translation()),
                                beams[i],
                            )
                        });
                        println!(
                            "  SW {name} s{seed} t={now:.1} p{gid} {old}->{hid} [{old_state} | {new_from} | {gap_class}] gap={gap:.1} old_off={old_at:.2} new_age={new_age:.1} was={was} nearest=p{other}@{d_other:.2} range={range:.1} beams={nbeams}"
                        );
                    }
                    *tally
                        .sw_class
                        .entry(format!("{old_state} | {new_from} | {gap_class}"))
                        .or_default() += 1;
                }
            }
            last_hyp.insert(gid, (hid, now));
        }
        let tentative: Vec<Point2> = v
            .stack
            .perception()
            .person_tracks()
            .iter()
            .filter(|t| !t.confirmed)
            .map(|t| t.belief.position())
            .collect();
        let map_from_cam = robot.map_from_base * cam.base_from_camera_planar();
        let cam_from_map = map_from_cam.inverse();
        let in_view = |p: Point2| {
            let q = cam_from_map * p;
            q.x > 0.0 && q.angle().abs() <= 0.5 * cam.hfov() && q.norm() <= 15.0
        };
        for (gi, (gid, g)) in gt.iter().enumerate() {
            if matched.iter().any(|&(a, _)| a == gi) {
                continue;
            }
            let near = |pts: &[Point2], r: f64| pts.iter().any(|p| p.distance(*g) <= r);
            let hyp_points: Vec<Point2> = hyp.iter().map(|h| h.1).collect();
            let class = if near(&tentative, 0.5) {
                "tentative"
            } else if near(&hyp_points, 1.0) {
                "offset"
            } else if gt
                .iter()
                .any(|(oid, o)| oid != gid && o.distance(*g) <= 0.6)
            {
                "merged"
            } else if in_view(*g) {
                "none-in-view"
            } else {
                "none-outside"
            };
            *tally.fn_class.entry(class).or_default() += 1;
        }
        let age_of = |id: u64| {
            let tr = v
                .stack
                .perception()
                .person_tracks()
                .iter()
                .find(|t| t.id == id);
            let age = tr
                .and_then(|t| t.last_lidar)
                .map_or(f64::INFINITY, |l| truth.stamp.since(l));
            match age {
                a if a <= 0.15 => "a<=0.15s",
                a if a <= 0.5 => "b<=0.5s",
                a if a <= 1.0 => "c<=1s",
                a if a <= 2.0 => "d<=2s",
                _ => "e>2s",
            }
        };
        for (hi, (hid, h)) in hyp.iter().enumerate() {
            if matched.iter().any(|&(_, b)| b == hi) {
                *tally.tp_age.entry(age_of(*hid)).or_default() += 1;
                continue;
            }
            *tally.fp_age.entry(age_of(*hid)).or_default() += 1;
            let nearest = (0..truth.people.len())
                .map(|i| (i, truth.people[i].position.distance(*h)))
                .min_by(|a, b| a.1.total_cmp(&b.1));
            let class = match nearest {
                Some((i, d)) if d <= 0.5 && beams[i] < 3 => "occluded",
                Some((_, d)) if d <= 0.5 => "duplicate",
                Some((_, d)) if d <= 1.0 => "offset",
                _ => "ghost",
            };
            *tally.fp_class.entry(class).or_default() += 1;
        }
        tally.gt += gt.len();
        let seen: Vec<(u64, Point2)> = hyp
            .iter()
            .copied()
            .filter(|(id, _)| {
                v.stack
                    .perception()
                    .person_tracks()
                    .iter()
                    .find(|t| t.id == *id)
                    .and_then(|t| t.last_lidar)
                    .is_some_and(|l| truth.stamp.since(l) <= 0.5)
            })
            .collect();
        let relabel = |m: &BTreeMap<u64, u64>| -> Vec<(u64, Point2)> {
            seen.iter()
                .map(|&(id, p)| (*m.get(&id).unwrap_or(&id), p))
                .collect()
        };
        let perfect: Vec<(u64, Point2)> = seen
            .iter()
            .map(|&(id, p)| {
                let g = matched
                    .iter()
                    .find(|&&(_, hi)| hyp[hi].0 == id)
                    .map(|&(gi, _)| gt[gi].0 + (1 << 40));
                (g.unwrap_or(id), p)
            })
            .collect();
        for (k, h) in [relabel(&canon_prune), relabel(&canon_dup), perfect]
            .into_iter()
            .enumerate()
        {
            frames_oracle[k].push(MotFrame {
                gt: gt.clone(),
                hyp: h,
            });
        }
        frames_seen.push(MotFrame {
            gt: gt.clone(),
            hyp: seen,
        });
        frames.push(MotFrame { gt, hyp });
        LoopControl::Continue
    };
    run_scenario_observed(&scenario, &opts, &mut |_| {}, &mut observer).expect("run");
    tally.runs.push(mot::evaluate(&frames, mot::euclidean, 0.5));
    tally
        .runs_seen
        .push(mot::evaluate(&frames_seen, mot::euclidean, 0.5));
    for (k, n) in link_tally.into_iter().enumerate() {
        tally.links[k] += n;
    }
    // Every track relabelled by the person it was matched to most: the IDF1 left when the
    // fragments are joined perfectly and only the tracks that wander between people remain.
    let majority: BTreeMap<u64, u64> = hyp_gt
        .iter()
        .filter_map(|(h, m)| {
            m.iter()
                .max_by(|a, b| a.1.cmp(b.1).then(b.0.cmp(a.0)))
                .map(|(g, _)| (*h, *g + (1 << 40)))
        })
        .collect();
    let joined: Vec<MotFrame<Point2>> = frames_seen
        .iter()
        .map(|f| MotFrame {
            gt: f.gt.clone(),
            hyp: f
                .hyp
                .iter()
                .map(|&(id, p)| (*majority.get(&id).unwrap_or(&id), p))
                .collect(),
        })
        .collect();
    tally
        .oracle_idf1
        .entry("track-majority")
        .or_default()
        .push(mot::evaluate(&joined, mot::euclidean, 0.5).idf1);
    for (k, f) in ["prune", "prune+dup", "perfect"]
        .into_iter()
        .zip(&frames_oracle)
    {
        tally
            .oracle_idf1
            .entry(k)
            .or_default()
            .push(mot::evaluate(f, mot::euclidean, 0.5).idf1);
    }
}

/// One frame's matching within 0.5 m (for classification only): last correspondences that
/// still hold first (as CLEAR-MOT keeps them), then greedy nearest.
fn frame_matching(
    gt: &[(u64, Point2)],
    hyp: &[(u64, Point2)],
    last: &BTreeMap<u64, (u64, f64)>,
) -> Vec<(usize, usize)> {
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (i, g) in gt.iter().enumerate() {
        for (j, h) in hyp.iter().enumerate() {
            let d = g.1.distance(h.1);
            if d <= 0.5 {
                let kept = last.get(&g.0).is_some_and(|&(hid, _)| hid == h.0);
                pairs.push((if kept { -1.0 } else { d }, i, j));
            }
        }
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (mut gu, mut hu) = (vec![false; gt.len()], vec![false; hyp.len()]);
    let mut out = Vec::new();
    for (_, i, j) in pairs {
        if !gu[i] && !hu[j] {
            gu[i] = true;
            hu[j] = true;
            out.push((i, j));
        }
    }
    out
}
