//! Contracts of the `Stack` alone, fed hand-made messages (no simulator): stale inputs stop the
//! robot, hostile messages never panic, and every command respects the base's limits.
//!
//! Messages come from the tracking crate's synthetic corridor (walkers as cylinders, a pinhole
//! camera, a 720-beam LiDAR) on the simulator crate's `corridor_world` map; the robot's pose
//! is the unicycle integral of the stack's own commands, reported as wheel odometry.

use proptest::prelude::*;
use tagalong_core::{
    Detection, DetectionFrame, ImuSample, LaserScan, PixelBox, Pose2, Stamp, Twist, VelocityLimits,
    WheelOdometry,
};
use tagalong_planning::SafetyState;
use tagalong_runtime::{Input, Stack, StackConfig, TickRecord};
use tagalong_sim::{corridor_world, Scenario, SensorPayload, Simulator};
use tagalong_tracking::perception::synthetic::{self, World};
use tagalong_tracking::target::TargetState;

/// Message rates of the hand-made feed, on a shared 1/80 s clock (as the tracking tests).
const CLOCK_HZ: f64 = 80.0;
/// Robot start in the map (the corridor's free space starts at x = 0).
const START: Pose2 = Pose2 {
    x: 1.0,
    y: 0.0,
    theta: 0.0,
};

/// A hand-made feed: one walker (the target) ahead of a robot integrating its commands.
struct Feed {
    world: World,
    stack: Stack,
    /// True robot pose in the map.
    pose: Pose2,
    /// Start pose (odometry is reported relative to it).
    start: Pose2,
    cmd: Twist,
    k: usize,
}

impl Feed {
    fn new(seed: u64) -> Self {
        let map = corridor_world(30.0, 4.0).expect("corridor");
        let mut world = World::corridor(1, seed);
        world.grid = map.grid.clone();
        let stack = Stack::new(StackConfig::default(), map.grid, map.topo, START);
        Self {
            world,
            stack,
            pose: START,
            start: START,
            cmd: Twist::STOP,
            k: 0,
        }
    }

    fn t(&self) -> f64 {
        self.k as f64 / CLOCK_HZ
    }

    /// Advance one clock step, delivering the messages selected by `scans` and `odometry`;
    /// ticks at 10 Hz and returns the tick's output when it ticked.
    fn step(&mut self, scans: bool, odometry: bool) -> Option<TickRecord> {
        let dt = 1.0 / CLOCK_HZ;
        self.k += 1;
        let t = self.t();
        // Unicycle integration of the last command.
        let th = self.pose.theta;
        self.pose = Pose2::new(
            self.pose.x + self.cmd.v * th.cos() * dt,
            self.pose.y + self.cmd.v * th.sin() * dt,
            th + self.cmd.omega * dt,
        );
        if odometry && self.k.is_multiple_of(2) {
            let odom_from_base = self.start.inverse() * self.pose;
            let _ = self.stack.on_input(Input::Odometry(WheelOdometry {
                stamp: Stamp(t),
                odom_from_base,
                v: self.cmd.v,
                omega: self.cmd.omega,
            }));
            let _ = self.stack.on_input(Input::Imu(ImuSample {
                stamp: Stamp(t),
                yaw_rate: self.cmd.omega,
                accel_x: 0.0,
            }));
        }
        if self.k.is_multiple_of(5) {
            let (frame, _) = self.world.frame(t, self.pose, &[]);
            let _ = self.stack.on_input(Input::Detections(frame));
        }
        if scans && self.k.is_multiple_of(8) {
            let scan = self.world.scan(t, self.pose, &[]);
            let _ = self.stack.on_input(Input::Scan(scan));
        }
        if !self.k.is_multiple_of(8) {
            return None;
        }
        let out = self.stack.tick(Stamp(t));
        self.cmd = out.command;
        Some(out)
    }

    /// Click on the walker's box, as the operator would.
    fn tag_target(&mut self) -> bool {
        let p = self.pose.inverse() * self.world.walkers[0].at(self.t());
        let Some(feet) = synthetic::project(&self.world.camera, p, 0.3) else {
            return false;
        };
        self.stack
            .on_input(Input::TagAtPixel {
                u: feet.0,
                v: feet.1 - 5.0,
            })
            .is_ok()
    }

    /// Run `secs` with all messages flowing; returns the ticks.
    fn run(&mut self, secs: f64) -> Vec<TickRecord> {
        let n = (secs * CLOCK_HZ).round() as usize;
        (0..n).filter_map(|_| self.step(true, true)).collect()
    }
}

/// A feed that has tagged the walker and follows it: the robot is moving.
fn following_feed() -> Feed {
    let mut f = Feed::new(3);
    f.run(1.0);
    assert!(f.tag_target(), "the walker's box is under the click");
    let outs = f.run(2.0);
    let last = outs.last().expect("ticks");
    assert_eq!(last.safety, SafetyState::Ok);
    assert!(
        matches!(
            last.target.state,
            TargetState::Tracking | TargetState::LidarOnly
        ),
        "target {:?}",
        last.target.state
    );
    assert!(
        last.command.v > 0.05,
        "the robot follows the walker: {:?}",
        last.command
    );
    f
}

#[test]
fn stale_inputs_stop_the_robot() {
    // Scans stop: within the timeout the stack still drives; past 0.5 s it stops.
    let mut f = following_feed();
    let cut = f.t();
    let mut saw_stale = false;
    for _ in 0..(1.5 * CLOCK_HZ) as usize {
        let Some(out) = f.step(false, true) else {
            continue;
        };
        let age = out.stamp.secs() - cut;
        if age > 0.5 + 0.1 + 1e-6 {
            // The last scan is at most one scan period older than the cut.
            assert_eq!(
                out.command,
                Twist::STOP,
                "scan age {age:.2} s: {:?}",
                out.safety
            );
            assert!(
                matches!(out.safety, SafetyState::StaleScan { .. }),
                "{:?}",
                out.safety
            );
            saw_stale = true;
        }
    }
    assert!(saw_stale);

    // Odometry stops: past 0.3 s the stack stops.
    let mut f = following_feed();
    let cut = f.t();
    let mut saw_stale = false;
    for _ in 0..CLOCK_HZ as usize {
        let Some(out) = f.step(true, false) else {
            continue;
        };
        let age = out.stamp.secs() - cut;
        if age > 0.3 + 0.025 + 1e-6 {
            assert_eq!(
                out.command,
                Twist::STOP,
                "odometry age {age:.2} s: {:?}",
                out.safety
            );
            assert!(
                matches!(out.safety, SafetyState::StaleOdometry { .. }),
                "{:?}",
                out.safety
            );
            saw_stale = true;
        }
    }
    assert!(saw_stale);

    // Inputs resume: the stack drives again.
    let outs = f.run(2.0);
    assert_eq!(outs.last().map(|o| o.safety), Some(SafetyState::Ok));
}

/// Runs `scenario` for `secs` in closed loop (the simulator's messages, the stack's
/// commands, the operator's tag on the target's box) and returns every tick's output.
fn simulated_ticks(name: &str, seed: u64, secs: f64) -> Vec<TickRecord> {
    let mut scenario = Scenario::builtin(name).expect("built-in");
    scenario.duration_s = secs;
    let world = scenario.resolve_world().expect("world");
    let mut sim = Simulator::new(&scenario, world.clone(), seed).expect("simulator");
    let start = sim.truth().robot.map_from_base;
    let cfg = StackConfig::default();
    let period = cfg.robot.control_period_s;
    let mut stack = Stack::new(cfg, world.grid, world.topo, start);
    let (mut cmd, mut next_tick, mut tagged) = (Twist::STOP, 0.0, false);
    let mut outs = Vec::new();
    while !sim.is_done() {
        let mut frame = None;
        for m in sim.step(cmd) {
            let input = match m.payload {
                SensorPayload::Scan(s) => Input::Scan(s),
                SensorPayload::Odometry(o) => Input::Odometry(o),
                SensorPayload::Imu(i) => Input::Imu(i),
                SensorPayload::Detections(f, truth) => {
                    frame = Some((f.clone(), truth));
                    Input::Detections(f)
                }
            };
            let _ = stack.on_input(input);
        }
        if !tagged {
            if let Some((f, truth)) = &frame {
                let target = sim.truth().target_id;
                if let Some(i) = truth
                    .detection_person
                    .iter()
                    .position(|&p| p == Some(target))
                {
                    let (u, v) = f.detections[i].bbox.center();
                    tagged = stack.on_input(Input::TagAtPixel { u, v }).is_ok();
                }
            }
        }
        let now = sim.now();
        if now.secs() + 1e-9 < next_tick {
            continue;
        }
        next_tick += period;
        let out = stack.tick(now);
        cmd = out.command;
        outs.push(out);
    }
    assert!(tagged, "the operator tagged the target");
    outs
}

#[test]
fn commands_respect_limits() {
    let limits = VelocityLimits::default();
    let dt = StackConfig::default().robot.control_period_s;
    let outs = simulated_ticks("paper-4", 5, 20.0);
    let mut prev = Twist::STOP;
    let mut moving = 0;
    for out in &outs {
        let c = out.command;
        assert!(limits.admits(c), "command {c:?} at {:.2}", out.stamp.secs());
        assert!(
            (c.v - prev.v).abs() <= limits.accel_v * dt + 1e-9,
            "Δv {prev:?} → {c:?}"
        );
        assert!(
            (c.omega - prev.omega).abs() <= limits.accel_omega * dt + 1e-9,
            "Δω {prev:?} → {c:?}"
        );
        moving += usize::from(c.v > 0.05);
        prev = c;
    }
    assert!(
        moving > outs.len() / 4,
        "the robot moved in {moving} of {} ticks",
        outs.len()
    );
}

#[test]
fn commands_respect_limits_on_hand_made_messages() {
    let limits = VelocityLimits::default();
    let dt = StackConfig::default().robot.control_period_s;
    let mut f = following_feed();
    let mut prev = f.cmd;
    for out in f.run(4.0) {
        let c = out.command;
        assert!(limits.admits(c), "command {c:?}");
        assert!(
            (c.v - prev.v).abs() <= limits.accel_v * dt + 1e-9,
            "Δv {prev:?} → {c:?}"
        );
        prev = c;
    }
}

/// One hostile message.
#[derive(Debug, Clone)]
enum Msg {
    Scan {
        dt: f64,
        angle_increment: f64,
        ranges: Vec<f32>,
    },
    Odom {
        dt: f64,
        x: f64,
        y: f64,
        theta: f64,
        v: f64,
    },
    Imu {
        dt: f64,
        yaw_rate: f64,
        accel_x: f64,
    },
    Detections {
        dt: f64,
        boxes: Vec<([f64; 4], Option<Vec<f32>>)>,
    },
    Tag {
        u: f64,
        v: f64,
    },
    TagMap {
        x: f64,
        y: f64,
    },
    TagPerson(u64),
    Tick {
        dt: f64,
    },
}

/// Mostly plausible numbers, else NaN, ±inf, ±`huge` or zero.
fn hostile_f64(huge: f64) -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -50.0..50.0f64,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(huge),
        1 => Just(-huge),
        1 => Just(0.0),
    ]
}

fn hostile_f32() -> impl Strategy<Value = f32> {
    prop_oneof![
        6 => 0.0..15.0f32,
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(f32::NEG_INFINITY),
        1 => Just(f32::MAX),
        1 => Just(-1.0f32),
    ]
}

/// Time steps: mostly forward, sometimes backwards, sometimes NaN or a `jump` forward, s.
fn hostile_dt(jump: f64) -> impl Strategy<Value = f64> {
    prop_oneof![
        8 => 0.0..0.2f64,
        1 => -1.0..0.0f64,
        1 => Just(f64::NAN),
        1 => Just(jump),
    ]
}

/// One hostile message; `huge` and `jump` bound the magnitudes (values, clock jumps).
fn msg(huge: f64, jump: f64) -> impl Strategy<Value = Msg> {
    let boxes = prop::collection::vec(
        (
            [
                hostile_f64(huge),
                hostile_f64(huge),
                hostile_f64(huge),
                hostile_f64(huge),
            ],
            prop::option::of(prop::collection::vec(
                prop_oneof![3 => -1.0..1.0f32, 1 => Just(f32::NAN), 1 => Just(f32::INFINITY)],
                0..130,
            )),
        ),
        0..4,
    );
    prop_oneof![
        1 => (
            hostile_dt(jump),
            prop_oneof![3 => Just(std::f64::consts::TAU / 720.0), 1 => hostile_f64(huge)],
            prop_oneof![
                1 => Just(Vec::new()),
                3 => prop::collection::vec(hostile_f32(), 720),
                1 => prop::collection::vec(hostile_f32(), 0..50),
            ],
        )
            .prop_map(|(dt, angle_increment, ranges)| Msg::Scan { dt, angle_increment, ranges }),
        1 => (hostile_dt(jump), hostile_f64(huge), hostile_f64(huge), hostile_f64(huge), hostile_f64(huge))
            .prop_map(|(dt, x, y, theta, v)| Msg::Odom { dt, x, y, theta, v }),
        1 => (hostile_dt(jump), hostile_f64(huge), hostile_f64(huge))
            .prop_map(|(dt, yaw_rate, accel_x)| Msg::Imu { dt, yaw_rate, accel_x }),
        1 => (hostile_dt(jump), boxes).prop_map(|(dt, boxes)| Msg::Detections { dt, boxes }),
        1 => (hostile_f64(huge), hostile_f64(huge)).prop_map(|(u, v)| Msg::Tag { u, v }),
        1 => (hostile_f64(huge), hostile_f64(huge)).prop_map(|(x, y)| Msg::TagMap { x, y }),
        1 => (0u64..40).prop_map(Msg::TagPerson),
        2 => hostile_dt(jump).prop_map(|dt| Msg::Tick { dt }),
    ]
}

/// Feed `msgs` to a fresh stack: every tick must return a command within the limits, and a
/// last tick long after every input must stop the robot.
fn feed_hostile(msgs: Vec<Msg>) -> Result<(), TestCaseError> {
    let world = Scenario::builtin("follow-visible")
        .expect("built-in")
        .resolve_world()
        .expect("world");
    let start = Pose2::new(1.0, 0.0, 0.0);
    let mut stack = Stack::new(StackConfig::default(), world.grid, world.topo, start);
    let limits = VelocityLimits::default();
    // Each message carries its own clock offset from a running time (which can go back).
    let mut t = 0.0f64;
    let mut clock = |dt: f64| {
        let s = t + dt;
        if s.is_finite() {
            t = s;
        }
        Stamp(s)
    };
    for m in msgs {
        let input = match m {
            Msg::Scan {
                dt,
                angle_increment,
                ranges,
            } => Input::Scan(LaserScan {
                stamp: clock(dt),
                angle_min: -std::f64::consts::PI,
                angle_increment,
                range_min: 0.05,
                range_max: 12.0,
                ranges,
            }),
            Msg::Odom { dt, x, y, theta, v } => Input::Odometry(WheelOdometry {
                stamp: clock(dt),
                odom_from_base: Pose2::new(x, y, theta),
                v,
                omega: theta,
            }),
            Msg::Imu {
                dt,
                yaw_rate,
                accel_x,
            } => Input::Imu(ImuSample {
                stamp: clock(dt),
                yaw_rate,
                accel_x,
            }),
            Msg::Detections { dt, boxes } => Input::Detections(DetectionFrame {
                stamp: clock(dt),
                image_width: 1280,
                image_height: 720,
                detections: boxes
                    .into_iter()
                    .map(|(b, embedding)| Detection {
                        bbox: PixelBox::new(b[0], b[1], b[2], b[3]),
                        score: 0.9,
                        class_id: 0,
                        embedding,
                    })
                    .collect(),
            }),
            Msg::Tag { u, v } => Input::TagAtPixel { u, v },
            Msg::TagMap { x, y } => Input::TagAtMap { x, y },
            Msg::TagPerson(id) => Input::TagPerson(id),
            Msg::Tick { dt } => {
                let out = stack.tick(clock(dt));
                prop_assert!(limits.admits(out.command), "command {:?}", out.command);
                continue;
            }
        };
        let _ = stack.on_input(input);
    }
    // A final tick far in the future: every input is stale, so the robot stops.
    let out = stack.tick(clock(1e7));
    prop_assert!(limits.admits(out.command));
    prop_assert_eq!(out.command, Twist::STOP);
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    /// Magnitudes up to 1e300 and clock jumps of 1e6 s: boxes that overflow the image
    /// tracker's filter are dropped at the stack's input edge, and DeepSORT drops any track
    /// whose belief stops being finite (tagalong-localization/tests/hostile.rs covers AMCL
    /// and the odometry EKF).
    fn hostile_messages_never_panic(msgs in prop::collection::vec(msg(1e300, 1e6), 1..60)) {
        feed_hostile(msgs)?;
    }

    /// The same contract with magnitudes capped (values at 1e3, clock jumps at 100 s: still far
    /// beyond the robot's physics), so NaN, inf, empty scans, time going backwards and NaN
    /// boxes/embeddings stay covered while the bug above is open.
    #[test]
    fn hostile_messages_of_bounded_magnitude_never_panic(
        msgs in prop::collection::vec(msg(1e3, 100.0), 1..60)
    ) {
        feed_hostile(msgs)?;
    }
}
