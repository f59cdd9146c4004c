//! # tagalong-localization
//!
//! Where the robot is (paper §III): an odometry EKF fusing wheel encoders and the IMU gyro
//! into a smooth `odom_from_base` ([`odom_ekf`]), and adaptive Monte Carlo localisation on the
//! occupancy grid that supplies the drift correction `map_from_odom` ([`amcl`]), so that
//! `map_from_base = map_from_odom * odom_from_base` places people and lanes in the map frame.
//!
//! This crate knows nothing of the runtime, the simulator, files, clocks or middleware:
//! messages, maps, time steps and random number generators are passed in.

pub mod amcl;
mod frame;
pub mod odom_ekf;
pub mod scan_match;

pub use amcl::{Amcl, AmclConfig, LocalizationEstimate, Particle};
pub use odom_ekf::{Fusion, OdomBelief, OdomEkf, OdomEkfConfig, OdomError, OdomFusion};
pub use scan_match::{ScanMatch, ScanMatchConfig, ScanMatchError, ScanMatcher};
