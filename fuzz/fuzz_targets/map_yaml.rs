//! map_server YAML: any text, with a valid 4 × 3 image, must give a grid or a `MapError`.
#![no_main]
use libfuzzer_sys::fuzz_target;

const PGM: &[u8] = b"P5\n4 3\n255\n\x00\xfe\xcd\x00\xfe\xfe\xfe\xfe\x00\x00\xcd\xcd";

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    if let Ok(grid) = tagalong_maps::parse_occupancy_grid(&text, PGM, "fuzz.yaml") {
        assert_eq!(grid.cells.len(), grid.width * grid.height);
        assert!(grid.resolution.is_finite() && grid.resolution > 0.0);
    }
});
