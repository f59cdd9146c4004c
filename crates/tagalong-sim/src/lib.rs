//! # tagalong-sim
//!
//! The simulator knows nothing of the stack it drives (tracking, planning, the runtime): a
//! command goes in, sensor messages and ground truth come out, and every random choice comes
//! from the seed.
//!
//! It is the deterministic closed-loop simulation of the paper's world (§IV-A–C): a
//! differential-drive robot, a crowd walking the topological lanes under a social force, a
//! target with erratic manoeuvres, sensor scheduling (rates, phases, latency) and ground truth
//! (collisions, clearance, whether the target could be seen). Models and parameters:
//! `docs/simulator.md`; scenario files: `docs/scenarios.md`.
//!
//! ```no_run
//! use tagalong_sim::{Scenario, Simulator};
//! let scenario = Scenario::builtin("paper-11").unwrap();
//! let world = scenario.resolve_world().unwrap();
//! let mut sim = Simulator::new(&scenario, world, 7).unwrap();
//! while !sim.is_done() {
//!     let _messages = sim.step(tagalong_core::Twist::STOP);
//! }
//! ```

mod faults;
mod follower;
mod message;
mod observe;
mod people;
mod robot;
mod scenario;
mod simulator;
mod walls;
mod world;

pub use faults::{FaultKind, FaultSensor, FaultSpec, MAX_FAULTS, MAX_TIME_JUMP_S};
pub use follower::TruthFollower;
pub use message::{SensorMessage, SensorPayload};
pub use observe::{lidar_beams_on, target_observability, TargetObservability, MIN_LIDAR_BEAMS};
pub use scenario::{
    CrowdSpec, ErraticSpec, PhysicsConfig, RobotSpec, RobotStart, Route, Scenario, ScenarioError,
    TargetSpec, WorldRef, BUILTIN_FAULT_WINDOW_S, MAX_DURATION_S, MAX_PARAMETER,
    MAX_SCENARIO_BYTES,
};
pub use simulator::{CollisionCounters, Simulator, TruthFrame, TOWARDS_PERSON_SPEED_MPS};
pub use world::corridor_world;
