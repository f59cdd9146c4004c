//! Re-acquisition rates compared on the same cases, with intervals that respect how the events
//! were drawn.
//!
//! The events of one run are not independent draws: one loss can make the next few events
//! fail (the robot far behind, or following someone else), and one building can be hard for
//! every event in it. The Wilson interval of a suite's rate treats each event as its own coin,
//! so it is too narrow, and a difference between two predictors that lies outside both
//! Wilson intervals can still be one or two buildings' luck (docs/benchmarks.md, session 9:
//! a change that gained 19 points on 48 buildings lost 7 on the 78 others).
//!
//! Here the unit is the *case* (a scenario and a seed: one building, one crowd): the case
//! bootstrap resamples whole cases with replacement and recomputes the rate (successes over
//! events of the resampled cases), and a paired comparison resamples the same cases for both
//! predictors, so what one building does to both cancels. Resampling is deterministic: a
//! SplitMix64 stream from the given seed.

use crate::stats::quantile;
use serde::{Deserialize, Serialize};

/// A predictor's re-acquisition counts on one case.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct CaseCounts {
    pub successes: usize,
    pub events: usize,
}

/// How the bootstrap resamples.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct BootstrapConfig {
    /// Resampled suites. Default 2000.
    pub resamples: usize,
    /// Seed of the resampling stream. Default 1.
    pub seed: u64,
}

impl Default for BootstrapConfig {
    fn default() -> Self {
        Self {
            resamples: 2000,
            seed: 1,
        }
    }
}

/// The difference `a − b` between two predictors' rates over the cases both ran.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PairedDifference {
    /// Cases compared.
    pub cases: usize,
    /// `rate(a) − rate(b)` over those cases (each the pooled successes over events).
    pub difference: f64,
    /// 2.5 % and 97.5 % quantiles of the difference over the resamples.
    pub ci95: (f64, f64),
    /// Share of resamples in which `a`'s rate is above `b`'s.
    pub share_a_above: f64,
}

/// The pooled rate of `cases`, `None` without events.
pub fn pooled_rate(cases: &[CaseCounts]) -> Option<f64> {
    let (ok, n) = totals(cases.iter().copied());
    (n > 0).then(|| ok as f64 / n as f64)
}

/// The case-bootstrap 95 % interval of the pooled rate: resample cases with replacement,
/// take each resample's pooled rate (resamples without events are skipped). `None` without
/// events or resamples.
pub fn case_bootstrap_ci95(cases: &[CaseCounts], cfg: &BootstrapConfig) -> Option<(f64, f64)> {
    pooled_rate(cases)?;
    let mut rng = SplitMix64(cfg.seed);
    let mut rates = Vec::with_capacity(cfg.resamples);
    for _ in 0..cfg.resamples {
        let (ok, n) = totals((0..cases.len()).map(|_| cases[rng.below(cases.len())]));
        if n > 0 {
            rates.push(ok as f64 / n as f64);
        }
    }
    Some((quantile(&rates, 0.025)?, quantile(&rates, 0.975)?))
}

/// `a − b` over paired cases (`a[i]` and `b[i]` are the same case): the pooled difference, its
/// case-bootstrap 95 % interval (the same resampled cases for both) and the share of resamples
/// with `a` above `b`. A resample in which either has no events is skipped. `None` when the
/// slices differ in length, either has no events, or no resample has events for both.
pub fn paired_difference(
    a: &[CaseCounts],
    b: &[CaseCounts],
    cfg: &BootstrapConfig,
) -> Option<PairedDifference> {
    if a.len() != b.len() {
        return None;
    }
    let difference = pooled_rate(a)? - pooled_rate(b)?;
    let mut rng = SplitMix64(cfg.seed);
    let mut diffs = Vec::with_capacity(cfg.resamples);
    let mut above = 0usize;
    let mut idx = Vec::with_capacity(a.len());
    for _ in 0..cfg.resamples {
        idx.clear();
        idx.extend((0..a.len()).map(|_| rng.below(a.len())));
        let (ok_a, n_a) = totals(idx.iter().map(|&i| a[i]));
        let (ok_b, n_b) = totals(idx.iter().map(|&i| b[i]));
        if n_a == 0 || n_b == 0 {
            continue;
        }
        let d = ok_a as f64 / n_a as f64 - ok_b as f64 / n_b as f64;
        above += usize::from(d > 0.0);
        diffs.push(d);
    }
    let ci95 = (quantile(&diffs, 0.025)?, quantile(&diffs, 0.975)?);
    Some(PairedDifference {
        cases: a.len(),
        difference,
        ci95,
        share_a_above: above as f64 / diffs.len() as f64,
    })
}

fn totals(cases: impl Iterator<Item = CaseCounts>) -> (usize, usize) {
    cases.fold((0, 0), |(ok, n), c| (ok + c.successes, n + c.events))
}

/// SplitMix64 (Steele, Lea & Flood 2014): a small, fast, seedable stream, enough for
/// resampling indices.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n` (`n > 0`), by the multiply-shift of the top bits.
    fn below(&mut self, n: usize) -> usize {
        ((u128::from(self.next_u64()) * n as u128) >> 64) as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stats::wilson_interval;

    fn c(successes: usize, events: usize) -> CaseCounts {
        CaseCounts { successes, events }
    }

    #[test]
    fn clustered_failures_widen_the_interval_beyond_wilsons() {
        // 40 cases of 5 events: 36 clean, 4 that fail everything (a cascade each). The same
        // 180/200 spread evenly over 40 cases is what Wilson assumes.
        let clustered: Vec<_> = (0..40)
            .map(|i| if i < 4 { c(0, 5) } else { c(5, 5) })
            .collect();
        let spread: Vec<_> = (0..40)
            .map(|i| if i % 2 == 0 { c(4, 5) } else { c(5, 5) })
            .collect();
        let cfg = BootstrapConfig::default();
        assert_eq!(pooled_rate(&clustered), Some(0.9));
        assert_eq!(pooled_rate(&spread), Some(0.9));
        let wilson = wilson_interval(180, 200);
        let wide = case_bootstrap_ci95(&clustered, &cfg).unwrap();
        let narrow = case_bootstrap_ci95(&spread, &cfg).unwrap();
        assert!(wide.0 < 0.9 && 0.9 < wide.1, "{wide:?}");
        assert!(
            wide.1 - wide.0 > 1.2 * (wilson.1 - wilson.0),
            "{wide:?} vs {wilson:?}"
        );
        assert!(
            narrow.1 - narrow.0 < wilson.1 - wilson.0,
            "{narrow:?} vs {wilson:?}"
        );
        // Every case alike: nothing to resample.
        assert_eq!(
            case_bootstrap_ci95(&[c(3, 4); 10], &cfg),
            Some((0.75, 0.75))
        );
        assert_eq!(case_bootstrap_ci95(&[c(0, 0); 3], &cfg), None);
        // Deterministic from the seed.
        assert_eq!(case_bootstrap_ci95(&clustered, &cfg), Some(wide));
    }

    #[test]
    fn pairing_cancels_what_a_case_does_to_both() {
        // Cases range from easy to hard for both; `a` gets one more success than `b` in each.
        let b: Vec<_> = (0..30).map(|i| c(i % 8, 8)).collect();
        let a: Vec<_> = b.iter().map(|x| c(x.successes + 1, x.events)).collect();
        let cfg = BootstrapConfig::default();
        let d = paired_difference(&a, &b, &cfg).unwrap();
        assert_eq!(d.cases, 30);
        assert!((d.difference - 1.0 / 8.0).abs() < 1e-12);
        // Every resample keeps a above b by exactly 1/8.
        assert!((d.ci95.0 - 0.125).abs() < 1e-12 && (d.ci95.1 - 0.125).abs() < 1e-12);
        assert_eq!(d.share_a_above, 1.0);
        // Unpaired, the two rates' own intervals overlap.
        let (ia, ib) = (
            case_bootstrap_ci95(&a, &cfg).unwrap(),
            case_bootstrap_ci95(&b, &cfg).unwrap(),
        );
        assert!(ia.0 < ib.1, "{ia:?} {ib:?}");
        // A predictor against itself: no difference, never above.
        let same = paired_difference(&b, &b, &cfg).unwrap();
        assert_eq!(
            (same.difference, same.ci95, same.share_a_above),
            (0.0, (0.0, 0.0), 0.0)
        );
        // Mismatched or empty inputs give no answer.
        assert_eq!(paired_difference(&a[..3], &b, &cfg), None);
        assert_eq!(paired_difference(&[c(0, 0)], &[c(1, 1)], &cfg), None);
    }

    #[test]
    fn a_difference_carried_by_one_case_is_not_significant() {
        // `a` wins 10 events in one case and loses one event in each of 5 others.
        let mut a = vec![c(5, 5); 20];
        let mut b = vec![c(5, 5); 20];
        a[0] = c(10, 10);
        b[0] = c(0, 10);
        for i in 1..6 {
            a[i] = c(4, 5);
        }
        let d = paired_difference(&a, &b, &BootstrapConfig::default()).unwrap();
        assert!(d.difference > 0.0);
        assert!(d.ci95.0 < 0.0 && d.ci95.1 > 0.0, "{d:?}");
        assert!(d.share_a_above < 0.95, "{d:?}");
    }

    #[test]
    fn the_stream_is_uniform_enough_to_resample() {
        let mut rng = SplitMix64(7);
        let mut counts = [0usize; 10];
        for _ in 0..100_000 {
            counts[rng.below(10)] += 1;
        }
        for n in counts {
            assert!((9_500..=10_500).contains(&n), "{counts:?}");
        }
    }
}
