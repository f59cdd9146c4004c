//! The stack: one `tick` that reads like the paper (§III): localise → detect/project →
//! cluster/filter → follow or predict → plan → supervise.
//!
//! Sensor messages and operator commands are handed in as they arrive, one typed [`Input`]
//! through [`Stack::on_input`]; `tick` runs at the control rate with the time passed in and
//! returns a [`TickRecord`]. Nothing here reads a clock or knows where messages come from.

use crate::config::StackConfig;
use crate::input::{Input, InputError};
use crate::look::{turn_rate, Glances};
use crate::pose_history::PoseHistory;
use crate::record::{InputCounts, PlanRecord, PredictionRecord, TickRecord};
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;
use tagalong_core::{
    DetectionFrame, DistanceField, ImuSample, LaserScan, OccupancyGrid, OccupancyState, Point2,
    Pose2, PursuitGoal, Stamp, TopoMap, TrackedPerson, Twist, WheelOdometry,
};
use tagalong_localization::{Amcl, Fusion, LocalizationEstimate, OdomEkf, OdomFusion};
use tagalong_planning::{
    follow_goal, Dwa, Plan, PlannerInput, SafetyInput, SafetyState, SafetySupervisor,
};
use tagalong_prediction::{
    make_predictor, LostTarget, Observation, Prediction, Predictor, PursuitMode,
};
use tagalong_tracking::cloud_to_scan::cloud_to_scan;
use tagalong_tracking::perception::Perception;
use tagalong_tracking::target::{TargetReport, TargetState};

/// The whole person-following stack.
pub struct Stack {
    cfg: StackConfig,
    grid: OccupancyGrid,
    topo: TopoMap,
    /// The planner's and the safety supervisor's static map: the distance to every cell that
    /// is not free, unknown ones too ([`keep_out_field`]); when the map has no unknown cell,
    /// the map's distance field itself (AMCL's and the scan matcher's, shared with their
    /// construction and maybe with the simulator's walls).
    keep_out_field: Arc<DistanceField>,
    rng: ChaCha8Rng,
    odometry: OdomFusion,
    amcl: Amcl,
    localization: LocalizationEstimate,
    odom_history: PoseHistory,
    perception: Perception,
    predictor: Box<dyn Predictor>,
    pursuing_loss: bool,
    planner: Dwa,
    safety: SafetySupervisor,
    pending_scan: Option<LaserScan>,
    pending_frames: Vec<DetectionFrame>,
    last_scan: Option<LaserScan>,
    last_scan_stamp: Option<Stamp>,
    last_odom_stamp: Option<Stamp>,
    scan_points_in_map: Vec<Point2>,
    last_command: Twist,
    last_prediction: Option<Prediction>,
    /// The target's last estimate while it was held or coasting (the predictor's start).
    last_target: Option<(Stamp, TrackedPerson)>,
    spent: bool,
    /// The newest finite stamp handed to perception (frames, scans, ticks).
    perception_clock: Option<Stamp>,
    /// Inputs rejected since the last tick.
    rejected: InputCounts,
    /// The operator holds the robot stopped ([`Input::OperatorStop`]).
    operator_stop: bool,
    /// Record every sampled candidate in [`TickRecord::plan`] (default true).
    record_samples: bool,
    /// Whom the robot looked at while the target was lost (`[look]`).
    glances: Glances,
}

/// The distance to every cell of `grid` that is not free — occupied or unknown — for the
/// planner and the safety supervisor: a map's unknown cells (shelving a SLAM run never saw
/// into, the edges of racks above or below the scan plane) may hold what the LiDAR does not
/// see, so the robot keeps out of them as out of walls. AMCL keeps `occupied` (the LiDAR
/// sees only what is there): a map without unknown cells shares that one field.
fn keep_out_field(grid: &OccupancyGrid, occupied: &Arc<DistanceField>) -> Arc<DistanceField> {
    if !grid.cells.contains(&OccupancyState::Unknown) {
        return Arc::clone(occupied);
    }
    let mut solid = grid.clone();
    for c in &mut solid.cells {
        if *c == OccupancyState::Unknown {
            *c = OccupancyState::Occupied;
        }
    }
    Arc::new(solid.distance_field())
}

/// Largest stamp magnitude perception accepts, s (≈ 31 700 years; Unix time is ≈ 1.7e9 s).
/// Beyond it `t + 10 s` rounds back to `t`, so a jump could not be coasted in steps.
pub const MAX_STAMP_S: f64 = 1e12;

/// A finite stamp within ±[`MAX_STAMP_S`].
fn plausible(stamp: Stamp) -> bool {
    stamp.is_finite() && stamp.secs().abs() <= MAX_STAMP_S
}

impl Stack {
    /// A stack on a map, with the robot believed at `map_from_base` (AMCL's initial pose).
    pub fn new(cfg: StackConfig, grid: OccupancyGrid, topo: TopoMap, map_from_base: Pose2) -> Self {
        let static_field = Arc::new(grid.distance_field());
        Self::with_static_field(cfg, grid, topo, map_from_base, static_field)
    }

    /// [`Stack::new`] with the map's distance field already built (`grid.distance_field()`,
    /// e.g. by a harness that hands the same field to the simulator): the planner's static
    /// map and the scan matcher share it. A field that does not
    /// [fit](DistanceField::fits) `grid` is not used; the stack builds its own.
    pub fn with_static_field(
        cfg: StackConfig,
        grid: OccupancyGrid,
        topo: TopoMap,
        map_from_base: Pose2,
        static_field: Arc<DistanceField>,
    ) -> Self {
        let static_field = if static_field.fits(&grid) {
            static_field
        } else {
            Arc::new(grid.distance_field())
        };
        let keep_out_field = keep_out_field(&grid, &static_field);
        let rng = ChaCha8Rng::seed_from_u64(cfg.rng_seed);
        let amcl = Amcl::with_distance_field(cfg.amcl, &grid, &static_field);
        let localization = amcl.estimate();
        let predictor = make_predictor(cfg.predictor, &cfg.prediction);
        let mut stack = Self {
            odometry: OdomFusion::new(OdomEkf::new(cfg.odometry)),
            perception: Perception::new(cfg.perception.clone()),
            planner: Dwa::new(cfg.planner_config()),
            safety: SafetySupervisor::new(cfg.safety_config()),
            cfg,
            grid,
            topo,
            keep_out_field,
            rng,
            amcl,
            localization,
            odom_history: PoseHistory::new(256),
            predictor,
            pursuing_loss: false,
            pending_scan: None,
            pending_frames: Vec::new(),
            last_scan: None,
            last_scan_stamp: None,
            last_odom_stamp: None,
            scan_points_in_map: Vec::new(),
            last_command: Twist::STOP,
            last_prediction: None,
            glances: Glances::default(),
            last_target: None,
            spent: false,
            perception_clock: None,
            rejected: InputCounts::default(),
            operator_stop: false,
            record_samples: true,
        };
        // A non-finite start pose leaves AMCL where `Amcl::new` put it (as `init_pose` does).
        let _ = stack.set_initial_pose(map_from_base);
        stack
    }

    pub fn config(&self) -> &StackConfig {
        &self.cfg
    }

    /// Whether [`Stack::tick`]'s plan record keeps every sampled candidate (the default) or
    /// only the chosen one, as [`PlanRecord::without_samples`] leaves it. Only the record
    /// changes: the stack plans and drives the same either way.
    pub fn set_record_samples(&mut self, on: bool) {
        self.record_samples = on;
    }

    pub fn perception(&self) -> &Perception {
        &self.perception
    }

    /// The localisation's correction of odometry (`/tf` map → odom for a ROS node).
    pub fn map_from_odom(&self) -> Pose2 {
        self.localization.map_from_odom
    }

    /// Whether the operator holds the robot stopped ([`Input::OperatorStop`]).
    pub fn operator_stopped(&self) -> bool {
        self.operator_stop
    }

    /// Whether the predictor gave up since the last loss (a re-tag failure for the operator).
    pub fn prediction_spent(&self) -> bool {
        self.spent
    }

    /// Hand in one input as it arrives. Sensor messages are queued or fused for the next
    /// [`tick`](Self::tick); operator commands act at once. A rejected input is returned as
    /// the error (for an adapter that logs) and counted in the next tick's record.
    pub fn on_input(&mut self, input: Input) -> Result<(), InputError> {
        let result = match input {
            Input::Scan(scan) => self.on_scan(scan),
            Input::PointCloud { stamp, points } => self.on_point_cloud(stamp, &points),
            Input::Odometry(m) => self.on_odometry(&m),
            Input::Imu(m) => self.on_imu(&m),
            Input::Detections(frame) => self.on_detections(frame),
            Input::TagImageTrack(id) => self.perception.tag_track(id).map_err(InputError::Tag),
            Input::TagAtPixel { u, v } => self
                .perception
                .tag_at_pixel(u, v)
                .map(|_| ())
                .map_err(InputError::Tag),
            Input::TagPerson(id) => self
                .perception
                .tag_person(id)
                .map(|_| ())
                .map_err(InputError::Tag),
            Input::TagAtMap { x, y } => self
                .perception
                .tag_at_map(Point2::new(x, y))
                .map(|_| ())
                .map_err(InputError::Tag),
            Input::InitialPose { map_from_base } => self.set_initial_pose(map_from_base),
            Input::OperatorStop => {
                self.operator_stop = true;
                Ok(())
            }
            Input::OperatorResume => {
                self.operator_stop = false;
                Ok(())
            }
        };
        if let Err(e) = &result {
            self.rejected.count(e);
        }
        result
    }

    /// Restart AMCL around `map_from_base` with `StackConfig.initial_pose_sigma` (the pose
    /// is taken to hold at the latest odometry).
    pub fn set_initial_pose(&mut self, map_from_base: Pose2) -> Result<(), InputError> {
        if !map_from_base.is_finite() {
            return Err(InputError::InitialPose);
        }
        let s = self.cfg.initial_pose_sigma;
        self.amcl.init_pose(
            map_from_base,
            [s[0] * s[0], s[1] * s[1], s[2] * s[2]],
            &mut self.rng,
        );
        self.localization = self.amcl.estimate();
        Ok(())
    }

    fn on_odometry(&mut self, m: &WheelOdometry) -> Result<(), InputError> {
        let fusion = self.odometry.push_wheel(m).map_err(InputError::Odometry)?;
        self.last_odom_stamp = match self.last_odom_stamp {
            Some(s) if s > m.stamp => Some(s),
            _ => Some(m.stamp),
        };
        match fusion {
            Fusion::InOrder => self
                .odom_history
                .push(m.stamp, self.odometry.odom_from_base()),
            Fusion::Refiltered { from } => self.rebuild_odom_history(from),
        }
        Ok(())
    }

    fn on_imu(&mut self, m: &ImuSample) -> Result<(), InputError> {
        // An IMU sample in order leaves the wheel-time poses as they are.
        if let Fusion::Refiltered { from } = self.odometry.push_imu(m).map_err(InputError::Imu)? {
            self.rebuild_odom_history(from);
        }
        Ok(())
    }

    /// The odometry at `stamp`, at or before the newest fused message: the wheel-time poses
    /// kept, and past the newest of them (the wheels' driver lags the gyro's) toward the
    /// filter's pose at its newest message.
    fn odom_at(&self, stamp: Stamp) -> Option<Pose2> {
        match self.odometry.stamp() {
            Some(s) => self
                .odom_history
                .at_toward(stamp, (s, self.odometry.odom_from_base())),
            None => self.odom_history.at(stamp),
        }
    }

    /// Replace the wheel-time poses from `from` on, which a late message changed.
    fn rebuild_odom_history(&mut self, from: Stamp) {
        self.odom_history.truncate_from(from);
        for (s, pose) in self.odometry.wheel_poses_since(from) {
            self.odom_history.push(s, pose);
        }
    }

    fn on_scan(&mut self, scan: LaserScan) -> Result<(), InputError> {
        if !scan.header_is_sane() || !plausible(scan.stamp) {
            return Err(InputError::Scan);
        }
        self.pending_scan = Some(scan);
        Ok(())
    }

    fn on_point_cloud(&mut self, stamp: Stamp, points: &[[f32; 3]]) -> Result<(), InputError> {
        if !plausible(stamp) {
            return Err(InputError::PointCloud);
        }
        self.on_scan(cloud_to_scan(points, stamp, &self.cfg.cloud))
    }

    fn on_detections(&mut self, mut frame: DetectionFrame) -> Result<(), InputError> {
        if !plausible(frame.stamp) {
            return Err(InputError::Detections);
        }
        // Non-physical detections go at the edge (the frame itself still counts as a camera
        // frame): a box must be finite and overlap the image grown by one image size on each
        // side, its score a probability. Anything else is a detector fault, and a box of
        // 1e300 px would overflow the image tracker's filter.
        let (w, h) = (f64::from(frame.image_width), f64::from(frame.image_height));
        frame.detections.retain(|d| {
            let b = &d.bbox;
            b.is_finite()
                && b.x_max > -w
                && b.x_min < 2.0 * w
                && b.y_max > -h
                && b.y_min < 2.0 * h
                && b.width() <= 3.0 * w
                && b.height() <= 3.0 * h
                && (0.0..=1.0).contains(&d.score)
        });
        self.pending_frames.push(frame);
        Ok(())
    }

    /// Before perception sees `stamp`: a clock jump longer than twice the person EKF's prune
    /// interval is coasted in two steps, first to that bound past the newest stamp, where
    /// every person track has gone `prune_after` without a LiDAR update and is pruned. The
    /// paper's EKF then never predicts across the jump (a hostile 1e300 s would overflow its
    /// covariance); on any real clock the bound is never reached between two inputs.
    fn bridge_perception_gap(&mut self, stamp: Stamp) {
        if !plausible(stamp) {
            return;
        }
        let bound = 2.0 * self.cfg.perception.ekf.prune_after;
        match self.perception_clock {
            Some(last) if stamp.since(last) > bound => {
                self.perception.predict_to(Stamp(last.secs() + bound));
                self.perception_clock = Some(stamp);
            }
            Some(last) if stamp <= last => {}
            _ => self.perception_clock = Some(stamp),
        }
    }

    /// One control cycle at time `now`.
    pub fn tick(&mut self, now: Stamp) -> TickRecord {
        // 1. Localise: odometry + IMU give odom_from_base; AMCL corrects map_from_odom on scans.
        // Odometry at this tick's time (the newest wheel message may be a period old).
        let odom_from_base = self.odometry.odom_from_base_extrapolated(now, 0.1);
        if let Some(scan) = &self.pending_scan {
            // AMCL weighs the scan at the odometry of its capture, not of this tick; a scan
            // newer than the last wheel message gets the odometry extrapolated to it.
            let odom_at_scan = match self.odometry.stamp() {
                Some(s) if scan.stamp > s => {
                    self.odometry.odom_from_base_extrapolated(scan.stamp, 0.1)
                }
                _ => self.odom_at(scan.stamp).unwrap_or(odom_from_base),
            };
            self.localization = self.amcl.update(odom_at_scan, scan, &mut self.rng);
        }
        let map_from_odom = self.localization.map_from_odom;
        let map_from_base = map_from_odom * odom_from_base;

        // 2. Detect → project: DeepSORT on each camera frame, at the pose of its capture.
        for frame in std::mem::take(&mut self.pending_frames) {
            self.bridge_perception_gap(frame.stamp);
            let odom_at_capture = self.odom_at(frame.stamp).unwrap_or(odom_from_base);
            self.perception
                .on_detections(&frame, map_from_odom * odom_at_capture);
        }

        // 3. Cluster → filter: LiDAR clusters near the camera seeds update the person EKFs.
        if let Some(scan) = self.pending_scan.take() {
            self.bridge_perception_gap(scan.stamp);
            self.perception.on_scan(&scan, map_from_base, &self.grid);
            self.scan_points_in_map.clear();
            self.scan_points_in_map
                .extend(scan.points().map(|(_, p)| map_from_base * p));
            self.last_scan_stamp = Some(scan.stamp);
            self.last_scan = Some(scan);
        }
        if plausible(now) {
            self.bridge_perception_gap(now);
            self.perception.predict_to(now);
        }
        let people = self.perception.people();
        let target = self.perception.target();

        // 4. Follow the target while it is held; predict along the lanes when it is lost.
        let goal = self.choose_goal(now, map_from_base, &target, &people);

        // 4b. Lost: turn to look at someone the LiDAR sees where the target may be (`[look]`).
        let glance = if self.pursuing_loss {
            let prior = self.last_prediction.as_ref().and_then(|p| p.prior.as_ref());
            self.glances.step(
                &self.cfg.look,
                now,
                map_from_base,
                &self.cfg.perception.camera,
                &people,
                prior,
            )
        } else {
            None
        };

        // 5. Plan: DWA over the scan, the static map and the people's predicted motion.
        let plan: Plan = self.planner.plan(&PlannerInput {
            stamp: now,
            map_from_base,
            current: self.last_command,
            goal: &goal,
            obstacles_in_map: &self.scan_points_in_map,
            static_map: Some(&self.keep_out_field),
            people: &people,
        });

        // 6. Supervise: the operator's stop, stale inputs or an unverified rollout stop the robot.
        let decision = self.safety.supervise(&SafetyInput {
            now,
            last_scan: self.last_scan_stamp,
            last_odom: self.last_odom_stamp,
            plan: &plan,
            obstacles_in_map: &self.scan_points_in_map,
            static_map: Some(&self.keep_out_field),
            operator_stop: self.operator_stop,
        });
        let mut decision = decision;
        let scanning = self.pursuing_loss
            && self.last_prediction.as_ref().is_some_and(|p| {
                p.mode == PursuitMode::Searching(tagalong_prediction::SearchPhase::Scan)
            });
        // Turn in place (a circular footprint cannot hit anything by rotating), within the
        // acceleration limits: the named search's "scan" phase, or a look at someone who may
        // be the target (`[look]`).
        let omega_max = self.cfg.robot.limits.omega_max;
        let turn = if scanning {
            Some(0.6 * omega_max)
        } else {
            glance.map(|g| turn_rate(g.bearing, omega_max, &self.cfg.look))
        };
        if let Some(omega) = turn.filter(|_| decision.state == SafetyState::Ok) {
            let robot = self.cfg.robot;
            decision.command = robot.limits.ramp(
                self.last_command,
                Twist::new(0.0, omega),
                robot.control_period_s,
            );
        }
        self.last_command = decision.command;
        let plan_record = if self.record_samples {
            PlanRecord::from_plan(&plan)
        } else {
            PlanRecord::from_plan_without_samples(&plan)
        };
        self.planner.recycle(plan);

        TickRecord {
            stamp: now,
            command: decision.command,
            safety: decision.state,
            map_from_base,
            target,
            goal,
            prediction: self
                .last_prediction
                .as_ref()
                .filter(|_| self.pursuing_loss)
                .map(PredictionRecord::from_prediction),
            people,
            seen_people: self.perception.seen_people_ids(),
            plan: plan_record,
            rejected_inputs: std::mem::take(&mut self.rejected),
            glance: glance.map(|g| g.id),
        }
    }

    fn choose_goal(
        &mut self,
        now: Stamp,
        map_from_base: Pose2,
        target: &TargetReport,
        people: &[TrackedPerson],
    ) -> PursuitGoal {
        let held = matches!(
            target.state,
            TargetState::Tracking | TargetState::LidarOnly | TargetState::Reacquired
        );
        if held {
            // While camera or LiDAR measure the target, follow its EKF estimate.
            if self.pursuing_loss {
                self.pursuing_loss = false;
                self.perception.set_reacquisition_prior(None);
                self.glances.reset();
            }
            self.spent = false;
            if let Some(est) = &target.estimate {
                let at = target
                    .last_lidar_update
                    .or(target.last_camera_update)
                    .unwrap_or(now);
                self.last_target = Some((at, est.clone()));
            }
            return match &target.estimate {
                Some(est) => follow_goal(map_from_base, est, &self.planner.config().follow),
                None => PursuitGoal::Hold,
            };
        }
        if target.state == TargetState::Untagged {
            return PursuitGoal::Hold;
        }
        // Coasting (neither camera nor LiDAR measures it), lost or searching: the predictor
        // steers (paper §III-D). `cv` pursues exactly the coasting EKF's prediction.
        let obs = Observation {
            stamp: now,
            map_from_base,
            scan: self.last_scan.as_ref(),
            camera: &self.cfg.perception.camera,
            camera_range_m: self.cfg.camera_range_m,
            people,
        };
        if !self.pursuing_loss {
            // After an appearance veto, from the last estimate the target's look vouched for
            // (it had slid onto someone else); otherwise from the last held estimate.
            let vouched = target.lost_from.as_ref().map(|l| (l.stamp, &l.person));
            let Some((at, last)) = vouched.or(self.last_target.as_ref().map(|(t, p)| (*t, p)))
            else {
                return PursuitGoal::Hold;
            };
            let lost = LostTarget::from_track(at, last);
            self.predictor.on_lost(&lost, &self.topo, &self.grid, &obs);
            self.pursuing_loss = true;
        }
        let prediction = self.predictor.update(&self.topo, &self.grid, &obs);
        self.perception
            .set_reacquisition_prior(prediction.prior.clone());
        self.spent = prediction.mode == PursuitMode::Spent;
        let goal = prediction.goal.clone();
        self.last_prediction = Some(prediction);
        goal
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tagalong_core::CellIndex;

    /// A 6 m × 3 m free room walled round, with a 0.5 m square of unknown cells in the middle
    /// (shelving a mapping run never saw into) when `unknown`.
    fn room(unknown: bool) -> OccupancyGrid {
        let mut g = OccupancyGrid::new(120, 60, 0.05, Pose2::IDENTITY, OccupancyState::Free);
        for iy in 0..60 {
            for ix in 0..120 {
                let edge = ix == 0 || iy == 0 || ix == 119 || iy == 59;
                let patch = (55..65).contains(&ix) && (25..35).contains(&iy);
                let state = if edge {
                    OccupancyState::Occupied
                } else if patch && unknown {
                    OccupancyState::Unknown
                } else {
                    continue;
                };
                g.set(CellIndex { ix, iy }, state);
            }
        }
        g
    }

    #[test]
    fn the_planner_keeps_out_of_unknown_cells_and_amcl_does_not_see_them() {
        let beside = Point2::new(2.5, 1.5); // 0.25 m from the patch's edge, 1.5 m from walls
        let g = room(true);
        let occupied = Arc::new(g.distance_field());
        let keep_out = keep_out_field(&g, &occupied);
        let d_keep_out = keep_out.distance_at(beside).unwrap();
        let d_occupied = occupied.distance_at(beside).unwrap();
        assert!(
            d_keep_out < 0.35,
            "unknown cells are obstacles: {d_keep_out}"
        );
        assert!(
            d_occupied > 1.3,
            "the LiDAR's map sees only walls: {d_occupied}"
        );
        // A map without unknown cells shares the one field.
        let g = room(false);
        let occupied = Arc::new(g.distance_field());
        assert!(Arc::ptr_eq(&keep_out_field(&g, &occupied), &occupied));
    }
}
