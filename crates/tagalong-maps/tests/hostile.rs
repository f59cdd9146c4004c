//! Parsers never panic on hostile input (random bytes, mutated valid files), and both
//! formats round-trip exactly. Sizes are taken on trust nowhere: headers claiming huge
//! images, generator parameters asking for huge grids, devices named as files, resolutions
//! and coordinates that would make a loop run forever all get a clear error (or a bounded,
//! correct run), and the whole test binary stays under 1 GiB of peak memory.

use proptest::prelude::*;
use std::time::{Duration, Instant};
use tagalong_core::{
    LaneSpec, NodeKind, OccupancyGrid, OccupancyState, Point2, Pose2, TopoMap, TopoNode,
    WalkingSide,
};
use tagalong_maps::generator::{generate_building, generate_topology, BuildingParams};
use tagalong_maps::grid_io::encode_occupancy_grid;
use tagalong_maps::{
    load_occupancy_grid, load_topo_map, parse_occupancy_grid, parse_topo_map, topo_map_to_string,
    MapError,
};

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

/// A scratch folder for one test.
fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("tagalong-hostile-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// CRC-32 (PNG's chunk checksum), bit by bit: enough for patching one header.
fn crc32(bytes: &[u8]) -> u32 {
    let mut c = 0xffff_ffffu32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xedb8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// A valid 1 × 1 gray PNG whose IHDR then claims `w × h` (checksum fixed up, so only the
/// size is a lie).
fn png_claiming(w: u32, h: u32) -> Vec<u8> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, 1, 1);
        enc.set_color(png::ColorType::Grayscale);
        enc.set_depth(png::BitDepth::Eight);
        enc.write_header().unwrap().write_image_data(&[0]).unwrap();
    }
    // Signature (8), IHDR length (4), "IHDR" (4), width (4), height (4), ..., CRC at 29.
    out[16..20].copy_from_slice(&w.to_be_bytes());
    out[20..24].copy_from_slice(&h.to_be_bytes());
    let crc = crc32(&out[12..29]);
    out[29..33].copy_from_slice(&crc.to_be_bytes());
    out
}

fn image_problem(e: MapError) -> String {
    match e {
        MapError::Image { problem, .. } => problem,
        other => panic!("expected an image error, got {other}"),
    }
}

#[test]
fn images_claiming_huge_sizes_are_refused_before_allocating() {
    // The case: a small PNG whose header claims 16000 × 16000 pixels.
    let e = parse_occupancy_grid(MAP_YAML, &png_claiming(16_000, 16_000), "big.yaml").unwrap_err();
    let p = image_problem(e);
    assert!(
        p.starts_with("image too large (16000×16000 pixels; the limit is 67108864"),
        "{p}"
    );
    let e = parse_occupancy_grid(MAP_YAML, &png_claiming(1 << 30, 3), "big.yaml").unwrap_err();
    let p = image_problem(e);
    assert!(
        p.starts_with("image too large") || p.starts_with("PNG:"),
        "{p}"
    );
    for header in [
        "P5\n100000 100000\n255\n",
        "P2 70000 70000 255 0 0 0",
        "P5 99999999999999999999 1 255\n",
    ] {
        let e = parse_occupancy_grid(MAP_YAML, header.as_bytes(), "big.yaml").unwrap_err();
        let p = image_problem(e);
        assert!(p.contains("too large"), "{header:?}: {p}");
    }
    // Within the limit but with no data behind the header: a size mismatch, not 64 M cells.
    let e = parse_occupancy_grid(MAP_YAML, b"P2 8000 8000 255 1 2 3", "big.yaml").unwrap_err();
    assert!(image_problem(e).starts_with("image size mismatch"));
    // A header within the limit whose pixel data does exist decodes (4096 × 4096 = 16 M cells).
    let mut p5 = b"P5\n4096 4096\n255\n".to_vec();
    p5.resize(p5.len() + 4096 * 4096, 254);
    let g = parse_occupancy_grid(MAP_YAML, &p5, "ok.yaml").unwrap();
    assert_eq!((g.width, g.height), (4096, 4096));
    assert!(g.cells.iter().all(|&c| c == OccupancyState::Free));
}

/// The fuzzer's find (CI, session 13): a 4 × 1 palette PNG whose PLTE chunk is 13 bytes, four
/// RGB triples and one byte more. With its CRC correct the `png` crate panicked expanding the
/// palette; now it is an image error naming the chunk, and a whole palette still decodes.
#[test]
fn a_palette_of_a_broken_length_is_an_error_not_a_panic() {
    let palette = |plte: &[u8]| -> Vec<u8> {
        let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
        let mut chunk = |kind: &[u8], data: &[u8]| {
            out.extend((data.len() as u32).to_be_bytes());
            let mut body = kind.to_vec();
            body.extend(data);
            out.extend(&body);
            out.extend(crc32(&body).to_be_bytes());
        };
        // 4 × 1, bit depth 2, colour type 3 (palette).
        chunk(b"IHDR", &[0, 0, 0, 4, 0, 0, 0, 1, 2, 3, 0, 0, 0]);
        chunk(b"PLTE", plte);
        // One row: filter 0, four 2-bit indices 0, 1, 2, 3 (zlib stored block).
        let raw = [0u8, 0b0001_1011];
        let mut z = vec![0x78, 0x01, 0x01, 2, 0, 0xfd, 0xff];
        z.extend(raw);
        let (mut a, mut b) = (1u32, 0u32);
        for &x in &raw {
            a = (a + x as u32) % 65521;
            b = (b + a) % 65521;
        }
        z.extend(((b << 16) | a).to_be_bytes());
        chunk(b"IDAT", &z);
        chunk(b"IEND", &[]);
        out
    };
    let whole = [0, 0, 0, 254, 254, 254, 205, 205, 205, 128, 128, 128];
    let g = parse_occupancy_grid(MAP_YAML, &palette(&whole), "palette.yaml").unwrap();
    assert_eq!((g.width, g.height), (4, 1));
    assert_eq!(g.cells[0], OccupancyState::Occupied);
    assert_eq!(g.cells[1], OccupancyState::Free);
    let mut broken = whole.to_vec();
    broken.push(42);
    let e = parse_occupancy_grid(MAP_YAML, &palette(&broken), "palette.yaml").unwrap_err();
    let p = image_problem(e);
    assert!(p.contains("PLTE chunk of 13 bytes"), "{p}");
}

#[test]
fn a_device_or_folder_named_as_a_file_is_a_clear_error() {
    let dir = scratch("dev");
    let yaml = dir.join("m.yaml");
    std::fs::write(&yaml, MAP_YAML.replace("m.pgm", "/dev/zero")).unwrap();
    let t0 = Instant::now();
    let e = load_occupancy_grid(&yaml).unwrap_err().to_string();
    assert!(
        e.contains("/dev/zero") && e.contains("not a regular file"),
        "{e}"
    );
    assert!(t0.elapsed() < Duration::from_secs(5));
    let e = load_occupancy_grid(std::path::Path::new("/dev/zero"))
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("/dev/zero: cannot read: not a regular file"),
        "{e}"
    );
    let e = load_topo_map(std::path::Path::new("/dev/zero"), None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("not a regular file"), "{e}");
    std::fs::write(&yaml, MAP_YAML.replace("m.pgm", dir.to_str().unwrap())).unwrap();
    let e = load_occupancy_grid(&yaml).unwrap_err().to_string();
    assert!(e.contains("folder"), "{e}");
    // A topological map over its size limit is refused before it is parsed.
    let big = dir.join("big.topo.yaml");
    std::fs::write(
        &big,
        vec![b'#'; (tagalong_maps::file::MAX_TOPO_BYTES + 1) as usize],
    )
    .unwrap();
    let e = load_topo_map(&big, None).unwrap_err().to_string();
    assert!(e.contains("too large"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn resolutions_and_coordinates_that_would_loop_forever_are_refused() {
    let e =
        parse_occupancy_grid(&MAP_YAML.replace("0.05", "1e-300"), PGM, "tiny.yaml").unwrap_err();
    assert_eq!(
        e.to_string(),
        "tiny.yaml: field `resolution`: must be in [0.0001, 1000] m per cell, got 1e-300"
    );
    let e = parse_occupancy_grid(&MAP_YAML.replace("0.05", "1e300"), PGM, "huge.yaml").unwrap_err();
    assert!(e.to_string().contains("field `resolution`"), "{e}");
    let e = parse_occupancy_grid(
        &MAP_YAML.replace("[-1.5, 2.0, 0.1]", "[1e300, 0, 0]"),
        PGM,
        "o.yaml",
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("field `origin[0]`: must be within"),
        "{e}"
    );
    // The case: a topological node at 1e308.
    let text = "nodes:\n  - { id: a, x: 0, y: 0 }\n  - { id: b, x: 1e308, y: 0 }\nlanes:\n  - { from: a, to: b, width: 2 }\n";
    let e = parse_topo_map(text, "far.topo.yaml", None)
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "far.topo.yaml: nodes[1].x: coordinate 1e308 m is outside ±10000000 m"
    );
    let e = parse_topo_map(
        &text
            .replace("width: 2", "width: 1e300")
            .replace("1e308", "5"),
        "w.topo.yaml",
        None,
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("lanes[0].width") && e.contains("at most 1000 m"),
        "{e}"
    );
}

#[test]
fn lane_checks_against_a_grid_are_bounded_by_the_grid_not_the_lane() {
    // A 10 km lane over a 5 m grid of 0.1 mm cells (the finest allowed): only the part over
    // the grid is sampled.
    let grid = OccupancyGrid::new(50_000, 10, 1e-4, Pose2::IDENTITY, OccupancyState::Free);
    let far = "nodes:\n  - { id: a, x: -5000, y: 0.0005 }\n  - { id: b, x: 5000, y: 0.0005 }\nlanes:\n  - { from: a, to: b, width: 0.0001 }\n";
    let t0 = Instant::now();
    let e = parse_topo_map(far, "long.topo.yaml", Some(&grid))
        .unwrap_err()
        .to_string();
    assert!(e.contains("outside the grid"), "{e}");
    assert!(t0.elapsed() < Duration::from_secs(5), "{:?}", t0.elapsed());
    // A wall in the middle of that grid is still found.
    let mut walled = grid.clone();
    for iy in 0..10 {
        walled.set(
            tagalong_core::CellIndex { ix: 25_000, iy },
            OccupancyState::Occupied,
        );
    }
    let e = parse_topo_map(far, "long.topo.yaml", Some(&walled))
        .unwrap_err()
        .to_string();
    assert!(e.contains("crosses a wall near (2.50"), "{e}");
}

#[test]
fn generated_buildings_too_big_to_hold_are_refused_before_allocating() {
    // The case: `world generate --cols 1000 --rows 1000` asked for a 58 GB grid.
    let t0 = Instant::now();
    let e = generate_building(&BuildingParams {
        cols: 1000,
        rows: 1000,
        ..BuildingParams::default()
    })
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("field `cols × rows`") && e.contains("over the limit of 67108864 cells"),
        "{e}"
    );
    assert!(
        t0.elapsed() < Duration::from_millis(100),
        "{:?}",
        t0.elapsed()
    );
    // Just over the limit (the exact check on the built layout): 34 × 34 junctions.
    let e = generate_building(&BuildingParams {
        cols: 34,
        rows: 34,
        ..BuildingParams::default()
    })
    .unwrap_err()
    .to_string();
    assert!(e.contains("over the limit"), "{e}");
    // The topology alone (no grid) of a large lattice is fine.
    let m = generate_topology(&BuildingParams {
        cols: 200,
        rows: 200,
        ..BuildingParams::default()
    });
    assert!(m.nodes.len() >= 40_000);
}

/// Peak resident memory of this test process, bytes (Linux `VmHWM`).
fn peak_rss_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

#[test]
fn hostile_inputs_stay_under_one_gib_of_peak_memory() {
    // Run the large cases here too (tests share the process, so this bounds them all).
    let _ = parse_occupancy_grid(MAP_YAML, &png_claiming(16_000, 16_000), "big.yaml");
    let _ = generate_building(&BuildingParams {
        cols: 1000,
        rows: 1000,
        ..BuildingParams::default()
    });
    let mut p5 = b"P5\n8192 8192\n255\n".to_vec();
    p5.resize(p5.len() + 8192 * 8192, 0);
    let g = parse_occupancy_grid(MAP_YAML, &p5, "max.yaml").unwrap();
    assert_eq!(g.cells.len(), tagalong_core::MAX_GRID_CELLS);
    drop((g, p5));
    if let Some(peak) = peak_rss_bytes() {
        assert!(peak < 1 << 30, "peak RSS {} MiB", peak >> 20);
    }
}

#[test]
fn the_fuzz_seed_images_decode() {
    // The seeds the `map_image` fuzz target starts from are real images of every kind the
    // decoder takes (PGM P2/P5; PNG gray, gray 16-bit, RGBA, palette, interlaced).
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/corpus/map_image");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        // `seed-cmin-*` are the fuzzer's minimised corpus (mostly invalid images by design),
        // `seed-regression-*` inputs that once crashed a parser; the hand-made seeds are the
        // other `seed-*` files.
        if !name.starts_with("seed-")
            || name.starts_with("seed-cmin-")
            || name.starts_with("seed-regression-")
        {
            continue;
        }
        let bytes = std::fs::read(&path).unwrap();
        let g =
            parse_occupancy_grid(MAP_YAML, &bytes, &name).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(
            g.cells.len() == g.width * g.height && !g.cells.is_empty(),
            "{name}"
        );
        n += 1;
    }
    assert!(n >= 7, "{n} seeds");
}
