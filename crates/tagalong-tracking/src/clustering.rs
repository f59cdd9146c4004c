//! LiDAR clustering (paper §III-B-1): segment a planar scan into clusters, classify them as
//! person-like or not, estimate each person's centre, and pick the cluster a camera seed
//! points at (within 0.5 m of it).
//!
//! Segmentation walks the beams in order (wrapping around a full-circle scan) and cuts where
//! consecutive returns jump farther than `jump_distance`. Clusters on the static map's walls
//! are rejected: each point is flagged "on the wall" when it falls in an occupied cell of the
//! map dilated by `wall_dilation_cells`, segments are split where that flag changes (so a
//! person standing against a wall separates from it), and a piece with more than
//! `wall_fraction` of its points on the wall is a wall.
//!
//! The LiDAR sees only the front of a body, so the raw mean of a cluster lies ≈0.79·r in
//! front of the centre of a cylinder of radius r (for beams uniform across it: E[cos φ] =
//! π/4). We push every point back by the body radius along its ray (bias falls to
//! (1 − π/4)·r ≈ 0.21·r) and refine with a known-radius circle fit (Gauss–Newton, a few
//! iterations): `circle_centre_estimators_compared` measures all three.

use crate::body::mean;
pub use crate::body::{body_centre, pushed_back_mean};
use serde::{Deserialize, Serialize};
use tagalong_core::{LaserScan, OccupancyGrid, OccupancyState, Point2, Pose2};

/// Clustering parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ClusteringConfig {
    /// Cut a segment where consecutive returns are farther apart than this, m. Default 0.2.
    pub jump_distance: f64,
    /// Up to this many invalid beams may sit inside a segment. Default 2.
    pub max_gap_beams: usize,
    /// Fewer points than this is noise. Default 3.
    pub min_points: usize,
    /// A person-like cluster is at most this wide (end to end), m. Default 0.8.
    pub max_person_width: f64,
    /// Nominal body radius for the centre estimate (the fit's prior and starting radius), m.
    /// Default 0.225 (the middle of the simulator's 0.2–0.25 m cylinders; with 0.2 a half-seen
    /// 0.25 m body came out 4.8 cm off, with 0.225 at most 3.2 cm,
    /// `a_half_seen_bodys_centre_is_within_4_cm_of_the_true_centre`).
    pub body_radius: f64,
    /// Dilation of the map's occupied cells when flagging wall points, cells. Default 2.
    pub wall_dilation_cells: usize,
    /// A piece with more than this fraction of points on the wall is a wall. Default 0.5.
    pub wall_fraction: f64,
    /// Runs of wall/off-wall flags shorter than this are absorbed by their neighbours
    /// (one noisy point must not split a person). Default 2.
    pub min_flag_run: usize,
    /// Body radii are estimated by the centre fit within [`body_radius_min`,
    /// `body_radius_max`] around `body_radius` (`crate::body::fit_body`); equal bounds fix the
    /// radius at `body_radius` (the earlier known-radius fit), m. Defaults 0.15 and 0.3.
    pub body_radius_min: f64,
    pub body_radius_max: f64,
    /// A body bulges toward the sensor: the mean distance of a cluster's inner points in
    /// front of the chord between its end points must reach this for the cluster to count
    /// as evidence of a person when starting a track, m. A straight wall fragment or the
    /// back of a door recess gives ≈ 0 (or less: concave), a 0.2 m body ≈ 0.05–0.15.
    /// `body_shaped` is true for every person-like cluster when 0 or less. Default 0.02.
    pub min_bulge: f64,
    /// A body-shaped cluster also fits the body-radius circle around its centre within this
    /// RMS, m (`Cluster::fit_rms`; ≤ 0 turns the test off). Default 0.017 (bodies in the
    /// simulator: 99th percentile 0.012 with 1 cm range noise; wall corners 0.017–0.026).
    pub max_fit_rms: f64,
    /// `Cluster::wall_distance` is searched up to this far, m. Default 0.3.
    pub wall_search_radius: f64,
}

impl Default for ClusteringConfig {
    fn default() -> Self {
        Self {
            jump_distance: 0.2,
            max_gap_beams: 2,
            min_points: 3,
            max_person_width: 0.8,
            body_radius: 0.225,
            wall_dilation_cells: 2,
            wall_fraction: 0.5,
            min_flag_run: 2,
            body_radius_min: 0.15,
            body_radius_max: 0.3,
            min_bulge: 0.02,
            max_fit_rms: 0.017,
            wall_search_radius: 0.3,
        }
    }
}

/// What a cluster was classified as.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ClusterKind {
    /// Could be a person: small enough, off the static map.
    Person,
    /// Lies on the static map's occupied cells.
    Wall,
    /// Wider than a person (furniture, a group, an unmapped wall).
    TooWide,
}

/// A segment of the scan, in the map frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Cluster {
    pub kind: ClusterKind,
    /// Estimated body centre (map frame, m); for non-person clusters the raw mean.
    pub centre: Point2,
    /// The returns (map frame, m), in beam order.
    pub points: Vec<Point2>,
    /// Beam indices of the first and last return.
    pub first_beam: usize,
    pub last_beam: usize,
    /// Distance from the first to the last return, m.
    pub width: f64,
    /// Fraction of points on the (dilated) static map.
    pub wall_fraction: f64,
    /// Mean distance of the inner points in front of the end-to-end chord, toward the
    /// sensor, m (negative: concave; 0 with fewer than 3 points).
    pub bulge: f64,
    /// Person-like and convex toward the sensor like a body (`bulge ≥ min_bulge`): evidence
    /// a track may be started from.
    pub body_shaped: bool,
    /// RMS distance of the points from the fitted body circle around `centre`, m
    /// (≈ the range noise for a body; a wall corner or fragment fits worse). 0 for
    /// non-person clusters.
    pub fit_rms: f64,
    /// Distance from `centre` to the nearest occupied map cell (centre to centre), m, capped
    /// at `wall_search_radius`; only computed for person-like clusters (else 0).
    pub wall_distance: f64,
}

impl Cluster {
    pub fn is_person(&self) -> bool {
        self.kind == ClusterKind::Person
    }

    /// A one-point, body-shaped person cluster at `centre`, away from walls: the trackers'
    /// unit tests feed these.
    #[cfg(test)]
    pub(crate) fn person_at(centre: Point2) -> Self {
        Cluster {
            kind: ClusterKind::Person,
            centre,
            points: vec![centre],
            first_beam: 0,
            last_beam: 0,
            width: 0.3,
            wall_fraction: 0.0,
            bulge: 0.1,
            body_shaped: true,
            fit_rms: 0.01,
            wall_distance: 0.3,
        }
    }
}

/// Mean signed distance of the inner points of `points` (in beam order) in front of the
/// chord from the first to the last point, toward `sensor`, m. 0 with fewer than 3 points or
/// a degenerate chord.
pub fn bulge_toward(points: &[Point2], sensor: Point2) -> f64 {
    if points.len() < 3 {
        return 0.0;
    }
    let (a, b) = (points[0], points[points.len() - 1]);
    let Some(dir) = (b - a).normalized() else {
        return 0.0;
    };
    // Unit normal of the chord pointing to the sensor's side.
    let mut n = dir.perp_left();
    if (sensor - a).dot(n) < 0.0 {
        n = n * -1.0;
    }
    let inner = &points[1..points.len() - 1];
    inner.iter().map(|&p| (p - a).dot(n)).sum::<f64>() / inner.len() as f64
}

/// The segmenter: parameters plus a reusable scratch buffer.
#[derive(Debug, Clone, Default)]
pub struct Clusterer {
    pub config: ClusteringConfig,
}

struct Ret {
    beam: usize,
    p: Point2,
    on_wall: bool,
}

impl Clusterer {
    pub fn new(config: ClusteringConfig) -> Self {
        Self { config }
    }

    /// Segment `scan` (laser frame = base frame) taken at `map_from_base` against the static
    /// `grid`. Returns every cluster with at least `min_points` returns, in beam order. A scan
    /// with an insane header or a non-finite pose gives no clusters.
    pub fn cluster(
        &self,
        scan: &LaserScan,
        map_from_base: Pose2,
        grid: &OccupancyGrid,
    ) -> Vec<Cluster> {
        if !scan.header_is_sane() || !map_from_base.is_finite() {
            return Vec::new();
        }
        let cfg = &self.config;
        let rets: Vec<Ret> = scan
            .points()
            .map(|(beam, p)| {
                let p = map_from_base * p;
                Ret {
                    beam,
                    p,
                    on_wall: near_occupied(grid, p, cfg.wall_dilation_cells),
                }
            })
            .collect();
        if rets.is_empty() {
            return Vec::new();
        }
        // 1. Jump-distance segmentation along beam order.
        let mut segments: Vec<Vec<usize>> = Vec::new();
        let mut cur: Vec<usize> = vec![0];
        for i in 1..rets.len() {
            let (a, b) = (&rets[i - 1], &rets[i]);
            if b.beam - a.beam > cfg.max_gap_beams + 1 || a.p.distance(b.p) > cfg.jump_distance {
                segments.push(std::mem::take(&mut cur));
            }
            cur.push(i);
        }
        segments.push(cur);
        // 2. Wrap-around: a full-circle scan's last segment continues into its first.
        let n = scan.ranges.len();
        let full_circle =
            n as f64 * scan.angle_increment >= std::f64::consts::TAU - 0.5 * scan.angle_increment;
        if full_circle && segments.len() > 1 {
            let first = rets[segments[0][0]].beam;
            let last_seg = segments.last().expect("non-empty");
            let last = rets[*last_seg.last().expect("non-empty")].beam;
            let gap = first + n - last;
            let close = rets[segments[0][0]]
                .p
                .distance(rets[*last_seg.last().expect("non-empty")].p)
                <= cfg.jump_distance;
            if gap <= cfg.max_gap_beams + 1 && close {
                let mut tail = segments.pop().expect("len > 1");
                tail.extend_from_slice(&segments[0]);
                segments[0] = tail;
            }
        }
        // 3. Split where the wall flag changes, then classify.
        let sensor = map_from_base.translation();
        let mut out = Vec::new();
        for seg in segments {
            for piece in split_on_wall_flag(&seg, &rets, cfg.min_flag_run) {
                if piece.len() < cfg.min_points {
                    continue;
                }
                let points: Vec<Point2> = piece.iter().map(|&i| rets[i].p).collect();
                let on_wall =
                    piece.iter().filter(|&&i| rets[i].on_wall).count() as f64 / piece.len() as f64;
                let width = points[0].distance(*points.last().expect("non-empty"));
                let kind = if on_wall > cfg.wall_fraction {
                    ClusterKind::Wall
                } else if width > cfg.max_person_width {
                    ClusterKind::TooWide
                } else {
                    ClusterKind::Person
                };
                let person = kind == ClusterKind::Person;
                let (centre, radius) = if person {
                    crate::body::fit_body(
                        &points,
                        sensor,
                        cfg.body_radius,
                        cfg.body_radius_min,
                        cfg.body_radius_max,
                    )
                } else {
                    (mean(&points), cfg.body_radius)
                };
                let bulge = bulge_toward(&points, sensor);
                let fit_rms = if person {
                    circle_rms(&points, centre, radius)
                } else {
                    0.0
                };
                let wall_distance = if person {
                    distance_to_occupied(grid, centre, cfg.wall_search_radius)
                } else {
                    0.0
                };
                out.push(Cluster {
                    kind,
                    centre,
                    first_beam: rets[piece[0]].beam,
                    last_beam: rets[*piece.last().expect("non-empty")].beam,
                    points,
                    width,
                    wall_fraction: on_wall,
                    bulge,
                    body_shaped: person
                        && (cfg.min_bulge <= 0.0 || bulge >= cfg.min_bulge)
                        && (cfg.max_fit_rms <= 0.0 || fit_rms <= cfg.max_fit_rms),
                    fit_rms,
                    wall_distance,
                });
            }
        }
        out
    }
}

/// The person-like cluster whose centre is nearest to `seed` (map frame) within `radius` m.
pub fn nearest_to_seed(clusters: &[Cluster], seed: Point2, radius: f64) -> Option<usize> {
    if !seed.is_finite() {
        return None;
    }
    clusters
        .iter()
        .enumerate()
        .filter(|(_, c)| c.is_person())
        .map(|(i, c)| (i, c.centre.distance(seed)))
        .filter(|&(_, d)| d <= radius)
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(i, _)| i)
}

fn near_occupied(grid: &OccupancyGrid, p: Point2, dilation: usize) -> bool {
    // `cell_of` is `Some` only inside the grid, so the grid has a cell and the clipped
    // window below is never empty.
    let Some(c) = grid.cell_of(p) else {
        return false;
    };
    // Any occupied cell in the (2·dilation + 1)² window clipped to the grid: row by row, each
    // row's clipped run of cells as one slice.
    let (w, h) = (grid.width, grid.height);
    let (x0, x1) = (
        c.ix.saturating_sub(dilation),
        c.ix.saturating_add(dilation).min(w - 1),
    );
    let (y0, y1) = (
        c.iy.saturating_sub(dilation),
        c.iy.saturating_add(dilation).min(h - 1),
    );
    (y0..=y1).any(|iy| grid.cells[iy * w + x0..=iy * w + x1].contains(&OccupancyState::Occupied))
}

/// Distance from `p` to the centre of the nearest occupied cell, searched up to `radius` m
/// (returned when none is nearer, or when `p` is off the grid).
pub fn distance_to_occupied(grid: &OccupancyGrid, p: Point2, radius: f64) -> f64 {
    let radius = if radius.is_finite() {
        radius.max(0.0)
    } else {
        0.0
    };
    let Some(c) = grid.cell_of(p) else {
        return radius;
    };
    let res = grid.resolution;
    if res.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return radius;
    }
    let d = (radius / res).ceil() as isize;
    let mut best = radius;
    for dy in -d..=d {
        for dx in -d..=d {
            let (ix, iy) = (c.ix as isize + dx, c.iy as isize + dy);
            if ix < 0 || iy < 0 || ix >= grid.width as isize || iy >= grid.height as isize {
                continue;
            }
            if grid.cells[iy as usize * grid.width + ix as usize] == OccupancyState::Occupied {
                let q = grid.cell_center(tagalong_core::CellIndex {
                    ix: ix as usize,
                    iy: iy as usize,
                });
                best = best.min(q.distance(p));
            }
        }
    }
    best
}

/// Split a segment into runs of equal wall flag, after giving runs shorter than `min_run`
/// (noise) the flag of their preceding (else following) run.
fn split_on_wall_flag(seg: &[usize], rets: &[Ret], min_run: usize) -> Vec<Vec<usize>> {
    let mut runs: Vec<(bool, Vec<usize>)> = Vec::new();
    for &i in seg {
        match runs.last_mut() {
            Some((flag, v)) if *flag == rets[i].on_wall => v.push(i),
            _ => runs.push((rets[i].on_wall, vec![i])),
        }
    }
    if runs.len() > 1 {
        for k in 0..runs.len() {
            if runs[k].1.len() < min_run {
                let neighbour = if k > 0 { runs[k - 1].0 } else { runs[k + 1].0 };
                runs[k].0 = neighbour;
            }
        }
    }
    let mut merged: Vec<(bool, Vec<usize>)> = Vec::new();
    for (flag, v) in runs {
        match merged.last_mut() {
            Some(last) if last.0 == flag => last.1.extend(v),
            _ => merged.push((flag, v)),
        }
    }
    merged.into_iter().map(|(_, v)| v).collect()
}

/// RMS of `|pᵢ − centre| − radius` over `points`, m (0 for none).
pub fn circle_rms(points: &[Point2], centre: Point2, radius: f64) -> f64 {
    if points.is_empty() {
        return 0.0;
    }
    let ss: f64 = points
        .iter()
        .map(|&p| (p.distance(centre) - radius).powi(2))
        .sum();
    (ss / points.len() as f64).sqrt()
}

/// Synthetic scans for tests and benches: circles (people) plus the grid's walls.
#[doc(hidden)]
pub mod synthetic {
    use super::*;

    /// Range along a ray from `o` at angle `a` to a circle, if hit.
    pub fn ray_circle(o: Point2, a: f64, c: Point2, r: f64) -> Option<f64> {
        let d = Point2::from_angle(a);
        let oc = o - c;
        let b = oc.dot(d);
        let disc = b * b - (oc.norm_squared() - r * r);
        if disc < 0.0 {
            return None;
        }
        let t = -b - disc.sqrt();
        (t > 0.0).then_some(t)
    }

    /// A `beams`-beam full-circle scan from `map_from_base` of the grid plus `people` circles
    /// `(centre, radius)`, each range perturbed by `noise(i)` metres.
    pub fn scan(
        grid: &OccupancyGrid,
        map_from_base: Pose2,
        people: &[(Point2, f64)],
        beams: usize,
        mut noise: impl FnMut(usize) -> f64,
    ) -> LaserScan {
        let inc = std::f64::consts::TAU / beams as f64;
        let amin = -std::f64::consts::PI;
        let o = map_from_base.translation();
        let ranges = (0..beams)
            .map(|i| {
                let a = map_from_base.theta + amin + i as f64 * inc;
                let mut r = grid.raycast(o, a, 30.0).unwrap_or(f64::INFINITY);
                for &(c, rad) in people {
                    if let Some(t) = ray_circle(o, a, c, rad) {
                        r = r.min(t);
                    }
                }
                if r.is_finite() {
                    (r + noise(i)) as f32
                } else {
                    f32::INFINITY
                }
            })
            .collect();
        LaserScan {
            stamp: tagalong_core::Stamp(0.0),
            angle_min: amin,
            angle_increment: inc,
            range_min: 0.1,
            range_max: 30.0,
            ranges,
        }
    }

    /// A corridor `len × width` m at 0.05 m resolution with walls one cell thick, origin at
    /// (−1, −width/2) so the corridor runs along +x from x = −1.
    pub fn corridor(len: f64, width: f64) -> OccupancyGrid {
        use tagalong_core::CellIndex;
        let res = 0.05;
        let (w, h) = ((len / res) as usize, (width / res) as usize);
        let mut g = OccupancyGrid::new(
            w,
            h,
            res,
            Pose2::new(-1.0, -0.5 * width, 0.0),
            OccupancyState::Free,
        );
        for ix in 0..w {
            g.set(CellIndex { ix, iy: 0 }, OccupancyState::Occupied);
            g.set(CellIndex { ix, iy: h - 1 }, OccupancyState::Occupied);
        }
        for iy in 0..h {
            g.set(CellIndex { ix: 0, iy }, OccupancyState::Occupied);
            g.set(CellIndex { ix: w - 1, iy }, OccupancyState::Occupied);
        }
        g
    }
}

#[cfg(test)]
mod tests {
    /// The wall flag of the first version: every cell of the window, bounds-tested.
    fn near_occupied_reference(grid: &OccupancyGrid, p: Point2, dilation: usize) -> bool {
        let Some(c) = grid.cell_of(p) else {
            return false;
        };
        let d = dilation as isize;
        for dy in -d..=d {
            for dx in -d..=d {
                let (ix, iy) = (c.ix as isize + dx, c.iy as isize + dy);
                if ix < 0 || iy < 0 || ix >= grid.width as isize || iy >= grid.height as isize {
                    continue;
                }
                if grid.cells[iy as usize * grid.width + ix as usize] == OccupancyState::Occupied {
                    return true;
                }
            }
        }
        false
    }

    #[test]
    fn the_wall_flag_is_the_first_versions_on_every_cell_and_edge() {
        let mut next = tagalong_core::test_rng::xorshift_below(57);
        for case in 0..40 {
            let (w, h) = (1 + next(30) as usize, 1 + next(30) as usize);
            let mut g = OccupancyGrid::new(
                w,
                h,
                0.1,
                tagalong_core::Pose2::new(-1.0, -0.5, 0.0),
                OccupancyState::Free,
            );
            for _ in 0..next(8) {
                let c = tagalong_core::CellIndex {
                    ix: next(w as u64) as usize,
                    iy: next(h as u64) as usize,
                };
                g.set(c, OccupancyState::Occupied);
            }
            for k in 0..400 {
                let p = Point2::new(
                    -1.3 + (w as f64 * 0.1 + 0.6) * (next(10_000) as f64 / 10_000.0),
                    -0.8 + (h as f64 * 0.1 + 0.6) * (next(10_000) as f64 / 10_000.0),
                );
                let d = [0usize, 1, 2, 3, 40][k % 5];
                assert_eq!(
                    near_occupied(&g, p, d),
                    near_occupied_reference(&g, p, d),
                    "case {case}: {p:?} dilation {d}"
                );
            }
        }
    }

    use super::synthetic::{corridor, scan};
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    fn open_grid() -> OccupancyGrid {
        OccupancyGrid::new(
            10,
            10,
            0.05,
            Pose2::new(100.0, 100.0, 0.0),
            OccupancyState::Free,
        )
    }

    /// Measured (R = 0.22 m at 2–6 m, σ = 1 cm range noise, 720 beams): raw mean ≈ 17 cm off,
    /// pushed-back mean ≈ 4.4 cm, circle fit ≈ 0.4 cm.
    #[test]
    fn circle_centre_estimators_compared() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let noise = Normal::new(0.0, 0.01).unwrap();
        let g = open_grid();
        let (mut e_raw, mut e_push, mut e_fit, mut n) = (0.0, 0.0, 0.0, 0.0);
        for k in 0..20 {
            let c = Point2::from_angle(k as f64 * 0.7) * (2.0 + 0.2 * k as f64);
            let s = scan(&g, Pose2::IDENTITY, &[(c, 0.22)], 720, |_| {
                noise.sample(&mut rng)
            });
            let cl = Clusterer::new(ClusteringConfig {
                body_radius: 0.22,
                ..Default::default()
            })
            .cluster(&s, Pose2::IDENTITY, &g);
            assert_eq!(cl.len(), 1);
            let pts = &cl[0].points;
            e_raw += mean(pts).distance(c);
            e_push += pushed_back_mean(pts, Point2::ZERO, 0.22).distance(c);
            e_fit += cl[0].centre.distance(c);
            n += 1.0;
        }
        let (raw, push, fit) = (e_raw / n, e_push / n, e_fit / n);
        println!("centre error: raw {raw:.3} m, pushed back {push:.3} m, circle fit {fit:.3} m");
        assert!(fit < push && push < raw);
        assert!(fit < 0.03);
    }

    #[test]
    fn finds_the_persons_centre_within_a_few_cm() {
        let g = corridor(12.0, 3.0);
        let person = Point2::new(4.0, 0.4);
        let robot = Pose2::new(0.0, -0.3, 0.2);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let noise = Normal::new(0.0, 0.01).unwrap();
        let s = scan(&g, robot, &[(person, 0.22)], 720, |_| {
            noise.sample(&mut rng)
        });
        let cl = Clusterer::default().cluster(&s, robot, &g);
        let people: Vec<&Cluster> = cl.iter().filter(|c| c.is_person()).collect();
        assert_eq!(
            people.len(),
            1,
            "{:?}",
            cl.iter().map(|c| (c.kind, c.centre)).collect::<Vec<_>>()
        );
        assert!(
            people[0].centre.distance(person) < 0.05,
            "{:?}",
            people[0].centre
        );
        let i = nearest_to_seed(&cl, person + Point2::new(0.3, 0.2), 0.5).unwrap();
        assert_eq!(cl[i].centre, people[0].centre);
        assert!(nearest_to_seed(&cl, person + Point2::new(0.6, 0.0), 0.5).is_none());
    }

    #[test]
    fn person_against_a_wall_is_found_and_the_wall_is_not_a_person() {
        let g = corridor(12.0, 3.0);
        // Wall surface at y = 1.45 (top row of cells spans 1.45–1.5); the person touches it.
        let person = Point2::new(5.0, 1.45 - 0.22);
        let robot = Pose2::new(0.0, 0.0, 0.0);
        let s = scan(&g, robot, &[(person, 0.22)], 720, |_| 0.0);
        let cl = Clusterer::default().cluster(&s, robot, &g);
        let people: Vec<&Cluster> = cl.iter().filter(|c| c.is_person()).collect();
        assert_eq!(
            people.len(),
            1,
            "{:?}",
            cl.iter()
                .map(|c| (c.kind, c.centre, c.points.len()))
                .collect::<Vec<_>>()
        );
        assert!(
            people[0].centre.distance(person) < 0.06,
            "{:?}",
            people[0].centre
        );
        assert!(cl.iter().any(|c| c.kind == ClusterKind::Wall));
        // Without the person, nothing person-like remains.
        let empty = scan(&g, robot, &[], 720, |_| 0.0);
        let cl = Clusterer::default().cluster(&empty, robot, &g);
        assert!(
            cl.iter().all(|c| !c.is_person()),
            "{:?}",
            cl.iter()
                .filter(|c| c.is_person())
                .map(|c| c.centre)
                .collect::<Vec<_>>()
        );
    }

    #[test]
    fn wrap_around_joins_the_cluster_behind_the_robot() {
        let g = open_grid();
        // A person straight behind: beams near ±π.
        let person = Point2::new(-3.0, 0.0);
        let s = scan(&g, Pose2::IDENTITY, &[(person, 0.22)], 720, |_| 0.0);
        let cl = Clusterer::default().cluster(&s, Pose2::IDENTITY, &g);
        assert_eq!(cl.len(), 1, "split across the seam");
        assert!(cl[0].centre.distance(person) < 0.03);
    }

    #[test]
    fn hostile_scans_give_no_clusters_and_no_panic() {
        let g = open_grid();
        let mut s = scan(
            &g,
            Pose2::IDENTITY,
            &[(Point2::new(2.0, 0.0), 0.2)],
            360,
            |_| 0.0,
        );
        for (i, r) in s.ranges.iter_mut().enumerate() {
            if i % 3 == 0 {
                *r = f32::NAN;
            }
        }
        let _ = Clusterer::default().cluster(&s, Pose2::IDENTITY, &g);
        s.angle_increment = f64::NAN;
        assert!(Clusterer::default()
            .cluster(&s, Pose2::IDENTITY, &g)
            .is_empty());
        s.angle_increment = 0.01;
        s.ranges.clear();
        assert!(Clusterer::default()
            .cluster(&s, Pose2::IDENTITY, &g)
            .is_empty());
        assert!(Clusterer::default()
            .cluster(&s, Pose2::new(f64::NAN, 0.0, 0.0), &g)
            .is_empty());
    }
}
