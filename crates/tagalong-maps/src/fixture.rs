//! Test fixture: the lane map of the tracking crate's synthetic corridor
//! (`tagalong_tracking::perception::synthetic::World::corridor`, 30 m × 4 m from x = 0), for
//! the tests that run a stack in it. Not part of the crate's interface.

use tagalong_core::{LaneSpec, NodeKind, Point2, TopoMap, TopoNode, WalkingSide};

/// Ends `W` (1, 0) and `E` (28, 0) on the corridor's centre line, one 3 m lane W → E,
/// people keep left; built without a grid.
pub fn corridor_topo() -> TopoMap {
    let end = |name: &str, x: f64| TopoNode {
        name: name.into(),
        position: Point2::new(x, 0.0),
        kind: NodeKind::End,
    };
    TopoMap::build(
        WalkingSide::Left,
        vec![end("W", 1.0), end("E", 28.0)],
        vec![LaneSpec {
            from: "W".into(),
            to: "E".into(),
            width: 3.0,
        }],
        None,
    )
    .expect("the corridor's lane map")
}
