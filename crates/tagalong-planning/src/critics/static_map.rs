//! The static-map clearance critic: the footprint against the map's distance field.

use super::{
    clearance_cost, cost_floor_at, score_clearance, ContactRule, Critic, CriticResult, CycleInfo,
    Rollout,
};
use crate::plan::PlannerInput;
use serde::{Deserialize, Serialize};
use tagalong_core::{floor_i64, Point2, Pose2};

/// Static-map clearance from the distance field. Raw cost ∈ [0, 1] as for scan points.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StaticMapClearanceConfig {
    /// Default 1.0.
    pub weight: f64,
    /// Clearance beyond which walls cost nothing, m. Default 0.3.
    pub margin_m: f64,
    /// Clearance kept beyond contact: no rollout enters it, and one that starts inside it
    /// may not get closer (localisation error, the wheels' ramp, scan noise), m. Default
    /// 0.02.
    pub padding_m: f64,
}

impl Default for StaticMapClearanceConfig {
    fn default() -> Self {
        Self {
            weight: 1.0,
            margin_m: 0.3,
            padding_m: 0.02,
        }
    }
}

/// The static map's distance field vs the footprint (inflation by the footprint radius).
/// The field measures between cell centres, so each pose's clearance is a lower bound
/// (`LocalField::distance_bound`): half a cell diagonal for the occupied cell's extent and
/// the pose's own offset from its cell's centre. (Half a diagonal alone let the footprint
/// graze walls by up to that much: the wall contacts of the session-3 paper bench.) Poses outside the map carry no information (the scan still guards them).
/// `prepare` copies the window of the field the rollouts can reach, so the critic holds no
/// borrow across cycles.
#[derive(Debug, Clone, Default)]
pub struct StaticMapClearance {
    cfg: StaticMapClearanceConfig,
    footprint: f64,
    local: LocalField,
    /// The cost of the clearance where the robot stands ([`Critic::cost_floor`]).
    floor: f64,
    /// The robot starts the cycle inside the padding by the bound: poses there are judged
    /// by their exact distance ([`LocalField::exact_distance`]).
    refine: bool,
}

#[derive(Debug, Clone, Default)]
struct LocalField {
    valid: bool,
    resolution: f64,
    origin: Pose2,
    /// `origin.inverse()` and the sine and cosine of its angle, computed once per cycle:
    /// `distance_at` then maps points exactly as `origin.inverse() * p` would.
    origin_from_map: Pose2,
    sin_cos: (f64, f64),
    /// first cell of the copied window
    ix0: usize,
    iy0: usize,
    w: usize,
    h: usize,
    distances: Vec<f32>,
}

impl LocalField {
    fn copy_window(&mut self, field: &tagalong_core::DistanceField, center: Point2, radius: f64) {
        self.valid = false;
        self.distances.clear();
        let res = field.resolution;
        if !(res.is_finite() && res > 0.0 && field.origin.is_finite() && center.is_finite()) {
            return;
        }
        if field.distances.len() != field.width * field.height {
            return;
        }
        let q = field.origin.inverse() * center;
        let r = radius / res + 2.0;
        let clampi = |v: f64, n: usize| v.floor().clamp(0.0, n as f64) as usize;
        let (ix0, ix1) = (
            clampi(q.x / res - r, field.width),
            clampi(q.x / res + r, field.width),
        );
        let (iy0, iy1) = (
            clampi(q.y / res - r, field.height),
            clampi(q.y / res + r, field.height),
        );
        self.resolution = res;
        self.origin = field.origin;
        self.origin_from_map = field.origin.inverse();
        self.sin_cos = self.origin_from_map.theta.sin_cos();
        self.ix0 = ix0;
        self.iy0 = iy0;
        self.w = ix1 - ix0;
        self.h = iy1 - iy0;
        for iy in iy0..iy1 {
            let row = iy * field.width;
            self.distances
                .extend_from_slice(&field.distances[row + ix0..row + ix1]);
        }
        self.valid = true;
    }

    /// A lower bound on the distance from `p` to the nearest occupied cell (its square, not
    /// its centre), m: the field holds centre-to-centre distances, so the bound takes off
    /// how far `p` lies from its own cell's centre and half an occupied cell's diagonal
    /// (`|p − o| ≥ |c − o_c| − |p − c| − res/√2`). `None` off the copied window.
    #[cfg(test)]
    fn distance_bound(&self, p: Point2) -> Option<f64> {
        self.bound_unless_far(p, f64::INFINITY).map(Bound::value)
    }

    /// The lower bound above (`distance_bound`, kept for the tests), or when that is
    /// certainly `>= far_above` (by a cheaper bound on it, without the centre offset's
    /// `hypot`) only that cheaper bound.
    /// ([`Self::lookup`] then [`Self::bound_at`], which the critic calls apart; the tests
    /// hold them to this.)
    #[cfg(test)]
    fn bound_unless_far(&self, p: Point2, far_above: f64) -> Option<Bound> {
        self.lookup(p).map(|c| self.bound_at(c, far_above))
    }

    /// The first half of [`Self::bound_unless_far`]: the cell of `p` and its distance.
    #[inline]
    fn lookup(&self, p: Point2) -> Option<Lookup> {
        if !self.valid {
            return None;
        }
        let (t, (s, c)) = (self.origin_from_map, self.sin_cos);
        // Pose2::transform_point, term for term.
        let q = Point2::new(t.x + c * p.x - s * p.y, t.y + s * p.x + c * p.y);
        let (gx, gy) = (q.x / self.resolution, q.y / self.resolution);
        // The cell in integers: `floor` exactly, as an i64 (|g| < 2⁵²; NaN fails the test),
        // so the same cell as `g.floor() - i0` in f64 then `as usize` would give.
        const EXACT: f64 = 4_503_599_627_370_496.0;
        if !(gx.abs() < EXACT && gy.abs() < EXACT) {
            return None;
        }
        let (cx, cy) = (floor_i64(gx), floor_i64(gy));
        let (ix, iy) = (cx - self.ix0 as i64, cy - self.iy0 as i64);
        if ix < 0 || iy < 0 || ix >= self.w as i64 || iy >= self.h as i64 {
            return None;
        }
        // `g - g.floor()`: the same value (a ±0 difference only where g = −0, which the
        // `- 0.5` below erases).
        let (floor_x, floor_y) = (cx as f64, cy as f64);
        let d = f64::from(self.distances[iy as usize * self.w + ix as usize]);
        Some(Lookup {
            d,
            gx,
            gy,
            floor_x,
            floor_y,
        })
    }

    /// The second half of [`Self::bound_unless_far`].
    #[inline]
    fn bound_at(&self, c: Lookup, far_above: f64) -> Bound {
        let Lookup {
            d,
            gx,
            gy,
            floor_x,
            floor_y,
        } = c;
        let half_diagonal = std::f64::consts::FRAC_1_SQRT_2 * self.resolution;
        if d - 1.5 * self.resolution >= far_above {
            // The exact bound below is at least d − 2 half diagonals (the centre offset is
            // at most one): certainly at or above `far_above`.
            return Bound::Far(d - 1.5 * self.resolution);
        }
        let centre_offset = self.resolution * (gx - floor_x - 0.5).hypot(gy - floor_y - 0.5);
        Bound::Exact(d - centre_offset - half_diagonal)
    }
}

impl LocalField {
    /// The distance from the pose of `c` to the nearest occupied cell's square, exactly, m;
    /// `None` where that square could lie outside the copied window (or no cell is
    /// occupied), where the bound must stand. The nearest occupied square is no farther than
    /// the nearest occupied centre, `d + |p − c|` ≤ `d + res/√2`, so only squares whose
    /// centres lie within another half diagonal of that are searched. Near contact this is
    /// what the bound's slack hides: moving away from a wall can lower the bound by up to a
    /// cell's diagonal while the true distance grows (a robot that started inside the
    /// padding then found every way out "closer than now" and stood by the wall for good).
    fn exact_distance(&self, c: Lookup) -> Option<f64> {
        if !c.d.is_finite() {
            return None;
        }
        let reach = c.d / self.resolution + 1.5;
        let (x0, x1) = ((c.gx - reach).floor(), (c.gx + reach).floor());
        let (y0, y1) = ((c.gy - reach).floor(), (c.gy + reach).floor());
        let (wx0, wy0) = (self.ix0 as f64, self.iy0 as f64);
        let inside = x0 >= wx0 && y0 >= wy0 && x1 < wx0 + self.w as f64 && y1 < wy0 + self.h as f64;
        if !inside {
            return None;
        }
        let mut best = f64::INFINITY;
        for iy in (y0 as i64)..=(y1 as i64) {
            let row = (iy as usize - self.iy0) * self.w;
            let fy = iy as f64;
            let dy = (fy - c.gy).max(c.gy - (fy + 1.0)).max(0.0);
            for ix in (x0 as i64)..=(x1 as i64) {
                if self.distances[row + ix as usize - self.ix0] != 0.0 {
                    continue;
                }
                let fx = ix as f64;
                let dx = (fx - c.gx).max(c.gx - (fx + 1.0)).max(0.0);
                best = best.min(dx.hypot(dy));
            }
        }
        best.is_finite().then_some(best * self.resolution)
    }
}

/// [`LocalField::lookup`]'s answer: the pose's cell distance and grid coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Lookup {
    d: f64,
    gx: f64,
    gy: f64,
    floor_x: f64,
    floor_y: f64,
}

/// Rollouts up to this many poses are scored with the pruned pass of
/// [`StaticMapClearance::score`] (a stack buffer); longer ones pose by pose.
const MAX_PRUNED_POSES: usize = 64;

/// [`LocalField::bound_unless_far`]'s answer.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Bound {
    /// exactly the `distance_bound` (tests)
    Exact(f64),
    /// a value `>= far_above` and `<=` the exact bound
    Far(f64),
}

impl Bound {
    fn value(self) -> f64 {
        match self {
            Bound::Exact(v) | Bound::Far(v) => v,
        }
    }
}

impl StaticMapClearance {
    pub fn new(cfg: StaticMapClearanceConfig) -> Self {
        Self {
            cfg,
            ..Self::default()
        }
    }

    /// A clearance at or above this (> 0, ≥ the padding and the margin) changes nothing in
    /// `score_clearance`, m.
    fn far(&self) -> f64 {
        self.cfg.margin_m.max(0.0).max(self.cfg.padding_m).max(0.0) + 1e-6
    }

    /// The footprint's clearance (m) from the cell lookup of a pose. A pose whose clearance
    /// is certainly at or above [`Self::far`] changes nothing in `score_clearance` whatever
    /// its exact value (it cannot reject, cannot lower the floor below the padding, and adds
    /// 0 to the cost, which only counts clearances below the margin), so it gets a cheaper
    /// lower bound instead.
    ///
    /// In a cycle that starts inside the padding, a pose inside it too gets its exact
    /// distance ([`LocalField::exact_distance`], never below the bound): judged by the bound
    /// alone, whose slack varies from pose to pose by up to a cell's diagonal, every way out
    /// but turning on the spot could look "closer than now", and a robot that had come that
    /// near a wall (a corner cut while following) stood there for good. Elsewhere the bound
    /// stands, and with it the margin its slack keeps from the walls.
    fn clearance(&self, c: Lookup) -> f64 {
        let bound = self.bound_clearance(c);
        if self.refine && bound <= self.padding() {
            if let Some(exact) = self.local.exact_distance(c) {
                return (exact - self.footprint).max(bound);
            }
        }
        bound
    }

    /// The padding, never negative, m.
    fn padding(&self) -> f64 {
        self.cfg.padding_m.max(0.0)
    }

    /// The least clearance the pose of `c` can have by the bound: (d − 1.5 res) − footprint
    /// (see `score`'s pruning).
    fn least_clearance(&self, c: Lookup) -> f64 {
        (c.d - 1.5 * self.local.resolution) - self.footprint
    }

    /// The footprint's clearance by the bound alone (with the far shortcut), m.
    fn bound_clearance(&self, c: Lookup) -> f64 {
        let far_above = self.far() + self.footprint;
        self.local.bound_at(c, far_above).value() - self.footprint
    }
}

impl Critic for StaticMapClearance {
    fn name(&self) -> &'static str {
        "StaticMapClearance"
    }
    fn weight(&self) -> f64 {
        self.cfg.weight
    }
    /// A rollout's cost is that of its least clearance, at most the clearance of its first
    /// pose, the robot now (the pruned pass skips a pose only when a lower one is scored):
    /// no rollout costs less than standing there.
    fn cost_floor(&self) -> Option<f64> {
        Some(self.floor)
    }
    fn prepare(&mut self, input: &PlannerInput<'_>, cycle: &CycleInfo<'_>) {
        self.footprint = cycle.footprint_radius_m;
        self.local.valid = false;
        if let Some(field) = input.static_map {
            let radius = cycle.reach_m + self.footprint + self.cfg.margin_m.max(0.0);
            self.local
                .copy_window(field, cycle.start.translation(), radius);
        }
        let here = self.local.lookup(cycle.start.translation());
        self.refine = here.is_some_and(|c| self.bound_clearance(c) <= self.padding());
        self.floor = here.map_or(0.0, |c| {
            cost_floor_at(self.clearance(c), self.cfg.margin_m.max(0.0))
        });
    }
    fn score(&self, r: &Rollout<'_>) -> CriticResult {
        if !self.local.valid {
            return CriticResult::Cost(0.0);
        }
        let margin = self.cfg.margin_m.max(0.0);
        let clearance = |c: Lookup| self.clearance(c);
        if r.poses.len() > MAX_PRUNED_POSES {
            return score_clearance(r, margin, self.cfg.padding_m, |pose| {
                Some(clearance(self.local.lookup(pose.translation())?))
            });
        }
        // `score_clearance` with the same `clearance`, evaluated only where it can matter.
        // Each pose's clearance lies in [lo, hi] = [(d − 1.5 res) − fp, (d − res/√2) − fp]
        // (the centre offset is between 0 and res/√2; floating-point subtraction is
        // monotone, and 1.5 res leaves 0.08 res for rounding, for d below 2²⁰ cells), or
        // where the exact distance may replace the bound (lo ≤ the padding) up to
        // (d + res/√2) − fp. A pose with lo ≥ the floor and lo > 0 cannot reject, and one
        // with lo above the least hi of the rollout cannot be its minimum: neither is
        // evaluated (most of a rollout along a wall), and the verdict is the same, bit for
        // bit.
        let mut cells = [None; MAX_PRUNED_POSES];
        let half_diagonal = std::f64::consts::FRAC_1_SQRT_2 * self.local.resolution;
        let mut least_hi = f64::INFINITY;
        let padding = self.padding();
        for (slot, pose) in cells.iter_mut().zip(r.poses) {
            *slot = self.local.lookup(pose.translation());
            if let Some(c) = *slot {
                let lo = self.least_clearance(c);
                let hi = if self.refine && lo <= padding {
                    (c.d + half_diagonal) - self.footprint
                } else {
                    (c.d - half_diagonal) - self.footprint
                };
                least_hi = least_hi.min(hi);
            }
        }
        let reliable = self.local.resolution * 1_048_576.0;
        // `cells[0]` is the first pose's (None for an empty rollout).
        let rule = ContactRule::new(cells[0].map(clearance), self.cfg.padding_m);
        let mut min_clear = f64::INFINITY;
        for (k, c) in cells[..r.poses.len()].iter().enumerate() {
            let Some(c) = *c else {
                continue;
            };
            let lo = self.least_clearance(c);
            let safe = lo >= rule.floor && lo > 0.0;
            if safe && lo > least_hi && c.d < reliable {
                continue;
            }
            let clear = clearance(c);
            if let Some(reject) = rule.reject(clear, r.time(k)) {
                return reject;
            }
            min_clear = min_clear.min(clear);
        }
        CriticResult::Cost(clearance_cost(min_clear, margin))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::critics::testing::{cost, cycle, input, score};
    use crate::goal::GoalView;
    use crate::plan::RejectReason;
    use tagalong_core::{
        CellIndex, DistanceField, OccupancyGrid, OccupancyState, PursuitGoal, Twist,
    };

    const AHEAD: GoalView = GoalView::Aim {
        aim: Point2::new(2.0, 0.0),
        is_final: true,
    };

    /// A 5 m × 5 m free map centred on the origin with a wall along x = `wall_x`.
    fn field(wall_x: f64) -> DistanceField {
        let res = 0.05;
        let mut grid = OccupancyGrid::new(
            100,
            100,
            res,
            Pose2::new(-2.5, -2.5, 0.0),
            OccupancyState::Free,
        );
        let ix = ((wall_x + 2.5) / res).floor() as usize;
        for iy in 0..100 {
            grid.set(CellIndex { ix, iy }, OccupancyState::Occupied);
        }
        DistanceField::from_grid(&grid)
    }

    fn scored(field: Option<&DistanceField>, start: Pose2, twist: Twist) -> CriticResult {
        let goal = PursuitGoal::Hold;
        let input = input(start, &goal, &[], field, &[]);
        let mut critic = StaticMapClearance::new(StaticMapClearanceConfig::default());
        score(&mut critic, &input, &cycle(start, AHEAD), twist)
    }

    #[test]
    fn the_far_shortcut_is_a_lower_bound_at_or_above_its_threshold() {
        let f = field(1.0);
        let mut local = LocalField::default();
        local.copy_window(&f, Point2::ZERO, 2.4);
        let mut shortcuts = 0;
        for i in 0..4000 {
            let p = Point2::new(-2.3 + 0.00113 * f64::from(i), 0.0037 * f64::from(i % 101));
            let exact = local.distance_bound(p);
            for far in [0.0, 0.3, 0.77, 1.5] {
                match local.bound_unless_far(p, far) {
                    Some(Bound::Exact(v)) => assert_eq!(Some(v), exact),
                    Some(Bound::Far(v)) => {
                        shortcuts += 1;
                        assert!(v >= far && exact.unwrap() >= v, "{p:?} {far} {v} {exact:?}");
                    }
                    None => assert_eq!(exact, None),
                }
            }
        }
        assert!(shortcuts > 1000, "{shortcuts}");
    }

    #[test]
    fn the_pruned_pass_gives_score_clearances_verdict_bit_for_bit() {
        // Random walls and rooms, random starts (inside the padding, on walls, off the map)
        // and rollouts (arcs, and jittered pose lists with NaN and far-away poses): the
        // critic's verdict equals `score_clearance` over every pose's clearance.
        let mut raw = tagalong_core::test_rng::xorshift64(0xa54f_f53a_5f1d_36f1);
        let mut next = move || (raw() >> 11) as f64 / (1u64 << 53) as f64;
        let (mut rejects, mut costs, mut nonzero, mut refined) = (0, 0, 0, 0);
        for case in 0..60 {
            let res = 0.05;
            let mut grid = OccupancyGrid::new(
                100,
                100,
                res,
                Pose2::new(-2.5, -2.5, [0.0, 0.3][case % 2]),
                OccupancyState::Free,
            );
            for _ in 0..(2 + case % 5) {
                let (x0, y0) = ((next() * 100.0) as usize, (next() * 100.0) as usize);
                let (lx, ly) = (1 + (next() * 30.0) as usize, 1 + (next() * 4.0) as usize);
                let (lx, ly) = if case % 3 == 0 { (ly, lx) } else { (lx, ly) };
                for iy in y0..(y0 + ly).min(100) {
                    for ix in x0..(x0 + lx).min(100) {
                        grid.set(CellIndex { ix, iy }, OccupancyState::Occupied);
                    }
                }
            }
            let f = DistanceField::from_grid(&grid);
            let cfg = StaticMapClearanceConfig {
                margin_m: [0.3, 0.0, 0.8][case % 3],
                padding_m: [0.02, 0.0, 0.1][case % 3],
                ..StaticMapClearanceConfig::default()
            };
            let goal = PursuitGoal::Hold;
            for _ in 0..40 {
                let start = Pose2::new(
                    -2.0 + 4.0 * next(),
                    -2.0 + 4.0 * next(),
                    std::f64::consts::TAU * next(),
                );
                let input = input(start, &goal, &[], Some(&f), &[]);
                let cycle = cycle(start, AHEAD);
                let mut critic = StaticMapClearance::new(cfg);
                critic.prepare(&input, &cycle);
                let twist = Twist::new(-0.2 + 1.0 * next(), -1.5 + 3.0 * next());
                let mut poses = crate::critics::testing::arc(start, twist);
                if next() < 0.3 {
                    for p in poses.iter_mut() {
                        p.x += 0.3 * (next() - 0.5);
                        p.y += 0.3 * (next() - 0.5);
                    }
                    let k = (next() * poses.len() as f64) as usize;
                    poses[k] = if next() < 0.5 {
                        Pose2::new(f64::NAN, 0.0, 0.0)
                    } else {
                        Pose2::new(40.0, -3.0, 0.0)
                    };
                }
                let headings: Vec<(f64, f64)> = poses.iter().map(|p| p.theta.sin_cos()).collect();
                let rollout = Rollout {
                    twist,
                    poses: &poses,
                    headings: &headings,
                    dt: crate::critics::testing::DT,
                    cycle: &cycle,
                };
                let margin = cfg.margin_m.max(0.0);
                let far = margin.max(cfg.padding_m).max(0.0) + 1e-6;
                // Outside the padding, the bound alone, as before the exact distance; inside
                // it, the critic's own clearance.
                let want = score_clearance(&rollout, margin, cfg.padding_m, |pose| {
                    let c = critic.local.lookup(pose.translation())?;
                    if critic.refine {
                        return Some(critic.clearance(c));
                    }
                    let b = critic.local.bound_at(c, far + critic.footprint);
                    Some(b.value() - critic.footprint)
                });
                refined += usize::from(critic.refine);
                let got = critic.score(&rollout);
                match (got, want) {
                    (CriticResult::Cost(a), CriticResult::Cost(b)) => {
                        assert_eq!(a.to_bits(), b.to_bits(), "case {case}");
                        costs += 1;
                        nonzero += usize::from(a > 0.0);
                    }
                    (a, b) => {
                        assert_eq!(format!("{a:?}"), format!("{b:?}"), "case {case}");
                        rejects += 1;
                    }
                }
            }
        }
        assert!(
            rejects > 100 && costs > 100 && nonzero > 100 && refined > 50,
            "{rejects} {costs} {nonzero} {refined}"
        );
    }

    #[test]
    fn the_exact_distance_is_the_nearest_occupied_square_and_never_below_the_bound() {
        let mut raw = tagalong_core::test_rng::xorshift64(0x51d3_77a0_c4e1_9b25);
        let mut next = move || (raw() >> 11) as f64 / (1u64 << 53) as f64;
        let (mut found, mut window_edge) = (0, 0);
        for case in 0..24 {
            let res = 0.05;
            let mut grid = OccupancyGrid::new(
                60,
                60,
                res,
                Pose2::new(-1.5, -1.5, [0.0, 0.4][case % 2]),
                OccupancyState::Free,
            );
            let mut occupied = Vec::new();
            for _ in 0..(1 + case % 4) {
                let (x0, y0) = ((next() * 60.0) as usize, (next() * 60.0) as usize);
                for iy in y0..(y0 + 1 + (next() * 8.0) as usize).min(60) {
                    for ix in x0..(x0 + 1 + (next() * 8.0) as usize).min(60) {
                        grid.set(CellIndex { ix, iy }, OccupancyState::Occupied);
                        occupied.push((ix, iy));
                    }
                }
            }
            let f = DistanceField::from_grid(&grid);
            let mut local = LocalField::default();
            local.copy_window(&f, Point2::ZERO, 1.2);
            for _ in 0..200 {
                let p = Point2::new(-1.0 + 2.0 * next(), -1.0 + 2.0 * next());
                let Some(c) = local.lookup(p) else { continue };
                let Some(exact) = local.exact_distance(c) else {
                    window_edge += 1;
                    continue;
                };
                found += 1;
                // Brute force in the grid's frame: every occupied square.
                let q = grid.origin.inverse() * p;
                let brute = occupied
                    .iter()
                    .map(|&(ix, iy)| {
                        let (x0, y0) = (ix as f64 * res, iy as f64 * res);
                        let dx = (x0 - q.x).max(q.x - (x0 + res)).max(0.0);
                        let dy = (y0 - q.y).max(q.y - (y0 + res)).max(0.0);
                        dx.hypot(dy)
                    })
                    .fold(f64::INFINITY, f64::min);
                assert!((exact - brute).abs() < 1e-9, "{p:?}: {exact} vs {brute}");
                let bound = local.distance_bound(p).unwrap();
                assert!(bound <= exact + 1e-9, "{p:?}: bound {bound} > {exact}");
            }
        }
        assert!(found > 1000 && window_edge > 20, "{found} {window_edge}");
    }

    #[test]
    fn a_robot_inside_the_padding_can_always_drive_straight_away_from_the_wall() {
        // Wall squares from x = 1.0; the robot faces away from it (−x) with 0–2 cm of true
        // clearance, at every offset within a cell. Driving straight away raises the true
        // clearance with every pose, but the bound alone dips where a pose leaves its
        // cell's centre: that rule rejected the way out from some of these starts.
        let f = field(1.0);
        let wall_x = -2.5 + 70.0 * 0.05;
        let away = Twist::new(0.08, 0.0);
        let footprint = 0.45; // `testing::cycle`'s
        let mut bound_alone_rejects = 0;
        for i in 0..40 {
            let clearance = 0.0005 * f64::from(i);
            let start = Pose2::new(
                wall_x - footprint - clearance,
                0.011 * f64::from(i),
                std::f64::consts::PI,
            );
            let verdict = scored(Some(&f), start, away);
            assert!(
                matches!(verdict, CriticResult::Cost(_)),
                "{start:?}: {verdict:?}"
            );
            // The same rollout judged by the bound alone.
            let mut local = LocalField::default();
            local.copy_window(&f, start.translation(), 2.0);
            let rule = ContactRule::new(
                local
                    .distance_bound(start.translation())
                    .map(|b| b - footprint),
                StaticMapClearanceConfig::default().padding_m,
            );
            let poses = crate::critics::testing::arc(start, away);
            bound_alone_rejects += usize::from(poses.iter().any(|p| {
                let b = local.distance_bound(p.translation()).unwrap() - footprint;
                rule.reject(b, 0.1).is_some()
            }));
            // Into the wall stays rejected.
            let into = Pose2::new(start.x, start.y, 0.0);
            assert!(matches!(
                scored(Some(&f), into, away),
                CriticResult::Reject(RejectReason::Contact { .. })
            ));
        }
        assert!(bound_alone_rejects > 5, "{bound_alone_rejects}");
    }

    #[test]
    fn rejects_a_rollout_into_a_wall() {
        let f = field(1.0);
        assert!(matches!(
            scored(Some(&f), Pose2::IDENTITY, Twist::new(0.4, 0.0)),
            CriticResult::Reject(RejectReason::Contact { time_s, .. }) if time_s > 0.0
        ));
        // Turning in place where it stands is admissible.
        assert!(cost(scored(Some(&f), Pose2::IDENTITY, Twist::new(0.0, 1.0))) < 1.0);
    }

    #[test]
    fn cost_falls_with_clearance_and_is_zero_without_a_map() {
        let f = field(1.5);
        let along_the_wall = Twist::new(0.2, 0.0);
        let heading_y = |x: f64| Pose2::new(x, -1.0, std::f64::consts::FRAC_PI_2);
        // Parallel to the wall, about 0.17 m and 1 m of clearance.
        let near = cost(scored(Some(&f), heading_y(0.85), along_the_wall));
        let far = cost(scored(Some(&f), heading_y(0.0), along_the_wall));
        assert!(near > 0.2 && near < 1.0, "{near}");
        assert_eq!(far, 0.0, "beyond the margin walls cost nothing");
        assert_eq!(
            cost(scored(None, Pose2::IDENTITY, Twist::new(0.4, 0.0))),
            0.0
        );
    }

    #[test]
    fn the_clearance_bound_never_exceeds_the_distance_to_the_wall_cells() {
        // Wall cells along x = 1.0 m (cell 70 of 0.05 m from −2.5): their squares start at
        // x = 1.0. Anywhere in front of the wall the bound is below the true distance, and
        // at most a cell's diagonal below it.
        let f = field(1.0);
        let mut local = LocalField::default();
        local.copy_window(&f, Point2::ZERO, 2.4);
        let wall_x = -2.5 + 70.0 * 0.05;
        for i in 0..400 {
            let x = -1.0 + 1.99 * f64::from(i) / 400.0;
            let y = 0.013 * f64::from(i % 37);
            let p = Point2::new(x, y);
            let truth = wall_x - x;
            let bound = local.distance_bound(p).unwrap();
            assert!(
                bound <= truth + 1e-9,
                "at {p:?}: bound {bound} > truth {truth}"
            );
            assert!(
                bound >= truth - 0.05 * std::f64::consts::SQRT_2 - 1e-9,
                "{p:?}"
            );
        }
    }

    #[test]
    fn poses_outside_the_map_carry_no_information() {
        let f = field(1.0);
        // 10 m off the map: nothing known, nothing rejected.
        let start = Pose2::new(10.0, 10.0, 0.0);
        assert_eq!(cost(scored(Some(&f), start, Twist::new(0.4, 0.0))), 0.0);
    }
}
