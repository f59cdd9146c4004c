//! The benchmark suites, defined once: `paper` (the paper's scenes) and `generated` (four
//! procedural buildings). `tagalong bench` runs them; the offline prediction evaluation cuts
//! its losses from the same four buildings.

use tagalong_maps::generator::{BuildingParams, BuildingStyle};
use tagalong_sim::{Scenario, WorldRef};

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
}
