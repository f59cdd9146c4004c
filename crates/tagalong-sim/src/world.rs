//! Worlds the simulator can build on its own (a straight corridor), for the `follow-visible`
//! scenario and for tests that must not depend on the shipped maps.

use tagalong_core::{
    CellIndex, LaneSpec, NodeKind, OccupancyGrid, OccupancyState, Point2, Pose2, TopoMap, TopoNode,
    WalkingSide,
};
use tagalong_maps::World;

/// A straight corridor along +x, `length_m` long and `width_m` wide, centred on y = 0 and
/// starting at x = 0, closed at both ends by walls; 0.05 m cells, 0.5 m of wall all round.
/// Nodes `W` (x = 0.6) and `E` (x = length − 0.6) are dead ends joined by one lane each way;
/// people keep left.
pub fn corridor_world(length_m: f64, width_m: f64) -> Result<World, String> {
    if !(length_m.is_finite() && (4.0..=1000.0).contains(&length_m)) {
        return Err(format!(
            "corridor length_m must be in [4, 1000], got {length_m}"
        ));
    }
    if !(width_m.is_finite() && (1.2..=20.0).contains(&width_m)) {
        return Err(format!(
            "corridor width_m must be in [1.2, 20], got {width_m}"
        ));
    }
    let res = 0.05;
    let margin = 0.5;
    let w = ((length_m + 2.0 * margin) / res).round() as usize;
    let h = ((width_m + 2.0 * margin) / res).round() as usize;
    let origin = Pose2::new(-margin, -0.5 * width_m - margin, 0.0);
    let mut grid = OccupancyGrid::new(w, h, res, origin, OccupancyState::Occupied);
    for iy in 0..h {
        for ix in 0..w {
            let c = CellIndex { ix, iy };
            let p = grid.cell_center(c);
            if p.x > 0.0 && p.x < length_m && p.y.abs() < 0.5 * width_m {
                grid.set(c, OccupancyState::Free);
            }
        }
    }
    let node = |name: &str, x: f64| TopoNode {
        name: name.into(),
        position: Point2::new(x, 0.0),
        kind: NodeKind::End,
    };
    let nodes = vec![node("W", 0.6), node("E", length_m - 0.6)];
    let lane = |a: &str, b: &str| LaneSpec {
        from: a.into(),
        to: b.into(),
        width: width_m,
    };
    let topo = TopoMap::build(
        WalkingSide::Left,
        nodes,
        vec![lane("W", "E"), lane("E", "W")],
        Some(&grid),
    )
    .map_err(|e| e.to_string())?;
    Ok(World {
        name: format!("corridor-{length_m}x{width_m}"),
        grid,
        topo,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn corridor_is_free_inside_and_walled_outside() {
        let w = corridor_world(20.0, 2.4).unwrap();
        assert!(w.grid.is_free(Point2::new(10.0, 1.1)));
        assert!(w.grid.is_occupied(Point2::new(10.0, 1.3)));
        assert!(w.grid.is_occupied(Point2::new(-0.1, 0.0)));
        assert_eq!(w.topo.lanes.len(), 2);
        assert!(corridor_world(f64::NAN, 2.0).is_err());
    }
}
