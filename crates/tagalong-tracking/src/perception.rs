//! The top-level perception the runtime calls (paper §III-A/B, Fig. 2): camera frames feed
//! DeepSORT and the homography seeds; scans feed clustering and the per-person EKFs; the
//! target ([`TargetTracker`]) ties an image track to a LiDAR track. Each entry point ignores
//! input stamped earlier than its previous input (time going backwards) and non-finite data.

use crate::clustering::{Clusterer, ClusteringConfig};
use crate::deepsort::{DeepSort, DeepSortConfig};
use crate::homography::GroundHomography;
use crate::identity::{IdentityConfig, IdentityLayer};
use crate::people::{FusionConfig, PeopleTracker, Seed};
use crate::person_ekf::{PersonEkf, PersonEkfConfig};
use crate::tagging::{check_tag, track_at_pixel, track_near_point, ImageTrackView, TagError};
use crate::target::{FrameSeed, ReacquisitionDecision, TargetConfig, TargetReport, TargetTracker};
use serde::{Deserialize, Serialize};
use tagalong_core::{
    CameraIntrinsics, DetectionFrame, LaserScan, OccupancyGrid, Point2, Pose2, ReacquisitionPrior,
    Stamp, TrackedPerson,
};

/// Everything perception needs, nested; each part documents its defaults.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PerceptionConfig {
    pub deepsort: DeepSortConfig,
    pub fusion: FusionConfig,
    pub clustering: ClusteringConfig,
    pub ekf: PersonEkfConfig,
    pub target: TargetConfig,
    /// Persistent identities around the people tracker (re-identification across the
    /// paper's prune, duplicate merging), [`crate::identity`]. Off by default.
    pub identity: IdentityConfig,
    /// The stack's camera calibration (the homography is built from it unless
    /// [`Perception::with_homography`] supplies a calibrated matrix).
    pub camera: CameraIntrinsics,
}

/// Camera + LiDAR perception of people and of the tagged target.
#[derive(Debug, Clone)]
pub struct Perception {
    cfg: PerceptionConfig,
    homography: Option<GroundHomography>,
    deepsort: DeepSort,
    clusterer: Clusterer,
    people: PeopleTracker,
    identity: IdentityLayer,
    target: TargetTracker,
    views: Vec<ImageTrackView>,
    seeds: Vec<FrameSeed>,
    /// Person-like clusters of the latest scan, map frame (for bearing seeds).
    person_clusters: Vec<BearingCluster>,
    last_frame: Option<Stamp>,
    last_scan: Option<Stamp>,
    now: Option<Stamp>,
}

/// A person-like cluster as the bearing seed reads it: its body centre and its first and last
/// returns (map frame).
#[derive(Debug, Clone, Copy)]
struct BearingCluster {
    centre: Point2,
    ends: [Point2; 2],
}

/// How far outside a box a person's LiDAR returns may fall and still be inside it, as
/// (fraction of the box's width, px): a detector's box is loose by a few per cent of its width
/// and jitters by a few pixels (the simulated camera: 4 px σ per edge).
const BOX_SLACK: (f64, f64) = (0.1, 8.0);

impl Perception {
    pub fn new(cfg: PerceptionConfig) -> Self {
        let h = GroundHomography::from_camera(&cfg.camera);
        Self::build(cfg, h)
    }

    /// With a calibrated pixel → ground (base frame) homography instead of the pinhole model.
    pub fn with_homography(cfg: PerceptionConfig, homography: GroundHomography) -> Self {
        Self::build(cfg, Some(homography))
    }

    fn build(cfg: PerceptionConfig, homography: Option<GroundHomography>) -> Self {
        let ekf = PersonEkf::new(cfg.ekf.clone());
        Self {
            deepsort: DeepSort::new(cfg.deepsort.clone()),
            clusterer: Clusterer::new(cfg.clustering.clone()),
            people: PeopleTracker::new(ekf, cfg.fusion.clone()),
            identity: IdentityLayer::new(cfg.identity.clone()),
            target: TargetTracker::new(cfg.target.clone()),
            homography,
            cfg,
            views: Vec::new(),
            seeds: Vec::new(),
            person_clusters: Vec::new(),
            last_frame: None,
            last_scan: None,
            now: None,
        }
    }

    pub fn config(&self) -> &PerceptionConfig {
        &self.cfg
    }

    /// The image tracker (for evaluation and the MOT tools).
    pub fn deepsort(&self) -> &DeepSort {
        &self.deepsort
    }

    /// The re-acquisition verdicts of the latest camera frame, per candidate image track.
    pub fn last_reacquisition_decisions(&self) -> &[(u64, ReacquisitionDecision)] {
        self.target.last_decisions()
    }

    /// How many times the target's appearance veto let go of it (`appearance_veto_frames`).
    pub fn target_vetoes(&self) -> u64 {
        self.target.vetoes()
    }

    fn advance_now(&mut self, stamp: Stamp) {
        if self.now.is_none_or(|n| stamp > n) {
            self.now = Some(stamp);
        }
    }

    /// One camera frame, with the robot's map pose at the frame's capture time.
    pub fn on_detections(&mut self, frame: &DetectionFrame, map_from_base_at_capture: Pose2) {
        let stamp = frame.stamp;
        if !stamp.is_finite() || !map_from_base_at_capture.is_finite() {
            return;
        }
        if self.last_frame.is_some_and(|t| stamp < t) {
            return;
        }
        // Detect → track in the image.
        if !self.deepsort.step(stamp, &frame.detections) {
            return;
        }
        self.target.end_transient();
        self.last_frame = Some(stamp);
        self.advance_now(stamp);
        // Project: every confirmed track matched in this frame gives a floor seed.
        self.project_seeds(frame, map_from_base_at_capture);
        self.feed_identity_galleries(frame);
        // Bind: the target keeps, lets go of or re-acquires its image track and LiDAR track.
        let (seeds, people) = (&self.seeds, &mut self.people);
        self.target
            .on_frame(frame, seeds, &self.deepsort, people, self.now);
        self.rebuild_views();
        let now = self.now.unwrap_or(stamp);
        self.target.refresh(now);
    }

    /// The floor seed of every confirmed image track matched in `frame` (map frame).
    fn project_seeds(&mut self, frame: &DetectionFrame, map_from_base_at_capture: Pose2) {
        let stamp = frame.stamp;
        self.seeds.clear();
        for t in self
            .deepsort
            .tracks()
            .iter()
            .filter(|t| t.is_confirmed() && t.time_since_update == 0)
        {
            let (u, v) = t.last_box.bottom_center();
            let Some(h) = &self.homography else { break };
            let Some(p_base) = h.pixel_to_ground(u, v) else {
                continue;
            };
            if p_base.norm() > self.cfg.fusion.max_seed_range {
                continue;
            }
            let detection = t.matched_detection.unwrap_or(usize::MAX);
            let bbox = frame
                .detections
                .get(detection)
                .map_or(t.last_box, |d| d.bbox);
            let cut =
                bbox.y_max >= self.cfg.camera.height as f64 - self.cfg.fusion.truncation_margin_px;
            let floor = map_from_base_at_capture * p_base;
            let (position, reliable) = if cut {
                match self.cluster_on_bearing(&bbox, map_from_base_at_capture, floor) {
                    Some(c) => (c, true),
                    None => (floor, false),
                }
            } else {
                (floor, true)
            };
            let seed = Seed {
                image_track_id: t.id,
                position,
                stamp,
            };
            self.seeds.push(FrameSeed {
                seed,
                detection,
                reliable,
            });
        }
    }

    /// The identity layer's galleries: each LiDAR person bound to an image track matched in
    /// this frame gets that detection's embedding, when the image track's seed lies within
    /// `identity.feature_max_offset_m` of the person.
    fn feed_identity_galleries(&mut self, frame: &DetectionFrame) {
        if !self.cfg.identity.enabled {
            return;
        }
        let max_offset = self.cfg.identity.feature_max_offset_m;
        for s in &self.seeds {
            let Some(person) = self.people.bound_to(s.seed.image_track_id) else {
                continue;
            };
            if !s.reliable || person.belief.position().distance(s.seed.position) > max_offset {
                continue;
            }
            let Some(f) = frame
                .detections
                .get(s.detection)
                .and_then(crate::deepsort::unit_embedding)
            else {
                continue;
            };
            let id = person.id;
            self.identity.observe_feature(id, &f);
        }
    }

    /// For a box cut by the image's bottom edge (a person closer than where the floor enters
    /// the view: ≈2 m with the default mount), the floor point under it only bounds the range
    /// from above; the bearing is still exact. The seed is then the person-like cluster of the
    /// latest scan nearest to the box's bearing ray, no farther than that bound (+0.5 m), whose
    /// returns the box covers: its centre and both its end returns inside the box's angular
    /// extent (with [`BOX_SLACK`]). The returns of a body lie inside its own silhouette;
    /// someone standing nearer on the same bearing (the person hidden from the LiDAR behind
    /// them) is wider than the box, or outside it. `None` for a box cut at the left or right
    /// edge too (its middle is not the person's bearing, its width bounds nothing), and when
    /// no cluster qualifies.
    fn cluster_on_bearing(
        &self,
        bbox: &tagalong_core::PixelBox,
        map_from_base: Pose2,
        floor: Point2,
    ) -> Option<Point2> {
        let cam = &self.cfg.camera;
        let margin = self.cfg.fusion.truncation_margin_px;
        if bbox.x_min <= margin || bbox.x_max >= cam.width as f64 - margin {
            return None;
        }
        let map_from_cam = map_from_base * cam.base_from_camera_planar();
        let origin = map_from_cam.translation();
        let u = 0.5 * (bbox.x_min + bbox.x_max);
        let bearing = map_from_cam.theta + ((cam.cx - u) / cam.fx).atan();
        let dir = Point2::from_angle(bearing);
        let max_range = origin.distance(floor) + 0.5;
        let covers = self.box_covers(bbox, map_from_cam);
        self.person_clusters
            .iter()
            .filter_map(|c| {
                let rel = c.centre - origin;
                let along = rel.dot(dir);
                let perp = (rel.x * dir.y - rel.y * dir.x).abs();
                let inside = covers(c.centre) && c.ends.iter().all(|&e| covers(e));
                (along > 0.3 && along <= max_range && inside).then_some((perp, c.centre))
            })
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map(|(_, c)| c)
    }

    /// Whether a map point's bearing from the camera lies inside the box's horizontal extent,
    /// widened by [`BOX_SLACK`] on each side.
    fn box_covers(
        &self,
        bbox: &tagalong_core::PixelBox,
        map_from_cam: Pose2,
    ) -> impl Fn(Point2) -> bool {
        let cam = self.cfg.camera;
        let slack = BOX_SLACK.0 * (bbox.x_max - bbox.x_min).abs() + BOX_SLACK.1;
        // Bearings are positive to the left: the box's left edge (x_min) is its larger one.
        let left = ((cam.cx - (bbox.x_min - slack)) / cam.fx).atan();
        let right = ((cam.cx - (bbox.x_max + slack)) / cam.fx).atan();
        let cam_from_map = map_from_cam.inverse();
        move |p| {
            let q = cam_from_map * p;
            let bearing = q.y.atan2(q.x);
            q.x > 0.0 && bearing <= left && bearing >= right
        }
    }

    /// Whether a map point is inside the camera's horizontal field of view.
    fn in_camera_view(
        cam: CameraIntrinsics,
        map_from_base: Pose2,
        range: f64,
    ) -> impl Fn(Point2) -> bool {
        let map_from_cam = map_from_base * cam.base_from_camera_planar();
        let cam_from_map = map_from_cam.inverse();
        let half = 0.5 * cam.hfov();
        move |p| {
            let q = cam_from_map * p;
            q.x > 0.0 && q.angle().abs() <= half && q.norm() <= range
        }
    }

    /// One LiDAR scan (laser frame = base frame) at the robot's map pose, against the static
    /// map.
    pub fn on_scan(&mut self, scan: &LaserScan, map_from_base: Pose2, grid: &OccupancyGrid) {
        let stamp = scan.stamp;
        if !scan.header_is_sane() || !map_from_base.is_finite() {
            return;
        }
        if self.last_scan.is_some_and(|t| stamp < t) {
            return;
        }
        self.last_scan = Some(stamp);
        self.advance_now(stamp);
        self.target.end_transient();
        // Cluster the scan; seeds from the latest frame select clusters; associate and filter.
        let clusters = self.clusterer.cluster(scan, map_from_base, grid);
        self.person_clusters.clear();
        self.person_clusters.extend(
            clusters
                .iter()
                .filter(|c| c.is_person() && c.centre.is_finite())
                .filter_map(|c| {
                    Some(BearingCluster {
                        centre: c.centre,
                        ends: [*c.points.first()?, *c.points.last()?],
                    })
                }),
        );
        let max_age = self.cfg.fusion.seed_max_age;
        let seeds: Vec<Seed> = self
            .seeds
            .iter()
            .map(|s| s.seed)
            .filter(|s| stamp.since(s.stamp).abs() <= max_age)
            .collect();
        let in_view = Self::in_camera_view(
            self.cfg.camera,
            map_from_base,
            self.cfg.fusion.max_seed_range,
        );
        let held = self.cfg.fusion.lifecycle.target_time_rule;
        self.people
            .hold_to_evidence_time(self.target.person_id().filter(|_| held));
        self.people.update(stamp, &clusters, &seeds, &in_view);
        // Identities: pruned people go dormant, new tracks may take a dormant id (never the
        // target's own track: its re-acquisition is the target tracker's).
        let exclude: Vec<u64> = self.target.person_id().into_iter().collect();
        self.identity.step(stamp, &mut self.people, &exclude);
        // The target follows its LiDAR track.
        self.target.follow_people(&self.people);
        self.target.refresh(self.now.unwrap_or(stamp));
    }

    /// Coast everything to `stamp` (earlier stamps are ignored).
    pub fn predict_to(&mut self, stamp: Stamp) {
        if !stamp.is_finite() || self.now.is_some_and(|n| stamp < n) {
            return;
        }
        self.advance_now(stamp);
        self.people.predict_to(stamp);
        self.people.prune(stamp);
        self.target.follow_people(&self.people);
        self.target.refresh(stamp);
    }

    /// Tag an image track by id (it must be confirmed).
    pub fn tag_track(&mut self, track_id: u64) -> Result<(), TagError> {
        check_tag(&self.views, track_id)?;
        let track = self
            .deepsort
            .track(track_id)
            .ok_or(TagError::UnknownTrack(track_id))?;
        self.target
            .tag_image_track(track, &self.seeds, &mut self.people, self.now);
        self.rebuild_views();
        if let Some(now) = self.now {
            self.target.refresh(now);
        }
        Ok(())
    }

    /// Tag the smallest confirmed box containing pixel `(u, v)`; returns its id.
    pub fn tag_at_pixel(&mut self, u: f64, v: f64) -> Result<u64, TagError> {
        let id = track_at_pixel(&self.views, u, v)?;
        self.tag_track(id)?;
        Ok(id)
    }

    /// Tag the LiDAR-tracked person `person_id` (a dashboard's or RViz's person marker): the
    /// confirmed image track bound to it, else the one whose latest floor point lies within
    /// `fusion.seed_radius` of it, is tagged and bound to this person. Returns the image
    /// track's id.
    pub fn tag_person(&mut self, person_id: u64) -> Result<u64, TagError> {
        let person = self
            .people
            .track(person_id)
            .filter(|t| t.confirmed)
            .ok_or(TagError::UnknownPerson(person_id))?;
        let at = person.belief.position();
        let confirmed = |id: u64| self.views.iter().any(|v| v.id == id && v.confirmed);
        let image_id = person
            .image_track_id
            .filter(|id| confirmed(*id))
            .or_else(|| {
                self.seeds
                    .iter()
                    .filter(|s| confirmed(s.seed.image_track_id))
                    .map(|s| (s.seed.image_track_id, s.seed.position.distance(at)))
                    .filter(|(_, d)| *d <= self.cfg.fusion.seed_radius)
                    .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)))
                    .map(|(id, _)| id)
            });
        let image_id = image_id.ok_or(TagError::PersonNotSeenByCamera(person_id))?;
        self.people.bind(person_id, image_id);
        self.tag_track(image_id)?;
        Ok(image_id)
    }

    /// Tag the person nearest the map point `point` (RViz's "Publish Point"), within
    /// [`crate::tagging::TAG_AT_MAP_RADIUS_M`]: the nearest LiDAR-tracked person seen by the
    /// camera ([`Self::tag_person`]), else a person the camera sees where no LiDAR track is
    /// yet (placed where its box meets the floor). Returns the image track's id.
    pub fn tag_at_map(&mut self, point: Point2) -> Result<u64, TagError> {
        if !point.is_finite() {
            return Err(TagError::NonFinitePoint);
        }
        let mut people: Vec<(u64, f64)> = self
            .people
            .tracks()
            .iter()
            .filter(|t| t.confirmed)
            .map(|t| (t.id, t.belief.position().distance(point)))
            .filter(|(_, d)| *d <= crate::tagging::TAG_AT_MAP_RADIUS_M)
            .collect();
        people.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
        for (id, _) in people {
            match self.tag_person(id) {
                Err(TagError::PersonNotSeenByCamera(_)) => continue,
                other => return other,
            }
        }
        let positions: Vec<(u64, Point2)> = self
            .views
            .iter()
            .filter_map(|v| {
                let on_lidar = self.people.bound_to(v.id).map(|t| t.belief.position());
                let on_floor = || {
                    self.seeds
                        .iter()
                        .find(|s| s.seed.image_track_id == v.id)
                        .map(|s| s.seed.position)
                };
                on_lidar.or_else(on_floor).map(|p| (v.id, p))
            })
            .collect();
        let id = track_near_point(&self.views, &positions, point)?;
        self.tag_track(id)?;
        Ok(id)
    }

    fn rebuild_views(&mut self) {
        let target = self.target.image_track_id();
        self.views = self
            .deepsort
            .tracks()
            .iter()
            .map(|t| ImageTrackView {
                id: t.id,
                bbox: t.bbox(),
                confirmed: t.is_confirmed(),
                time_since_update: t.time_since_update,
                is_target: Some(t.id) == target,
            })
            .collect();
    }

    /// Image tracks of the latest frame (id, box, confirmed) for dashboards and tagging.
    pub fn image_tracks(&self) -> &[ImageTrackView] {
        &self.views
    }

    /// Every LiDAR person track (the target's included), map frame.
    pub fn people(&self) -> Vec<TrackedPerson> {
        self.people.people()
    }

    /// Ids of the people in [`Self::people`] the LiDAR sees now (updated within
    /// `fusion.seen_max_coast_s`); the others coast on the paper's EKF until pruned.
    pub fn seen_people_ids(&self) -> Vec<u64> {
        self.now
            .map(|now| self.people.seen_ids(now))
            .unwrap_or_default()
    }

    /// The LiDAR person tracks with their bookkeeping (birth, bindings), for diagnosis.
    pub fn person_tracks(&self) -> &[crate::people::PersonTrack] {
        self.people.tracks()
    }

    /// The identity layer (links made, dormant identities), for diagnosis.
    pub fn identity(&self) -> &IdentityLayer {
        &self.identity
    }

    /// The LiDAR track currently carrying the target, if any.
    pub fn target_person_id(&self) -> Option<u64> {
        self.target.person_id()
    }

    /// The target's state and estimate.
    pub fn target(&self) -> TargetReport {
        self.target.report(&self.people)
    }

    /// The predictor's belief of where the lost target may be (None clears it).
    pub fn set_reacquisition_prior(&mut self, prior: Option<ReacquisitionPrior>) {
        self.target.set_prior(prior);
    }
}

/// Test and bench fixture: a synthetic corridor world.
#[doc(hidden)]
pub mod synthetic;

#[cfg(test)]
mod tests {
    use super::synthetic::World;
    use super::*;
    use crate::target::{LidarContinuity, TargetState};
    use tagalong_core::{PixelBox, WeightedPoint};

    fn robot_at(t: f64) -> Pose2 {
        Pose2::new(0.5 * t, 0.0, 0.0)
    }

    /// Runs `secs` of the world at 16 Hz frames and 10 Hz scans (a shared 1/80 s clock).
    fn run(
        p: &mut Perception,
        w: &mut World,
        from: f64,
        secs: f64,
        hidden: &[usize],
        mut each: impl FnMut(&Perception, f64),
    ) {
        let steps = (secs * 80.0).round() as usize;
        let k0 = (from * 80.0).round() as usize;
        for k in k0..k0 + steps {
            let t = k as f64 / 80.0;
            if k % 5 == 0 {
                let (f, _) = w.frame(t, robot_at(t), hidden);
                p.on_detections(&f, robot_at(t));
            }
            if k % 8 == 0 {
                let s = w.scan(t, robot_at(t), hidden);
                p.on_scan(&s, robot_at(t), &w.grid);
            }
            p.predict_to(Stamp(t));
            each(p, t);
        }
    }

    fn tag_walker0(p: &mut Perception, w: &World, t: f64) -> u64 {
        let pose = robot_at(t);
        let feet =
            super::synthetic::project(&w.camera, pose.inverse() * w.walkers[0].at(t), 0.3).unwrap();
        p.tag_at_pixel(feet.0, feet.1 - 5.0)
            .expect("walker 0 is tagged")
    }

    #[test]
    fn tracks_the_tagged_walker_and_reports_its_detection() {
        let mut w = World::corridor(5, 1);
        let mut p = Perception::new(PerceptionConfig::default());
        run(&mut p, &mut w, 0.0, 1.0, &[], |_, _| {});
        assert_eq!(p.target().state, TargetState::Untagged);
        tag_walker0(&mut p, &w, 1.0 - 1.0 / 80.0);
        let mut errs = Vec::new();
        run(&mut p, &mut w, 1.0, 4.0, &[], |p, t| {
            let r = p.target();
            if t > 2.0 {
                assert_eq!(r.state, TargetState::Tracking, "t = {t}");
                let e = r.estimate.as_ref().unwrap().position.distance(w_at(t));
                errs.push(e);
            }
        });
        fn w_at(t: f64) -> Point2 {
            Point2::new(3.0 + 0.8 * t, 0.8)
        }
        let mean = errs.iter().sum::<f64>() / errs.len() as f64;
        println!(
            "target position error mean {mean:.3} m over {} ticks",
            errs.len()
        );
        assert!(mean < 0.15, "mean error {mean}");
        assert!(p.target().matched_detection.is_some() || p.target().last_camera_update.is_some());
        assert!(p.people().len() >= 3);
    }

    #[test]
    fn a_close_target_cut_by_the_image_bottom_is_seeded_by_its_cluster_not_the_floor() {
        // The robot closes to 1.0 m behind walker 0: the feet leave the view (the floor enters
        // it ≈1.9 m ahead of the camera), the boxes are cut at the bottom row, and the floor
        // point under them lies ≈1.1 m beyond the body — past the 1 m camera reset. The
        // seed must come from the LiDAR cluster on the box's bearing instead.
        let mut w = World::corridor(1, 3);
        let mut p = Perception::new(PerceptionConfig::default());
        let walker = |t: f64| Point2::new(3.0 + 0.8 * t, 0.8);
        let gap = |t: f64| {
            if t < 1.0 {
                3.0
            } else {
                (3.0 - 2.0 * (t - 1.0)).max(1.0)
            }
        };
        let pose = |t: f64| Pose2::new(walker(t).x - gap(t), 0.8, 0.0);
        let (mut errs, mut states) = (Vec::new(), Vec::new());
        for k in 0..(6 * 80) {
            let t = k as f64 / 80.0;
            if k % 5 == 0 {
                let (mut f, _) = w.frame(t, pose(t), &[]);
                for d in &mut f.detections {
                    d.bbox.y_min = d.bbox.y_min.max(0.0);
                    d.bbox.y_max = d.bbox.y_max.min(f.image_height as f64);
                }
                p.on_detections(&f, pose(t));
            }
            if k % 8 == 0 {
                let sc = w.scan(t, pose(t), &[]);
                p.on_scan(&sc, pose(t), &w.grid);
            }
            p.predict_to(Stamp(t));
            if k == 79 {
                let b = p.image_tracks()[0].bbox;
                p.tag_at_pixel(0.5 * (b.x_min + b.x_max), 0.5 * (b.y_min + b.y_max))
                    .expect("walker tagged");
            }
            if t >= 2.5 {
                let r = p.target();
                states.push(r.state);
                errs.push(
                    r.estimate
                        .map_or(f64::INFINITY, |e| e.position.distance(walker(t))),
                );
            }
        }
        let worst = errs.iter().copied().fold(0.0, f64::max);
        assert!(worst < 0.35, "worst target error {worst:.2} m while close");
        assert!(
            states.iter().all(|s| *s == TargetState::Tracking),
            "camera and LiDAR both hold the close target: {states:?}"
        );
    }

    /// A body of radius `r` at `centre` (map frame) as the bearing seed reads its cluster:
    /// its centre and the two rim points the LiDAR at `lidar` sees last on either side.
    fn body_cluster(centre: Point2, r: f64, lidar: Point2) -> BearingCluster {
        let away = centre - lidar;
        let d = away.norm();
        let side = Point2::new(-away.y, away.x) * (1.0 / d);
        let tangent = (r / d).asin().cos() * r;
        let back = away * (r * (r / d) / d);
        BearingCluster {
            centre,
            ends: [
                centre - back + side * tangent,
                centre - back - side * tangent,
            ],
        }
    }

    /// The box a body of radius `r` at `centre` fills, seen from the robot at `map_from_base`,
    /// cut by the image's bottom row (the person is closer than where the floor enters view).
    fn cut_box(cam: &CameraIntrinsics, map_from_base: Pose2, centre: Point2, r: f64) -> PixelBox {
        let map_from_cam = map_from_base * cam.base_from_camera_planar();
        let q = map_from_cam.inverse() * centre;
        let (bearing, half) = (q.y.atan2(q.x), (r / q.norm()).asin());
        let u = |a: f64| cam.cx - cam.fx * a.tan();
        PixelBox::new(
            u(bearing + half),
            150.0,
            u(bearing - half),
            cam.height as f64,
        )
    }

    #[test]
    fn a_cut_box_is_not_seeded_by_someone_standing_in_front_of_the_person() {
        // The target 2.2 m ahead of the camera, its box cut at the bottom; a bystander 0.7 m
        // ahead on almost the same bearing hides the target from the LiDAR (the camera, higher
        // up, still sees it). The bystander's cluster is the only one on the box's bearing, but
        // their body is far wider than the box: not the target's seed (it reset the target's
        // EKF onto the bystander, paper-7 seed 14 at 11 s).
        let mut p = Perception::new(PerceptionConfig::default());
        let cam = p.cfg.camera;
        let robot = Pose2::new(1.0, 2.0, 0.3);
        let ahead = |d: f64, lateral: f64| robot * Point2::new(0.2 + d, lateral);
        let (target, bystander) = (ahead(2.2, 0.0), ahead(0.7, 0.05));
        let bbox = cut_box(&cam, robot, target, 0.22);
        let floor = ahead(2.4, 0.0);
        p.person_clusters = vec![body_cluster(bystander, 0.22, robot.translation())];
        assert_eq!(p.cluster_on_bearing(&bbox, robot, floor), None);
        // The target's own cluster, once the LiDAR sees it, is the seed.
        p.person_clusters
            .push(body_cluster(target, 0.22, robot.translation()));
        assert_eq!(p.cluster_on_bearing(&bbox, robot, floor), Some(target));
        // And alone, slightly off its box (a loose detector box, a jittered edge).
        let loose = PixelBox::new(bbox.x_min - 10.0, bbox.y_min, bbox.x_max + 14.0, bbox.y_max);
        p.person_clusters = vec![body_cluster(target, 0.22, robot.translation())];
        assert_eq!(p.cluster_on_bearing(&loose, robot, floor), Some(target));
        let tight = PixelBox::new(bbox.x_min + 10.0, bbox.y_min, bbox.x_max - 10.0, bbox.y_max);
        assert_eq!(p.cluster_on_bearing(&tight, robot, floor), Some(target));
        // A cluster beside the box (the old rule let any within 0.25 m of the ray through).
        p.person_clusters = vec![body_cluster(ahead(2.2, 0.45), 0.22, robot.translation())];
        assert_eq!(p.cluster_on_bearing(&bbox, robot, floor), None);
    }

    #[test]
    fn a_box_cut_at_the_bottom_and_a_side_has_no_bearing_seed() {
        // Cut at the left edge too, the box's middle is not the person's bearing and its width
        // says nothing: no cluster is trusted, whatever lies on that bearing.
        let mut p = Perception::new(PerceptionConfig::default());
        let cam = p.cfg.camera;
        let robot = Pose2::new(0.0, 0.0, 0.0);
        let body = robot * Point2::new(1.6, 0.95);
        let bbox = cut_box(&cam, robot, body, 0.22);
        assert!(
            bbox.x_min < 0.0,
            "the body pokes out of the image's left edge"
        );
        let clipped = PixelBox::new(0.0, bbox.y_min, bbox.x_max, bbox.y_max);
        p.person_clusters = vec![body_cluster(body, 0.22, robot.translation())];
        let floor = robot * Point2::new(2.3, 1.2);
        assert_eq!(p.cluster_on_bearing(&clipped, robot, floor), None);
        // The same body a little to the right, whole in width: seeded by its cluster.
        let body = robot * Point2::new(1.6, 0.6);
        let bbox = cut_box(&cam, robot, body, 0.22);
        assert!(bbox.x_min > 2.0);
        p.person_clusters = vec![body_cluster(body, 0.22, robot.translation())];
        assert_eq!(p.cluster_on_bearing(&bbox, robot, floor), Some(body));
    }

    #[test]
    fn an_image_track_that_jumps_away_from_the_lidar_target_is_let_go() {
        // After the tag, the target's box slides 1.2 m sideways over 1 s (the image tracker
        // followed someone else through a crossing) while the LiDAR keeps seeing the target
        // where it walks. The LiDAR estimate must stay on the target, the camera must not
        // reset it, and the target must let go of the wandering image track.
        // The ghost is someone else: walker 0's motion, another person's appearance.
        let mut w = World::corridor(2, 4);
        let mut ghost = w.walkers[0].clone();
        ghost.appearance = w.walkers[1].appearance.clone();
        w.walkers.truncate(1);
        w.walkers.push(ghost);
        let mut p = Perception::new(PerceptionConfig::default());
        let true_at = |t: f64| Point2::new(3.0 + 0.8 * t, 0.8);
        let mut tagged_id = None;
        let mut worst = 0.0_f64;
        for k in 0..(5 * 80) {
            let t = k as f64 / 80.0;
            // The ghost (what the camera reports) leaves the target from t = 2 s to 3 s.
            let side = ((t - 2.0).clamp(0.0, 1.0)) * -1.2;
            w.walkers[1].start = Point2::new(3.0, 0.8 + side);
            if k % 5 == 0 {
                let hide = if t < 2.0 { [1] } else { [0] };
                let (f, _) = w.frame(t, robot_at(t), &hide);
                p.on_detections(&f, robot_at(t));
            }
            if k % 8 == 0 {
                let sc = w.scan(t, robot_at(t), &[1]);
                p.on_scan(&sc, robot_at(t), &w.grid);
            }
            p.predict_to(Stamp(t));
            if k == 79 {
                tagged_id = Some(tag_walker0(&mut p, &w, t));
            }
            if t >= 1.5 {
                let e = p.target().estimate.expect("target estimate");
                worst = worst.max(e.position.distance(true_at(t)));
            }
        }
        assert!(
            worst < 0.4,
            "the LiDAR estimate left the target: {worst:.2} m"
        );
        assert_ne!(
            p.target().image_track_id,
            tagged_id,
            "the wandering image track is no longer the target's"
        );
    }

    /// Walker 0 (tagged) and a look-alike with the same appearance walk side by side, 0.7 m
    /// apart (nearer than the distractor gallery's 1 m, so it never learns them); the camera
    /// loses both for 3 s, long enough for their image tracks to die, while the LiDAR keeps
    /// both. Whether, 2.5 s after the camera sees them again, the target is on walker 0:
    /// its estimate within 0.3 m of it and its matched detection walker 0's.
    fn side_by_side_look_alike(rule: LidarContinuity, seed: u64) -> bool {
        let mut w = World::corridor(2, seed);
        w.walkers[1].start = w.walkers[0].start - Point2::new(0.0, 0.7);
        w.walkers[1].velocity = w.walkers[0].velocity;
        w.walkers[1].appearance = w.walkers[0].appearance.clone();
        let mut cfg = PerceptionConfig::default();
        cfg.target.lidar_continuity = rule;
        let mut p = Perception::new(cfg);
        let mut who = Vec::new();
        let steps = 7 * 80;
        for k in 0..steps {
            let t = k as f64 / 80.0;
            if k % 5 == 0 {
                let hidden: &[usize] = if (1.5..4.5).contains(&t) {
                    &[0, 1]
                } else {
                    &[]
                };
                let (f, seen) = w.frame(t, robot_at(t), hidden);
                p.on_detections(&f, robot_at(t));
                who = seen;
            }
            if k % 8 == 0 {
                let sc = w.scan(t, robot_at(t), &[]);
                p.on_scan(&sc, robot_at(t), &w.grid);
            }
            p.predict_to(Stamp(t));
            if k == 79 {
                tag_walker0(&mut p, &w, t);
            }
        }
        let r = p.target();
        let end = w.walkers[0].at((steps - 1) as f64 / 80.0);
        r.estimate.is_some_and(|e| e.position.distance(end) < 0.3)
            && r.matched_detection.and_then(|i| who.get(i).copied()) == Some(0)
    }

    #[test]
    fn a_look_alike_beside_the_person_the_lidar_holds_is_not_taken_for_them() {
        let on_target = |rule| {
            (1..=12)
                .filter(|&s| side_by_side_look_alike(rule, s))
                .count()
        };
        let off = on_target(LidarContinuity::Off);
        let prefer = on_target(LidarContinuity::Prefer);
        let require = on_target(LidarContinuity::Require);
        assert_eq!(require, 12, "require: on walker 0 in {require} of 12 seeds");
        // Preferring fails only where the look-alike alone passed on the frame it was taken.
        assert!(prefer >= 11, "prefer: {prefer} of 12");
        // The test can fail: by appearance alone, the look-alike wins some of them.
        assert!(off < prefer, "off: {off} of 12, prefer {prefer}");
    }

    /// The predictor's belief, in one hypothesis (σ 1 m), that walker 0 is where it truly is at `t`.
    fn prior_on_walker0(w: &World, t: f64) -> ReacquisitionPrior {
        ReacquisitionPrior {
            hypotheses: vec![WeightedPoint {
                position: w.walkers[0].at(t),
                weight: 1.0,
                sigma: 1.0,
            }],
        }
    }

    /// When (s) the hidden walker 0 is re-acquired after a 6 s loss (the first instant it has
    /// an image track again), with the target configuration `tweak` made.
    fn reacquired_at(tweak: impl Fn(&mut TargetConfig)) -> Option<f64> {
        let mut w = World::corridor(4, 2);
        let mut cfg = PerceptionConfig::default();
        tweak(&mut cfg.target);
        let mut p = Perception::new(cfg);
        run(&mut p, &mut w, 0.0, 1.0, &[], |_, _| {});
        tag_walker0(&mut p, &w, 1.0 - 1.0 / 80.0);
        run(&mut p, &mut w, 1.0, 8.0, &[0], |_, _| {});
        assert_eq!(p.target().image_track_id, None, "lost during the occlusion");
        let t_back = 9.0;
        p.set_reacquisition_prior(Some(prior_on_walker0(&w, t_back + 0.5)));
        let mut at = None;
        run(&mut p, &mut w, t_back, 2.0, &[], |p, t| {
            if at.is_none() && p.target().image_track_id.is_some() {
                at = Some(t);
            }
        });
        at
    }

    /// The single-frame test (one frame of evidence at the single-frame threshold).
    fn single_frame(c: &mut TargetConfig) {
        c.evidence_frames = 1;
        c.min_mean_appearance = c.min_appearance;
    }

    #[test]
    fn reacquisition_waits_for_consecutive_confirming_frames() {
        let one = reacquired_at(single_frame).expect("re-acquired on the first passing frame");
        let three = reacquired_at(|c| {
            single_frame(c);
            c.confirm_frames = 3;
        })
        .expect("re-acquired after three");
        // Frames come every 5/80 s: three confirming frames take two frame periods more.
        assert!(
            three - one >= 2.0 * 5.0 / 80.0 - 1e-9,
            "one frame: {one:.3} s, three frames: {three:.3} s"
        );
    }

    #[test]
    fn tentative_reacquisition_gathers_evidence_over_frames() {
        let one = reacquired_at(single_frame).expect("re-acquired on the first passing frame");
        let tentative = reacquired_at(|_| {}).expect("re-acquired with the default evidence");
        assert!(
            tentative >= one - 1e-9 && tentative - one < 1.0,
            "one frame: {one:.3} s, tentative: {tentative:.3} s"
        );
        // Asking for 2.5 s of evidence (40 frames at 16 Hz): not within the 2 s shown.
        assert_eq!(reacquired_at(|c| c.evidence_frames = 40), None);
    }

    #[test]
    fn occlusion_coasts_then_reacquires_in_the_prior() {
        let mut w = World::corridor(4, 2);
        let mut p = Perception::new(PerceptionConfig::default());
        run(&mut p, &mut w, 0.0, 1.0, &[], |_, _| {});
        tag_walker0(&mut p, &w, 1.0 - 1.0 / 80.0);
        run(&mut p, &mut w, 1.0, 2.0, &[], |_, _| {});
        assert_eq!(p.target().state, TargetState::Tracking);
        let first_id = p.target().image_track_id.unwrap();
        // Fully hidden from camera and LiDAR for 6 s: coasts, then is pruned (lost).
        let mut states = Vec::new();
        run(&mut p, &mut w, 3.0, 6.0, &[0], |p, _| {
            states.push(p.target().state)
        });
        assert!(states.contains(&TargetState::Coasting));
        assert_eq!(*states.last().unwrap(), TargetState::Lost);
        // The predictor says where it should be now; it reappears there.
        let t_back = 9.0;
        p.set_reacquisition_prior(Some(prior_on_walker0(&w, t_back + 0.5)));
        p.predict_to(Stamp(t_back));
        assert_eq!(p.target().state, TargetState::Searching);
        let mut seen = Vec::new();
        run(&mut p, &mut w, t_back, 2.0, &[], |p, _| {
            seen.push(p.target().state)
        });
        assert!(seen.contains(&TargetState::Reacquired), "{seen:?}");
        assert_eq!(*seen.last().unwrap(), TargetState::Tracking);
        let r = p.target();
        assert_ne!(r.image_track_id, Some(first_id), "a new image track");
        assert!(
            r.estimate
                .unwrap()
                .position
                .distance(w.walkers[0].at(t_back + 2.0 - 1.0 / 80.0))
                < 0.3
        );
    }

    /// Walker 1 is dressed exactly like the target (same true appearance) and walks the other
    /// lane. While the target is hidden the predictor's prior follows the target's true
    /// position; the look-alike must never be taken for it, and the target is re-acquired
    /// when it reappears.
    /// Walker 0 (tagged) is hidden from t = 2 s to 6 s while the prior says it is where
    /// `prior_at` puts it; walker 1 wears walker 0's look when `look_alike`. Returns whether
    /// walker 0 was re-acquired after the occlusion and whether walker 1 was ever taken.
    fn hidden_target_with_prior(
        cfg: PerceptionConfig,
        look_alike: bool,
        prior_at: impl Fn(&World, f64) -> Point2,
    ) -> (bool, bool) {
        let mut w = World::corridor(4, 4);
        if look_alike {
            w.walkers[1].appearance = w.walkers[0].appearance.clone();
        }
        let mut p = Perception::new(cfg);
        run(&mut p, &mut w, 0.0, 1.0, &[], |_, _| {});
        tag_walker0(&mut p, &w, 1.0 - 1.0 / 80.0);
        let mut owner: std::collections::BTreeMap<u64, usize> = Default::default();
        let (mut reacquired, mut other_taken) = (false, false);
        for k in 80..(80 * 9) {
            let t = k as f64 / 80.0;
            let hidden: &[usize] = if (2.0..6.0).contains(&t) { &[0] } else { &[] };
            let tracking = matches!(
                p.target().state,
                TargetState::Tracking | TargetState::Reacquired
            );
            if t >= 2.0 && !(t > 6.0 && tracking) {
                p.set_reacquisition_prior(Some(ReacquisitionPrior {
                    hypotheses: vec![WeightedPoint {
                        position: prior_at(&w, t),
                        weight: 1.0,
                        sigma: 0.8,
                    }],
                }));
            } else {
                p.set_reacquisition_prior(None);
            }
            if k % 5 == 0 {
                let (f, who) = w.frame(t, robot_at(t), hidden);
                p.on_detections(&f, robot_at(t));
                for tr in p
                    .deepsort()
                    .tracks()
                    .iter()
                    .filter(|tr| tr.time_since_update == 0)
                {
                    if let Some(i) = tr.matched_detection {
                        owner.insert(tr.id, who[i]);
                    }
                }
            }
            if k % 8 == 0 {
                let s = w.scan(t, robot_at(t), hidden);
                p.on_scan(&s, robot_at(t), &w.grid);
            }
            p.predict_to(Stamp(t));
            let r = p.target();
            if let Some(id) = r.image_track_id {
                other_taken |= owner.get(&id) == Some(&1);
                if t > 6.0 && owner.get(&id) == Some(&0) && r.state == TargetState::Tracking {
                    reacquired = true;
                }
            }
        }
        (reacquired, other_taken)
    }

    /// A look-alike stands elsewhere while the target is hidden, with the prior at the
    /// target's true position; the look-alike must never be taken for it, and the target is
    /// re-acquired when it reappears — with re-acquisition on appearance alone too.
    #[test]
    fn look_alike_elsewhere_is_never_taken_for_the_hidden_target() {
        for frames in [0, 3] {
            let mut cfg = PerceptionConfig::default();
            cfg.target.appearance_only_frames = frames;
            cfg.target.rejudge_just_reacquired = frames == 0;
            let (reacquired, other) =
                hidden_target_with_prior(cfg, true, |w, t| w.walkers[0].at(t));
            assert!(!other, "look-alike taken ({frames} appearance-only frames)");
            assert!(reacquired, "re-acquired ({frames} appearance-only frames)");
        }
    }

    /// The prior is off (3.5 m behind the person, 4.4 σ): the position test refuses the
    /// target when it reappears, unless re-acquisition may go on appearance alone; 6 m
    /// behind (7.5 σ), beyond `appearance_only_gate_sigmas`, it is refused either way.
    #[test]
    fn a_strong_distinct_look_re_acquires_the_target_the_prior_lost() {
        let far = |w: &World, t: f64| w.walkers[0].at(t) - Point2::new(6.0, 0.0);
        let mut cfg = PerceptionConfig::default();
        cfg.target.appearance_only_frames = 3;
        cfg.target.rejudge_just_reacquired = false;
        assert!(
            !hidden_target_with_prior(cfg, false, far).0,
            "7.5 σ off: refused"
        );
        let behind = |w: &World, t: f64| w.walkers[0].at(t) - Point2::new(3.5, 0.0);
        let (reacquired, _) = hidden_target_with_prior(PerceptionConfig::default(), false, behind);
        assert!(!reacquired, "refused outside the prior's gate by default");
        let mut cfg = PerceptionConfig::default();
        cfg.target.appearance_only_frames = 3;
        cfg.target.rejudge_just_reacquired = false;
        let (reacquired, other) = hidden_target_with_prior(cfg, false, behind);
        assert!(reacquired, "taken back on its look");
        assert!(!other);
    }

    /// Tag walker 0, follow it for 2 s, then (from t = 3 s) walker 0 shows walker 1's
    /// appearance: the person under the target's camera and LiDAR tracks is no longer the
    /// target (what a slide onto a neighbour during an occlusion looks like). Returns the
    /// states from t = 3 s on and the veto count, with the veto set to `frames`.
    fn held_target_changes_look(frames: u32, change: bool) -> (Vec<TargetState>, u64) {
        let mut w = World::corridor(4, 2);
        let mut cfg = PerceptionConfig::default();
        cfg.target.appearance_veto_frames = frames;
        let mut p = Perception::new(cfg);
        run(&mut p, &mut w, 0.0, 1.0, &[], |_, _| {});
        tag_walker0(&mut p, &w, 1.0 - 1.0 / 80.0);
        run(&mut p, &mut w, 1.0, 2.0, &[], |_, _| {});
        assert_eq!(p.target().state, TargetState::Tracking);
        if change {
            w.walkers[0].appearance = w.walkers[1].appearance.clone();
        }
        let mut states = Vec::new();
        run(&mut p, &mut w, 3.0, 3.0, &[], |p, _| {
            states.push(p.target().state)
        });
        (states, p.target_vetoes())
    }

    #[test]
    fn appearance_veto_lets_go_of_a_held_target_that_shows_someone_else() {
        // Off (the default): the stack keeps following whoever its tracks are on.
        let (states, vetoes) = held_target_changes_look(0, true);
        assert_eq!(vetoes, 0);
        assert_eq!(*states.last().unwrap(), TargetState::Tracking);
        // On: let go within a second, and the other person is not re-acquired.
        let (states, vetoes) = held_target_changes_look(8, true);
        assert!(vetoes >= 1, "vetoed");
        let first_unheld = states
            .iter()
            .position(|s| !matches!(s, TargetState::Tracking | TargetState::LidarOnly))
            .expect("let go");
        assert!(first_unheld <= 80, "within 1 s: {first_unheld} steps");
        assert!(
            states[first_unheld..]
                .iter()
                .all(|s| !matches!(s, TargetState::Tracking | TargetState::Reacquired)),
            "the other person is never taken back: {:?}",
            &states[first_unheld..]
        );
    }

    /// With `resume_after_veto`, the report of a vetoed target says where its own look last
    /// vouched for it: the frames just before the change, at walker 0's place then.
    #[test]
    fn after_a_veto_the_loss_is_predicted_from_the_last_vouched_estimate() {
        for resume in [false, true] {
            let mut w = World::corridor(4, 2);
            let mut cfg = PerceptionConfig::default();
            cfg.target.resume_after_veto = resume;
            let mut p = Perception::new(cfg);
            run(&mut p, &mut w, 0.0, 1.0, &[], |_, _| {});
            tag_walker0(&mut p, &w, 1.0 - 1.0 / 80.0);
            run(&mut p, &mut w, 1.0, 2.0, &[], |_, _| {});
            assert_eq!(p.target().lost_from, None, "held: nothing to resume from");
            w.walkers[0].appearance = w.walkers[1].appearance.clone();
            let mut first = None;
            run(&mut p, &mut w, 3.0, 3.0, &[], |p, _| {
                let r = p.target();
                if first.is_none() && r.lost_from.is_some() {
                    first = r.lost_from;
                }
            });
            assert!(p.target_vetoes() >= 1);
            if !resume {
                assert_eq!(first, None, "off: the report carries nothing");
                continue;
            }
            let from = first.expect("the vetoed target reports where to resume from");
            let t = from.stamp.secs();
            assert!(
                (2.9..3.4).contains(&t),
                "vouched just before the change: t = {t}"
            );
            let d = from.person.position.distance(w.walkers[0].at(t));
            assert!(d < 0.5, "at walker 0's place then: {d} m");
        }
    }

    #[test]
    fn appearance_veto_never_lets_go_of_the_true_target() {
        for frames in [4, 8] {
            let (states, vetoes) = held_target_changes_look(frames, false);
            assert_eq!(vetoes, 0, "{frames} frames");
            assert!(
                states.iter().all(|s| *s == TargetState::Tracking),
                "{states:?}"
            );
        }
    }

    #[test]
    fn hostile_input_never_panics_and_time_backwards_is_ignored() {
        let mut w = World::corridor(3, 3);
        let mut p = Perception::new(PerceptionConfig::default());
        run(&mut p, &mut w, 0.0, 1.0, &[], |_, _| {});
        let before = p.people();
        let mut s = w.scan(0.5, robot_at(0.5), &[]);
        p.on_scan(&s, robot_at(0.5), &w.grid);
        assert_eq!(p.people(), before, "an older scan changes nothing");
        s.ranges.iter_mut().step_by(2).for_each(|r| *r = f32::NAN);
        s.stamp = Stamp(f64::NAN);
        p.on_scan(&s, robot_at(1.0), &w.grid);
        let (mut f, _) = w.frame(1.1, robot_at(1.1), &[]);
        f.detections
            .iter_mut()
            .for_each(|d| d.bbox.x_min = f64::NAN);
        p.on_detections(&f, robot_at(1.1));
        p.on_detections(&f, Pose2::new(f64::NAN, 0.0, 0.0));
        p.predict_to(Stamp(f64::INFINITY));
        p.predict_to(Stamp(0.0));
        assert!(p.tag_at_pixel(f64::NAN, 0.0).is_err());
        assert!(p.tag_track(9999).is_err());
        assert!(p.people().iter().all(|t| t.position.is_finite()));
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(48))]
        /// Random interleavings of garbage frames, scans, poses, stamps and tag requests.
        #[test]
        fn random_hostile_sequences_never_panic(seed in proptest::prelude::any::<u64>()) {
            use crate::deepsort::synthetic::SplitMix;
            use tagalong_core::{Detection, PixelBox};
            let mut rng = SplitMix(seed);
            let mut w = World::corridor(3, seed);
            let mut p = Perception::new(PerceptionConfig::default());
            fn pick(rng: &mut SplitMix, x: f64) -> f64 {
                match rng.next_u64() % 10 {
                    0 => f64::NAN,
                    1 => f64::INFINITY,
                    2 => -x,
                    _ => x,
                }
            }
            for k in 0..40 {
                let jitter = rng.uniform() * 0.2 - 0.1;
                let t = pick(&mut rng, k as f64 * 0.05 + jitter);
                let pose = Pose2::new(pick(&mut rng, 0.1 * k as f64), pick(&mut rng, 0.0), pick(&mut rng, 0.1));
                match rng.next_u64() % 4 {
                    0 => {
                        let (mut f, _) = w.frame(k as f64 * 0.05, robot_at(k as f64 * 0.05), &[]);
                        f.stamp = Stamp(t);
                        let extra = Detection {
                            bbox: PixelBox::new(pick(&mut rng, 10.0), pick(&mut rng, 10.0), pick(&mut rng, 50.0), pick(&mut rng, 200.0)),
                            score: pick(&mut rng, 0.5),
                            class_id: 0,
                            embedding: if rng.uniform() < 0.5 { None } else { Some(vec![pick(&mut rng, 1.0) as f32; 7]) },
                        };
                        f.detections.push(extra);
                        p.on_detections(&f, pose);
                    }
                    1 => {
                        let mut s = w.scan(k as f64 * 0.05, robot_at(k as f64 * 0.05), &[]);
                        s.stamp = Stamp(t);
                        for r in s.ranges.iter_mut() {
                            *r = pick(&mut rng, *r as f64) as f32;
                        }
                        p.on_scan(&s, pose, &w.grid);
                    }
                    2 => p.predict_to(Stamp(t)),
                    _ => {
                        let _ = p.tag_at_pixel(pick(&mut rng, 640.0), pick(&mut rng, 500.0));
                        let _ = p.tag_track(rng.next_u64() % 5);
                        p.set_reacquisition_prior(Some(ReacquisitionPrior {
                            hypotheses: vec![WeightedPoint { position: Point2::new(pick(&mut rng, 3.0), 0.0), weight: 1.0, sigma: pick(&mut rng, 0.5) }],
                        }));
                    }
                }
                for person in p.people() {
                    proptest::prop_assert!(person.position.is_finite());
                }
                let _ = p.target();
            }
        }
    }
}
