//! Procedural buildings: a lattice of junctions joined by orthogonal corridors, thinned to a
//! connected graph, with dead-end spurs. Deterministic from the seed (ChaCha8).
//!
//! - `Grid` style: a random spanning tree of the lattice (randomised Kruskal) plus a
//!   `loop_fraction` of the remaining lattice edges, each of which closes a loop → T and X
//!   junctions, corners, dead ends and loops.
//! - `Tree` style: a depth-first random spanning tree (long winding corridors, no loops).
//!
//! Both then add dead-end spurs at a `dead_end_fraction` of the junctions, along a direction
//! with no corridor, short enough to keep ≥ 1 m of wall to anything else.

use crate::error::MapError;
use crate::world::World;
use crate::worlds::{Corridor, CorridorLayout, LayoutNode};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use tagalong_core::{Point2, TopoMap, WalkingSide, MAX_GRID_CELLS};

/// How the junction lattice is thinned.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BuildingStyle {
    /// Spanning tree plus loops.
    #[default]
    Grid,
    /// Spanning tree only (plus spurs).
    Tree,
}

/// Parameters of [`generate_building`]. Values outside the documented ranges are clamped
/// (non-finite ones take the default), so any input gives a valid building.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BuildingParams {
    /// RNG seed; the same seed gives the same building bit for bit. Default 0.
    /// (Written as a decimal string above 2^63 − 1, which TOML integers cannot hold.)
    #[serde(with = "crate::seed")]
    pub seed: u64,
    /// Default `Grid`.
    pub style: BuildingStyle,
    /// Junction columns, 2–1000. Default 5.
    pub cols: usize,
    /// Junction rows, 1–1000. Default 4.
    pub rows: usize,
    /// Mean distance between neighbouring junctions, m, 8–15 (each gap varies ±15 %).
    /// Default 12 (5 × 4 junctions → a building of about 55 × 45 m).
    pub spacing_m: f64,
    /// Corridor width range [min, max], m, within 1.0–3.0; one width per lattice row and
    /// column. Default [2.0, 2.5] (the paper's corridors, §IV-B).
    pub corridor_width_m: [f64; 2],
    /// `Grid` style: the fraction (0–1) of non-tree lattice edges kept, each a loop.
    /// Ignored by `Tree`. Default 0.35.
    pub loop_fraction: f64,
    /// The fraction (0–1) of junctions given a dead-end spur where a free direction exists.
    /// Default 0.25.
    pub dead_end_fraction: f64,
    /// Grid resolution, m per cell, 0.01–0.2. Default 0.05.
    pub resolution: f64,
    /// Default left, as in the paper.
    pub walking_side: WalkingSide,
}

impl Default for BuildingParams {
    fn default() -> Self {
        Self {
            seed: 0,
            style: BuildingStyle::Grid,
            cols: 5,
            rows: 4,
            spacing_m: 12.0,
            corridor_width_m: [2.0, 2.5],
            loop_fraction: 0.35,
            dead_end_fraction: 0.25,
            resolution: 0.05,
            walking_side: WalkingSide::Left,
        }
    }
}

impl BuildingParams {
    /// The parameters actually used: clamped to the documented ranges.
    pub fn sanitized(&self) -> BuildingParams {
        let d = BuildingParams::default();
        let fin = |v: f64, def: f64| if v.is_finite() { v } else { def };
        let mut w = [
            fin(self.corridor_width_m[0], d.corridor_width_m[0]),
            fin(self.corridor_width_m[1], d.corridor_width_m[1]),
        ];
        w = [w[0].clamp(1.0, 3.0), w[1].clamp(1.0, 3.0)];
        if w[0] > w[1] {
            w.swap(0, 1);
        }
        BuildingParams {
            seed: self.seed,
            style: self.style,
            cols: self.cols.clamp(2, 1000),
            rows: self.rows.clamp(1, 1000),
            spacing_m: fin(self.spacing_m, d.spacing_m).clamp(8.0, 15.0),
            corridor_width_m: w,
            loop_fraction: fin(self.loop_fraction, d.loop_fraction).clamp(0.0, 1.0),
            dead_end_fraction: fin(self.dead_end_fraction, d.dead_end_fraction).clamp(0.0, 1.0),
            resolution: fin(self.resolution, d.resolution).clamp(0.01, 0.2),
            walking_side: self.walking_side,
        }
    }
}

/// Wall kept between a spur's carved end and any other corridor, m.
const SPUR_CLEARANCE_M: f64 = 1.0;
/// Occupied band around the building, m (beyond it the grid is unknown).
const OUTER_WALL_M: f64 = 1.0;
/// Unknown border around the outer wall, m.
const BORDER_M: f64 = 1.0;

struct UnionFind(Vec<usize>);

impl UnionFind {
    fn find(&mut self, mut a: usize) -> usize {
        while self.0[a] != a {
            self.0[a] = self.0[self.0[a]];
            a = self.0[a];
        }
        a
    }

    fn union(&mut self, a: usize, b: usize) -> bool {
        let (ra, rb) = (self.find(a), self.find(b));
        self.0[ra] = rb;
        ra != rb
    }
}

/// The building as corridors (before rasterisation), from sanitized parameters.
pub fn building_layout(params: &BuildingParams) -> CorridorLayout {
    let p = params.sanitized();
    let mut rng = ChaCha8Rng::seed_from_u64(p.seed);
    let (cols, rows) = (p.cols, p.rows);
    let at = |i: usize, j: usize| j * cols + i;

    // Lattice lines: positions with ±15 % gaps, one width per line.
    let line = |n: usize, rng: &mut ChaCha8Rng| {
        let mut pos = vec![0.0; n];
        for k in 1..n {
            pos[k] = pos[k - 1] + p.spacing_m * rng.gen_range(0.85..=1.15);
        }
        pos
    };
    let xs = line(cols, &mut rng);
    let ys = line(rows, &mut rng);
    let width = |rng: &mut ChaCha8Rng| {
        let [lo, hi] = p.corridor_width_m;
        if hi > lo {
            rng.gen_range(lo..=hi)
        } else {
            lo
        }
    };
    let col_w: Vec<f64> = (0..cols).map(|_| width(&mut rng)).collect();
    let row_w: Vec<f64> = (0..rows).map(|_| width(&mut rng)).collect();

    // Lattice edges: horizontal (i, j)–(i+1, j) and vertical (i, j)–(i, j+1).
    let mut edges: Vec<(usize, usize)> = Vec::with_capacity(2 * cols * rows);
    for j in 0..rows {
        for i in 0..cols {
            if i + 1 < cols {
                edges.push((at(i, j), at(i + 1, j)));
            }
            if j + 1 < rows {
                edges.push((at(i, j), at(i, j + 1)));
            }
        }
    }
    let n = cols * rows;
    let mut keep = vec![false; edges.len()];
    match p.style {
        BuildingStyle::Grid => {
            let mut order: Vec<usize> = (0..edges.len()).collect();
            order.shuffle(&mut rng);
            let mut uf = UnionFind((0..n).collect());
            let mut rest = Vec::new();
            for e in order {
                if uf.union(edges[e].0, edges[e].1) {
                    keep[e] = true;
                } else {
                    rest.push(e);
                }
            }
            for e in rest {
                if rng.gen_bool(p.loop_fraction) {
                    keep[e] = true;
                }
            }
        }
        BuildingStyle::Tree => {
            // Iterative randomised depth-first search over the lattice.
            let mut edge_of = vec![[usize::MAX; 4]; n]; // +x, −x, +y, −y
            for (e, &(a, b)) in edges.iter().enumerate() {
                if b == a + 1 {
                    edge_of[a][0] = e;
                    edge_of[b][1] = e;
                } else {
                    edge_of[a][2] = e;
                    edge_of[b][3] = e;
                }
            }
            let mut seen = vec![false; n];
            let start = rng.gen_range(0..n);
            seen[start] = true;
            let mut stack = vec![start];
            while let Some(&v) = stack.last() {
                let mut options: Vec<(usize, usize)> = edge_of[v]
                    .iter()
                    .filter(|&&e| e != usize::MAX)
                    .map(|&e| {
                        (
                            e,
                            if edges[e].0 == v {
                                edges[e].1
                            } else {
                                edges[e].0
                            },
                        )
                    })
                    .filter(|&(_, u)| !seen[u])
                    .collect();
                if options.is_empty() {
                    stack.pop();
                    continue;
                }
                let (e, u) = options.swap_remove(rng.gen_range(0..options.len()));
                keep[e] = true;
                seen[u] = true;
                stack.push(u);
            }
        }
    }

    let mut nodes: Vec<LayoutNode> = (0..n)
        .map(|k| LayoutNode {
            name: format!("n{}_{}", k % cols, k / cols),
            position: Point2::new(xs[k % cols], ys[k / cols]),
        })
        .collect();
    let mut corridors: Vec<Corridor> = Vec::with_capacity(edges.len() + n / 2);
    let mut used = vec![[false; 4]; n]; // +x, −x, +y, −y
    for (e, &(a, b)) in edges.iter().enumerate() {
        if !keep[e] {
            continue;
        }
        let horizontal = b == a + 1;
        let w = if horizontal {
            row_w[a / cols]
        } else {
            col_w[a % cols]
        };
        corridors.push(Corridor { a, b, width: w });
        if horizontal {
            used[a][0] = true;
            used[b][1] = true;
        } else {
            used[a][2] = true;
            used[b][3] = true;
        }
    }

    // Dead-end spurs along free directions. Inside the lattice a spur may meet one from the
    // neighbour, so each takes at most half the gap left after widths and clearance.
    let w_max = p.corridor_width_m[1];
    let mut spurs = 0usize;
    for k in 0..n {
        let (i, j) = (k % cols, k / cols);
        let free: Vec<usize> = (0..4).filter(|&d| !used[k][d]).collect();
        if free.is_empty() || !rng.gen_bool(p.dead_end_fraction) {
            continue;
        }
        let d = free[rng.gen_range(0..free.len())];
        let gap = match d {
            0 => (i + 1 < cols).then(|| xs[i + 1] - xs[i]),
            1 => (i > 0).then(|| xs[i] - xs[i - 1]),
            2 => (j + 1 < rows).then(|| ys[j + 1] - ys[j]),
            _ => (j > 0).then(|| ys[j] - ys[j - 1]),
        };
        let wanted = p.spacing_m * rng.gen_range(0.25..=0.4);
        let len = match gap {
            Some(g) => wanted.min(0.5 * (g - w_max - SPUR_CLEARANCE_M)),
            None => wanted,
        };
        if len < 1.5 {
            continue;
        }
        let dir = [
            Point2::new(1.0, 0.0),
            Point2::new(-1.0, 0.0),
            Point2::new(0.0, 1.0),
            Point2::new(0.0, -1.0),
        ][d];
        let w = if d < 2 { row_w[j] } else { col_w[i] };
        nodes.push(LayoutNode {
            name: format!("s{spurs}"),
            position: nodes[k].position + dir * len,
        });
        corridors.push(Corridor {
            a: k,
            b: nodes.len() - 1,
            width: w,
        });
        used[k][d] = true;
        spurs += 1;
    }

    // Shift so the building starts at the border, and size the grid to it.
    let (mut lo, mut hi) = (
        Point2::new(f64::INFINITY, f64::INFINITY),
        Point2::new(f64::NEG_INFINITY, f64::NEG_INFINITY),
    );
    for c in &corridors {
        let e = 0.5 * c.width;
        for q in [nodes[c.a].position, nodes[c.b].position] {
            lo = Point2::new(lo.x.min(q.x - e), lo.y.min(q.y - e));
            hi = Point2::new(hi.x.max(q.x + e), hi.y.max(q.y + e));
        }
    }
    if !lo.is_finite() {
        lo = Point2::ZERO;
        hi = Point2::ZERO;
    }
    let margin = OUTER_WALL_M + BORDER_M;
    let shift = Point2::new(margin, margin) - lo;
    for node in &mut nodes {
        node.position = node.position + shift;
    }
    let round_up = |m: f64| (m / p.resolution).ceil() * p.resolution;
    CorridorLayout {
        name: format!(
            "gen-{}-{}",
            if p.style == BuildingStyle::Grid {
                "grid"
            } else {
                "tree"
            },
            p.seed
        ),
        walking_side: p.walking_side,
        resolution: p.resolution,
        size_m: (
            round_up(hi.x - lo.x + 2.0 * margin),
            round_up(hi.y - lo.y + 2.0 * margin),
        ),
        outer_wall_m: OUTER_WALL_M,
        nodes,
        corridors,
    }
}

/// A building: carved occupancy grid and its topological map (lanes both ways, node kinds
/// from degree and angle). The grid grows with the building's area (0.05 m cells: about
/// 0.4 M cells per 1000 m²); a building whose grid would exceed
/// [`tagalong_core::MAX_GRID_CELLS`] is refused before it is allocated (at 0.05 m cells and
/// the default spacing, about 30 × 30 junctions fit). Use [`generate_topology`] for large
/// graphs.
pub fn generate_building(params: &BuildingParams) -> Result<World, MapError> {
    let p = params.sanitized();
    let too_big = |name: &str, w: f64, h: f64| {
        MapError::Field {
        origin: format!("generated building {name}"),
        field: "cols × rows".to_string(),
        problem: format!(
            "{} × {} junctions at {} m per cell need a grid of at least {w:.0} × {h:.0} cells, over the limit of {MAX_GRID_CELLS} cells (use fewer junctions or a coarser resolution)",
            p.cols, p.rows, p.resolution
        ),
    }
    };
    // The lattice spans at least (n − 1) gaps of 0.85 × spacing each way: refuse from the
    // parameters alone, before the layout of a huge lattice is built.
    let span = |n: usize| ((n - 1) as f64 * 0.85 * p.spacing_m / p.resolution).max(1.0);
    let (lo_w, lo_h) = (span(p.cols), span(p.rows));
    let style = if p.style == BuildingStyle::Grid {
        "grid"
    } else {
        "tree"
    };
    if lo_w * lo_h > MAX_GRID_CELLS as f64 {
        return Err(too_big(&format!("gen-{style}-{}", p.seed), lo_w, lo_h));
    }
    let layout = building_layout(params);
    let (w, h) = layout.grid_size();
    if w.checked_mul(h).is_none_or(|n| n > MAX_GRID_CELLS) {
        return Err(too_big(&layout.name, w as f64, h as f64));
    }
    let grid = layout.grid();
    let topo = layout
        .topology(None)
        .expect("generated layouts are valid by construction");
    Ok(World {
        name: layout.name,
        grid,
        topo,
    })
}

/// The topological map of [`generate_building`] without rasterising a grid; a 100 × 100
/// lattice (10 000 junctions) takes milliseconds.
pub fn generate_topology(params: &BuildingParams) -> TopoMap {
    building_layout(params)
        .topology(None)
        .expect("generated layouts are valid by construction")
}
