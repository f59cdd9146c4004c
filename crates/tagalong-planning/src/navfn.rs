//! A navigation function on a small local grid: the obstacle-aware path cost from every cell
//! to the aim point (Dijkstra over 8-connected cells). DWA scoring only the straight-line
//! distance stalls in front of an obstacle between the robot and its goal; scoring progress
//! along a navigation function instead is the global dynamic window of Brock & Khatib (1999)
//! and plays the role of Nav2 DWB's path-distance critics without a global planner.
//!
//! Cells near obstacles are not removed but made expensive, so every cell keeps a finite cost
//! and a robot standing close to something can still measure progress away from it.

use serde::Serialize;
use std::cmp::Reverse;
use std::collections::BinaryHeap;
use tagalong_core::{floor_exact, DistanceField, Point2};

/// Parameters of the local navigation function.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NavParams {
    /// Cell size, m.
    pub resolution: f64,
    /// Free space kept around the robot and the aim, m.
    pub margin: f64,
    /// Largest side of the grid, m (farther aims are pulled in along the line to them).
    pub max_side: f64,
    /// Cells closer than this to an obstacle are "inside" it, m (the footprint radius).
    pub inflate: f64,
    /// Band beyond `inflate` over which the step cost falls back to 1, m.
    pub band: f64,
    /// Within this distance of the aim every cell more than a cell from an obstacle steps at
    /// cost 1, m (0 = none). For a followed person: they stand in free space, often nearer a wall
    /// than the robot's footprint, and the path's last stretch to them — which the robot never
    /// drives, keeping its standoff — must cost its length, not the inflation's, or the path
    /// cost is no distance to them.
    pub aim_relief: f64,
    /// The path cost is wanted only within this distance of `start` (a planner's rollouts
    /// reach no farther), m: [`NavField::cost_at`] anywhere in the square of that half-side
    /// around `start`, and [`NavField::descent`] there, read only cells that the search
    /// settles before it stops; it stops as soon as they are all settled, their costs bit for
    /// bit those of the search run to its end (the same search, cut short). Elsewhere
    /// `cost_at` answers `None` where a cell's cost is not final. `f64::INFINITY`: the
    /// whole grid.
    pub exact_within: f64,
    /// The most a step through a cell made expensive only by people may cost (a factor of
    /// its length, like the walls' 50 inside their inflation): their discs, and the scan
    /// points within their radius + [`PERSON_POINTS_M`] of one (their legs and bodies).
    /// People walk on, so a path through one costs at most this and a long detour round a
    /// person standing in an aisle never looks cheaper than waiting behind them. At or above
    /// [`INSIDE_FACTOR`] people count as walls.
    pub people_factor: f64,
}

/// Scan points within a person's radius plus this of their centre are theirs, m.
pub const PERSON_POINTS_M: f64 = 0.2;

/// Step-cost factor inside an inflated obstacle.
pub const INSIDE_FACTOR: f64 = 50.0;
/// Extra step-cost factor at the inner edge of the band (falls linearly to 0).
const BAND_FACTOR: f64 = 3.0;

/// The local navigation function, rebuilt each cycle into reused buffers.
#[derive(Debug, Clone, Default, Serialize)]
pub struct NavField {
    /// Map-frame position of the corner of cell (0, 0).
    corner: Point2,
    resolution: f64,
    nx: usize,
    ny: usize,
    /// Distance to the nearest obstacle per cell, m (capped at inflate + band).
    #[serde(skip)]
    clearance: Vec<f64>,
    /// Distance to the nearest person (their disc or scan points) per cell, m, when people
    /// are softer than walls (`NavParams::people_factor`); else empty and people are in
    /// `clearance`.
    #[serde(skip)]
    people_clearance: Vec<f64>,
    /// The step-cost factor per cell, from its clearance (a Dijkstra step costs the mean of
    /// its two cells' factors).
    #[serde(skip)]
    step_factor: Vec<f64>,
    /// Path cost to the aim per cell, m-equivalent.
    cost: Vec<f64>,
    /// The aim actually used (inside the grid).
    aim: Point2,
    /// Every cell costing at most this is final (the search stopped after settling a cell
    /// of this cost; `f64::INFINITY` when it ran to its end).
    #[serde(skip)]
    settled_to: f64,
    valid: bool,
    #[serde(skip)]
    heap: BinaryHeap<Reverse<(u64, usize)>>,
    /// The cell centres' map-frame x per column and y per row.
    #[serde(skip)]
    centres_x: Vec<f64>,
    #[serde(skip)]
    centres_y: Vec<f64>,
    /// The static map's cell column under each column's centre (`None`: off that map).
    #[serde(skip)]
    field_cols: Vec<Option<usize>>,
}

impl NavField {
    /// Whether the last rebuild produced a field.
    pub fn is_valid(&self) -> bool {
        self.valid
    }

    /// The aim the field leads to (map frame).
    pub fn aim(&self) -> Point2 {
        self.aim
    }

    /// Rebuild around `start` and `aim` from scan points, people (centre, radius) and the
    /// static map.
    pub fn rebuild(
        &mut self,
        params: &NavParams,
        start: Point2,
        aim: Point2,
        obstacles: &[Point2],
        people: &[(Point2, f64)],
        static_map: Option<&DistanceField>,
    ) {
        self.valid = false;
        let res = params.resolution;
        if !(start.is_finite() && aim.is_finite() && res > 0.0) {
            return;
        }
        // Pull a far aim in so that the grid stays bounded.
        let reach = (params.max_side - 2.0 * params.margin).max(res);
        let mut aim_in = aim;
        if (aim - start).norm() > reach {
            aim_in = start + (aim - start) * (reach / (aim - start).norm());
        }
        self.aim = aim_in;
        let lo = Point2::new(start.x.min(aim_in.x), start.y.min(aim_in.y))
            - Point2::new(params.margin, params.margin);
        let hi = Point2::new(start.x.max(aim_in.x), start.y.max(aim_in.y))
            + Point2::new(params.margin, params.margin);
        self.corner = lo;
        self.resolution = res;
        self.nx = (((hi.x - lo.x) / res).ceil() as usize).max(1);
        self.ny = (((hi.y - lo.y) / res).ceil() as usize).max(1);
        // Degenerate parameters must not allocate the world.
        let n = match self.nx.checked_mul(self.ny) {
            Some(n) if n <= 1 << 20 => n,
            _ => return,
        };
        let cap = params.inflate + params.band;
        let r_cells = (cap / res).ceil() as isize;
        let (nx, ny) = (self.nx, self.ny);
        let centre = |ix: isize, iy: isize| {
            Point2::new(
                lo.x + (ix as f64 + 0.5) * res,
                lo.y + (iy as f64 + 0.5) * res,
            )
        };
        // The cells a disc of `radius` around `c` can affect within `cap`, if any (this also
        // keeps the cell arithmetic in range for far-away hostile points).
        let cells_near = |c: Point2, radius: f64| {
            let reach = cap + radius;
            let outside = !(c.is_finite() && radius.is_finite())
                || c.x < lo.x - reach
                || c.x > hi.x + reach
                || c.y < lo.y - reach
                || c.y > hi.y + reach;
            (!outside).then(|| {
                let cx = floor_exact((c.x - lo.x) / res) as isize;
                let cy = floor_exact((c.y - lo.y) / res) as isize;
                let rr = r_cells + (radius / res).ceil() as isize;
                let xs = (cx - rr).max(0)..=(cx + rr).min(nx as isize - 1);
                let ys = (cy - rr).max(0)..=(cy + rr).min(ny as isize - 1);
                (xs, ys)
            })
        };
        // Scan points: squared distances first (no square roots in the inner loop), from the
        // cell centres' coordinates computed once per column and row (`centre`'s terms).
        self.centres_x.clear();
        self.centres_x
            .extend((0..nx).map(|ix| lo.x + (ix as f64 + 0.5) * res));
        self.centres_y.clear();
        self.centres_y
            .extend((0..ny).map(|iy| lo.y + (iy as f64 + 0.5) * res));
        let soft_people = params.people_factor < INSIDE_FACTOR;
        self.clearance.clear();
        self.clearance.resize(n, cap * cap);
        self.people_clearance.clear();
        if soft_people {
            self.people_clearance.resize(n, cap * cap);
        }
        let is_persons = |p: Point2| {
            people.iter().any(|&(c, r)| {
                let reach = r.clamp(0.0, 2.0) + PERSON_POINTS_M;
                (p - c).norm_squared() <= reach * reach
            })
        };
        for &p in obstacles {
            let Some((xs, ys)) = cells_near(p, 0.0) else {
                continue;
            };
            if xs.is_empty() {
                continue;
            }
            let field = if soft_people && is_persons(p) {
                &mut self.people_clearance
            } else {
                &mut self.clearance
            };
            let (x0, x1) = (*xs.start() as usize, *xs.end() as usize);
            for iy in ys {
                let iy = iy as usize;
                let dy = self.centres_y[iy] - p.y;
                let dy2 = dy * dy;
                let row = &mut field[iy * nx + x0..=iy * nx + x1];
                for (slot, &cx) in row.iter_mut().zip(&self.centres_x[x0..=x1]) {
                    // `(centre - p).norm_squared()`: dx² + dy², the same terms.
                    let dx = cx - p.x;
                    *slot = slot.min(dx * dx + dy2);
                }
            }
        }
        for c in self.clearance.iter_mut().chain(&mut self.people_clearance) {
            *c = c.sqrt();
        }
        // People: discs of their body radius.
        for &(c, radius) in people {
            let radius = radius.clamp(0.0, 2.0);
            let Some((xs, ys)) = cells_near(c, radius) else {
                continue;
            };
            let field = if soft_people {
                &mut self.people_clearance
            } else {
                &mut self.clearance
            };
            for iy in ys {
                for ix in xs.clone() {
                    let slot = &mut field[iy as usize * nx + ix as usize];
                    *slot = slot.min((centre(ix, iy).distance(c) - radius).max(0.0));
                }
            }
        }
        if let Some(field) = static_map {
            if field.origin.theta == 0.0 && field.distances.len() == field.width * field.height {
                // `field.distance_at(centre(ix, iy))` for an unrotated field: its cell column
                // depends on the centre's x alone and its row on y alone, so each is found
                // once per column and row (`centre`'s coordinates are `centres_x` /
                // `centres_y`, the same terms).
                self.field_cols.clear();
                self.field_cols
                    .extend(self.centres_x.iter().map(|&x| field.column_of(x)));
                for iy in 0..ny {
                    let Some(row) = field.row_of(self.centres_y[iy]) else {
                        continue;
                    };
                    let distances = &field.distances[row * field.width..(row + 1) * field.width];
                    let slots = &mut self.clearance[iy * nx..(iy + 1) * nx];
                    for (slot, col) in slots.iter_mut().zip(&self.field_cols) {
                        if let Some(c) = *col {
                            *slot = slot.min(distances[c] as f64);
                        }
                    }
                }
            } else {
                for iy in 0..ny {
                    for ix in 0..nx {
                        if let Some(d) = field.distance_at(centre(ix as isize, iy as isize)) {
                            let slot = &mut self.clearance[iy * nx + ix];
                            *slot = slot.min(d);
                        }
                    }
                }
            }
        }
        // Dijkstra from the aim.
        self.cost.clear();
        self.cost.resize(n, f64::INFINITY);
        self.heap.clear();
        let Some(goal) = self.cell_of(aim_in) else {
            return;
        };
        self.cost[goal] = 0.0;
        self.heap.push(Reverse((0f64.to_bits(), goal)));
        self.settled_to = f64::INFINITY;
        // The cells `cost_at` and `descent` read for points within `exact_within` of the
        // start (`descent` steps a cell further), with a cell to spare for rounding: once
        // all are settled the rest of the search changes none of them.
        let wanted = (params.exact_within + res).max(0.0);
        let needed = wanted.is_finite().then(|| {
            let span = |s: f64, c: f64, n: usize| {
                let lo = floor_exact((s - wanted - c) / res - 0.5) - 1.0;
                let hi = floor_exact((s + wanted - c) / res - 0.5) + 2.0;
                let last = (n - 1) as f64;
                (lo.clamp(0.0, last) as usize, hi.clamp(0.0, last) as usize)
            };
            (span(start.x, lo.x, nx), span(start.y, lo.y, ny))
        });
        let mut unsettled = needed.map_or(usize::MAX, |((x0, x1), (y0, y1))| {
            (x1 - x0 + 1) * (y1 - y0 + 1)
        });
        let factor = |clear: f64| step_factor(clear, params);
        // Once per cell rather than twice per relaxed edge (the same values).
        self.step_factor.clear();
        self.step_factor
            .extend(self.clearance.iter().map(|&c| factor(c)));
        if soft_people {
            let most = params.people_factor.max(1.0);
            for (f, &c) in self.step_factor.iter_mut().zip(&self.people_clearance) {
                *f = f.max(factor(c).min(most));
            }
        }
        if params.aim_relief > 0.0 {
            // Off an obstacle: farther than a cell from it (a line of scan points a cell apart
            // stays closed to 8-connected steps).
            let off = res;
            let r = params.aim_relief.min(params.max_side);
            let r_cells = (r / res).ceil() as isize;
            let (gx, gy) = ((goal % nx) as isize, (goal / nx) as isize);
            for iy in (gy - r_cells).max(0)..=(gy + r_cells).min(ny as isize - 1) {
                for ix in (gx - r_cells).max(0)..=(gx + r_cells).min(nx as isize - 1) {
                    let i = iy as usize * nx + ix as usize;
                    if centre(ix, iy).distance(aim_in) <= r && self.clearance[i] > off {
                        self.step_factor[i] = 1.0;
                    }
                }
            }
        }
        const STEPS: [(isize, isize, f64); 8] = [
            (1, 0, 1.0),
            (-1, 0, 1.0),
            (0, 1, 1.0),
            (0, -1, 1.0),
            (1, 1, std::f64::consts::SQRT_2),
            (1, -1, std::f64::consts::SQRT_2),
            (-1, 1, std::f64::consts::SQRT_2),
            (-1, -1, std::f64::consts::SQRT_2),
        ];
        // `len * res` per step, the same product as before (`len * res * f` associates left).
        let step_len = STEPS.map(|(_, _, len)| len * res);
        while let Some(Reverse((bits, i))) = self.heap.pop() {
            let c = f64::from_bits(bits);
            if c > self.cost[i] {
                continue;
            }
            let (ix, iy) = ((i % self.nx) as isize, (i / self.nx) as isize);
            if let Some(((x0, x1), (y0, y1))) = needed {
                let (ux, uy) = (ix as usize, iy as usize);
                if (x0..=x1).contains(&ux) && (y0..=y1).contains(&uy) {
                    unsettled -= 1;
                    if unsettled == 0 {
                        self.settled_to = c;
                        break;
                    }
                }
            }
            // Away from the border every neighbour exists: no per-step bounds tests.
            let interior = ix > 0 && iy > 0 && ix + 1 < nx as isize && iy + 1 < ny as isize;
            for (&(dx, dy, _), &step) in STEPS.iter().zip(&step_len) {
                let (jx, jy) = (ix + dx, iy + dy);
                if !interior && (jx < 0 || jy < 0 || jx >= nx as isize || jy >= ny as isize) {
                    continue;
                }
                let j = jy as usize * nx + jx as usize;
                let f = 0.5 * (self.step_factor[i] + self.step_factor[j]);
                let nc = c + step * f;
                if nc < self.cost[j] {
                    self.cost[j] = nc;
                    self.heap.push(Reverse((nc.to_bits(), j)));
                }
            }
        }
        self.valid = true;
    }

    fn cell_of(&self, p: Point2) -> Option<usize> {
        let fx = floor_exact((p.x - self.corner.x) / self.resolution);
        let fy = floor_exact((p.y - self.corner.y) / self.resolution);
        if !(fx.is_finite() && fy.is_finite()) || fx < 0.0 || fy < 0.0 {
            return None;
        }
        let (ix, iy) = (fx as usize, fy as usize);
        (ix < self.nx && iy < self.ny).then_some(iy * self.nx + ix)
    }

    /// Path cost from `p` to the aim (bilinear between cell centres), m-equivalent. `None`
    /// outside the grid or without a field.
    pub fn cost_at(&self, p: Point2) -> Option<f64> {
        if !self.valid || !p.is_finite() {
            return None;
        }
        let gx = (p.x - self.corner.x) / self.resolution - 0.5;
        let gy = (p.y - self.corner.y) / self.resolution - 0.5;
        if gx < -0.5 || gy < -0.5 || gx > self.nx as f64 - 0.5 || gy > self.ny as f64 - 0.5 {
            return None;
        }
        let x0 = floor_exact(gx).clamp(0.0, (self.nx - 1) as f64);
        let y0 = floor_exact(gy).clamp(0.0, (self.ny - 1) as f64);
        let (ix0, iy0) = (x0 as usize, y0 as usize);
        let (ix1, iy1) = ((ix0 + 1).min(self.nx - 1), (iy0 + 1).min(self.ny - 1));
        let (fx, fy) = ((gx - x0).clamp(0.0, 1.0), (gy - y0).clamp(0.0, 1.0));
        let c = |ix: usize, iy: usize| self.cost[iy * self.nx + ix];
        let [c00, c10, c01, c11] = [c(ix0, iy0), c(ix1, iy0), c(ix0, iy1), c(ix1, iy1)];
        if [c00, c10, c01, c11].iter().any(|&k| k > self.settled_to) {
            return None;
        }
        let v = (1.0 - fy) * ((1.0 - fx) * c00 + fx * c10) + fy * ((1.0 - fx) * c01 + fx * c11);
        v.is_finite().then_some(v)
    }

    /// Direction of steepest descent of the path cost at `p` (unit vector), if defined.
    pub fn descent(&self, p: Point2) -> Option<Point2> {
        let h = self.resolution;
        let dx = self.cost_at(p + Point2::new(h, 0.0))? - self.cost_at(p - Point2::new(h, 0.0))?;
        let dy = self.cost_at(p + Point2::new(0.0, h))? - self.cost_at(p - Point2::new(0.0, h))?;
        Point2::new(-dx, -dy).normalized()
    }
}

/// The cost factor of a step through a cell with clearance `clear` (m): inside the inflation
/// radius, the band above it, free space.
fn step_factor(clear: f64, params: &NavParams) -> f64 {
    if clear < params.inflate {
        INSIDE_FACTOR
    } else if params.band > 0.0 {
        1.0 + BAND_FACTOR * (1.0 - (clear - params.inflate) / params.band).clamp(0.0, 1.0)
    } else {
        1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> NavParams {
        NavParams {
            resolution: 0.1,
            margin: 1.5,
            max_side: 12.0,
            inflate: 0.45,
            band: 0.3,
            aim_relief: 0.0,
            exact_within: f64::INFINITY,
            people_factor: INSIDE_FACTOR,
        }
    }

    /// The Dijkstra of the first version (factors per edge, bounds tests on every step) over
    /// the field's own clearance: the reference for the costs, bit for bit.
    fn reference_costs(f: &NavField, p: &NavParams) -> Vec<f64> {
        let factor = |clear: f64| step_factor(clear, p);
        let (nx, ny, res) = (f.nx, f.ny, f.resolution);
        let mut cost = vec![f64::INFINITY; nx * ny];
        let mut heap = BinaryHeap::new();
        let goal = f.cell_of(f.aim).unwrap();
        cost[goal] = 0.0;
        heap.push(Reverse((0f64.to_bits(), goal)));
        let s2 = std::f64::consts::SQRT_2;
        let steps = [(1, 0, 1.0), (-1, 0, 1.0), (0, 1, 1.0), (0, -1, 1.0)]
            .into_iter()
            .chain([(1, 1, s2), (1, -1, s2), (-1, 1, s2), (-1, -1, s2)]);
        let steps: Vec<(isize, isize, f64)> = steps.collect();
        while let Some(Reverse((bits, i))) = heap.pop() {
            let c = f64::from_bits(bits);
            if c > cost[i] {
                continue;
            }
            let (ix, iy) = ((i % nx) as isize, (i / nx) as isize);
            for &(dx, dy, len) in &steps {
                let (jx, jy) = (ix + dx, iy + dy);
                if jx < 0 || jy < 0 || jx >= nx as isize || jy >= ny as isize {
                    continue;
                }
                let j = jy as usize * nx + jx as usize;
                let fac = 0.5 * (factor(f.clearance[i]) + factor(f.clearance[j]));
                let nc = c + len * res * fac;
                if nc < cost[j] {
                    cost[j] = nc;
                    heap.push(Reverse((nc.to_bits(), j)));
                }
            }
        }
        cost
    }

    /// splitmix64 from `seed`: uniform draws in [lo, hi) (the crate has no rand dependency).
    fn uniform_draws(seed: u64) -> impl FnMut(f64, f64) -> f64 {
        let mut state = seed;
        move |lo, hi| {
            state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            z ^= z >> 31;
            lo + (hi - lo) * ((z >> 11) as f64 / (1u64 << 53) as f64)
        }
    }

    #[test]
    fn costs_equal_the_first_versions_dijkstra_bit_for_bit() {
        let mut uniform = uniform_draws(5);
        for case in 0..40 {
            let mut p = params();
            p.band = [0.0, 0.3, 0.5][case % 3];
            let aim = Point2::new(uniform(-6.0, 6.0), uniform(-6.0, 6.0));
            let n_obstacles = uniform(0.0, 300.0) as usize;
            let obstacles: Vec<Point2> = (0..n_obstacles)
                .map(|_| Point2::new(uniform(-7.0, 7.0), uniform(-7.0, 7.0)))
                .collect();
            let n_people = uniform(0.0, 6.0) as usize;
            let people: Vec<(Point2, f64)> = (0..n_people)
                .map(|_| (Point2::new(uniform(-5.0, 5.0), uniform(-5.0, 5.0)), 0.25))
                .collect();
            let mut f = NavField::default();
            f.rebuild(&p, Point2::ZERO, aim, &obstacles, &people, None);
            assert!(f.is_valid());
            let want = reference_costs(&f, &p);
            let same = f
                .cost
                .iter()
                .zip(&want)
                .all(|(a, b)| a.to_bits() == b.to_bits());
            assert!(same && f.cost.len() == want.len(), "case {case}");
        }
    }

    #[test]
    fn a_search_cut_short_answers_near_the_start_bit_for_bit() {
        let mut uniform = uniform_draws(11);
        let (mut cut_short, mut answered_outside) = (0, 0);
        for case in 0..60 {
            let mut p = params();
            p.aim_relief = [0.0, 0.0, 1.2][case % 3];
            // Rollout reach of 0 (standing), of a slow and of a fast window.
            let within = [0.0, 0.3, 0.68, 1.1][case % 4];
            let start = Point2::new(uniform(-2.0, 2.0), uniform(-2.0, 2.0));
            let aim = Point2::new(uniform(-9.0, 9.0), uniform(-9.0, 9.0));
            let obstacles: Vec<Point2> = (0..uniform(0.0, 400.0) as usize)
                .map(|_| Point2::new(uniform(-9.0, 9.0), uniform(-9.0, 9.0)))
                .collect();
            let people: Vec<(Point2, f64)> = (0..uniform(0.0, 6.0) as usize)
                .map(|_| (Point2::new(uniform(-5.0, 5.0), uniform(-5.0, 5.0)), 0.25))
                .collect();
            let mut whole = NavField::default();
            whole.rebuild(&p, start, aim, &obstacles, &people, None);
            let mut near = NavField::default();
            let short = NavParams {
                exact_within: within,
                ..p
            };
            near.rebuild(&short, start, aim, &obstacles, &people, None);
            assert!(whole.is_valid() && near.is_valid(), "case {case}");
            cut_short += usize::from(near.settled_to.is_finite());
            let bits = |v: Option<f64>| v.map(f64::to_bits);
            let dir_bits = |v: Option<Point2>| v.map(|d| (d.x.to_bits(), d.y.to_bits()));
            for q in 0..200 {
                // Inside the square (its edges and corners among them), then anywhere.
                let edge = |u: f64| if q % 5 == 0 { u.signum() * within } else { u };
                let p_in = start
                    + Point2::new(
                        edge(uniform(-within, within)),
                        edge(uniform(-within, within)),
                    );
                assert_eq!(
                    bits(near.cost_at(p_in)),
                    bits(whole.cost_at(p_in)),
                    "case {case}"
                );
                assert_eq!(dir_bits(near.descent(p_in)), dir_bits(whole.descent(p_in)));
                let p_any = Point2::new(uniform(-10.0, 10.0), uniform(-10.0, 10.0));
                if let Some(c) = near.cost_at(p_any) {
                    assert_eq!(Some(c.to_bits()), bits(whole.cost_at(p_any)));
                    answered_outside += 1;
                }
            }
        }
        // The cut is taken in most cases, and beyond the square the field still answers
        // where it knows.
        assert!(cut_short >= 40, "{cut_short}");
        assert!(answered_outside > 1000, "{answered_outside}");
    }

    /// The squared clearance of the scan points as first written (each cell centre from
    /// its indices, a square of cells around each point): the reference, bit for bit.
    fn reference_point_clearance(
        f: &NavField,
        p: &NavParams,
        start: Point2,
        obstacles: &[Point2],
    ) -> Vec<f64> {
        let (nx, ny, res, lo) = (f.nx, f.ny, f.resolution, f.corner);
        let hi = Point2::new(start.x.max(f.aim.x), start.y.max(f.aim.y))
            + Point2::new(p.margin, p.margin);
        let cap = p.inflate + p.band;
        let r_cells = (cap / res).ceil() as isize;
        let centre = |ix: isize, iy: isize| {
            Point2::new(
                lo.x + (ix as f64 + 0.5) * res,
                lo.y + (iy as f64 + 0.5) * res,
            )
        };
        let mut out = vec![cap * cap; nx * ny];
        for &q in obstacles {
            if !q.is_finite()
                || q.x < lo.x - cap
                || q.x > hi.x + cap
                || q.y < lo.y - cap
                || q.y > hi.y + cap
            {
                continue;
            }
            let cx = ((q.x - lo.x) / res).floor() as isize;
            let cy = ((q.y - lo.y) / res).floor() as isize;
            for iy in (cy - r_cells).max(0)..=(cy + r_cells).min(ny as isize - 1) {
                for ix in (cx - r_cells).max(0)..=(cx + r_cells).min(nx as isize - 1) {
                    let slot = &mut out[iy as usize * nx + ix as usize];
                    *slot = slot.min((centre(ix, iy) - q).norm_squared());
                }
            }
        }
        out
    }

    /// The static map's part of the clearance is `distance_at` of each cell centre, bit for
    /// bit: maps of other resolutions, offset so that the local grid runs off them on some
    /// sides, and rotated (the general path).
    #[test]
    fn the_static_maps_clearance_is_distance_at_each_centre_bit_for_bit() {
        use tagalong_core::{CellIndex, OccupancyGrid, OccupancyState, Pose2};
        let mut next = tagalong_core::test_rng::xorshift_below(91);
        let mut uniform =
            |lo: f64, hi: f64| lo + (hi - lo) * (next(1 << 30) as f64 / (1u64 << 30) as f64);
        for case in 0..48 {
            let mut p = params();
            p.resolution = [0.1, 0.05, 0.13][case % 3];
            let res = [0.05, 0.1, 0.07, 0.025][case % 4];
            let theta = if case % 6 == 5 { 0.3 } else { 0.0 };
            let origin = Pose2::new(uniform(-9.0, -2.0), uniform(-9.0, -2.0), theta);
            let (w, h) = (uniform(40.0, 300.0) as usize, uniform(40.0, 300.0) as usize);
            let mut g = OccupancyGrid::new(w, h, res, origin, OccupancyState::Free);
            for _ in 0..(w * h / 40) {
                let c = CellIndex {
                    ix: uniform(0.0, w as f64) as usize,
                    iy: uniform(0.0, h as f64) as usize,
                };
                g.set(c, OccupancyState::Occupied);
            }
            let field = g.distance_field();
            let start = Point2::new(uniform(-3.0, 3.0), uniform(-3.0, 3.0));
            let aim = Point2::new(uniform(-6.0, 6.0), uniform(-6.0, 6.0));
            let obstacles: Vec<Point2> = (0..uniform(0.0, 100.0) as usize)
                .map(|_| Point2::new(uniform(-9.0, 9.0), uniform(-9.0, 9.0)))
                .collect();
            let mut without = NavField::default();
            without.rebuild(&p, start, aim, &obstacles, &[], None);
            let mut with = NavField::default();
            with.rebuild(&p, start, aim, &obstacles, &[], Some(&field));
            assert_eq!(with.clearance.len(), without.clearance.len());
            let (nx, lo) = (without.nx, without.corner);
            for (i, (&a, &b)) in with.clearance.iter().zip(&without.clearance).enumerate() {
                let (ix, iy) = (i % nx, i / nx);
                let centre = Point2::new(
                    lo.x + (ix as f64 + 0.5) * p.resolution,
                    lo.y + (iy as f64 + 0.5) * p.resolution,
                );
                let want = match field.distance_at(centre) {
                    Some(d) => b.min(d),
                    None => b,
                };
                assert_eq!(a.to_bits(), want.to_bits(), "case {case} cell {i}");
            }
        }
    }

    #[test]
    fn the_scan_points_clearance_is_the_first_versions_bit_for_bit() {
        let mut next = tagalong_core::test_rng::xorshift_below(77);
        let mut uniform =
            |lo: f64, hi: f64| lo + (hi - lo) * (next(1 << 30) as f64 / (1u64 << 30) as f64);
        for case in 0..60 {
            let mut p = params();
            p.resolution = [0.1, 0.05, 0.13][case % 3];
            p.band = [0.0, 0.3, 0.5][case % 3];
            let start = Point2::new(uniform(-3.0, 3.0), uniform(-3.0, 3.0));
            let aim = Point2::new(uniform(-6.0, 6.0), uniform(-6.0, 6.0));
            let mut obstacles: Vec<Point2> = (0..uniform(0.0, 400.0) as usize)
                .map(|_| Point2::new(uniform(-9.0, 9.0), uniform(-9.0, 9.0)))
                .collect();
            obstacles.extend([
                Point2::new(f64::NAN, 0.0),
                Point2::new(f64::INFINITY, 1.0),
                Point2::new(1e300, -1e300),
            ]);
            let mut f = NavField::default();
            // No people, no static map: the clearance is the scan points' alone.
            f.rebuild(&p, start, aim, &obstacles, &[], None);
            assert!(f.is_valid());
            let want: Vec<u64> = reference_point_clearance(&f, &p, start, &obstacles)
                .into_iter()
                .map(|d2| d2.sqrt().to_bits())
                .collect();
            let got: Vec<u64> = f.clearance.iter().map(|d| d.to_bits()).collect();
            assert!(got == want, "case {case}");
        }
    }

    #[test]
    fn free_space_cost_is_close_to_euclidean() {
        let mut f = NavField::default();
        f.rebuild(
            &params(),
            Point2::ZERO,
            Point2::new(3.0, 1.0),
            &[],
            &[],
            None,
        );
        let c = f.cost_at(Point2::ZERO).unwrap();
        let e = Point2::new(3.0, 1.0).norm();
        // 8-connected grids overestimate by at most ~8 %.
        assert!(c >= e - 0.15 && c <= e * 1.09 + 0.15, "{c} vs {e}");
        let d = f.descent(Point2::ZERO).unwrap();
        assert!(d.dot(Point2::new(3.0, 1.0).normalized().unwrap()) > 0.9);
    }

    /// Two parallel aisles, 2.2 m wide, joined only at openings 2 m behind the robot and 2 m
    /// beyond the aim: a person standing in the robot's aisle between it and the aim. As a
    /// wall (factor 50) they send the path round through the other aisle (≈ 16 m); softer,
    /// the path waits behind them (through them at ≈ 4 m plus their zone's cost), and the
    /// step aside that a wide aisle would allow is still preferred to walking into them.
    #[test]
    fn a_soft_person_is_waited_behind_rather_than_walked_round_the_block() {
        let mut points = Vec::new();
        for i in 0..=130 {
            let x = -4.0 + 0.1 * i as f64;
            points.push(Point2::new(x, -1.1));
            points.push(Point2::new(x, 3.3));
            // The wall between the aisles, open over x ∈ [-2.5, -1.5] and [5.5, 6.5].
            if !(-2.5..=-1.5).contains(&x) && !(5.5..=6.5).contains(&x) {
                points.push(Point2::new(x, 1.1));
            }
        }
        let person = (Point2::new(2.0, 0.0), 0.25);
        // The person's own scan points (their body's arc facing the robot).
        points.extend((0..5).map(|k| {
            let a = std::f64::consts::PI * (0.75 + 0.125 * k as f64);
            person.0 + Point2::new(a.cos(), a.sin()) * 0.25
        }));
        let (start, aim) = (Point2::new(0.0, 0.0), Point2::new(4.0, 0.0));
        let field = |people_factor: f64| {
            let p = NavParams {
                margin: 3.5,
                people_factor,
                ..params()
            };
            let mut f = NavField::default();
            f.rebuild(&p, start, aim, &points, &[person], None);
            assert!(f.is_valid());
            f
        };
        let (wall, soft) = (field(INSIDE_FACTOR), field(4.0));
        let (round, behind) = (wall.cost_at(start).unwrap(), soft.cost_at(start).unwrap());
        assert!(
            round > 12.0,
            "as a wall the path goes round the block: {round}"
        );
        assert!(behind < 10.0 && behind > 4.0 + 0.5, "soft: {behind}");
        // Down the aisle toward the person, not back toward the opening behind.
        assert!(
            soft.descent(start).unwrap().x > 0.9,
            "{:?}",
            soft.descent(start)
        );
        assert!(
            wall.descent(start).unwrap().x < 0.0,
            "{:?}",
            wall.descent(start)
        );
        // With no wall at their side, stepping round a soft person still beats walking
        // into them (`a_person_in_the_way_makes_the_detour_the_cheaper_way`, softer).
        let mut f = NavField::default();
        let p = NavParams {
            people_factor: 4.0,
            ..params()
        };
        f.rebuild(
            &p,
            start,
            Point2::new(3.5, 0.0),
            &[],
            &[(Point2::new(1.5, 0.0), 0.25)],
            None,
        );
        let aside = f.cost_at(Point2::new(0.5, 1.1)).unwrap();
        let into = f.cost_at(Point2::new(0.9, 0.0)).unwrap();
        assert!(into > aside, "aside {aside} into {into}");
    }

    #[test]
    fn a_person_in_the_way_makes_the_detour_the_cheaper_way() {
        let mut f = NavField::default();
        let people = [(Point2::new(1.5, 0.0), 0.25)];
        f.rebuild(
            &params(),
            Point2::new(0.0, 0.0),
            Point2::new(3.5, 0.0),
            &[],
            &people,
            None,
        );
        let behind = f.cost_at(Point2::new(0.0, 0.0)).unwrap();
        assert!(behind > 3.5 + 0.2, "the straight line is blocked: {behind}");
        // Stepping aside is progress, stepping toward the person is not.
        let aside = f.cost_at(Point2::new(0.5, 1.1)).unwrap();
        let into = f.cost_at(Point2::new(0.9, 0.0)).unwrap();
        assert!(aside < behind && into > aside, "aside {aside} into {into}");
    }

    #[test]
    fn the_aim_relief_makes_the_cost_to_a_person_by_a_wall_their_distance() {
        // A wall along y = 0 (scan points); the aim, a person, stands 0.3 m from it — inside
        // the 0.45 m inflation. The robot is 3 m along the wall, 1 m out.
        let wall: Vec<Point2> = (0..=80)
            .map(|i| Point2::new(-2.0 + 0.1 * i as f64, 0.0))
            .collect();
        let (aim, robot) = (Point2::new(0.0, 0.3), Point2::new(3.0, 1.0));
        let euclid = robot.distance(aim);
        let mut f = NavField::default();
        f.rebuild(&params(), robot, aim, &wall, &[], None);
        let plain = f.cost_at(robot).unwrap();
        // Without relief the last stretch crosses the inflation at 50× its length.
        assert!(plain > euclid + 3.0, "plain {plain} vs {euclid}");
        let relieved = NavParams {
            aim_relief: 1.2,
            ..params()
        };
        f.rebuild(&relieved, robot, aim, &wall, &[], None);
        let c = f.cost_at(robot).unwrap();
        assert!(
            c >= euclid - 0.15 && c <= euclid * 1.09 + 0.3,
            "{c} vs {euclid}"
        );
        // Beyond the relief the inflation still costs: along the wall, 0.3 m out, is dearer
        // than 1 m out.
        assert!(f.cost_at(Point2::new(3.0, 0.5)).unwrap() > c);
        // The wall's own cells are never relieved: the cost behind it stays high.
        let behind = f.cost_at(Point2::new(0.0, -0.6));
        assert!(behind.is_none_or(|b| b > euclid + 1.0), "{behind:?}");
    }
}
