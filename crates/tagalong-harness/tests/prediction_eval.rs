//! Contracts of the offline prediction evaluation (issue 5): every loss asked for is scored,
//! scores are finite and deterministic, and the lane belief (timed for the paper's slow
//! walker) beats the constant-velocity coast on a junction-rich building.

use tagalong_harness::prediction_eval::{
    default_variants, default_worlds, evaluate_run, plan_jobs, summarize, PredictionEvalConfig,
    RunScores,
};

fn small_cfg() -> PredictionEvalConfig {
    PredictionEvalConfig {
        duration_s: 45.0,
        ..PredictionEvalConfig::default()
    }
}

fn tree_world() -> tagalong_harness::prediction_eval::EvalWorld {
    default_worlds()
        .into_iter()
        .find(|w| w.name.starts_with("tree"))
        .expect("a tree building among the default worlds")
}

#[test]
fn plan_jobs_splits_the_losses_exactly_over_worlds_and_runs() {
    let jobs = plan_jobs(5, 603, 30);
    assert_eq!(jobs.iter().map(|j| j.losses).sum::<usize>(), 603);
    assert!(jobs.iter().all(|j| j.losses <= 30 && j.world < 5));
    for w in 0..5 {
        let n: usize = jobs.iter().filter(|j| j.world == w).map(|j| j.losses).sum();
        assert!(n == 120 || n == 121, "world {w} got {n}");
    }
}

#[test]
fn every_requested_loss_is_scored_with_finite_errors_and_is_deterministic() {
    let variants = default_variants();
    let cfg = small_cfg();
    let world = tree_world();
    let run = evaluate_run(&world, 3, 10, &variants, &cfg).expect("evaluates");
    assert_eq!(run.losses.len(), 10);
    for loss in &run.losses {
        assert_eq!(loss.scores.len(), variants.len());
        for s in &loss.scores {
            assert_eq!(s.per_horizon.len(), cfg.quality.horizons_s.len());
            for h in &s.per_horizon {
                let h = h.expect("every horizon lies inside the run");
                assert!(h.min_ade_m.is_finite() && h.min_ade_m >= 0.0);
                assert!(h.min_fde_m.is_finite() && h.min_fde_m <= h.top_fde_m + 1e-12);
            }
        }
    }
    let again = evaluate_run(&world, 3, 10, &variants, &cfg).expect("evaluates");
    assert_eq!(run, again, "same seed, same scores");
}

#[test]
fn lane_belief_hits_at_least_as_often_as_cv_at_5_and_7_s_on_a_tree_building() {
    let variants = default_variants();
    let cfg = small_cfg();
    let world = tree_world();
    let runs: Vec<RunScores> = (1..=2)
        .map(|seed| evaluate_run(&world, seed, 15, &variants, &cfg).expect("evaluates"))
        .collect();
    let refs: Vec<&RunScores> = runs.iter().collect();
    let s = summarize(&refs, &variants, &cfg.quality);
    let hit = |label: &str, horizon: f64| {
        let v = s.iter().find(|v| v.label == label).expect("variant");
        let h = v
            .per_horizon
            .iter()
            .find(|h| h.horizon_s == horizon)
            .expect("horizon");
        assert_eq!(h.losses, 30, "every loss scored at {horizon} s");
        h.hit_rate
    };
    for horizon in [5.0, 7.0] {
        let (none, cv) = (hit("none", horizon), hit("cv", horizon));
        let lanes = hit("belief (min speed 0.2)", horizon);
        assert!(cv >= none, "at {horizon} s: cv {cv} < none {none}");
        assert!(lanes >= cv, "at {horizon} s: belief {lanes} < cv {cv}");
    }
}

#[test]
fn suite_worlds_are_the_bench_cases_with_their_own_simulator_seeds() {
    use tagalong_harness::prediction_eval::suite_worlds;
    use tagalong_harness::suites::generated_case;
    let w = suite_worlds("generated", 2, 6).expect("generated is a suite");
    assert_eq!(w.len(), 2);
    assert_eq!(w[0].name, "generated-7");
    assert_eq!(w[0].scenario, generated_case(7).scenario);
    // The first run of a world (job seed 1) is the bench case's seed.
    assert_eq!(1 + w[0].seed_offset, 7);
    assert_eq!(1 + w[1].seed_offset, 8);
    assert!(suite_worlds("paper", 2, 0).is_none());
    assert!(default_worlds().iter().all(|w| w.seed_offset == 0));
}
