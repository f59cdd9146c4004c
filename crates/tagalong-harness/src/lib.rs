//! # tagalong-harness
//!
//! The stack against the simulator, for tests, benchmarks and evaluation — nothing here runs
//! on the robot. [`closed_loop`] delivers the simulator's messages to a
//! `tagalong_runtime::Stack` and its commands back to the simulated base, with the simulated
//! [`operator`] tagging from truth; [`suites`] names the benchmark suites once; [`pool`] runs
//! independent jobs on worker threads; [`prediction_eval`] scores the predictors offline.
//! It knows nothing of command lines, progress bars or files: the CLI does those.

pub mod closed_loop;
pub mod operator;
pub mod pool;
pub mod prediction_eval;
pub mod suites;

pub use closed_loop::{
    run_scenario, run_scenario_observed, run_scenario_with, Brain, Driver, LoopControl, LoopView,
    RunOptions, RunOutput, TraceSample,
};
