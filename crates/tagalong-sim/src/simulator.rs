//! The fixed-step closed loop: robot, people, sensor scheduling and ground truth.

use crate::faults::FaultInjector;
use crate::message::SensorMessage;
use crate::message::SensorPayload;
use crate::observe::{target_observability, TargetObservability};
use crate::people::People;
use crate::robot::Robot;
use crate::scenario::{RobotStart, Route, Scenario, ScenarioError};
use crate::walls::{wall_clearance, WallField};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::sync::Arc;
use tagalong_core::{DistanceField, LaneId, NodeId, Point2, Pose2, Stamp, Twist};
use tagalong_maps::World;
use tagalong_sim_sensors::{
    CameraSim, ImuSim, LidarSim, PersonTruth, RobotTruth, SensorsConfig, WheelOdometer,
};

/// Searches for a crowd member's first spot before the crowd counts as not fitting
/// ([`People::find_spawn`] draws 120 lane points each).
const SPAWN_SEARCHES: usize = 20;

/// Contacts counted once per episode over the whole run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct CollisionCounters {
    /// Times the footprint ran into a wall.
    pub walls: u32,
    /// Times the footprint touched a person (centre distance < footprint + body radius):
    /// the sum of the two below.
    pub people: u32,
    /// Contacts that began with the robot driving towards the person: the component of its
    /// true velocity along the direction to the person's centre above
    /// [`TOWARDS_PERSON_SPEED_MPS`].
    #[serde(default)]
    pub people_robot_moving_towards: u32,
    /// The other contacts: a person walked into a robot that stood, turned on the spot or
    /// moved away (or past).
    #[serde(default)]
    pub people_walked_into_robot: u32,
}

/// Above this speed towards a person (m/s) a contact counts as the robot's: 0.05 m/s, well
/// above the base's noise at standstill and well below its cruising speed.
pub const TOWARDS_PERSON_SPEED_MPS: f64 = 0.05;

/// The world's true state after a step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TruthFrame {
    pub stamp: Stamp,
    pub robot: RobotTruth,
    /// Everyone, the target included; `people[i].id == i`.
    pub people: Vec<PersonTruth>,
    /// Id (and index) of the tagged person in `people`.
    pub target_id: u32,
    /// Whether the target could be seen (updated at `physics.observability_rate_hz`).
    pub target_view: TargetObservability,
    /// Cumulative contact counts.
    pub collisions: CollisionCounters,
    /// Smallest distance this step from the footprint to a wall or a person's body, m
    /// (negative while overlapping a person).
    pub min_clearance_m: f64,
}

impl TruthFrame {
    /// The tagged person.
    pub fn target(&self) -> Option<&PersonTruth> {
        self.people.get(self.target_id as usize)
    }
}

/// Independent RNG streams, so that adding a sensor or a person does not change the rest.
#[derive(Debug, Clone, Copy)]
#[repr(u64)]
enum Stream {
    Target = 1,
    Crowd = 2,
    Spawn = 3,
    Appearance = 4,
    Lidar = 5,
    Camera = 6,
    Odometry = 7,
    Imu = 8,
    Phases = 9,
}

fn stream(seed: u64, s: Stream) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(s as u64);
    rng
}

/// A periodic sensor: sample `k` is due at `phase + k / rate`.
#[derive(Debug, Clone, Copy)]
struct Schedule {
    phase: f64,
    period: f64,
    next: u64,
    last: f64,
}

impl Schedule {
    fn new(rate_hz: f64, rng: &mut impl Rng) -> Self {
        let period = 1.0 / rate_hz;
        Self {
            phase: rng.gen::<f64>() * period,
            period,
            next: 0,
            last: 0.0,
        }
    }

    /// Whether a sample is due by `now`; if so, advance past `now` and return the time since
    /// the previous sample.
    fn due(&mut self, now: f64) -> Option<f64> {
        let at = self.phase + self.next as f64 * self.period;
        if at > now + 1e-9 {
            return None;
        }
        while self.phase + self.next as f64 * self.period <= now + 1e-9 {
            self.next += 1;
        }
        let dt = now - self.last;
        self.last = now;
        Some(dt)
    }
}

/// The deterministic closed-loop simulator (paper §IV-A–C).
pub struct Simulator {
    world: World,
    field: WallField,
    dt: f64,
    steps: u64,
    duration_s: f64,
    robot: Robot,
    people: People,
    truth: TruthFrame,
    sensors: SensorsConfig,
    lidar: LidarSim,
    camera: CameraSim,
    odometer: WheelOdometer,
    imu: ImuSim,
    lidar_schedule: Schedule,
    camera_schedule: Schedule,
    odometry_schedule: Schedule,
    imu_schedule: Schedule,
    observe_schedule: Schedule,
    /// Messages captured but not yet delivered (their sensor's latency).
    pending: VecDeque<SensorMessage>,
    people_contact: Vec<bool>,
    respawn_radius_m: f64,
    respawn_min_m: f64,
    overtaker_share: f64,
    min_clearance_so_far: f64,
    rng_target: ChaCha8Rng,
    rng_crowd: ChaCha8Rng,
    rng_spawn: ChaCha8Rng,
    rng_lidar: ChaCha8Rng,
    rng_camera: ChaCha8Rng,
    rng_odometry: ChaCha8Rng,
    rng_imu: ChaCha8Rng,
    faults: FaultInjector,
}

fn invalid(s: &Scenario, field: &str, problem: String) -> ScenarioError {
    ScenarioError::Invalid {
        origin: s.name.clone(),
        field: field.to_string(),
        problem,
    }
}

fn node_id(s: &Scenario, world: &World, field: &str, name: &str) -> Result<NodeId, ScenarioError> {
    world.topo.node_by_name(name).ok_or_else(|| {
        invalid(
            s,
            field,
            format!("unknown node {name:?} in world {:?}", world.name),
        )
    })
}

fn lane_between(world: &World, from: NodeId, to: NodeId) -> Option<LaneId> {
    world
        .topo
        .outgoing(from)
        .iter()
        .copied()
        .find(|&l| world.topo.lanes[l].to == to)
}

/// The target's first lane and scripted nodes.
fn target_start(s: &Scenario, world: &World) -> Result<(LaneId, VecDeque<NodeId>), ScenarioError> {
    let topo = &world.topo;
    let t = &s.target;
    let script_names: &[String] = match &t.route {
        Route::Scripted { nodes } => nodes,
        Route::Random => &[],
    };
    let mut script = VecDeque::new();
    for (i, name) in script_names.iter().enumerate() {
        script.push_back(node_id(
            s,
            world,
            &format!("target.route.nodes[{i}]"),
            name,
        )?);
    }
    let lane = match &t.start_node {
        None => (0..topo.lanes.len())
            .max_by(|&a, &b| {
                topo.lane_length(a)
                    .total_cmp(&topo.lane_length(b))
                    .then(b.cmp(&a))
            })
            .ok_or_else(|| invalid(s, "world", format!("world {:?} has no lanes", world.name)))?,
        Some(name) => {
            let from = node_id(s, world, "target.start_node", name)?;
            let toward = match (&t.toward, script.front()) {
                (Some(n), _) => Some((node_id(s, world, "target.toward", n)?, "target.toward")),
                (None, Some(&n)) => Some((n, "target.route.nodes[0]")),
                (None, None) => None,
            };
            match toward {
                Some((to, field)) => lane_between(world, from, to).ok_or_else(|| {
                    invalid(
                        s,
                        field,
                        format!("no lane from {name:?} to {:?}", topo.nodes[to].name),
                    )
                })?,
                None => *topo.outgoing(from).first().ok_or_else(|| {
                    invalid(
                        s,
                        "target.start_node",
                        format!("node {name:?} has no outgoing lane"),
                    )
                })?,
            }
        }
    };
    // Every scripted hop must be a lane.
    let mut at = topo.lanes[lane].to;
    for (i, &n) in script.iter().enumerate() {
        if n == at && i == 0 {
            continue;
        }
        if lane_between(world, at, n).is_none() {
            return Err(invalid(
                s,
                &format!("target.route.nodes[{i}]"),
                format!(
                    "no lane from {:?} to {:?}",
                    topo.nodes[at].name, topo.nodes[n].name
                ),
            ));
        }
        at = n;
    }
    Ok((lane, script))
}

impl Simulator {
    /// Set up a run of `scenario` in `world` (normally `scenario.resolve_world()`), every
    /// random choice drawn from `seed`.
    pub fn new(scenario: &Scenario, world: World, seed: u64) -> Result<Simulator, ScenarioError> {
        Self::build(scenario, world, seed, None)
    }

    /// [`Simulator::new`] with the world grid's distance field already built
    /// (`world.grid.distance_field()`, e.g. by a harness that hands the same field to the
    /// robot's stack). A field that does not [fit](DistanceField::fits) the grid is not used;
    /// the simulator builds its own.
    pub fn with_distance_field(
        scenario: &Scenario,
        world: World,
        seed: u64,
        field: Arc<DistanceField>,
    ) -> Result<Simulator, ScenarioError> {
        Self::build(scenario, world, seed, Some(field))
    }

    fn build(
        scenario: &Scenario,
        world: World,
        seed: u64,
        field: Option<Arc<DistanceField>>,
    ) -> Result<Simulator, ScenarioError> {
        scenario.validate(&scenario.name)?;
        let s = scenario;
        let topo = &world.topo;
        let field = field.unwrap_or_else(|| Arc::new(world.grid.distance_field()));
        let field = WallField::new(&world.grid, field);
        let mut rng_target = stream(seed, Stream::Target);
        let rng_crowd = stream(seed, Stream::Crowd);
        let mut rng_spawn = stream(seed, Stream::Spawn);
        let mut rng_appearance = stream(seed, Stream::Appearance);
        let mut rng_phases = stream(seed, Stream::Phases);
        let mut rng_odometry = stream(seed, Stream::Odometry);
        let mut rng_imu = stream(seed, Stream::Imu);

        // The target on its first lane; the robot behind it.
        let (lane, script) = target_start(s, &world)?;
        let len = topo.lane_length(lane);
        let s0 = s.target.start_offset_m.min(len - 0.5).max(0.0);
        let dir = topo.lane_direction(lane);
        let target_position = topo.lane_line(lane).0 + dir * s0;
        let robot_pose = match &s.robot.start {
            RobotStart::BehindTarget { distance_m } => {
                let p = topo.lane_centerline(lane).0 + dir * (s0 - distance_m);
                Pose2::from_parts(p, dir.angle())
            }
            RobotStart::Pose { x, y, theta } => Pose2::new(*x, *y, *theta),
            RobotStart::Node { node, heading_rad } => {
                let n = node_id(s, &world, "robot.start.node", node)?;
                Pose2::from_parts(topo.nodes[n].position, *heading_rad)
            }
        };
        let footprint = s.robot.footprint_radius_m;
        let clearance = wall_clearance(&world.grid, robot_pose.translation(), footprint + 0.1);
        if clearance < footprint {
            return Err(invalid(
                s,
                "robot.start",
                format!(
                    "footprint at ({:.2}, {:.2}) overlaps a wall in world {:?}",
                    robot_pose.x, robot_pose.y, world.name
                ),
            ));
        }
        if field.distance(target_position) < 0.5 * s.target.radius_m {
            return Err(invalid(
                s,
                "target.start_offset_m",
                format!(
                    "the target would start in a wall at ({:.2}, {:.2})",
                    target_position.x, target_position.y
                ),
            ));
        }
        let spawn_lanes = s
            .crowd
            .spawn_lanes
            .iter()
            .enumerate()
            .map(|(i, [a, b])| {
                let field = format!("crowd.spawn_lanes[{i}]");
                let from = node_id(s, &world, &field, a)?;
                let to = node_id(s, &world, &field, b)?;
                lane_between(&world, from, to)
                    .ok_or_else(|| invalid(s, &field, format!("no lane from {a:?} to {b:?}")))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let spawn_lanes = if spawn_lanes.is_empty() {
            (0..topo.lanes.len()).collect()
        } else {
            spawn_lanes
        };

        // One distance transform of the world serves the walls, the camera and the LiDAR.
        let df = field.distance_field();
        let camera = CameraSim::with_distance_field(s.sensors.camera.clone(), &world.grid, df);
        let lidar = LidarSim::with_distance_field(s.sensors.lidar.clone(), &world.grid, df);
        let appearance = camera.appearance().clone();
        let mut people = People::new(topo, &s.target, &s.crowd, &s.physics, spawn_lanes);

        let target_look = appearance.sample_identity(&mut rng_appearance);
        let speed = people.add(topo, lane, script, true, &mut rng_target);
        let mut truth_people = vec![PersonTruth {
            id: 0,
            position: target_position,
            velocity: dir * speed,
            radius: s.target.radius_m,
            height: s.target.height_m,
            appearance: target_look.clone(),
            is_target: true,
            entries: 0,
        }];
        for i in 1..=s.crowd.count {
            let look = if i <= s.crowd.lookalikes {
                appearance.sample_lookalike(&target_look, &mut rng_appearance)
            } else {
                appearance.sample_identity(&mut rng_appearance)
            };
            let [r0, r1] = s.crowd.radius_m;
            let [h0, h1] = s.crowd.height_m;
            truth_people.push(PersonTruth {
                id: i as u32,
                position: Point2::ZERO,
                velocity: Point2::ZERO,
                radius: r0 + (r1 - r0) * rng_spawn.gen::<f64>(),
                height: h0 + (h1 - h0) * rng_spawn.gen::<f64>(),
                appearance: look,
                is_target: false,
                entries: 0,
            });
            let keep_clear = robot_pose.translation();
            // Each search draws lane points over the whole building and keeps one in reach
            // of the robot: in a large building a search can miss by chance, so a few more
            // are made before the crowd counts as not fitting (a case that found its spot in
            // the first search draws exactly as before).
            let placement = (0..SPAWN_SEARCHES)
                .find_map(|_| {
                    people.find_spawn(
                        topo,
                        &world.grid,
                        &field,
                        &truth_people,
                        i,
                        keep_clear,
                        footprint + 1.5,
                        s.crowd.respawn_radius_m,
                        false,
                        &mut rng_spawn,
                    )
                })
                .ok_or_else(|| {
                    invalid(
                        s,
                        "crowd.count",
                        format!("no room to place person {i} in world {:?}", world.name),
                    )
                })?;
            let cruise = people.add(topo, placement.lane, VecDeque::new(), false, &mut rng_spawn);
            truth_people[i].position = placement.position;
            truth_people[i].velocity = topo.lane_direction(placement.lane) * cruise;
        }

        let robot = Robot::new(robot_pose, s.robot.limits, footprint, &world.grid);
        let robot_truth = RobotTruth {
            map_from_base: robot.pose,
            twist: robot.twist,
        };
        let odometer = WheelOdometer::new(s.sensors.odometry.clone(), &mut rng_odometry);
        let imu = ImuSim::new(s.sensors.imu.clone(), &mut rng_imu);
        let target_view = target_observability(
            &s.sensors.camera,
            &s.sensors.lidar,
            &world.grid,
            &robot_truth,
            &truth_people,
            0,
        );
        let n = truth_people.len();
        let mut sim = Simulator {
            field,
            dt: s.physics.dt_s,
            steps: 0,
            duration_s: s.duration_s,
            robot,
            people,
            truth: TruthFrame {
                stamp: Stamp::from_secs(0.0),
                robot: robot_truth,
                people: truth_people,
                target_id: 0,
                target_view,
                collisions: CollisionCounters::default(),
                min_clearance_m: f64::INFINITY,
            },
            sensors: s.sensors.clone(),
            lidar,
            camera,
            odometer,
            imu,
            lidar_schedule: Schedule::new(s.sensors.lidar.rate_hz, &mut rng_phases),
            camera_schedule: Schedule::new(s.sensors.camera.rate_hz, &mut rng_phases),
            odometry_schedule: Schedule::new(s.sensors.odometry.rate_hz, &mut rng_phases),
            imu_schedule: Schedule::new(s.sensors.imu.rate_hz, &mut rng_phases),
            observe_schedule: Schedule {
                phase: 0.0,
                period: 1.0 / s.physics.observability_rate_hz,
                next: 1,
                last: 0.0,
            },
            pending: VecDeque::new(),
            people_contact: vec![false; n],
            respawn_radius_m: s.crowd.respawn_radius_m,
            respawn_min_m: s.crowd.respawn_min_m,
            overtaker_share: s.crowd.overtaker_share,
            min_clearance_so_far: f64::INFINITY,
            rng_target,
            rng_crowd,
            rng_spawn,
            rng_lidar: stream(seed, Stream::Lidar),
            rng_camera: stream(seed, Stream::Camera),
            rng_odometry,
            rng_imu,
            faults: FaultInjector::new(s.faults.clone()),
            world,
        };
        sim.update_contacts();
        Ok(sim)
    }

    /// The fixed step, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Simulated time of the current state.
    pub fn now(&self) -> Stamp {
        self.truth.stamp
    }

    /// Whether the scenario's duration has elapsed.
    pub fn is_done(&self) -> bool {
        self.truth.stamp.secs() >= self.duration_s - 1e-9
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    /// The true state after the latest step.
    pub fn truth(&self) -> &TruthFrame {
        &self.truth
    }

    /// Smallest footprint clearance (walls and people) seen so far in the run, m.
    pub fn min_clearance_so_far(&self) -> f64 {
        self.min_clearance_so_far
    }

    /// The sensor settings the run uses (true noise, true calibration).
    pub fn sensors_config(&self) -> &SensorsConfig {
        &self.sensors
    }

    /// Advance one fixed step applying `cmd` (clamped to limits + acceleration); returns the
    /// sensor messages that become available to the stack during this step, in delivery order.
    pub fn step(&mut self, cmd: Twist) -> Vec<SensorMessage> {
        let dt = self.dt;
        let now_before = self.truth.stamp.secs();
        // 1. The robot moves (walls are solid).
        self.robot.step(cmd, dt, &self.world.grid, &self.field);
        // 2. People walk (social force), giving way to the robot.
        self.people.step(
            now_before,
            dt,
            &self.world.topo,
            &self.world.grid,
            &self.field,
            self.robot.position(),
            self.robot.velocity_in_map(),
            self.robot.radius,
            &mut self.truth.people,
            &mut self.rng_target,
            &mut self.rng_crowd,
        );
        // 3. Anyone who strayed too far comes back out of the robot's sight.
        for i in self
            .people
            .strays(&self.truth.people, self.robot.position())
        {
            let behind = self.rng_spawn.gen::<f64>() < self.overtaker_share;
            let placement = if behind {
                self.people.find_spawn_behind(
                    &self.world.topo,
                    &self.field,
                    &self.truth.people,
                    i,
                    self.robot.pose,
                    &mut self.rng_spawn,
                )
            } else {
                None
            };
            let placement = placement.or_else(|| {
                self.people.find_spawn(
                    &self.world.topo,
                    &self.world.grid,
                    &self.field,
                    &self.truth.people,
                    i,
                    self.robot.position(),
                    self.respawn_min_m,
                    self.respawn_radius_m,
                    true,
                    &mut self.rng_spawn,
                )
            });
            if let Some(p) = placement {
                self.people.respawn(
                    &self.world.topo,
                    &mut self.truth.people[i],
                    i,
                    p,
                    &mut self.rng_spawn,
                );
            }
        }
        // 4. The clock and the truth frame.
        self.steps += 1;
        let now = self.steps as f64 * dt;
        self.truth.stamp = Stamp::from_secs(now);
        self.truth.robot = RobotTruth {
            map_from_base: self.robot.pose,
            twist: self.robot.twist,
        };
        self.truth.collisions.walls = self.robot.wall_collisions;
        self.update_contacts();
        if self.observe_schedule.due(now).is_some() {
            self.truth.target_view = target_observability(
                &self.sensors.camera,
                &self.sensors.lidar,
                &self.world.grid,
                &self.truth.robot,
                &self.truth.people,
                self.truth.target_id as usize,
            );
        }
        // 5. Sensors due now; camera frames wait out their latency.
        self.sample_sensors(now)
    }

    fn update_contacts(&mut self) {
        let robot = self.robot.position();
        let mut clearance = self.robot.wall_clearance_m;
        for (i, p) in self.truth.people.iter().enumerate() {
            let gap = p.position.distance(robot) - self.robot.radius - p.radius;
            clearance = clearance.min(gap);
            let touching = gap < 0.0;
            if touching && !self.people_contact[i] {
                self.truth.collisions.people += 1;
                let theta = self.robot.pose.theta;
                let to_person = p.position - robot;
                let d = to_person.norm();
                let towards = if d > 1e-9 {
                    self.robot.twist.v * (theta.cos() * to_person.x + theta.sin() * to_person.y) / d
                } else {
                    self.robot.twist.v.abs()
                };
                if towards > TOWARDS_PERSON_SPEED_MPS {
                    self.truth.collisions.people_robot_moving_towards += 1;
                } else {
                    self.truth.collisions.people_walked_into_robot += 1;
                }
            }
            self.people_contact[i] = touching;
        }
        self.truth.min_clearance_m = clearance;
        self.min_clearance_so_far = self.min_clearance_so_far.min(clearance);
    }

    /// A message captured at `now` s as the (possibly faulty) sensor delivers it.
    fn deliver(
        &mut self,
        now: f64,
        deliver_at: Stamp,
        payload: SensorPayload,
    ) -> Option<SensorMessage> {
        self.faults
            .apply(now, payload)
            .map(|(payload, faulty)| SensorMessage {
                deliver_at,
                payload,
                faulty,
            })
    }

    fn sample_sensors(&mut self, now: f64) -> Vec<SensorMessage> {
        let stamp = Stamp::from_secs(now);
        let mut out = Vec::new();
        if let Some(dt) = self.odometry_schedule.due(now) {
            let m = self
                .odometer
                .measure(stamp, &self.truth.robot, dt, &mut self.rng_odometry);
            let latency = self.sensors.odometry.latency_s;
            let m = self.deliver(now, stamp.offset(latency), SensorPayload::Odometry(m));
            self.hold_or_send(latency, m, &mut out);
        }
        if let Some(dt) = self.imu_schedule.due(now) {
            let m = self
                .imu
                .measure(stamp, &self.truth.robot, dt, &mut self.rng_imu);
            let latency = self.sensors.imu.latency_s;
            let m = self.deliver(now, stamp.offset(latency), SensorPayload::Imu(m));
            self.hold_or_send(latency, m, &mut out);
        }
        if self.lidar_schedule.due(now).is_some() {
            let (scan, _) = self.lidar.scan(
                stamp,
                &self.truth.robot,
                &self.truth.people,
                &mut self.rng_lidar,
            );
            out.extend(self.deliver(now, stamp, SensorPayload::Scan(scan)));
        }
        if self.camera_schedule.due(now).is_some() {
            let (frame, truth) = self.camera.capture(
                stamp,
                &self.truth.robot,
                &self.truth.people,
                &mut self.rng_camera,
            );
            let deliver_at = stamp.offset(self.sensors.camera.latency_s);
            let frame = self.deliver(now, deliver_at, SensorPayload::Detections(frame, truth));
            self.pending.extend(frame);
        }
        // Held messages due now, in the order they were captured (each sensor's own in
        // order; a slower driver's reach the stack after a faster one's later ones).
        if self
            .pending
            .iter()
            .any(|m| m.deliver_at.secs() <= now + 1e-9)
        {
            let (due, held): (Vec<_>, Vec<_>) = std::mem::take(&mut self.pending)
                .into_iter()
                .partition(|m| m.deliver_at.secs() <= now + 1e-9);
            self.pending = held.into();
            out.extend(due);
        }
        out.sort_by(|a, b| a.deliver_at.secs().total_cmp(&b.deliver_at.secs()));
        out
    }

    /// A message with no latency goes out now; one with latency waits in `pending`.
    fn hold_or_send(
        &mut self,
        latency_s: f64,
        m: Option<SensorMessage>,
        out: &mut Vec<SensorMessage>,
    ) {
        if latency_s > 0.0 {
            self.pending.extend(m);
        } else {
            out.extend(m);
        }
    }
}
