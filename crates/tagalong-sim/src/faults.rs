//! Fault injection in the sensor delivery: a scenario's `[[faults]]` entries make one sensor
//! misbehave for a while, the way real drivers do, so the stack's handling of stale, missing
//! and poisoned data can be tested in closed loop. A fault acts on messages captured in
//! `[start_s, start_s + duration_s)`:
//!
//! - `dropout`: the sensor's messages are lost.
//! - `freeze`: the driver is stuck and republishes its last message from before the fault
//!   (same stamp, same data) at the sensor's rate; nothing is sent if there was none.
//! - `nan`: every measured number in the message is NaN (ranges, boxes and confidences,
//!   odometry pose and speeds, gyro and accelerometer).
//! - `time_jump`: the message's stamp is off by `jump_s` (negative: time goes backwards).
//!
//! Messages are still delivered at their true time (`deliver_at`); only what they carry
//! changes. Faults never touch the ground truth.

use crate::message::SensorPayload;
use serde::{Deserialize, Serialize};

/// Most `[[faults]]` entries in one scenario.
pub const MAX_FAULTS: usize = 1000;
/// Largest |`jump_s`| of a `time_jump`, s.
pub const MAX_TIME_JUMP_S: f64 = 3600.0;

/// What goes wrong.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FaultKind {
    Dropout,
    Freeze,
    Nan,
    TimeJump,
}

/// Which sensor it happens to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FaultSensor {
    Lidar,
    Camera,
    Odometry,
    Imu,
}

impl FaultSensor {
    pub(crate) fn index(self) -> usize {
        match self {
            FaultSensor::Lidar => 0,
            FaultSensor::Camera => 1,
            FaultSensor::Odometry => 2,
            FaultSensor::Imu => 3,
        }
    }

    pub(crate) fn of(p: &SensorPayload) -> FaultSensor {
        match p {
            SensorPayload::Scan(_) => FaultSensor::Lidar,
            SensorPayload::Detections(..) => FaultSensor::Camera,
            SensorPayload::Odometry(_) => FaultSensor::Odometry,
            SensorPayload::Imu(_) => FaultSensor::Imu,
        }
    }
}

/// One `[[faults]]` entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultSpec {
    pub kind: FaultKind,
    pub sensor: FaultSensor,
    /// When the fault begins, s of simulated time (≥ 0, ≤ the scenario's `duration_s`).
    pub start_s: f64,
    /// How long it lasts, s (> 0).
    pub duration_s: f64,
    /// `time_jump` only: the offset added to the stamps, s (non-zero, |jump_s| ≤ 3600).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub jump_s: f64,
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

impl FaultSpec {
    /// Whether the fault is active for a message captured at `t` s.
    pub fn active_at(&self, t: f64) -> bool {
        t >= self.start_s && t < self.start_s + self.duration_s
    }
}

/// The faults of a run, and each sensor's last message from before a `freeze`.
#[derive(Debug, Clone, Default)]
pub(crate) struct FaultInjector {
    faults: Vec<FaultSpec>,
    last_good: [Option<SensorPayload>; 4],
}

impl FaultInjector {
    pub fn new(faults: Vec<FaultSpec>) -> Self {
        Self {
            faults,
            last_good: Default::default(),
        }
    }

    /// The message a faulty sensor delivers instead of `payload`, captured at `t` s, and
    /// whether a fault touched it; `None` when it delivers nothing. Without a fault active
    /// the payload passes unchanged.
    pub fn apply(&mut self, t: f64, payload: SensorPayload) -> Option<(SensorPayload, bool)> {
        if self.faults.is_empty() {
            return Some((payload, false));
        }
        let sensor = FaultSensor::of(&payload);
        let (mut any, mut dropout, mut freeze, mut nan, mut jump) =
            (false, false, false, false, 0.0);
        for f in self
            .faults
            .iter()
            .filter(|f| f.sensor == sensor && f.active_at(t))
        {
            any = true;
            match f.kind {
                FaultKind::Dropout => dropout = true,
                FaultKind::Freeze => freeze = true,
                FaultKind::Nan => nan = true,
                FaultKind::TimeJump => jump += f.jump_s,
            }
        }
        if !any {
            self.last_good[sensor.index()] = Some(payload.clone());
            return Some((payload, false));
        }
        if dropout {
            return None;
        }
        let mut out = if freeze {
            self.last_good[sensor.index()].clone()?
        } else {
            payload
        };
        if nan {
            poison(&mut out);
        }
        if jump != 0.0 {
            shift_stamp(&mut out, jump);
        }
        Some((out, true))
    }
}

/// Every measured number NaN.
fn poison(p: &mut SensorPayload) {
    let nan = f64::NAN;
    match p {
        SensorPayload::Scan(s) => s.ranges.iter_mut().for_each(|r| *r = f32::NAN),
        SensorPayload::Detections(frame, _) => {
            for d in &mut frame.detections {
                d.bbox.x_min = nan;
                d.bbox.y_min = nan;
                d.bbox.x_max = nan;
                d.bbox.y_max = nan;
                d.score = nan;
                if let Some(e) = &mut d.embedding {
                    e.iter_mut().for_each(|v| *v = f32::NAN);
                }
            }
        }
        SensorPayload::Odometry(o) => {
            o.odom_from_base = tagalong_core::Pose2::new(nan, nan, nan);
            o.v = nan;
            o.omega = nan;
        }
        SensorPayload::Imu(m) => {
            m.yaw_rate = nan;
            m.accel_x = nan;
        }
    }
}

fn shift_stamp(p: &mut SensorPayload, jump_s: f64) {
    let stamp = match p {
        SensorPayload::Scan(s) => &mut s.stamp,
        SensorPayload::Detections(frame, _) => &mut frame.stamp,
        SensorPayload::Odometry(o) => &mut o.stamp,
        SensorPayload::Imu(m) => &mut m.stamp,
    };
    *stamp = stamp.offset(jump_s);
}
