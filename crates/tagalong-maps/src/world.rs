//! The building type every loader, the generator and the built-in worlds produce. Its own
//! module so that they import it from here and the crate root imports them, never the reverse.

use tagalong_core::{OccupancyGrid, TopoMap};

/// A building: its occupancy grid and its topological lane map, in the same map frame.
#[derive(Debug, Clone, PartialEq)]
pub struct World {
    /// Short name; also the file stem when saved (`<name>.yaml`, `.pgm`, `.topo.yaml`).
    pub name: String,
    pub grid: OccupancyGrid,
    pub topo: TopoMap,
}
