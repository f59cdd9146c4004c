//! Benchmark shards: the K-th of N deterministic, balanced slices of a suite's runs, written
//! as a partial result, and the merge that checks the partials make exactly one whole suite.
//!
//! A batch scheduler (a Slurm job array, a Kubernetes Indexed Job, GNU parallel) runs one
//! shard per task; nothing is shared between tasks but the suite's definition, so a failed
//! shard is re-run alone. The runs of a suite are listed in one canonical order (scenario,
//! then seed, then predictor); shard K of N takes every N-th run starting at K − 1, so each
//! shard gets the same mix of scenarios and predictors (their costs differ by scenario).
//! The merge restores the canonical order, so its output equals one unsharded run's.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;
use thiserror::Error;

/// Shard K of N (1-based K, as a job array index is written: `--shard 2/8`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

/// At most this many shards (more than a suite has runs makes empty shards, which is allowed).
pub const MAX_SHARDS: usize = 100_000;

impl FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Shard, String> {
        let (k, n) = s
            .split_once('/')
            .ok_or_else(|| format!("expected K/N (e.g. 2/8), got {s:?}"))?;
        let parse = |v: &str, what: &str| {
            v.trim()
                .parse::<usize>()
                .map_err(|_| format!("{what} must be a positive integer, got {v:?}"))
        };
        let (index, count) = (parse(k, "K")?, parse(n, "N")?);
        if count == 0 || count > MAX_SHARDS {
            return Err(format!("N must be in 1..={MAX_SHARDS}, got {count}"));
        }
        if index == 0 || index > count {
            return Err(format!("K must be in 1..={count}, got {index}"));
        }
        Ok(Shard { index, count })
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl Shard {
    /// The whole suite as one shard.
    pub const WHOLE: Shard = Shard { index: 1, count: 1 };

    /// Whether the run at `position` in the canonical order belongs to this shard.
    pub fn owns(self, position: usize) -> bool {
        position % self.count == self.index - 1
    }

    /// The canonical positions of this shard's runs among `total` runs.
    pub fn positions(self, total: usize) -> impl Iterator<Item = usize> {
        (self.index - 1..total).step_by(self.count)
    }
}

/// What identifies a suite: two shards merge only if these are equal.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SuiteId {
    /// The `--suite` argument as given.
    pub suite: String,
    /// The tool's version (`CARGO_PKG_VERSION` plus the build's commit when known).
    pub tool_version: String,
    /// Everything else that changes the runs: seeds, predictors, driver, duration, the stack
    /// configuration's text — as a canonical JSON value, compared whole.
    pub definition: serde_json::Value,
    /// Number of runs in the whole suite.
    pub total_runs: usize,
}

/// One shard's output: the suite it belongs to, which slice it is, and its runs as
/// (canonical position, run record) pairs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PartialResult<R> {
    /// Format of this file; bumped when it changes.
    pub format: u32,
    pub suite: SuiteId,
    pub shard: Shard,
    pub runs: Vec<(usize, R)>,
}

/// The current [`PartialResult::format`].
pub const PARTIAL_FORMAT: u32 = 1;

/// Why partial results do not make one suite. `origin` names the file (or folder) a partial
/// came from.
#[derive(Debug, Error, PartialEq)]
pub enum MergeError {
    #[error("no shards given")]
    Empty,
    #[error("{origin}: partial result format {found}, this tool reads format {PARTIAL_FORMAT}")]
    Format { origin: String, found: u32 },
    #[error(
        "{origin}: shard of another suite than {first}: `{field}` differs ({ours} vs {theirs})"
    )]
    OtherSuite {
        origin: String,
        first: String,
        field: &'static str,
        ours: String,
        theirs: String,
    },
    #[error(
        "{origin}: shard {shard} is of a {count}-way split, {first} is of a {expected}-way split"
    )]
    ShardCount {
        origin: String,
        shard: Shard,
        count: usize,
        first: String,
        expected: usize,
    },
    #[error("shard {shard} given twice: {first} and {second}")]
    Duplicate {
        shard: Shard,
        first: String,
        second: String,
    },
    #[error("shard{} {} of {count} missing (re-run {})", if missing.len() > 1 { "s" } else { "" }, join(missing), if missing.len() > 1 { "them" } else { "it" })]
    Missing { missing: Vec<usize>, count: usize },
    #[error("{origin}: shard {shard} should hold runs {expected:?}… ({n_expected} runs) but holds {found:?}… ({n_found} runs): incomplete or edited")]
    WrongRuns {
        origin: String,
        shard: Shard,
        expected: Vec<usize>,
        n_expected: usize,
        found: Vec<usize>,
        n_found: usize,
    },
}

fn join(v: &[usize]) -> String {
    v.iter()
        .map(|k| k.to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

/// Merge shards (each with the name of where it came from) into the suite's runs in canonical
/// order. Checks: same format, same suite (name, version, definition, size), same N, each K
/// once, none missing, and each shard holds exactly its slice.
pub fn merge<R>(partials: Vec<(String, PartialResult<R>)>) -> Result<Vec<R>, MergeError> {
    let Some((first_origin, first)) = partials.first() else {
        return Err(MergeError::Empty);
    };
    let (first_origin, suite, count) =
        (first_origin.clone(), first.suite.clone(), first.shard.count);
    let mut seen: Vec<Option<String>> = vec![None; count];
    for (origin, p) in &partials {
        if p.format != PARTIAL_FORMAT {
            return Err(MergeError::Format {
                origin: origin.clone(),
                found: p.format,
            });
        }
        let differs = |field: &'static str, ours: String, theirs: String| MergeError::OtherSuite {
            origin: origin.clone(),
            first: first_origin.clone(),
            field,
            ours: ours.chars().take(120).collect(),
            theirs: theirs.chars().take(120).collect(),
        };
        if p.suite.suite != suite.suite {
            return Err(differs("suite", p.suite.suite.clone(), suite.suite.clone()));
        }
        if p.suite.tool_version != suite.tool_version {
            return Err(differs(
                "tool_version",
                p.suite.tool_version.clone(),
                suite.tool_version.clone(),
            ));
        }
        if p.suite.definition != suite.definition {
            return Err(differs(
                "definition",
                p.suite.definition.to_string(),
                suite.definition.to_string(),
            ));
        }
        if p.suite.total_runs != suite.total_runs {
            return Err(differs(
                "total_runs",
                p.suite.total_runs.to_string(),
                suite.total_runs.to_string(),
            ));
        }
        if p.shard.count != count {
            return Err(MergeError::ShardCount {
                origin: origin.clone(),
                shard: p.shard,
                count: p.shard.count,
                first: first_origin.clone(),
                expected: count,
            });
        }
        let slot = &mut seen[p.shard.index - 1];
        if let Some(prev) = slot {
            return Err(MergeError::Duplicate {
                shard: p.shard,
                first: prev.clone(),
                second: origin.clone(),
            });
        }
        *slot = Some(origin.clone());
        let expected: Vec<usize> = p.shard.positions(suite.total_runs).collect();
        let found: Vec<usize> = p.runs.iter().map(|(k, _)| *k).collect();
        if expected != found {
            return Err(MergeError::WrongRuns {
                origin: origin.clone(),
                shard: p.shard,
                expected: expected.iter().take(5).copied().collect(),
                n_expected: expected.len(),
                found: found.iter().take(5).copied().collect(),
                n_found: found.len(),
            });
        }
    }
    let missing: Vec<usize> = (1..=count).filter(|k| seen[k - 1].is_none()).collect();
    if !missing.is_empty() {
        return Err(MergeError::Missing { missing, count });
    }
    let mut slots: Vec<Option<R>> = (0..suite.total_runs).map(|_| None).collect();
    for (_, p) in partials {
        for (k, r) in p.runs {
            slots[k] = Some(r);
        }
    }
    // Every position is owned by exactly one shard and each shard held exactly its slice.
    Ok(slots.into_iter().flatten().collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn suite(total: usize) -> SuiteId {
        SuiteId {
            suite: "paper".into(),
            tool_version: "0.1.0".into(),
            definition: serde_json::json!({"seeds": 3}),
            total_runs: total,
        }
    }

    fn shard_of(k: usize, n: usize, total: usize) -> (String, PartialResult<String>) {
        let shard = Shard { index: k, count: n };
        (
            format!("out/shard-{k}"),
            PartialResult {
                format: PARTIAL_FORMAT,
                suite: suite(total),
                shard,
                runs: shard
                    .positions(total)
                    .map(|i| (i, format!("run{i}")))
                    .collect(),
            },
        )
    }

    #[test]
    fn shards_partition_the_runs_and_merge_back_in_order() {
        for n in 1..=7 {
            let total = 20;
            let mut owners = vec![0; total];
            for k in 1..=n {
                for i in (Shard { index: k, count: n }).positions(total) {
                    owners[i] += 1;
                }
            }
            assert!(owners.iter().all(|&o| o == 1), "{n} shards partition");
            // Reverse order on purpose: the merge restores the canonical order.
            let parts: Vec<_> = (1..=n).rev().map(|k| shard_of(k, n, total)).collect();
            let merged = merge(parts).expect("complete");
            let want: Vec<String> = (0..total).map(|i| format!("run{i}")).collect();
            assert_eq!(merged, want);
        }
    }

    #[test]
    fn shards_are_balanced_within_one_run() {
        let total = 480;
        let sizes: Vec<usize> = (1..=7)
            .map(|k| Shard { index: k, count: 7 }.positions(total).count())
            .collect();
        assert!(sizes.iter().max().unwrap() - sizes.iter().min().unwrap() <= 1);
    }

    #[test]
    fn parse_shard_names_the_problem() {
        assert_eq!("2/8".parse::<Shard>(), Ok(Shard { index: 2, count: 8 }));
        for bad in ["0/3", "4/3", "1/0", "x/3", "3", "1/-1", ""] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
        assert!("9/8"
            .parse::<Shard>()
            .unwrap_err()
            .contains("K must be in 1..=8"));
    }

    #[test]
    fn merge_refuses_missing_doubled_foreign_and_incomplete_shards() {
        let err = merge(vec![shard_of(1, 3, 9), shard_of(3, 3, 9)]).unwrap_err();
        assert_eq!(
            err,
            MergeError::Missing {
                missing: vec![2],
                count: 3
            }
        );
        assert!(err.to_string().contains("shard 2 of 3 missing"), "{err}");

        let err = merge(vec![
            shard_of(1, 2, 9),
            shard_of(1, 2, 9),
            shard_of(2, 2, 9),
        ])
        .unwrap_err();
        assert!(matches!(
            err,
            MergeError::Duplicate {
                shard: Shard { index: 1, count: 2 },
                ..
            }
        ));

        let mut other = shard_of(2, 2, 9);
        other.0 = "elsewhere/shard-2".into();
        other.1.suite.tool_version = "0.2.0".into();
        let err = merge(vec![shard_of(1, 2, 9), other]).unwrap_err();
        let text = err.to_string();
        assert!(
            text.contains("elsewhere/shard-2") && text.contains("tool_version"),
            "{text}"
        );

        let mut other = shard_of(2, 2, 9);
        other.1.suite.suite = "generated".into();
        assert!(matches!(
            merge(vec![shard_of(1, 2, 9), other]).unwrap_err(),
            MergeError::OtherSuite { field: "suite", .. }
        ));

        let mut other = shard_of(2, 2, 9);
        other.1.suite.definition = serde_json::json!({"seeds": 4});
        assert!(matches!(
            merge(vec![shard_of(1, 2, 9), other]).unwrap_err(),
            MergeError::OtherSuite {
                field: "definition",
                ..
            }
        ));

        let err = merge(vec![shard_of(1, 2, 9), shard_of(2, 3, 9)]).unwrap_err();
        assert!(matches!(err, MergeError::ShardCount { .. }));

        let mut cut = shard_of(2, 2, 9);
        cut.1.runs.pop();
        assert!(matches!(
            merge(vec![shard_of(1, 2, 9), cut]).unwrap_err(),
            MergeError::WrongRuns { .. }
        ));

        let mut old = shard_of(1, 1, 3);
        old.1.format = 0;
        assert!(matches!(
            merge(vec![old]).unwrap_err(),
            MergeError::Format { .. }
        ));
        assert_eq!(merge::<String>(vec![]).unwrap_err(), MergeError::Empty);
    }
}
