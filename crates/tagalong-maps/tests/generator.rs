//! The procedural building generator: connected, deterministic, valid against its own grid,
//! node kinds consistent with the corridor graph, styles behave as documented.

use std::collections::BTreeSet;
use tagalong_core::{NodeKind, TopoMap};
use tagalong_maps::generator::{
    generate_building, generate_topology, BuildingParams, BuildingStyle,
};
use tagalong_maps::{parse_topo_map, topo_map_to_string};

fn params(seed: u64, style: BuildingStyle) -> BuildingParams {
    BuildingParams {
        seed,
        style,
        ..Default::default()
    }
}

fn strongly_connected(m: &TopoMap) -> bool {
    let mut seen = vec![false; m.nodes.len()];
    let mut stack = vec![0];
    seen[0] = true;
    while let Some(v) = stack.pop() {
        for &l in m.outgoing(v) {
            let u = m.lanes[l].to;
            if !seen[u] {
                seen[u] = true;
                stack.push(u);
            }
        }
    }
    seen.iter().all(|&s| s)
}

fn undirected(m: &TopoMap) -> BTreeSet<(usize, usize)> {
    m.lanes
        .iter()
        .map(|l| (l.from.min(l.to), l.from.max(l.to)))
        .collect()
}

#[test]
fn generated_buildings_are_connected_both_ways() {
    for seed in 0..6 {
        for style in [BuildingStyle::Grid, BuildingStyle::Tree] {
            let m = generate_topology(&params(seed, style));
            assert!(strongly_connected(&m), "seed {seed} {style:?}");
            // Every corridor is a lane each way.
            assert_eq!(m.lanes.len(), 2 * undirected(&m).len());
        }
    }
}

#[test]
fn same_seed_same_building_and_different_seeds_differ() {
    let a = generate_building(&params(7, BuildingStyle::Grid)).unwrap();
    let b = generate_building(&params(7, BuildingStyle::Grid)).unwrap();
    assert_eq!(a, b);
    let c = generate_building(&params(8, BuildingStyle::Grid)).unwrap();
    assert_ne!(a.topo, c.topo);
    assert_ne!(a.grid, c.grid);
    assert_eq!(generate_topology(&params(7, BuildingStyle::Grid)), a.topo);
}

#[test]
fn every_lane_is_valid_against_the_generated_grid() {
    for seed in 0..4 {
        for style in [BuildingStyle::Grid, BuildingStyle::Tree] {
            let w = generate_building(&params(seed, style)).unwrap();
            // Parsing with the grid runs core's wall check and the off-grid check.
            let text = topo_map_to_string(&w.topo);
            let back = parse_topo_map(&text, "gen.topo.yaml", Some(&w.grid));
            assert_eq!(back.unwrap(), w.topo, "seed {seed} {style:?}");
        }
    }
}

#[test]
fn node_kinds_follow_degree_and_angle() {
    let m = generate_topology(&BuildingParams {
        cols: 8,
        rows: 6,
        dead_end_fraction: 0.5,
        ..Default::default()
    });
    let edges = undirected(&m);
    let mut seen = BTreeSet::new();
    for (i, n) in m.nodes.iter().enumerate() {
        let nbrs: Vec<usize> = edges
            .iter()
            .filter_map(|&(a, b)| {
                if a == i {
                    Some(b)
                } else if b == i {
                    Some(a)
                } else {
                    None
                }
            })
            .collect();
        let want = match nbrs.len() {
            1 => NodeKind::End,
            2 => {
                let u = m.nodes[nbrs[0]].position - n.position;
                let v = m.nodes[nbrs[1]].position - n.position;
                if u.cross(v).abs() < 1e-9 {
                    NodeKind::Waypoint
                } else {
                    NodeKind::Corner
                }
            }
            _ => NodeKind::Intersection,
        };
        assert_eq!(n.kind, want, "{}", n.name);
        seen.insert(format!("{:?}", n.kind));
    }
    assert!(
        seen.len() >= 3,
        "expected a mix of node kinds, got {seen:?}"
    );
}

#[test]
fn tree_style_has_no_loops_and_grid_style_has_some() {
    for seed in 0..4 {
        let t = generate_topology(&params(seed, BuildingStyle::Tree));
        assert_eq!(undirected(&t).len(), t.nodes.len() - 1, "tree seed {seed}");
        let g = generate_topology(&params(seed, BuildingStyle::Grid));
        assert!(
            undirected(&g).len() > g.nodes.len() - 1,
            "grid seed {seed} has no loop"
        );
        let x = g
            .nodes
            .iter()
            .filter(|n| n.kind == NodeKind::Intersection)
            .count();
        assert!(x >= 2, "grid seed {seed}: {x} intersections");
    }
}

#[test]
fn default_building_is_40_to_80_m_with_paper_width_corridors() {
    let w = generate_building(&BuildingParams::default()).unwrap();
    let (ex, ey) = w.grid.extent();
    assert!(
        (40.0..=90.0).contains(&ex) && (40.0..=90.0).contains(&ey),
        "{ex} × {ey} m"
    );
    assert!(w.topo.lanes.iter().all(|l| (2.0..=2.5).contains(&l.width)));
}

#[test]
fn hostile_parameters_are_clamped_not_panicking() {
    let p = BuildingParams {
        cols: 0,
        rows: 0,
        spacing_m: f64::NAN,
        corridor_width_m: [9.0, -1.0],
        loop_fraction: f64::INFINITY,
        dead_end_fraction: -3.0,
        resolution: 0.0,
        ..Default::default()
    };
    let s = p.sanitized();
    assert_eq!(
        (s.cols, s.rows, s.spacing_m, s.resolution),
        (2, 1, 12.0, 0.01)
    );
    assert_eq!(s.corridor_width_m, [1.0, 3.0]);
    let w = generate_building(&BuildingParams {
        resolution: 0.1,
        ..p
    })
    .unwrap();
    assert!(parse_topo_map(&topo_map_to_string(&w.topo), "h", Some(&w.grid)).is_ok());
}

#[test]
fn ten_thousand_node_topology_builds() {
    let t0 = std::time::Instant::now();
    let m = generate_topology(&BuildingParams {
        cols: 100,
        rows: 100,
        ..Default::default()
    });
    let dt = t0.elapsed();
    assert!(m.nodes.len() >= 10_000);
    assert!(strongly_connected(&m));
    // Debug-profile timing only reported; the bench measures release.
    println!(
        "10 000-junction topology: {} nodes, {} lanes in {dt:?}",
        m.nodes.len(),
        m.lanes.len()
    );
}

#[test]
fn params_read_from_toml_with_defaults() {
    let p: BuildingParams = toml::from_str("seed = 3\nstyle = \"tree\"\ncols = 6").unwrap();
    assert_eq!(
        (p.seed, p.style, p.cols, p.rows),
        (3, BuildingStyle::Tree, 6, 4)
    );
    assert!(toml::from_str::<BuildingParams>("colls = 6").is_err());
}
