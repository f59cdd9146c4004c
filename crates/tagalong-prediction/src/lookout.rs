//! Pursuit by where the person is likeliest seen soonest (`prediction.lookout`, the belief
//! predictor with the cell filter).
//!
//! Every live branch is a *plan*: the robot drives along it at the pursuit speed, entering it
//! at its point nearest the robot, never closer than `standoff_m` behind the leading edge of
//! that branch's mass (it cannot overtake the person it is looking for), facing along the
//! path. A plan is scored by the belief it would bring into the camera's view within the
//! horizon: at instants `t = Δ, 2Δ, …` every cell of *every* branch is placed where the
//! filter puts it then, and a cell inside the camera's range and field of view from the
//! plan's pose at `t`, with a free line of sight, counts once, at its first sight, with its
//! mass × `exp(−t / discount_s)`. The score is that sum over the cells' total mass: the
//! probability of seeing the person along the plan, discounted by how long it takes.
//!
//! A plan only ever moves forward along the mass (the robot does not stop to watch from a
//! corner, nor go back): the branch chosen this way is pursued as a timed path, so the robot
//! keeps the ground it has. Branches that share their first lanes score alike until they
//! diverge; there the plan whose view covers more of the remaining mass sooner wins, rather
//! than merely the heaviest single branch.
//!
//! Pure and deterministic: plain geometry over the cells, no sampling.

use crate::cells::{point_at_arc, CellBelief};
use crate::config::LookoutConfig;
use crate::predictor::Hypothesis;
use tagalong_core::{wrap_angle, OccupancyGrid, Point2, Stamp};

/// What the camera sees from a pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    /// Farthest detection distance, m.
    pub range: f64,
    /// Half the horizontal field of view, rad.
    pub half_fov: f64,
    /// Nearer than this the person is below the field of view, m.
    pub min_range: f64,
}

impl View {
    /// Whether `p` is in view from `eye` facing `heading` (range, FOV, line of sight).
    pub fn sees(&self, grid: &OccupancyGrid, eye: Point2, heading: f64, p: Point2) -> bool {
        let d = p.distance(eye);
        if !(d >= self.min_range && d <= self.range) {
            return false;
        }
        let bearing = wrap_angle((p - eye).angle() - heading);
        bearing.abs() <= self.half_fov && grid.line_of_sight(eye, p)
    }
}

/// A plan's score.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanScore {
    /// The branch (hypothesis index) followed.
    pub branch: usize,
    /// Discounted probability of seeing the person along the plan, in [0, 1].
    pub score: f64,
}

/// The robot following one branch: where it is and where it faces `t` seconds from now.
struct Follow<'a> {
    h: &'a Hypothesis,
    arcs: &'a [f64],
    robot: Point2,
    /// The branch's point nearest the robot, and its arc length.
    entry: Point2,
    entry_arc: f64,
    /// Straight-line distance from the robot to `entry`, m.
    approach: f64,
    speed: f64,
}

impl<'a> Follow<'a> {
    fn new(h: &'a Hypothesis, arcs: &'a [f64], robot: Point2, speed: f64) -> Option<Self> {
        if h.points.len() < 2 || arcs.len() != h.points.len() {
            return None;
        }
        let (k, approach) = h
            .points
            .iter()
            .enumerate()
            .map(|(k, p)| (k, p.position.distance(robot)))
            .filter(|(_, d)| d.is_finite())
            .min_by(|a, b| a.1.total_cmp(&b.1))?;
        Some(Self {
            h,
            arcs,
            robot,
            entry: h.points[k].position,
            entry_arc: arcs[k],
            approach,
            speed,
        })
    }

    /// The pose `t` s from now when the branch's mass leads at arc `lead` (m).
    fn pose(&self, t: f64, lead: f64, cfg: &LookoutConfig) -> Option<(Point2, f64)> {
        let travelled = self.speed * t.max(0.0);
        let (p, s) = if travelled < self.approach && self.approach > 1e-6 {
            (
                self.robot.lerp(self.entry, travelled / self.approach),
                self.entry_arc,
            )
        } else {
            let cap = (lead - cfg.standoff_m.max(0.0)).max(self.entry_arc);
            let s = (self.entry_arc + travelled - self.approach).min(cap);
            (point_at_arc(self.h, self.arcs, s)?, s)
        };
        let ahead = point_at_arc(self.h, self.arcs, s + cfg.look_ahead_m.max(0.1))?;
        let heading = if ahead.distance(p) > 1e-3 {
            (ahead - p).angle()
        } else {
            // At the branch's end: face along its last segment.
            let n = self.h.points.len();
            (self.h.points[n - 1].position - self.h.points[n - 2].position).angle()
        };
        (p.is_finite() && heading.is_finite()).then_some((p, heading))
    }
}

/// Score the plans along the heaviest `cfg.max_plans` branches (those with `weights` above
/// zero and a path), at `now`, for a robot at `robot`. Sorted best first (ties: heavier
/// branch, then lower index). Empty when no cell holds mass.
pub fn score_plans(
    cells: &CellBelief,
    hypotheses: &[Hypothesis],
    now: Stamp,
    robot: Point2,
    grid: &OccupancyGrid,
    view: &View,
    cfg: &LookoutConfig,
) -> Vec<PlanScore> {
    let total: f64 = cells
        .cells
        .iter()
        .map(|c| c.mass)
        .filter(|m| m.is_finite() && *m > 0.0)
        .sum();
    if total <= 0.0 || !robot.is_finite() || !now.is_finite() {
        return Vec::new();
    }
    let floor = cfg.min_cell_share.max(0.0) * total;
    let live: Vec<usize> = (0..cells.cells.len())
        .filter(|&k| cells.cells[k].mass.is_finite() && cells.cells[k].mass > floor)
        .collect();
    let live_mass: f64 = live.iter().map(|&k| cells.cells[k].mass).sum();
    if live.is_empty() || live_mass <= 0.0 {
        return Vec::new();
    }
    let branch_mass = cells.branch_mass(hypotheses.len());
    let mut order: Vec<usize> = (0..hypotheses.len())
        .filter(|&i| branch_mass[i] > floor && hypotheses[i].points.len() > 1)
        .collect();
    order.sort_by(|&a, &b| branch_mass[b].total_cmp(&branch_mass[a]).then(a.cmp(&b)));
    order.truncate(cfg.max_plans.max(1));
    let dt = cfg.time_step_s.max(0.05);
    let steps = ((cfg.horizon_s.max(0.0) / dt).floor() as usize).clamp(1, 200);
    let discount = cfg.discount_s.max(0.05);
    let speed = cfg.robot_speed_mps.max(0.0);
    // The cells' positions and each branch's leading arc at every instant, shared by the plans.
    let mut positions: Vec<Vec<Option<Point2>>> = Vec::with_capacity(steps);
    let mut leads: Vec<Vec<f64>> = Vec::with_capacity(steps);
    for k in 1..=steps {
        let t = now.offset(k as f64 * dt);
        positions.push(
            live.iter()
                .map(|&j| cells.position(hypotheses, &cells.cells[j], t))
                .collect(),
        );
        let mut lead = vec![f64::NEG_INFINITY; hypotheses.len()];
        for &j in &live {
            let c = &cells.cells[j];
            let len = cells.arcs(c.branch).last().copied().unwrap_or(0.0);
            let s = cells.arc_walked(c, t).min(len);
            if let Some(l) = lead.get_mut(c.branch) {
                *l = l.max(s);
            }
        }
        leads.push(lead);
    }
    let mut out: Vec<PlanScore> = Vec::with_capacity(order.len());
    let mut seen = vec![false; live.len()];
    for &b in &order {
        let Some(follow) = Follow::new(&hypotheses[b], cells.arcs(b), robot, speed) else {
            continue;
        };
        seen.iter_mut().for_each(|s| *s = false);
        let mut value = 0.0;
        for k in 0..steps {
            let t = (k + 1) as f64 * dt;
            let Some((eye, heading)) = follow.pose(t, leads[k][b], cfg) else {
                continue;
            };
            let weight = (-t / discount).exp();
            for (n, &j) in live.iter().enumerate() {
                if seen[n] {
                    continue;
                }
                if positions[k][n].is_some_and(|p| view.sees(grid, eye, heading, p)) {
                    seen[n] = true;
                    value += cells.cells[j].mass * weight;
                }
            }
        }
        out.push(PlanScore {
            branch: b,
            score: (value / live_mass).clamp(0.0, 1.0),
        });
    }
    out.sort_by(|a, b| {
        b.score
            .total_cmp(&a.score)
            .then(branch_mass[b.branch].total_cmp(&branch_mass[a.branch]))
            .then(a.branch.cmp(&b.branch))
    });
    out
}

/// The plan to pursue: the best-scoring one, unless the one pursued so far (`current`) still
/// scores at least `1 / switch_ratio` of it; `None` when no plan reaches `min_score` (nothing
/// would be seen soon: the caller pursues its heaviest branch).
pub fn choose(scores: &[PlanScore], current: Option<usize>, cfg: &LookoutConfig) -> Option<usize> {
    let best = scores.first()?;
    if best.score < cfg.min_score {
        return None;
    }
    if let Some(cur) = current.and_then(|c| scores.iter().find(|s| s.branch == c)) {
        if cur.score * cfg.switch_ratio.max(1.0) >= best.score {
            return Some(cur.branch);
        }
    }
    Some(best.branch)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::BeliefConfig;
    use crate::predictor::HypothesisStatus;
    use tagalong_core::{OccupancyState, Pose2, TimedPoint};

    /// A polyline branch through `corners`, points every 0.25 m.
    fn branch(id: usize, corners: &[(f64, f64)]) -> Hypothesis {
        let mut points = Vec::new();
        for w in corners.windows(2) {
            let (a, b) = (Point2::new(w[0].0, w[0].1), Point2::new(w[1].0, w[1].1));
            let n = (a.distance(b) / 0.25).ceil() as usize;
            for k in 0..n {
                points.push(a.lerp(b, k as f64 / n as f64));
            }
        }
        let last = corners[corners.len() - 1];
        points.push(Point2::new(last.0, last.1));
        Hypothesis {
            id,
            lanes: vec![id],
            points: points
                .into_iter()
                .enumerate()
                .map(|(k, position)| TimedPoint {
                    stamp: Stamp(k as f64 * 0.25),
                    position,
                })
                .collect(),
            weight: 0.5,
            status: HypothesisStatus::Active,
        }
    }

    fn open_grid() -> OccupancyGrid {
        OccupancyGrid::new(
            400,
            400,
            0.1,
            Pose2::new(-20.0, -20.0, 0.0),
            OccupancyState::Free,
        )
    }

    fn view() -> View {
        View {
            range: 8.0,
            half_fov: 35f64.to_radians(),
            min_range: 0.3,
        }
    }

    #[test]
    fn a_plan_sees_the_mass_on_its_own_branch_and_not_behind_the_robot() {
        // Two branches from (2, 0): east, and north at once. The robot at the origin: the
        // plan along the east branch sees the east mass, the plan along the north one the
        // north mass; each sees little of the other's.
        let h = vec![
            branch(0, &[(2.0, 0.0), (14.0, 0.0)]),
            branch(1, &[(2.0, 0.0), (2.0, 12.0)]),
        ];
        let cfg = BeliefConfig::default();
        let cells = CellBelief::new(&h, &[0.7, 0.3], Stamp(0.0), 1.0, &cfg, 2.0);
        let lc = LookoutConfig::default();
        let scores = score_plans(
            &cells,
            &h,
            Stamp(0.0),
            Point2::ZERO,
            &open_grid(),
            &view(),
            &lc,
        );
        assert_eq!(scores.len(), 2);
        let east = scores.iter().find(|s| s.branch == 0).unwrap();
        let north = scores.iter().find(|s| s.branch == 1).unwrap();
        // Each plan sees (about) its own branch's share, discounted.
        assert!(east.score > 0.4 && east.score < 0.7, "{scores:?}");
        assert!(north.score > 0.1 && north.score < 0.3, "{scores:?}");
        assert_eq!(choose(&scores, None, &lc), Some(0));
        // Hysteresis: the north plan, pursued so far, is dropped only because east scores
        // more than `switch_ratio` times it.
        assert_eq!(choose(&scores, Some(1), &lc), Some(0));
        let close = [
            PlanScore {
                branch: 0,
                score: 0.5,
            },
            PlanScore {
                branch: 1,
                score: 0.45,
            },
        ];
        assert_eq!(choose(&close, Some(1), &lc), Some(1));
        // Nothing seen soon: no lookout plan.
        let faint = [PlanScore {
            branch: 0,
            score: 0.001,
        }];
        assert_eq!(choose(&faint, None, &lc), None);
    }

    #[test]
    fn a_wall_hides_the_mass_from_a_plan_that_would_see_it_in_the_open() {
        // A lighter branch in the open (east) against a heavier one behind a wall (north,
        // the wall along y = 1 from x = 1 to 3 hides it from the east plan) — the score
        // counts what comes into view, not the weight: the north plan turns to see its own
        // mass; the east plan cannot see the north mass through the wall.
        let h = vec![
            branch(0, &[(0.5, 0.0), (12.0, 0.0)]),
            branch(1, &[(0.5, 0.0), (0.5, 3.0), (8.0, 3.0)]),
        ];
        let mut grid = open_grid();
        for k in 0..=20 {
            let c = grid
                .cell_of(Point2::new(1.0 + 0.1 * k as f64, 1.0))
                .unwrap();
            grid.set(c, OccupancyState::Occupied);
        }
        let cfg = BeliefConfig::default();
        let cells = CellBelief::new(&h, &[0.5, 0.5], Stamp(0.0), 0.8, &cfg, 2.0);
        let lc = LookoutConfig::default();
        let scores = score_plans(
            &cells,
            &h,
            Stamp(0.0),
            Point2::new(-1.0, 0.0),
            &grid,
            &view(),
            &lc,
        );
        let north = scores.iter().find(|s| s.branch == 1).unwrap().score;
        let east = scores.iter().find(|s| s.branch == 0).unwrap().score;
        assert!(north > 0.0 && east > 0.0, "{scores:?}");
        // The same scene without the wall: the east plan now sees part of the north mass
        // too (it is in its field of view across open floor), so it scores more than with
        // the wall.
        let open = score_plans(
            &cells,
            &h,
            Stamp(0.0),
            Point2::new(-1.0, 0.0),
            &open_grid(),
            &view(),
            &lc,
        );
        let east_open = open.iter().find(|s| s.branch == 0).unwrap().score;
        assert!(east_open >= east, "{open:?} vs {scores:?}");
    }

    #[test]
    fn no_mass_no_plans_and_garbage_input_is_refused() {
        let h = vec![branch(0, &[(0.0, 0.0), (5.0, 0.0)])];
        let cfg = BeliefConfig::default();
        let cells = CellBelief::new(&h, &[0.0], Stamp(0.0), 1.0, &cfg, 2.0);
        let lc = LookoutConfig::default();
        let g = open_grid();
        assert!(score_plans(&cells, &h, Stamp(0.0), Point2::ZERO, &g, &view(), &lc).is_empty());
        let cells = CellBelief::new(&h, &[1.0], Stamp(0.0), 1.0, &cfg, 2.0);
        let nan = Point2::new(f64::NAN, 0.0);
        assert!(score_plans(&cells, &h, Stamp(0.0), nan, &g, &view(), &lc).is_empty());
        assert!(
            score_plans(&cells, &h, Stamp(f64::NAN), Point2::ZERO, &g, &view(), &lc).is_empty()
        );
    }

    #[test]
    fn a_plan_never_passes_the_leading_edge_of_its_mass() {
        let h = branch(0, &[(0.0, 0.0), (20.0, 0.0)]);
        let arcs: Vec<f64> = h.points.iter().map(|p| p.position.x).collect();
        let lc = LookoutConfig::default();
        let f = Follow::new(&h, &arcs, Point2::new(0.0, 1.0), 0.4).unwrap();
        // Approaching the path first: after 1 s the robot is 0.4 m along the way to (0, 0).
        let (p, _) = f.pose(1.0, 10.0, &lc).unwrap();
        assert!((p.y - 0.6).abs() < 1e-9 && p.x.abs() < 1e-9, "{p:?}");
        // Then along it, capped at lead − standoff.
        let (p, heading) = f.pose(20.0, 3.0, &lc).unwrap();
        assert!((p.x - (3.0 - lc.standoff_m)).abs() < 1e-9, "{p:?}");
        assert!(heading.abs() < 1e-9);
        // A robot ahead of the mass waits where it entered, it does not go back.
        let f = Follow::new(&h, &arcs, Point2::new(6.0, 0.0), 0.4).unwrap();
        let (p, _) = f.pose(5.0, 2.0, &lc).unwrap();
        assert!((p.x - 6.0).abs() < 1e-9);
    }
}
