//! The options `tagalong sim --ros` adds to `tagalong sim` (their own module, so that
//! `commands` needs nothing of `ros_cmd`). `--rate` and `--operator` are shared with
//! `--serve` (`serve_args`).

use std::path::PathBuf;

/// `tagalong sim --ros` and its options (flattened into `tagalong sim`).
#[derive(clap::Args, Clone)]
pub struct SimRosArgs {
    /// Run the simulator as the robot on the wire: publish its sensors over DDS and take
    /// /cmd_vel from a `tagalong ros --use-sim-time` node.
    #[arg(long)]
    pub ros: bool,
    /// With --ros: record what the simulator sends and receives to this MCAP file.
    #[arg(long = "ros-record", requires = "ros")]
    pub ros_record: Option<PathBuf>,
    /// With --ros: DDS domain; default `ROS_DOMAIN_ID` or 0.
    #[arg(long = "ros-domain", requires = "ros")]
    pub ros_domain: Option<u16>,
}

impl Default for SimRosArgs {
    fn default() -> Self {
        Self {
            ros: false,
            ros_record: None,
            ros_domain: None,
        }
    }
}
