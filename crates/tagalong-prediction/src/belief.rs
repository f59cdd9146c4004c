//! `belief` (ours, the default): the paper's BFS branches (§III-D) become a weighted belief
//! instead of a rule.
//!
//! 1. Prior: heading agreement `exp(κ·min(1, v/v_typ)·(cos Δθ − 1))` (a slow person's heading
//!    says little) × the turn priors of every node passed × the occlusion factor for a branch
//!    that goes straight into the robot's view; plus a "stopped where last seen" hypothesis
//!    and an `outside` mass for what the map does not explain.
//! 2. Every update, negative information over a grid filter of (branch, walking speed)
//!    cells ([`crate::cells`], `belief.filter = "cells"`, the default): a cell whose position
//!    now the robot sees clearly and empty is multiplied by `miss_factor`; what it cannot see
//!    keeps its mass; normalise (the `outside` mass is never seen empty). A branch weighs what
//!    its cells hold, and its path is re-timed with its cells' mean speed. The previous rule
//!    (`filter = "branches"`) multiplies a whole branch whose nominal positions over a timing
//!    window were all seen empty.
//!    Then the re-acquisition prior is the cells' positions now, grouped; groups without mass are
//!    left out, so a look-alike where the belief holds nothing is not admitted.
//! 3. Goal: the likeliest branch as a timed path, kept until another branch outweighs it by
//!    `viewpoint.switch_ratio`; optionally (`viewpoint.enabled`) the viewpoint that brings the
//!    most belief into view soon, minus travel time (off by default: in closed loop it left
//!    the robot watching from a corner while the target walked out of the branches' horizon);
//!    or (`lookout.enabled`, cell filter) the branch whose follow plan brings the most belief
//!    into the camera's view soonest ([`crate::lookout`]; off by default: it lost on the
//!    tuning seeds, docs/prediction.md).
//! 4. Spent (the hypotheses hold less than `spent_floor`, or `pursue_timeout_s` passed): the
//!    explicit search of [`crate::search`].

use crate::baseline::{advance, elapsed, mixture_prior, sigma0};
use crate::cells::{retime, CellBelief};
use crate::config::{BeliefFilter, PredictionConfig, PursuitBranch, PursuitTiming, SearchFrom};
use crate::index::LaneIndex;
use crate::lanes::{map_candidates, timing_speed, Candidate};
use crate::lookout::{self, View};
use crate::predictor::{
    Hypothesis, HypothesisStatus, LostTarget, Observation, Prediction, Predictor, PursuitMode,
};
use crate::search::{junction_points, Search};
use crate::visibility::{EmptinessTest, Sight};
use tagalong_core::{NodeId, OccupancyGrid, Point2, PursuitGoal, Stamp, TimedPoint, TopoMap};

/// The belief predictor.
#[derive(Debug, Clone)]
pub struct BeliefPredictor {
    cfg: PredictionConfig,
    lost: Option<LostTarget>,
    hypotheses: Vec<Hypothesis>,
    /// Belief mass per hypothesis; with `outside` it sums to 1.
    mass: Vec<f64>,
    outside: f64,
    flagged: Vec<bool>,
    seen_empty: Vec<bool>,
    nodes: Vec<Vec<NodeId>>,
    search: Option<Search>,
    index: Option<LaneIndex>,
    viewpoint: Option<Point2>,
    /// The hypothesis whose path is pursued (kept until another clearly outweighs it).
    pursued: Option<usize>,
    /// Per hypothesis, the `map` predictor's ranking key: (flagged by the occlusion rule,
    /// walked against the lost heading, total turn in rad); `belief_pursuit.branch =
    /// "committed"` starts from the smallest.
    rank: Vec<(bool, bool, f64)>,
    /// The cell filter (`belief.filter = "cells"`); `None` with the branch rule.
    cells: Option<CellBelief>,
    /// The branch the lookout pursuit chose, and when it last scored the plans.
    lookout_branch: Option<usize>,
    lookout_at: Option<Stamp>,
    now: Stamp,
    last_evidence: Stamp,
}

impl BeliefPredictor {
    pub fn new(cfg: PredictionConfig) -> Self {
        Self {
            cfg,
            lost: None,
            hypotheses: Vec::new(),
            mass: Vec::new(),
            outside: 0.0,
            flagged: Vec::new(),
            seen_empty: Vec::new(),
            nodes: Vec::new(),
            search: None,
            index: None,
            viewpoint: None,
            pursued: None,
            rank: Vec::new(),
            cells: None,
            lookout_branch: None,
            lookout_at: None,
            now: Stamp(f64::NEG_INFINITY),
            last_evidence: Stamp(f64::NEG_INFINITY),
        }
    }

    /// Share of the belief the hypotheses still hold (the rest is `outside`).
    pub fn hypothesis_mass(&self) -> f64 {
        self.mass.iter().sum()
    }

    /// The cell filter's cells (empty with the branch rule or before a loss).
    pub fn cells(&self) -> &[crate::cells::Cell] {
        self.cells.as_ref().map_or(&[], |c| c.cells.as_slice())
    }

    /// The viewpoint pursued at the last update, if the goal was one.
    pub fn viewpoint(&self) -> Option<Point2> {
        self.viewpoint
    }

    fn prior_weight(&self, c: &Candidate, lost: &LostTarget) -> f64 {
        let b = &self.cfg.belief;
        let speed_share = if lost.speed.is_finite() && b.typical_speed_mps > 0.0 {
            (lost.speed / b.typical_speed_mps).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let kappa = b.heading_kappa.max(0.0) * speed_share;
        let heading = (kappa * (c.heading_cos - 1.0)).exp();
        let occlusion = if c.in_sight_straight {
            self.cfg.occlusion.belief_factor
        } else {
            1.0
        };
        let w = heading * c.turn_prior * occlusion;
        if w.is_finite() {
            w.max(0.0)
        } else {
            0.0
        }
    }

    /// Normalise `mass` and `outside` to sum to 1 and refresh the hypotheses' weights and
    /// statuses.
    fn normalise(&mut self) {
        let total = self.hypothesis_mass() + self.outside;
        if total > 0.0 && total.is_finite() {
            self.mass.iter_mut().for_each(|m| *m /= total);
            self.outside /= total;
            if let Some(cells) = &mut self.cells {
                cells.scale(1.0 / total);
            }
        }
        let hyp_total = self.hypothesis_mass();
        let floor = self.cfg.belief.hypothesis_floor;
        let n = self.hypotheses.len().max(1) as f64;
        for (i, h) in self.hypotheses.iter_mut().enumerate() {
            h.weight = if hyp_total > 0.0 {
                self.mass[i] / hyp_total
            } else {
                1.0 / n
            };
            h.status = if self.seen_empty[i] && h.weight < floor {
                HypothesisStatus::SeenEmpty
            } else if self.flagged[i] {
                HypothesisStatus::Deprioritised
            } else {
                HypothesisStatus::Active
            };
        }
        debug_assert!(
            self.hypotheses.is_empty()
                || (self.hypotheses.iter().map(|h| h.weight).sum::<f64>() - 1.0).abs() < 1e-9,
            "hypothesis weights sum to 1"
        );
    }

    /// Negative information from one observation (step 2).
    fn apply_negative_information(&mut self, test: &EmptinessTest, lost: &LostTarget, now: Stamp) {
        let b = &self.cfg.belief;
        if let Some(cells) = &mut self.cells {
            let seen = cells.observe(&self.hypotheses, test, now, b.miss_factor);
            self.mass = cells.branch_mass(self.hypotheses.len());
            for (i, s) in seen.into_iter().enumerate() {
                self.seen_empty[i] |= s;
            }
            for (i, h) in self.hypotheses.iter_mut().enumerate() {
                if let Some(v) = cells.mean_speed(i) {
                    retime(h, lost.stamp, v);
                }
            }
            self.normalise();
            return;
        }
        let window = b.timing_sigma_s.max(0.0) + b.timing_growth.max(0.0) * elapsed(lost, now);
        let earliest = lost.stamp;
        let times = [now.offset(-window), now, now.offset(window)].map(|t| {
            if t < earliest {
                earliest
            } else {
                t
            }
        });
        for (i, h) in self.hypotheses.iter().enumerate() {
            if self.mass[i] <= 0.0 {
                continue;
            }
            let empty = times
                .iter()
                .all(|&t| h.position_at(t).is_some_and(|p| test.seen_empty(p)));
            if empty {
                self.mass[i] *= b.miss_factor.clamp(0.0, 1.0);
                self.seen_empty[i] = true;
            }
        }
        self.normalise();
    }

    fn spent(&self, lost: &LostTarget, now: Stamp) -> bool {
        self.hypotheses.is_empty()
            || self.hypothesis_mass() < self.cfg.belief.spent_floor
            || elapsed(lost, now) >= self.cfg.search.pursue_timeout_s
    }

    /// Indices by weight, heaviest first (ties: lower id first).
    fn by_weight(&self) -> Vec<usize> {
        let mut order: Vec<usize> = (0..self.hypotheses.len()).collect();
        order.sort_by(|&a, &b| {
            self.hypotheses[b]
                .weight
                .total_cmp(&self.hypotheses[a].weight)
                .then(a.cmp(&b))
        });
        order
    }

    /// Step 3: score candidate viewpoints by the belief they would bring into view within the
    /// window (see [`crate::ViewpointConfig`]) minus travel time; pursue the best, or the
    /// likeliest path when none reaches `min_gain`.
    fn choose_goal(
        &mut self,
        map: &TopoMap,
        grid: &OccupancyGrid,
        robot: Point2,
        view: &View,
        now: Stamp,
    ) -> PursuitGoal {
        if self.cfg.lookout.enabled && self.cells.is_some() {
            return self.lookout_goal(grid, robot, view, now);
        }
        let range = view.range;
        let vc = &self.cfg.viewpoint;
        let order = self.by_weight();
        let live: Vec<usize> = order
            .iter()
            .copied()
            .filter(|&i| self.hypotheses[i].weight >= 1e-3)
            .take(vc.max_scored_hypotheses.max(1))
            .collect();
        let Some(top) = self.pursued_branch(&order) else {
            return PursuitGoal::Hold;
        };
        self.pursued = Some(top);
        if !vc.enabled {
            self.viewpoint = None;
            return PursuitGoal::Path {
                points: self.pursuit_points(top),
            };
        }
        let speed = vc.robot_speed_mps.max(0.05);
        let window = vc.window_s.max(0.1);
        let reach = speed * window / vc.detour_factor.max(1.0);
        let cands = self.candidates(map, &live, robot, reach);
        let n_t = vc.time_samples.max(1);
        let discount = vc.discount_s.max(0.1);
        let mut samples: Vec<(f64, Point2)> = Vec::with_capacity(n_t);
        let mut best: Option<(f64, Point2)> = None; // (score, viewpoint)
        for v in cands {
            let travel = v.distance(robot) * vc.detour_factor.max(1.0) / speed;
            if travel > window {
                continue;
            }
            let mut gain = 0.0;
            for &i in &live {
                let h = &self.hypotheses[i];
                // The best moment to see this hypothesis from v: rank the samples by value and
                // take the first in line of sight (the ray casts dominate the cost).
                samples.clear();
                for k in 0..n_t {
                    let frac = if n_t > 1 {
                        k as f64 / (n_t - 1) as f64
                    } else {
                        0.0
                    };
                    let wait = travel + (window - travel) * frac;
                    let Some(p) = h.position_at(now.offset(wait)) else {
                        continue;
                    };
                    let value = (1.0 - v.distance(p) / range) * (-wait / discount).exp();
                    if value > 0.0 {
                        samples.push((value, p));
                    }
                }
                samples.sort_by(|a, b| b.0.total_cmp(&a.0));
                if let Some(&(value, _)) = samples.iter().find(|(_, p)| grid.line_of_sight(v, *p)) {
                    gain += h.weight * value;
                }
            }
            let sticky = if self.viewpoint == Some(v) {
                vc.stickiness
            } else {
                0.0
            };
            let score = gain - vc.travel_weight * travel / window + sticky;
            if best.is_none_or(|(s, _)| score > s) {
                best = Some((score, v));
            }
        }
        match best {
            Some((score, v)) if score >= vc.min_gain => {
                self.viewpoint = Some(v);
                PursuitGoal::Point { position: v }
            }
            _ => {
                self.viewpoint = None;
                PursuitGoal::Path {
                    points: self.pursuit_points(top),
                }
            }
        }
    }

    /// The branch path pursuit follows (`belief_pursuit.branch`), given the hypotheses by
    /// weight, heaviest first. `None` without hypotheses.
    fn pursued_branch(&self, order: &[usize]) -> Option<usize> {
        let &top = order.first()?;
        let n = self.hypotheses.len();
        let current = self.pursued.filter(|&p| p < n);
        let pc = &self.cfg.belief_pursuit;
        Some(match pc.branch {
            // Hysteresis: keep pursuing the same branch until another outweighs it by
            // `switch_ratio` (switching branches back and forth leaves the robot on neither).
            PursuitBranch::Heaviest => match current {
                Some(p)
                    if self.hypotheses[p].weight * self.cfg.viewpoint.switch_ratio.max(1.0)
                        >= self.hypotheses[top].weight =>
                {
                    p
                }
                _ => top,
            },
            PursuitBranch::Committed => match current {
                Some(p) if self.hypotheses[p].weight >= pc.abandon_weight => p,
                Some(_) => top,
                None => self.map_rule().unwrap_or(top),
            },
        })
    }

    /// The `map` predictor's choice among the branches (see [`Self::rank`]); `None` when no
    /// hypothesis follows lanes.
    fn map_rule(&self) -> Option<usize> {
        (0..self.hypotheses.len())
            .filter(|&i| !self.hypotheses[i].lanes.is_empty() && i < self.rank.len())
            .min_by(|&a, &b| {
                let (ra, rb) = (self.rank[a], self.rank[b]);
                ra.0.cmp(&rb.0)
                    .then(ra.1.cmp(&rb.1))
                    .then(ra.2.total_cmp(&rb.2))
                    .then(a.cmp(&b))
            })
    }

    /// Branch `i`'s path as handed to the planner, timed by `belief_pursuit.timing`.
    fn pursuit_points(&self, i: usize) -> Vec<TimedPoint> {
        let h = &self.hypotheses[i];
        let Some(lost) = self.lost else {
            return h.points.clone();
        };
        let nominal = timing_speed(lost.speed, &self.cfg.lanes);
        let cell_mean = self.cells.as_ref().and_then(|c| c.mean_speed(i));
        let speed = match self.cfg.belief_pursuit.timing {
            PursuitTiming::CellMean => return h.points.clone(),
            PursuitTiming::Nominal => nominal,
            PursuitTiming::Lead => cell_mean.map_or(nominal, |v| v.max(nominal)),
        };
        let mut h = h.clone();
        retime(&mut h, lost.stamp, speed);
        h.points
    }

    /// Step 3 with `lookout.enabled` (and the cell filter): pursue the branch whose plan sees
    /// the most belief soonest ([`crate::lookout`]), re-scored every `lookout.replan_s`; the
    /// heaviest branch (with the usual hysteresis) when no plan sees anything soon. The path
    /// is timed by the `lead_quantile` speed of the branch's live cells.
    fn lookout_goal(
        &mut self,
        grid: &OccupancyGrid,
        robot: Point2,
        view: &View,
        now: Stamp,
    ) -> PursuitGoal {
        let Some(cells) = &self.cells else {
            return PursuitGoal::Hold;
        };
        let lc = &self.cfg.lookout;
        let due = self
            .lookout_at
            .is_none_or(|t| now.since(t).is_nan() || now.since(t) >= lc.replan_s);
        if due {
            let scores = lookout::score_plans(cells, &self.hypotheses, now, robot, grid, view, lc);
            self.lookout_branch = lookout::choose(&scores, self.lookout_branch, lc);
            self.lookout_at = Some(now);
        }
        self.viewpoint = None;
        let chosen = self.lookout_branch.filter(|&b| b < self.hypotheses.len());
        let b = match chosen {
            Some(b) => b,
            None => {
                let order = self.by_weight();
                let Some(&top) = order.first() else {
                    return PursuitGoal::Hold;
                };
                let ratio = self.cfg.viewpoint.switch_ratio.max(1.0);
                match self.pursued {
                    Some(p)
                        if p < self.hypotheses.len()
                            && self.hypotheses[p].weight * ratio >= self.hypotheses[top].weight =>
                    {
                        p
                    }
                    _ => top,
                }
            }
        };
        self.pursued = Some(b);
        let mut h = self.hypotheses[b].clone();
        if let (Some(v), Some(lost)) = (cells.speed_quantile(b, lc.lead_quantile), self.lost) {
            retime(&mut h, lost.stamp, v);
        }
        PursuitGoal::Path { points: h.points }
    }

    /// Candidate viewpoints: the previous viewpoint, the nodes the live hypotheses pass, then points every `candidate_spacing_m` along their paths (thinned
    /// evenly to `max_candidates`), all within `reach` of the robot.
    fn candidates(&self, map: &TopoMap, live: &[usize], robot: Point2, reach: f64) -> Vec<Point2> {
        let vc = &self.cfg.viewpoint;
        let near = |p: &Point2| p.is_finite() && p.distance(robot) <= reach;
        let mut out: Vec<Point2> = self.viewpoint.iter().copied().filter(near).collect();
        let mut seen_nodes: Vec<NodeId> = Vec::new();
        for &i in live {
            for &n in &self.nodes[i] {
                if !seen_nodes.contains(&n) {
                    seen_nodes.push(n);
                    let p = map.nodes[n].position;
                    if near(&p) {
                        out.push(p);
                    }
                }
            }
        }
        let stride = (vc.candidate_spacing_m / self.cfg.lanes.point_spacing_m.max(1e-3))
            .round()
            .max(1.0);
        let along: Vec<Point2> = live
            .iter()
            .flat_map(|&i| {
                self.hypotheses[i]
                    .points
                    .iter()
                    .step_by(stride as usize)
                    .map(|p| p.position)
            })
            .filter(near)
            .collect();
        let room = vc.max_candidates.saturating_sub(out.len());
        if along.len() <= room {
            out.extend(along);
        } else if room > 0 {
            let step = along.len() as f64 / room as f64;
            out.extend((0..room).map(|k| along[(k as f64 * step) as usize]));
        }
        out
    }
}

impl Predictor for BeliefPredictor {
    fn name(&self) -> &'static str {
        "belief"
    }

    fn on_lost(
        &mut self,
        lost: &LostTarget,
        map: &TopoMap,
        grid: &OccupancyGrid,
        obs: &Observation,
    ) {
        let sight = Sight::from_observation(obs);
        let index = LaneIndex::cached(&mut self.index, map);
        let cell_filter = self.cfg.belief.filter == BeliefFilter::Cells;
        // The cells' faster walkers need branches longer than the nominal horizon.
        let mut search_cfg = self.cfg.clone();
        if cell_filter {
            search_cfg.lanes.horizon_s = search_cfg
                .lanes
                .horizon_s
                .max(self.cfg.belief.cell_horizon_s);
        }
        let cands = map_candidates(
            lost,
            map,
            grid,
            sight.as_ref(),
            &search_cfg,
            Some(index),
            true,
        );
        let b = &self.cfg.belief;
        let mut raw: Vec<f64> = cands.iter().map(|c| self.prior_weight(c, lost)).collect();
        let total: f64 = raw.iter().sum();
        if total > 0.0 {
            raw.iter_mut().for_each(|w| *w /= total);
        } else {
            let n = raw.len().max(1) as f64;
            raw.iter_mut().for_each(|w| *w = 1.0 / n);
        }
        self.hypotheses.clear();
        self.mass.clear();
        self.flagged.clear();
        self.nodes.clear();
        let stop = if lost.position.is_finite() && lost.stamp.is_finite() && !cands.is_empty() {
            b.stop_prior.clamp(0.0, 1.0)
        } else {
            0.0
        };
        let outside = b.outside_prior.clamp(0.0, 1.0);
        self.rank.clear();
        for (c, w) in cands.into_iter().zip(raw) {
            self.rank
                .push((c.in_sight_straight, c.heading_cos < 0.0, c.total_turn));
            self.mass.push(w * (1.0 - stop) * (1.0 - outside));
            self.flagged.push(c.in_sight_straight);
            self.nodes.push(c.nodes);
            self.hypotheses.push(c.hypothesis);
        }
        if stop > 0.0 {
            self.rank.push((true, true, f64::INFINITY));
            self.mass.push(stop * (1.0 - outside));
            self.flagged.push(false);
            self.nodes.push(Vec::new());
            self.hypotheses.push(Hypothesis {
                id: self.hypotheses.len(),
                lanes: Vec::new(),
                points: vec![TimedPoint {
                    stamp: lost.stamp,
                    position: lost.position,
                }],
                weight: 0.0,
                status: HypothesisStatus::Active,
            });
        }
        self.outside = if self.hypotheses.is_empty() {
            1.0
        } else {
            outside
        };
        self.seen_empty = vec![false; self.hypotheses.len()];
        self.cells = cell_filter.then(|| {
            CellBelief::new(
                &self.hypotheses,
                &self.mass,
                lost.stamp,
                lost.speed,
                &self.cfg.belief,
                self.cfg.lanes.max_speed_mps,
            )
        });
        self.lost = Some(*lost);
        self.search = None;
        self.viewpoint = None;
        self.pursued = None;
        self.lookout_branch = None;
        self.lookout_at = None;
        self.now = lost.stamp;
        self.last_evidence = lost.stamp;
        self.normalise();
    }

    fn update(&mut self, map: &TopoMap, grid: &OccupancyGrid, obs: &Observation) -> Prediction {
        let Some(lost) = self.lost else {
            return Prediction::waiting();
        };
        let fresh = obs.stamp.is_finite() && obs.stamp > self.last_evidence;
        self.now = advance(self.now, obs.stamp);
        let now = self.now;
        let robot = Some(obs.map_from_base.translation()).filter(|p| p.is_finite());
        if self.search.is_none() && fresh {
            if let Some(test) = EmptinessTest::new(obs, grid, &self.cfg.belief) {
                self.apply_negative_information(&test, &lost, now);
                self.last_evidence = now;
            }
        }
        if self.search.is_none() && self.spent(&lost, now) {
            let order = self.by_weight();
            let junctions = junction_points(
                map,
                order.iter().map(|&i| self.nodes[i].as_slice()),
                self.cfg.search.max_junctions,
            );
            let start = match self.cfg.belief_pursuit.search_from {
                SearchFrom::LastSeen => Some(lost.position),
                SearchFrom::BranchEnd => self
                    .pursued
                    .filter(|&i| i < self.hypotheses.len())
                    .or_else(|| order.first().copied())
                    .and_then(|i| self.pursuit_points(i).last().map(|p| p.position))
                    .or(Some(lost.position)),
            };
            self.search = Some(Search::new(now, start, junctions));
            self.viewpoint = None;
        }
        let (goal, mode) = if let Some(search) = &mut self.search {
            search.step(robot, now, &self.cfg.search)
        } else {
            match (robot, Sight::from_observation(obs)) {
                (Some(r), Some(sight)) => {
                    let view = View {
                        range: sight.range,
                        half_fov: (0.5 * obs.camera.hfov()
                            - self.cfg.belief.fov_margin_deg.to_radians())
                        .max(0.01),
                        min_range: self.cfg.belief.min_view_distance_m,
                    };
                    (
                        self.choose_goal(map, grid, r, &view, now),
                        PursuitMode::Pursuing,
                    )
                }
                // No usable pose: keep to the likeliest path.
                _ => match self.by_weight().first() {
                    Some(&top) => {
                        let points = self.hypotheses[top].points.clone();
                        (PursuitGoal::Path { points }, PursuitMode::Pursuing)
                    }
                    None => (PursuitGoal::Hold, PursuitMode::Pursuing),
                },
            }
        };
        let prior = match &self.cells {
            Some(cells) => {
                let b = &self.cfg.belief;
                let s0 = sigma0(&lost.position_cov);
                let base = (s0 * s0 + b.lateral_sigma_m.max(0.0).powi(2)).sqrt();
                cells.prior(&self.hypotheses, now, base, self.cfg.prior.sigma_min_m, b)
            }
            None => mixture_prior(&self.hypotheses, &lost, now, &self.cfg.prior),
        };
        Prediction {
            goal,
            hypotheses: self.hypotheses.clone(),
            prior,
            mode,
        }
    }
}
