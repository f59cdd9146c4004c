//! Buildings described by their corridors, and the built-in worlds.
//!
//! A [`CorridorLayout`] lists nodes on corridor centre lines and straight corridors between
//! them. [`CorridorLayout::to_world`] carves it: the building envelope (corridors plus an
//! outer wall band) is occupied, each corridor rectangle (extended by half its width past
//! both end nodes, so corners and dead ends are square) is free, and everything beyond the
//! envelope is unknown. The topological map gets one lane each way per corridor, node kinds
//! from degree and angle (§III-D: intersections, corners, ends).

use crate::error::MapError;
use crate::world::World;
use tagalong_core::{
    CellIndex, LaneSpec, NodeKind, OccupancyGrid, OccupancyState, Point2, Pose2, TopoMap, TopoNode,
    WalkingSide,
};

/// A node on a corridor centre line.
#[derive(Debug, Clone, PartialEq)]
pub struct LayoutNode {
    pub name: String,
    /// Map frame, m.
    pub position: Point2,
}

/// A straight corridor between two nodes (indices into `CorridorLayout::nodes`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Corridor {
    pub a: usize,
    pub b: usize,
    /// Wall-to-wall width, m.
    pub width: f64,
}

/// A building as a set of corridors, before rasterisation.
#[derive(Debug, Clone, PartialEq)]
pub struct CorridorLayout {
    pub name: String,
    pub walking_side: WalkingSide,
    /// m per cell.
    pub resolution: f64,
    /// Grid size (width, height), m; the grid origin is the map origin (0, 0, 0).
    pub size_m: (f64, f64),
    /// Thickness of the occupied band kept around the corridors' bounding box, m (≥ 0.2).
    pub outer_wall_m: f64,
    pub nodes: Vec<LayoutNode>,
    pub corridors: Vec<Corridor>,
}

/// Node kinds from the corridor graph: degree ≥ 3 → intersection, 1 → end, 2 → corner unless
/// the two corridors are (within 20°) in line, which makes a waypoint; 0 → waypoint.
pub fn classify_nodes(positions: &[Point2], edges: &[(usize, usize)]) -> Vec<NodeKind> {
    let mut nbrs: Vec<Vec<usize>> = vec![Vec::new(); positions.len()];
    for &(a, b) in edges {
        if a != b {
            if !nbrs[a].contains(&b) {
                nbrs[a].push(b);
            }
            if !nbrs[b].contains(&a) {
                nbrs[b].push(a);
            }
        }
    }
    let straight_cos = -(20f64.to_radians().cos());
    nbrs.iter()
        .enumerate()
        .map(|(i, nb)| match nb.len() {
            0 => NodeKind::Waypoint,
            1 => NodeKind::End,
            2 => {
                let u = (positions[nb[0]] - positions[i]).normalized();
                let v = (positions[nb[1]] - positions[i]).normalized();
                match (u, v) {
                    (Some(u), Some(v)) if u.dot(v) > straight_cos => NodeKind::Corner,
                    _ => NodeKind::Waypoint,
                }
            }
            _ => NodeKind::Intersection,
        })
        .collect()
}

impl CorridorLayout {
    /// The topological map: nodes with kinds from the corridor graph, lanes `a → b`, `b → a`
    /// per corridor (in corridor order, so the file writes them as `corridors`).
    pub fn topology(&self, grid: Option<&OccupancyGrid>) -> Result<TopoMap, MapError> {
        let positions: Vec<Point2> = self.nodes.iter().map(|n| n.position).collect();
        let edges: Vec<(usize, usize)> = self.corridors.iter().map(|c| (c.a, c.b)).collect();
        let origin = format!("layout {}", self.name);
        if let Some((j, _)) = edges
            .iter()
            .enumerate()
            .find(|(_, &(a, b))| a >= positions.len() || b >= positions.len())
        {
            return Err(MapError::field(
                &origin,
                format!("corridors[{j}]"),
                "node index out of range",
            ));
        }
        let kinds = classify_nodes(&positions, &edges);
        let nodes = self
            .nodes
            .iter()
            .zip(kinds)
            .map(|(n, kind)| TopoNode {
                name: n.name.clone(),
                position: n.position,
                kind,
            })
            .collect();
        let mut lanes = Vec::with_capacity(2 * self.corridors.len());
        for c in &self.corridors {
            let (a, b) = (self.nodes[c.a].name.clone(), self.nodes[c.b].name.clone());
            lanes.push(LaneSpec {
                from: a.clone(),
                to: b.clone(),
                width: c.width,
            });
            lanes.push(LaneSpec {
                from: b,
                to: a,
                width: c.width,
            });
        }
        TopoMap::build(self.walking_side, nodes, lanes, grid)
            .map_err(|source| MapError::Topo { origin, source })
    }

    /// Rasterise the corridors into an occupancy grid (see the module docs).
    /// The grid's size in cells (width, height), as [`Self::grid`] will allocate it.
    pub fn grid_size(&self) -> (usize, usize) {
        let res = self.resolution;
        let w = (self.size_m.0 / res).round().max(1.0) as usize;
        let h = (self.size_m.1 / res).round().max(1.0) as usize;
        (w, h)
    }

    pub fn grid(&self) -> OccupancyGrid {
        let res = self.resolution;
        let (w, h) = self.grid_size();
        let mut grid = OccupancyGrid::new(w, h, res, Pose2::IDENTITY, OccupancyState::Unknown);
        let rects: Vec<Rect> = self
            .corridors
            .iter()
            .filter_map(|c| {
                Rect::new(
                    self.nodes.get(c.a)?.position,
                    self.nodes.get(c.b)?.position,
                    c.width,
                )
            })
            .collect();
        if rects.is_empty() {
            return grid;
        }
        // Envelope: bounding box of all corridors plus the outer wall, occupied.
        let (mut lo, mut hi) = (
            Point2::new(f64::INFINITY, f64::INFINITY),
            Point2::new(f64::NEG_INFINITY, f64::NEG_INFINITY),
        );
        for r in &rects {
            let (a, b) = r.bbox();
            lo = Point2::new(lo.x.min(a.x), lo.y.min(a.y));
            hi = Point2::new(hi.x.max(b.x), hi.y.max(b.y));
        }
        let wall = self.outer_wall_m.max(0.0);
        let env_lo = Point2::new(lo.x - wall, lo.y - wall);
        let env_hi = Point2::new(hi.x + wall, hi.y + wall);
        for (c, _) in cells_in(&grid, env_lo, env_hi) {
            grid.set(c, OccupancyState::Occupied);
        }
        for r in &rects {
            carve(&mut grid, r);
        }
        // Door recesses on alternating sides: real corridors are not featureless tubes, and
        // a featureless corridor is unobservable along its axis for AMCL's scan matching.
        for (k, r) in rects.iter().enumerate() {
            let n = r.dir.perp_left();
            let mut side = if k % 2 == 0 { 1.0 } else { -1.0 };
            let mut t = DOOR_END_CLEARANCE_M;
            while t + DOOR_END_CLEARANCE_M <= r.len {
                let centre = r.a + r.dir * t + n * (side * (r.half + 0.5 * DOOR_DEPTH_M));
                let half_len = 0.5 * (DOOR_WIDTH_M - DOOR_DEPTH_M);
                let behind = n * (side * (0.5 * DOOR_DEPTH_M + MIN_WALL_BEHIND_DOOR_M));
                let wall_stays = (-2..=2).all(|j| {
                    let along = r.dir * (0.5 * DOOR_WIDTH_M * j as f64 / 2.0);
                    grid.state_at(centre + along + behind) == OccupancyState::Occupied
                });
                if let (true, Some(niche)) = (
                    wall_stays,
                    Rect::new(
                        centre - r.dir * half_len,
                        centre + r.dir * half_len,
                        DOOR_DEPTH_M,
                    ),
                ) {
                    carve(&mut grid, &niche);
                }
                t += DOOR_SPACING_M;
                side = -side;
            }
        }
        grid
    }

    /// Grid and topological map together; the topology is validated against the grid.
    pub fn to_world(&self) -> Result<World, MapError> {
        let grid = self.grid();
        let topo = self.topology(Some(&grid))?;
        Ok(World {
            name: self.name.clone(),
            grid,
            topo,
        })
    }
}

/// Every cell (and its centre) whose centre lies in the box `lo`–`hi`; layouts use an
/// identity grid origin.
fn cells_in(
    grid: &OccupancyGrid,
    lo: Point2,
    hi: Point2,
) -> impl Iterator<Item = (CellIndex, Point2)> {
    let res = grid.resolution;
    let range = |l: f64, h: f64, n: usize| {
        let i0 = (l / res - 0.5).ceil().max(0.0);
        let i1 = (h / res - 0.5).floor().min(n as f64 - 1.0);
        if i1 >= i0 {
            i0 as usize..i1 as usize + 1
        } else {
            0..0
        }
    };
    let xs = range(lo.x, hi.x, grid.width);
    let ys = range(lo.y, hi.y, grid.height);
    ys.flat_map(move |iy| {
        xs.clone().map(move |ix| {
            (
                CellIndex { ix, iy },
                Point2::new((ix as f64 + 0.5) * res, (iy as f64 + 0.5) * res),
            )
        })
    })
}

/// A corridor's free rectangle: the centre line extended by half the width at both ends.
struct Rect {
    a: Point2,
    dir: Point2,
    len: f64,
    half: f64,
}

/// Door recesses: spacing along a corridor, width, depth, and how far from a corridor's ends
/// the first and last may be, m; and the wall that must remain behind a recess, m.
const DOOR_SPACING_M: f64 = 6.0;
const DOOR_WIDTH_M: f64 = 1.0;
const DOOR_DEPTH_M: f64 = 0.3;
const DOOR_END_CLEARANCE_M: f64 = 3.0;
const MIN_WALL_BEHIND_DOOR_M: f64 = 0.25;

/// Mark the cells inside `r` free.
fn carve(grid: &mut OccupancyGrid, r: &Rect) {
    let (a, b) = r.bbox();
    let free: Vec<CellIndex> = cells_in(grid, a, b)
        .filter(|&(_, p)| r.contains(p))
        .map(|(c, _)| c)
        .collect();
    for c in free {
        grid.set(c, OccupancyState::Free);
    }
}

impl Rect {
    fn new(a: Point2, b: Point2, width: f64) -> Option<Rect> {
        let dir = (b - a).normalized()?;
        (width.is_finite() && width > 0.0).then(|| Rect {
            a,
            dir,
            len: a.distance(b),
            half: 0.5 * width,
        })
    }

    fn contains(&self, p: Point2) -> bool {
        let d = p - self.a;
        let t = d.dot(self.dir);
        let s = d.dot(self.dir.perp_left());
        t > -self.half && t < self.len + self.half && s.abs() < self.half
    }

    fn bbox(&self) -> (Point2, Point2) {
        let n = self.dir.perp_left() * self.half;
        let e = self.dir * self.half;
        let corners = [
            self.a - e + n,
            self.a - e - n,
            self.a + self.dir * self.len + e + n,
            self.a + self.dir * self.len + e - n,
        ];
        let lo = corners
            .iter()
            .fold(Point2::new(f64::INFINITY, f64::INFINITY), |m, c| {
                Point2::new(m.x.min(c.x), m.y.min(c.y))
            });
        let hi = corners
            .iter()
            .fold(Point2::new(f64::NEG_INFINITY, f64::NEG_INFINITY), |m, c| {
                Point2::new(m.x.max(c.x), m.y.max(c.y))
            });
        (lo, hi)
    }
}

/// The paper's building (§IV-B), as corridors: long orthogonal corridors 2.0–2.5 m wide, five
/// three-way intersections, four corners, three dead ends and two loops, in a 60 × 40 m map
/// at 0.05 m. People keep left.
///
/// ```text
///  C4 ───────────── J4 ──────── J5 ── E3        y = 34
///  │                │           │
///  J2 ── E2         J3 ──────── C3              y = 20      E1 (55, 26)
///  │                │                                       │
///  C1 ───────────── J1 ──────────────────────── C2          y = 5
///  x=5              x=30        x=45    x=52    x=55
/// ```
pub fn paper_layout() -> CorridorLayout {
    let pts: [(&str, f64, f64); 12] = [
        ("C1", 5.0, 5.0),
        ("J1", 30.0, 5.0),
        ("C2", 55.0, 5.0),
        ("E1", 55.0, 26.0),
        ("J2", 5.0, 20.0),
        ("E2", 16.0, 20.0),
        ("J3", 30.0, 20.0),
        ("C3", 45.0, 20.0),
        ("C4", 5.0, 34.0),
        ("J4", 30.0, 34.0),
        ("J5", 45.0, 34.0),
        ("E3", 52.0, 34.0),
    ];
    let nodes: Vec<LayoutNode> = pts
        .iter()
        .map(|&(n, x, y)| LayoutNode {
            name: n.to_string(),
            position: Point2::new(x, y),
        })
        .collect();
    let idx = |name: &str| {
        pts.iter()
            .position(|p| p.0 == name)
            .expect("paper node name")
    };
    let corridors = [
        ("C1", "J1", 2.4),
        ("J1", "C2", 2.4),
        ("C2", "E1", 2.2),
        ("C1", "J2", 2.2),
        ("J2", "C4", 2.2),
        ("J2", "E2", 2.0),
        ("J1", "J3", 2.5),
        ("J3", "J4", 2.5),
        ("J3", "C3", 2.2),
        ("C3", "J5", 2.2),
        ("C4", "J4", 2.2),
        ("J4", "J5", 2.2),
        ("J5", "E3", 2.0),
    ]
    .iter()
    .map(|&(a, b, width)| Corridor {
        a: idx(a),
        b: idx(b),
        width,
    })
    .collect();
    CorridorLayout {
        name: "paper".to_string(),
        walking_side: WalkingSide::Left,
        resolution: 0.05,
        size_m: (60.0, 40.0),
        outer_wall_m: 1.0,
        nodes,
        corridors,
    }
}
