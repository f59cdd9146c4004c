//! A small spatial hash of obstacle points around the robot, rebuilt once per cycle, so that a
//! clearance query touches only the points near a rollout pose instead of the whole scan.

use tagalong_core::{
    floor_exact, CellIndex, DistanceField, OccupancyGrid, OccupancyState, Point2, Pose2,
};

/// Points bucketed into a square grid of `cell` metres centred on the robot (CSR layout:
/// bucket `b` holds the points `(xs[i], ys[i])` for `i` in `starts[b]..starts[b + 1]`). All
/// buffers are reused across cycles.
#[derive(Debug, Clone, Default)]
pub(crate) struct PointBuckets {
    corner: Point2,
    cell: f64,
    n: usize,
    starts: Vec<u32>,
    /// The kept points' coordinates, bucket by bucket, as two columns (the nearest-point
    /// search's layout).
    xs: Vec<f64>,
    ys: Vec<f64>,
    kept: Vec<(u32, Point2)>,
    fill: Vec<u32>,
    /// The kept points rasterised at `FIELD_RES` and distance-transformed: an O(1) estimate
    /// within `FIELD_ERR` of the exact nearest distance.
    field: Option<DistanceField>,
    grid: Option<OccupancyGrid>,
}

/// Cell size of the approximate distance field, m.
const FIELD_RES: f64 = 0.05;
/// Bound on |estimate − exact|: the point and the query each sit at most half a cell
/// diagonal from their cell centres, and the transform is exact between centres.
/// (Plus 1 µm for the field's f32 storage.)
pub(crate) const FIELD_ERR: f64 = FIELD_RES * std::f64::consts::SQRT_2 + 1e-6;

/// At most this many buckets along a side; a larger area just gets coarser buckets.
const MAX_SIDE: usize = 96;

impl PointBuckets {
    /// Keep the finite points within `radius` of `center` (the prefilter: points no rollout
    /// can reach don't matter) and bucket them.
    pub(crate) fn rebuild(&mut self, points: &[Point2], center: Point2, radius: f64, cell: f64) {
        self.kept.clear();
        self.xs.clear();
        self.ys.clear();
        self.starts.clear();
        let radius = if radius.is_finite() {
            radius.max(0.0)
        } else {
            0.0
        };
        let mut cell = if cell.is_finite() && cell > 1e-3 {
            cell
        } else {
            0.15
        };
        let mut n = ((2.0 * radius / cell).ceil() as usize).max(1);
        if n > MAX_SIDE {
            n = MAX_SIDE;
            cell = 2.0 * radius / n as f64;
        }
        self.n = n;
        self.cell = cell;
        self.corner = Point2::new(center.x - radius, center.y - radius);
        let r2 = radius * radius;
        for &p in points {
            if !p.is_finite() || (p - center).norm_squared() > r2 {
                continue;
            }
            if let Some(b) = self.bucket_of(p) {
                self.kept.push((b as u32, p));
            }
        }
        // Counting sort by bucket keeps the order deterministic (stable within a bucket).
        self.starts.resize(n * n + 1, 0);
        for &(b, _) in &self.kept {
            self.starts[b as usize + 1] += 1;
        }
        for i in 0..n * n {
            self.starts[i + 1] += self.starts[i];
        }
        self.xs.resize(self.kept.len(), 0.0);
        self.ys.resize(self.kept.len(), 0.0);
        self.fill.clear();
        self.fill.extend_from_slice(&self.starts[..n * n]);
        for &(b, p) in &self.kept {
            let slot = &mut self.fill[b as usize];
            self.xs[*slot as usize] = p.x;
            self.ys[*slot as usize] = p.y;
            *slot += 1;
        }
        self.rebuild_field(radius);
    }

    fn rebuild_field(&mut self, radius: f64) {
        // One spare cell so that points on the far edge of the disc fall inside the grid.
        let side = (2.0 * radius / FIELD_RES).ceil() as usize + 1;
        if side > 512 {
            // Too large to be worth it: every query takes the exact path.
            self.field = None;
            return;
        }
        let origin = Pose2::new(self.corner.x, self.corner.y, 0.0);
        let mut grid = self.grid.take().unwrap_or_else(|| {
            OccupancyGrid::new(side, side, FIELD_RES, origin, OccupancyState::Free)
        });
        grid.width = side;
        grid.height = side;
        grid.origin = origin;
        grid.resolution = FIELD_RES;
        grid.cells.clear();
        grid.cells.resize(side * side, OccupancyState::Free);
        for p in self.points() {
            if let Some(c) = grid.cell_of(p) {
                grid.set(CellIndex { ix: c.ix, iy: c.iy }, OccupancyState::Occupied);
            }
        }
        self.field = Some(grid.distance_field());
        self.grid = Some(grid);
    }

    /// O(1) estimate of the nearest distance at `p`, within [`FIELD_ERR`] of the exact value
    /// (`None` outside the field). Infinite when no point was kept.
    pub(crate) fn estimate(&self, p: Point2) -> Option<f64> {
        let f = self.field.as_ref()?;
        if f.origin.theta != 0.0 || f.distances.len() != f.width * f.height {
            return f.distance_at(p);
        }
        // `DistanceField::distance_at` for an unrotated field, step for step, with its
        // checks folded into one: a finite, non-negative cell coordinate below the size
        // (NaN fails every comparison; `x as usize < w` ⟺ `x < w` for x ≥ 0).
        let fx = (p.x - f.origin.x) / f.resolution;
        let fy = (p.y - f.origin.y) / f.resolution;
        if !(fx >= 0.0 && fy >= 0.0 && fx < f.width as f64 && fy < f.height as f64) {
            return None;
        }
        Some(f.distances[fy as usize * f.width + fx as usize] as f64)
    }

    fn bucket_of(&self, p: Point2) -> Option<usize> {
        let fx = floor_exact((p.x - self.corner.x) / self.cell);
        let fy = floor_exact((p.y - self.corner.y) / self.cell);
        if !(fx.is_finite() && fy.is_finite()) || fx < 0.0 || fy < 0.0 {
            return None;
        }
        let (ix, iy) = (fx as usize, fy as usize);
        (ix < self.n && iy < self.n).then_some(iy * self.n + ix)
    }

    /// Number of points kept by the last rebuild.
    pub(crate) fn len(&self) -> usize {
        self.xs.len()
    }

    /// The points kept by the last rebuild, bucket by bucket.
    fn points(&self) -> impl Iterator<Item = Point2> + '_ {
        self.xs
            .iter()
            .zip(&self.ys)
            .map(|(&x, &y)| Point2::new(x, y))
    }

    /// Distance (m) from `p` to the nearest kept point, capped at `cap` (points farther than
    /// `cap` are not looked at).
    pub(crate) fn nearest_distance(&self, p: Point2, cap: f64) -> f64 {
        self.nearest_distance_searching(p, cap, cap)
    }

    /// [`Self::nearest_distance`]`(p, cap)`, looking only at the buckets within `search` of
    /// `p`: the same value whenever the nearest point is within `search` (or none is within
    /// `cap`), e.g. with `search` = an estimate + [`FIELD_ERR`].
    pub(crate) fn nearest_distance_searching(&self, p: Point2, cap: f64, search: f64) -> f64 {
        if self.xs.is_empty() || !p.is_finite() {
            return cap;
        }
        let reach = search.min(cap);
        let span = |lo: f64| floor_exact(lo / self.cell).clamp(0.0, self.n as f64 - 1.0) as usize;
        let (x0, x1) = (
            span(p.x - reach - self.corner.x),
            span(p.x + reach - self.corner.x),
        );
        let (y0, y1) = (
            span(p.y - reach - self.corner.y),
            span(p.y + reach - self.corner.y),
        );
        // The least squared distance, kept as four running minima over interleaved points
        // (which the compiler turns into vector minima): a minimum of the same values in
        // another order, so the same bits (every d² — `(q − p).norm_squared()`, the same
        // terms — is a finite non-negative number or +∞, never NaN or −0, and the minimum
        // of such numbers is exact).
        let mut best = [cap * cap; 4];
        for iy in y0..=y1 {
            let row = iy * self.n;
            let (a, b) = (
                self.starts[row + x0] as usize,
                self.starts[row + x1 + 1] as usize,
            );
            let (xs, ys) = (&self.xs[a..b], &self.ys[a..b]);
            let (qx, qy) = (xs.chunks_exact(4), ys.chunks_exact(4));
            let (rx, ry) = (qx.remainder(), qy.remainder());
            let take = |best: &mut f64, x: f64, y: f64| {
                let d2 = Point2::new(x - p.x, y - p.y).norm_squared();
                *best = if d2 < *best { d2 } else { *best };
            };
            for (cx, cy) in qx.zip(qy) {
                for k in 0..4 {
                    take(&mut best[k], cx[k], cy[k]);
                }
            }
            for (k, (&x, &y)) in rx.iter().zip(ry).enumerate() {
                take(&mut best[k], x, y);
            }
        }
        let [a, b, c, d] = best;
        let lower = |x: f64, y: f64| if y < x { y } else { x };
        lower(lower(a, b), lower(c, d)).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_distance_matches_brute_force() {
        let pts: Vec<Point2> = (0..200)
            .map(|i| {
                let a = i as f64 * 0.37;
                Point2::new(2.0 * a.cos() + 0.01 * i as f64, 1.5 * (1.3 * a).sin())
            })
            .chain([Point2::new(f64::NAN, 0.0), Point2::new(f64::INFINITY, 1.0)])
            .collect();
        let mut b = PointBuckets::default();
        b.rebuild(&pts, Point2::new(0.1, -0.2), 3.0, 0.15);
        for q in [
            Point2::new(0.0, 0.0),
            Point2::new(1.0, 0.5),
            Point2::new(-1.2, 0.9),
        ] {
            let brute = pts
                .iter()
                .filter(|p| p.is_finite() && (**p - Point2::new(0.1, -0.2)).norm() <= 3.0)
                .map(|p| p.distance(q))
                .fold(0.75f64, f64::min);
            let got = b.nearest_distance(q, 0.75);
            assert!((got - brute).abs() < 1e-12, "{got} vs {brute}");
            let est = b.estimate(q).unwrap();
            if brute < 0.75 {
                assert!((est - brute).abs() <= FIELD_ERR + 1e-9, "{est} vs {brute}");
            }
        }
    }

    /// The full search and the search out to the estimate both give the brute-force minimum
    /// over the kept points, bit for bit: walls (dense runs), legs (small clusters), strays,
    /// points on bucket edges, queries on bucket corners, three bucket sizes and radii.
    #[test]
    fn a_search_out_to_the_estimate_finds_the_nearest_point_bit_for_bit() {
        let mut next = tagalong_core::test_rng::xorshift_below(41);
        let mut coord = |scale: f64| (next(2_000_001) as f64 / 1e6 - 1.0) * scale;
        for case in 0..300 {
            let centre = Point2::new(coord(30.0), coord(30.0));
            let mut pts = Vec::new();
            for _ in 0..(1 + case % 6) {
                let (a, d) = (centre + Point2::new(coord(2.0), coord(2.0)), coord(3.2));
                let step = Point2::from_angle(d) * [0.01, 0.04, 0.15][case % 3];
                pts.extend((0..(coord(1.0).abs() * 80.0) as usize).map(|k| a + step * k as f64));
            }
            for _ in 0..(case % 9) {
                let leg = centre + Point2::new(coord(1.5), coord(1.5));
                pts.extend((0..6).map(|_| leg + Point2::new(coord(0.08), coord(0.08))));
            }
            pts.extend((0..(case % 5)).map(|_| centre + Point2::new(coord(2.0), coord(2.0))));
            pts.extend((0..(case % 4)).map(|k| centre + Point2::new(0.15 * k as f64, -0.3)));
            let cell = [0.15, 0.1, 0.37][case % 3];
            let mut b = PointBuckets::default();
            b.rebuild(&pts, centre, [1.43, 0.6, 2.5][case % 3], cell);
            for k in 0..200 {
                let q = if k % 10 == 0 {
                    b.corner + Point2::new(cell * (k % 7) as f64, cell * (k % 5) as f64)
                } else {
                    centre + Point2::new(coord(1.2), coord(1.2))
                };
                let cap = [0.750001, 0.3, 2.0, 0.45][case % 4];
                let brute = b
                    .points()
                    .map(|i| (i - q).norm_squared())
                    .fold(cap * cap, |m, d2| if d2 < m { d2 } else { m })
                    .sqrt();
                let full = b.nearest_distance(q, cap);
                assert_eq!(
                    full.to_bits(),
                    brute.to_bits(),
                    "case {case} {q:?} cap {cap}"
                );
                if let Some(est) = b.estimate(q) {
                    let near = b.nearest_distance_searching(q, cap, est + FIELD_ERR + 1e-6);
                    assert_eq!(near.to_bits(), brute.to_bits(), "case {case} {q:?}");
                }
            }
        }
    }

    #[test]
    fn the_estimate_is_the_fields_own_lookup_bit_for_bit() {
        let pts: Vec<Point2> = (0..300)
            .map(|i| {
                let a = i as f64 * 0.61;
                Point2::new(1.7 * a.cos() - 0.2, 1.1 * (0.7 * a).sin() + 0.3)
            })
            .collect();
        let mut b = PointBuckets::default();
        b.rebuild(&pts, Point2::new(-0.3, 0.2), 2.4, 0.15);
        let field = b.field.clone().expect("a small disc gets a field");
        let mut queries = vec![
            Point2::new(f64::NAN, 0.0),
            Point2::new(0.0, f64::INFINITY),
            Point2::new(f64::NEG_INFINITY, 0.0),
            Point2::new(1e300, -1e300),
            field.origin.translation(),
            Point2::new(field.origin.x - 1e-12, field.origin.y),
            Point2::new(
                field.origin.x + field.width as f64 * field.resolution,
                field.origin.y,
            ),
        ];
        for i in 0..20_000 {
            let t = i as f64 * 0.000_321;
            queries.push(Point2::new(-3.0 + (t * 7.3) % 6.0, -3.0 + (t * 3.1) % 6.0));
        }
        for q in queries {
            let want = field.distance_at(q).map(f64::to_bits);
            assert_eq!(b.estimate(q).map(f64::to_bits), want, "{q:?}");
        }
    }
}
