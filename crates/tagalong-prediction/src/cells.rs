//! The belief as a grid filter over where the person can be on the lane graph: one cell per
//! (branch, walking speed), the branch being a BFS path over lanes (branch choice) and the
//! speed fixing the position along it at every instant (`arc = speed · (t − t_lost)`). Each
//! cell holds probability mass; the filter is a step function over that mass:
//!
//! - [`CellBelief::new`]: the prior — each branch's prior weight spread over a discretised
//!   normal of walking speeds around the lost speed (`v̂ ± 2σ_v`, `σ_v² = (rel · v̂)² + abs²`).
//! - [`CellBelief::observe`]: negative information — a cell whose position now the robot sees
//!   clearly and empty ([`EmptinessTest`]) is multiplied by `miss_factor`. A cell the robot
//!   cannot see keeps its mass, so a slower or faster walker on a branch that was looked at
//!   at the "wrong" moment survives (the branch filter's fixed timing window could not say
//!   which speeds were ruled out).
//! - [`CellBelief::prior`]: the re-acquisition prior — the cells' positions now, clustered;
//!   a cluster's σ is its spread plus the lateral uncertainty across the corridor, and
//!   clusters holding less than `prior_min_mass` are left out (a look-alike where the belief
//!   holds no mass is not admitted).
//! - [`CellBelief::mean_speed`]: per branch, to re-time its path for the planner and for
//!   scoring.
//!
//! No randomness: the cells are a deterministic quadrature, so the same inputs give the same
//! belief bit for bit.

use crate::config::BeliefConfig;
use crate::predictor::Hypothesis;
use crate::visibility::EmptinessTest;
use tagalong_core::{Point2, ReacquisitionPrior, Stamp, WeightedPoint};

/// One cell: a branch and a walking speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cell {
    /// Index of the hypothesis (branch) it walks.
    pub branch: usize,
    /// m/s, ≥ 0.
    pub speed: f64,
    /// Probability mass (the cells and the caller's `outside` mass sum to 1).
    pub mass: f64,
}

/// Cumulative arc length along a hypothesis' points, m.
fn arc_lengths(h: &Hypothesis) -> Vec<f64> {
    let mut out = Vec::with_capacity(h.points.len());
    let mut s = 0.0;
    for (k, p) in h.points.iter().enumerate() {
        if k > 0 {
            let d = p.position.distance(h.points[k - 1].position);
            if d.is_finite() {
                s += d;
            }
        }
        out.push(s);
    }
    out
}

/// The cells over every branch, and the branches' arc lengths.
#[derive(Debug, Clone, Default)]
pub struct CellBelief {
    pub cells: Vec<Cell>,
    arcs: Vec<Vec<f64>>,
    lost_stamp: Stamp,
}

impl CellBelief {
    /// The prior: branch `i` holds `branch_mass[i]`, spread over the speed quadrature around
    /// `lost_speed` (a branch with one point — "stopped here" — gets one cell of speed 0).
    pub fn new(
        hypotheses: &[Hypothesis],
        branch_mass: &[f64],
        lost_stamp: Stamp,
        lost_speed: f64,
        cfg: &BeliefConfig,
        max_speed: f64,
    ) -> Self {
        let speeds = speed_quadrature(lost_speed, cfg, max_speed);
        let mut cells = Vec::with_capacity(hypotheses.len() * speeds.len());
        for (i, (h, &m)) in hypotheses.iter().zip(branch_mass).enumerate() {
            if h.points.len() <= 1 {
                cells.push(Cell {
                    branch: i,
                    speed: 0.0,
                    mass: m,
                });
                continue;
            }
            cells.extend(speeds.iter().map(|&(speed, w)| Cell {
                branch: i,
                speed,
                mass: m * w,
            }));
        }
        Self {
            cells,
            arcs: hypotheses.iter().map(arc_lengths).collect(),
            lost_stamp,
        }
    }

    /// Cumulative arc lengths along branch `i`'s points, m (empty for an unknown branch).
    pub fn arcs(&self, i: usize) -> &[f64] {
        self.arcs.get(i).map_or(&[], Vec::as_slice)
    }

    /// The arc length cell `c` has walked along its branch by `t`, m (not clamped to the
    /// branch's length).
    pub fn arc_walked(&self, c: &Cell, t: Stamp) -> f64 {
        let dt = t.since(self.lost_stamp);
        if dt.is_finite() {
            c.speed * dt.max(0.0)
        } else {
            0.0
        }
    }

    /// Where cell `c` puts the person at `t`: `speed · (t − t_lost)` along its branch, held
    /// at the branch's end once walked off it.
    pub fn position(&self, hypotheses: &[Hypothesis], c: &Cell, t: Stamp) -> Option<Point2> {
        let h = hypotheses.get(c.branch)?;
        let arcs = self.arcs.get(c.branch)?;
        let dt = t.since(self.lost_stamp);
        let s = if dt.is_finite() {
            c.speed * dt.max(0.0)
        } else {
            0.0
        };
        point_at_arc(h, arcs, s)
    }

    /// Negative information at `now`: every cell seen clearly and empty loses mass by
    /// `miss_factor`. Returns whether any cell was seen empty, per branch.
    pub fn observe(
        &mut self,
        hypotheses: &[Hypothesis],
        test: &EmptinessTest,
        now: Stamp,
        miss_factor: f64,
    ) -> Vec<bool> {
        let miss = miss_factor.clamp(0.0, 1.0);
        let mut seen = vec![false; hypotheses.len()];
        for k in 0..self.cells.len() {
            let c = self.cells[k];
            if c.mass <= 0.0 {
                continue;
            }
            if self
                .position(hypotheses, &c, now)
                .is_some_and(|p| test.seen_empty(p))
            {
                self.cells[k].mass *= miss;
                seen[c.branch] = true;
            }
        }
        seen
    }

    /// Mass per branch.
    pub fn branch_mass(&self, branches: usize) -> Vec<f64> {
        let mut out = vec![0.0; branches];
        for c in &self.cells {
            if let Some(m) = out.get_mut(c.branch) {
                *m += c.mass;
            }
        }
        out
    }

    /// Divide every cell's mass by `total` (the caller's normalisation).
    pub fn scale(&mut self, factor: f64) {
        if factor.is_finite() && factor > 0.0 {
            self.cells.iter_mut().for_each(|c| c.mass *= factor);
        }
    }

    /// Mass-weighted mean speed of branch `i`'s cells (its prior mean when it has no mass).
    pub fn mean_speed(&self, i: usize) -> Option<f64> {
        let (mut m, mut mv, mut n, mut v) = (0.0, 0.0, 0usize, 0.0);
        for c in self.cells.iter().filter(|c| c.branch == i) {
            m += c.mass;
            mv += c.mass * c.speed;
            n += 1;
            v += c.speed;
        }
        if m > 0.0 && (mv / m).is_finite() {
            Some(mv / m)
        } else if n > 0 {
            Some(v / n as f64)
        } else {
            None
        }
    }

    /// The speed below which `q` of branch `i`'s mass walks (mass-weighted quantile over its
    /// cells, `q` clamped to [0, 1]); `None` when the branch holds no mass.
    pub fn speed_quantile(&self, i: usize, q: f64) -> Option<f64> {
        let mut cells: Vec<(f64, f64)> = self
            .cells
            .iter()
            .filter(|c| c.branch == i && c.mass > 0.0 && c.mass.is_finite())
            .map(|c| (c.speed, c.mass))
            .collect();
        let total: f64 = cells.iter().map(|c| c.1).sum();
        if cells.is_empty() || total <= 0.0 {
            return None;
        }
        cells.sort_by(|a, b| a.0.total_cmp(&b.0));
        let want = if q.is_finite() {
            q.clamp(0.0, 1.0)
        } else {
            0.5
        } * total;
        let mut acc = 0.0;
        for &(v, m) in &cells {
            acc += m;
            if acc >= want - 1e-12 {
                return Some(v);
            }
        }
        cells.last().map(|c| c.0)
    }

    /// The re-acquisition prior at `now`: cells grouped greedily (heaviest first) within
    /// `cluster_radius_m` of a group's first cell; each group a Gaussian at its mass-weighted
    /// mean with `σ = max(σ_min, √(σ_base² + spread²))`; groups lighter than `prior_min_mass`
    /// of the cells' total left out; weights renormalised. `None` when nothing is left.
    pub fn prior(
        &self,
        hypotheses: &[Hypothesis],
        now: Stamp,
        sigma_base: f64,
        sigma_min: f64,
        cfg: &BeliefConfig,
    ) -> Option<ReacquisitionPrior> {
        let mut placed: Vec<(Point2, f64)> = self
            .cells
            .iter()
            .filter(|c| c.mass > 0.0 && c.mass.is_finite())
            .filter_map(|c| {
                let p = self.position(hypotheses, c, now)?;
                p.is_finite().then_some((p, c.mass))
            })
            .collect();
        let total: f64 = placed.iter().map(|(_, m)| m).sum();
        if placed.is_empty() || total <= 0.0 {
            return None;
        }
        placed.sort_by(|a, b| b.1.total_cmp(&a.1));
        let radius = cfg.cluster_radius_m.max(0.05);
        let max_groups = cfg.prior_max_points.max(1);
        // (seed, Σm, Σm·p, Σm·|p|²)
        let mut groups: Vec<(Point2, f64, Point2, f64)> = Vec::new();
        for (p, m) in placed {
            let near = groups.iter().position(|g| g.0.distance(p) <= radius);
            let k = match near {
                Some(k) => k,
                None if groups.len() < max_groups => {
                    groups.push((p, 0.0, Point2::ZERO, 0.0));
                    groups.len() - 1
                }
                // Past the cap: the mass joins the nearest group (it still counts).
                None => groups
                    .iter()
                    .enumerate()
                    .min_by(|a, b| a.1 .0.distance(p).total_cmp(&b.1 .0.distance(p)))
                    .map_or(0, |(k, _)| k),
            };
            let g = &mut groups[k];
            g.1 += m;
            g.2 = g.2 + p * m;
            g.3 += m * p.norm_squared();
        }
        let floor = cfg.prior_min_mass.clamp(0.0, 1.0) * total;
        let mut points: Vec<WeightedPoint> = groups
            .into_iter()
            .filter(|g| g.1 >= floor && g.1 > 0.0)
            .filter_map(|(_, m, sp, sp2)| {
                let mean = sp * (1.0 / m);
                // Per-axis variance averaged: (E|p|² − |E p|²) / 2.
                let var = ((sp2 / m - mean.norm_squared()) * 0.5).max(0.0);
                let sigma = (sigma_base * sigma_base + var).sqrt().max(sigma_min);
                (mean.is_finite() && sigma.is_finite()).then_some(WeightedPoint {
                    position: mean,
                    weight: m,
                    sigma,
                })
            })
            .collect();
        let kept: f64 = points.iter().map(|p| p.weight).sum();
        if points.is_empty() || kept <= 0.0 {
            return None;
        }
        points.iter_mut().for_each(|p| p.weight /= kept);
        Some(ReacquisitionPrior { hypotheses: points })
    }
}

/// The point at arc length `s` along `h` (clamped to its ends).
pub(crate) fn point_at_arc(h: &Hypothesis, arcs: &[f64], s: f64) -> Option<Point2> {
    let first = h.points.first()?.position;
    let last = h.points.last()?.position;
    if !s.is_finite() || s <= 0.0 || arcs.len() != h.points.len() {
        return Some(first);
    }
    let i = arcs.partition_point(|&a| a <= s);
    if i >= arcs.len() {
        return Some(last);
    }
    let (a0, a1) = (arcs[i - 1], arcs[i]);
    let (p0, p1) = (h.points[i - 1].position, h.points[i].position);
    if a1 - a0 <= 1e-9 {
        return Some(p1);
    }
    Some(p0.lerp(p1, ((s - a0) / (a1 - a0)).clamp(0.0, 1.0)))
}

/// Re-time `h`'s points for a walker at `speed` from `lost_stamp` (the planner reads a path
/// as "point due at time"): the point at arc `a` is due at `t_lost + a / speed`.
pub fn retime(h: &mut Hypothesis, lost_stamp: Stamp, speed: f64) {
    if h.points.len() <= 1 || !speed.is_finite() || !lost_stamp.is_finite() {
        return;
    }
    let speed = speed.max(0.05);
    let arcs = arc_lengths(h);
    for (p, a) in h.points.iter_mut().zip(arcs) {
        p.stamp = lost_stamp.offset(a / speed);
    }
}

/// The speed quadrature: `speed_cells` speeds evenly over `v̂ ± 2σ_v`, clamped to
/// `[0, max_speed]`, with normal weights summing to 1. `σ_v² = (rel · v̂)² + abs²`.
fn speed_quadrature(lost_speed: f64, cfg: &BeliefConfig, max_speed: f64) -> Vec<(f64, f64)> {
    let v = if lost_speed.is_finite() {
        lost_speed.max(0.0)
    } else {
        cfg.typical_speed_mps.max(0.0)
    };
    let rel = cfg.speed_sigma_rel.max(0.0) * v;
    let sigma = (rel * rel + cfg.speed_sigma_mps.max(0.0).powi(2)).sqrt();
    let n = cfg.speed_cells.clamp(1, 64);
    let hi = if max_speed.is_finite() && max_speed > 0.0 {
        max_speed
    } else {
        2.0
    };
    let mut out: Vec<(f64, f64)> = (0..n)
        .map(|k| {
            let z = if n > 1 {
                -2.0 + 4.0 * k as f64 / (n - 1) as f64
            } else {
                0.0
            };
            ((v + sigma * z).clamp(0.0, hi), (-0.5 * z * z).exp())
        })
        .collect();
    let total: f64 = out.iter().map(|(_, w)| w).sum();
    out.iter_mut().for_each(|(_, w)| *w /= total);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::predictor::HypothesisStatus;
    use tagalong_core::TimedPoint;

    fn straight(len: f64) -> Hypothesis {
        let n = (len / 0.25) as usize;
        Hypothesis {
            id: 0,
            lanes: vec![0],
            points: (0..=n)
                .map(|k| TimedPoint {
                    stamp: Stamp(k as f64 * 0.25),
                    position: Point2::new(k as f64 * 0.25, 0.0),
                })
                .collect(),
            weight: 1.0,
            status: HypothesisStatus::Active,
        }
    }

    #[test]
    fn speed_quadrature_is_normalised_centred_and_clamped() {
        let cfg = BeliefConfig::default();
        let q = speed_quadrature(1.0, &cfg, 2.0);
        assert_eq!(q.len(), cfg.speed_cells);
        let total: f64 = q.iter().map(|(_, w)| w).sum();
        assert!((total - 1.0).abs() < 1e-12);
        let mean: f64 = q.iter().map(|(v, w)| v * w).sum();
        assert!((mean - 1.0).abs() < 1e-9, "{mean}");
        let slow = speed_quadrature(0.1, &cfg, 2.0);
        assert!(slow.iter().all(|(v, _)| *v >= 0.0));
        assert!(speed_quadrature(f64::NAN, &cfg, 2.0)
            .iter()
            .all(|(v, w)| v.is_finite() && w.is_finite()));
    }

    #[test]
    fn cells_walk_along_their_branch_at_their_speed_and_stop_at_its_end() {
        let h = [straight(5.0)];
        let cfg = BeliefConfig::default();
        let b = CellBelief::new(&h, &[1.0], Stamp(10.0), 1.0, &cfg, 2.0);
        let c = Cell {
            branch: 0,
            speed: 0.8,
            mass: 1.0,
        };
        let p = b.position(&h, &c, Stamp(12.0)).unwrap();
        assert!((p.x - 1.6).abs() < 1e-9 && p.y.abs() < 1e-12, "{p:?}");
        let end = b.position(&h, &c, Stamp(100.0)).unwrap();
        assert!((end.x - 5.0).abs() < 1e-9);
        assert_eq!(b.position(&h, &c, Stamp(0.0)).unwrap(), Point2::ZERO);
    }

    #[test]
    fn prior_spreads_with_the_speeds_and_drops_light_groups() {
        let h = [straight(20.0), straight(20.0)];
        let cfg = BeliefConfig::default();
        let b = CellBelief::new(&h, &[0.99, 0.01], Stamp(0.0), 1.0, &cfg, 2.0);
        let early = b.prior(&h, Stamp(0.5), 0.3, 0.3, &cfg).unwrap();
        let late = b.prior(&h, Stamp(8.0), 0.3, 0.3, &cfg).unwrap();
        let total = |p: &ReacquisitionPrior| p.hypotheses.iter().map(|w| w.weight).sum::<f64>();
        assert!((total(&early) - 1.0).abs() < 1e-9 && (total(&late) - 1.0).abs() < 1e-9);
        // Early, every speed is within a cluster radius: one tight group at ≈ 0.5 m.
        assert_eq!(early.hypotheses.len(), 1);
        assert!((early.hypotheses[0].position.x - 0.5).abs() < 0.05);
        // Late, the speeds spread the person over metres: several groups, wider.
        assert!(late.hypotheses.len() > 1);
        let spread = late
            .hypotheses
            .iter()
            .map(|w| w.position.x)
            .fold(f64::NEG_INFINITY, f64::max)
            - late
                .hypotheses
                .iter()
                .map(|w| w.position.x)
                .fold(f64::INFINITY, f64::min);
        assert!(spread > 2.0, "{late:?}");
        // Nothing where no cell is.
        assert!(late.nearest_sigmas(Point2::new(0.0, 4.0)).unwrap() > 3.0);
    }

    #[test]
    fn speed_quantile_reads_the_mass_not_the_cell_count() {
        let h = [straight(20.0)];
        let cfg = BeliefConfig::default();
        let mut b = CellBelief::new(&h, &[1.0], Stamp(0.0), 1.0, &cfg, 2.0);
        let lo = b.speed_quantile(0, 0.1).unwrap();
        let mid = b.speed_quantile(0, 0.5).unwrap();
        let hi = b.speed_quantile(0, 0.9).unwrap();
        assert!(lo < mid && mid < hi, "{lo} {mid} {hi}");
        assert!((mid - 1.0).abs() < 1e-9);
        // The slow half seen empty: the median moves up to the fast half.
        b.cells
            .iter_mut()
            .filter(|c| c.speed < 1.0)
            .for_each(|c| c.mass = 0.0);
        assert!(b.speed_quantile(0, 0.5).unwrap() > 1.0);
        assert_eq!(b.speed_quantile(1, 0.5), None);
    }

    #[test]
    fn retimed_path_is_due_at_arc_over_speed() {
        let mut h = straight(4.0);
        retime(&mut h, Stamp(2.0), 0.5);
        let last = h.points.last().unwrap();
        assert!((last.stamp.secs() - 10.0).abs() < 1e-9);
        assert!(h.points.windows(2).all(|w| w[0].stamp <= w[1].stamp));
    }
}
