//! Predictors compared on the same cases (`tagalong_eval::paired`): each predictor's rate with
//! a case-bootstrap interval, and every pair's paired difference. The bench report's section
//! "Predictors compared on the same cases", and `tagalong bench compare RESULTS.json…` for
//! results already on disk.

use anyhow::{bail, Context, Result};
use clap::Args;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::PathBuf;
use tagalong_eval::paired::{
    case_bootstrap_ci95, paired_difference, pooled_rate, BootstrapConfig, CaseCounts,
};
use tagalong_eval::run_metrics::RunMetrics;
use tagalong_prediction::PredictorKind;

/// One run's counts: all its scored events, and (when its metrics count them) those that
/// began with the target held.
#[derive(Debug, Clone)]
pub struct CaseRow {
    /// What is compared: the predictor's name (or, across result files, `folder/predictor`).
    pub label: String,
    pub scenario: String,
    pub seed: u64,
    pub all: CaseCounts,
    pub held: Option<CaseCounts>,
}

impl CaseRow {
    /// From a run's metrics (the began-held counts are unknown in metrics written before
    /// they were counted).
    pub fn of(m: &RunMetrics) -> Self {
        Self {
            label: m.predictor.to_string(),
            scenario: m.scenario.clone(),
            seed: m.seed,
            all: CaseCounts {
                successes: m.reacquisition.successes,
                events: m.occlusions.events,
            },
            held: m.reacquisition.held_at_start,
        }
    }
}

/// The two predictors' counts on the cases both ran, in one order.
fn paired<'a>(
    by_label: &'a BTreeMap<&str, BTreeMap<(String, u64), &'a CaseRow>>,
    a: &str,
    b: &str,
) -> Vec<(&'a CaseRow, &'a CaseRow)> {
    let (Some(ra), Some(rb)) = (by_label.get(a), by_label.get(b)) else {
        return Vec::new();
    };
    ra.iter()
        .filter_map(|(k, x)| rb.get(k).map(|y| (*x, *y)))
        .collect()
}

/// A rate as a percentage with one decimal, `–` without one (these tables and the bench
/// report's).
pub(crate) fn pct(x: Option<f64>) -> String {
    x.map_or("–".into(), |v| format!("{:.1} %", 100.0 * v))
}

fn interval(ci: Option<(f64, f64)>) -> String {
    ci.map_or("–".into(), |(lo, hi)| {
        format!("{:.1}–{:.1} %", 100.0 * lo, 100.0 * hi)
    })
}

fn signed(x: f64) -> String {
    format!("{:+.1} pt", 100.0 * x)
}

fn signed_interval(ci: (f64, f64)) -> String {
    format!("{:+.1} … {:+.1} pt", 100.0 * ci.0, 100.0 * ci.1)
}

/// The report section (Markdown) and its JSON: per label (predictor) its pooled rate with
/// the case bootstrap's interval (all events, and those that began held when known); per pair
/// (later − earlier in `labels`' order, e.g. `belief − map`) the paired difference.
pub fn section(
    rows: &[CaseRow],
    labels: &[String],
    cfg: &BootstrapConfig,
) -> (String, serde_json::Value) {
    let mut by_label: BTreeMap<&str, BTreeMap<(String, u64), &CaseRow>> = BTreeMap::new();
    for r in rows {
        by_label
            .entry(r.label.as_str())
            .or_default()
            .insert((r.scenario.clone(), r.seed), r);
    }
    let mut md = String::new();
    let _ = writeln!(md, "\n## Predictors compared on the same cases\n");
    let _ = writeln!(
        md,
        "The events of one run are not independent (one loss can fail the next few; a building \
         can be hard for all of them), so a Wilson interval over events is too narrow. Here the \
         unit is the case (a scenario and its seed): {} resamples of whole cases with \
         replacement (seed {}), the same cases for both predictors of a pair \
         (`tagalong_eval::paired`, docs/evaluation.md).\n",
        cfg.resamples, cfg.seed
    );
    let _ = writeln!(
        md,
        "| predictor | cases | rate | case-bootstrap 95 % | began held | case-bootstrap 95 % |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|");
    let mut per_pred = Vec::new();
    for p in labels {
        let Some(cases) = by_label.get(p.as_str()) else {
            continue;
        };
        let all: Vec<CaseCounts> = cases.values().map(|r| r.all).collect();
        let held: Option<Vec<CaseCounts>> = cases.values().map(|r| r.held).collect();
        let rate = pooled_rate(&all);
        let ci = case_bootstrap_ci95(&all, cfg);
        let held_rate = held.as_deref().and_then(pooled_rate);
        let held_ci = held.as_deref().and_then(|h| case_bootstrap_ci95(h, cfg));
        let _ = writeln!(
            md,
            "| {p} | {} | {} | {} | {} | {} |",
            cases.len(),
            pct(rate),
            interval(ci),
            pct(held_rate),
            interval(held_ci),
        );
        per_pred.push(serde_json::json!({
            "predictor": p, "cases": cases.len(), "rate": rate, "ci95": ci,
            "rate_held_at_start": held_rate, "held_ci95": held_ci,
        }));
    }
    let _ = writeln!(md);
    let _ = writeln!(
        md,
        "| difference | cases | rate | 95 % CI (paired) | resamples with the first above | began held | 95 % CI (paired) |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|");
    let mut pairs = Vec::new();
    for j in (0..labels.len()).rev() {
        for i in (0..j).rev() {
            let (a, b) = (labels[j].as_str(), labels[i].as_str());
            let both = paired(&by_label, a, b);
            let xa: Vec<CaseCounts> = both.iter().map(|(x, _)| x.all).collect();
            let xb: Vec<CaseCounts> = both.iter().map(|(_, y)| y.all).collect();
            let Some(d) = paired_difference(&xa, &xb, cfg) else {
                continue;
            };
            let ha: Option<Vec<CaseCounts>> = both.iter().map(|(x, _)| x.held).collect();
            let hb: Option<Vec<CaseCounts>> = both.iter().map(|(_, y)| y.held).collect();
            let h = ha
                .zip(hb)
                .and_then(|(ha, hb)| paired_difference(&ha, &hb, cfg));
            let _ = writeln!(
                md,
                "| {a} − {b} | {} | {} | {} | {:.0} % | {} | {} |",
                d.cases,
                signed(d.difference),
                signed_interval(d.ci95),
                100.0 * d.share_a_above,
                h.map_or("–".into(), |h| signed(h.difference)),
                h.map_or("–".into(), |h| signed_interval(h.ci95)),
            );
            pairs.push(serde_json::json!({
                "a": a, "b": b, "all": d, "held_at_start": h,
            }));
        }
    }
    let json = serde_json::json!({
        "bootstrap": cfg, "predictors": per_pred, "pairs": pairs,
    });
    (md, json)
}

/// `tagalong bench compare RESULTS.json…`.
#[derive(Args, Clone)]
pub struct CompareArgs {
    /// `results.json` files of `tagalong bench`. Their runs are pooled; when one predictor
    /// ran a case in more than one file (the same suite under two configurations, say), every
    /// run is labelled `FOLDER/predictor` by its file's folder, and those are compared.
    #[arg(required = true)]
    pub results: Vec<PathBuf>,
    /// Resampled suites. Default 2000.
    #[arg(long, default_value_t = 2000)]
    pub resamples: usize,
    /// Seed of the resampling. Default 1.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// Print the comparison of results already on disk, over all events and over those that
/// began with the target held (each run's `reacquisition.held_at_start`; results written
/// before it was counted compare all events only).
pub fn compare(a: &CompareArgs) -> Result<()> {
    crate::checks::count_in("--resamples", a.resamples as u64, 1)?;
    let mut files: Vec<(String, Vec<RunMetrics>)> = Vec::new();
    for p in &a.results {
        let text = crate::checks::read_text("results", p)?;
        let json: serde_json::Value =
            serde_json::from_str(&text).with_context(|| format!("{}: not JSON", p.display()))?;
        let runs: Vec<RunMetrics> = serde_json::from_value(json["runs"].clone())
            .with_context(|| format!("{}: field `runs`: not a list of run metrics", p.display()))?;
        let folder = p.parent().and_then(|d| d.file_name()).map_or_else(
            || p.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        );
        let mut seen = std::collections::BTreeSet::new();
        for m in &runs {
            if !seen.insert((m.predictor, m.scenario.clone(), m.seed)) {
                bail!(
                    "{}: run {} seed {} {} is in the file twice",
                    p.display(),
                    m.scenario,
                    m.seed,
                    m.predictor
                );
            }
        }
        files.push((folder, runs));
    }
    let mut owners: BTreeMap<(PredictorKind, String, u64), usize> = BTreeMap::new();
    for (_, runs) in &files {
        for m in runs {
            *owners
                .entry((m.predictor, m.scenario.clone(), m.seed))
                .or_default() += 1;
        }
    }
    let by_file = owners.values().any(|&n| n > 1);
    if by_file {
        let mut names: Vec<&str> = files.iter().map(|(f, _)| f.as_str()).collect();
        names.sort_unstable();
        if names.windows(2).any(|w| w[0] == w[1]) {
            bail!("two results files share a folder name; the runs could not be told apart");
        }
    }
    let mut rows = Vec::new();
    let mut labels: Vec<String> = Vec::new();
    for (folder, runs) in &files {
        for m in runs {
            let mut row = CaseRow::of(m);
            if by_file {
                row.label = format!("{folder}/{}", m.predictor);
            }
            if !labels.contains(&row.label) {
                labels.push(row.label.clone());
            }
            rows.push(row);
        }
    }
    if rows.is_empty() {
        bail!("no runs in {:?}", a.results);
    }
    let cfg = BootstrapConfig {
        resamples: a.resamples,
        seed: a.seed,
    };
    let (md, _) = section(&rows, &labels, &cfg);
    print!("{}", md.trim_start());
    Ok(())
}
