//! `tagalong bench`: scenarios × seeds × predictors in parallel, every baseline in the same
//! run, and a report with the counts behind every rate.

use crate::commands::load_scenario;
use anyhow::{bail, Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use tagalong_eval::stats::{mean, quantile, wilson_interval};
use tagalong_eval::FailureCause;
use tagalong_prediction::PredictorKind;
use tagalong_runtime::sim_driver::RunMetrics;
use tagalong_runtime::{run_scenario, RunOptions, RunOutput};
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
    /// Run seeds OFFSET+1 ..= OFFSET+K instead of 1..=K (report on seeds not tuned on).
    /// Default 0.
    #[arg(long, default_value_t = 0)]
    pub seed_offset: u64,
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
    let names: Vec<String> = match suite {
        "paper" => ["paper-1", "paper-4", "paper-6", "paper-7", "paper-11"]
            .iter()
            .map(|s| s.to_string())
            .collect(),
        "generated" => return generated_suite(),
        list => list
            .split(',')
            .map(|s| s.trim().to_string())
            .filter(|s| !s.is_empty())
            .collect(),
    };
    if names.is_empty() {
        bail!("--suite: no scenarios named");
    }
    names.iter().map(|n| load_scenario(n)).collect()
}

/// Four procedural buildings (two grid-style with loops, two tree-style without), each the
/// built-in `generated` scenario with its own building seed.
fn generated_suite() -> Result<Vec<Scenario>> {
    use tagalong_maps::generator::BuildingStyle;
    let base = load_scenario("generated")?;
    let layouts = [
        (1, BuildingStyle::Grid, "grid"),
        (2, BuildingStyle::Grid, "grid"),
        (3, BuildingStyle::Tree, "tree"),
        (4, BuildingStyle::Tree, "tree"),
    ];
    let mut out = Vec::new();
    for (seed, style, label) in layouts {
        let mut s = base.clone();
        s.name = format!("generated-{label}-{seed}");
        match &mut s.world {
            tagalong_sim::WorldRef::Generated { params } => {
                params.seed = seed;
                params.style = style;
            }
            _ => bail!("the built-in `generated` scenario no longer uses a generated world"),
        }
        out.push(s);
    }
    Ok(out)
}

#[derive(Serialize)]
struct PredictorSummary {
    predictor: PredictorKind,
    runs: usize,
    events: usize,
    events_1_to_7_s: usize,
    censored: usize,
    successes: usize,
    rate: Option<f64>,
    rate_ci95: (f64, f64),
    successes_1_to_7_s: usize,
    rate_1_to_7_s: Option<f64>,
    median_time_to_reacquire_s: Option<f64>,
    p90_time_to_reacquire_s: Option<f64>,
    id_switches: usize,
    retag_failures: usize,
    collisions_people: u32,
    collisions_walls: u32,
    min_clearance_m: f64,
    mean_following_distance_m: Option<f64>,
    mean_time_in_range: Option<f64>,
    sim_minutes: f64,
    id_switches_per_20_min: f64,
    tick_latency_p50_us: Option<f64>,
    tick_latency_p99_us: Option<f64>,
    /// Events that began while the stack held the true target, and how many of them succeeded.
    events_held_at_start: usize,
    successes_held_at_start: usize,
    rate_held_at_start: Option<f64>,
    /// Re-tags by the simulated operator after failed events.
    operator_retags: usize,
    /// Failed (late or re-tag) events by what the stack did after the target reappeared.
    failures_by_cause: BTreeMap<FailureCause, usize>,
    /// Median robot–target distance when the target reappeared: successes, failures, m.
    median_distance_at_reappearance_m: (Option<f64>, Option<f64>),
}

fn summarize(pred: PredictorKind, runs: &[&RunOutput]) -> PredictorSummary {
    let ms: Vec<&RunMetrics> = runs.iter().map(|r| &r.metrics).collect();
    let events: usize = ms.iter().map(|m| m.occlusions.events).sum();
    let successes: usize = ms.iter().map(|m| m.reacquisition.successes).sum();
    let mut in_band = 0;
    let mut in_band_ok = 0;
    let mut failures_by_cause: BTreeMap<FailureCause, usize> = BTreeMap::new();
    let (mut d_ok, mut d_fail) = (Vec::new(), Vec::new());
    let (mut held, mut held_ok) = (0, 0);
    for r in runs {
        for e in r.timeline_score.events.iter().filter(|e| e.is_scored()) {
            if e.held_at_start {
                held += 1;
                held_ok += usize::from(e.is_success());
            }
            if let Some(c) = e.failure {
                *failures_by_cause.entry(c).or_default() += 1;
            }
            if let Some(d) = e.robot_distance_at_end_m {
                if e.is_success() {
                    d_ok.push(d);
                } else {
                    d_fail.push(d);
                }
            }
            if (1.0..=7.0).contains(&e.duration) {
                in_band += 1;
                in_band_ok += usize::from(e.is_success());
            }
        }
    }
    let times: Vec<f64> = ms
        .iter()
        .flat_map(|m| m.reacquisition.times_s.iter().copied())
        .collect();
    let sim_minutes = ms.iter().map(|m| m.sim_seconds).sum::<f64>() / 60.0;
    let id_switches = ms.iter().map(|m| m.id_switches).sum();
    let dists: Vec<f64> = ms
        .iter()
        .filter_map(|m| m.following.mean_distance_m)
        .collect();
    let in_range: Vec<f64> = ms
        .iter()
        .filter_map(|m| m.following.time_in_range)
        .collect();
    let p50: Vec<f64> = ms.iter().map(|m| m.tick_latency_us.p50).collect();
    let p99: Vec<f64> = ms.iter().map(|m| m.tick_latency_us.p99).collect();
    PredictorSummary {
        predictor: pred,
        runs: ms.len(),
        events,
        events_1_to_7_s: in_band,
        censored: ms.iter().map(|m| m.occlusions.censored).sum(),
        successes,
        rate: (events > 0).then(|| successes as f64 / events as f64),
        rate_ci95: wilson_interval(successes, events),
        successes_1_to_7_s: in_band_ok,
        rate_1_to_7_s: (in_band > 0).then(|| in_band_ok as f64 / in_band as f64),
        median_time_to_reacquire_s: quantile(&times, 0.5),
        p90_time_to_reacquire_s: quantile(&times, 0.9),
        id_switches,
        retag_failures: ms.iter().map(|m| m.retag_failures).sum(),
        collisions_people: ms.iter().map(|m| m.collisions.people).sum(),
        collisions_walls: ms.iter().map(|m| m.collisions.walls).sum(),
        min_clearance_m: ms
            .iter()
            .map(|m| m.min_clearance_m)
            .fold(f64::INFINITY, f64::min),
        mean_following_distance_m: mean(&dists),
        mean_time_in_range: mean(&in_range),
        sim_minutes,
        id_switches_per_20_min: if sim_minutes > 0.0 {
            id_switches as f64 * 20.0 / sim_minutes
        } else {
            0.0
        },
        tick_latency_p50_us: quantile(&p50, 0.5),
        tick_latency_p99_us: quantile(&p99, 0.5),
        events_held_at_start: held,
        successes_held_at_start: held_ok,
        rate_held_at_start: (held > 0).then(|| held_ok as f64 / held as f64),
        operator_retags: ms.iter().map(|m| m.operator_retags).sum(),
        failures_by_cause,
        median_distance_at_reappearance_m: (quantile(&d_ok, 0.5), quantile(&d_fail, 0.5)),
    }
}

fn pct(x: Option<f64>) -> String {
    x.map_or("–".into(), |v| format!("{:.1} %", 100.0 * v))
}

fn opt(x: Option<f64>, unit: &str) -> String {
    x.map_or("–".into(), |v| format!("{v:.2}{unit}"))
}

pub fn run(a: &BenchArgs) -> Result<()> {
    let scenarios = suite_scenarios(&a.suite)?;
    let mut jobs = Vec::new();
    for s in &scenarios {
        for seed in a.seed_offset + 1..=a.seed_offset + a.seeds {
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
    let pb = ProgressBar::new(jobs.len() as u64);
    pb.set_style(
        ProgressStyle::with_template(
            "bench [{bar:40}] {pos}/{len} runs {msg} ({elapsed}, eta {eta})",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    let started = std::time::Instant::now();
    // One slot per job, filled by whichever worker ran it, so results keep the job order.
    type Slot = Option<Result<RunOutput, String>>;
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Slot>> = Mutex::new((0..jobs.len()).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..workers {
            let (jobs, next, results, pb, stack) = (&jobs, &next, &results, pb.clone(), &stack);
            let duration = a.duration;
            let driver = a.driver.into();
            scope.spawn(move || loop {
                let k = next.fetch_add(1, Ordering::SeqCst);
                let Some((scenario, seed, pred)) = jobs.get(k) else {
                    break;
                };
                let mut opts = RunOptions::new(*seed, *pred);
                opts.stack = tagalong_runtime::StackConfig {
                    predictor: *pred,
                    ..stack.clone()
                };
                opts.duration_s = duration;
                opts.driver = driver;
                let r = run_scenario(scenario, &opts, &mut |_| {}).map_err(|e| e.to_string());
                pb.set_message(format!("{} s{} {}", scenario.name, seed, pred));
                if let Ok(mut slots) = results.lock() {
                    slots[k] = Some(r);
                }
                pb.inc(1);
            });
        }
    });
    pb.finish_and_clear();
    let wall_s = started.elapsed().as_secs_f64();
    let results = results
        .into_inner()
        .map_err(|_| anyhow::anyhow!("a bench worker panicked"))?;
    let mut runs = Vec::new();
    for (k, r) in results.into_iter().enumerate() {
        let (s, seed, p) = &jobs[k];
        match r {
            Some(Ok(run)) => runs.push(run),
            Some(Err(e)) => bail!("run {} seed {seed} predictor {p} failed: {e}", s.name),
            None => bail!("run {} seed {seed} predictor {p} did not finish", s.name),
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
        .map(|&p| summarize(p, &by_pred(p)))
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
    let _ = writeln!(md, "| scenario | runs | ATE position | ATE heading | target RMSE while visible | MOTA | MOTP | IDF1 | tracker ID switches (MOT) |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|");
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
            "| {c} | {} | {} | {} | {} | {} | {} | {} | {} |",
            rs.len(),
            opt(f(&|m| Some(m.localization.ate_rmse_m)), " m"),
            opt(f(&|m| Some(m.localization.ate_rmse_deg)), "°"),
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
