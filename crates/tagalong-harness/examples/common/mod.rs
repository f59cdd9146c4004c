//! What the diagnostic probes read from their command line in common: `SCENARIOS`
//! (comma-separated, first positional), `SEEDS` (second) and `--seed-offset K` anywhere, so a
//! probe runs seeds `K+1 ..= K+SEEDS` (tune on some seeds, report on others) (`crowd_probe`,
//! `switch_probe`); a scenario by name and a stack configuration file (every probe). Each
//! probe compiles this module on its own and uses a part of it.
#![allow(dead_code)]

use tagalong_runtime::StackConfig;
use tagalong_sim::Scenario;

/// A built-in scenario, or a drawn bench case by its report name (`generated-tree-s28`).
pub fn scenario_named(name: &str) -> Scenario {
    Scenario::builtin(name)
        .or_else(|| tagalong_harness::suites::case_by_name(name).map(|c| c.scenario))
        .expect("a built-in scenario or a drawn case's name")
}

/// The stack configuration in the TOML file at `path`, or the default without one.
pub fn stack_config(path: Option<&str>) -> StackConfig {
    match path {
        Some(path) => toml::from_str(&std::fs::read_to_string(path).expect("config file"))
            .expect("stack configuration"),
        None => StackConfig::default(),
    }
}

/// The scenarios, the seed count and the seed offset of a probe's command line.
pub struct ProbeArgs {
    pub scenarios: Vec<String>,
    pub seeds: u64,
    pub offset: u64,
}

impl ProbeArgs {
    /// `args[1]` (or `default_scenarios`), `args[2]` (or 2) and `--seed-offset` (or 0).
    pub fn parse(args: &[String], default_scenarios: &str) -> Self {
        let scenarios = args
            .get(1)
            .map_or(default_scenarios, String::as_str)
            .split(',')
            .map(str::to_string)
            .collect();
        let seeds = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(2);
        let offset = args
            .iter()
            .position(|a| a == "--seed-offset")
            .and_then(|i| args.get(i + 1))
            .and_then(|s| s.parse().ok())
            .unwrap_or(0);
        ProbeArgs {
            scenarios,
            seeds,
            offset,
        }
    }

    /// The seeds to run, `offset + 1 ..= offset + seeds`.
    pub fn seed_range(&self) -> std::ops::RangeInclusive<u64> {
        self.offset + 1..=self.offset + self.seeds
    }
}
