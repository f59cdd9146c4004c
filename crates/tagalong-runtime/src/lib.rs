//! # tagalong-runtime
//!
//! What runs on the robot: the pure stages wired into one [`Stack`] whose [`Stack::tick`]
//! reads like the paper. Sensor messages and operator commands come in as one typed
//! [`Input`] through [`Stack::on_input`]; every tick returns a [`TickRecord`] of what it saw
//! and decided, owned and serialisable, for a trace, a dashboard or a recorder.
//!
//! The stack knows nothing of where its inputs come from (the simulator's closed loop lives
//! in `tagalong-harness`, a ROS 2 node or a log replay would be other adapters) and depends
//! only on `tagalong-core` and the algorithm crates.

pub mod config;
pub mod input;
pub mod look;
pub mod pose_history;
pub mod record;
pub mod stack;
pub mod validate;

pub use config::StackConfig;
pub use input::{Input, InputError};
pub use record::{InputCounts, PlanRecord, PredictionRecord, TickRecord};
pub use stack::Stack;
pub use validate::ConfigFieldError;
