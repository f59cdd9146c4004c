//! # tagalong-eval
//!
//! Evaluation computed from ground truth, never from the stack's own opinion of itself: the
//! occlusion events the target actually went through, whether and when each was re-acquired,
//! ID switches, safety and following figures, and multi-object tracking scores. Knows nothing
//! of the simulator's internals or the stack's internals: it reads plain timelines.

pub mod events;
pub mod ghosts;
pub mod mot;
pub mod stats;

pub use events::{
    score_timeline, EvalConfig, EventOutcome, FailureCause, OcclusionEvent, TimelineSample,
    TimelineScore,
};
