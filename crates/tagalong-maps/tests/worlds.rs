//! The built-in paper world: shipped files match the corridor description (golden), the
//! building has the paper's shape (§IV-B), and worlds survive save → load unchanged.

use std::collections::BTreeSet;
use tagalong_core::{CellIndex, NodeKind, OccupancyState};
use tagalong_maps::worlds::paper_layout;
use tagalong_maps::{
    builtin_world, builtin_world_names, encode_world, load_world, save_world, World,
};

const SHIPPED_YAML: &str = include_str!("../../../worlds/paper/paper.yaml");
const SHIPPED_PGM: &[u8] = include_bytes!("../../../worlds/paper/paper.pgm");
const SHIPPED_TOPO: &str = include_str!("../../../worlds/paper/paper.topo.yaml");

fn temp_dir(tag: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("tagalong-maps-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn shipped_paper_files_match_paper_layout() {
    let world = paper_layout().to_world().unwrap();
    let (yaml, pgm, topo) = encode_world(&world).unwrap();
    let hint = "worlds/paper/ drifted from paper_layout(): run `cargo run -p tagalong-maps --example write_worlds`";
    assert_eq!(yaml, SHIPPED_YAML, "{hint}");
    assert_eq!(topo, SHIPPED_TOPO, "{hint}");
    assert!(pgm == SHIPPED_PGM, "{hint}");
}

#[test]
fn builtin_paper_equals_the_layout_world() {
    let built = builtin_world("paper").unwrap();
    assert_eq!(built, paper_layout().to_world().unwrap());
    for name in builtin_world_names() {
        let w = builtin_world(name).unwrap();
        assert_eq!(&w.name, name);
        assert!(!w.topo.lanes.is_empty());
    }
    let e = builtin_world("atlantis").unwrap_err().to_string();
    assert!(e.contains("atlantis") && e.contains("paper"), "{e}");
}

#[test]
fn paper_world_has_the_papers_shape() {
    let w = builtin_world("paper").unwrap();
    assert_eq!(
        (w.grid.width, w.grid.height, w.grid.resolution),
        (1200, 800, 0.05)
    );
    let count = |k: NodeKind| w.topo.nodes.iter().filter(|n| n.kind == k).count();
    assert_eq!(count(NodeKind::Intersection), 5);
    assert_eq!(count(NodeKind::Corner), 4);
    assert_eq!(count(NodeKind::End), 3);
    // Lanes both ways; corridors 2.0–2.5 m; two independent loops (E − V + 1 with E undirected).
    assert_eq!(w.topo.lanes.len() % 2, 0);
    assert!(w.topo.lanes.iter().all(|l| (2.0..=2.5).contains(&l.width)));
    let undirected: BTreeSet<(usize, usize)> = w
        .topo
        .lanes
        .iter()
        .map(|l| (l.from.min(l.to), l.from.max(l.to)))
        .collect();
    assert_eq!(undirected.len() + 1 - w.topo.nodes.len(), 2);
    // Orthogonal corridors only.
    for l in &w.topo.lanes {
        let (a, b) = (w.topo.nodes[l.from].position, w.topo.nodes[l.to].position);
        assert!(a.x == b.x || a.y == b.y);
    }
}

#[test]
fn paper_walking_lines_and_nodes_lie_in_free_space() {
    let w = builtin_world("paper").unwrap();
    for lane in 0..w.topo.lanes.len() {
        let (a, b) = w.topo.lane_line(lane);
        for k in 0..=200 {
            assert!(
                w.grid.is_free(a.lerp(b, k as f64 / 200.0)),
                "lane {lane} leaves free space"
            );
        }
    }
    // End nodes sit half a corridor width from the end wall, on the centre line.
    for (i, n) in w.topo.nodes.iter().enumerate() {
        assert!(w.grid.is_free(n.position));
        if n.kind == NodeKind::End {
            let lane = w.topo.outgoing(i)[0];
            let away = -w.topo.lane_direction(lane);
            let r = w.grid.raycast(n.position, away.angle(), 10.0).unwrap();
            let half = 0.5 * w.topo.lanes[lane].width;
            assert!(
                (r - half).abs() <= 0.05 + 1e-9,
                "{}: end wall at {r} m, want {half}",
                n.name
            );
        }
    }
}

#[test]
fn paper_walls_are_at_least_20_cm_thick() {
    let g = builtin_world("paper").unwrap().grid;
    let min_cells = (0.2 / g.resolution).round() as usize;
    let runs = |cells: Vec<OccupancyState>| {
        // Lengths of non-free runs bounded by free cells on both sides.
        let mut out = Vec::new();
        let mut last_free: Option<usize> = None;
        let mut unknown_in_run = false;
        for (k, c) in cells.iter().enumerate() {
            match c {
                OccupancyState::Free => {
                    if let Some(f) = last_free {
                        assert!(!unknown_in_run, "unknown cell between corridors");
                        if k > f + 1 {
                            out.push(k - f - 1);
                        }
                    }
                    last_free = Some(k);
                    unknown_in_run = false;
                }
                OccupancyState::Unknown => unknown_in_run = true,
                OccupancyState::Occupied => {}
            }
        }
        out
    };
    for iy in 0..g.height {
        let row = (0..g.width).map(|ix| g.get(CellIndex { ix, iy })).collect();
        assert!(
            runs(row).iter().all(|&r| r >= min_cells),
            "thin wall in row {iy}"
        );
    }
    for ix in 0..g.width {
        let col = (0..g.height)
            .map(|iy| g.get(CellIndex { ix, iy }))
            .collect();
        assert!(
            runs(col).iter().all(|&r| r >= min_cells),
            "thin wall in column {ix}"
        );
    }
    // Outside the building: unknown; the border row is never free.
    assert_eq!(g.get(CellIndex { ix: 0, iy: 0 }), OccupancyState::Unknown);
}

#[test]
fn paper_lanes_are_strongly_connected() {
    let w = builtin_world("paper").unwrap();
    let mut seen = vec![false; w.topo.nodes.len()];
    let mut stack = vec![0];
    seen[0] = true;
    while let Some(v) = stack.pop() {
        for &l in w.topo.outgoing(v) {
            let u = w.topo.lanes[l].to;
            if !seen[u] {
                seen[u] = true;
                stack.push(u);
            }
        }
    }
    assert!(seen.iter().all(|&s| s));
}

#[test]
fn saved_world_loads_back_identically() {
    let dir = temp_dir("world");
    for name in ["paper", "tree"] {
        let w = builtin_world(name).unwrap();
        save_world(&w, &dir).unwrap();
        let back: World = load_world(
            &dir.join(format!("{name}.yaml")),
            &dir.join(format!("{name}.topo.yaml")),
        )
        .unwrap();
        assert_eq!(back, w);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn load_errors_name_the_file() {
    let dir = temp_dir("errors");
    std::fs::create_dir_all(&dir).unwrap();
    let yaml = dir.join("m.yaml");
    std::fs::write(&yaml, SHIPPED_YAML.replace("paper.pgm", "missing.pgm")).unwrap();
    let e = load_world(&yaml, &dir.join("m.topo.yaml"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("m.yaml") && e.contains("\"missing.pgm\"") && e.contains("cannot read"),
        "{e}"
    );
    let e = load_world(&dir.join("nope.yaml"), &dir.join("m.topo.yaml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("nope.yaml: cannot read"), "{e}");
    // A truncated image is an "image size mismatch".
    std::fs::write(&yaml, SHIPPED_YAML).unwrap();
    std::fs::write(dir.join("paper.pgm"), &SHIPPED_PGM[..SHIPPED_PGM.len() / 2]).unwrap();
    let e = load_world(&yaml, &dir.join("m.topo.yaml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("image size mismatch"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
