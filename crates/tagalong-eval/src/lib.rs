//! # tagalong-eval
//!
//! Evaluation computed from ground truth, never from the stack's own opinion of itself: the
//! occlusion events the target actually went through, whether and when each was re-acquired,
//! ID switches, safety and following figures, and multi-object tracking scores. Knows nothing
//! of the simulator's internals or the stack's internals: it reads plain timelines.
//! [`run_metrics`] turns one run into `metrics.json`; [`summary`] aggregates a suite's runs
//! per predictor (`tagalong bench`).

pub mod events;
pub mod ghosts;
pub mod localization;
pub mod mot;
pub mod paired;
pub mod run_metrics;
pub mod safety;
pub mod shards;
pub mod stats;
pub mod summary;

pub use events::{
    score_timeline, EvalConfig, EventOutcome, FailureCause, OcclusionEvent, TimelineSample,
    TimelineScore,
};
pub use safety::{safety_summary, SafetyConfig, SafetySample, SafetySummary};
