//! The occupancy grid (ROS `nav_msgs/OccupancyGrid` semantics) and the two pure queries every
//! layer needs from it: ray casting and the Euclidean distance field.
//!
//! Cell `(ix, iy)` covers `[ix, ix+1) × [iy, iy+1)` cells from the grid origin; `iy = 0` is the
//! row nearest the origin (the *bottom* row of a map_server image, which the loader flips).
//! `origin` is the map-frame pose of the corner of cell (0, 0), as in map_server's YAML.

use crate::geometry::{Point2, Pose2};
use serde::{Deserialize, Serialize};

/// The most cells a grid read from outside (a map file, a generated building) may have:
/// 2^26 = 67 108 864, e.g. 8192 × 8192 cells (410 m square at 5 cm). A grid costs 1 byte a
/// cell and its distance field 4 more, so this keeps a map and everything derived from it
/// well under 1 GiB; loaders refuse larger sizes before allocating (docs/maps.md, Limits).
pub const MAX_GRID_CELLS: usize = 1 << 26;

/// The finest and coarsest grid resolution a loader accepts, m per cell. Finer cells would
/// make every metre-sized loop (inflation, lane checks, ray steps) take ~10⁴ steps per metre.
pub const GRID_RESOLUTION_RANGE_M: (f64, f64) = (1e-4, 1e3);

/// The largest |x| or |y| (m) of a map-frame coordinate read from outside (a grid origin, a
/// topological node): 10 000 km. Anything farther is a corrupt file, and keeping every
/// coordinate this small keeps distances and lane lengths finite.
pub const MAX_MAP_COORDINATE_M: f64 = 1e7;

/// What a cell holds, after map_server's thresholds were applied.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum OccupancyState {
    Free,
    Occupied,
    Unknown,
}

/// Integer cell coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct CellIndex {
    pub ix: usize,
    pub iy: usize,
}

/// A 2D occupancy grid in the map frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OccupancyGrid {
    /// m per cell, > 0
    pub resolution: f64,
    /// Map-frame pose of the outer corner of cell (0, 0).
    pub origin: Pose2,
    pub width: usize,
    pub height: usize,
    /// Row-major from the bottom row, `cells[iy * width + ix]`.
    pub cells: Vec<OccupancyState>,
}

impl OccupancyGrid {
    /// A grid of `width × height` cells, all in `fill` state.
    pub fn new(
        width: usize,
        height: usize,
        resolution: f64,
        origin: Pose2,
        fill: OccupancyState,
    ) -> Self {
        Self {
            resolution,
            origin,
            width,
            height,
            cells: vec![fill; width * height],
        }
    }

    /// Size in metres along the grid axes.
    pub fn extent(&self) -> (f64, f64) {
        (
            self.width as f64 * self.resolution,
            self.height as f64 * self.resolution,
        )
    }

    /// The cell containing map-frame point `p`, if inside the grid.
    pub fn cell_of(&self, p: Point2) -> Option<CellIndex> {
        locate_cell(self.origin, self.resolution, self.width, self.height, p)
    }

    /// Map-frame centre of a cell.
    pub fn cell_center(&self, c: CellIndex) -> Point2 {
        self.origin
            * Point2::new(
                (c.ix as f64 + 0.5) * self.resolution,
                (c.iy as f64 + 0.5) * self.resolution,
            )
    }

    pub fn get(&self, c: CellIndex) -> OccupancyState {
        self.cells[c.iy * self.width + c.ix]
    }

    pub fn set(&mut self, c: CellIndex, s: OccupancyState) {
        let w = self.width;
        self.cells[c.iy * w + c.ix] = s;
    }

    /// State at a map-frame point; outside the grid counts as `Unknown`.
    pub fn state_at(&self, p: Point2) -> OccupancyState {
        self.cell_of(p)
            .map_or(OccupancyState::Unknown, |c| self.get(c))
    }

    /// Whether the point lies in an occupied cell.
    pub fn is_occupied(&self, p: Point2) -> bool {
        self.state_at(p) == OccupancyState::Occupied
    }

    /// Whether the point lies in a free cell.
    pub fn is_free(&self, p: Point2) -> bool {
        self.state_at(p) == OccupancyState::Free
    }

    /// Cast a ray from `from` along `angle` (map frame, rad) and return the distance (m) to
    /// the first occupied cell, or `None` if nothing is hit within `max_range` (or the ray
    /// leaves the grid). Amanatides–Woo grid traversal: exact cell boundaries, no step size.
    pub fn raycast(&self, from: Point2, angle: f64, max_range: f64) -> Option<f64> {
        let local = grid_local(self.origin, from);
        let dir = Point2::from_angle(angle - self.origin.theta);
        let res = self.resolution;
        let (mut gx, mut gy) = (local.x / res, local.y / res);
        if !(gx.is_finite() && gy.is_finite() && max_range.is_finite()) {
            return None;
        }
        let max_t = max_range / res;
        let mut t = 0.0;
        // Enter the grid if the origin lies outside it.
        if gx < 0.0 || gy < 0.0 || gx >= self.width as f64 || gy >= self.height as f64 {
            let t_enter = enter_box(gx, gy, dir, self.width as f64, self.height as f64)?;
            if t_enter > max_t {
                return None;
            }
            t = t_enter + 1e-9;
            gx += dir.x * t;
            gy += dir.y * t;
        }
        self.traverse_cells(gx, gy, dir, t, max_t).map(|t| t * res)
    }

    /// The Amanatides–Woo traversal behind [`Self::raycast`], in grid units: from the grid
    /// point (`gx`, `gy`) (cells from the grid's corner, inside the grid) along the grid-frame
    /// unit direction `dir`, with the ray parameter starting at `t0` cells, the parameter at
    /// which the ray enters the first occupied cell, or `None` past `max_t` or out of the grid.
    /// Exposed so faster casters (sphere tracing over a distance field) can finish exactly.
    pub fn traverse_cells(
        &self,
        gx: f64,
        gy: f64,
        dir: Point2,
        t0: f64,
        max_t: f64,
    ) -> Option<f64> {
        let mut t = t0;
        let mut ix = (gx.floor() as isize).clamp(0, self.width as isize - 1);
        let mut iy = (gy.floor() as isize).clamp(0, self.height as isize - 1);
        let step_x: isize = if dir.x > 0.0 { 1 } else { -1 };
        let step_y: isize = if dir.y > 0.0 { 1 } else { -1 };
        let t_delta_x = if dir.x != 0.0 {
            (1.0 / dir.x).abs()
        } else {
            f64::INFINITY
        };
        let t_delta_y = if dir.y != 0.0 {
            (1.0 / dir.y).abs()
        } else {
            f64::INFINITY
        };
        let next_bx = if dir.x > 0.0 {
            ix as f64 + 1.0
        } else {
            ix as f64
        };
        let next_by = if dir.y > 0.0 {
            iy as f64 + 1.0
        } else {
            iy as f64
        };
        let mut t_max_x = if dir.x != 0.0 {
            t + (next_bx - gx) / dir.x
        } else {
            f64::INFINITY
        };
        let mut t_max_y = if dir.y != 0.0 {
            t + (next_by - gy) / dir.y
        } else {
            f64::INFINITY
        };
        loop {
            if t > max_t {
                return None;
            }
            let idx = iy as usize * self.width + ix as usize;
            if self.cells[idx] == OccupancyState::Occupied {
                return Some(t);
            }
            if t_max_x < t_max_y {
                ix += step_x;
                t = t_max_x;
                t_max_x += t_delta_x;
            } else {
                iy += step_y;
                t = t_max_y;
                t_max_y += t_delta_y;
            }
            if ix < 0 || iy < 0 || ix >= self.width as isize || iy >= self.height as isize {
                return None;
            }
        }
    }

    /// Whether the straight segment `a`–`b` crosses no occupied cell.
    pub fn line_of_sight(&self, a: Point2, b: Point2) -> bool {
        let d = b - a;
        let len = d.norm();
        if len < 1e-9 {
            return !self.is_occupied(a);
        }
        self.raycast(a, d.angle(), len).is_none()
    }

    /// The Euclidean distance (m) from every cell centre to the nearest occupied cell centre.
    pub fn distance_field(&self) -> DistanceField {
        DistanceField::from_grid(self)
    }
}

/// `p` in the grid's corner frame (metres). Maps are nearly always axis-aligned, and this
/// sits on the planner's and AMCL's hot paths, so the rotation is skipped when there is none.
#[inline]
fn grid_local(origin: Pose2, p: Point2) -> Point2 {
    if origin.theta == 0.0 {
        Point2::new(p.x - origin.x, p.y - origin.y)
    } else {
        origin.inverse() * p
    }
}

/// The cell of a `width × height` grid with corner `origin` containing map-frame point `p`.
#[inline]
fn locate_cell(
    origin: Pose2,
    resolution: f64,
    width: usize,
    height: usize,
    p: Point2,
) -> Option<CellIndex> {
    let q = grid_local(origin, p);
    let (fx, fy) = (q.x / resolution, q.y / resolution);
    if !(fx.is_finite() && fy.is_finite()) || fx < 0.0 || fy < 0.0 {
        return None;
    }
    let (ix, iy) = (fx as usize, fy as usize);
    (ix < width && iy < height).then_some(CellIndex { ix, iy })
}

/// [`locate_cell`] along one axis, for an axis-aligned grid: the index of the cell at
/// `offset` metres from the corner when it is finite, non-negative and below `n` cells, so
/// that `locate_cell` gives `(axis_cell(x), axis_cell(y))` whenever both are `Some` (kept
/// beside it rather than under it: `locate_cell`'s single test is the cheaper hot path).
#[inline]
fn axis_cell(offset: f64, resolution: f64, n: usize) -> Option<usize> {
    let f = offset / resolution;
    (f.is_finite() && f >= 0.0)
        .then_some(f as usize)
        .filter(|&i| i < n)
}

/// Parameter along `dir` (grid units) where a ray from (gx, gy) enters [0,w)×[0,h).
fn enter_box(gx: f64, gy: f64, dir: Point2, w: f64, h: f64) -> Option<f64> {
    let mut t0: f64 = 0.0;
    let mut t1 = f64::INFINITY;
    for (p, d, hi) in [(gx, dir.x, w), (gy, dir.y, h)] {
        if d.abs() < 1e-15 {
            if p < 0.0 || p >= hi {
                return None;
            }
        } else {
            let (a, b) = ((0.0 - p) / d, (hi - p) / d);
            t0 = t0.max(a.min(b));
            t1 = t1.min(a.max(b));
        }
    }
    (t0 <= t1).then_some(t0)
}

/// Distance to the nearest occupied cell, per cell (metres), computed exactly with the
/// Felzenszwalb–Huttenlocher separable squared-distance transform. Used by AMCL's likelihood
/// field and by the planner's static-map clearance. Cells with no obstacle anywhere hold
/// `f32::INFINITY`.
#[derive(Debug, Clone, PartialEq)]
pub struct DistanceField {
    pub resolution: f64,
    pub origin: Pose2,
    pub width: usize,
    pub height: usize,
    /// metres, row-major from the bottom row
    pub distances: Vec<f32>,
}

impl DistanceField {
    pub fn from_grid(grid: &OccupancyGrid) -> Self {
        Self::transform(grid, None)
    }

    /// [`Self::from_grid`] where it is at most `max_m`, [`f32::INFINITY`] where it is
    /// farther: `from_grid_within(g, m).distances[i]` is `from_grid(g).distances[i]` when that
    /// is `≤ m` (as f64), else infinity, bit for bit. For a reader that clamps at `max_m`
    /// anyway (a likelihood field, a clamped signed distance): far from every obstacle the
    /// row values exceed the bound and drop out of the column pass, so a solid region or an
    /// open hall costs little. `max_m` NaN or negative counts as 0; infinite is `from_grid`.
    pub fn from_grid_within(grid: &OccupancyGrid, max_m: f64) -> Self {
        let max_m = if max_m.is_nan() { 0.0 } else { max_m.max(0.0) };
        // Squared cell distances beyond (⌈max_m / res⌉ + 1)² are farther than max_m by more
        // than a cell, far beyond f32 rounding; those within it are exact and the final
        // comparison against max_m decides.
        let cells = (max_m / grid.resolution).ceil() + 1.0;
        let bound = cells * cells;
        if bound.is_finite() && bound < 1e15 && grid.resolution > 0.0 {
            Self::transform(grid, Some((bound, max_m)))
        } else {
            Self::transform(grid, None)
        }
    }

    /// The transform; with `Some((bound, max_m))`, row values above `bound` (squared
    /// cells) are left out (no true distance within `max_m` comes from them) and every cell
    /// beyond `bound` or `max_m` holds infinity.
    fn transform(grid: &OccupancyGrid, within: Option<(f64, f64)>) -> Self {
        let (w, h) = (grid.width, grid.height);
        let bound = within.map_or(f64::INFINITY, |(b, _)| b);
        // Row pass: squared distance to the nearest occupied cell in the same row (exact small
        // integers; infinity for a row without obstacles), filled between consecutive occupied
        // cells. Column pass: Felzenszwalb–Huttenlocher lower envelope over the finite row
        // values only, so free rows cost nothing, and cut at every zero, so solid regions cost
        // nothing either ([`edt_1d_sparse`]). Every value is an exact integer in f64, so the
        // result equals the textbook two-pass transform bit for bit.
        let mut f = vec![f64::INFINITY; w * h];
        for iy in 0..h {
            let cells = &grid.cells[iy * w..(iy + 1) * w];
            row_squared_distances(cells, &mut f[iy * w..(iy + 1) * w], bound);
        }
        let mut v = vec![0usize; h];
        let mut z = vec![0.0; h + 1];
        // Columns in blocks of adjacent cells so the strided reads stay in cache lines.
        const BLOCK: usize = 8;
        let mut block_in = vec![0.0; h * BLOCK];
        let mut block_out = vec![0.0; h * BLOCK];
        let mut ix0 = 0;
        while ix0 < w {
            let bw = BLOCK.min(w - ix0);
            for iy in 0..h {
                let src = &f[iy * w + ix0..iy * w + ix0 + bw];
                for (j, &x) in src.iter().enumerate() {
                    block_in[j * h + iy] = x;
                }
            }
            for j in 0..bw {
                edt_1d_sparse(
                    &block_in[j * h..(j + 1) * h],
                    &mut block_out[j * h..(j + 1) * h],
                    &mut v,
                    &mut z,
                );
            }
            for iy in 0..h {
                let dst = &mut f[iy * w + ix0..iy * w + ix0 + bw];
                for (j, x) in dst.iter_mut().enumerate() {
                    *x = block_out[j * h + iy];
                }
            }
            ix0 += bw;
        }
        let res = grid.resolution;
        let distances = match within {
            None => f
                .iter()
                .map(|&d2| {
                    if d2.is_finite() {
                        (d2.sqrt() * res) as f32
                    } else {
                        f32::INFINITY
                    }
                })
                .collect(),
            Some((bound, max_m)) => f
                .iter()
                .map(|&d2| {
                    if d2 <= bound {
                        let d = (d2.sqrt() * res) as f32;
                        if d as f64 <= max_m {
                            return d;
                        }
                    }
                    f32::INFINITY
                })
                .collect(),
        };
        Self {
            resolution: res,
            origin: grid.origin,
            width: w,
            height: h,
            distances,
        }
    }

    /// Whether this field can stand for `grid.distance_field()`: the same cells, resolution
    /// and origin, and distance zero at exactly the occupied cells. [`Self::from_grid`] reads
    /// nothing else of a grid, so a field it made from a grid that fits equals the field of
    /// `grid` bit for bit. One pass over the cells, a small fraction of a transform: for
    /// constructors that take a field built once per map and shared (`Arc<DistanceField>`).
    pub fn fits(&self, grid: &OccupancyGrid) -> bool {
        let bits = |p: Pose2| [p.x.to_bits(), p.y.to_bits(), p.theta.to_bits()];
        self.width == grid.width
            && self.height == grid.height
            && self.resolution.to_bits() == grid.resolution.to_bits()
            && bits(self.origin) == bits(grid.origin)
            && self.distances.len() == grid.cells.len()
            && self
                .distances
                .chunks(4096)
                .zip(grid.cells.chunks(4096))
                .all(|(ds, cs)| {
                    // Branch-free within a chunk (the compiler vectorises it).
                    let mismatch = ds.iter().zip(cs).fold(0u8, |acc, (&d, &c)| {
                        acc | (u8::from(d == 0.0) ^ u8::from(c == OccupancyState::Occupied))
                    });
                    mismatch == 0
                })
    }

    /// Distance (m) to the nearest obstacle from the cell containing `p`; outside the grid,
    /// `None`.
    pub fn distance_at(&self, p: Point2) -> Option<f64> {
        let c = locate_cell(self.origin, self.resolution, self.width, self.height, p)?;
        Some(self.distances[c.iy * self.width + c.ix] as f64)
    }

    /// For an axis-aligned field (`origin.theta == 0`): the column [`Self::distance_at`]
    /// reads for every point with map-frame x `x` (`None`: off the field, or a rotated
    /// field, whose column depends on y too).
    pub fn column_of(&self, x: f64) -> Option<usize> {
        (self.origin.theta == 0.0)
            .then(|| axis_cell(x - self.origin.x, self.resolution, self.width))
            .flatten()
    }

    /// [`Self::column_of`]'s row counterpart, for map-frame y `y`.
    pub fn row_of(&self, y: f64) -> Option<usize> {
        (self.origin.theta == 0.0)
            .then(|| axis_cell(y - self.origin.y, self.resolution, self.height))
            .flatten()
    }
}

/// 1D squared Euclidean distance transform (Felzenszwalb & Huttenlocher 2012, Alg. 1), with a
/// large finite stand-in for infinity: the textbook form, kept as the reference for
/// [`DistanceField::from_grid`].
#[cfg(test)]
fn edt_1d(f: &[f64], d: &mut [f64], v: &mut [usize], z: &mut [f64]) {
    let n = f.len();
    if n == 0 {
        return;
    }
    let mut k = 0usize;
    v[0] = 0;
    z[0] = f64::NEG_INFINITY;
    z[1] = f64::INFINITY;
    for q in 1..n {
        loop {
            let p = v[k];
            let s =
                ((f[q] + (q * q) as f64) - (f[p] + (p * p) as f64)) / (2.0 * (q as f64 - p as f64));
            if s <= z[k] && k > 0 {
                k -= 1;
                continue;
            }
            if s <= z[k] {
                // k == 0 and the new parabola dominates from -inf.
                v[0] = q;
                z[0] = f64::NEG_INFINITY;
                z[1] = f64::INFINITY;
            } else {
                k += 1;
                v[k] = q;
                z[k] = s;
                z[k + 1] = f64::INFINITY;
            }
            break;
        }
    }
    k = 0;
    for (q, dq) in d.iter_mut().enumerate().take(n) {
        while z[k + 1] < q as f64 {
            k += 1;
        }
        let p = v[k];
        let diff = q as f64 - p as f64;
        *dq = diff * diff + f[p];
    }
}

/// The row pass: `out[ix]` = the squared distance (cells) from `ix` to the nearest occupied
/// cell of `cells`; left untouched (infinite) when the row has none or that is above `bound`.
/// Cells before the first and after the last occupied cell see one obstacle; cells between
/// two see the nearer.
fn row_squared_distances(cells: &[OccupancyState], out: &mut [f64], bound: f64) {
    let keep = |d: usize| {
        let d = d as f64;
        let d2 = d * d;
        if d2 <= bound {
            d2
        } else {
            f64::INFINITY
        }
    };
    let mut last: Option<usize> = None;
    for (ix, &c) in cells.iter().enumerate() {
        if c != OccupancyState::Occupied {
            continue;
        }
        out[ix] = 0.0;
        match last {
            None => {
                for (j, o) in out[..ix].iter_mut().enumerate() {
                    *o = keep(ix - j);
                }
            }
            Some(a) => {
                for (j, o) in out[a + 1..ix].iter_mut().enumerate() {
                    let j = a + 1 + j;
                    *o = keep((j - a).min(ix - j));
                }
            }
        }
        last = Some(ix);
    }
    if let Some(a) = last {
        for (j, o) in out[a + 1..].iter_mut().enumerate() {
            *o = keep(j + 1);
        }
    }
}

/// 1D squared distance transform like [`edt_1d`] over only the finite entries of `f`
/// (infinite entries are no parabola at all); all-infinite input gives all-infinite output.
///
/// A zero entry at `a` is a barrier: for a cell `c` on one side of it, a parabola from the
/// far side has `(c − p)² + f[p] > (c − a)²`, so it never wins there. The envelope is
/// therefore emptied at every zero (after the cells before it are read off), and a run of
/// zeros (the inside of a wall, a solid region) costs one store a cell.
///
/// With integer-valued finite inputs every intersection is compared exactly (for sides far
/// below 2²⁶ cells two different intersections differ by far more than their rounding), so
/// the result is the exact lower envelope, whichever parabolas it was built from.
fn edt_1d_sparse(f: &[f64], d: &mut [f64], v: &mut [usize], z: &mut [f64]) {
    let n = f.len();
    let mut k = 0usize;
    let mut any = false;
    // Cells before `start` are written; the envelope covers the rest.
    let mut start = 0usize;
    for q in 0..n {
        let fq = f[q];
        if !fq.is_finite() {
            continue;
        }
        if fq == 0.0 && start == q {
            // Nothing pending: the envelope restarts at this zero.
            d[q] = 0.0;
            any = true;
            k = 0;
            v[0] = q;
            z[0] = f64::NEG_INFINITY;
            z[1] = f64::INFINITY;
            start = q + 1;
            continue;
        }
        if !any {
            any = true;
            k = 0;
            v[0] = q;
            z[0] = f64::NEG_INFINITY;
            z[1] = f64::INFINITY;
        } else {
            let qq = (q * q) as f64;
            loop {
                let p = v[k];
                let s = ((fq + qq) - (f[p] + (p * p) as f64)) / (2.0 * (q as f64 - p as f64));
                if s <= z[k] && k > 0 {
                    k -= 1;
                    continue;
                }
                if s <= z[k] {
                    v[0] = q;
                    z[0] = f64::NEG_INFINITY;
                    z[1] = f64::INFINITY;
                } else {
                    k += 1;
                    v[k] = q;
                    z[k] = s;
                    z[k + 1] = f64::INFINITY;
                }
                break;
            }
        }
        if fq == 0.0 {
            // A barrier: read off the cells before it, then restart the envelope here.
            read_envelope(f, &mut d[start..q], start, v, z);
            d[q] = 0.0;
            k = 0;
            v[0] = q;
            z[0] = f64::NEG_INFINITY;
            z[1] = f64::INFINITY;
            start = q + 1;
        }
    }
    if any {
        read_envelope(f, &mut d[start..n], start, v, z);
    } else {
        d[..n].fill(f64::INFINITY);
    }
}

/// The lower envelope `v`/`z` (last entry's upper bound `+∞`) read off at cells
/// `first, first + 1, …` into `d`.
#[inline]
fn read_envelope(f: &[f64], d: &mut [f64], first: usize, v: &[usize], z: &[f64]) {
    let mut k = 0usize;
    for (i, dq) in d.iter_mut().enumerate() {
        let q = first + i;
        while z[k + 1] < q as f64 {
            k += 1;
        }
        let p = v[k];
        let diff = q as f64 - p as f64;
        *dq = diff * diff + f[p];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_rng::{random_cells, random_rectangles};

    /// The textbook two-pass transform (1e20 for "no obstacle"), as it was before the sparse
    /// row/column passes.
    fn reference_field(grid: &OccupancyGrid) -> Vec<f32> {
        let (w, h) = (grid.width, grid.height);
        let inf = 1e20f64;
        let mut f: Vec<f64> = grid
            .cells
            .iter()
            .map(|&c| {
                if c == OccupancyState::Occupied {
                    0.0
                } else {
                    inf
                }
            })
            .collect();
        let n = w.max(h);
        let (mut bi, mut bo) = (vec![0.0; n], vec![0.0; n]);
        let (mut v, mut z) = (vec![0usize; n], vec![0.0; n + 1]);
        for iy in 0..h {
            bi[..w].copy_from_slice(&f[iy * w..(iy + 1) * w]);
            edt_1d(&bi[..w], &mut bo[..w], &mut v, &mut z);
            f[iy * w..(iy + 1) * w].copy_from_slice(&bo[..w]);
        }
        for ix in 0..w {
            for iy in 0..h {
                bi[iy] = f[iy * w + ix];
            }
            edt_1d(&bi[..h], &mut bo[..h], &mut v, &mut z);
            for iy in 0..h {
                f[iy * w + ix] = bo[iy];
            }
        }
        f.iter()
            .map(|&d2| {
                if d2 >= inf * 0.5 {
                    f32::INFINITY
                } else {
                    (d2.sqrt() * grid.resolution) as f32
                }
            })
            .collect()
    }

    #[test]
    fn sparse_transform_equals_textbook_transform_bit_for_bit() {
        // xorshift, seeded: grids of many shapes and densities, from empty to full.
        let mut next = crate::test_rng::xorshift64(0x9e37_79b9_7f4a_7c15);
        let mut checked = 0;
        for case in 0..300 {
            let w = (next() % 140) as usize + 1;
            let h = (next() % 140) as usize + 1;
            let density = [0.0, 0.0005, 0.01, 0.1, 0.5, 1.0][case % 6];
            let mut g = OccupancyGrid::new(w, h, 0.05, Pose2::IDENTITY, OccupancyState::Free);
            for iy in 0..h {
                for ix in 0..w {
                    if ((next() % 1_000_000) as f64) < density * 1e6 {
                        g.set(CellIndex { ix, iy }, OccupancyState::Occupied);
                    }
                }
            }
            let got = g.distance_field().distances;
            let want = reference_field(&g);
            assert_eq!(got.len(), want.len());
            for (a, b) in got.iter().zip(&want) {
                assert_eq!(
                    a.to_bits(),
                    b.to_bits(),
                    "case {case}: {w}x{h} density {density}"
                );
            }
            checked += got.len();
        }
        assert!(checked > 100_000);
    }

    #[test]
    fn transform_equals_textbook_transform_on_solid_regions_bit_for_bit() {
        // Maps drawn with the outside solid and walls several cells thick: long runs of
        // zeros in rows and columns (the column pass cuts its envelope at each), with free
        // rooms, unknown cells and single specks between them.
        let mut next = crate::test_rng::xorshift_below(0x2545_f491_4f6c_dd1du64);
        for case in 0..200 {
            let w = next(160) as usize + 1;
            let h = next(160) as usize + 1;
            let mut g = OccupancyGrid::new(w, h, 0.05, Pose2::IDENTITY, OccupancyState::Occupied);
            let rooms = next(12);
            let room = |next: &mut dyn FnMut(u64) -> u64| {
                if next(5) == 0 {
                    OccupancyState::Unknown
                } else {
                    OccupancyState::Free
                }
            };
            random_rectangles(&mut next, (w, h), rooms, 60, room, |ix, iy, s| {
                g.set(CellIndex { ix, iy }, s)
            });
            let specks = next(30);
            random_cells(&mut next, (w, h), specks, |ix, iy| {
                g.set(CellIndex { ix, iy }, OccupancyState::Occupied)
            });
            let got = g.distance_field().distances;
            let want = reference_field(&g);
            for (i, (a, b)) in got.iter().zip(&want).enumerate() {
                assert_eq!(a.to_bits(), b.to_bits(), "case {case}: {w}x{h} cell {i}");
            }
        }
    }

    #[test]
    fn a_field_fits_its_own_grid_and_no_other() {
        let g = corridor();
        let df = g.distance_field();
        assert!(df.fits(&g));
        // Unknown and free cells are alike to the transform.
        let mut unknown = g.clone();
        unknown.set(CellIndex { ix: 50, iy: 20 }, OccupancyState::Unknown);
        assert!(df.fits(&unknown));
        let mut wall = g.clone();
        wall.set(CellIndex { ix: 50, iy: 20 }, OccupancyState::Occupied);
        assert!(!df.fits(&wall));
        let mut opened = g.clone();
        opened.set(CellIndex { ix: 0, iy: 20 }, OccupancyState::Free);
        assert!(!df.fits(&opened));
        let mut moved = g.clone();
        moved.origin = Pose2::new(0.0, 0.05, 0.0);
        assert!(!df.fits(&moved));
        let mut coarser = g.clone();
        coarser.resolution = 0.1;
        assert!(!df.fits(&coarser));
        let narrower = OccupancyGrid::new(199, 40, 0.05, Pose2::IDENTITY, OccupancyState::Free);
        assert!(!df.fits(&narrower));
    }

    #[test]
    fn the_bounded_transform_is_the_full_one_cut_at_its_bound() {
        let mut next = crate::test_rng::xorshift_below(0x6a09_e667_f3bc_c909u64);
        let mut cut = 0;
        for case in 0..240 {
            let w = next(150) as usize + 1;
            let h = next(150) as usize + 1;
            let res = [0.05, 0.1, 0.03][case % 3];
            let solid = case % 2 == 0;
            let fill = if solid {
                OccupancyState::Occupied
            } else {
                OccupancyState::Free
            };
            let mut g = OccupancyGrid::new(w, h, res, Pose2::IDENTITY, fill);
            let paint = if solid {
                OccupancyState::Free
            } else {
                OccupancyState::Occupied
            };
            let rooms = next(10);
            random_rectangles(
                &mut next,
                (w, h),
                rooms,
                80,
                |_| paint,
                |ix, iy, s| g.set(CellIndex { ix, iy }, s),
            );
            let full = g.distance_field();
            // Bounds on cell distances (exact f32 values occur as bounds too) and between them.
            let max_m = match case % 4 {
                0 => next(40) as f64 * res,
                1 => full.distances[next(full.distances.len() as u64) as usize] as f64,
                2 => next(4000) as f64 * 1e-3,
                _ => 0.0,
            };
            let within = DistanceField::from_grid_within(&g, max_m);
            assert_eq!(within.width, full.width);
            for (i, (a, b)) in within.distances.iter().zip(&full.distances).enumerate() {
                let want = if *b as f64 <= max_m {
                    *b
                } else {
                    f32::INFINITY
                };
                cut += usize::from(want.is_infinite() && b.is_finite());
                assert_eq!(
                    a.to_bits(),
                    want.to_bits(),
                    "case {case}: cell {i}, bound {max_m}"
                );
            }
        }
        assert!(cut > 10_000, "{cut}");
        let g = corridor();
        let full = g.distance_field();
        assert_eq!(DistanceField::from_grid_within(&g, f64::INFINITY), full);
        let zero = DistanceField::from_grid_within(&g, f64::NAN);
        assert_eq!(zero, DistanceField::from_grid_within(&g, -1.0));
        assert!(zero.fits(&g));
    }

    fn corridor() -> OccupancyGrid {
        // 10 m × 2 m corridor at 0.05 m, walls on the top and bottom rows and both ends.
        let mut g = OccupancyGrid::new(200, 40, 0.05, Pose2::IDENTITY, OccupancyState::Free);
        for ix in 0..200 {
            g.set(CellIndex { ix, iy: 0 }, OccupancyState::Occupied);
            g.set(CellIndex { ix, iy: 39 }, OccupancyState::Occupied);
        }
        for iy in 0..40 {
            g.set(CellIndex { ix: 0, iy }, OccupancyState::Occupied);
            g.set(CellIndex { ix: 199, iy }, OccupancyState::Occupied);
        }
        g
    }

    #[test]
    fn ray_down_the_corridor_hits_the_end_wall() {
        let g = corridor();
        let r = g.raycast(Point2::new(1.0, 1.0), 0.0, 30.0).unwrap();
        assert!((r - 8.95).abs() < 1e-9, "range {r}");
        let up = g
            .raycast(Point2::new(1.0, 1.0), std::f64::consts::FRAC_PI_2, 30.0)
            .unwrap();
        assert!((up - 0.95).abs() < 1e-9, "range {up}");
        assert!(g.raycast(Point2::new(1.0, 1.0), 0.0, 5.0).is_none());
    }

    #[test]
    fn ray_from_outside_enters_grid() {
        let g = corridor();
        let r = g.raycast(Point2::new(-2.0, 1.0), 0.0, 30.0).unwrap();
        assert!((r - 2.0).abs() < 1e-6, "range {r}");
    }

    #[test]
    fn distance_field_matches_brute_force() {
        let g = corridor();
        let df = g.distance_field();
        let occ: Vec<CellIndex> = (0..g.height)
            .flat_map(|iy| (0..g.width).map(move |ix| CellIndex { ix, iy }))
            .filter(|&c| g.get(c) == OccupancyState::Occupied)
            .collect();
        for &(ix, iy) in &[(5usize, 5usize), (100, 20), (150, 33), (1, 1)] {
            let c = g.cell_center(CellIndex { ix, iy });
            let brute = occ
                .iter()
                .map(|&o| g.cell_center(o).distance(c))
                .fold(f64::INFINITY, f64::min);
            let got = df.distance_at(c).unwrap();
            assert!((got - brute).abs() < 1e-4, "({ix},{iy}) {got} vs {brute}");
        }
    }
}
