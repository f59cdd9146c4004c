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
