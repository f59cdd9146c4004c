//! Topological maps: any text, alone and checked against a 20 × 20 m grid with a wall, must
//! give a valid map that round-trips through its own writer, or a `MapError`.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::sync::OnceLock;
use tagalong_core::{CellIndex, OccupancyGrid, OccupancyState, Pose2};

fn grid() -> &'static OccupancyGrid {
    static GRID: OnceLock<OccupancyGrid> = OnceLock::new();
    GRID.get_or_init(|| {
        let mut g = OccupancyGrid::new(
            100,
            100,
            0.2,
            Pose2::new(-1.0, -1.0, 0.0),
            OccupancyState::Free,
        );
        for iy in 0..60 {
            g.set(CellIndex { ix: 50, iy }, OccupancyState::Occupied);
        }
        g
    })
}

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    if let Ok(map) = tagalong_maps::parse_topo_map(&text, "fuzz.topo.yaml", None) {
        let again = tagalong_maps::topo_map_to_string(&map);
        let back = tagalong_maps::parse_topo_map(&again, "again.topo.yaml", None);
        assert_eq!(back.ok().as_ref(), Some(&map), "{again}");
    }
    let _ = tagalong_maps::parse_topo_map(&text, "fuzz.topo.yaml", Some(grid()));
});
