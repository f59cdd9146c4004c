//! The dynamic window approach (Fox, Burgard & Thrun 1997): the local planner of the paper's
//! system (§III). Each cycle:
//! 1. interpret the goal (hold? aim where?),
//! 2. compute the window of (v, ω) reachable within one control period under the
//!    acceleration limits, intersected with the velocity limits,
//! 3. sample it (`v_samples × w_samples`, plus the current command, the slowest reachable
//!    command and pure rotations),
//! 4. roll out each sample as a constant arc over `horizon_s`,
//! 5. let every critic score it (or reject it), and take the cheapest admissible one; with
//!    `short_circuit`, a candidate that provably cannot be the cheapest is left unjudged
//!    (`Verdict::Outscored`), the same choice bit for bit.
//!
//! A constant arc that stays clear over the whole horizon also stays clear while braking
//! along it (braking shortens the arc, both v and ω scaled together), so an admissible
//! candidate always leaves a safe way to stop as long as the horizon (1.7 s) exceeds the
//! braking time v_max / accel_v (0.5 s with the defaults).

use crate::critics::{
    Critic, CriticResult, CriticsConfig, CycleInfo, GoalHeading, GoalProgress, ObstacleClearance,
    PathAlignment, PeopleClearance, Rollout, Speed, StaticMapClearance,
};
use crate::follow::FollowConfig;
use crate::goal::GoalView;
use crate::navfn::{NavField, NavParams};
use crate::plan::{
    Candidate, CriticScore, DynamicWindow, Plan, PlanOutcome, PlannerInput, RejectReason, Verdict,
};
use serde::{Deserialize, Serialize};
use tagalong_core::{Point2, Pose2, RobotDescription, Twist};

/// Parameters of the planner.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DwaConfig {
    /// Footprint, limits and control period: not part of the planner's TOML section, the
    /// runtime sets it from `StackConfig.robot` (the one robot description). Default
    /// `RobotDescription::default()`.
    #[serde(skip)]
    pub robot: RobotDescription,
    /// Linear-velocity samples across the window (1 to 200). Default 20.
    pub v_samples: usize,
    /// Angular-velocity samples across the window (1 to 200). Default 20.
    pub w_samples: usize,
    /// Rollout length, s. Default 1.7 (Nav2 DWB's `sim_time`).
    pub horizon_s: f64,
    /// Rollout step, s. Default 0.1.
    pub rollout_dt_s: f64,
    /// An aim point closer than this counts as reached, m. Default 0.25.
    pub goal_tolerance_m: f64,
    /// A `Path` goal is pursued at the point due this long after the stamp, s. Default 1.0.
    pub path_lookahead_s: f64,
    /// Stop judging a candidate once it cannot beat the best one found (Nav2 DWB's
    /// `short_circuit_trajectory_evaluation`). The candidate nearest the current command is
    /// judged first; every other one is scored first by the critics without a cost floor
    /// ([`Critic::cost_floor`]), and one whose bound (those costs plus the others' floors)
    /// exceeds the best total is [`Verdict::Outscored`] without its other critics. The
    /// command, the chosen candidate and its scores are the same either way, bit for bit
    /// (test `short_circuit_changes_no_choice`); what is lost is the rejections of the
    /// candidates skipped. Default true.
    pub short_circuit: bool,
    pub follow: FollowConfig,
    pub critics: CriticsConfig,
    pub nav: NavConfig,
}

/// The local navigation function that progress toward an aim point is measured along.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NavConfig {
    /// Measure progress along the navigation function (else straight-line). Default true.
    pub enabled: bool,
    /// Cell size, m. Default 0.1.
    pub resolution_m: f64,
    /// Free space around the robot and the aim, m. Default 1.5.
    pub margin_m: f64,
    /// Largest grid side, m. Default 12.
    pub max_side_m: f64,
    /// Band beyond the footprint over which passing near obstacles costs extra, m.
    /// Default 0.3.
    pub band_m: f64,
    /// Also measure a followed target's standoff along a navigation function round the static
    /// map's walls only (no scan points, no people: they walk on, and the people critic
    /// scores them where they will be), built toward where the target is now, the cells within
    /// the standoff of them stepping at cost 1 (the path cost is the distance to them):
    /// following a person round a corner then goes round it instead of straight at them into
    /// the corner. A target beyond the grid's reach is followed by
    /// straight-line distance as without it. Default true since session 17 (with the
    /// tracker's `shape_memory_updates`; docs/benchmarks.md): it also goes round a walker
    /// who stands in the straight line, where the straight-line follower stood behind them.
    pub follow: bool,
    /// The most a step through the tracked people (their discs and their scan points) may
    /// cost, as a factor of its length (`NavParams::people_factor`): below the walls' 50,
    /// a person standing in an aisle is waited behind instead of walked round by a long
    /// detour (crossing a person's 1.4 m zone at 4 costs ≈ 5.6 m: a step aside still wins,
    /// a detour round a block does not). 50 or more: people count as walls (the behaviour
    /// before session 14). Default 4 (docs/benchmarks.md, session 14: on a real warehouse
    /// map `belief` 59 → 74 %, `map` 32 → 49 %; neutral on the paper and generated suites).
    pub people_factor: f64,
}

impl Default for NavConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            resolution_m: 0.1,
            margin_m: 1.5,
            max_side_m: 12.0,
            band_m: 0.3,
            follow: true,
            people_factor: 4.0,
        }
    }
}

impl Default for DwaConfig {
    fn default() -> Self {
        Self {
            robot: RobotDescription::default(),
            v_samples: 20,
            w_samples: 20,
            horizon_s: 1.7,
            rollout_dt_s: 0.1,
            goal_tolerance_m: 0.25,
            path_lookahead_s: 1.0,
            short_circuit: true,
            follow: FollowConfig::default(),
            critics: CriticsConfig::default(),
            nav: NavConfig::default(),
        }
    }
}

/// The planner: its configuration, its critics and reused scratch buffers.
pub struct Dwa {
    cfg: DwaConfig,
    critics: Vec<Box<dyn Critic + Send>>,
    v_buf: Vec<f64>,
    w_buf: Vec<f64>,
    spare: Vec<Candidate>,
    nav: NavField,
    people_buf: Vec<(Point2, f64)>,
    /// Per angular-velocity sample, the heading and its sine and cosine at every rollout
    /// step ([`ArcHeadings`]): shared by all linear-velocity samples of that ω.
    headings: Vec<ArcHeadings>,
    short: ShortCircuit,
}

/// Scratch of the short-circuit evaluation ([`judge_short_circuit`]), reused across cycles.
#[derive(Debug, Default)]
struct ShortCircuit {
    /// Per critic, its weighted cost floor when it may be skipped.
    floors: Vec<Option<f64>>,
    /// Per critic, its result on the candidate being judged, when it scored first.
    early: Vec<Option<CriticResult>>,
}

impl std::fmt::Debug for Dwa {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let names: Vec<&str> = self.critics.iter().map(|c| c.name()).collect();
        f.debug_struct("Dwa")
            .field("cfg", &self.cfg)
            .field("critics", &names)
            .finish()
    }
}

impl Dwa {
    /// The planner with the standard critics, rejecting critics first.
    pub fn new(cfg: DwaConfig) -> Self {
        let c = cfg.critics;
        let critics: Vec<Box<dyn Critic + Send>> = vec![
            Box::new(ObstacleClearance::new(c.obstacle)),
            Box::new(StaticMapClearance::new(c.static_map)),
            Box::new(PeopleClearance::new(c.people)),
            Box::new(GoalProgress::new(c.progress)),
            Box::new(GoalHeading::new(c.heading)),
            Box::new(PathAlignment::new(c.path)),
            Box::new(Speed::new(c.speed)),
        ];
        Self::with_critics(cfg, critics)
    }

    /// The planner with a custom critic list (scored in order).
    pub fn with_critics(cfg: DwaConfig, critics: Vec<Box<dyn Critic + Send>>) -> Self {
        Self {
            cfg,
            critics,
            v_buf: Vec::new(),
            w_buf: Vec::new(),
            spare: Vec::new(),
            nav: NavField::default(),
            people_buf: Vec::new(),
            headings: Vec::new(),
            short: ShortCircuit::default(),
        }
    }

    pub fn config(&self) -> &DwaConfig {
        &self.cfg
    }

    /// One planning cycle.
    pub fn plan(&mut self, input: &PlannerInput<'_>) -> Plan {
        let mut plan = Plan {
            candidates: std::mem::take(&mut self.spare),
            ..Plan::default()
        };
        self.plan_into(input, &mut plan);
        plan
    }

    /// Hand a finished plan back so its buffers are reused by the next [`Dwa::plan`].
    pub fn recycle(&mut self, plan: Plan) {
        self.spare = plan.candidates;
    }

    /// One planning cycle into `out`, reusing its buffers.
    pub fn plan_into(&mut self, input: &PlannerInput<'_>, out: &mut Plan) {
        let cfg = self.cfg;
        let limits = cfg.robot.limits;
        // Hostile current twist: NaN components count as 0.
        let current = limits.clamp(input.current);
        out.window = DynamicWindow::around(current, &limits, cfg.robot.control_period_s);
        let start = input.map_from_base;
        if !start.is_finite() || !input.stamp.is_finite() {
            out.stop(PlanOutcome::NoAdmissibleCommand);
            return;
        }
        // 1. The goal.
        let (goal, hold) = GoalView::interpret(
            input.goal,
            input.stamp,
            start,
            cfg.goal_tolerance_m,
            cfg.path_lookahead_s,
            &cfg.follow,
        );
        if hold {
            out.stop(PlanOutcome::Holding);
            return;
        }
        // 2.–3. The window and its samples.
        let window = out.window;
        sample_axis(
            window.v_min,
            window.v_max,
            cfg.v_samples,
            current.v,
            &mut self.v_buf,
        );
        sample_axis(
            window.omega_min,
            window.omega_max,
            cfg.w_samples,
            current.omega,
            &mut self.w_buf,
        );
        let dt = if cfg.rollout_dt_s.is_finite() && cfg.rollout_dt_s > 1e-3 {
            cfg.rollout_dt_s
        } else {
            0.1
        };
        let horizon = if cfg.horizon_s.is_finite() {
            cfg.horizon_s.clamp(dt, 10.0)
        } else {
            1.7
        };
        let steps = (horizon / dt).round().max(1.0) as usize;
        let reach = window.v_min.abs().max(window.v_max.abs()) * steps as f64 * dt;
        let footprint = cfg.robot.footprint_radius_m.max(0.0);
        let nav_params = NavParams {
            resolution: cfg.nav.resolution_m.max(0.02),
            margin: cfg.nav.margin_m.max(reach + footprint),
            max_side: cfg.nav.max_side_m,
            inflate: footprint,
            band: cfg.nav.band_m.max(0.0),
            aim_relief: 0.0,
            // The rollouts' poses, where the critics read it.
            exact_within: reach,
            people_factor: cfg.nav.people_factor,
        };
        let here = start.translation();
        let nav = match goal {
            GoalView::Aim { aim, .. } if cfg.nav.enabled => {
                let radius = cfg.critics.people.person_radius_m;
                self.people_buf.clear();
                self.people_buf
                    .extend(input.people.iter().map(|p| (p.position, radius)));
                let (obstacles, field) = (input.obstacles_in_map, input.static_map);
                self.nav
                    .rebuild(&nav_params, here, aim, obstacles, &self.people_buf, field);
                self.nav.is_valid().then_some(&self.nav)
            }
            GoalView::Follow {
                position, standoff, ..
            } if cfg.nav.enabled && cfg.nav.follow => {
                // Round the map's walls only: the people, the target among them, walk on
                // (the people critic scores them at their predicted positions), and the scan
                // points are mostly people in a corridor. Toward where the target is now: a
                // weaving or turning walker's constant-velocity prediction 1.7 s ahead is
                // often in a wall (the speed critic asks for the target's own speed).
                let params = NavParams {
                    aim_relief: standoff,
                    ..nav_params
                };
                self.nav
                    .rebuild(&params, here, position, &[], &[], input.static_map);
                // A target beyond the grid's reach (its aim pulled in) is followed by
                // straight-line distance: a path cost to a nearer point is no standoff.
                (self.nav.is_valid() && self.nav.aim() == position).then_some(&self.nav)
            }
            _ => None,
        };
        let cycle = CycleInfo {
            goal,
            nav,
            start,
            dt,
            horizon_s: steps as f64 * dt,
            reach_m: reach,
            footprint_radius_m: footprint,
            limits,
            goal_tolerance_m: cfg.goal_tolerance_m,
            follow_min_distance_m: cfg.follow.min_distance_m,
            fov_half_angle_rad: cfg.follow.fov_half_angle(),
        };
        for critic in &mut self.critics {
            critic.prepare(input, &cycle);
        }
        // 4.–5. Roll out and score, reusing the candidates' buffers.
        let n = self.v_buf.len() * self.w_buf.len();
        out.candidates.truncate(n);
        self.headings
            .resize_with(self.w_buf.len(), ArcHeadings::default);
        for (h, &w) in self.headings.iter_mut().zip(&self.w_buf) {
            h.fill(start, w, dt, steps);
        }
        let mut idx = 0;
        for &v in &self.v_buf {
            for headings in &self.headings {
                if idx == out.candidates.len() {
                    out.candidates.push(Candidate {
                        twist: Twist::STOP,
                        trajectory: Vec::with_capacity(steps + 1),
                        scores: Vec::with_capacity(self.critics.len()),
                        verdict: Verdict::Admissible { total: 0.0 },
                    });
                }
                let cand = &mut out.candidates[idx];
                cand.twist = Twist::new(v, headings.w);
                headings.roll_out(start, v, &mut cand.trajectory);
                idx += 1;
            }
        }
        let judging = Judging {
            critics: &self.critics,
            headings: &self.headings,
            cycle: &cycle,
            dt,
        };
        let best = if cfg.short_circuit && self.short.prepare_floors(&self.critics) {
            let seed = nearest_sample(&self.v_buf, &self.w_buf, current);
            judge_short_circuit(&judging, &mut self.short, out, seed)
        } else {
            judge_all(&judging, out)
        };
        match best {
            Some((i, _)) => {
                out.chosen = Some(i);
                out.command = out.candidates[i].twist;
                out.outcome = PlanOutcome::Moving;
                debug_assert!(limits.admits(out.command), "command outside limits");
                debug_assert!(window.contains(out.command), "command outside the window");
            }
            None => {
                out.chosen = None;
                out.command = Twist::STOP;
                out.outcome = PlanOutcome::NoAdmissibleCommand;
            }
        }
        for critic in &mut self.critics {
            critic.debrief(out);
        }
    }
}

/// `n` evenly spaced values over [lo, hi], plus `current` and the value nearest 0 (so the
/// current command's neighbourhood, braking and pure rotations are always candidates), sorted
/// and deduplicated.
fn sample_axis(lo: f64, hi: f64, n: usize, current: f64, out: &mut Vec<f64>) {
    out.clear();
    let n = n.clamp(1, 200);
    if n == 1 || hi - lo < 1e-9 {
        out.push(0.5 * (lo + hi));
    } else {
        out.extend((0..n).map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64));
    }
    out.push(current.clamp(lo, hi));
    out.push(0.0f64.clamp(lo, hi));
    out.sort_by(f64::total_cmp);
    out.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
}

/// Poses along the constant arc (v, ω) from `start`, every `dt` for `steps` steps (exact arc
/// integration of the unicycle).
pub fn roll_out(start: Pose2, twist: Twist, dt: f64, steps: usize, out: &mut Vec<Pose2>) {
    out.clear();
    out.push(start);
    let (v, w) = (twist.v, twist.omega);
    let (s0, c0) = start.theta.sin_cos();
    for k in 1..=steps {
        let t = k as f64 * dt;
        let th = start.theta + w * t;
        let (dx, dy) = if w.abs() < 1e-9 {
            (v * t * c0, v * t * s0)
        } else {
            let r = v / w;
            let (s1, c1) = th.sin_cos();
            (r * (s1 - s0), -r * (c1 - c0))
        };
        out.push(Pose2::new(
            start.x + dx,
            start.y + dy,
            tagalong_core::wrap_angle(th),
        ));
    }
}

/// The headings of one angular velocity's rollouts: `θ_k = θ0 + ω k dt` for `k = 1..=steps`
/// with `sin θ_k`, `cos θ_k`, computed once per ω sample instead of once per (v, ω)
/// candidate. [`ArcHeadings::roll_out`] then evaluates exactly the expressions of
/// [`roll_out`], so its poses equal [`roll_out`]'s bit for bit (test
/// `shared_headings_roll_out_bit_for_bit`).
#[derive(Debug, Clone, Default)]
struct ArcHeadings {
    w: f64,
    dt: f64,
    /// `(θ_k, sin θ_k, cos θ_k)`, `k = 1..=steps` (the straight-line branch of [`roll_out`]
    /// does not use the sine and cosine, the critics do).
    steps: Vec<(f64, f64, f64)>,
    /// `sin θ0`, `cos θ0`
    s0: f64,
    c0: f64,
    /// `(sin θ_k, cos θ_k)`, `k = 0..=steps`: [`Rollout::headings`].
    trig: Vec<(f64, f64)>,
}

impl ArcHeadings {
    fn fill(&mut self, start: Pose2, w: f64, dt: f64, steps: usize) {
        self.w = w;
        self.dt = dt;
        (self.s0, self.c0) = start.theta.sin_cos();
        self.steps.clear();
        self.steps.extend((1..=steps).map(|k| {
            let t = k as f64 * dt;
            let th = start.theta + w * t;
            let (s1, c1) = th.sin_cos();
            (th, s1, c1)
        }));
        self.trig.clear();
        self.trig.push((self.s0, self.c0));
        self.trig
            .extend(self.steps.iter().map(|&(_, s1, c1)| (s1, c1)));
    }

    /// [`roll_out`] of `(v, self.w)` from `start` (the pose these headings were filled for).
    fn roll_out(&self, start: Pose2, v: f64, out: &mut Vec<Pose2>) {
        out.clear();
        out.push(start);
        let (w, s0, c0) = (self.w, self.s0, self.c0);
        let straight = w.abs() < 1e-9;
        for (k, &(th, s1, c1)) in self.steps.iter().enumerate() {
            let t = (k + 1) as f64 * self.dt;
            let (dx, dy) = if straight {
                (v * t * c0, v * t * s0)
            } else {
                let r = v / w;
                (r * (s1 - s0), -r * (c1 - c0))
            };
            out.push(Pose2::new(
                start.x + dx,
                start.y + dy,
                tagalong_core::wrap_angle(th),
            ));
        }
    }
}

/// Every candidate judged by every critic (until one rejects), in sample order; the
/// cheapest admissible candidate, the first of equals.
fn judge_all(j: &Judging<'_>, out: &mut Plan) -> Option<(usize, f64)> {
    let mut best: Option<(usize, f64)> = None;
    for (idx, cand) in out.candidates.iter_mut().enumerate() {
        let rollout = j.rollout(idx, cand.twist, &cand.trajectory);
        cand.verdict = judge(j.critics, &mut cand.scores, |_, critic| {
            critic.score(&rollout)
        });
        if let Verdict::Admissible { total } = cand.verdict {
            if best.is_none_or(|(_, b)| total < b) {
                best = Some((idx, total));
            }
        }
    }
    best
}

/// [`judge_all`]'s answer, bit for bit, skipping the critics with a floor on candidates
/// that cannot win (branch and bound):
/// 1. the candidate nearest the current command (`seed`, most often close to the best) is
///    judged first, in full;
/// 2. each other candidate, in sample order, is scored first by the critics without a
///    floor once there is a best to beat: with the others' floors they bound its total
///    from below, and a bound above the best total by more than rounding makes it
///    [`Verdict::Outscored`] (its total could only be larger);
/// 3. otherwise it is judged by every critic in order (reusing step 2's results), and the
///    cheapest, the first of equals by index, is kept.
///
/// While nothing is admissible, candidates are judged exactly as `judge_all` judges them, so
/// a cycle where every candidate is rejected costs no more.
fn judge_short_circuit(
    j: &Judging<'_>,
    sc: &mut ShortCircuit,
    out: &mut Plan,
    seed: usize,
) -> Option<(usize, f64)> {
    let critics = j.critics;
    let n = out.candidates.len();
    let floor_sum: f64 = sc.floors.iter().flatten().sum();
    let floor_abs: f64 = sc.floors.iter().flatten().map(|f| f.abs()).sum();
    let mut best: Option<(usize, f64)> = None;
    let seed = seed.min(n.saturating_sub(1));
    for idx in std::iter::once(seed)
        .take(n.min(1))
        .chain((0..n).filter(|&i| i != seed))
    {
        let cand = &mut out.candidates[idx];
        let rollout = j.rollout(idx, cand.twist, &cand.trajectory);
        sc.early.clear();
        sc.early.resize(critics.len(), None);
        if let Some((_, best_total)) = best {
            let (mut bound, mut abs, mut bounded) = (floor_sum, floor_abs, true);
            for ((critic, floor), slot) in critics.iter().zip(&sc.floors).zip(&mut sc.early) {
                if floor.is_some() {
                    continue;
                }
                let result = critic.score(&rollout);
                match result {
                    CriticResult::Cost(raw) if (critic.weight() * raw).is_finite() => {
                        let part = critic.weight() * raw;
                        bound += part;
                        abs += part.abs();
                    }
                    _ => bounded = false,
                }
                *slot = Some(result);
            }
            // The total sums the same parts (bit for bit) and the skipped ones (≥ their
            // floors) in another order: each sum is within ~m ε Σ|part| of its exact value,
            // far below this slack.
            if bounded && bound.is_finite() && bound - 1e-9 * abs > best_total {
                cand.scores.clear();
                cand.scores.extend(critics.iter().zip(&sc.early).filter_map(
                    |(critic, r)| match r {
                        Some(CriticResult::Cost(raw)) => Some(CriticScore {
                            critic: critic.name(),
                            raw: *raw,
                            weight: critic.weight(),
                        }),
                        _ => None,
                    },
                ));
                cand.verdict = Verdict::Outscored { bound };
                continue;
            }
        }
        let early = &sc.early;
        cand.verdict = judge(critics, &mut cand.scores, |i, critic| {
            early[i].unwrap_or_else(|| critic.score(&rollout))
        });
        if let Verdict::Admissible { total } = cand.verdict {
            if best.is_none_or(|(bi, b)| total < b || (total == b && idx < bi)) {
                best = Some((idx, total));
            }
        }
    }
    best
}

/// The index of the sample nearest `twist` in the `vs × ws` candidates, laid out v-major.
fn nearest_sample(vs: &[f64], ws: &[f64], twist: Twist) -> usize {
    let nearest = |xs: &[f64], x: f64| {
        xs.iter()
            .enumerate()
            .min_by(|a, b| (a.1 - x).abs().total_cmp(&(b.1 - x).abs()))
            .map_or(0, |(i, _)| i)
    };
    nearest(vs, twist.v) * ws.len() + nearest(ws, twist.omega)
}

impl ShortCircuit {
    /// Each critic's weighted cost floor when the short circuit may skip it (a floor and a
    /// weight, both finite, the weight ≥ 0); whether any may be skipped.
    fn prepare_floors(&mut self, critics: &[Box<dyn Critic + Send>]) -> bool {
        self.floors.clear();
        self.floors.extend(critics.iter().map(|c| {
            let w = c.weight();
            c.cost_floor()
                .filter(|f| f.is_finite() && w.is_finite() && w >= 0.0)
                .map(|f| w * f)
                .filter(|f| f.is_finite())
        }));
        self.floors.iter().any(Option::is_some)
    }
}

/// What judging a cycle's candidates needs besides the candidates: the critics, the shared
/// headings per ω sample, the cycle and the rollout step.
struct Judging<'a> {
    critics: &'a [Box<dyn Critic + Send>],
    headings: &'a [ArcHeadings],
    cycle: &'a CycleInfo<'a>,
    dt: f64,
}

impl<'a> Judging<'a> {
    /// Candidate `idx`'s rollout for the critics (v-major: its ω sample is `idx % ω samples`).
    fn rollout<'b>(&'b self, idx: usize, twist: Twist, poses: &'b [Pose2]) -> Rollout<'b> {
        Rollout {
            twist,
            poses,
            headings: &self.headings[idx % self.headings.len()].trig,
            dt: self.dt,
            cycle: self.cycle,
        }
    }
}

/// Judge one rollout by every critic in order (`result_of(i, critic)` is critic `i`'s
/// result); the first rejection ends it.
fn judge(
    critics: &[Box<dyn Critic + Send>],
    scores: &mut Vec<CriticScore>,
    mut result_of: impl FnMut(usize, &dyn Critic) -> CriticResult,
) -> Verdict {
    scores.clear();
    let mut total = 0.0;
    for (i, critic) in critics.iter().enumerate() {
        let name = critic.name();
        match result_of(i, critic.as_ref()) {
            CriticResult::Reject(reason) => {
                return Verdict::Rejected {
                    critic: name,
                    reason,
                }
            }
            CriticResult::Cost(raw) => {
                let weight = critic.weight();
                let part = weight * raw;
                if !part.is_finite() {
                    return Verdict::Rejected {
                        critic: name,
                        reason: RejectReason::NonFiniteScore,
                    };
                }
                scores.push(CriticScore {
                    critic: name,
                    raw,
                    weight,
                });
                total += part;
            }
        }
    }
    Verdict::Admissible { total }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_include_current_zero_and_are_sorted() {
        let mut out = Vec::new();
        sample_axis(-0.3, 0.3, 20, 0.123, &mut out);
        assert!(out.contains(&0.0) && out.contains(&0.123));
        assert!(out.windows(2).all(|w| w[0] < w[1]));
        sample_axis(0.1, 0.3, 20, 0.2, &mut out);
        assert!(out.contains(&0.1), "slowest reachable speed is a candidate");
    }

    #[test]
    fn shared_headings_roll_out_bit_for_bit() {
        let mut h = ArcHeadings::default();
        let (mut a, mut b) = (Vec::new(), Vec::new());
        let starts = [
            Pose2::IDENTITY,
            Pose2::new(3.2, -1.7, 2.9),
            Pose2::new(-0.4, 8.1, -3.1),
        ];
        for start in starts {
            for w in [0.0, 1e-10, -3e-10, 0.37, -1.21, 2.5, 1e-9] {
                h.fill(start, w, 0.1, 17);
                for v in [0.0, 0.05, -0.1, 0.4, 0.55] {
                    roll_out(start, Twist::new(v, w), 0.1, 17, &mut a);
                    h.roll_out(start, v, &mut b);
                    let bits = |p: &[Pose2]| -> Vec<[u64; 3]> {
                        p.iter()
                            .map(|q| [q.x.to_bits(), q.y.to_bits(), q.theta.to_bits()])
                            .collect()
                    };
                    assert_eq!(bits(&a), bits(&b), "{start:?} v {v} w {w}");
                }
            }
        }
    }

    #[test]
    fn arc_rollout_matches_circle() {
        let mut poses = Vec::new();
        roll_out(Pose2::IDENTITY, Twist::new(0.4, 0.8), 0.1, 17, &mut poses);
        let centre = Point2::new(0.0, 0.5);
        for p in &poses {
            assert!((p.translation().distance(centre) - 0.5).abs() < 1e-12);
        }
        assert!((poses[17].theta - tagalong_core::wrap_angle(0.8 * 1.7)).abs() < 1e-12);
    }
}
