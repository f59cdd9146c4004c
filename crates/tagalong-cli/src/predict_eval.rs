//! `tagalong predict-eval`: offline prediction quality (issue 5) — losses cut out of simulated
//! target tracks on the `paper` world and procedural buildings, every predictor scored against
//! the truth at 1, 3, 5 and 7 s. The work is `tagalong_harness::prediction_eval`; this file
//! parallelises it, shows progress and writes `prediction.md` and `prediction.json`.

use anyhow::{bail, Context, Result};
use clap::Args;
use std::fmt::Write as _;
use std::path::PathBuf;
use tagalong_harness::prediction_eval::{
    default_variants, default_worlds, evaluate_run, plan_jobs, suite_worlds, summarize, EvalJob,
    EvalWorld, LossSampling, PredictionEvalConfig, RunScores, Variant, VariantSummary,
};

#[derive(Args, Clone)]
pub struct PredictEvalArgs {
    /// Losses in all, split evenly over the worlds (paper + 4 procedural buildings).
    #[arg(long, default_value_t = 600)]
    pub losses: usize,
    /// Losses cut from one simulated run (more runs → more seeds per world).
    #[arg(long, default_value_t = 30)]
    pub per_run: usize,
    /// Occlusion onsets kept from one run in the `occluded` section (its runs: losses / this).
    #[arg(long, default_value_t = 6)]
    pub occluded_per_run: usize,
    /// Simulated length of one run, s.
    #[arg(long, default_value_t = 150.0)]
    pub duration: f64,
    /// Parallel workers.
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
    /// Which instants become losses: `uniform` (any), `occluded` (the target unobservable)
    /// or `both` (two sections).
    #[arg(long, default_value = "both")]
    pub sampling: String,
    /// Output folder.
    #[arg(long, default_value = "out/predict-eval")]
    pub out: PathBuf,
    /// Cut the losses from a bench suite's buildings instead of the default five worlds
    /// (`generated` or `warehouse`: the same buildings `tagalong bench --suite` runs, so the
    /// offline and closed-loop tables can be read side by side).
    #[arg(long)]
    pub suite: Option<String>,
    /// With `--suite`: how many of its cases (buildings).
    #[arg(long, default_value_t = 24)]
    pub seeds: u64,
    /// With `--suite`: skip the first N cases (as `tagalong bench --seed-offset`).
    #[arg(long, default_value_t = 0)]
    pub seed_offset: u64,
}

pub fn run(a: &PredictEvalArgs) -> Result<()> {
    use crate::checks::count_in;
    count_in("--losses", a.losses as u64, 1)?;
    count_in("--per-run", a.per_run as u64, 1)?;
    count_in("--occluded-per-run", a.occluded_per_run as u64, 1)?;
    count_in("--jobs", a.jobs as u64, 1)?;
    crate::checks::duration("--duration", a.duration)?;
    if !["uniform", "occluded", "both"].contains(&a.sampling.as_str()) {
        bail!(
            "--sampling {:?}: expected uniform, occluded or both",
            a.sampling
        );
    }
    crate::checks::prepare_out_dir("--out", &a.out)?;
    let worlds = match &a.suite {
        None => default_worlds(),
        Some(name) => {
            count_in("--seeds", a.seeds, 1)?;
            suite_worlds(name, a.seeds, a.seed_offset)
                .with_context(|| format!("--suite {name:?}: expected generated or warehouse"))?
        }
    };
    let variants = default_variants();
    let jobs = plan_jobs(worlds.len(), a.losses, a.per_run);
    if jobs.is_empty() {
        bail!("--losses: nothing to evaluate");
    }
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let samplings = match a.sampling.as_str() {
        "uniform" => vec![LossSampling::Uniform],
        "occluded" => vec![LossSampling::Occluded],
        "both" => vec![LossSampling::Uniform, LossSampling::Occluded],
        other => bail!("--sampling {other:?}: expected uniform, occluded or both"),
    };
    let mut md = String::new();
    let mut sections = Vec::new();
    for sampling in samplings {
        let cfg = PredictionEvalConfig {
            duration_s: a.duration,
            sampling,
            ..PredictionEvalConfig::default()
        };
        let jobs = match sampling {
            LossSampling::Uniform => jobs.clone(),
            LossSampling::Occluded => plan_jobs(worlds.len(), a.losses, a.occluded_per_run),
        };
        let started = std::time::Instant::now();
        let runs = evaluate_all(&worlds, &variants, &jobs, &cfg, a.jobs.max(1))?;
        let wall_s = started.elapsed().as_secs_f64();
        let json = write_section(&mut md, a, &worlds, &variants, &cfg, &runs, wall_s);
        sections.push(json);
    }
    print!("{md}");
    let path = a.out.join("prediction.md");
    std::fs::write(&path, &md).with_context(|| format!("writing {}", path.display()))?;
    let json = serde_json::json!({
        "losses_requested": a.losses,
        "workers": a.jobs.max(1),
        "worlds": worlds.iter().map(|w| w.name.clone()).collect::<Vec<_>>(),
        "variants": variants,
        "sections": sections,
    });
    let path = a.out.join("prediction.json");
    std::fs::write(&path, serde_json::to_string_pretty(&json)?)
        .with_context(|| format!("writing {}", path.display()))?;
    eprintln!(
        "wrote {} and prediction.json",
        a.out.join("prediction.md").display()
    );
    Ok(())
}

/// Every job on `workers` threads, with a progress bar; results in the jobs' order.
fn evaluate_all(
    worlds: &[EvalWorld],
    variants: &[Variant],
    jobs: &[EvalJob],
    cfg: &PredictionEvalConfig,
    workers: usize,
) -> Result<Vec<RunScores>> {
    let results = crate::progress::run_with_bar(
        "predict-eval",
        jobs,
        workers,
        |job| evaluate_run(&worlds[job.world], job.seed, job.losses, variants, cfg),
        |job| format!("{} s{}", worlds[job.world].name, job.seed),
    );
    let mut runs = Vec::new();
    for (job, r) in jobs.iter().zip(results) {
        match r {
            Ok(Ok(run)) => runs.push(run),
            Ok(Err(e)) => bail!("{e}"),
            Err(e) => bail!("{} seed {}: {e}", worlds[job.world].name, job.seed),
        }
    }
    Ok(runs)
}

/// Append one sampling's tables to `md`; return its JSON.
fn write_section(
    md: &mut String,
    a: &PredictEvalArgs,
    worlds: &[EvalWorld],
    variants: &[Variant],
    cfg: &PredictionEvalConfig,
    runs: &[RunScores],
    wall_s: f64,
) -> serde_json::Value {
    let all: Vec<&RunScores> = runs.iter().collect();
    let overall = summarize(&all, variants, &cfg.quality);
    let scored: usize = runs.iter().map(|r| r.losses.len()).sum();
    let (title, what) = match cfg.sampling {
        LossSampling::Uniform => (
            "Losses at random instants",
            "each loss cut out of the track at a seeded random instant, seen or not",
        ),
        LossSampling::Occluded => (
            "Losses at real occlusions",
            "each loss at an occlusion onset: the simulator's judgement of the target turns \
             unobservable, onsets < 2 s apart merged, at most `--occluded-per-run` per run, chosen \
             at random",
        ),
    };
    let _ = writeln!(
        md,
        "\n# Offline prediction quality: {title}\n\n{scored} losses ({what}) on {} worlds \
         ({}), {} runs of {:.0} s, {} workers, {wall_s:.1} s wall. Command: \
         `tagalong predict-eval --losses {}` (section `{}`).\n\n\
         minADE / minFDE: error of the best hypothesis (mean over (0, h] / at h); top-hyp. \
         FDE: error of the heaviest hypothesis at h; hit: the truth within {:.1} m of some \
         hypothesis at h; weight ≤ 1 m: the hypotheses' weight within that radius (what \
         pursuit follows); prior covers: the re-acquisition prior, after the filter ran on to \
         h (robot where it stood), had the truth within 3 σ of a hypothesis (what the tracker's \
         position gate asks); gate area: where a look-alike would pass that gate. `belief+look1s`: `belief` after two more updates (+0.5 s, +1 s) \
         while the robot stays where it stood at the loss. `(min speed 0.2)`: branches timed \
         from a 0.2 m/s floor instead of the default 0.5 m/s.",
        worlds.len(),
        worlds
            .iter()
            .map(|w| w.name.as_str())
            .collect::<Vec<_>>()
            .join(", "),
        runs.len(),
        cfg.duration_s,
        a.jobs.max(1),
        a.losses,
        match cfg.sampling {
            LossSampling::Uniform => "uniform",
            LossSampling::Occluded => "occluded",
        },
        cfg.quality.hit_radius_m,
    );
    md.push_str(&markdown_tables(&overall));
    // Per world: the hit rate at each horizon.
    let _ = writeln!(md, "\n## Hit rate per world ({title})\n");
    let hs: Vec<String> = cfg
        .quality
        .horizons_s
        .iter()
        .map(|h| format!("{h:.0} s"))
        .collect();
    let _ = writeln!(md, "| world | N | predictor | {} |", hs.join(" | "));
    let _ = writeln!(md, "|---|---:|---|{}", "---:|".repeat(hs.len()));
    let mut per_world = Vec::new();
    for w in worlds {
        let of: Vec<&RunScores> = runs.iter().filter(|r| r.world == w.name).collect();
        let n: usize = of.iter().map(|r| r.losses.len()).sum();
        let s = summarize(&of, variants, &cfg.quality);
        for v in &s {
            let cells: Vec<String> = v
                .per_horizon
                .iter()
                .map(|x| format!("{:.0} %", 100.0 * x.hit_rate))
                .collect();
            let _ = writeln!(
                md,
                "| {} | {n} | {} | {} |",
                w.name,
                v.label,
                cells.join(" | ")
            );
        }
        per_world.push(serde_json::json!({ "world": w.name, "losses": n, "summaries": s }));
    }
    serde_json::json!({
        "sampling": cfg.sampling,
        "losses_scored": scored,
        "wall_s": wall_s,
        "config": cfg,
        "overall": overall,
        "per_world": per_world,
        "runs": runs,
    })
}

/// A Markdown table per horizon: variant × minADE / minFDE / top-hypothesis FDE / hit rate.
fn markdown_tables(summaries: &[VariantSummary]) -> String {
    let mut s = String::new();
    let horizons = summaries.first().map_or(0, |v| v.per_horizon.len());
    for k in 0..horizons {
        let (h, n) = summaries[0]
            .per_horizon
            .get(k)
            .map_or((f64::NAN, 0), |x| (x.horizon_s, x.losses));
        let _ = writeln!(s, "\n**{h:.0} s after the loss** (N = {n} losses)\n");
        let _ = writeln!(
            s,
            "| predictor | minADE (m) | minFDE (m) | top-hyp. FDE (m) | hit rate (≤ 1 m) | \
             weight ≤ 1 m | prior covers (3 σ) | prior gate area (m²) |"
        );
        let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|---:|---:|");
        for v in summaries {
            if let Some(x) = v.per_horizon.get(k) {
                let _ = writeln!(
                    s,
                    "| {} | {:.2} | {:.2} | {:.2} | {:.1} % | {:.2} | {:.1} % | {:.1} |",
                    v.label,
                    x.mean_min_ade_m,
                    x.mean_min_fde_m,
                    x.mean_top_fde_m,
                    100.0 * x.hit_rate,
                    x.mean_mass_near,
                    100.0 * x.prior_cover_rate,
                    x.mean_prior_area_m2
                );
            }
        }
    }
    s
}
