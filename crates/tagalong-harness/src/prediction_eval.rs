//! Offline prediction quality (issue 5): independent of the closed loop, cut "losses" out of
//! simulated target tracks and score every predictor's hypotheses against where the person
//! really went (minADE/minFDE and hit rate at 1, 3, 5 and 7 s, `tagalong_prediction::quality`).
//!
//! This module knows nothing of the stack's tracker, planner or files: it drives the
//! simulator with the truth follower (realistic robot viewpoints), records the truth, and
//! hands each predictor a `LostTarget` made from the target's true state plus EKF-like noise.
//! One call of [`evaluate_run`] is one world × seed; callers run them in parallel.
//!
//! What each predictor sees for a loss at `t0` (documented in `docs/prediction.md`):
//! `on_lost` and `update` at `t0` with the robot's true pose and a scan simulated from it;
//! then, for variants with `look_s` set, more updates at `t0 + look_s[k]` while the robot
//! *stays put* at its `t0` pose (scans simulated from that pose with the true people of that
//! time, so negative information acts). The prediction of the last update is scored. No
//! tracked people are passed in (the tracker lost the target).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use tagalong_core::{Point2, Pose2, Stamp, TimedPoint, Twist};
use tagalong_prediction::quality::{
    aggregate, score_loss, score_prior, HorizonSummary, LossScore, QualityConfig,
};
use tagalong_prediction::{
    make_predictor, LostTarget, Observation, PredictionConfig, PredictorKind,
};
use tagalong_sim::{Scenario, Simulator, TruthFollower};
use tagalong_sim_sensors::{LidarSim, PersonTruth, RobotTruth};

/// Parameters of the offline evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PredictionEvalConfig {
    /// Simulated length of one run, s. Default 150.
    pub duration_s: f64,
    /// No loss before this time (the crowd settles), s. Default 5.
    pub lead_in_s: f64,
    /// Std of the noise added to the true position of the lost target, m. Default 0.1.
    pub position_noise_m: f64,
    /// Std of the noise added to the true heading, rad. Default 0.1 (≈ 6°).
    pub heading_noise_rad: f64,
    /// Std of the noise added to the true speed, m/s. Default 0.05.
    pub speed_noise_mps: f64,
    /// Spacing of the recorded truth, s. Default 0.05.
    pub truth_dt_s: f64,
    /// Detector range handed to the predictors, m. Default 12 (the runtime's default).
    pub camera_range_m: f64,
    /// Drive the robot with the truth follower (else it stands still). Default true.
    pub follow: bool,
    /// Which instants become losses. Default `uniform`.
    pub sampling: LossSampling,
    pub quality: QualityConfig,
    pub prediction: PredictionConfig,
}

impl Default for PredictionEvalConfig {
    fn default() -> Self {
        Self {
            duration_s: 150.0,
            lead_in_s: 5.0,
            position_noise_m: 0.1,
            heading_noise_rad: 0.1,
            speed_noise_mps: 0.05,
            truth_dt_s: 0.05,
            camera_range_m: 12.0,
            follow: true,
            sampling: LossSampling::Uniform,
            quality: QualityConfig::default(),
            prediction: PredictionConfig::default(),
        }
    }
}

/// Which instants of a run become losses (distinct recorded truth frames, seeded, in time
/// order, at least `lead_in_s` after the start and the longest horizon + 0.5 s before the end).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LossSampling {
    /// Any frame: the loss is "cut out" of the track wherever it falls, seen or not.
    #[default]
    Uniform,
    /// Only occlusion onsets: frames where the simulator's judgement of the target turns
    /// from observable to unobservable, at least 2 s after the previous onset (flicker is one
    /// occlusion); a run with fewer onsets than asked gives them all.
    Occluded,
}

/// One scored predictor setup: which predictor, and the extra updates it gets while the robot
/// stays put.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Variant {
    /// Row label in the tables.
    pub label: String,
    pub kind: PredictorKind,
    /// Offsets after the loss of the extra updates, s (empty: scored at the loss).
    pub look_s: Vec<f64>,
    /// Overrides `lanes.min_speed_mps` of the evaluation's `PredictionConfig`, m/s (`None`:
    /// as configured). The lane predictors time branches at no less than it (default 0.5),
    /// while the paper's target walks at 0.3 m/s.
    pub min_speed_mps: Option<f64>,
}

/// `none`, `cv`, `map` and `belief` scored at the loss, `belief` after 1 s of looking
/// (updates at +0.5 s and +1 s from where the robot stood), and `map`/`belief` with branches
/// timed from 0.2 m/s instead of the default 0.5 m/s floor.
pub fn default_variants() -> Vec<Variant> {
    let at_loss = |kind: PredictorKind| Variant {
        label: kind.as_str().to_string(),
        kind,
        look_s: Vec::new(),
        min_speed_mps: None,
    };
    let slow = |kind: PredictorKind| Variant {
        label: format!("{kind} (min speed 0.2)"),
        kind,
        look_s: Vec::new(),
        min_speed_mps: Some(0.2),
    };
    vec![
        at_loss(PredictorKind::None),
        at_loss(PredictorKind::Cv),
        at_loss(PredictorKind::Map),
        at_loss(PredictorKind::Belief),
        Variant {
            label: "belief+look1s".into(),
            kind: PredictorKind::Belief,
            look_s: vec![0.5, 1.0],
            min_speed_mps: None,
        },
        slow(PredictorKind::Map),
        slow(PredictorKind::Belief),
    ]
}

/// A named scenario to cut losses from.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalWorld {
    pub name: String,
    pub scenario: Scenario,
    /// Added to every job's seed for the simulator: 0 for the default worlds; a bench case's
    /// seed − 1 for a suite's building, so its first run is the closed loop's own run.
    pub seed_offset: u64,
}

/// The `paper` world (paper-6's crowd) and four procedural buildings: two `Grid` (loops)
/// and two `Tree` (junction-rich, no loops), each with paper-6's crowd of six.
pub fn default_worlds() -> Vec<EvalWorld> {
    let base = Scenario::builtin("paper-6").unwrap_or_default();
    let mut worlds = vec![EvalWorld {
        name: "paper".into(),
        scenario: base.clone(),
        seed_offset: 0,
    }];
    worlds.extend(crate::suites::BUILDINGS.iter().map(|b| {
        let name = format!("{}-s{}", b.style_label(), b.seed);
        EvalWorld {
            scenario: b.with_scenario(&base, name.clone()),
            name,
            seed_offset: 0,
        }
    }));
    worlds
}

/// The buildings of a bench suite (`generated`, `warehouse`: cases `offset + 1 ..= offset +
/// seeds`), each a world named after its case (`generated-7`): the same buildings the closed
/// loop runs, crowd included. `None` for another name. A world's first run uses the bench
/// case's own simulator seed, later runs the seeds after it.
pub fn suite_worlds(name: &str, seeds: u64, offset: u64) -> Option<Vec<EvalWorld>> {
    if !matches!(name, "generated" | "warehouse") {
        return None;
    }
    let cases = crate::suites::suite_cases(name, seeds, offset)?;
    Some(
        cases
            .into_iter()
            .map(|c| EvalWorld {
                name: format!("{name}-{}", c.seed),
                scenario: c.scenario,
                seed_offset: c.seed.saturating_sub(1),
            })
            .collect(),
    )
}

/// One unit of work: `losses` losses from one run of world `world` with simulator seed `seed`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct EvalJob {
    /// Index into the worlds.
    pub world: usize,
    pub seed: u64,
    pub losses: usize,
}

/// Split `total` losses evenly over `worlds` worlds and runs of at most `per_run` losses,
/// seeds 1, 2, … per world.
pub fn plan_jobs(worlds: usize, total: usize, per_run: usize) -> Vec<EvalJob> {
    let per_run = per_run.max(1);
    let mut jobs = Vec::new();
    if worlds == 0 {
        return jobs;
    }
    for w in 0..worlds {
        let mut left = total / worlds + usize::from(w < total % worlds);
        let mut seed = 1;
        while left > 0 {
            let n = left.min(per_run);
            jobs.push(EvalJob {
                world: w,
                seed,
                losses: n,
            });
            left -= n;
            seed += 1;
        }
    }
    jobs
}

/// One loss and every variant's scores for it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LossRecord {
    /// Loss time, s.
    pub stamp: f64,
    /// True speed of the target at the loss, m/s.
    pub true_speed_mps: f64,
    /// Whether the simulator judged the target observable at the loss.
    pub observable: bool,
    /// One per variant, in the variants' order.
    pub scores: Vec<LossScore>,
}

/// The losses of one run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunScores {
    pub world: String,
    pub seed: u64,
    /// Losses asked for; `losses.len()` can be smaller when the run had no target.
    pub requested: usize,
    pub losses: Vec<LossRecord>,
}

/// The evaluation could not run.
#[derive(Debug, thiserror::Error)]
pub enum PredictionEvalError {
    #[error("world {world}: {message}")]
    Scenario { world: String, message: String },
}

/// The recorded truth at one instant.
struct Frame {
    stamp: Stamp,
    robot: Pose2,
    people: Vec<PersonTruth>,
    target: usize,
    observable: bool,
}

fn gaussian(rng: &mut impl Rng, std: f64) -> f64 {
    // Box–Muller; `1 − u` keeps the logarithm finite.
    let u1: f64 = 1.0 - rng.gen::<f64>();
    let u2: f64 = rng.gen::<f64>();
    let std = if std.is_finite() { std.max(0.0) } else { 0.0 };
    std * (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Run the simulator once (world × seed), cut `losses` losses at seeded random times and
/// score every variant. Deterministic: the same inputs give bit-identical scores.
pub fn evaluate_run(
    world: &EvalWorld,
    seed: u64,
    losses: usize,
    variants: &[Variant],
    cfg: &PredictionEvalConfig,
) -> Result<RunScores, PredictionEvalError> {
    let err = |message: String| PredictionEvalError::Scenario {
        world: world.name.clone(),
        message,
    };
    let mut scenario = world.scenario.clone();
    let max_h = cfg
        .quality
        .horizons_s
        .iter()
        .copied()
        .filter(|h| h.is_finite())
        .fold(0.0_f64, f64::max);
    let duration = if cfg.duration_s.is_finite() {
        cfg.duration_s
    } else {
        150.0
    };
    scenario.duration_s = duration.max(cfg.lead_in_s + max_h + 2.0);
    let map_world = scenario.resolve_world().map_err(|e| err(e.to_string()))?;
    let seed = seed.wrapping_add(world.seed_offset);
    // One distance transform of the map for the simulator, its follower and the LiDAR below.
    let field = Arc::new(map_world.grid.distance_field());
    let mut sim = Simulator::with_distance_field(&scenario, map_world.clone(), seed, field.clone())
        .map_err(|e| err(e.to_string()))?;
    let frames = record(&mut sim, &map_world, &field, scenario.robot.limits, cfg);
    let mut out = RunScores {
        world: world.name.clone(),
        seed,
        requested: losses,
        losses: Vec::new(),
    };
    let (Some(first), Some(last)) = (frames.first(), frames.last()) else {
        return Ok(out);
    };
    // Loss frames: seeded, distinct, leaving the longest horizon (+0.5 s) after each.
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed_10c5);
    rng.set_stream(1);
    let t_min = first.stamp.secs() + cfg.lead_in_s.max(0.0);
    let t_max = last.stamp.secs() - max_h - 0.5;
    let mut candidates: Vec<usize> = Vec::new();
    let mut last_onset = f64::NEG_INFINITY;
    for (i, f) in frames.iter().enumerate() {
        let t = f.stamp.secs();
        let ok = match cfg.sampling {
            LossSampling::Uniform => true,
            LossSampling::Occluded => {
                let onset = i > 0 && frames[i - 1].observable && !f.observable;
                let fresh = onset && t - last_onset >= 2.0;
                if onset {
                    last_onset = t;
                }
                fresh
            }
        };
        if ok && t >= t_min && t <= t_max {
            candidates.push(i);
        }
    }
    let mut picked: Vec<usize> =
        rand::seq::index::sample(&mut rng, candidates.len(), losses.min(candidates.len()))
            .into_iter()
            .map(|k| candidates[k])
            .collect();
    picked.sort_unstable();
    let lidar =
        LidarSim::with_distance_field(scenario.sensors.lidar.clone(), &map_world.grid, &field);
    let camera = scenario.sensors.camera.intrinsics;
    let (topo, grid) = (&map_world.topo, &map_world.grid);
    let pcfgs: Vec<PredictionConfig> = variants
        .iter()
        .map(|v| {
            let mut p = cfg.prediction.clone();
            if let Some(s) = v.min_speed_mps.filter(|s| s.is_finite() && *s > 0.0) {
                p.lanes.min_speed_mps = s;
            }
            p
        })
        .collect();
    let frame_at = |t: f64| frames.partition_point(|f| f.stamp.secs() < t - 1e-9);
    for (k, &i0) in picked.iter().enumerate() {
        let f0 = &frames[i0];
        let Some(target) = f0.people.get(f0.target) else {
            continue;
        };
        // The tracker's last estimate: truth + EKF-like noise.
        let v = target.velocity;
        let lost = LostTarget {
            stamp: f0.stamp,
            position: target.position
                + Point2::new(
                    gaussian(&mut rng, cfg.position_noise_m),
                    gaussian(&mut rng, cfg.position_noise_m),
                ),
            heading: v.y.atan2(v.x) + gaussian(&mut rng, cfg.heading_noise_rad),
            speed: (v.norm() + gaussian(&mut rng, cfg.speed_noise_mps)).max(0.0),
            position_cov: [
                cfg.position_noise_m.powi(2),
                0.0,
                cfg.position_noise_m.powi(2),
            ],
        };
        let truth: Vec<TimedPoint> = frames[i0..]
            .iter()
            .take_while(|f| f.stamp.secs() <= f0.stamp.secs() + max_h + 0.25)
            .filter_map(|f| {
                f.people.get(f.target).map(|p| TimedPoint {
                    stamp: f.stamp,
                    position: p.position,
                })
            })
            .collect();
        let robot = RobotTruth {
            map_from_base: f0.robot,
            twist: Twist::STOP,
        };
        // The scans the robot takes from where it stood, one per update time.
        let mut scan_rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5ca7);
        scan_rng.set_stream(k as u64 + 2);
        let mut looks: Vec<f64> = variants
            .iter()
            .flat_map(|v| v.look_s.iter().copied())
            .filter(|s| s.is_finite() && *s > 0.0)
            .collect();
        looks.push(0.0);
        // The prior is scored at every horizon, after an update at that time.
        looks.extend(
            cfg.quality
                .horizons_s
                .iter()
                .copied()
                .filter(|h| h.is_finite() && *h > 0.0),
        );
        looks.sort_by(f64::total_cmp);
        looks.dedup();
        let scans: Vec<_> = looks
            .iter()
            .map(|&s| {
                let f = &frames[frame_at(f0.stamp.secs() + s).min(frames.len() - 1)];
                lidar.scan(f.stamp, &robot, &f.people, &mut scan_rng).0
            })
            .collect();
        let scan_for = |s: f64| looks.iter().position(|&l| l == s).map(|i| &scans[i]);
        let mut scores = Vec::with_capacity(variants.len());
        for (variant, pcfg) in variants.iter().zip(&pcfgs) {
            let mut predictor = make_predictor(variant.kind, pcfg);
            let obs_at = |s: f64| Observation {
                stamp: f0.stamp.offset(s),
                map_from_base: f0.robot,
                scan: scan_for(s),
                camera: &camera,
                camera_range_m: cfg.camera_range_m,
                people: &[],
            };
            let obs = obs_at(0.0);
            predictor.on_lost(&lost, topo, grid, &obs);
            let mut prediction = predictor.update(topo, grid, &obs);
            for &s in variant.look_s.iter().filter(|s| s.is_finite() && **s > 0.0) {
                prediction = predictor.update(topo, grid, &obs_at(s));
            }
            let mut score = score_loss(&prediction.hypotheses, f0.stamp, &truth, &cfg.quality);
            // Then the filter runs on to each horizon (the robot still where it stood) and its
            // re-acquisition prior there is scored against where the person really was.
            let last_look = variant
                .look_s
                .iter()
                .copied()
                .filter(|s| s.is_finite())
                .fold(0.0_f64, f64::max);
            for (k, &h) in cfg.quality.horizons_s.iter().enumerate() {
                if !(h.is_finite() && h > last_look) {
                    continue;
                }
                let prior = predictor.update(topo, grid, &obs_at(h)).prior;
                let at = tagalong_prediction::predictor::position_at(&truth, f0.stamp.offset(h));
                if let (Some(Some(hs)), Some(at)) = (score.per_horizon.get_mut(k), at) {
                    let (covered, area) = score_prior(prior.as_ref(), at, &cfg.quality);
                    hs.prior_covered = Some(covered);
                    hs.prior_area_m2 = Some(area);
                }
            }
            scores.push(score);
        }
        out.losses.push(LossRecord {
            stamp: f0.stamp.secs(),
            true_speed_mps: v.norm(),
            observable: f0.observable,
            scores,
        });
    }
    Ok(out)
}

/// Step the simulator to its end, keeping the truth every `truth_dt_s`.
fn record(
    sim: &mut Simulator,
    world: &tagalong_maps::World,
    field: &Arc<tagalong_core::DistanceField>,
    limits: tagalong_core::VelocityLimits,
    cfg: &PredictionEvalConfig,
) -> Vec<Frame> {
    let every = if cfg.truth_dt_s.is_finite() && cfg.truth_dt_s > 0.0 {
        ((cfg.truth_dt_s / sim.dt()).round() as usize).max(1)
    } else {
        5
    };
    let mut follower = TruthFollower::with_distance_field(&world.grid, limits, field.clone());
    let mut frames = Vec::new();
    let mut step = 0usize;
    loop {
        if step.is_multiple_of(every) {
            let t = sim.truth();
            frames.push(Frame {
                stamp: t.stamp,
                robot: t.robot.map_from_base,
                people: t
                    .people
                    .iter()
                    .map(|p| PersonTruth {
                        appearance: Vec::new(),
                        ..p.clone()
                    })
                    .collect(),
                target: t.target_id as usize,
                observable: t.target_view.observable,
            });
        }
        if sim.is_done() {
            break;
        }
        let cmd = if cfg.follow {
            follower.command(sim.truth())
        } else {
            Twist::STOP
        };
        let _ = sim.step(cmd);
        step += 1;
    }
    frames
}

/// One variant's scores averaged over losses.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VariantSummary {
    pub label: String,
    pub per_horizon: Vec<HorizonSummary>,
}

/// Average each variant over the losses of `runs` (all runs, or filter them first).
pub fn summarize(
    runs: &[&RunScores],
    variants: &[Variant],
    quality: &QualityConfig,
) -> Vec<VariantSummary> {
    variants
        .iter()
        .enumerate()
        .map(|(i, v)| {
            let scores: Vec<LossScore> = runs
                .iter()
                .flat_map(|r| r.losses.iter())
                .filter_map(|l| l.scores.get(i).cloned())
                .collect();
            VariantSummary {
                label: v.label.clone(),
                per_horizon: aggregate(&scores, quality),
            }
        })
        .collect()
}
