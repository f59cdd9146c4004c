//! `tagalong bench`: scenarios × seeds × predictors in parallel, every baseline in the same
//! run, and a report with the counts behind every rate.

use crate::commands::load_scenario;
use crate::compare::pct;
use anyhow::{bail, Context, Result};
use clap::Args;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use tagalong_eval::run_metrics::RunMetrics;
use tagalong_eval::shards::{PartialResult, Shard, SuiteId, PARTIAL_FORMAT};
use tagalong_eval::stats::{mean, wilson_interval};
use tagalong_eval::summary::{summarize, PredictorSummary};
use tagalong_eval::FailureCause;
use tagalong_eval::TimelineScore;
use tagalong_harness::suites::Case;
use tagalong_harness::{run_scenario, RunOptions, RunOutput, TraceSample};
use tagalong_prediction::PredictorKind;
use tagalong_viz::{bar_chart, cdf_chart, histogram, BarGroup};

/// `tagalong bench [ARGS]`, or `tagalong bench merge DIR… --out OUT`.
#[derive(Args, Clone)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct BenchCommand {
    #[command(subcommand)]
    pub sub: Option<BenchSub>,
    #[command(flatten)]
    pub args: BenchArgs,
}

#[derive(clap::Subcommand, Clone)]
pub enum BenchSub {
    /// Merge the shards written by `bench --shard K/N` (one folder each) into the report one
    /// unsharded run writes: checks they are of one suite and build, none missing or doubled.
    Merge(MergeArgs),
    /// Compare the predictors of `results.json` files on the same cases: each rate with a
    /// case-bootstrap interval, and every pair's paired difference (a run's events are not
    /// independent, so these intervals resample whole cases; docs/evaluation.md).
    Compare(crate::compare::CompareArgs),
}

#[derive(Args, Clone)]
pub struct MergeArgs {
    /// The shards' output folders (each holds a partial.json).
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Output folder for results.json, report.md and the plots.
    #[arg(long, default_value = "out/bench")]
    pub out: PathBuf,
}

#[derive(Args, Clone, Serialize, Deserialize)]
pub struct BenchArgs {
    /// `paper` (paper-1 … paper-11), `generated` (a procedural building drawn per seed),
    /// `warehouse` (a SLAM-like warehouse drawn per seed), or a comma-separated list of
    /// scenario names/files.
    #[arg(long, default_value = "paper")]
    pub suite: String,
    /// Seeds (1..=K; in `generated` and `warehouse` each seed is its own building). Default
    /// per suite: paper 24 (≈ 130–170 scored events per predictor), generated 150 (≈ 1.2–1.7
    /// scored events per building and predictor, ≈ 180–250), warehouse 48, lists 24.
    #[arg(long)]
    pub seeds: Option<u64>,
    /// Run seeds OFFSET+1 ..= OFFSET+K instead of 1..=K (report on seeds not tuned on).
    /// Default 0.
    #[arg(long, default_value_t = 0)]
    pub seed_offset: u64,
    /// Predictors to compare (all four by default, in the same run).
    #[arg(long, value_delimiter = ',', default_value = "none,cv,map,belief")]
    pub predictors: Vec<PredictorKind>,
    /// Parallel workers (default: the available cores).
    #[arg(long)]
    #[serde(skip)]
    pub jobs: Option<usize>,
    /// Override every scenario's duration, s.
    #[arg(long)]
    pub duration: Option<f64>,
    /// Output folder.
    #[arg(long, default_value = "out/bench")]
    #[serde(skip)]
    pub out: PathBuf,
    /// Also write each run's files (metrics.json, run.svg …) under OUT/runs/.
    #[arg(long)]
    #[serde(skip)]
    pub keep_runs: bool,
    /// Who drives: the stack, or the placeholder that follows the true target (to evaluate
    /// perception and localisation alone).
    #[arg(long, value_enum, default_value = "stack")]
    pub driver: crate::commands::DriverArg,
    /// A stack configuration TOML applied to every run (see `tagalong config`), for ablations.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Run only the K-th of N deterministic, balanced slices of the runs (1-based, e.g.
    /// `--shard 3/8`) and write OUT/partial.json for `tagalong bench merge` (docs/cluster.md).
    #[arg(long)]
    #[serde(skip)]
    pub shard: Option<Shard>,
}

impl BenchArgs {
    fn seeds(&self) -> u64 {
        self.seeds
            .unwrap_or_else(|| tagalong_harness::suites::default_seeds(&self.suite))
    }
}

/// One run as the report needs it (a shard stores these; traces are not kept).
#[derive(Serialize, Deserialize)]
struct BenchRun {
    metrics: RunMetrics,
    timeline_score: TimelineScore,
}

/// What makes two shards parts of one suite: every argument that changes the runs, and the
/// stack configuration itself (not just its path).
fn suite_id(
    a: &BenchArgs,
    stack: &tagalong_runtime::StackConfig,
    total_runs: usize,
) -> Result<SuiteId> {
    Ok(SuiteId {
        suite: a.suite.clone(),
        tool_version: env!("CARGO_PKG_VERSION").to_string(),
        definition: serde_json::json!({
            "args": serde_json::to_value(a)?,
            "seeds": a.seeds(),
            "stack": serde_json::to_value(stack)?,
        }),
        total_runs,
    })
}

fn suite_cases(a: &BenchArgs) -> Result<Vec<Case>> {
    let seeds = a.seeds();
    if seeds == 0 || seeds > 100_000 {
        bail!("--seeds: must be in 1..=100000, got {seeds}");
    }
    if let Some(cases) = tagalong_harness::suites::suite_cases(&a.suite, seeds, a.seed_offset) {
        return Ok(cases);
    }
    let names: Vec<&str> = a
        .suite
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .collect();
    if names.is_empty() {
        bail!("--suite: no scenarios named");
    }
    let scenarios = names
        .iter()
        .map(|n| load_scenario(n))
        .collect::<Result<Vec<_>>>()?;
    Ok(tagalong_harness::suites::scenarios_cases(
        &scenarios,
        seeds,
        a.seed_offset,
    ))
}

/// Every run of the suite, in canonical order: case (scenario, seed), then predictor.
fn all_jobs(cases: &[Case], predictors: &[PredictorKind]) -> Vec<(usize, PredictorKind)> {
    (0..cases.len())
        .flat_map(|c| predictors.iter().map(move |&p| (c, p)))
        .collect()
}

fn run_one(
    a: &BenchArgs,
    stack: &tagalong_runtime::StackConfig,
    case: &Case,
    pred: PredictorKind,
) -> Result<RunOutput> {
    let mut opts = RunOptions::new(case.seed, pred);
    opts.stack = tagalong_runtime::StackConfig {
        predictor: pred,
        ..stack.clone()
    };
    opts.duration_s = a.duration;
    opts.driver = a.driver.into();
    run_scenario(&case.scenario, &opts, &mut |_| {}).map_err(|e| {
        anyhow::anyhow!(
            "run {} seed {} predictor {pred}: {e}",
            case.scenario.name,
            case.seed
        )
    })
}

/// Build every case's world and simulator that these runs use, before any run: a case that
/// cannot be built (a drawn crowd with no room, a world that does not resolve) stops the bench
/// at once, naming the case, instead of after every other run has been made and thrown away.
fn check_cases(
    cases: &[Case],
    all: &[(usize, PredictorKind)],
    positions: &[usize],
    workers: usize,
) -> Result<()> {
    let mut used: Vec<usize> = positions.iter().map(|&k| all[k].0).collect();
    used.sort_unstable();
    used.dedup();
    let checks = crate::progress::run_with_bar(
        "check",
        &used,
        workers,
        |&c| {
            let case = &cases[c];
            let world = case.scenario.resolve_world().map_err(|e| e.to_string())?;
            tagalong_sim::Simulator::new(&case.scenario, world, case.seed)
                .map(drop)
                .map_err(|e| e.to_string())
        },
        |&c| format!("{} s{}", cases[c].scenario.name, cases[c].seed),
    );
    for (&c, r) in used.iter().zip(checks) {
        let case = &cases[c];
        match r {
            Ok(Ok(())) => {}
            Ok(Err(e)) => bail!(
                "case {} seed {} cannot be run (checked before any run): {e}",
                case.scenario.name,
                case.seed
            ),
            Err(e) => bail!("case {} seed {}: {e}", case.scenario.name, case.seed),
        }
    }
    Ok(())
}

pub fn main(cmd: &BenchCommand) -> Result<()> {
    match &cmd.sub {
        Some(BenchSub::Merge(m)) => merge(m),
        Some(BenchSub::Compare(c)) => crate::compare::compare(c),
        None => run(&cmd.args),
    }
}

pub fn run(a: &BenchArgs) -> Result<()> {
    crate::checks::count_in("--seeds", a.seeds(), 1)?;
    if let Some(j) = a.jobs {
        crate::checks::count_in("--jobs", j as u64, 1)?;
    }
    if let Some(d) = a.duration {
        crate::checks::duration("--duration", d)?;
    }
    if a.predictors.is_empty() {
        bail!("--predictors: name at least one predictor");
    }
    crate::checks::prepare_out_dir("--out", &a.out)?;
    let cases = suite_cases(a)?;
    let stack = crate::commands::load_stack_config(a.config.as_deref())?;
    let all = all_jobs(&cases, &a.predictors);
    let shard = a.shard.unwrap_or(Shard::WHOLE);
    let positions: Vec<usize> = shard.positions(all.len()).collect();
    let workers = a
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1);
    let started = std::time::Instant::now();
    check_cases(&cases, &all, &positions, workers)?;
    let results = crate::progress::run_with_bar(
        "bench",
        &positions,
        workers,
        |&k| {
            let (c, p) = all[k];
            run_one(a, &stack, &cases[c], p)
        },
        |&k| {
            let (c, p) = all[k];
            format!("{} s{} {}", cases[c].scenario.name, cases[c].seed, p)
        },
    );
    let wall_s = started.elapsed().as_secs_f64();
    let mut runs = Vec::new();
    for (k, r) in results.into_iter().enumerate() {
        let (c, p) = all[positions[k]];
        match r {
            Ok(Ok(run)) => runs.push(run),
            Ok(Err(e)) => bail!("{e}"),
            Err(e) => bail!(
                "run {} seed {} predictor {p}: {e}",
                cases[c].scenario.name,
                cases[c].seed
            ),
        }
    }
    if a.keep_runs {
        for (k, r) in runs.iter().enumerate() {
            let m = &r.metrics;
            let dir = a
                .out
                .join("runs")
                .join(format!("{}-s{}-{}", m.scenario, m.seed, m.predictor));
            crate::commands::write_run(&dir, &cases[all[positions[k]].0].scenario, r)?;
        }
    }
    if a.shard.is_some() {
        let partial = PartialResult {
            format: PARTIAL_FORMAT,
            suite: suite_id(a, &stack, all.len())?,
            shard,
            runs: positions
                .iter()
                .zip(runs)
                .map(|(&k, r)| {
                    (
                        k,
                        BenchRun {
                            metrics: r.metrics,
                            timeline_score: r.timeline_score,
                        },
                    )
                })
                .collect(),
        };
        // Written last and whole: a shard that failed leaves no partial.json to merge.
        let tmp = a.out.join("partial.json.tmp");
        std::fs::write(&tmp, serde_json::to_string(&partial)? + "\n")
            .with_context(|| format!("writing {}", tmp.display()))?;
        let dst = a.out.join("partial.json");
        std::fs::rename(&tmp, &dst).with_context(|| format!("writing {}", dst.display()))?;
        println!(
            "shard {shard}: {} of {} runs in {wall_s:.0} s → {}",
            partial.runs.len(),
            all.len(),
            dst.display()
        );
        return Ok(());
    }
    let pairs: Vec<(&RunMetrics, &TimelineScore)> = runs
        .iter()
        .map(|r| (&r.metrics, &r.timeline_score))
        .collect();
    let trace_of = |i: usize| Ok(runs[i].trace.clone());
    write_report(a, &cases, &pairs, &trace_of, wall_s, workers)
}

fn merge(m: &MergeArgs) -> Result<()> {
    crate::checks::prepare_out_dir("--out", &m.out)?;
    let mut partials = Vec::new();
    for d in &m.dirs {
        let p = d.join("partial.json");
        let text = tagalong_maps::file::read_to_string_limited(&p, 1 << 30)
            .map_err(|e| anyhow::anyhow!("{e}"))
            .with_context(|| format!("reading shard {}", p.display()))?;
        let partial: PartialResult<BenchRun> = serde_json::from_str(&text)
            .with_context(|| format!("{}: not a bench partial result", p.display()))?;
        partials.push((d.display().to_string(), partial));
    }
    // The suite's arguments come from the shards themselves (the merge checks they agree).
    let mut a: BenchArgs = match partials.first() {
        Some((_, p)) => serde_json::from_value(p.suite.definition["args"].clone())
            .context("reading the suite's arguments from the first shard")?,
        None => bail!("no shards given"),
    };
    a.out = m.out.clone();
    let workers = partials.first().map_or(1, |(_, p)| p.shard.count);
    let runs = tagalong_eval::shards::merge(partials).map_err(|e| anyhow::anyhow!("{e}"))?;
    let cases = suite_cases(&a)?;
    let stack = crate::commands::load_stack_config(a.config.as_deref())?;
    let all = all_jobs(&cases, &a.predictors);
    let pairs: Vec<(&RunMetrics, &TimelineScore)> = runs
        .iter()
        .map(|r| (&r.metrics, &r.timeline_score))
        .collect();
    // Shards keep no traces: the few runs whose events are drawn are simulated again
    // (deterministic, so the pictures equal an unsharded run's).
    let trace_of = |i: usize| {
        let (c, p) = all[i];
        Ok(run_one(&a, &stack, &cases[c], p)?.trace)
    };
    write_report(&a, &cases, &pairs, &trace_of, 0.0, workers)
}

fn opt(x: Option<f64>, unit: &str) -> String {
    x.map_or("–".into(), |v| format!("{v:.2}{unit}"))
}

/// Millimetre resolution, for localisation errors.
fn opt3(x: Option<f64>, unit: &str) -> String {
    x.map_or("–".into(), |v| format!("{v:.3}{unit}"))
}

/// The report of a suite's runs (in canonical order). Rows are per case group: the scenario for
/// `paper` and scenario lists, the building style for `generated`.
fn write_report(
    a: &BenchArgs,
    cases: &[Case],
    runs: &[(&RunMetrics, &TimelineScore)],
    trace_of: &dyn Fn(usize) -> Result<Vec<TraceSample>>,
    wall_s: f64,
    workers: usize,
) -> Result<()> {
    let out = &a.out;
    let by_pred = |p: PredictorKind| -> Vec<&RunMetrics> {
        runs.iter()
            .map(|r| r.0)
            .filter(|m| m.predictor == p)
            .collect()
    };
    let summaries: Vec<PredictorSummary> = a
        .predictors
        .iter()
        .map(|&p| {
            let runs: Vec<_> = runs
                .iter()
                .filter(|r| r.0.predictor == p)
                .copied()
                .collect();
            summarize(p, &runs)
        })
        .collect();
    let group_of: BTreeMap<&str, &str> = cases
        .iter()
        .map(|c| (c.scenario.name.as_str(), c.group.as_str()))
        .collect();
    let group = |m: &RunMetrics| -> String {
        group_of
            .get(m.scenario.as_str())
            .map_or_else(|| m.scenario.clone(), |g| g.to_string())
    };
    let mut cats: Vec<String> = Vec::new();
    for c in cases {
        if !cats.contains(&c.group) {
            cats.push(c.group.clone());
        }
    }
    let scenarios: Vec<tagalong_sim::Scenario> = cases.iter().map(|c| c.scenario.clone()).collect();
    // Per group × predictor counts.
    let mut per_scenario: BTreeMap<(String, String), (usize, usize)> = BTreeMap::new();
    for (m, _) in runs {
        let e = per_scenario
            .entry((group(m), m.predictor.to_string()))
            .or_default();
        e.0 += m.reacquisition.successes;
        e.1 += m.occlusions.events;
    }
    let case_rows: Vec<crate::compare::CaseRow> = runs
        .iter()
        .map(|(m, _)| crate::compare::CaseRow::of(m))
        .collect();
    let labels: Vec<String> = a.predictors.iter().map(|p| p.to_string()).collect();
    let (comparison_md, comparison) = crate::compare::section(
        &case_rows,
        &labels,
        &tagalong_eval::paired::BootstrapConfig::default(),
    );
    let json = serde_json::json!({
        "suite": a.suite,
        "seeds": a.seeds(),
        "wall_seconds": wall_s,
        "workers": workers,
        "summary": summaries,
        "per_scenario": per_scenario.iter().map(|((s, p), (ok, n))| serde_json::json!({
            "scenario": s, "predictor": p, "successes": ok, "events": n,
            "rate": if *n > 0 { Some(*ok as f64 / *n as f64) } else { None },
        })).collect::<Vec<_>>(),
        "comparison": comparison,
        "runs": runs.iter().map(|r| r.0).collect::<Vec<_>>(),
    });
    write(
        out,
        "results.json",
        serde_json::to_string_pretty(&json)? + "\n",
    )?;

    // Charts.
    let groups: Vec<BarGroup> = a
        .predictors
        .iter()
        .map(|p| {
            let (values, intervals) = cats
                .iter()
                .map(|c| {
                    let (ok, n) = per_scenario
                        .get(&(c.clone(), p.to_string()))
                        .copied()
                        .unwrap_or((0, 0));
                    let v = if n > 0 {
                        ok as f64 / n as f64
                    } else {
                        f64::NAN
                    };
                    (v, (n > 0).then(|| wilson_interval(ok, n)))
                })
                .unzip();
            BarGroup {
                name: p.to_string(),
                values,
                intervals,
            }
        })
        .collect();
    write(
        out,
        "reacquisition_rate.svg",
        bar_chart(
            "Re-acquisition rate (Wilson 95 % CI)",
            "rate",
            &cats,
            &groups,
            1.0,
        ),
    )?;
    let cdf_series: Vec<(String, Vec<f64>, usize)> = a
        .predictors
        .iter()
        .zip(&summaries)
        .map(|(p, s)| {
            let times: Vec<f64> = by_pred(*p)
                .iter()
                .flat_map(|m| m.reacquisition.times_s.clone())
                .collect();
            (p.to_string(), times, s.events)
        })
        .collect();
    write(
        out,
        "time_to_reacquire_cdf.svg",
        cdf_chart(
            "Time to re-acquire (share of all events)",
            "seconds from the start of the occlusion",
            &cdf_series,
            20.0,
        ),
    )?;
    let durations: Vec<f64> = a
        .predictors
        .first()
        .map(|p| {
            by_pred(*p)
                .iter()
                .flat_map(|m| m.occlusions.durations_s.clone())
                .collect()
        })
        .unwrap_or_default();
    write(
        out,
        "occlusion_durations.svg",
        histogram(
            "Occlusion durations (one predictor's runs)",
            "seconds",
            &durations,
            1.0,
            13.0,
            12,
        ),
    )?;
    crate::picture::write_event_pictures(out, &scenarios, runs, trace_of, 4)?;

    // Markdown report.
    let mut md = String::new();
    let _ = writeln!(md, "# tagalong bench: suite `{}`\n", a.suite);
    let _ = writeln!(
        md,
        "{} runs ({} cases × {} predictors, {} driver), {:.0} s wall on {} workers. \
         Reproduce: `tagalong bench --suite {} --seeds {}{} --out {}`.\n",
        runs.len(),
        cases.len(),
        a.predictors.len(),
        match a.driver {
            crate::commands::DriverArg::Stack => "stack",
            crate::commands::DriverArg::Truth => "placeholder truth-following",
        },
        wall_s,
        workers,
        a.suite,
        a.seeds(),
        reproduce_flags(a),
        out.display()
    );
    let _ = writeln!(md, "Definitions: docs/evaluation.md. Rates are successes / scored events (censored events excluded), with Wilson 95 % intervals.\n");
    let _ = writeln!(md, "| predictor | events | re-acquired | rate [95 % CI] | 1–7 s events | rate 1–7 s | median / p90 time to re-acquire | ID switches (per 20 min) | re-tag failures | collisions people / walls | min clearance | following mean / in range | stands behind the target ≥ 5 s (total) | tick p50 / p99 |");
    let _ = writeln!(
        md,
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for s in &summaries {
        let _ = writeln!(
            md,
            "| {} | {} (+{} censored) | {} | {} [{:.1}–{:.1} %] | {} | {} ({}/{}) | {} / {} | {} ({:.2}) | {} | {} / {} | {:.2} m | {} / {} | {} ({:.0} s) | {} / {} |",
            s.predictor,
            s.events,
            s.censored,
            s.successes,
            pct(s.rate),
            100.0 * s.rate_ci95.0,
            100.0 * s.rate_ci95.1,
            s.events_1_to_7_s,
            pct(s.rate_1_to_7_s),
            s.successes_1_to_7_s,
            s.events_1_to_7_s,
            opt(s.median_time_to_reacquire_s, " s"),
            opt(s.p90_time_to_reacquire_s, " s"),
            s.id_switches,
            s.id_switches_per_20_min,
            s.retag_failures,
            s.collisions_people,
            s.collisions_walls,
            s.min_clearance_m,
            opt(s.mean_following_distance_m, " m"),
            pct(s.mean_time_in_range),
            s.stalls,
            s.stall_s,
            opt(s.tick_latency_p50_us, " µs"),
            opt(s.tick_latency_p99_us, " µs"),
        );
    }
    md.push_str(&comparison_md);
    let _ = writeln!(
        md,
        "\n## Why events failed (late or re-tag failure), by what the stack did after the target reappeared\n"
    );
    let _ = writeln!(md, "| predictor | events that began with the target held | re-acquired | rate [95 % CI] | operator re-tags |");
    let _ = writeln!(md, "|---|---|---|---|---|");
    for s in &summaries {
        let ci = wilson_interval(s.successes_held_at_start, s.events_held_at_start);
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} [{:.1}–{:.1} %] | {} |",
            s.predictor,
            s.events_held_at_start,
            s.successes_held_at_start,
            pct(s.rate_held_at_start),
            100.0 * ci.0,
            100.0 * ci.1,
            s.operator_retags,
        );
    }
    let _ = writeln!(md);
    let _ = writeln!(md, "| predictor | failed | on another person | on nobody (ghost) | on the target, > 0.5 m off | not tracked | robot–target distance at reappearance: successes / failures (median) |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|");
    for s in &summaries {
        let n = |c: FailureCause| s.failures_by_cause.get(&c).copied().unwrap_or(0);
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} / {} |",
            s.predictor,
            FailureCause::ALL.into_iter().map(n).sum::<usize>(),
            n(FailureCause::WrongPerson),
            n(FailureCause::Ghost),
            n(FailureCause::Imprecise),
            n(FailureCause::NotReacquired),
            opt(s.median_distance_at_reappearance_m.0, " m"),
            opt(s.median_distance_at_reappearance_m.1, " m"),
        );
    }
    let _ = writeln!(
        md,
        "\n## Safety (contacts by kind, stale inputs; docs/evaluation.md)\n"
    );
    let _ = writeln!(md, "| predictor | contacts: robot moving towards / person walked into robot | stale episodes | max stop latency | unstopped episodes | distance while stale |");
    let _ = writeln!(md, "|---|---|---|---|---|---|");
    for s in &summaries {
        let _ = writeln!(
            md,
            "| {} | {} / {} | {} | {:.2} s | {} | {:.2} m |",
            s.predictor,
            s.collisions_people_robot_moving_towards,
            s.collisions_people_walked_into_robot,
            s.stale_episodes,
            s.max_stop_latency_s,
            s.unstopped_episodes,
            s.distance_while_stale_m,
        );
    }
    let _ = writeln!(md, "\n## Per scenario (re-acquired / events)\n");
    let _ = write!(md, "| scenario |");
    for p in &a.predictors {
        let _ = write!(md, " {p} |");
    }
    let _ = writeln!(md);
    let _ = writeln!(md, "|---|{}", "---|".repeat(a.predictors.len()));
    for c in &cats {
        let _ = write!(md, "| {c} |");
        for p in &a.predictors {
            let (ok, n) = per_scenario
                .get(&(c.clone(), p.to_string()))
                .copied()
                .unwrap_or((0, 0));
            let _ = write!(
                md,
                " {ok}/{n} ({}) |",
                pct((n > 0).then(|| ok as f64 / n as f64))
            );
        }
        let _ = writeln!(md);
    }
    let _ = writeln!(
        md,
        "\n## Perception and localisation per scenario (mean over runs)\n"
    );
    let _ = writeln!(md, "| scenario | runs | ATE position | ATE heading | along-track mean (signed) | along-track RMSE | cross-track RMSE | target RMSE while visible | MOTA | FN / FP / IDSW per GT | MOTP | IDF1 | tracker ID switches (MOT) | ghosts / min |");
    let _ = writeln!(
        md,
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for c in &cats {
        let rs: Vec<&RunMetrics> = runs
            .iter()
            .map(|r| r.0)
            .filter(|m| &group(m) == c)
            .collect();
        let f = |g: &dyn Fn(&RunMetrics) -> Option<f64>| {
            mean(&rs.iter().filter_map(|m| g(m)).collect::<Vec<_>>())
        };
        let _ = writeln!(
            md,
            "| {c} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            rs.len(),
            opt3(f(&|m| Some(m.localization.ate_rmse_m)), " m"),
            opt(f(&|m| Some(m.localization.ate_rmse_deg)), "°"),
            opt3(f(&|m| Some(m.localization.track.along_mean_m)), " m"),
            opt3(f(&|m| Some(m.localization.track.along_rmse_m)), " m"),
            opt3(f(&|m| Some(m.localization.track.cross_rmse_m)), " m"),
            opt(f(&|m| m.tracking.target_rmse_visible_m), " m"),
            opt(f(&|m| m.tracking.mota), ""),
            mot_parts(&rs),
            opt(f(&|m| m.tracking.motp_m), " m"),
            opt(f(&|m| m.tracking.idf1), ""),
            rs.iter().map(|m| m.tracking.mot_id_switches).sum::<usize>(),
            opt(f(&|m| Some(m.tracking.ghosts_per_min)), ""),
        );
    }
    let _ = writeln!(md, "\n## Plots\n\n![re-acquisition](reacquisition_rate.svg)\n![time to re-acquire](time_to_reacquire_cdf.svg)\n![occlusion durations](occlusion_durations.svg)\n\nEvent trajectories: `events/*.svg`.");
    write(out, "report.md", md.clone())?;
    print!("{md}");
    Ok(())
}

/// MOTA's parts pooled over runs, each as a fraction of the ground-truth instances:
/// "FN / FP / IDSW" (so that 1 − their sum is the pooled MOTA).
fn mot_parts(rs: &[&RunMetrics]) -> String {
    let sum = |g: &dyn Fn(&RunMetrics) -> usize| rs.iter().map(|m| g(m)).sum::<usize>();
    let gt = sum(&|m| m.tracking.mot_ground_truth);
    if gt == 0 {
        return "–".to_string();
    }
    let frac = |n: usize| n as f64 / gt as f64;
    format!(
        "{:.3} / {:.3} / {:.3}",
        frac(sum(&|m| m.tracking.mot_false_negatives)),
        frac(sum(&|m| m.tracking.mot_false_positives)),
        frac(sum(&|m| m.tracking.mot_id_switches)),
    )
}

/// The non-default flags of this run, for the report's "reproduce" line.
fn reproduce_flags(a: &BenchArgs) -> String {
    let mut f = String::new();
    if matches!(a.driver, crate::commands::DriverArg::Truth) {
        f.push_str(" --driver truth");
    }
    if a.seed_offset > 0 {
        let _ = write!(f, " --seed-offset {}", a.seed_offset);
    }
    if let Some(c) = &a.config {
        let _ = write!(f, " --config {}", c.display());
    }
    if let Some(d) = a.duration {
        let _ = write!(f, " --duration {d}");
    }
    let preds: Vec<String> = a.predictors.iter().map(|p| p.to_string()).collect();
    if preds.join(",") != "none,cv,map,belief" {
        let _ = write!(f, " --predictors {}", preds.join(","));
    }
    f
}

fn write(dir: &Path, name: &str, text: String) -> Result<()> {
    let p = dir.join(name);
    std::fs::write(&p, text).with_context(|| format!("writing {}", p.display()))
}
