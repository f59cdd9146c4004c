//! # tagalong-sim-sensors
//!
//! Simulated sensors: each model takes the simulator's ground truth ([`truth`]) and a seeded
//! RNG and emits exactly the messages the real robot's drivers produce (`tagalong_core`'s
//! `LaserScan`, `DetectionFrame`, `WheelOdometry`, `ImuSample`). The models know nothing of the
//! estimators: the noise simulated here is the *true* noise, kept apart from the filters'
//! assumed noise.

pub mod truth;

pub use truth::{PersonTruth, RobotTruth};
