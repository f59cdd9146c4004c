//! The topological lane map (paper §III-D): nodes at intersections, corners and corridor ends,
//! joined by *directed* lanes. Each lane carries the width of the corridor it runs through;
//! the walking-side convention (left in the paper's building, right elsewhere) puts the lane's
//! walking line a quarter of the corridor width to that side of the centre line.
//!
//! Nodes and lanes are addressed by dense indices (`NodeId`, `LaneId`) once built; the file
//! format (in `tagalong-maps`) uses string ids and is translated by [`TopoMap::build`], which
//! validates everything and reports the offending field.

use crate::geometry::{point_segment_distance, Point2};
use crate::grid::{OccupancyGrid, MAX_MAP_COORDINATE_M};
use serde::{Deserialize, Serialize};

pub type NodeId = usize;
pub type LaneId = usize;

/// Which side of a corridor people keep to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum WalkingSide {
    /// Keep left, as in the paper's building (left-hand traffic countries).
    #[default]
    Left,
    Right,
}

impl WalkingSide {
    /// +1 for left (the walking line lies to the left of travel), −1 for right.
    pub fn sign(self) -> f64 {
        match self {
            WalkingSide::Left => 1.0,
            WalkingSide::Right => -1.0,
        }
    }
}

/// What a node is in the building.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NodeKind {
    /// Three or more corridors meet.
    Intersection,
    /// Two corridors meet at an angle.
    Corner,
    /// A dead end or an exit.
    End,
    /// Anything else (a door, a split of a long corridor).
    #[default]
    Waypoint,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TopoNode {
    /// The id used in the map file.
    pub name: String,
    /// Map frame, m.
    pub position: Point2,
    pub kind: NodeKind,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Lane {
    pub from: NodeId,
    pub to: NodeId,
    /// Width of the corridor the lane runs through, m.
    pub width: f64,
}

/// The widest corridor a lane may run through, m.
pub const MAX_LANE_WIDTH_M: f64 = 1e3;

/// Errors found while building a topological map. Each names the field it is about, in the
/// file's own terms (`nodes[3].x`, `lanes[7].to`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TopoError {
    #[error("{field}: duplicate node id {id:?} (first defined at nodes[{first}])")]
    DuplicateNodeId {
        field: String,
        id: String,
        first: usize,
    },
    #[error("{field}: unknown node id {id:?}")]
    UnknownNode { field: String, id: String },
    #[error("{field}: value {value} is not a finite number")]
    NonFinite { field: String, value: f64 },
    #[error("{field}: coordinate {value:?} m is outside ±{limit} m")]
    OutOfRange {
        field: String,
        value: f64,
        limit: f64,
    },
    #[error("{field}: lane from {from:?} to {to:?} has zero length")]
    ZeroLengthLane {
        field: String,
        from: String,
        to: String,
    },
    #[error("{field}: corridor width {value} m must be positive and at most {MAX_LANE_WIDTH_M} m")]
    BadWidth { field: String, value: f64 },
    #[error("{field}: lane from {from:?} to {to:?} crosses a wall near ({x:.2}, {y:.2})")]
    LaneCrossesWall {
        field: String,
        from: String,
        to: String,
        x: f64,
        y: f64,
    },
    #[error("{field}: duplicate lane from {from:?} to {to:?}")]
    DuplicateLane {
        field: String,
        from: String,
        to: String,
    },
    #[error("the map has no nodes")]
    Empty,
}

/// A validated topological map.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TopoMap {
    pub walking_side: WalkingSide,
    pub nodes: Vec<TopoNode>,
    pub lanes: Vec<Lane>,
    /// Outgoing lanes per node, in lane order.
    outgoing: Vec<Vec<LaneId>>,
}

/// A lane as it appears in a map file, with string node ids.
#[derive(Debug, Clone, PartialEq)]
pub struct LaneSpec {
    pub from: String,
    pub to: String,
    pub width: f64,
}

impl TopoMap {
    /// Build and validate a map from file-level parts. `grid`, when given, is used to reject
    /// lanes whose walking line crosses an occupied cell.
    pub fn build(
        walking_side: WalkingSide,
        nodes: Vec<TopoNode>,
        lanes: Vec<LaneSpec>,
        grid: Option<&OccupancyGrid>,
    ) -> Result<TopoMap, TopoError> {
        if nodes.is_empty() {
            return Err(TopoError::Empty);
        }
        let mut index = std::collections::HashMap::new();
        for (i, n) in nodes.iter().enumerate() {
            for (axis, v) in [("x", n.position.x), ("y", n.position.y)] {
                if !v.is_finite() {
                    return Err(TopoError::NonFinite {
                        field: format!("nodes[{i}].{axis}"),
                        value: v,
                    });
                }
                if v.abs() > MAX_MAP_COORDINATE_M {
                    return Err(TopoError::OutOfRange {
                        field: format!("nodes[{i}].{axis}"),
                        value: v,
                        limit: MAX_MAP_COORDINATE_M,
                    });
                }
            }
            if let Some(&first) = index.get(n.name.as_str()) {
                return Err(TopoError::DuplicateNodeId {
                    field: format!("nodes[{i}].id"),
                    id: n.name.clone(),
                    first,
                });
            }
            index.insert(n.name.as_str(), i);
        }
        let mut built = Vec::with_capacity(lanes.len());
        let mut seen = std::collections::HashSet::new();
        for (i, l) in lanes.iter().enumerate() {
            let from = *index
                .get(l.from.as_str())
                .ok_or_else(|| TopoError::UnknownNode {
                    field: format!("lanes[{i}].from"),
                    id: l.from.clone(),
                })?;
            let to = *index
                .get(l.to.as_str())
                .ok_or_else(|| TopoError::UnknownNode {
                    field: format!("lanes[{i}].to"),
                    id: l.to.clone(),
                })?;
            if !l.width.is_finite() {
                return Err(TopoError::NonFinite {
                    field: format!("lanes[{i}].width"),
                    value: l.width,
                });
            }
            if l.width <= 0.0 || l.width > MAX_LANE_WIDTH_M {
                return Err(TopoError::BadWidth {
                    field: format!("lanes[{i}].width"),
                    value: l.width,
                });
            }
            if nodes[from].position.distance(nodes[to].position) < 1e-6 {
                return Err(TopoError::ZeroLengthLane {
                    field: format!("lanes[{i}]"),
                    from: l.from.clone(),
                    to: l.to.clone(),
                });
            }
            if !seen.insert((from, to)) {
                return Err(TopoError::DuplicateLane {
                    field: format!("lanes[{i}]"),
                    from: l.from.clone(),
                    to: l.to.clone(),
                });
            }
            built.push(Lane {
                from,
                to,
                width: l.width,
            });
        }
        let mut outgoing = vec![Vec::new(); nodes.len()];
        for (id, l) in built.iter().enumerate() {
            outgoing[l.from].push(id);
        }
        let map = TopoMap {
            walking_side,
            nodes,
            lanes: built,
            outgoing,
        };
        if let Some(grid) = grid {
            for (i, _) in map.lanes.iter().enumerate() {
                let (a, b) = map.lane_line(i);
                if let Some(hit) = first_wall_on_segment(grid, a, b) {
                    return Err(TopoError::LaneCrossesWall {
                        field: format!("lanes[{i}]"),
                        from: map.nodes[map.lanes[i].from].name.clone(),
                        to: map.nodes[map.lanes[i].to].name.clone(),
                        x: hit.x,
                        y: hit.y,
                    });
                }
            }
        }
        Ok(map)
    }

    /// The lanes leaving `node`.
    pub fn outgoing(&self, node: NodeId) -> &[LaneId] {
        &self.outgoing[node]
    }

    /// The node index for a file-level id.
    pub fn node_by_name(&self, name: &str) -> Option<NodeId> {
        self.nodes.iter().position(|n| n.name == name)
    }

    /// Centre line of a lane, from its start node to its end node.
    pub fn lane_centerline(&self, lane: LaneId) -> (Point2, Point2) {
        let l = &self.lanes[lane];
        (self.nodes[l.from].position, self.nodes[l.to].position)
    }

    /// Unit direction of travel along a lane.
    pub fn lane_direction(&self, lane: LaneId) -> Point2 {
        let (a, b) = self.lane_centerline(lane);
        (b - a).normalized().unwrap_or(Point2::new(1.0, 0.0))
    }

    /// Length of a lane's centre line, m.
    pub fn lane_length(&self, lane: LaneId) -> f64 {
        let (a, b) = self.lane_centerline(lane);
        a.distance(b)
    }

    /// Signed lateral offset of the walking line from the centre line, m (positive = left of
    /// travel): a quarter of the corridor width, to the walking side.
    pub fn lane_offset(&self, lane: LaneId) -> f64 {
        self.walking_side.sign() * 0.25 * self.lanes[lane].width
    }

    /// The walking line of a lane: its centre line shifted to the walking side.
    pub fn lane_line(&self, lane: LaneId) -> (Point2, Point2) {
        let (a, b) = self.lane_centerline(lane);
        let n = self.lane_direction(lane).perp_left() * self.lane_offset(lane);
        (a + n, b + n)
    }

    /// The lane whose walking line is nearest to `p` among those whose direction agrees with
    /// `heading` (rad) within `max_angle` (rad); returns `(lane, distance m, t along lane)`.
    pub fn nearest_lane(
        &self,
        p: Point2,
        heading: f64,
        max_angle: f64,
    ) -> Option<(LaneId, f64, f64)> {
        let h = Point2::from_angle(heading);
        let cos_max = max_angle.cos();
        let mut best: Option<(LaneId, f64, f64)> = None;
        for lane in 0..self.lanes.len() {
            if self.lane_direction(lane).dot(h) < cos_max {
                continue;
            }
            let (a, b) = self.lane_line(lane);
            let (d, t) = point_segment_distance(p, a, b);
            if best.is_none_or(|(_, bd, _)| d < bd) {
                best = Some((lane, d, t));
            }
        }
        best
    }
}

/// The first occupied point on segment a–b (sampled at a quarter cell), if any. Only the part
/// of the segment over the grid is sampled (nothing outside it is occupied), so the number of
/// samples is bounded by the grid's size, whatever the coordinates and resolution.
fn first_wall_on_segment(grid: &OccupancyGrid, a: Point2, b: Point2) -> Option<Point2> {
    let (t0, t1) = segment_over_grid(grid, a, b)?;
    let len = a.distance(b) * (t1 - t0);
    let step = grid.resolution * 0.25;
    let n = (len / step).ceil().max(1.0);
    // The clipped part is at most the grid's diagonal: ≤ 4·√2·(w + h) samples.
    if !n.is_finite() || n > 8.0 * (grid.width + grid.height + 1) as f64 {
        return None;
    }
    let n = n as usize;
    // A segment wholly over the grid is sampled exactly as written.
    let (a, b) = if (t0, t1) == (0.0, 1.0) {
        (a, b)
    } else {
        (a.lerp(b, t0), a.lerp(b, t1))
    };
    (0..=n)
        .map(|k| a.lerp(b, k as f64 / n as f64))
        .find(|&p| grid.is_occupied(p))
}

/// The parameter interval [t0, t1] ⊆ [0, 1] of segment a–b that lies over the grid's
/// rectangle (slab clipping in the grid's corner frame), or `None` if it misses the grid.
fn segment_over_grid(grid: &OccupancyGrid, a: Point2, b: Point2) -> Option<(f64, f64)> {
    let to_local = grid.origin.inverse();
    let (la, lb) = (to_local * a, to_local * b);
    let (w, h) = grid.extent();
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, d, hi) in [(la.x, lb.x - la.x, w), (la.y, lb.y - la.y, h)] {
        if !(p.is_finite() && d.is_finite()) {
            return None;
        }
        if d == 0.0 {
            if p < 0.0 || p > hi {
                return None;
            }
        } else {
            let (u, v) = ((0.0 - p) / d, (hi - p) / d);
            t0 = t0.max(u.min(v));
            t1 = t1.min(u.max(v));
        }
    }
    (t0 <= t1).then_some((t0, t1))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn node(name: &str, x: f64, y: f64) -> TopoNode {
        TopoNode {
            name: name.into(),
            position: Point2::new(x, y),
            kind: NodeKind::Waypoint,
        }
    }

    fn lane(from: &str, to: &str) -> LaneSpec {
        LaneSpec {
            from: from.into(),
            to: to.into(),
            width: 2.0,
        }
    }

    #[test]
    fn walking_line_sits_on_the_configured_side() {
        let nodes = vec![node("a", 0.0, 0.0), node("b", 10.0, 0.0)];
        let left =
            TopoMap::build(WalkingSide::Left, nodes.clone(), vec![lane("a", "b")], None).unwrap();
        assert!((left.lane_line(0).0.y - 0.5).abs() < 1e-12);
        let right = TopoMap::build(WalkingSide::Right, nodes, vec![lane("a", "b")], None).unwrap();
        assert!((right.lane_line(0).0.y + 0.5).abs() < 1e-12);
    }

    #[test]
    fn errors_name_the_field() {
        let nodes = vec![node("a", 0.0, 0.0), node("a", 1.0, 0.0)];
        let e = TopoMap::build(WalkingSide::Left, nodes, vec![], None).unwrap_err();
        assert_eq!(
            e.to_string(),
            "nodes[1].id: duplicate node id \"a\" (first defined at nodes[0])"
        );
        let nodes = vec![node("a", 0.0, 0.0), node("b", 1.0, 0.0)];
        let e = TopoMap::build(WalkingSide::Left, nodes.clone(), vec![lane("a", "c")], None)
            .unwrap_err();
        assert_eq!(e.to_string(), "lanes[0].to: unknown node id \"c\"");
        let nodes2 = vec![node("a", 0.0, 0.0), node("b", f64::NAN, 0.0)];
        let e = TopoMap::build(WalkingSide::Left, nodes2, vec![], None).unwrap_err();
        assert!(e.to_string().starts_with("nodes[1].x: value NaN"));
        let nodes3 = vec![node("a", 0.0, 0.0), node("b", 0.0, 0.0)];
        let e = TopoMap::build(WalkingSide::Left, nodes3, vec![lane("a", "b")], None).unwrap_err();
        assert!(matches!(e, TopoError::ZeroLengthLane { .. }));
    }

    #[test]
    fn nearest_lane_respects_heading() {
        let nodes = vec![node("a", 0.0, 0.0), node("b", 10.0, 0.0)];
        let m = TopoMap::build(
            WalkingSide::Left,
            nodes,
            vec![lane("a", "b"), lane("b", "a")],
            None,
        )
        .unwrap();
        let (l, _, _) = m
            .nearest_lane(Point2::new(5.0, 0.0), std::f64::consts::PI, 0.8)
            .unwrap();
        assert_eq!(m.lanes[l].from, 1);
        let (l, _, _) = m.nearest_lane(Point2::new(5.0, 0.0), 0.0, 0.8).unwrap();
        assert_eq!(m.lanes[l].from, 0);
    }
}
