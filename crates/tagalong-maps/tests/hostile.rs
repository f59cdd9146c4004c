//! Parsers never panic on hostile input (random bytes, mutated valid files), and both
//! formats round-trip exactly.

use proptest::prelude::*;
use tagalong_core::{
    LaneSpec, NodeKind, OccupancyGrid, OccupancyState, Point2, Pose2, TopoMap, TopoNode,
    WalkingSide,
};
use tagalong_maps::grid_io::encode_occupancy_grid;
use tagalong_maps::{parse_occupancy_grid, parse_topo_map, topo_map_to_string};

const MAP_YAML: &str = "image: m.pgm\nmode: trinary\nresolution: 0.05\norigin: [-1.5, 2.0, 0.1]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n";
const PGM: &[u8] = b"P5\n# c\n4 3\n255\n\x00\xfe\xcd\x00\xfe\xfe\xfe\xfe\x00\x00\xcd\xcd";
const TOPO: &str = include_str!("../../../worlds/paper/paper.topo.yaml");

/// Apply edits (position, op, char) to a text: 0 insert, 1 delete, 2 replace.
fn mutate(text: &str, edits: &[(usize, u8, char)]) -> String {
    let mut chars: Vec<char> = text.chars().collect();
    for &(pos, op, c) in edits {
        let p = if chars.is_empty() {
            0
        } else {
            pos % (chars.len() + 1)
        };
        match op % 3 {
            0 => chars.insert(p, c),
            1 if p < chars.len() => {
                chars.remove(p);
            }
            _ if p < chars.len() => chars[p] = c,
            _ => {}
        }
    }
    chars.into_iter().collect()
}

fn yaml_char() -> impl Strategy<Value = char> {
    prop_oneof![
        prop::sample::select(vec![
            ':', '[', ']', '{', '}', ',', '-', ' ', '\n', '#', '.', 'e', '0', '9', '"', '\'', '&',
            '*', '!', '|', '>', '\t'
        ]),
        any::<char>(),
    ]
}

fn edits() -> impl Strategy<Value = Vec<(usize, u8, char)>> {
    prop::collection::vec((any::<usize>(), any::<u8>(), yaml_char()), 1..8)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn grid_parser_survives_random_bytes(yaml in prop::collection::vec(any::<u8>(), 0..200), img in prop::collection::vec(any::<u8>(), 0..200)) {
        let _ = parse_occupancy_grid(&String::from_utf8_lossy(&yaml), &img, "r.yaml");
        let _ = parse_occupancy_grid(MAP_YAML, &img, "r.yaml");
    }

    #[test]
    fn grid_parser_survives_mutated_files(e in edits(), cut in 0usize..64, flip in any::<(usize, u8)>()) {
        let _ = parse_occupancy_grid(&mutate(MAP_YAML, &e), PGM, "m.yaml");
        // Truncated or corrupted images, and headers claiming huge sizes.
        let _ = parse_occupancy_grid(MAP_YAML, &PGM[..PGM.len().saturating_sub(cut)], "m.yaml");
        let mut bad = PGM.to_vec();
        let k = flip.0 % bad.len();
        bad[k] = flip.1;
        let _ = parse_occupancy_grid(MAP_YAML, &bad, "m.yaml");
        let header = mutate("P5\n4 3\n255\n", &e);
        let _ = parse_occupancy_grid(MAP_YAML, header.as_bytes(), "m.yaml");
        let p2 = mutate("P2\n2 2\n255\n0 1 2 3\n", &e);
        let _ = parse_occupancy_grid(MAP_YAML, p2.as_bytes(), "m.yaml");
    }

    #[test]
    fn topo_parser_survives_random_and_mutated_text(bytes in prop::collection::vec(any::<u8>(), 0..300), e in edits()) {
        let _ = parse_topo_map(&String::from_utf8_lossy(&bytes), "r.topo.yaml", None);
        let grid = OccupancyGrid::new(40, 30, 1.5, Pose2::IDENTITY, OccupancyState::Free);
        let text = mutate(TOPO, &e);
        let _ = parse_topo_map(&text, "m.topo.yaml", None);
        let _ = parse_topo_map(&text, "m.topo.yaml", Some(&grid));
    }

    #[test]
    fn grid_save_load_round_trips_exactly(
        w in 1usize..24, h in 1usize..24,
        seed in prop::collection::vec(0u8..3, 576),
        res in 1e-4f64..10.0, x in -1e6f64..1e6, y in -1e6f64..1e6, yaw in -3.0f64..3.0,
    ) {
        let cells = (0..w * h).map(|k| match seed[k] {
            0 => OccupancyState::Free,
            1 => OccupancyState::Occupied,
            _ => OccupancyState::Unknown,
        }).collect();
        let grid = OccupancyGrid { resolution: res, origin: Pose2::new(x, y, yaw), width: w, height: h, cells };
        let (yaml, pgm) = encode_occupancy_grid(&grid, "g.pgm", "g.yaml").unwrap();
        prop_assert_eq!(parse_occupancy_grid(&yaml, &pgm, "g.yaml").unwrap(), grid);
    }

    #[test]
    fn topo_to_string_parse_round_trips_exactly(
        names in prop::collection::vec(".{1,6}", 2..8),
        coords in prop::collection::vec((any::<f64>(), any::<f64>()), 8),
        kinds in prop::collection::vec(0u8..4, 8),
        lanes in prop::collection::vec((0usize..8, 0usize..8, 1e-3f64..1e3), 0..12),
        right in any::<bool>(),
    ) {
        let nodes: Vec<TopoNode> = names.iter().enumerate().map(|(i, n)| TopoNode {
            name: n.clone(),
            position: Point2::new(if coords[i].0.is_finite() { coords[i].0 } else { i as f64 }, if coords[i].1.is_finite() { coords[i].1 } else { 0.5 }),
            kind: [NodeKind::Intersection, NodeKind::Corner, NodeKind::End, NodeKind::Waypoint][kinds[i] as usize],
        }).collect();
        let specs: Vec<LaneSpec> = lanes.iter().map(|&(a, b, w)| LaneSpec {
            from: names[a % names.len()].clone(), to: names[b % names.len()].clone(), width: w,
        }).collect();
        let side = if right { WalkingSide::Right } else { WalkingSide::Left };
        if let Ok(map) = TopoMap::build(side, nodes, specs, None) {
            let text = topo_map_to_string(&map);
            let back = parse_topo_map(&text, "rt.topo.yaml", None);
            prop_assert!(back.is_ok(), "{:?}\n{}", back, text);
            prop_assert_eq!(back.unwrap(), map);
        }
    }
}
