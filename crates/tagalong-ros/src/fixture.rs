//! Test fixture: the node without DDS, fed by hand and recording to memory, as this crate's
//! tests and `tagalong-cli`'s node tests drive it. Not part of the node's interface.

use crate::camera::CameraFrontEnd;
use crate::convert;
use crate::msg::{LaserScanMsg, Odometry};
use crate::node::{NodeLoop, NodeOptions, Recorder};
use tagalong_core::{LaserScan, OccupancyGrid, Pose2, Stamp, TopoMap, WheelOdometry};
use tagalong_runtime::StackConfig;

/// Options for a node on `grid` and `topo`, starting at `start`, with the default
/// configuration: ticking on `/clock`, no recording file, DDS domain 0, no live view.
pub fn sim_time_options(grid: OccupancyGrid, topo: TopoMap, start: Pose2) -> NodeOptions {
    NodeOptions {
        config: StackConfig::default(),
        grid: Some(grid),
        topo,
        start,
        use_sim_time: true,
        record: None,
        domain_id: 0,
        live_view: false,
    }
}

/// The node's loop over `opts` with `camera` in process, recording to memory
/// ([`NodeLoop::finish`] hands back the MCAP bytes).
pub fn recording_loop(opts: &NodeOptions, camera: Box<dyn CameraFrontEnd>) -> NodeLoop<Vec<u8>> {
    let rec = Recorder::to_writer(Vec::new(), "memory".into()).expect("an in-memory recorder");
    NodeLoop::new(opts, opts.core(Some(camera)), Some(rec)).expect("a node loop")
}

/// `/odom` at `t` from a robot standing still at the odometry origin.
pub fn standing_odometry(t: Stamp) -> Odometry {
    convert::odometry_msg(&WheelOdometry {
        stamp: t,
        odom_from_base: Pose2::IDENTITY,
        v: 0.0,
        omega: 0.0,
    })
}

/// `/scan` at `t`: 300 beams from −1.5 rad, 0.01 rad apart, whose ranges grow from 2 m to
/// about 5 m (a wall at a slant; no person in it).
pub fn slanted_wall_scan(t: Stamp) -> LaserScanMsg {
    convert::scan_msg(&LaserScan {
        stamp: t,
        angle_min: -1.5,
        angle_increment: 0.01,
        range_min: 0.1,
        range_max: 20.0,
        ranges: (0..300).map(|i| 2.0 + 0.01 * i as f32).collect(),
    })
}
