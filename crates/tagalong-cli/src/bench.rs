//! `tagalong bench`: scenarios × seeds × predictors in parallel, every baseline in the same
//! run, and a report with the counts behind every rate.

use crate::commands::load_scenario;
use anyhow::{bail, Context, Result};
use clap::Args;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use tagalong_eval::run_metrics::RunMetrics;
use tagalong_eval::stats::{mean, wilson_interval};
use tagalong_eval::summary::{summarize, PredictorSummary};
use tagalong_eval::FailureCause;
use tagalong_harness::{run_scenario, RunOptions, RunOutput};
use tagalong_prediction::PredictorKind;
use tagalong_sim::Scenario;
use tagalong_viz::{bar_chart, cdf_chart, histogram, BarGroup};

#[derive(Args, Clone)]
pub struct BenchArgs {
    /// `paper` (paper-4 … paper-11 and paper-1) or `generated` (procedural buildings), or a
    /// comma-separated list of scenario names/files.
    #[arg(long, default_value = "paper")]
    pub suite: String,
    /// Seeds per scenario (1..=K). Default 24: ≥ 200 scored events of 1–7 s per predictor on
    /// the paper suite, `none` included (docs/benchmarks.md).
    #[arg(long, default_value_t = 24)]
    pub seeds: u64,
    /// Predictors to compare (all four by default, in the same run).
    #[arg(long, value_delimiter = ',', default_value = "none,cv,map,belief")]
    pub predictors: Vec<PredictorKind>,
    /// Parallel workers (default: the available cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Override every scenario's duration, s.
    #[arg(long)]
    pub duration: Option<f64>,
    /// Output folder.
    #[arg(long, default_value = "out/bench")]
    pub out: PathBuf,
    /// Also write each run's files (metrics.json, run.svg …) under OUT/runs/.
    #[arg(long)]
    pub keep_runs: bool,
    /// Who drives: the stack, or the placeholder that follows the true target (to evaluate
    /// perception and localisation alone).
    #[arg(long, value_enum, default_value = "stack")]
    pub driver: crate::commands::DriverArg,
    /// A stack configuration TOML applied to every run (see `tagalong config`), for ablations.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

fn suite_scenarios(suite: &str) -> Result<Vec<Scenario>> {
    if let Some(scenarios) = tagalong_harness::suites::builtin_suite(suite) {
        return Ok(scenarios);
    }
    let names: Vec<&str> = suite
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .collect();
    if names.is_empty() {
        bail!("--suite: no scenarios named");
    }
    names.iter().map(|n| load_scenario(n)).collect()
}

fn pct(x: Option<f64>) -> String {
    x.map_or("–".into(), |v| format!("{:.1} %", 100.0 * v))
}

fn opt(x: Option<f64>, unit: &str) -> String {
    x.map_or("–".into(), |v| format!("{v:.2}{unit}"))
}

/// Millimetre resolution, for localisation errors.
fn opt3(x: Option<f64>, unit: &str) -> String {
    x.map_or("–".into(), |v| format!("{v:.3}{unit}"))
}

pub fn run(a: &BenchArgs) -> Result<()> {
    crate::checks::count_in("--seeds", a.seeds, 1)?;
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
    let scenarios = suite_scenarios(&a.suite)?;
    let mut jobs = Vec::new();
    for s in &scenarios {
        for seed in 1..=a.seeds {
            for &p in &a.predictors {
                jobs.push((s.clone(), seed, p));
            }
        }
    }
    let stack = crate::commands::load_stack_config(a.config.as_deref())?;
    let workers = a
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1);
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let started = std::time::Instant::now();
    let driver = a.driver.into();
    let results = crate::progress::run_with_bar(
        "bench",
        &jobs,
        workers,
        |(scenario, seed, pred)| {
            let mut opts = RunOptions::new(*seed, *pred);
            opts.stack = tagalong_runtime::StackConfig {
                predictor: *pred,
                ..stack.clone()
            };
            opts.duration_s = a.duration;
            opts.driver = driver;
            run_scenario(scenario, &opts, &mut |_| {})
        },
        |(scenario, seed, pred)| format!("{} s{} {}", scenario.name, seed, pred),
    );
    let wall_s = started.elapsed().as_secs_f64();
    let mut runs = Vec::new();
    for (k, r) in results.into_iter().enumerate() {
        let (s, seed, p) = &jobs[k];
        match r {
            Ok(Ok(run)) => runs.push(run),
            Ok(Err(e)) => bail!("run {} seed {seed} predictor {p} failed: {e}", s.name),
            Err(e) => bail!("run {} seed {seed} predictor {p}: {e}", s.name),
        }
    }
    if a.keep_runs {
        for r in &runs {
            let m = &r.metrics;
            let dir = a
                .out
                .join("runs")
                .join(format!("{}-s{}-{}", m.scenario, m.seed, m.predictor));
            let s = scenarios
                .iter()
                .find(|s| s.name == m.scenario)
                .expect("scenario of a run");
            crate::commands::write_run(&dir, s, r)?;
        }
    }
    write_report(a, &scenarios, &runs, wall_s, workers)?;
    Ok(())
}

fn write_report(
    a: &BenchArgs,
    scenarios: &[Scenario],
    runs: &[RunOutput],
    wall_s: f64,
    workers: usize,
) -> Result<()> {
    let out = &a.out;
    let by_pred = |p: PredictorKind| -> Vec<&RunOutput> {
        runs.iter().filter(|r| r.metrics.predictor == p).collect()
    };
    let summaries: Vec<PredictorSummary> = a
        .predictors
        .iter()
        .map(|&p| {
            let runs: Vec<_> = by_pred(p)
                .into_iter()
                .map(|r| (&r.metrics, &r.timeline_score))
                .collect();
            summarize(p, &runs)
        })
        .collect();
    // Per scenario × predictor counts.
    let mut per_scenario: BTreeMap<(String, String), (usize, usize)> = BTreeMap::new();
    for r in runs {
        let e = per_scenario
            .entry((r.metrics.scenario.clone(), r.metrics.predictor.to_string()))
            .or_default();
        e.0 += r.metrics.reacquisition.successes;
        e.1 += r.metrics.occlusions.events;
    }
    let json = serde_json::json!({
        "suite": a.suite,
        "seeds": a.seeds,
        "wall_seconds": wall_s,
        "workers": workers,
        "summary": summaries,
        "per_scenario": per_scenario.iter().map(|((s, p), (ok, n))| serde_json::json!({
            "scenario": s, "predictor": p, "successes": ok, "events": n,
            "rate": if *n > 0 { Some(*ok as f64 / *n as f64) } else { None },
        })).collect::<Vec<_>>(),
        "runs": runs.iter().map(|r| &r.metrics).collect::<Vec<_>>(),
    });
    write(
        out,
        "results.json",
        serde_json::to_string_pretty(&json)? + "\n",
    )?;

    // Charts.
    let cats: Vec<String> = scenarios.iter().map(|s| s.name.clone()).collect();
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
                .flat_map(|r| r.metrics.reacquisition.times_s.clone())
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
                .flat_map(|r| r.metrics.occlusions.durations_s.clone())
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
    crate::picture::write_event_pictures(out, scenarios, runs, 4)?;

    // Markdown report.
    let mut md = String::new();
    let _ = writeln!(md, "# tagalong bench: suite `{}`\n", a.suite);
    let _ = writeln!(
        md,
        "{} runs ({} scenarios × {} seeds × {} predictors, {} driver), {:.0} s wall on {} workers. \
         Reproduce: `tagalong bench --suite {} --seeds {}{} --out {}`.\n",
        runs.len(),
        scenarios.len(),
        a.seeds,
        a.predictors.len(),
        match a.driver {
            crate::commands::DriverArg::Stack => "stack",
            crate::commands::DriverArg::Truth => "placeholder truth-following",
        },
        wall_s,
        workers,
        a.suite,
        a.seeds,
        reproduce_flags(a),
        out.display()
    );
    let _ = writeln!(md, "Definitions: docs/evaluation.md. Rates are successes / scored events (censored events excluded), with Wilson 95 % intervals.\n");
    let _ = writeln!(md, "| predictor | events | re-acquired | rate [95 % CI] | 1–7 s events | rate 1–7 s | median / p90 time to re-acquire | ID switches (per 20 min) | re-tag failures | collisions people / walls | min clearance | following mean / in range | tick p50 / p99 |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for s in &summaries {
        let _ = writeln!(
            md,
            "| {} | {} (+{} censored) | {} | {} [{:.1}–{:.1} %] | {} | {} ({}/{}) | {} / {} | {} ({:.2}) | {} | {} / {} | {:.2} m | {} / {} | {} / {} |",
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
            opt(s.tick_latency_p50_us, " µs"),
            opt(s.tick_latency_p99_us, " µs"),
        );
    }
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
    let _ = writeln!(md, "| scenario | runs | ATE position | ATE heading | along-track mean (signed) | along-track RMSE | cross-track RMSE | target RMSE while visible | MOTA | MOTP | IDF1 | tracker ID switches (MOT) |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|---|");
    for c in &cats {
        let rs: Vec<&RunMetrics> = runs
            .iter()
            .map(|r| &r.metrics)
            .filter(|m| &m.scenario == c)
            .collect();
        let f = |g: &dyn Fn(&RunMetrics) -> Option<f64>| {
            mean(&rs.iter().filter_map(|m| g(m)).collect::<Vec<_>>())
        };
        let _ = writeln!(
            md,
            "| {c} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            rs.len(),
            opt3(f(&|m| Some(m.localization.ate_rmse_m)), " m"),
            opt(f(&|m| Some(m.localization.ate_rmse_deg)), "°"),
            opt3(f(&|m| Some(m.localization.track.along_mean_m)), " m"),
            opt3(f(&|m| Some(m.localization.track.along_rmse_m)), " m"),
            opt3(f(&|m| Some(m.localization.track.cross_rmse_m)), " m"),
            opt(f(&|m| m.tracking.target_rmse_visible_m), " m"),
            opt(f(&|m| m.tracking.mota), ""),
            opt(f(&|m| m.tracking.motp_m), " m"),
            opt(f(&|m| m.tracking.idf1), ""),
            rs.iter().map(|m| m.tracking.mot_id_switches).sum::<usize>(),
        );
    }
    let _ = writeln!(md, "\n## Plots\n\n![re-acquisition](reacquisition_rate.svg)\n![time to re-acquire](time_to_reacquire_cdf.svg)\n![occlusion durations](occlusion_durations.svg)\n\nEvent trajectories: `events/*.svg`.");
    write(out, "report.md", md.clone())?;
    print!("{md}");
    Ok(())
}

/// The non-default flags of this run, for the report's "reproduce" line.
fn reproduce_flags(a: &BenchArgs) -> String {
    let mut f = String::new();
    if matches!(a.driver, crate::commands::DriverArg::Truth) {
        f.push_str(" --driver truth");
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
