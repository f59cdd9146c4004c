//! The stack: one `tick` that reads like the paper (§III): localise → detect/project →
//! cluster/filter → follow or predict → plan → supervise.
//!
//! Sensor messages are handed in as they arrive (`on_*`); `tick` runs at the control rate
//! with the time passed in. Nothing here reads a clock or knows where messages come from.

use crate::config::StackConfig;
use crate::pose_history::PoseHistory;
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;
use tagalong_core::{
    DetectionFrame, DistanceField, ImuSample, LaserScan, OccupancyGrid, Point2, Pose2, PursuitGoal,
    Stamp, TopoMap, TrackedPerson, Twist, WheelOdometry,
};
use tagalong_localization::{Amcl, LocalizationEstimate, OdomEkf, OdomFusion};
use tagalong_planning::{
    follow_goal, Dwa, Plan, PlanOutcome, PlannerInput, SafetyInput, SafetyState, SafetySupervisor,
    Verdict,
};
use tagalong_prediction::{
    make_predictor, LostTarget, Observation, Prediction, Predictor, PursuitMode,
};
use tagalong_tracking::perception::Perception;
use tagalong_tracking::target::{TargetReport, TargetState};

/// What one tick produced: the command and everything a dashboard or evaluator wants to see.
#[derive(Debug, Clone)]
pub struct TickOutput {
    pub stamp: Stamp,
    /// The command sent to the base.
    pub command: Twist,
    pub safety: SafetyState,
    /// What the planner decided this cycle.
    pub plan_outcome: PlanOutcome,
    /// The planner's rejection reasons this cycle, by critic (for diagnosis).
    pub rejections: Vec<(&'static str, usize)>,
    /// The stack's belief of where the robot is.
    pub map_from_base: Pose2,
    pub target: TargetReport,
    pub goal: PursuitGoal,
    /// The predictor's output while the target is lost.
    pub prediction: Option<Prediction>,
    /// Everyone tracked (map frame).
    pub people: Vec<TrackedPerson>,
}

/// The whole person-following stack.
pub struct Stack {
    cfg: StackConfig,
    grid: OccupancyGrid,
    topo: TopoMap,
    static_field: DistanceField,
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
}

impl Stack {
    /// A stack on a map, with the robot believed at `map_from_base` (AMCL's initial pose).
    pub fn new(cfg: StackConfig, grid: OccupancyGrid, topo: TopoMap, map_from_base: Pose2) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.rng_seed);
        let mut amcl = Amcl::new(cfg.amcl, &grid);
        let s = cfg.initial_pose_sigma;
        amcl.init_pose(
            map_from_base,
            [s[0] * s[0], s[1] * s[1], s[2] * s[2]],
            &mut rng,
        );
        let localization = amcl.estimate();
        let static_field = grid.distance_field();
        let predictor = make_predictor(cfg.predictor, &cfg.prediction);
        Self {
            odometry: OdomFusion::new(OdomEkf::new(cfg.odometry)),
            perception: Perception::new(cfg.perception.clone()),
            planner: Dwa::new(cfg.planner),
            safety: SafetySupervisor::new(cfg.safety),
            cfg,
            grid,
            topo,
            static_field,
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
            last_target: None,
            spent: false,
        }
    }

    pub fn config(&self) -> &StackConfig {
        &self.cfg
    }

    pub fn perception(&self) -> &Perception {
        &self.perception
    }

    /// The operator's tag: the person whose box contains pixel (u, v) becomes the target.
    pub fn tag_at_pixel(&mut self, u: f64, v: f64) -> bool {
        self.perception.tag_at_pixel(u, v).is_ok()
    }

    /// Whether the predictor gave up since the last loss (a re-tag failure for the operator).
    pub fn prediction_spent(&self) -> bool {
        self.spent
    }

    pub fn on_odometry(&mut self, m: &WheelOdometry) {
        if self.odometry.push_wheel(m).is_ok() {
            self.last_odom_stamp = Some(m.stamp);
            self.odom_history
                .push(m.stamp, self.odometry.odom_from_base());
        }
    }

    pub fn on_imu(&mut self, m: &ImuSample) {
        let _ = self.odometry.push_imu(m);
    }

    pub fn on_scan(&mut self, scan: LaserScan) {
        if scan.header_is_sane() {
            self.pending_scan = Some(scan);
        }
    }

    pub fn on_detections(&mut self, frame: DetectionFrame) {
        if frame.stamp.is_finite() {
            self.pending_frames.push(frame);
        }
    }

    /// One control cycle at time `now`.
    pub fn tick(&mut self, now: Stamp) -> TickOutput {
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
                _ => self.odom_history.at(scan.stamp).unwrap_or(odom_from_base),
            };
            self.localization = self.amcl.update(odom_at_scan, scan, &mut self.rng);
        }
        let map_from_odom = self.localization.map_from_odom;
        let map_from_base = map_from_odom * odom_from_base;

        // 2. Detect → project: DeepSORT on each camera frame, at the pose of its capture.
        for frame in std::mem::take(&mut self.pending_frames) {
            let odom_at_capture = self.odom_history.at(frame.stamp).unwrap_or(odom_from_base);
            self.perception
                .on_detections(&frame, map_from_odom * odom_at_capture);
        }

        // 3. Cluster → filter: LiDAR clusters near the camera seeds update the person EKFs.
        if let Some(scan) = self.pending_scan.take() {
            self.perception.on_scan(&scan, map_from_base, &self.grid);
            self.scan_points_in_map.clear();
            self.scan_points_in_map
                .extend(scan.points().map(|(_, p)| map_from_base * p));
            self.last_scan_stamp = Some(scan.stamp);
            self.last_scan = Some(scan);
        }
        self.perception.predict_to(now);
        let people = self.perception.people();
        let target = self.perception.target();

        // 4. Follow the target while it is held; predict along the lanes when it is lost.
        let goal = self.choose_goal(now, map_from_base, &target, &people);

        // 5. Plan: DWA over the scan, the static map and the people's predicted motion.
        let plan: Plan = self.planner.plan(&PlannerInput {
            stamp: now,
            map_from_base,
            current: self.last_command,
            goal: &goal,
            obstacles_in_map: &self.scan_points_in_map,
            static_map: Some(&self.static_field),
            people: &people,
        });

        // 6. Supervise: stale inputs or an unverified rollout stop the robot.
        let decision = self.safety.supervise(&SafetyInput {
            now,
            last_scan: self.last_scan_stamp,
            last_odom: self.last_odom_stamp,
            plan: &plan,
            obstacles_in_map: &self.scan_points_in_map,
            static_map: Some(&self.static_field),
        });
        let plan_outcome = plan.outcome;
        let mut rejections: Vec<(&'static str, usize)> = Vec::new();
        for c in &plan.candidates {
            if let Verdict::Rejected { critic, .. } = c.verdict {
                match rejections.iter_mut().find(|(n, _)| *n == critic) {
                    Some(r) => r.1 += 1,
                    None => rejections.push((critic, 1)),
                }
            }
        }
        let mut decision = decision;
        let scanning = self.pursuing_loss
            && self.last_prediction.as_ref().is_some_and(|p| {
                p.mode == PursuitMode::Searching(tagalong_prediction::SearchPhase::Scan)
            });
        if scanning && decision.state == SafetyState::Ok {
            // The named search's "scan" phase: turn in place (a circular footprint cannot hit
            // anything by rotating), within the acceleration limits.
            let turn = Twist::new(0.0, 0.6 * self.cfg.planner.limits.omega_max);
            decision.command = self.cfg.planner.limits.ramp(
                self.last_command,
                turn,
                1.0 / self.cfg.control_rate_hz,
            );
        }
        self.last_command = decision.command;
        self.planner.recycle(plan);

        TickOutput {
            stamp: now,
            command: decision.command,
            safety: decision.state,
            plan_outcome,
            rejections,
            map_from_base,
            target,
            goal,
            prediction: self.last_prediction.clone().filter(|_| self.pursuing_loss),
            people,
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
            let Some((at, last)) = self.last_target.as_ref() else {
                return PursuitGoal::Hold;
            };
            let lost = LostTarget::from_track(*at, last);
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
