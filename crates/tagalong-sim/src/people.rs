//! Pedestrians, the target among them (paper §IV-C): each walks the walking line of its
//! topological lane (offset to the walking side), picks a lane at every node, and moves under
//! a social force (Helbing & Molnár 1995). Behaviour events (stops, bursts, turn-backs,
//! weaving, abrupt turns) are Poisson processes drawn from the person's own RNG stream.

use crate::scenario::{CrowdSpec, ErraticSpec, PhysicsConfig, TargetSpec};
use crate::walls::WallField;
use rand::Rng;
use rand_distr::{Distribution, Normal};
use std::collections::VecDeque;
use tagalong_core::{LaneId, NodeId, OccupancyGrid, Point2, TopoMap};
use tagalong_sim_sensors::PersonTruth;

/// A respawn farther than this from where the person was makes them a new entry
/// ([`PersonTruth::entries`]): no one walks it in a simulator step, and no tracker follows it, m.
const NEW_ENTRY_JUMP_M: f64 = 1.0;

/// Behaviour rates for one kind of person (all per second, durations in s).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Behaviour {
    cruise_mean: f64,
    cruise_std: f64,
    cruise_min: f64,
    cruise_max: f64,
    stop_rate: f64,
    stop_duration: f64,
    turn_back_rate: f64,
    /// `None`: a turn-back is permanent; `Some(d)`: walk back for `d` s, then resume.
    turn_back_duration: Option<f64>,
    burst_rate: f64,
    burst_speed: f64,
    burst_duration: f64,
    weave_prob: f64,
    weave_amplitude: f64,
    weave_period: f64,
    abrupt_prob: f64,
    corner_burst_prob: f64,
}

impl Behaviour {
    pub(crate) fn target(spec: &TargetSpec) -> Self {
        let e: &ErraticSpec = &spec.erratic;
        Self {
            cruise_mean: spec.pace_mps,
            cruise_std: spec.pace_std_mps,
            cruise_min: 0.5 * spec.pace_mps,
            cruise_max: 1.5 * spec.pace_mps,
            stop_rate: e.stop_rate_per_min / 60.0,
            stop_duration: e.stop_duration_s,
            turn_back_rate: e.turn_back_rate_per_min / 60.0,
            turn_back_duration: Some(e.turn_back_duration_s),
            burst_rate: e.burst_rate_per_min / 60.0,
            burst_speed: e.burst_speed_mps,
            burst_duration: e.burst_duration_s,
            weave_prob: e.lateral_weave_prob,
            weave_amplitude: e.weave_amplitude_m,
            weave_period: e.weave_period_s,
            abrupt_prob: e.abrupt_turn_prob,
            corner_burst_prob: e.corner_burst_prob,
        }
    }

    pub(crate) fn crowd(spec: &CrowdSpec) -> Self {
        Self {
            cruise_mean: spec.speed_mean_mps,
            cruise_std: spec.speed_std_mps,
            cruise_min: 0.3,
            cruise_max: 2.0,
            stop_rate: spec.stop_rate_per_min / 60.0,
            stop_duration: spec.stop_duration_s,
            turn_back_rate: spec.turn_back_rate_per_min / 60.0,
            turn_back_duration: None,
            burst_rate: 0.0,
            burst_speed: 0.0,
            burst_duration: 0.0,
            weave_prob: 0.0,
            weave_amplitude: 0.0,
            weave_period: 1.0,
            abrupt_prob: 0.0,
            corner_burst_prob: 0.0,
        }
    }

    fn sample_cruise(&self, rng: &mut impl Rng) -> f64 {
        let n = Normal::new(0.0, 1.0).map_or(0.0, |n| n.sample(rng));
        (self.cruise_mean + self.cruise_std * n).clamp(self.cruise_min, self.cruise_max)
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Mode {
    Walk,
    Stop { until: f64 },
    Burst { until: f64 },
}

#[derive(Debug, Clone)]
pub(crate) struct Agent {
    lane: LaneId,
    next_lane: LaneId,
    cruise: f64,
    mode: Mode,
    /// When a temporary turn-back ends, s.
    turn_back_until: Option<f64>,
    /// (amplitude m, period s, phase rad) while weaving along the current lane.
    weave: Option<(f64, f64, f64)>,
    /// Walk into the coming corner instead of cutting it.
    abrupt: bool,
    /// Scripted nodes still to visit after the current lane's end.
    script: VecDeque<NodeId>,
    /// Someone slower is just ahead on the walking line: pass them on the far side.
    overtaking: bool,
    /// Cutting in between the robot and the target: match the target's pace until then, s.
    cut_in_until: Option<f64>,
    /// The target's speed along this person's lane while cutting in, m/s.
    cut_in_speed: f64,
    /// Already decided about cutting in on this pass of the robot.
    cut_in_decided: bool,
    is_target: bool,
}

/// Where a person is put on the map.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Placement {
    pub lane: LaneId,
    pub position: Point2,
}

/// All pedestrians' behaviour state; positions and velocities live in the `PersonTruth`s.
#[derive(Debug, Clone)]
pub(crate) struct People {
    agents: Vec<Agent>,
    reverse: Vec<Option<LaneId>>,
    spawn_lanes: Vec<LaneId>,
    spawn_cumulative: Vec<f64>,
    target_behaviour: Behaviour,
    crowd_behaviour: Behaviour,
    physics: PhysicsConfig,
    crowd: CrowdSpec,
    forces: Vec<Point2>,
}

/// The reverse lane (to → from) of every lane, if the map has one.
fn reverse_lanes(topo: &TopoMap) -> Vec<Option<LaneId>> {
    (0..topo.lanes.len())
        .map(|l| {
            let (from, to) = (topo.lanes[l].from, topo.lanes[l].to);
            topo.outgoing(to)
                .iter()
                .copied()
                .find(|&r| topo.lanes[r].to == from)
        })
        .collect()
}

/// Distance along the walking line and lateral offset from it of `p` on `lane`.
fn lane_coords(topo: &TopoMap, lane: LaneId, p: Point2) -> (f64, f64) {
    let (a, _) = topo.lane_line(lane);
    let d = topo.lane_direction(lane);
    let q = p - a;
    (q.dot(d), q.dot(d.perp_left()))
}

impl People {
    pub(crate) fn new(
        topo: &TopoMap,
        target: &TargetSpec,
        crowd: &CrowdSpec,
        physics: &PhysicsConfig,
        spawn_lanes: Vec<LaneId>,
    ) -> Self {
        let mut total = 0.0;
        let spawn_cumulative = spawn_lanes
            .iter()
            .map(|&l| {
                total += topo.lane_length(l);
                total
            })
            .collect();
        Self {
            agents: Vec::new(),
            reverse: reverse_lanes(topo),
            spawn_lanes,
            spawn_cumulative,
            target_behaviour: Behaviour::target(target),
            crowd_behaviour: Behaviour::crowd(crowd),
            physics: physics.clone(),
            crowd: crowd.clone(),
            forces: Vec::new(),
        }
    }

    fn behaviour(&self, is_target: bool) -> &Behaviour {
        if is_target {
            &self.target_behaviour
        } else {
            &self.crowd_behaviour
        }
    }

    /// Add a person on `lane`; returns its initial speed (m/s) along the lane.
    pub(crate) fn add(
        &mut self,
        topo: &TopoMap,
        lane: LaneId,
        script: VecDeque<NodeId>,
        is_target: bool,
        rng: &mut impl Rng,
    ) -> f64 {
        let cruise = self.behaviour(is_target).sample_cruise(rng);
        let mut agent = Agent {
            lane,
            next_lane: lane,
            cruise,
            mode: Mode::Walk,
            turn_back_until: None,
            weave: None,
            abrupt: false,
            script,
            overtaking: false,
            cut_in_until: None,
            cut_in_speed: 0.0,
            cut_in_decided: false,
            is_target,
        };
        self.enter_lane(topo, &mut agent, lane, rng);
        self.agents.push(agent);
        self.forces.push(Point2::ZERO);
        cruise
    }

    /// Put `agent` on `lane`: consume the script, choose the next lane, redraw the lane's
    /// pace and manoeuvres.
    fn enter_lane(&self, topo: &TopoMap, agent: &mut Agent, lane: LaneId, rng: &mut impl Rng) {
        agent.lane = lane;
        let to = topo.lanes[lane].to;
        if agent.script.front() == Some(&to) {
            agent.script.pop_front();
        }
        agent.next_lane = self.choose_next(topo, lane, agent.script.front().copied(), rng);
        let b = self.behaviour(agent.is_target);
        agent.cruise = b.sample_cruise(rng);
        agent.weave = (rng.gen::<f64>() < b.weave_prob).then(|| {
            (
                b.weave_amplitude,
                b.weave_period,
                rng.gen::<f64>() * std::f64::consts::TAU,
            )
        });
        agent.abrupt = rng.gen::<f64>() < b.abrupt_prob;
    }

    /// The lane to take at the end of `lane`: toward the scripted node if a lane leads there,
    /// else a random outgoing lane other than the U-turn (unless it is a dead end).
    fn choose_next(
        &self,
        topo: &TopoMap,
        lane: LaneId,
        scripted: Option<NodeId>,
        rng: &mut impl Rng,
    ) -> LaneId {
        let to = topo.lanes[lane].to;
        let out = topo.outgoing(to);
        if let Some(goal) = scripted {
            if let Some(&l) = out.iter().find(|&&l| topo.lanes[l].to == goal) {
                return l;
            }
        }
        let back = self.reverse[lane];
        let choices: Vec<LaneId> = out.iter().copied().filter(|&l| Some(l) != back).collect();
        if choices.is_empty() {
            return back.or_else(|| out.first().copied()).unwrap_or(lane);
        }
        choices[rng.gen_range(0..choices.len())]
    }

    /// Random point on a spawn lane's walking line.
    pub(crate) fn random_lane_point(
        &self,
        topo: &TopoMap,
        rng: &mut impl Rng,
    ) -> Option<Placement> {
        let total = *self.spawn_cumulative.last()?;
        let u = rng.gen::<f64>() * total;
        let k = self
            .spawn_cumulative
            .partition_point(|&c| c < u)
            .min(self.spawn_lanes.len() - 1);
        let lane = self.spawn_lanes[k];
        let (a, b) = topo.lane_line(lane);
        let t = rng.gen::<f64>();
        Some(Placement {
            lane,
            position: a.lerp(b, t),
        })
    }

    /// Find a free spot for a crowd member `index` in [min_m, max_m] of `center`, at least
    /// 1 m from everyone else and (for the first tries, if `hidden`) out of `center`'s sight.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn find_spawn(
        &self,
        topo: &TopoMap,
        grid: &OccupancyGrid,
        field: &WallField,
        people: &[PersonTruth],
        index: usize,
        center: Point2,
        min_m: f64,
        max_m: f64,
        hidden: bool,
        rng: &mut impl Rng,
    ) -> Option<Placement> {
        const TRIES: usize = 120;
        for attempt in 0..TRIES {
            let p = self.random_lane_point(topo, rng)?;
            let d = p.position.distance(center);
            if d < min_m || d > max_m {
                continue;
            }
            if hidden && attempt < TRIES / 2 && grid.line_of_sight(center, p.position) {
                continue;
            }
            let r = people.get(index).map_or(0.25, |q| q.radius);
            if field.distance(p.position) < r + 0.05 {
                continue;
            }
            let crowded = people
                .iter()
                .enumerate()
                .any(|(j, q)| j != index && q.position.distance(p.position) < 1.0);
            if crowded {
                continue;
            }
            return Some(p);
        }
        None
    }

    /// A spot on the lane the robot drives along (or the lane before it), between 8 m and
    /// the respawn radius behind the robot, free and 1 m from everyone.
    pub(crate) fn find_spawn_behind(
        &self,
        topo: &TopoMap,
        field: &WallField,
        people: &[PersonTruth],
        index: usize,
        robot: tagalong_core::Pose2,
        rng: &mut impl Rng,
    ) -> Option<Placement> {
        let here = robot.translation();
        let (lane, _, t) = topo.nearest_lane(here, robot.theta, 0.6)?;
        let max_m = self.crowd.respawn_radius_m;
        let min_m = 8.0f64.min(0.8 * max_m);
        for _ in 0..20 {
            let back = min_m + (max_m - min_m) * rng.gen::<f64>();
            let s = t * topo.lane_length(lane) - back;
            let (lane, s) = if s >= 0.0 {
                (lane, s)
            } else {
                let from = topo.lanes[lane].from;
                let before: Vec<LaneId> = (0..topo.lanes.len())
                    .filter(|&l| topo.lanes[l].to == from && Some(l) != self.reverse[lane])
                    .collect();
                if before.is_empty() {
                    continue;
                }
                let prev = before[rng.gen_range(0..before.len())];
                (prev, topo.lane_length(prev) + s)
            };
            if s < 0.0 {
                continue;
            }
            let (a, _) = topo.lane_line(lane);
            let position = a + topo.lane_direction(lane) * s;
            let r = people.get(index).map_or(0.25, |q| q.radius);
            let crowded = people
                .iter()
                .enumerate()
                .any(|(j, q)| j != index && q.position.distance(position) < 1.0);
            if field.distance(position) >= r + 0.05 && !crowded && position.distance(here) <= max_m
            {
                return Some(Placement { lane, position });
            }
        }
        None
    }

    /// Move crowd member `index` to `placement`, walking at its new pace.
    pub(crate) fn respawn(
        &mut self,
        topo: &TopoMap,
        person: &mut PersonTruth,
        index: usize,
        placement: Placement,
        rng: &mut impl Rng,
    ) {
        let mut agent = self.agents[index].clone();
        agent.mode = Mode::Walk;
        agent.turn_back_until = None;
        self.enter_lane(topo, &mut agent, placement.lane, rng);
        // Placed elsewhere: a new person to any tracker. A placement next to where they were
        // (a stray beyond the radius put back nearby, out of sight) continues their path.
        if person.position.distance(placement.position) > NEW_ENTRY_JUMP_M {
            person.entries += 1;
        }
        person.position = placement.position;
        person.velocity = topo.lane_direction(placement.lane) * agent.cruise;
        self.agents[index] = agent;
    }

    /// Crowd members farther than the respawn radius from `robot` (indices, ascending).
    pub(crate) fn strays(&self, people: &[PersonTruth], robot: Point2) -> Vec<usize> {
        let r = self.crowd.respawn_radius_m;
        (0..self.agents.len())
            .filter(|&i| !self.agents[i].is_target && people[i].position.distance(robot) > r)
            .collect()
    }

    /// One social-force step of every person (synchronous: forces from the positions at the
    /// start of the step). `robot_position`/`robot_velocity`/`robot_radius` make people give
    /// way to the robot.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn step(
        &mut self,
        now: f64,
        dt: f64,
        topo: &TopoMap,
        grid: &OccupancyGrid,
        field: &WallField,
        robot_position: Point2,
        robot_velocity: Point2,
        robot_radius: f64,
        people: &mut [PersonTruth],
        target_rng: &mut impl Rng,
        crowd_rng: &mut impl Rng,
    ) {
        let n = self.agents.len().min(people.len());
        self.mark_overtakers(topo, robot_position, robot_radius, people);
        self.mark_cut_ins(now, topo, robot_position, people, crowd_rng);
        let mut desired = Vec::with_capacity(n);
        let mut agents = std::mem::take(&mut self.agents);
        for (agent, person) in agents.iter_mut().zip(people.iter()) {
            let v0 = if agent.is_target {
                self.behave(now, dt, topo, agent, person.position, target_rng)
            } else {
                self.behave(now, dt, topo, agent, person.position, crowd_rng)
            };
            desired.push(v0);
        }
        self.agents = agents;
        let p = &self.physics;
        let reach2 = p.interaction_radius_m * p.interaction_radius_m;
        for i in 0..n {
            let me = &people[i];
            let heading = desired[i].normalized().or_else(|| me.velocity.normalized());
            let mut f = (desired[i] - me.velocity) * (1.0 / p.relaxation_time_s);
            // Other people: exponential repulsion, weaker behind (anisotropy), plus contact.
            for (j, other) in people.iter().enumerate().take(n) {
                if j == i {
                    continue;
                }
                let diff = me.position - other.position;
                let d2 = diff.norm_squared();
                if d2 > reach2 || d2 < 1e-18 {
                    continue;
                }
                // sqrt, not hypot: this is the hot pair loop and values are small.
                let d = d2.sqrt();
                let nij = diff * (1.0 / d);
                let r = me.radius + other.radius;
                let w = heading.map_or(1.0, |e| {
                    let cos_phi = -nij.dot(e);
                    p.anisotropy + (1.0 - p.anisotropy) * 0.5 * (1.0 + cos_phi)
                });
                let mut mag = p.person_repulsion_mps2 * ((r - d) / p.person_range_m).exp() * w;
                if d < r {
                    mag += p.contact_stiffness * (r - d);
                }
                f = f + nij * mag;
            }
            // The robot: people step aside for it.
            let diff = me.position - robot_position;
            let d = diff.norm_squared().sqrt();
            if d > 1e-9 && d < p.interaction_radius_m {
                let r = me.radius + robot_radius;
                let n = diff * (1.0 / d);
                let w = heading.map_or(1.0, |e| {
                    p.anisotropy + (1.0 - p.anisotropy) * 0.5 * (1.0 - n.dot(e))
                });
                let mut mag = p.robot_repulsion_mps2 * ((r - d) / p.robot_range_m).exp() * w;
                if d < r {
                    mag += p.contact_stiffness * (r - d);
                }
                f = f + diff * (mag / d);
                // Someone held up (below HELD_UP_PACE of their intended pace) foresees the
                // meeting by where they mean to go, not by how they move now: stopped face
                // to face, their own velocity is nought and would foresee nothing.
                let intent = if me.velocity.norm() < HELD_UP_PACE * desired[i].norm() {
                    desired[i]
                } else {
                    me.velocity
                };
                // A side has room when a body can stand there, beside the robot's footprint,
                // clear of the walls.
                let room = |offset: Point2| field.distance(robot_position + offset) >= me.radius;
                f = f + give_way(p, diff, intent - robot_velocity, r, heading, room);
            }
            // Walls: along the distance field's gradient.
            let dw = field.distance(me.position);
            if dw < 1.5 {
                let away = field.away_from_walls(me.position);
                f = f + away * (p.wall_repulsion_mps2 * ((me.radius - dw) / p.wall_range_m).exp());
            }
            self.forces[i] = if f.is_finite() { f } else { Point2::ZERO };
        }
        for i in 0..n {
            let vmax = 1.3 * desired[i].norm().max(self.agents[i].cruise) + 0.2;
            let person = &mut people[i];
            let mut v = person.velocity + self.forces[i] * dt;
            let speed = v.norm();
            if speed > vmax {
                v = v * (vmax / speed);
            }
            let old = person.position;
            let mut x = old + v * dt;
            // Keep the body out of the walls: push back along the gradient and drop the
            // velocity component into the wall.
            let dw = field.distance(x);
            if dw < person.radius {
                let away = field.away_from_walls(x);
                x = x + away * (person.radius - dw);
                let into = v.dot(away);
                if into < 0.0 {
                    v = v - away * into;
                }
            }
            if !(x.is_finite() && v.is_finite() && grid.is_free(x)) {
                x = old;
                v = Point2::ZERO;
            }
            person.position = x;
            person.velocity = v;
        }
    }

    /// Flag people who walk up behind someone slower (or the robot) on their walking line, so
    /// they pass on the far side instead of queueing: a pure social force locks in-line
    /// walkers behind each other.
    fn mark_overtakers(
        &mut self,
        topo: &TopoMap,
        robot_position: Point2,
        robot_radius: f64,
        people: &[PersonTruth],
    ) {
        const LOOK_M: f64 = 2.0;
        for i in 0..self.agents.len().min(people.len()) {
            let me = &people[i];
            let agent = &self.agents[i];
            let want = match agent.mode {
                Mode::Stop { .. } => 0.0,
                _ => agent.cruise,
            };
            let dir = topo.lane_direction(agent.lane);
            let side = dir.perp_left();
            let blocks = |p: Point2, r: f64, v_along: f64| {
                let rel = p - me.position;
                let along = rel.dot(dir);
                along > 0.0
                    && along < LOOK_M
                    && rel.dot(side).abs() < me.radius + r + 0.25
                    && v_along < want - 0.15
            };
            let by_person = people
                .iter()
                .enumerate()
                .any(|(j, o)| j != i && blocks(o.position, o.radius, o.velocity.dot(dir)));
            let robot_ahead = blocks(robot_position, robot_radius, 0.0);
            self.agents[i].overtaking = want > 0.0 && (by_person || robot_ahead);
        }
    }

    /// Crowd members who pass between the robot and the target may fall in behind the target
    /// for a while (`crowd.cut_in_prob`, `crowd.cut_in_duration_s`): the crowd "swallowing"
    /// the target, a main source of the paper's 1–7 s occlusions (§IV-C).
    fn mark_cut_ins(
        &mut self,
        now: f64,
        topo: &TopoMap,
        robot_position: Point2,
        people: &[PersonTruth],
        rng: &mut impl Rng,
    ) {
        let n = self.agents.len().min(people.len());
        let Some(t) = (0..n).find(|&i| self.agents[i].is_target) else {
            return;
        };
        let target = &people[t];
        let seg = target.position - robot_position;
        let len = seg.norm();
        let [d0, d1] = self.crowd.cut_in_duration_s;
        for (i, (me, agent)) in people.iter().zip(self.agents.iter_mut()).enumerate() {
            if i == t {
                continue;
            }
            if me.position.distance(robot_position) > 5.0 {
                agent.cut_in_decided = false;
            }
            match agent.cut_in_until {
                Some(until) if now < until => {
                    agent.overtaking = false;
                    let dir = topo.lane_direction(agent.lane);
                    agent.cut_in_speed = target.velocity.dot(dir).max(0.0);
                    continue;
                }
                Some(_) => agent.cut_in_until = None,
                None => {}
            }
            if agent.cut_in_decided || !(1e-6..=6.0).contains(&len) {
                continue;
            }
            let (d, u) =
                tagalong_core::point_segment_distance(me.position, robot_position, target.position);
            // Same way as the target, past the robot, not yet at the target.
            let same_way = me.velocity.dot(seg) > 0.0;
            if same_way && d < 1.3 && u > 0.35 && u < 0.75 {
                agent.cut_in_decided = true;
                if rng.gen::<f64>() < self.crowd.cut_in_prob {
                    agent.cut_in_until = Some(now + d0 + (d1 - d0) * rng.gen::<f64>());
                }
            }
        }
    }

    /// Behaviour events and lane following for one person; returns the desired velocity.
    fn behave(
        &self,
        now: f64,
        dt: f64,
        topo: &TopoMap,
        agent: &mut Agent,
        position: Point2,
        rng: &mut impl Rng,
    ) -> Point2 {
        let b = *self.behaviour(agent.is_target);
        // Poisson events while walking; timed modes end by themselves.
        match agent.mode {
            Mode::Stop { until } | Mode::Burst { until } if now >= until => agent.mode = Mode::Walk,
            _ => {}
        }
        if agent.mode == Mode::Walk {
            if rng.gen::<f64>() < b.stop_rate * dt {
                let len = b.stop_duration * rng.gen_range(0.5..1.5);
                agent.mode = Mode::Stop { until: now + len };
            } else if rng.gen::<f64>() < b.burst_rate * dt {
                agent.mode = Mode::Burst {
                    until: now + b.burst_duration,
                };
            } else if agent.turn_back_until.is_none() && rng.gen::<f64>() < b.turn_back_rate * dt {
                if let Some(rev) = self.reverse[agent.lane] {
                    agent.turn_back_until = b.turn_back_duration.map(|d| now + d);
                    self.enter_lane_keep_script(topo, agent, rev, rng);
                }
            }
        }
        if let Some(until) = agent.turn_back_until {
            if now >= until {
                agent.turn_back_until = None;
                if let Some(rev) = self.reverse[agent.lane] {
                    self.enter_lane_keep_script(topo, agent, rev, rng);
                }
            }
        }
        // Lane following: switch at the corner, steer to a look-ahead point.
        let (mut s, mut lateral) = lane_coords(topo, agent.lane, position);
        let width = topo.lanes[agent.lane].width;
        let next = agent.next_lane;
        let turn = topo
            .lane_direction(agent.lane)
            .dot(topo.lane_direction(next));
        if topo.lane_length(agent.lane) - s < switch_distance(width, turn, self.lookahead(agent)) {
            self.enter_lane(topo, agent, next, rng);
            if turn < 0.7 && agent.mode == Mode::Walk && rng.gen::<f64>() < b.corner_burst_prob {
                agent.mode = Mode::Burst {
                    until: now + b.burst_duration,
                };
            }
            (s, lateral) = lane_coords(topo, agent.lane, position);
        }
        if lateral.abs() > topo.lanes[agent.lane].width || s < -2.0 {
            // Pushed far off the lane (crowding, a turn-back at a junction): re-attach.
            let heading = topo.lane_direction(agent.lane).angle();
            if let Some((lane, _, _)) = topo.nearest_lane(position, heading, 1.6) {
                if lane != agent.lane {
                    self.enter_lane_keep_script(topo, agent, lane, rng);
                    (s, _) = lane_coords(topo, agent.lane, position);
                }
            }
        }
        let lookahead = self.lookahead(agent);
        let len = topo.lane_length(agent.lane);
        let (a, _) = topo.lane_line(agent.lane);
        let dir = topo.lane_direction(agent.lane);
        let ahead = s.max(0.0) + lookahead;
        let mut goal = if ahead <= len {
            a + dir * ahead
        } else {
            let (na, _) = topo.lane_line(agent.next_lane);
            let nl = topo.lane_length(agent.next_lane);
            na + topo.lane_direction(agent.next_lane) * (ahead - len).min(nl)
        };
        if agent.overtaking {
            // Over to the far side of the walking line, about the corridor's centre.
            let w = topo.lanes[agent.lane].width;
            goal = goal - dir.perp_left() * (topo.walking_side.sign() * 0.4 * w);
        }
        if let Some((amp, period, phase)) = agent.weave {
            let w = amp * (std::f64::consts::TAU * now / period + phase).sin();
            goal = goal + dir.perp_left() * w;
        }
        let mut speed = match agent.mode {
            Mode::Walk => agent.cruise,
            Mode::Stop { .. } => 0.0,
            Mode::Burst { .. } => b.burst_speed.max(agent.cruise),
        };
        if agent.cut_in_until.is_some() {
            speed = speed.min(agent.cut_in_speed);
        }
        (goal - position)
            .normalized()
            .map_or(Point2::ZERO, |e| e * speed)
    }

    /// How far ahead on its lanes a walker steers to, m: short for one who turns abruptly.
    fn lookahead(&self, agent: &Agent) -> f64 {
        if agent.abrupt {
            0.35
        } else {
            self.physics.lookahead_m
        }
    }

    /// Change lane without consuming the script or redrawing the pace.
    fn enter_lane_keep_script(
        &self,
        topo: &TopoMap,
        agent: &mut Agent,
        lane: LaneId,
        rng: &mut impl Rng,
    ) {
        agent.lane = lane;
        agent.next_lane = self.choose_next(topo, lane, agent.script.front().copied(), rng);
    }
}

/// How near the end of a lane `width` m wide a walker steering `lookahead` m ahead takes the
/// next lane, whose direction has cosine `turn` with this one's, m: a quarter of the width
/// (at least 0.3 m), and at a dead end, where the next lane runs back beside this one, more
/// than half the look-ahead. There the look-ahead point (on the lane back, as far past its
/// start as the walker's own point is past this lane's end) comes level with a walker on the
/// lane back half a look-ahead from the end: steering to it, they would stand there for ever.
fn switch_distance(width: f64, turn: f64, lookahead: f64) -> f64 {
    let corner = (0.25 * width).max(0.3);
    if turn < -0.9 {
        corner.max(0.5 * lookahead + 0.15)
    } else {
        corner
    }
}

/// A walker moving slower than this share of their intended speed is held up: they foresee
/// meeting the robot by their intended velocity. At half, people slowed by the crowd swerved
/// so early that closed-loop occlusions fell by three quarters (session 17); at a fifth,
/// face-offs still lasted 5 s.
const HELD_UP_PACE: f64 = 0.3;

/// How far past contact with the robot's footprint a passing body is placed when
/// `give_way` asks whether a side has room, m.
const PASSING_MARGIN_M: f64 = 0.05;

/// The anticipated part of giving way to the robot, as people do: extrapolate the relative
/// motion (`rel_position` = person − robot, `rel_velocity` likewise) to the closest approach
/// within `robot_anticipation_s`; if the gap there falls short of `robot_passing_gap_m`,
/// sidestep across the relative velocity — to the side the person already passes on, to
/// their right when dead ahead, but to the other side when only that one has room
/// (`room(offset)`: can a body stand at the robot's position + `offset`, just past contact)
/// — and slow down, the more the sooner and the closer.
fn give_way(
    p: &PhysicsConfig,
    rel_position: Point2,
    rel_velocity: Point2,
    contact_m: f64,
    heading: Option<Point2>,
    room: impl Fn(Point2) -> bool,
) -> Point2 {
    let horizon = p.robot_anticipation_s;
    let uu = rel_velocity.norm_squared();
    let positive = |x: f64| x > 0.0; // NaN is not
    if !positive(horizon) || uu < 1e-6 || !positive(p.robot_passing_gap_m) {
        return Point2::ZERO;
    }
    let t_star = (-rel_position.dot(rel_velocity) / uu).clamp(0.0, horizon);
    if t_star <= 0.0 {
        return Point2::ZERO; // moving apart
    }
    let closest = rel_position + rel_velocity * t_star;
    let gap = closest.norm() - contact_m;
    if gap >= p.robot_passing_gap_m {
        return Point2::ZERO;
    }
    let urgency = (1.0 - gap.max(0.0) / p.robot_passing_gap_m) * (1.0 - t_star / horizon);
    let speed = uu.sqrt();
    let along = rel_velocity * (1.0 / speed);
    let left = Point2::new(-along.y, along.x);
    let side = closest.dot(left);
    let mut sign = if side.abs() > 1e-3 {
        side.signum()
    } else {
        // Dead ahead: keep right of one's own heading.
        let h = heading.unwrap_or(along);
        if Point2::new(h.y, -h.x).dot(left) >= 0.0 {
            1.0
        } else {
            -1.0
        }
    };
    // Squeezed between the robot and a wall: go round the other side.
    let past = contact_m + PASSING_MARGIN_M;
    if !room(left * (sign * past)) && room(left * (-sign * past)) {
        sign = -sign;
    }
    let a = p.robot_give_way_mps2 * urgency;
    left * (sign * a) - along * (0.5 * a)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn people_foresee_the_robot_and_sidestep_to_the_side_they_pass_on() {
        let p = PhysicsConfig::default();
        let contact = 0.25 + 0.45;
        let open = |_: Point2| true;
        // Walking at 1.2 m/s along −x straight at a standing robot 2 m ahead (the person is
        // at +x of the robot): dead ahead, so keep right of one's heading (+y here) and slow.
        let rel = Point2::new(2.0, 0.0);
        let u = Point2::new(-1.2, 0.0);
        let f = give_way(&p, rel, u, contact, Some(Point2::new(-1.0, 0.0)), open);
        assert!(f.y > 0.0 && f.x > 0.0, "{f:?}");
        // Already passing a little to the robot's −y side: sidestep further that way.
        let f = give_way(&p, Point2::new(2.0, -0.2), u, contact, None, open);
        assert!(f.y < 0.0, "{f:?}");
        // Moving apart, or passing wide, or far in the future: nothing.
        assert_eq!(
            give_way(&p, rel, Point2::new(1.2, 0.0), contact, None, open),
            Point2::ZERO
        );
        assert_eq!(
            give_way(&p, Point2::new(2.0, 2.0), u, contact, None, open),
            Point2::ZERO
        );
        assert_eq!(
            give_way(&p, Point2::new(30.0, 0.0), u, contact, None, open),
            Point2::ZERO
        );
        // A robot driving at the person makes the same encounter more urgent.
        let calm = give_way(&p, rel, u, contact, None, open).norm();
        let urgent = give_way(&p, rel, u - Point2::new(0.4, 0.0), contact, None, open).norm();
        assert!(urgent > calm, "{urgent} vs {calm}");
        let off = PhysicsConfig {
            robot_anticipation_s: 0.0,
            ..PhysicsConfig::default()
        };
        assert_eq!(give_way(&off, rel, u, contact, None, open), Point2::ZERO);
        // Dead ahead with a wall on one's right (+y here): round the robot's other side.
        let wall_at_plus_y = |offset: Point2| offset.y < 0.5;
        let f = give_way(
            &p,
            rel,
            u,
            contact,
            Some(Point2::new(-1.0, 0.0)),
            wall_at_plus_y,
        );
        assert!(f.y < 0.0, "{f:?}");
        // Passing on the side with no room, the other side open: switch.
        let f = give_way(&p, Point2::new(2.0, 0.2), u, contact, None, wall_at_plus_y);
        assert!(f.y < 0.0, "{f:?}");
        // No room on either side: keep to the side one is on.
        let f = give_way(&p, Point2::new(2.0, 0.2), u, contact, None, |_| false);
        assert!(f.y > 0.0, "{f:?}");
    }
}
