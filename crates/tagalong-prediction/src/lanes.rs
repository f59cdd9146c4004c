//! Lanes as paths (§III-D): locate the lost person on a walking lane, search forward over the
//! directed lanes breadth-first, branching at every node and never revisiting a node, and turn
//! each branch into timed points along the walking lines.

use crate::config::{LaneSearchConfig, NodeTurnPriors, PredictionConfig, TurnPriors};
use crate::index::LaneIndex;
use crate::predictor::{Hypothesis, HypothesisStatus, LostTarget};
use crate::seg::Seg;
use crate::visibility::{continuation_in_sight, Sight};
use std::collections::VecDeque;
use tagalong_core::{
    point_segment_distance, wrap_angle, LaneId, NodeId, NodeKind, OccupancyGrid, Point2, Stamp,
    TimedPoint, TopoMap,
};

/// Where the person joins the lane graph.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Start {
    pub seg: Seg,
    /// Fraction of the segment already behind the person, in [0, 1].
    pub t: f64,
    /// Distance from the person to the walking line, m.
    pub distance: f64,
    /// The person's projection onto the walking line.
    pub point: Point2,
}

impl Start {
    fn on(map: &TopoMap, seg: Seg, p: Point2) -> Start {
        let (a, b) = seg.line(map);
        let (distance, t) = point_segment_distance(p, a, b);
        Start {
            seg,
            t,
            distance,
            point: a.lerp(b, t),
        }
    }
}

/// Find the lane the person walks on: the nearest walking line whose direction agrees with
/// `heading` within `max_heading_diff_deg` (one-way lanes also offer their reverse, so a
/// person walking against one is projected onto it), unless the nearest lane of any direction
/// is more than `agreeing_slack_m` nearer; no heading: the nearest lane. `None` when off the
/// map (farther than `max_lane_distance_m`) or the position is not finite.
pub fn locate(
    map: &TopoMap,
    p: Point2,
    heading: Option<f64>,
    cfg: &LaneSearchConfig,
) -> Option<Start> {
    locate_among(map, 0..map.lanes.len(), p, heading, cfg)
}

/// [`locate`] among the given lanes only (ascending ids, e.g. from a [`LaneIndex`]).
pub fn locate_among(
    map: &TopoMap,
    lanes: impl IntoIterator<Item = LaneId>,
    p: Point2,
    heading: Option<f64>,
    cfg: &LaneSearchConfig,
) -> Option<Start> {
    if !p.is_finite() {
        return None;
    }
    let h = heading.filter(|h| h.is_finite()).map(Point2::from_angle);
    let cos_max = cfg.max_heading_diff_deg.to_radians().cos();
    let mut nearest: Option<Start> = None;
    let mut agreeing: Option<Start> = None;
    for lane in lanes {
        // Cheap reject: a lane whose box, grown by the off-map distance and its walking-line
        // offset, misses the person can never be chosen.
        let (a, b) = map.lane_centerline(lane);
        let grow = cfg.max_lane_distance_m + map.lane_offset(lane).abs();
        if p.x < a.x.min(b.x) - grow
            || p.x > a.x.max(b.x) + grow
            || p.y < a.y.min(b.y) - grow
            || p.y > a.y.max(b.y) + grow
        {
            continue;
        }
        let fwd = Seg::forward(lane);
        let opp = fwd.opposite(map);
        let candidates = [Some(fwd), opp.reversed.then_some(opp)];
        for seg in candidates.into_iter().flatten() {
            let s = Start::on(map, seg, p);
            if nearest.is_none_or(|n| s.distance < n.distance) {
                nearest = Some(s);
            }
            let agrees = h.is_some_and(|h| seg.direction(map).dot(h) >= cos_max);
            if agrees && agreeing.is_none_or(|n| s.distance < n.distance) {
                agreeing = Some(s);
            }
        }
    }
    let nearest = nearest?;
    let chosen = match agreeing {
        Some(a) if a.distance <= nearest.distance + cfg.agreeing_slack_m => a,
        _ => nearest,
    };
    (chosen.distance <= cfg.max_lane_distance_m).then_some(chosen)
}

/// What a choice at a node does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TurnKind {
    Straight,
    Left,
    Right,
    UTurn,
}

/// One choice a branch made at a node.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Choice {
    pub node: NodeId,
    /// Signed turn, rad (positive = left).
    pub turn: f64,
    pub kind: TurnKind,
    /// How many choices the node offered.
    pub options: usize,
    /// The choice's share of the turn prior at that node.
    pub prior: f64,
    /// The lane taken.
    pub next: Seg,
}

/// A branch of the breadth-first search.
#[derive(Debug, Clone, PartialEq)]
pub struct Branch {
    pub segs: Vec<Seg>,
    pub choices: Vec<Choice>,
    /// Product of the choices' priors.
    pub prior: f64,
    /// Length from the person to the end of the last segment, m.
    pub length: f64,
    visited: Vec<NodeId>,
}

impl Branch {
    /// Sum of |turn| over the choices, rad.
    pub fn total_turn(&self) -> f64 {
        self.choices.iter().map(|c| c.turn.abs()).sum()
    }

    /// The nodes the branch reaches, in order.
    pub fn nodes<'a>(&'a self, map: &'a TopoMap) -> impl Iterator<Item = NodeId> + 'a {
        self.segs.iter().map(move |s| s.to_node(map))
    }
}

fn classify(turn: f64, cfg: &LaneSearchConfig) -> TurnKind {
    let a = turn.abs();
    if a < cfg.straight_max_deg.to_radians() {
        TurnKind::Straight
    } else if a > cfg.u_turn_min_deg.to_radians() {
        TurnKind::UTurn
    } else if turn > 0.0 {
        TurnKind::Left
    } else {
        TurnKind::Right
    }
}

fn turn_prior(kind: TurnKind, p: &TurnPriors) -> f64 {
    let w = match kind {
        TurnKind::Straight => p.straight,
        TurnKind::Left => p.left,
        TurnKind::Right => p.right,
        TurnKind::UTurn => p.u_turn,
    };
    if w.is_finite() {
        w.max(0.0)
    } else {
        0.0
    }
}

fn priors_for(kind: NodeKind, p: &NodeTurnPriors) -> &TurnPriors {
    match kind {
        NodeKind::Intersection => &p.intersection,
        NodeKind::Corner => &p.corner,
        NodeKind::Waypoint => &p.waypoint,
        NodeKind::End => &p.end,
    }
}

/// Breadth-first search from `start` over the directed lanes, branching at every node, up to
/// `budget_m` of path. A branch never revisits a node (so cycles terminate); a branch ends at
/// the budget, at a node with no unvisited way on, or where its children would exceed
/// `max_hypotheses` (which keeps the search bounded on large graphs).
pub fn search_branches(
    map: &TopoMap,
    start: &Start,
    budget_m: f64,
    priors: &NodeTurnPriors,
    cfg: &LaneSearchConfig,
) -> Vec<Branch> {
    let cap = cfg.max_hypotheses.max(1);
    let first = Branch {
        segs: vec![start.seg],
        choices: Vec::new(),
        prior: 1.0,
        length: (1.0 - start.t) * start.seg.length(map),
        visited: vec![start.seg.from_node(map), start.seg.to_node(map)],
    };
    let mut queue = VecDeque::from([first]);
    let mut leaves = Vec::new();
    while let Some(b) = queue.pop_front() {
        if b.length >= budget_m {
            leaves.push(b);
            continue;
        }
        let last = *b.segs.last().expect("a branch has a segment");
        let node = last.to_node(map);
        let options: Vec<Seg> = map
            .outgoing(node)
            .iter()
            .filter(|&&l| !b.visited.contains(&map.lanes[l].to))
            .map(|&l| Seg::forward(l))
            .collect();
        if options.is_empty() || leaves.len() + queue.len() + options.len() > cap {
            leaves.push(b);
            continue;
        }
        let in_angle = last.direction(map).angle();
        let table = priors_for(map.nodes[node].kind, priors);
        let turns: Vec<(f64, TurnKind)> = options
            .iter()
            .map(|s| {
                let turn = wrap_angle(s.direction(map).angle() - in_angle);
                (turn, classify(turn, cfg))
            })
            .collect();
        let raw: Vec<f64> = turns.iter().map(|&(_, k)| turn_prior(k, table)).collect();
        let sum: f64 = raw.iter().sum();
        let n = options.len();
        for (i, &next) in options.iter().enumerate() {
            let share = if sum > 0.0 {
                raw[i] / sum
            } else {
                1.0 / n as f64
            };
            let mut child = b.clone();
            child.choices.push(Choice {
                node,
                turn: turns[i].0,
                kind: turns[i].1,
                options: n,
                prior: share,
                next,
            });
            child.segs.push(next);
            child.prior *= share;
            child.length += next.length(map);
            child.visited.push(next.to_node(map));
            queue.push_back(child);
        }
    }
    leaves
}

/// The walking-line polyline of a branch from the person's projection. Consecutive walking
/// lines are joined where they intersect (the corner a walker cuts), or end-to-start when
/// they are nearly parallel or the intersection lies far from the node.
pub fn branch_polyline(map: &TopoMap, start: &Start, segs: &[Seg]) -> Vec<Point2> {
    let mut pts = vec![start.point];
    for (i, seg) in segs.iter().enumerate() {
        let (a, b) = seg.line(map);
        let Some(next) = segs.get(i + 1) else {
            pts.push(b);
            break;
        };
        let (c, _) = next.line(map);
        let (d1, d2) = (seg.direction(map), next.direction(map));
        let cross = d1.cross(d2);
        let node = map.nodes[seg.to_node(map)].position;
        let reach = 2.0
            * map
                .lane_offset(seg.lane)
                .abs()
                .max(map.lane_offset(next.lane).abs())
            + 0.1;
        let corner = (cross.abs() > 0.17).then(|| a + d1 * ((c - a).cross(d2) / cross));
        match corner {
            Some(x) if x.distance(node) <= reach => {
                // Skip a corner already behind the person on the first segment.
                if i > 0 || (x - start.point).dot(d1) > 0.0 {
                    pts.push(x);
                }
            }
            _ => {
                pts.push(b);
                if b.distance(c) > 1e-6 {
                    pts.push(c);
                }
            }
        }
    }
    pts
}

/// Most timed points per hypothesis (the spacing grows beyond it).
pub const MAX_POINTS: f64 = 4000.0;

/// Points every `spacing` m along `poly` up to `max_len` m, timed at `speed` m/s from `t0`.
pub fn sample_polyline(
    poly: &[Point2],
    max_len: f64,
    spacing: f64,
    t0: Stamp,
    speed: f64,
) -> Vec<TimedPoint> {
    let mut out = Vec::new();
    let Some(&first) = poly.first() else {
        return out;
    };
    let spacing = if spacing.is_finite() && spacing > 1e-3 {
        spacing
    } else {
        0.25
    };
    // At most MAX_POINTS points, however long the path.
    let spacing = if max_len.is_finite() {
        spacing.max(max_len / MAX_POINTS)
    } else {
        spacing
    };
    let at = |s: f64, p: Point2| TimedPoint {
        stamp: t0.offset(s / speed),
        position: p,
    };
    out.push(at(0.0, first));
    let mut s0 = 0.0; // path length at the start of the current polyline segment
    let mut next = spacing;
    for w in poly.windows(2) {
        let len = w[0].distance(w[1]);
        if len < 1e-9 {
            continue;
        }
        while next <= s0 + len && next <= max_len {
            out.push(at(next, w[0].lerp(w[1], (next - s0) / len)));
            next += spacing;
        }
        if s0 + len >= max_len {
            let end = w[0].lerp(w[1], ((max_len - s0) / len).clamp(0.0, 1.0));
            if next - spacing < max_len - 1e-6 {
                out.push(at(max_len, end));
            }
            return out;
        }
        s0 += len;
    }
    if let Some(&last) = poly.last() {
        if next - spacing < s0 - 1e-6 {
            out.push(at(s0, last));
        }
    }
    out
}

/// The walking speed used to time branches: the tracker's speed clamped to the configured
/// range (the default speed when it is not finite), m/s.
pub fn timing_speed(speed: f64, cfg: &LaneSearchConfig) -> f64 {
    let lo = cfg.min_speed_mps.max(0.05);
    let hi = cfg.max_speed_mps.max(lo);
    let s = if speed.is_finite() {
        speed
    } else {
        cfg.default_speed_mps
    };
    if s.is_finite() {
        s.clamp(lo, hi)
    } else {
        lo
    }
}

/// Length of the branches: `min(max_path_length_m, speed · horizon_s)`, m.
pub fn budget_m(speed: f64, cfg: &LaneSearchConfig) -> f64 {
    let b = cfg.max_path_length_m.min(speed * cfg.horizon_s);
    if b.is_finite() {
        b.max(0.0)
    } else {
        0.0
    }
}

/// A map hypothesis before the predictor weighs it.
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate {
    pub hypothesis: Hypothesis,
    /// Product of the turn priors (1 for an off-map hypothesis).
    pub turn_prior: f64,
    /// Agreement of the first segment with the heading, `cos Δθ` (1 when unknown).
    pub heading_cos: f64,
    /// The occlusion rule flags this branch: it goes straight into the robot's clear view.
    pub in_sight_straight: bool,
    /// Total |turn|, rad.
    pub total_turn: f64,
    /// Nodes reached, in order.
    pub nodes: Vec<NodeId>,
}

/// The map hypotheses for a lost target: BFS branches from the located lane (and, with
/// `with_opposite`, from the opposite direction too), sampled into timed points. Off the map,
/// one constant-velocity hypothesis. `sight` enables the occlusion rule.
pub fn map_candidates(
    lost: &LostTarget,
    map: &TopoMap,
    grid: &OccupancyGrid,
    sight: Option<&Sight>,
    config: &PredictionConfig,
    index: Option<&LaneIndex>,
    with_opposite: bool,
) -> Vec<Candidate> {
    let (cfg, occlusion, priors) = (&config.lanes, &config.occlusion, &config.belief.turn_priors);
    let speed = timing_speed(lost.speed, cfg);
    let budget = budget_m(speed, cfg);
    let heading = lost.heading.is_finite().then_some(lost.heading);
    let located = match index {
        Some(index) => {
            let mut near = Vec::new();
            index.lanes_near(lost.position, cfg.max_lane_distance_m, &mut near);
            locate_among(map, near, lost.position, heading, cfg)
        }
        None => locate(map, lost.position, heading, cfg),
    };
    let Some(start) = located else {
        return cv_candidate(lost, cfg).into_iter().collect();
    };
    let mut starts = vec![start];
    if with_opposite {
        starts.push(Start::on(map, start.seg.opposite(map), lost.position));
    }
    let mut cache: Vec<(LaneId, bool)> = Vec::new();
    let mut out = Vec::new();
    for s in &starts {
        let heading_cos = heading.map_or(1.0, |h| s.seg.direction(map).dot(Point2::from_angle(h)));
        for b in search_branches(map, s, budget, priors, cfg) {
            let in_sight_straight = sight.is_some_and(|sight| {
                b.choices.iter().any(|c| {
                    c.kind == TurnKind::Straight
                        && c.options >= 2
                        && cached(&mut cache, c.next.lane, || {
                            continuation_in_sight(map, grid, sight, c.next, occlusion, cfg)
                        })
                })
            });
            let poly = branch_polyline(map, s, &b.segs);
            let points = sample_polyline(&poly, budget, cfg.point_spacing_m, lost.stamp, speed);
            out.push(Candidate {
                hypothesis: Hypothesis {
                    id: out.len(),
                    lanes: b.segs.iter().map(|s| s.lane).collect(),
                    points,
                    weight: 0.0,
                    status: HypothesisStatus::Active,
                },
                turn_prior: b.prior,
                heading_cos,
                in_sight_straight,
                total_turn: b.total_turn(),
                nodes: b.nodes(map).collect(),
            });
        }
    }
    out
}

fn cached(cache: &mut Vec<(LaneId, bool)>, lane: LaneId, f: impl FnOnce() -> bool) -> bool {
    if let Some(&(_, v)) = cache.iter().find(|(l, _)| *l == lane) {
        return v;
    }
    let v = f();
    cache.push((lane, v));
    v
}

/// Constant-velocity timed points from the lost state over the horizon (every
/// `point_spacing_m`); a single point when the person stood still or the heading is unknown.
pub fn cv_points(lost: &LostTarget, cfg: &LaneSearchConfig) -> Vec<TimedPoint> {
    if !lost.position.is_finite() || !lost.stamp.is_finite() {
        return Vec::new();
    }
    let v = cv_velocity(lost, cfg);
    let speed = v.norm();
    let start = TimedPoint {
        stamp: lost.stamp,
        position: lost.position,
    };
    if speed < 1e-3 || !cfg.horizon_s.is_finite() || cfg.horizon_s <= 0.0 {
        return vec![start];
    }
    let poly = [lost.position, lost.position + v * cfg.horizon_s];
    sample_polyline(
        &poly,
        speed * cfg.horizon_s,
        cfg.point_spacing_m,
        lost.stamp,
        speed,
    )
}

/// The lost state's velocity (zero when heading or speed are not finite), speed capped at
/// `max_speed_mps`, m/s.
pub fn cv_velocity(lost: &LostTarget, cfg: &LaneSearchConfig) -> Point2 {
    if !(lost.heading.is_finite() && lost.speed.is_finite()) {
        return Point2::ZERO;
    }
    Point2::from_angle(lost.heading) * lost.speed.clamp(0.0, cfg.max_speed_mps.max(0.0))
}

fn cv_candidate(lost: &LostTarget, cfg: &LaneSearchConfig) -> Option<Candidate> {
    let points = cv_points(lost, cfg);
    (!points.is_empty()).then(|| Candidate {
        hypothesis: Hypothesis {
            id: 0,
            lanes: Vec::new(),
            points,
            weight: 0.0,
            status: HypothesisStatus::Active,
        },
        turn_prior: 1.0,
        heading_cos: 1.0,
        in_sight_straight: false,
        total_turn: 0.0,
        nodes: Vec::new(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::predictor::position_at;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn sampled_points_are_evenly_spaced_and_timed(
            xs in prop::collection::vec(-20.0..20.0f64, 2..6),
            max_len in 0.0..40.0f64,
            speed in 0.3..2.0f64,
        ) {
            let poly: Vec<Point2> =
                xs.iter().enumerate().map(|(i, &x)| Point2::new(x, 3.0 * i as f64)).collect();
            let pts = sample_polyline(&poly, max_len, 0.25, Stamp(5.0), speed);
            prop_assert!(!pts.is_empty());
            prop_assert_eq!(pts[0].position, poly[0]);
            for w in pts.windows(2) {
                let dt = w[1].stamp.since(w[0].stamp);
                prop_assert!(dt > 0.0 && dt <= 0.25 / speed + 1e-9, "dt {}", dt);
                prop_assert!(w[0].position.distance(w[1].position) <= 0.25 + 1e-9);
            }
            let total: f64 = poly.windows(2).map(|w| w[0].distance(w[1])).sum();
            let last = pts.last().unwrap();
            prop_assert!((last.stamp.since(Stamp(5.0)) * speed - total.min(max_len)).abs() < 1e-6);
        }

        #[test]
        fn position_at_stays_on_the_path(t in -5.0..30.0f64) {
            let poly = [Point2::new(0.0, 0.0), Point2::new(10.0, 0.0)];
            let pts = sample_polyline(&poly, 10.0, 0.25, Stamp(0.0), 1.0);
            let p = position_at(&pts, Stamp(t)).unwrap();
            prop_assert!(p.y.abs() < 1e-12);
            prop_assert!((p.x - t.clamp(0.0, 10.0)).abs() < 1e-9);
        }
    }

    #[test]
    fn position_at_rejects_nan_and_empty() {
        assert!(position_at(&[], Stamp(0.0)).is_none());
        let pts = [TimedPoint {
            stamp: Stamp(0.0),
            position: Point2::ZERO,
        }];
        assert!(position_at(&pts, Stamp(f64::NAN)).is_none());
    }
}
