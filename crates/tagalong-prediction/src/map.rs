//! `map`: the paper's map-informed prediction (§III-D). On loss, a BFS over the directed lanes
//! from the person's lane gives the branches; the occlusion rule deprioritises a branch that
//! goes straight into the robot's clear line of sight ("had the person gone that way, the
//! robot would see them"); the chosen branch (active first, then the smallest total turn,
//! then the lowest id) goes to the planner as a timed path.

use crate::baseline::{advance, elapsed, mixture_prior};
use crate::config::PredictionConfig;
use crate::index::LaneIndex;
use crate::lanes::map_candidates;
use crate::predictor::{
    Hypothesis, HypothesisStatus, LostTarget, Observation, Prediction, Predictor, PursuitMode,
};
use crate::search::{junction_points, Search};
use crate::visibility::Sight;
use tagalong_core::{NodeId, OccupancyGrid, PursuitGoal, Stamp, TopoMap};

/// The paper's predictor: a rule over BFS branches.
#[derive(Debug, Clone)]
pub struct MapPredictor {
    cfg: PredictionConfig,
    lost: Option<LostTarget>,
    hypotheses: Vec<Hypothesis>,
    nodes: Vec<Vec<NodeId>>,
    chosen: Option<usize>,
    search: Option<Search>,
    index: Option<LaneIndex>,
    now: Stamp,
}

impl MapPredictor {
    pub fn new(cfg: PredictionConfig) -> Self {
        Self {
            cfg,
            lost: None,
            hypotheses: Vec::new(),
            nodes: Vec::new(),
            chosen: None,
            search: None,
            index: None,
            now: Stamp(f64::NEG_INFINITY),
        }
    }

    /// The hypothesis handed to the planner, if any.
    pub fn chosen(&self) -> Option<&Hypothesis> {
        self.chosen.map(|i| &self.hypotheses[i])
    }
}

impl Predictor for MapPredictor {
    fn name(&self) -> &'static str {
        "map"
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
        let cands = map_candidates(
            lost,
            map,
            grid,
            sight.as_ref(),
            &self.cfg,
            Some(index),
            false,
        );
        let active = cands.iter().filter(|c| !c.in_sight_straight).count();
        let mut hypotheses = Vec::with_capacity(cands.len());
        let mut nodes = Vec::with_capacity(cands.len());
        let mut rank = Vec::with_capacity(cands.len());
        for c in cands {
            let status = if c.in_sight_straight {
                HypothesisStatus::Deprioritised
            } else {
                HypothesisStatus::Active
            };
            // Weights: uniform over the active branches (over all when none is active).
            let weight = match (status, active) {
                (_, 0) => 1.0,
                (HypothesisStatus::Active, n) => 1.0 / n as f64,
                _ => 0.0,
            };
            rank.push((c.in_sight_straight, c.total_turn, c.hypothesis.id));
            hypotheses.push(Hypothesis {
                weight,
                status,
                ..c.hypothesis
            });
            nodes.push(c.nodes);
        }
        if active == 0 {
            let n = hypotheses.len() as f64;
            hypotheses.iter_mut().for_each(|h| h.weight = 1.0 / n);
        }
        self.chosen = rank
            .iter()
            .enumerate()
            .min_by(|(_, a), (_, b)| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)).then(a.2.cmp(&b.2)))
            .map(|(i, _)| i);
        self.lost = Some(*lost);
        self.hypotheses = hypotheses;
        self.nodes = nodes;
        self.search = None;
        self.now = lost.stamp;
    }

    fn update(&mut self, map: &TopoMap, _: &OccupancyGrid, obs: &Observation) -> Prediction {
        let Some(lost) = self.lost else {
            return Prediction::waiting();
        };
        self.now = advance(self.now, obs.stamp);
        let now = self.now;
        let robot = Some(obs.map_from_base.translation()).filter(|p| p.is_finite());
        let scfg = &self.cfg.search;
        if self.search.is_none() {
            let end = self
                .chosen()
                .and_then(|h| h.points.last())
                .map(|p| p.position);
            let reached_end =
                end.is_some_and(|e| robot.is_some_and(|r| r.distance(e) <= scfg.arrive_radius_m));
            if end.is_none() || reached_end || elapsed(&lost, now) >= scfg.pursue_timeout_s {
                let order = self.chosen.into_iter().chain(0..self.nodes.len());
                let junctions = junction_points(
                    map,
                    order.map(|i| self.nodes[i].as_slice()),
                    scfg.max_junctions,
                );
                self.search = Some(Search::new(now, Some(lost.position), junctions));
            }
        }
        let (goal, mode) = match (&mut self.search, self.chosen) {
            (Some(search), _) => search.step(robot, now, scfg),
            (None, Some(i)) => (
                PursuitGoal::Path {
                    points: self.hypotheses[i].points.clone(),
                },
                PursuitMode::Pursuing,
            ),
            (None, None) => (PursuitGoal::Hold, PursuitMode::Waiting),
        };
        Prediction {
            goal,
            hypotheses: self.hypotheses.clone(),
            prior: mixture_prior(&self.hypotheses, &lost, now, &self.cfg.prior),
            mode,
        }
    }
}
