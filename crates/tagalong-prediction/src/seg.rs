//! A lane as travelled: a lane of the topological map walked along its direction or, for a
//! corridor the map gives only one way, against it. The lane search ([`crate::lanes`]) and
//! the occlusion rule's line of sight ([`crate::visibility`]) both walk these.

use tagalong_core::{LaneId, NodeId, Point2, TopoMap};

/// A lane travelled along (or, `reversed`, against) its direction. A reversed lane stands in
/// for the reverse lane a one-way corridor lacks; its walking line lies to the walking side of
/// *its* direction of travel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Seg {
    pub lane: LaneId,
    pub reversed: bool,
}

impl Seg {
    pub fn forward(lane: LaneId) -> Self {
        Self {
            lane,
            reversed: false,
        }
    }

    pub fn from_node(self, map: &TopoMap) -> NodeId {
        let l = &map.lanes[self.lane];
        if self.reversed {
            l.to
        } else {
            l.from
        }
    }

    pub fn to_node(self, map: &TopoMap) -> NodeId {
        let l = &map.lanes[self.lane];
        if self.reversed {
            l.from
        } else {
            l.to
        }
    }

    /// Unit direction of travel.
    pub fn direction(self, map: &TopoMap) -> Point2 {
        let d = map.lane_direction(self.lane);
        if self.reversed {
            -d
        } else {
            d
        }
    }

    pub fn length(self, map: &TopoMap) -> f64 {
        map.lane_length(self.lane)
    }

    /// The walking line in the direction of travel (core `TopoMap::lane_line` for a forward
    /// lane; mirrored to the walking side of travel for a reversed one).
    pub fn line(self, map: &TopoMap) -> (Point2, Point2) {
        if !self.reversed {
            return map.lane_line(self.lane);
        }
        let (a, b) = map.lane_centerline(self.lane);
        let n = self.direction(map).perp_left() * map.lane_offset(self.lane);
        (b + n, a + n)
    }

    /// The opposite way along the same corridor: the map's reverse lane if it has one, else
    /// this lane reversed.
    pub fn opposite(self, map: &TopoMap) -> Seg {
        if self.reversed {
            return Seg::forward(self.lane);
        }
        let l = &map.lanes[self.lane];
        map.outgoing(l.to)
            .iter()
            .copied()
            .find(|&r| map.lanes[r].to == l.from)
            .map_or(
                Seg {
                    lane: self.lane,
                    reversed: true,
                },
                Seg::forward,
            )
    }
}
