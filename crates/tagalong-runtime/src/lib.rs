//! # tagalong-runtime
//!
//! Wires the pure stages into one [`Stack::tick`] that reads like the paper, and runs it at the
//! sensors' rates against any source of sensor messages: the built-in simulator
//! ([`sim_driver`]), and later a replayed log or the ROS 2 adapter. The stack itself knows
//! nothing of where its messages come from; the drivers know nothing of how it thinks.

pub mod config;
pub mod pose_history;
pub mod prediction_eval;
pub mod sim_driver;
pub mod stack;

pub use config::StackConfig;
pub use sim_driver::{run_scenario, Driver, RunOptions, RunOutput};
pub use stack::{Stack, TickOutput};
