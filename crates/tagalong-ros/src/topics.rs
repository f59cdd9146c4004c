//! The topics, their QoS as ROS 2 drivers use them, and typed DDS readers and writers on top
//! of RustDDS (topic `/scan` is DDS topic `rt/scan` of type `sensor_msgs::msg::dds_::LaserScan_`).

use crate::msg::RosMessage;
use rustdds::no_key::{DataReader, DataWriter};
use rustdds::policy::{Durability, History, Reliability};
use rustdds::{
    CDRDeserializerAdapter, CDRSerializerAdapter, DomainParticipant, Publisher, QosPolicies,
    QosPolicyBuilder, Subscriber, TopicKind,
};
use rustdds::{DataWriterStatus, StatusEvented};
use std::cell::Cell;
use std::marker::PhantomData;

pub const SCAN: &str = "/scan";
pub const POINTS: &str = "/points";
pub const ODOM: &str = "/odom";
pub const IMU: &str = "/imu/data";
pub const CAMERA_INFO: &str = "/camera/camera_info";
pub const DETECTIONS: &str = "/detections";
/// Detections with appearance embeddings (tagalong_msgs/PersonDetections).
pub const PERSON_DETECTIONS: &str = "/tagalong/detections";
/// Raw camera frames (sensor_msgs/Image), through the in-process detector and embedder.
pub const IMAGE: &str = "/camera/image_raw";
/// The operator inputs the node applied from its dashboard (tagalong_msgs/OperatorInput):
/// recorded, so that a replay applies them where the node did; not read from the wire.
pub const OPERATOR: &str = "/tagalong/operator";
pub const INITIAL_POSE: &str = "/initialpose";
pub const CLOCK: &str = "/clock";
pub const CLICKED_POINT: &str = "/clicked_point";
pub const TAG: &str = "/tagalong/tag";
pub const PIXEL_CLICK: &str = "/camera/image_raw_mouse_left";
pub const MAP: &str = "/map";
pub const CMD_VEL: &str = "/cmd_vel";
pub const TARGET: &str = "/tagalong/target";
pub const STATE: &str = "/tagalong/state";
pub const MARKERS: &str = "/tagalong/markers";
/// The stack's whole [`tagalong_runtime::TickRecord`] of each tick as JSON (std_msgs/String),
/// for a dashboard or the simulator's evaluation.
pub const RECORD: &str = "/tagalong/record";
pub const TF: &str = "/tf";
/// The simulator's ground truth of the target (a test operator's eyes): geometry_msgs/PointStamped.
pub const SIM_TARGET_TRUTH: &str = "/sim/target_truth";

/// The QoS of a topic kind, as ROS 2's presets define it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Qos {
    /// `rclcpp::SensorDataQoS`: best effort, volatile, keep last 5.
    SensorData,
    /// A high-rate sensor stream (`/odom`, `/imu/data`): `SensorData` with keep last 100.
    /// History depth is local to each endpoint (not matched between them), so this still
    /// matches any sensor-data publisher; it keeps a burst whole (a tick's worth of 100 Hz
    /// IMU messages from a lockstep simulator, or a reader that was busy ticking) where keep
    /// last 5 dropped all but its last 5, and with them a third of the IMU.
    SensorStream,
    /// The default: reliable, volatile, keep last 10.
    Default,
    /// A latched topic (`/map`): reliable, transient local, keep last 1.
    Latched,
}

impl Qos {
    pub fn policies(self) -> QosPolicies {
        let reliable = Reliability::Reliable {
            max_blocking_time: rustdds::Duration::from_millis(100),
        };
        let b = QosPolicyBuilder::new();
        let sensor = |depth| {
            b.clone()
                .reliability(Reliability::BestEffort)
                .durability(Durability::Volatile)
                .history(History::KeepLast { depth })
        };
        match self {
            Qos::SensorData => sensor(5),
            Qos::SensorStream => sensor(100),
            Qos::Default => b
                .reliability(reliable)
                .durability(Durability::Volatile)
                .history(History::KeepLast { depth: 10 }),
            Qos::Latched => b
                .reliability(reliable)
                .durability(Durability::TransientLocal)
                .history(History::KeepLast { depth: 1 }),
        }
        .build()
    }
}

/// A DDS failure (creating the participant or an endpoint, or writing).
#[derive(Debug, thiserror::Error)]
#[error("DDS: {0}")]
pub struct WireError(pub String);

fn dds_topic_name(ros_topic: &str) -> String {
    format!("rt{ros_topic}")
}

/// One DDS participant with a publisher and a subscriber.
pub struct Wire {
    participant: DomainParticipant,
    publisher: Publisher,
    subscriber: Subscriber,
}

impl Wire {
    pub fn new(domain_id: u16) -> Result<Self, WireError> {
        let participant =
            DomainParticipant::new(domain_id).map_err(|e| WireError(e.to_string()))?;
        let qos = QosPolicyBuilder::new().build();
        let publisher = participant
            .create_publisher(&qos)
            .map_err(|e| WireError(e.to_string()))?;
        let subscriber = participant
            .create_subscriber(&qos)
            .map_err(|e| WireError(e.to_string()))?;
        Ok(Self {
            participant,
            publisher,
            subscriber,
        })
    }

    fn topic<M: RosMessage>(
        &self,
        name: &str,
        qos: &QosPolicies,
    ) -> Result<rustdds::Topic, WireError> {
        self.participant
            .create_topic(
                dds_topic_name(name),
                M::DEF.dds_type(),
                qos,
                TopicKind::NoKey,
            )
            .map_err(|e| WireError(format!("topic {name}: {e}")))
    }

    pub fn writer<M: RosMessage>(
        &self,
        name: &'static str,
        qos: Qos,
    ) -> Result<Writer<M>, WireError> {
        let q = qos.policies();
        let topic = self.topic::<M>(name, &q)?;
        let inner = self
            .publisher
            .create_datawriter_no_key::<M, CDRSerializerAdapter<M>>(&topic, Some(q))
            .map_err(|e| WireError(format!("writer {name}: {e}")))?;
        Ok(Writer {
            name,
            inner,
            matched: Cell::new(0),
        })
    }

    pub fn reader<M: RosMessage>(
        &self,
        name: &'static str,
        qos: Qos,
    ) -> Result<Reader<M>, WireError> {
        let q = qos.policies();
        let topic = self.topic::<M>(name, &q)?;
        let inner = self
            .subscriber
            .create_datareader_no_key::<M, CDRDeserializerAdapter<M>>(&topic, Some(q))
            .map_err(|e| WireError(format!("reader {name}: {e}")))?;
        Ok(Reader {
            name,
            inner,
            _m: PhantomData,
        })
    }
}

pub struct Writer<M: RosMessage> {
    pub name: &'static str,
    inner: DataWriter<M, CDRSerializerAdapter<M>>,
    matched: Cell<i32>,
}

impl<M: RosMessage> Writer<M> {
    pub fn write(&self, m: M) -> Result<(), WireError> {
        self.inner
            .write(m, None)
            .map_err(|e| WireError(format!("write {}: {e}", self.name)))
    }

    /// How many readers are matched now (from the writer's status events).
    pub fn matched(&self) -> usize {
        while let Some(status) = self.inner.try_recv_status() {
            if let DataWriterStatus::PublicationMatched { current, .. } = status {
                self.matched.set(current.count());
            }
        }
        usize::try_from(self.matched.get()).unwrap_or(0)
    }
}

pub struct Reader<M: RosMessage> {
    pub name: &'static str,
    inner: DataReader<M, CDRDeserializerAdapter<M>>,
    _m: PhantomData<M>,
}

impl<M: RosMessage> Reader<M> {
    /// Every sample that arrived since the last call, oldest first (undecodable samples are
    /// dropped by RustDDS, counted nowhere).
    pub fn take(&mut self) -> Vec<M> {
        let mut out = Vec::new();
        while let Ok(Some(s)) = self.inner.take_next_sample() {
            out.push(s.into_value());
        }
        out
    }
}
