//! A bucket grid over the lanes' boxes, so that locating a person on a 10 000-node map does
//! not scan every lane. Built once per map; a predictor keeps it while the map it is handed
//! keeps the same fingerprint.

use tagalong_core::{LaneId, Point2, TopoMap};

/// Bucket size the predictors index maps with, m.
pub const INDEX_CELL_M: f64 = 10.0;

/// Cheap identity of a map: sizes, the lane storage's address, and a sample of its geometry.
#[derive(Debug, Clone, Copy, PartialEq)]
struct MapKey {
    nodes: usize,
    lanes: usize,
    lanes_addr: usize,
    checksum: f64,
}

impl MapKey {
    fn of(map: &TopoMap) -> Self {
        let n = map.lanes.len();
        let stride = (n / 64).max(1);
        let checksum = (0..n)
            .step_by(stride)
            .map(|i| {
                let (a, b) = map.lane_centerline(i);
                a.x + 3.0 * a.y + 5.0 * b.x + 7.0 * b.y + 11.0 * map.lanes[i].width
            })
            .sum();
        Self {
            nodes: map.nodes.len(),
            lanes: n,
            lanes_addr: map.lanes.as_ptr() as usize,
            checksum,
        }
    }
}

/// Lanes bucketed by the cells their centre-line boxes overlap.
#[derive(Debug, Clone)]
pub struct LaneIndex {
    key: MapKey,
    origin: Point2,
    /// m
    cell: f64,
    nx: usize,
    ny: usize,
    /// Compressed rows: lanes of cell `c` are `lanes[starts[c]..starts[c + 1]]`.
    starts: Vec<usize>,
    lanes: Vec<LaneId>,
    /// Largest |walking-line offset|, m.
    max_offset: f64,
}

impl LaneIndex {
    /// Index `map` with square cells of `cell_m` metres (at most 512 × 512 cells).
    /// The index cached in `slot`, rebuilt (with `INDEX_CELL_M` cells) when it was built for
    /// another map.
    pub fn cached<'a>(slot: &'a mut Option<LaneIndex>, map: &TopoMap) -> &'a LaneIndex {
        if !slot.as_ref().is_some_and(|i| i.matches(map)) {
            *slot = Some(LaneIndex::build(map, INDEX_CELL_M));
        }
        slot.get_or_insert_with(|| LaneIndex::build(map, INDEX_CELL_M))
    }

    pub fn build(map: &TopoMap, cell_m: f64) -> Self {
        let (mut lo, mut hi) = (
            Point2::new(f64::MAX, f64::MAX),
            Point2::new(f64::MIN, f64::MIN),
        );
        for n in &map.nodes {
            lo = Point2::new(lo.x.min(n.position.x), lo.y.min(n.position.y));
            hi = Point2::new(hi.x.max(n.position.x), hi.y.max(n.position.y));
        }
        if !(lo.is_finite() && hi.is_finite()) {
            lo = Point2::ZERO;
            hi = Point2::ZERO;
        }
        let span = (hi.x - lo.x).max(hi.y - lo.y).max(1.0);
        let cell = cell_m.max(span / 512.0).max(0.1);
        let nx = ((hi.x - lo.x) / cell).floor() as usize + 1;
        let ny = ((hi.y - lo.y) / cell).floor() as usize + 1;
        let cell_range = |a: f64, b: f64, o: f64, n: usize| {
            let i0 = (((a.min(b) - o) / cell).floor().max(0.0) as usize).min(n - 1);
            let i1 = (((a.max(b) - o) / cell).floor().max(0.0) as usize).min(n - 1);
            i0..=i1
        };
        let mut counts = vec![0usize; nx * ny + 1];
        let mut max_offset: f64 = 0.0;
        let boxes: Vec<_> = (0..map.lanes.len())
            .map(|l| {
                let (a, b) = map.lane_centerline(l);
                max_offset = max_offset.max(map.lane_offset(l).abs());
                (
                    cell_range(a.x, b.x, lo.x, nx),
                    cell_range(a.y, b.y, lo.y, ny),
                )
            })
            .collect();
        for (xs, ys) in &boxes {
            for iy in ys.clone() {
                for ix in xs.clone() {
                    counts[iy * nx + ix + 1] += 1;
                }
            }
        }
        for c in 1..counts.len() {
            counts[c] += counts[c - 1];
        }
        let mut fill = counts.clone();
        let mut lanes = vec![0; counts[nx * ny]];
        for (l, (xs, ys)) in boxes.iter().enumerate() {
            for iy in ys.clone() {
                for ix in xs.clone() {
                    let c = iy * nx + ix;
                    lanes[fill[c]] = l;
                    fill[c] += 1;
                }
            }
        }
        Self {
            key: MapKey::of(map),
            origin: lo,
            cell,
            nx,
            ny,
            starts: counts,
            lanes,
            max_offset,
        }
    }

    /// Whether this index was built for (a map looking exactly like) `map`.
    pub fn matches(&self, map: &TopoMap) -> bool {
        self.key == MapKey::of(map)
    }

    /// The lanes whose centre line may pass within `radius` m of `p` (plus the walking-line
    /// offset), ascending and each once.
    pub fn lanes_near(&self, p: Point2, radius: f64, out: &mut Vec<LaneId>) {
        out.clear();
        if !p.is_finite() || !radius.is_finite() {
            return;
        }
        let r = radius.max(0.0) + self.max_offset;
        let idx = |v: f64, o: f64, n: usize| {
            ((v - o) / self.cell).floor().clamp(0.0, (n - 1) as f64) as usize
        };
        let (x0, x1) = (
            idx(p.x - r, self.origin.x, self.nx),
            idx(p.x + r, self.origin.x, self.nx),
        );
        let (y0, y1) = (
            idx(p.y - r, self.origin.y, self.ny),
            idx(p.y + r, self.origin.y, self.ny),
        );
        for iy in y0..=y1 {
            for ix in x0..=x1 {
                let c = iy * self.nx + ix;
                out.extend_from_slice(&self.lanes[self.starts[c]..self.starts[c + 1]]);
            }
        }
        out.sort_unstable();
        out.dedup();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tagalong_core::{LaneSpec, NodeKind, TopoNode, WalkingSide};

    #[test]
    fn index_finds_the_same_lanes_as_a_scan() {
        let n = 12;
        let mut nodes = Vec::new();
        let mut lanes = Vec::new();
        for j in 0..n {
            for i in 0..n {
                nodes.push(TopoNode {
                    name: format!("{i}_{j}"),
                    position: Point2::new(4.0 * i as f64, 4.0 * j as f64),
                    kind: NodeKind::Intersection,
                });
                if i + 1 < n {
                    lanes.push(LaneSpec {
                        from: format!("{i}_{j}"),
                        to: format!("{}_{j}", i + 1),
                        width: 2.0,
                    });
                }
                if j + 1 < n {
                    lanes.push(LaneSpec {
                        from: format!("{i}_{j}"),
                        to: format!("{i}_{}", j + 1),
                        width: 2.0,
                    });
                }
            }
        }
        let map = TopoMap::build(WalkingSide::Left, nodes, lanes, None).unwrap();
        let index = LaneIndex::build(&map, 5.0);
        assert!(index.matches(&map));
        let mut near = Vec::new();
        for &(x, y) in &[
            (0.0, 0.0),
            (13.3, 22.1),
            (44.0, 44.0),
            (-3.0, 7.0),
            (21.0, 1.5),
        ] {
            let p = Point2::new(x, y);
            index.lanes_near(p, 2.0, &mut near);
            for l in 0..map.lanes.len() {
                let (a, b) = map.lane_line(l);
                let (d, _) = tagalong_core::point_segment_distance(p, a, b);
                if d <= 2.0 {
                    assert!(near.contains(&l), "lane {l} at {d} m from {p:?} missing");
                }
            }
        }
    }
}
