//! Occupancy images (PGM P5/P2, PNG): any bytes must give a grid of the size the header
//! claims, within `MAX_GRID_CELLS`, or an image error.
#![no_main]
use libfuzzer_sys::fuzz_target;

const YAML: &str = "image: m.pgm\nmode: trinary\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n";

fuzz_target!(|data: &[u8]| {
    if let Ok(grid) = tagalong_maps::parse_occupancy_grid(YAML, data, "fuzz.yaml") {
        assert_eq!(grid.cells.len(), grid.width * grid.height);
        assert!(grid.cells.len() <= tagalong_core::MAX_GRID_CELLS);
    }
});
