//! Procedural warehouses that look like the maps a robot gets from SLAM, not like a drawing:
//! a big open hall with rows of racks (repeating aisles), a loading area with loose pallets,
//! walls of uneven thickness with gaps, speckle beside surfaces, rack interiors left unknown
//! (the scanner never saw inside), open shelving seen as dashed lines, and the whole hall a
//! little rotated against the grid (stair-stepped walls). Deterministic from the seed.
//!
//! The topology is the aisle grid: one horizontal lane per aisle (and along the margins and
//! through the loading area), one vertical lane per cross aisle, dead-end spurs into the
//! loading bays. Lanes are validated against the grid like any other world.
//!
//! ```text
//!   ┌──────────────────────────────────────────┐  ← wall, gaps, speckle
//!   │   ▒▒▒▒▒▒▒▒   ▒▒▒▒▒▒▒▒   - - - - -         │  racks (unknown inside) / open shelving
//!   │ ──┼────────────┼───────────┼───── aisle   │
//!   │   ▒▒▒▒▒▒▒▒   ▒▒▒▒▒▒▒▒   - - - - -         │
//!   │ ──┼────────────┼───────────┼───── margin  │
//!   │   │    ▫          │   ▫        │  loading │  pallets, dead-end spurs
//!   └──────────────────────────────────────────┘
//! ```

use crate::error::MapError;
use crate::world::World;
use crate::worlds::classify_nodes;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use tagalong_core::{
    point_segment_distance, CellIndex, LaneSpec, OccupancyGrid, OccupancyState, Point2, Pose2,
    TopoMap, TopoNode, WalkingSide,
};

/// Parameters of [`generate_warehouse`]. Out-of-range values are clamped to the documented
/// ranges (non-finite ones take the default), so any input gives a valid warehouse.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WarehouseParams {
    /// RNG seed. Default 0.
    /// (Written as a decimal string above 2^63 − 1, which TOML integers cannot hold.)
    #[serde(with = "crate::seed")]
    pub seed: u64,
    /// Rack columns along x (blocks separated by cross aisles), 1–6. Default 3.
    pub rack_columns: usize,
    /// Rack rows along y (aisles run between them), 2–8. Default 4.
    pub rack_rows: usize,
    /// Length of one rack, m, 4–12. Default 7.
    pub rack_length_m: f64,
    /// Depth of one rack, m, 0.8–2.5. Default 1.2.
    pub rack_depth_m: f64,
    /// Aisle width between racks, m, 1.8–3.5. Default 2.4.
    pub aisle_width_m: f64,
    /// Width of the cross aisles and margins, m, 2.4–5. Default 3.0.
    pub cross_aisle_m: f64,
    /// Depth of the open loading area below the racks, m, 4–15. Default 7.
    pub loading_depth_m: f64,
    /// Fraction (0–1) of racks drawn as open shelving (dashed lines, see-through). Default 0.4.
    pub open_shelf_fraction: f64,
    /// Pallets scattered in the loading area, 0–40. Default 6.
    pub pallets: usize,
    /// Probability (0–0.2) that a wall or rack-outline cell is missing. Default 0.02.
    pub gap_probability: f64,
    /// Probability (0–0.1) that a free cell within 0.15 m of a surface is speckle. Default 0.01.
    pub speckle_probability: f64,
    /// Rotation of the hall against the grid, degrees, −10–10. Default 1.5.
    pub rotation_deg: f64,
    /// Grid resolution, m per cell, 0.02–0.1. Default 0.05.
    pub resolution: f64,
    /// Default left, as in the paper.
    pub walking_side: WalkingSide,
}

impl Default for WarehouseParams {
    fn default() -> Self {
        Self {
            seed: 0,
            rack_columns: 3,
            rack_rows: 4,
            rack_length_m: 7.0,
            rack_depth_m: 1.2,
            aisle_width_m: 2.4,
            cross_aisle_m: 3.0,
            loading_depth_m: 7.0,
            open_shelf_fraction: 0.4,
            pallets: 6,
            gap_probability: 0.02,
            speckle_probability: 0.01,
            rotation_deg: 1.5,
            resolution: 0.05,
            walking_side: WalkingSide::Left,
        }
    }
}

fn clamp_f(v: f64, lo: f64, hi: f64, default: f64) -> f64 {
    if v.is_finite() {
        v.clamp(lo, hi)
    } else {
        default
    }
}

impl WarehouseParams {
    /// The parameters actually used: clamped to the documented ranges.
    pub fn sanitized(&self) -> WarehouseParams {
        let d = WarehouseParams::default();
        WarehouseParams {
            seed: self.seed,
            rack_columns: self.rack_columns.clamp(1, 6),
            rack_rows: self.rack_rows.clamp(2, 8),
            rack_length_m: clamp_f(self.rack_length_m, 4.0, 12.0, d.rack_length_m),
            rack_depth_m: clamp_f(self.rack_depth_m, 0.8, 2.5, d.rack_depth_m),
            aisle_width_m: clamp_f(self.aisle_width_m, 1.8, 3.5, d.aisle_width_m),
            cross_aisle_m: clamp_f(self.cross_aisle_m, 2.4, 5.0, d.cross_aisle_m),
            loading_depth_m: clamp_f(self.loading_depth_m, 4.0, 15.0, d.loading_depth_m),
            open_shelf_fraction: clamp_f(self.open_shelf_fraction, 0.0, 1.0, d.open_shelf_fraction),
            pallets: self.pallets.min(40),
            gap_probability: clamp_f(self.gap_probability, 0.0, 0.2, d.gap_probability),
            speckle_probability: clamp_f(self.speckle_probability, 0.0, 0.1, d.speckle_probability),
            rotation_deg: clamp_f(self.rotation_deg, -10.0, 10.0, d.rotation_deg),
            resolution: clamp_f(self.resolution, 0.02, 0.1, d.resolution),
            walking_side: self.walking_side,
        }
    }
}

/// Wall thickness range, m; outline thickness of racks and pallets, m; dashed shelving: on and
/// off lengths, m; how far the grid extends beyond the hall, m.
const WALL_THICKNESS_M: [f64; 2] = [0.08, 0.22];
const OUTLINE_M: f64 = 0.08;
const SHELF_ON_M: f64 = 1.4;
const SHELF_OFF_M: f64 = 0.45;
const GRID_MARGIN_M: f64 = 1.0;
/// Speckle only this close to a surface, m (SLAM speckle sits on edges); pallets keep this far
/// from every lane centre line and wall, m; spurs end this far from the bottom wall, m.
const SPECKLE_REACH_M: f64 = 0.15;
const PALLET_CLEARANCE_M: f64 = 1.3;
const SPUR_END_M: f64 = 1.4;

/// An axis-aligned box in the hall frame.
#[derive(Debug, Clone, Copy)]
struct HallBox {
    lo: Point2,
    hi: Point2,
    kind: BoxKind,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum BoxKind {
    /// Closed rack or pallet: outline occupied, interior unknown.
    Solid,
    /// Open shelving: dashed long sides, interior free.
    Shelf,
}

/// The hall in its own frame (x along the racks, y across), before rasterising.
struct Plan {
    size: Point2,
    boxes: Vec<HallBox>,
    /// Lane graph: node positions (hall frame) and corridors (a, b, width).
    nodes: Vec<Point2>,
    corridors: Vec<(usize, usize, f64)>,
}

fn plan(p: &WarehouseParams, rng: &mut ChaCha8Rng) -> Plan {
    let (c, a, rd, len) = (
        p.cross_aisle_m,
        p.aisle_width_m,
        p.rack_depth_m,
        p.rack_length_m,
    );
    let width = c + p.rack_columns as f64 * (len + c);
    let rack_y0 = p.loading_depth_m;
    let rows_top = rack_y0 + p.rack_rows as f64 * rd + (p.rack_rows - 1) as f64 * a;
    let height = rows_top + c;
    let mut boxes = Vec::new();
    for row in 0..p.rack_rows {
        let y0 = rack_y0 + row as f64 * (rd + a);
        for col in 0..p.rack_columns {
            let x0 = c + col as f64 * (len + c);
            let kind = if rng.gen_bool(p.open_shelf_fraction) {
                BoxKind::Shelf
            } else {
                BoxKind::Solid
            };
            boxes.push(HallBox {
                lo: Point2::new(x0, y0),
                hi: Point2::new(x0 + len, y0 + rd),
                kind,
            });
        }
    }
    // Lane grid: verticals at the margins and cross aisles; horizontals through the loading
    // area (1.5 m below the first rack row at most), every aisle and the top margin.
    let xs: Vec<f64> = (0..=p.rack_columns)
        .map(|k| 0.5 * c + k as f64 * (len + c))
        .collect();
    let mut ys = vec![rack_y0 - 0.5 * c];
    for row in 0..p.rack_rows - 1 {
        ys.push(rack_y0 + row as f64 * (rd + a) + rd + 0.5 * a);
    }
    ys.push(rows_top + 0.5 * c);
    let widths: Vec<f64> = (0..ys.len())
        .map(|h| if h == 0 || h + 1 == ys.len() { c } else { a })
        .collect();
    let mut nodes = Vec::new();
    let mut corridors = Vec::new();
    let id = |i: usize, h: usize| h * xs.len() + i;
    for &y in &ys {
        for &x in &xs {
            nodes.push(Point2::new(x, y));
        }
    }
    for (h, &width) in widths.iter().enumerate().take(ys.len()) {
        for i in 0..xs.len() - 1 {
            corridors.push((id(i, h), id(i + 1, h), width));
        }
    }
    for i in 0..xs.len() {
        for h in 0..ys.len() - 1 {
            corridors.push((id(i, h), id(i, h + 1), c));
        }
    }
    // Dead-end spurs into the loading area, between the verticals (so they are real branches).
    let spur_x: Vec<f64> = xs.windows(2).map(|w| 0.5 * (w[0] + w[1])).collect();
    for &x in &spur_x {
        let top = nodes.len();
        nodes.push(Point2::new(x, ys[0]));
        let bottom = nodes.len();
        nodes.push(Point2::new(x, SPUR_END_M));
        corridors.push((top, bottom, c.min(2.6)));
    }
    // Split the bottom horizontal lanes that a spur joins.
    let mut split = Vec::new();
    for (k, &x) in spur_x.iter().enumerate() {
        let top = xs.len() * ys.len() + 2 * k;
        if let Some(j) = corridors.iter().position(|&(u, v, _)| {
            let (pu, pv) = (nodes[u], nodes[v]);
            (pu.y - ys[0]).abs() < 1e-9
                && (pv.y - ys[0]).abs() < 1e-9
                && pu.x.min(pv.x) < x
                && x < pu.x.max(pv.x)
        }) {
            let (u, v, w) = corridors[j];
            corridors[j] = (u, top, w);
            split.push((top, v, w));
        }
    }
    corridors.extend(split);
    // Pallets in the loading area, clear of lanes and walls.
    let segs: Vec<(Point2, Point2)> = corridors
        .iter()
        .map(|&(u, v, _)| (nodes[u], nodes[v]))
        .collect();
    let mut placed = 0;
    for _ in 0..200 * p.pallets.max(1) {
        if placed >= p.pallets {
            break;
        }
        let s = rng.gen_range(0.8..1.3);
        let centre = Point2::new(rng.gen_range(0.0..width), rng.gen_range(0.0..rack_y0));
        let clear_walls = centre.x > PALLET_CLEARANCE_M
            && centre.y > PALLET_CLEARANCE_M
            && centre.x < width - PALLET_CLEARANCE_M
            && centre.y < rack_y0 - 0.5 * c - PALLET_CLEARANCE_M;
        let clear_lanes = segs
            .iter()
            .all(|&(u, v)| point_segment_distance(centre, u, v).0 > PALLET_CLEARANCE_M + 0.5 * s);
        let clear_pallets = boxes.iter().all(|b| {
            let m = Point2::new(0.5 * (b.lo.x + b.hi.x), 0.5 * (b.lo.y + b.hi.y));
            m.distance(centre) > 2.0 * s
        });
        if clear_walls && clear_lanes && clear_pallets {
            boxes.push(HallBox {
                lo: Point2::new(centre.x - 0.5 * s, centre.y - 0.5 * s),
                hi: Point2::new(centre.x + 0.5 * s, centre.y + 0.5 * s),
                kind: BoxKind::Solid,
            });
            placed += 1;
        }
    }
    Plan {
        size: Point2::new(width, height),
        boxes,
        nodes,
        corridors,
    }
}

/// What a hall-frame point is, before noise. `wall_t` gives the wall's thickness along each
/// side (sampled per metre).
fn classify(q: Point2, plan: &Plan, wall_t: &[Vec<f64>; 4]) -> OccupancyState {
    let (w, h) = (plan.size.x, plan.size.y);
    let thick = |side: usize, along: f64| {
        let v = &wall_t[side];
        v[(along.max(0.0) as usize).min(v.len() - 1)]
    };
    let outside = q.x < 0.0 || q.y < 0.0 || q.x > w || q.y > h;
    if outside {
        let in_wall = (q.x < 0.0 && -q.x < thick(0, q.y))
            || (q.x > w && q.x - w < thick(1, q.y))
            || (q.y < 0.0 && -q.y < thick(2, q.x))
            || (q.y > h && q.y - h < thick(3, q.x));
        let within_band = q.x > -WALL_THICKNESS_M[1]
            && q.y > -WALL_THICKNESS_M[1]
            && q.x < w + WALL_THICKNESS_M[1]
            && q.y < h + WALL_THICKNESS_M[1];
        return if in_wall && within_band {
            OccupancyState::Occupied
        } else {
            OccupancyState::Unknown
        };
    }
    for b in &plan.boxes {
        if q.x < b.lo.x || q.y < b.lo.y || q.x > b.hi.x || q.y > b.hi.y {
            continue;
        }
        let edge = (q.x - b.lo.x)
            .min(b.hi.x - q.x)
            .min(q.y - b.lo.y)
            .min(b.hi.y - q.y);
        return match b.kind {
            BoxKind::Solid if edge < OUTLINE_M => OccupancyState::Occupied,
            BoxKind::Solid => OccupancyState::Unknown,
            BoxKind::Shelf => {
                let long_side = (q.y - b.lo.y).min(b.hi.y - q.y) < OUTLINE_M;
                let phase = (q.x - b.lo.x).rem_euclid(SHELF_ON_M + SHELF_OFF_M);
                if long_side && phase < SHELF_ON_M {
                    OccupancyState::Occupied
                } else {
                    OccupancyState::Free
                }
            }
        };
    }
    OccupancyState::Free
}

/// The warehouse as a world: grid and validated lanes (map frame = the grid's frame).
pub fn generate_warehouse(params: &WarehouseParams) -> Result<World, MapError> {
    let p = params.sanitized();
    let mut rng = ChaCha8Rng::seed_from_u64(p.seed ^ 0x5741_5245_484f_5553);
    let plan = plan(&p, &mut rng);
    let wall_t: [Vec<f64>; 4] = [plan.size.y, plan.size.y, plan.size.x, plan.size.x].map(|l| {
        (0..=l.ceil() as usize)
            .map(|_| rng.gen_range(WALL_THICKNESS_M[0]..WALL_THICKNESS_M[1]))
            .collect()
    });
    // map_from_hall: rotate about the hall's centre, then shift so the hall (and its walls)
    // sit GRID_MARGIN_M inside the grid.
    let theta = p.rotation_deg.to_radians();
    let centre = plan.size * 0.5;
    let rot = Pose2::new(0.0, 0.0, theta);
    let pad = WALL_THICKNESS_M[1];
    let corners = [
        Point2::new(-pad, -pad),
        Point2::new(plan.size.x + pad, -pad),
        Point2::new(-pad, plan.size.y + pad),
        Point2::new(plan.size.x + pad, plan.size.y + pad),
    ]
    .map(|k| rot * (k - centre));
    let lo = corners
        .iter()
        .fold(Point2::new(f64::INFINITY, f64::INFINITY), |m, k| {
            Point2::new(m.x.min(k.x), m.y.min(k.y))
        });
    let hi = corners
        .iter()
        .fold(Point2::new(f64::NEG_INFINITY, f64::NEG_INFINITY), |m, k| {
            Point2::new(m.x.max(k.x), m.y.max(k.y))
        });
    let shift = Point2::new(GRID_MARGIN_M, GRID_MARGIN_M) - lo;
    let map_from_centred = Pose2::from_parts(shift, theta);
    let hall_from_map = (map_from_centred * Pose2::from_parts(centre * -1.0, 0.0)).inverse();
    let res = p.resolution;
    let gw = ((hi.x - lo.x + 2.0 * GRID_MARGIN_M) / res).ceil() as usize;
    let gh = ((hi.y - lo.y + 2.0 * GRID_MARGIN_M) / res).ceil() as usize;
    let mut grid = OccupancyGrid::new(gw, gh, res, Pose2::IDENTITY, OccupancyState::Unknown);
    for iy in 0..gh {
        for ix in 0..gw {
            let c = CellIndex { ix, iy };
            let q = hall_from_map * grid.cell_center(c);
            let mut s = classify(q, &plan, &wall_t);
            if s == OccupancyState::Occupied && rng.gen_bool(p.gap_probability) {
                s = OccupancyState::Free;
            }
            grid.set(c, s);
        }
    }
    // Speckle beside surfaces, as SLAM leaves it.
    let reach = (SPECKLE_REACH_M / res).ceil() as i64;
    let occupied: Vec<bool> = grid
        .cells
        .iter()
        .map(|&s| s == OccupancyState::Occupied)
        .collect();
    for iy in 0..gh {
        for ix in 0..gw {
            let c = CellIndex { ix, iy };
            if grid.get(c) != OccupancyState::Free {
                continue;
            }
            let near = (-reach..=reach).any(|dy| {
                (-reach..=reach).any(|dx| {
                    let (x, y) = (ix as i64 + dx, iy as i64 + dy);
                    x >= 0
                        && y >= 0
                        && (x as usize) < gw
                        && (y as usize) < gh
                        && occupied[y as usize * gw + x as usize]
                })
            });
            if near && rng.gen_bool(p.speckle_probability) {
                grid.set(c, OccupancyState::Occupied);
            }
        }
    }
    // Lanes, in the map frame.
    let map_from_hall = hall_from_map.inverse();
    let positions: Vec<Point2> = plan.nodes.iter().map(|&n| map_from_hall * n).collect();
    let edges: Vec<(usize, usize)> = plan.corridors.iter().map(|&(a, b, _)| (a, b)).collect();
    let kinds = classify_nodes(&positions, &edges);
    let nodes: Vec<TopoNode> = positions
        .iter()
        .zip(kinds)
        .enumerate()
        .map(|(i, (&position, kind))| TopoNode {
            name: format!("W{i}"),
            position,
            kind,
        })
        .collect();
    let mut lanes = Vec::with_capacity(2 * plan.corridors.len());
    for &(a, b, width) in &plan.corridors {
        for (from, to) in [(a, b), (b, a)] {
            lanes.push(LaneSpec {
                from: nodes[from].name.clone(),
                to: nodes[to].name.clone(),
                width,
            });
        }
    }
    let origin = format!("warehouse seed {}", p.seed);
    let topo = TopoMap::build(p.walking_side, nodes, lanes, Some(&grid))
        .map_err(|source| MapError::Topo { origin, source })?;
    Ok(World {
        name: "warehouse".to_string(),
        grid,
        topo,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_warehouse_and_lanes_validate() {
        let p = WarehouseParams::default();
        let a = generate_warehouse(&p).expect("default warehouse is valid");
        let b = generate_warehouse(&p).expect("valid");
        assert_eq!(a, b);
        let c = generate_warehouse(&WarehouseParams { seed: 1, ..p }).expect("valid");
        assert_ne!(a.grid, c.grid);
        // 3 columns × 4 rows: 4 verticals × 5 horizontals + 3 spurs × 2 nodes.
        assert_eq!(a.topo.nodes.len(), 4 * 5 + 6);
    }

    #[test]
    fn looks_like_a_slam_map_rotated_noisy_with_unknown_racks() {
        let w = generate_warehouse(&WarehouseParams::default()).expect("valid");
        let g = &w.grid;
        let count = |s| g.cells.iter().filter(|&&c| c == s).count() as f64;
        let (free, occ, unk) = (
            count(OccupancyState::Free),
            count(OccupancyState::Occupied),
            count(OccupancyState::Unknown),
        );
        let n = g.cells.len() as f64;
        assert!(free / n > 0.5, "mostly open floor: free {:.2}", free / n);
        assert!(
            occ / n > 0.01 && occ / n < 0.1,
            "thin walls: occupied {:.3}",
            occ / n
        );
        assert!(
            unk / n > 0.1,
            "rack interiors and the outside unknown: {:.2}",
            unk / n
        );
        // Rotated: a long wall's cells are not all in one grid row.
        let bottom_wall_rows: std::collections::BTreeSet<usize> = (0..g.width)
            .filter_map(|ix| {
                (0..g.height).find(|&iy| g.get(CellIndex { ix, iy }) == OccupancyState::Occupied)
            })
            .collect();
        assert!(bottom_wall_rows.len() > 5, "stair-stepped wall");
    }

    #[test]
    fn hostile_parameters_are_clamped_into_a_valid_warehouse() {
        let p = WarehouseParams {
            rack_columns: 1000,
            rack_rows: 0,
            rack_length_m: f64::NAN,
            aisle_width_m: -3.0,
            rotation_deg: 1e300,
            resolution: 1e-300,
            pallets: usize::MAX,
            gap_probability: 5.0,
            ..WarehouseParams::default()
        };
        let s = p.sanitized();
        assert_eq!((s.rack_columns, s.rack_rows), (6, 2));
        assert_eq!(s.resolution, 0.02);
        generate_warehouse(&WarehouseParams {
            resolution: 0.1,
            ..p
        })
        .expect("clamped parameters give a valid warehouse");
    }
}
