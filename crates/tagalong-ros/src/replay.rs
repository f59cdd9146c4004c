//! `tagalong replay`: a recording's inputs fed to a fresh [`NodeCore`] in their recorded
//! order, a tick wherever the recording has a `/cmd_vel` (at its log time, the node's clock
//! when it ticked), and each replayed command compared bit for bit with the recorded one.

use crate::convert;
use crate::mcap::McapContents;
use crate::msg::{from_cdr, CdrError, StringMsg, TwistMsg};
use crate::node::{attachment, decode_inbound, SHUTDOWN_STATE};
use crate::node_core::{Inbound, NodeCore};
use crate::topics;
use tagalong_core::{OccupancyGrid, Pose2, TopoMap, Twist};
use tagalong_runtime::{StackConfig, TickRecord};

/// Why a recording cannot be replayed.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error("the recording has no `{0}` attachment (not written by `tagalong ros --record`?)")]
    Missing(&'static str),
    #[error("attachment `{name}`: {problem}")]
    Attachment { name: &'static str, problem: String },
    #[error("message {index} on {topic}: {source}")]
    Message {
        index: usize,
        topic: String,
        source: CdrError,
    },
}

/// The first tick whose command differs.
#[derive(Debug, Clone, PartialEq)]
pub struct Difference {
    /// Index of the tick (0-based) among the recording's ticks.
    pub tick: usize,
    /// The node's clock at that tick, s.
    pub stamp_s: f64,
    pub recorded: Twist,
    pub replayed: Twist,
}

/// What a replay found.
#[derive(Debug, Clone, Default)]
pub struct ReplayReport {
    pub inputs: usize,
    pub ticks: usize,
    /// Commands that matched bit for bit.
    pub identical: usize,
    pub first_difference: Option<Difference>,
    /// The replayed ticks' records (sampled candidates dropped), for a picture.
    pub records: Vec<TickRecord>,
    /// Whether the recording was closed cleanly (its footer was found).
    pub complete: bool,
    /// The map the node ran on and its lanes (for a picture).
    pub grid: Option<OccupancyGrid>,
    pub topo: Option<TopoMap>,
}

impl ReplayReport {
    pub fn reproduced(&self) -> bool {
        self.first_difference.is_none() && self.ticks > 0
    }
}

fn json<T: serde::de::DeserializeOwned>(
    c: &McapContents,
    name: &'static str,
) -> Result<Option<T>, ReplayError> {
    let Some((_, data)) = c.attachments.iter().find(|(n, _)| n == name) else {
        return Ok(None);
    };
    serde_json::from_slice(data)
        .map(Some)
        .map_err(|e| ReplayError::Attachment {
            name,
            problem: e.to_string(),
        })
}

fn same(a: Twist, b: Twist) -> bool {
    a.v.to_bits() == b.v.to_bits() && a.omega.to_bits() == b.omega.to_bits()
}

/// Replay a recording.
pub fn replay(c: &McapContents) -> Result<ReplayReport, ReplayError> {
    let cfg: StackConfig =
        json(c, attachment::CONFIG)?.ok_or(ReplayError::Missing(attachment::CONFIG))?;
    let topo: TopoMap = json(c, attachment::TOPO)?.ok_or(ReplayError::Missing(attachment::TOPO))?;
    let start: Pose2 =
        json(c, attachment::START)?.ok_or(ReplayError::Missing(attachment::START))?;
    let grid: Option<OccupancyGrid> = json(c, attachment::GRID)?;
    let map_is_output = grid.is_some();
    let mut report = ReplayReport {
        complete: c.complete,
        grid: grid.clone(),
        topo: Some(topo.clone()),
        ..Default::default()
    };
    let mut core = NodeCore::new(cfg, grid, topo, start);
    let mut stopping = false;
    for (index, m) in c.messages.iter().enumerate() {
        let err = |source| ReplayError::Message {
            index,
            topic: m.topic.clone(),
            source,
        };
        match m.topic.as_str() {
            topics::CMD_VEL => {
                if stopping {
                    continue;
                }
                let recorded = convert::twist_of(&from_cdr::<TwistMsg>(&m.data).map_err(err)?);
                let now = convert::time_from_nanos(m.log_time_ns);
                let Some(out) = core.tick(now) else { continue };
                let replayed = convert::twist_of(&out.cmd_vel);
                if same(recorded, replayed) {
                    report.identical += 1;
                } else if report.first_difference.is_none() {
                    report.first_difference = Some(Difference {
                        tick: report.ticks,
                        stamp_s: convert::stamp_of(now).secs(),
                        recorded,
                        replayed,
                    });
                }
                report.ticks += 1;
                report.records.push(out.tick);
            }
            topics::STATE => {
                let s: StringMsg = from_cdr(&m.data).map_err(err)?;
                stopping |= s.data == SHUTDOWN_STATE;
            }
            topics::MAP if map_is_output => {}
            topic => {
                if let Some(inbound) = decode_inbound(topic, &m.data) {
                    let inbound = inbound.map_err(err)?;
                    if let (Inbound::Map(g), None) = (&inbound, &report.grid) {
                        report.grid = convert::grid_of(g).ok();
                    }
                    report.inputs += 1;
                    let _ = core.on_message(&inbound);
                }
            }
        }
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixture;
    use crate::mcap::{read_mcap, McapWriter};
    use crate::msg::{to_cdr, RosMessage, Time};
    use crate::node_core::Inbound;
    use tagalong_core::Stamp;

    fn json<T: serde::Serialize>(v: &T) -> Vec<u8> {
        serde_json::to_vec(v).unwrap()
    }

    fn put<M: RosMessage>(w: &mut McapWriter<Vec<u8>>, topic: &str, m: &M, t: Time) {
        w.channel(topic, M::DEF.name, &M::DEF.ros2msg_schema())
            .unwrap();
        let ns = convert::nanos_of(t);
        w.message(topic, ns, ns, &to_cdr(m)).unwrap();
    }

    /// A recording made the way the node makes one (a core ticking on a 10 Hz clock), with
    /// the command of tick `tamper` (if any) changed.
    fn recording(tamper: Option<usize>) -> Vec<u8> {
        let world = tagalong_maps::builtin_world("paper").unwrap();
        let cfg = StackConfig::default();
        let start = Pose2::new(6.0, 5.0, 0.0);
        let mut core = NodeCore::new(
            cfg.clone(),
            Some(world.grid.clone()),
            world.topo.clone(),
            start,
        );
        let mut w = McapWriter::new(Vec::new(), "test").unwrap();
        w.attachment(attachment::CONFIG, "", 0, &json(&cfg))
            .unwrap();
        w.attachment(attachment::TOPO, "", 0, &json(&world.topo))
            .unwrap();
        w.attachment(attachment::START, "", 0, &json(&start))
            .unwrap();
        w.attachment(attachment::GRID, "", 0, &json(&world.grid))
            .unwrap();
        for k in 1..=20 {
            let t = Stamp(k as f64 * 0.1);
            let now = convert::time_of(t);
            let odom = fixture::standing_odometry(t);
            let scan = fixture::slanted_wall_scan(t);
            let _ = core.on_message(&Inbound::Odom(odom.clone()));
            put(&mut w, topics::ODOM, &odom, now);
            let _ = core.on_message(&Inbound::Scan(scan.clone()));
            put(&mut w, topics::SCAN, &scan, now);
            let mut cmd = core.tick(now).unwrap().cmd_vel;
            if tamper == Some(k - 1) {
                cmd.angular.z += 1e-9;
            }
            put(&mut w, topics::CMD_VEL, &cmd, now);
        }
        w.finish().unwrap()
    }

    #[test]
    fn a_faithful_recording_replays_every_command_bit_for_bit() {
        let r = replay(&read_mcap(recording(None).as_slice()).unwrap()).unwrap();
        assert_eq!((r.ticks, r.identical, r.inputs), (20, 20, 40));
        assert!(r.reproduced());
    }

    #[test]
    fn a_changed_command_is_reported_as_the_first_difference() {
        let r = replay(&read_mcap(recording(Some(7)).as_slice()).unwrap()).unwrap();
        assert!(!r.reproduced());
        let d = r.first_difference.unwrap();
        assert_eq!(d.tick, 7);
        assert!((d.stamp_s - 0.8).abs() < 1e-9);
        assert_eq!(r.identical, 19);
    }

    #[test]
    fn a_recording_without_the_nodes_attachments_is_refused() {
        let w = McapWriter::new(Vec::new(), "test").unwrap();
        let c = read_mcap(w.finish().unwrap().as_slice()).unwrap();
        assert!(matches!(replay(&c), Err(ReplayError::Missing(_))));
    }
}
