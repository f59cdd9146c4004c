//! # tagalong-core
//!
//! The domain types every tagalong layer speaks: poses and transforms, time stamps, sensor
//! messages (`LaserScan`, `DetectionFrame`, `WheelOdometry`, `ImuSample`), velocity commands,
//! the occupancy grid and the topological lane map, and the small interfaces that connect the
//! stages (tracked people, pursuit goals, re-acquisition priors).
//!
//! This crate knows nothing about files, the wall clock, random number generators, threads or
//! middleware. Time is a value passed in ([`Stamp`]); maps are plain data built by the
//! `tagalong-maps` crate from files. Frames are explicit in names: `map_from_base` maps a point
//! in the robot's base frame into the map frame, so `p_in_map = map_from_base * p_in_base`.

pub mod command;
pub mod geometry;
pub mod grid;
pub mod interfaces;
pub mod robot;
pub mod sensor;
pub mod test_rng;
pub mod time;
pub mod topo;

pub use command::{Twist, VelocityLimits};
pub use geometry::{floor_exact, floor_i64, point_segment_distance, wrap_angle, Point2, Pose2};
pub use grid::{
    CellIndex, DistanceField, OccupancyGrid, OccupancyState, GRID_RESOLUTION_RANGE_M,
    MAX_GRID_CELLS, MAX_MAP_COORDINATE_M,
};
pub use interfaces::{PursuitGoal, ReacquisitionPrior, TimedPoint, TrackedPerson, WeightedPoint};
pub use robot::RobotDescription;
pub use sensor::{
    CameraIntrinsics, Detection, DetectionFrame, ImuSample, LaserScan, PixelBox, WheelOdometry,
};
pub use time::Stamp;
pub use topo::{
    Lane, LaneId, LaneSpec, NodeId, NodeKind, TopoError, TopoMap, TopoNode, WalkingSide,
};
