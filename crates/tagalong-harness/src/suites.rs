//! The benchmark suites, defined once. A suite is a list of [`Case`]s — a scenario and the
//! seed it runs with — in one canonical order:
//! - `paper`: the paper's five scenes × seeds 1..=K;
//! - `generated`: one procedural building per seed, its style, size, corridor widths, loop
//!   and dead-end fractions, crowd size and look-alikes drawn from documented ranges
//!   ([`generated_case`]), so K seeds are K buildings nobody tuned on;
//! - `warehouse`: one SLAM-like warehouse per seed, drawn the same way ([`warehouse_case`]).
//!
//! The offline prediction evaluation cuts its losses from the four fixed [`BUILDINGS`].

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tagalong_maps::generator::{BuildingParams, BuildingStyle};
use tagalong_maps::warehouse::WarehouseParams;
use tagalong_sim::{CrowdSpec, Scenario, WorldRef};

/// One run of a suite before the predictor is chosen: a scenario, its seed, and the group it
/// is reported under (the scenario's name for `paper`, the building style for `generated`).
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    pub scenario: Scenario,
    pub seed: u64,
    pub group: String,
}

/// Seeds a suite runs by default: `paper` 24, `generated` 150 buildings, `warehouse` 48;
/// anything else 24. Chosen for ≥ 240 and ≥ 300 scored events per predictor; since walkers
/// step round a waiting robot (session 17) they give ≈ 130–170 and ≈ 180–250
/// (docs/benchmarks.md, "Where it stands after session 17").
pub fn default_seeds(suite: &str) -> u64 {
    match suite {
        "generated" => 150,
        "warehouse" => 48,
        _ => 24,
    }
}

/// The cases of a built-in suite with seeds `offset + 1 ..= offset + seeds`, in canonical
/// order; `None` for a name that is not a built-in suite.
pub fn suite_cases(name: &str, seeds: u64, offset: u64) -> Option<Vec<Case>> {
    let range = offset + 1..=offset + seeds;
    match name {
        "paper" => {
            let scenarios = builtin_suite("paper")?;
            Some(scenarios_cases(&scenarios, seeds, offset))
        }
        "generated" => Some(range.map(generated_case).collect()),
        "warehouse" => Some(range.map(warehouse_case).collect()),
        _ => None,
    }
}

/// The case of a drawn suite by the scenario name its reports give it —
/// `generated-{grid|tree}-s{seed}` or `warehouse-s{seed}` — so one run of a bench can be
/// replayed alone (`tagalong sim --scenario generated-tree-s28 --seed 28`). `None` when the
/// name is not one: an unknown prefix, a seed that is not a number, or a style that is not
/// the one that seed draws.
pub fn case_by_name(name: &str) -> Option<Case> {
    let (kind, seed) = name.rsplit_once("-s")?;
    if seed.is_empty() || !seed.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    let seed: u64 = seed.parse().ok()?;
    let case = match kind {
        "generated-grid" | "generated-tree" => generated_case(seed),
        "warehouse" => warehouse_case(seed),
        _ => return None,
    };
    (case.scenario.name == name).then_some(case)
}

/// Every scenario × seeds `offset + 1 ..= offset + seeds`, scenario-major, each its own group.
pub fn scenarios_cases(scenarios: &[Scenario], seeds: u64, offset: u64) -> Vec<Case> {
    scenarios
        .iter()
        .flat_map(|s| {
            (offset + 1..=offset + seeds).map(move |seed| Case {
                scenario: s.clone(),
                seed,
                group: s.name.clone(),
            })
        })
        .collect()
}

/// The draw of a suite case: its own stream, independent of the run's seed use elsewhere.
fn case_rng(kind: u64, seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ kind)
}

/// The crowd of a drawn case: 2–10 others, 0–2 of them dressed like the target.
fn drawn_crowd(rng: &mut ChaCha8Rng, base: &CrowdSpec, min_count: usize) -> CrowdSpec {
    let count = rng.gen_range(min_count..=10);
    CrowdSpec {
        count,
        lookalikes: rng.gen_range(0..=2usize).min(count),
        ..base.clone()
    }
}

/// Case `seed` of the `generated` suite: the built-in `generated` scenario in a building drawn
/// from these ranges — style grid or tree (even odds), 3–6 × 2–5 junctions, spacing 9–14 m,
/// corridor widths from [1.8, 2.4] m up to 0.6 m wider, loop fraction 0.1–0.6 (grid),
/// dead-end fraction 0.1–0.5 — with 2–10 other people, 0–2 look-alikes. Named
/// `generated-{style}-s{seed}`, grouped by style.
pub fn generated_case(seed: u64) -> Case {
    let mut rng = case_rng(0x4745_4e45, seed);
    let base = Scenario::builtin("generated").unwrap_or_default();
    let style = if rng.gen_bool(0.5) {
        BuildingStyle::Grid
    } else {
        BuildingStyle::Tree
    };
    let w0 = rng.gen_range(1.8..=2.4);
    let params = BuildingParams {
        seed: rng.gen(),
        style,
        cols: rng.gen_range(3..=6),
        rows: rng.gen_range(2..=5),
        spacing_m: rng.gen_range(9.0..=14.0),
        corridor_width_m: [w0, (w0 + rng.gen_range(0.0..=0.6f64)).min(3.0)],
        loop_fraction: rng.gen_range(0.1..=0.6),
        dead_end_fraction: rng.gen_range(0.1..=0.5),
        ..BuildingParams::default()
    };
    let label = Building { seed, style }.style_label();
    let mut scenario = base.clone();
    scenario.name = format!("generated-{label}-s{seed}");
    scenario.world = WorldRef::Generated { params };
    scenario.crowd = drawn_crowd(&mut rng, &base.crowd, 2);
    Case {
        scenario,
        seed,
        group: format!("generated-{label}"),
    }
}

/// Case `seed` of the `warehouse` suite: the built-in `warehouse-6` scenario in a warehouse
/// drawn from these ranges — 2–4 rack columns × 3–6 rows, racks 5–9 m, aisles 2.0–3.0 m,
/// cross aisles 2.6–3.6 m, loading area 5–9 m with 2–10 pallets, 20–60 % open shelving,
/// rotation −3°–3° — with 0–8 other people, 0–2 look-alikes. Named `warehouse-s{seed}`.
pub fn warehouse_case(seed: u64) -> Case {
    let mut rng = case_rng(0x5741_5245, seed);
    let base = Scenario::builtin("warehouse-6").unwrap_or_default();
    let params = WarehouseParams {
        seed: rng.gen(),
        rack_columns: rng.gen_range(2..=4),
        rack_rows: rng.gen_range(3..=6),
        rack_length_m: rng.gen_range(5.0..=9.0),
        aisle_width_m: rng.gen_range(2.0..=3.0),
        cross_aisle_m: rng.gen_range(2.6..=3.6),
        loading_depth_m: rng.gen_range(5.0..=9.0),
        pallets: rng.gen_range(2..=10),
        open_shelf_fraction: rng.gen_range(0.2..=0.6),
        rotation_deg: rng.gen_range(-3.0..=3.0),
        ..WarehouseParams::default()
    };
    let mut scenario = base.clone();
    scenario.name = format!("warehouse-s{seed}");
    scenario.world = WorldRef::Warehouse { params };
    scenario.crowd = drawn_crowd(&mut rng, &base.crowd, 0);
    scenario.crowd.count = scenario.crowd.count.min(8);
    scenario.crowd.lookalikes = scenario.crowd.lookalikes.min(scenario.crowd.count);
    Case {
        scenario,
        seed,
        group: "warehouse".to_string(),
    }
}

/// The built-in scenarios of the `paper` suite: paper-4 … paper-11 and paper-1.
pub const PAPER_SCENARIOS: [&str; 5] = ["paper-1", "paper-4", "paper-6", "paper-7", "paper-11"];

/// One procedural building of the `generated` suite.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Building {
    /// The generator's seed.
    pub seed: u64,
    pub style: BuildingStyle,
}

impl Building {
    /// `grid` or `tree`.
    pub fn style_label(&self) -> &'static str {
        match self.style {
            BuildingStyle::Grid => "grid",
            BuildingStyle::Tree => "tree",
        }
    }

    /// `base` (its crowd, robot, sensors) moved into this building.
    pub fn with_scenario(&self, base: &Scenario, name: String) -> Scenario {
        let mut s = base.clone();
        s.name = name;
        s.world = WorldRef::Generated {
            params: BuildingParams {
                seed: self.seed,
                style: self.style,
                ..BuildingParams::default()
            },
        };
        s
    }
}

/// Two grid-style buildings (with loops) and two tree-style ones (junction-rich, no loops).
pub const BUILDINGS: [Building; 4] = [
    Building {
        seed: 1,
        style: BuildingStyle::Grid,
    },
    Building {
        seed: 2,
        style: BuildingStyle::Grid,
    },
    Building {
        seed: 3,
        style: BuildingStyle::Tree,
    },
    Building {
        seed: 4,
        style: BuildingStyle::Tree,
    },
];

/// A built-in suite by name (`paper` or `generated`); `None` for any other name.
pub fn builtin_suite(name: &str) -> Option<Vec<Scenario>> {
    match name {
        "paper" => PAPER_SCENARIOS
            .iter()
            .map(|n| Scenario::builtin(n))
            .collect(),
        "generated" => Some(generated_suite()),
        _ => None,
    }
}

/// The built-in `generated` scenario in each of [`BUILDINGS`], named
/// `generated-{style}-{seed}`.
pub fn generated_suite() -> Vec<Scenario> {
    let base = Scenario::builtin("generated").unwrap_or_default();
    BUILDINGS
        .iter()
        .map(|b| b.with_scenario(&base, format!("generated-{}-{}", b.style_label(), b.seed)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_suites_resolve_and_the_generated_one_has_four_distinct_buildings() {
        let paper = builtin_suite("paper").expect("paper suite");
        assert_eq!(paper.len(), PAPER_SCENARIOS.len());
        let generated = builtin_suite("generated").expect("generated suite");
        assert_eq!(generated.len(), 4);
        let names: Vec<&str> = generated.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "generated-grid-1",
                "generated-grid-2",
                "generated-tree-3",
                "generated-tree-4"
            ]
        );
        assert!(builtin_suite("nope").is_none());
    }

    #[test]
    fn a_drawn_case_is_found_by_the_name_its_report_gives_it_and_nothing_else_is() {
        for seed in [1, 28, 150] {
            let g = generated_case(seed);
            assert_eq!(case_by_name(&g.scenario.name), Some(g.clone()));
            // The other style's name is not a case that seed draws.
            let other = if g.scenario.name.contains("-grid-") {
                g.scenario.name.replace("-grid-", "-tree-")
            } else {
                g.scenario.name.replace("-tree-", "-grid-")
            };
            assert_eq!(case_by_name(&other), None, "{other}");
            let w = warehouse_case(seed);
            assert_eq!(case_by_name(&format!("warehouse-s{seed}")), Some(w));
        }
        // Every drawn case writes out as TOML and reads back the same (half the drawn
        // generator seeds exceed TOML's signed integers).
        for c in suite_cases("generated", 40, 0)
            .unwrap()
            .into_iter()
            .chain(suite_cases("warehouse", 40, 0).unwrap())
        {
            let text = c.scenario.try_to_toml_string().expect("writes as TOML");
            let back = Scenario::from_toml_str(&text, "case.toml").expect("reads back");
            assert_eq!(back, c.scenario, "{}", c.scenario.name);
        }
        for bad in [
            "generated-s3",
            "warehouse-s",
            "warehouse-s+3",
            "warehouse-sx",
            "paper-1",
            "",
        ] {
            assert_eq!(case_by_name(bad), None, "{bad:?}");
        }
    }

    #[test]
    fn generated_suite_draws_a_distinct_valid_building_per_seed_in_both_styles() {
        let cases = suite_cases("generated", 24, 0).expect("generated suite");
        assert_eq!(cases.len(), 24);
        let mut worlds = Vec::new();
        for c in &cases {
            c.scenario
                .validate("test")
                .expect("drawn scenario is valid");
            let w = c.scenario.resolve_world().expect("drawn building resolves");
            assert!(c.scenario.crowd.lookalikes <= c.scenario.crowd.count);
            worlds.push(w.grid);
        }
        for i in 0..worlds.len() {
            for j in 0..i {
                assert_ne!(worlds[i], worlds[j], "cases {i} and {j} share a building");
            }
        }
        let groups: std::collections::BTreeSet<&str> =
            cases.iter().map(|c| c.group.as_str()).collect();
        assert_eq!(groups.len(), 2, "both styles: {groups:?}");
        // Same seed, same case; an offset gives other buildings.
        assert_eq!(generated_case(7), generated_case(7));
        assert_eq!(
            suite_cases("generated", 2, 5).unwrap()[0],
            generated_case(6)
        );
    }

    /// Building 169 is large for its crowd's reach (14 m round the robot): one search for
    /// its eighth walker's first spot (120 lane points drawn over the whole building) found
    /// none there, and the whole default hold-out bench (seeds 151–300) stopped on it.
    #[test]
    fn a_drawn_crowd_finds_its_spots_in_a_large_building() {
        let case = generated_case(169);
        let world = case
            .scenario
            .resolve_world()
            .expect("building 169 resolves");
        assert!(
            case.scenario.crowd.count >= 8,
            "{}",
            case.scenario.crowd.count
        );
        let sim = tagalong_sim::Simulator::new(&case.scenario, world, case.seed)
            .expect("the crowd of building 169 is placed");
        assert_eq!(sim.truth().people.len(), case.scenario.crowd.count + 1);
    }

    #[test]
    fn warehouse_suite_draws_valid_warehouses() {
        for c in suite_cases("warehouse", 6, 0).expect("warehouse suite") {
            c.scenario.validate("test").expect("valid");
            c.scenario.resolve_world().expect("warehouse resolves");
        }
    }

    #[test]
    fn paper_cases_are_scenario_major_then_seed() {
        let cases = suite_cases("paper", 3, 10).expect("paper");
        assert_eq!(cases.len(), 15);
        assert_eq!(
            (cases[0].scenario.name.as_str(), cases[0].seed),
            ("paper-1", 11)
        );
        assert_eq!(
            (cases[2].scenario.name.as_str(), cases[2].seed),
            ("paper-1", 13)
        );
        assert_eq!(cases[3].scenario.name, "paper-4");
    }
}
