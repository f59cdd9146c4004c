//! # tagalong-ros
//!
//! tagalong as a ROS 2 node over DDS, with no ROS installation: the standard messages as
//! plain structs with their CDR encoding ([`msg`]), conversions to and from the stack's own
//! inputs and records ([`convert`]), the topics and their QoS ([`topics`]), the node
//! ([`node`]), MCAP recording ([`mcap`]) and deterministic replay ([`replay`]).
//!
//! This crate sits on the runtime only: no simulator and no evaluation inside. The
//! simulator's side of the wire is `tagalong-ros-sim`.

pub mod camera;
pub mod convert;
/// Test fixture: the node fed by hand, recording to memory.
#[doc(hidden)]
pub mod fixture;
pub mod mcap;
pub mod msg;
pub mod node;
pub mod node_core;
pub mod replay;
pub mod topics;
