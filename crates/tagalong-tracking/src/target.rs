//! The tagged target's state machine and its re-acquisition test (paper §III-B, §III-C).
//!
//! States (transitions in `docs/tracking.md`): `Untagged` until the operator tags;
//! `Tracking` while both the camera (the target's image track) and the LiDAR (its EKF) are
//! fresh; `LidarOnly` when only the LiDAR is, and has been without a break since the camera
//! last saw the target (after a coast, a LiDAR pick-up alone stays `Coasting` until the camera
//! confirms it: a coasting track grabs passers-by); `Coasting` when the EKF runs on prediction
//! alone (camera resets only); `Lost` when the EKF was pruned; `Searching` while lost and the
//! predictor hands in a [`ReacquisitionPrior`]; `Reacquired` for one report after a new
//! image track passed the re-acquisition test, then `Tracking`.
//!
//! Re-acquisition needs appearance AND position: the mean of the top-k cosine similarities
//! between the candidate's features and the target's gallery, and the candidate's ground
//! position inside the prior (in sigmas of its nearest hypothesis) or, with no prior, inside
//! the coasting EKF's gate. A look-alike in the wrong place is refused.

use crate::people::CHI2_99_2DOF;
use crate::person_ekf::{PersonBelief, PersonEkf};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use tagalong_core::{Point2, ReacquisitionPrior, Stamp, TrackedPerson};

/// The target's named states.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum TargetState {
    Untagged,
    Tracking,
    LidarOnly,
    Coasting,
    Lost,
    Searching,
    Reacquired,
}

/// Target parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TargetConfig {
    /// The camera counts as lost after this long without a detection of the target, s.
    /// Default 0.5 (≈8 frames at 16 Hz).
    pub camera_timeout: f64,
    /// The LiDAR counts as lost after this long without a cluster update, s. Default 0.35
    /// (three missed 10 Hz scans).
    pub lidar_timeout: f64,
    /// Target gallery size (features). Default 100.
    pub gallery_budget: usize,
    /// Appearance score: mean of the top-k similarities. Default k = 10.
    pub top_k: usize,
    /// The candidate's most recent features used. Default 5.
    pub candidate_features: usize,
    /// Minimum appearance score. Default 0.88, from the simulator's embedding model with a
    /// 100-feature gallery (`tests/sim_embeddings.rs`): same person p1 0.890 / median 0.925,
    /// others median 0.826 / p95 0.879 / p99 0.891; look-alikes (median 0.891) pass about
    /// half the time, which is why position must agree too.
    pub min_appearance: f64,
    /// Minimum appearance score when no position check is possible (lost, no prior).
    /// Default 0.90 (about the same person's 5th percentile).
    pub min_appearance_blind: f64,
    /// Position gate against the prior, in sigmas of the nearest hypothesis. Default 3.0.
    pub prior_gate_sigmas: f64,
    /// Position gate against the coasting EKF (squared Mahalanobis). Default χ²₀.₉₉(2).
    pub ekf_gate_chi2: f64,
    /// A new image track must pass the re-acquisition test on this many consecutive camera
    /// frames before it is taken as the target. Default 1: in the closed loop with the
    /// truth-following driver, 3 lowered re-acquisition (58.6 → 52.6 %) without fewer ID
    /// switches (docs/benchmarks.md).
    pub confirm_frames: u32,
}

impl Default for TargetConfig {
    fn default() -> Self {
        Self {
            camera_timeout: 0.5,
            lidar_timeout: 0.35,
            gallery_budget: 100,
            top_k: 10,
            candidate_features: 5,
            min_appearance: 0.88,
            min_appearance_blind: 0.90,
            prior_gate_sigmas: 3.0,
            ekf_gate_chi2: CHI2_99_2DOF,
            confirm_frames: 1,
        }
    }
}

/// Where the position evidence for a candidate came from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum PositionEvidence {
    /// Distance to the prior's nearest hypothesis, sigmas.
    Prior { sigmas: f64 },
    /// Squared Mahalanobis distance to the coasting EKF.
    Ekf { mahalanobis2: f64 },
    /// No prior and no EKF: appearance alone, with the stricter threshold.
    None,
}

/// The re-acquisition verdict for one candidate (a value, so it can be logged and shown).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ReacquisitionDecision {
    pub appearance: f64,
    pub position: PositionEvidence,
    pub accepted: bool,
}

/// Mean of the `k` largest cosine similarities between any candidate feature and any gallery
/// feature (NaN-free; `None` if nothing comparable).
pub fn appearance_score<'g>(
    candidate: &[&[f32]],
    gallery: impl Iterator<Item = &'g [f32]> + Clone,
    k: usize,
) -> Option<f64> {
    let mut sims: Vec<f64> = candidate
        .iter()
        .flat_map(|c| {
            gallery
                .clone()
                .filter_map(move |g| crate::deepsort::cosine_similarity(c, g))
        })
        .filter(|s| s.is_finite())
        .collect();
    if sims.is_empty() {
        return None;
    }
    sims.sort_by(|a, b| b.total_cmp(a));
    let k = k.clamp(1, sims.len());
    Some(sims[..k].iter().sum::<f64>() / k as f64)
}

/// The target: its tag, gallery, bindings and state. The caller (perception) feeds events.
#[derive(Debug, Clone)]
pub struct TargetTracker {
    pub config: TargetConfig,
    pub state: TargetState,
    tagged: bool,
    /// Image track currently carrying the target.
    pub image_track_id: Option<u64>,
    /// LiDAR person track carrying the target.
    pub person_id: Option<u64>,
    pub last_camera: Option<Stamp>,
    pub last_lidar: Option<Stamp>,
    pub matched_detection: Option<usize>,
    prior: Option<ReacquisitionPrior>,
    gallery: VecDeque<Vec<f32>>,
    reacquired_pending: bool,
    /// False from the moment the LiDAR track coasted until the camera saw the target again:
    /// a coasting track that picks up a cluster without the camera may have picked up a
    /// passer-by, so it is not trusted as `LidarOnly` until then.
    lidar_confirmed: bool,
}

impl TargetTracker {
    pub fn new(config: TargetConfig) -> Self {
        Self {
            config,
            state: TargetState::Untagged,
            tagged: false,
            image_track_id: None,
            person_id: None,
            last_camera: None,
            last_lidar: None,
            matched_detection: None,
            prior: None,
            gallery: VecDeque::new(),
            reacquired_pending: false,
            lidar_confirmed: true,
        }
    }

    pub fn is_tagged(&self) -> bool {
        self.tagged
    }

    /// Tag an image track (and, if known, its LiDAR track); the gallery restarts from
    /// `features`.
    pub fn tag<'a>(
        &mut self,
        image_track_id: u64,
        person_id: Option<u64>,
        features: impl Iterator<Item = &'a [f32]>,
    ) {
        self.tagged = true;
        self.image_track_id = Some(image_track_id);
        self.person_id = person_id;
        self.gallery.clear();
        for f in features {
            self.add_feature(f);
        }
        self.reacquired_pending = false;
        self.lidar_confirmed = true;
        self.state = TargetState::Tracking;
    }

    pub fn add_feature(&mut self, f: &[f32]) {
        self.gallery.push_back(f.to_vec());
        while self.gallery.len() > self.config.gallery_budget {
            self.gallery.pop_front();
        }
    }

    /// Appearance score of a candidate's features against the gallery (mean of the top-k
    /// similarities).
    pub fn appearance_of(&self, features: &[&[f32]]) -> Option<f64> {
        appearance_score(
            features,
            self.gallery.iter().map(|v| v.as_slice()),
            self.config.top_k,
        )
    }

    pub fn gallery_len(&self) -> usize {
        self.gallery.len()
    }

    pub fn set_prior(&mut self, prior: Option<ReacquisitionPrior>) {
        self.prior = prior.filter(|p| !p.hypotheses.is_empty());
    }

    pub fn prior(&self) -> Option<&ReacquisitionPrior> {
        self.prior.as_ref()
    }

    /// Decide whether a candidate (its recent features, its ground position in the map frame)
    /// is the target. `coasting` is the target's EKF belief, if it still lives.
    pub fn evaluate_candidate(
        &self,
        features: &[&[f32]],
        ground: Point2,
        coasting: Option<(&PersonEkf, &PersonBelief)>,
    ) -> ReacquisitionDecision {
        let appearance = self.appearance_of(features).unwrap_or(f64::NEG_INFINITY);
        let position = match (&self.prior, coasting) {
            _ if !ground.is_finite() => PositionEvidence::Prior {
                sigmas: f64::INFINITY,
            },
            (Some(p), _) => PositionEvidence::Prior {
                sigmas: p.nearest_sigmas(ground).unwrap_or(f64::INFINITY),
            },
            (None, Some((ekf, b))) => PositionEvidence::Ekf {
                mahalanobis2: ekf.mahalanobis2(b, ground),
            },
            (None, None) => PositionEvidence::None,
        };
        let accepted = match position {
            PositionEvidence::Prior { sigmas } => {
                sigmas <= self.config.prior_gate_sigmas && appearance >= self.config.min_appearance
            }
            PositionEvidence::Ekf { mahalanobis2 } => {
                mahalanobis2 <= self.config.ekf_gate_chi2
                    && appearance >= self.config.min_appearance
            }
            PositionEvidence::None => appearance >= self.config.min_appearance_blind,
        };
        ReacquisitionDecision {
            appearance,
            position,
            accepted,
        }
    }

    /// A new image track was accepted as the target.
    pub fn reacquire(&mut self, image_track_id: u64) {
        self.image_track_id = Some(image_track_id);
        self.reacquired_pending = true;
    }

    /// The next sensor input ends the transient `Reacquired` state (so it is reported from
    /// the accepting frame until the next frame or scan).
    pub fn end_transient(&mut self) {
        self.reacquired_pending = false;
    }

    /// Recompute the state at `now` from the freshness of camera and LiDAR.
    pub fn refresh(&mut self, now: Stamp) {
        if !self.tagged {
            self.state = TargetState::Untagged;
            return;
        }
        if self.reacquired_pending {
            self.state = TargetState::Reacquired;
            return;
        }
        let fresh = |t: Option<Stamp>, timeout: f64| t.is_some_and(|t| now.since(t) <= timeout);
        let cam =
            self.image_track_id.is_some() && fresh(self.last_camera, self.config.camera_timeout);
        let lidar = fresh(self.last_lidar, self.config.lidar_timeout);
        if self.person_id.is_none() || !lidar {
            self.lidar_confirmed = false;
        } else if cam {
            self.lidar_confirmed = true;
        }
        self.state = match (self.person_id.is_some(), lidar, cam) {
            (true, true, true) => TargetState::Tracking,
            (true, true, false) if self.lidar_confirmed => TargetState::LidarOnly,
            // Picked up again by the LiDAR alone after a coast: unconfirmed, still coasting.
            (true, true, false) => TargetState::Coasting,
            (true, false, _) => TargetState::Coasting,
            (false, _, _) if self.prior.is_some() => TargetState::Searching,
            (false, _, _) => TargetState::Lost,
        };
    }
}

/// What the runtime reads about the target.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TargetReport {
    pub state: TargetState,
    /// The target's EKF as a tracked person (None when untagged or lost).
    pub estimate: Option<TrackedPerson>,
    pub image_track_id: Option<u64>,
    pub last_lidar_update: Option<Stamp>,
    pub last_camera_update: Option<Stamp>,
    /// Index in the latest `DetectionFrame` of the detection that fed the target.
    pub matched_detection: Option<usize>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::deepsort::synthetic::{appearances, observe, SplitMix};
    use crate::person_ekf::PersonEkfConfig;
    use tagalong_core::WeightedPoint;

    fn tagged_target(rng: &mut SplitMix, app: &[f64]) -> TargetTracker {
        let mut t = TargetTracker::new(TargetConfig::default());
        let feats: Vec<Vec<f32>> = (0..100).map(|_| observe(rng, app)).collect();
        t.tag(1, Some(1), feats.iter().map(|v| v.as_slice()));
        t
    }

    fn features(rng: &mut SplitMix, app: &[f64]) -> Vec<Vec<f32>> {
        (0..5).map(|_| observe(rng, app)).collect()
    }

    #[test]
    fn appearance_score_separates_people() {
        let mut rng = SplitMix(11);
        let app = appearances(&mut rng, 8);
        let t = tagged_target(&mut rng, &app[0]);
        let (mut worst_same, mut best_other) = (1.0f64, 0.0f64);
        let (mut ms, mut mo, mut n) = (0.0, 0.0, 0.0);
        for _ in 0..30 {
            let f = features(&mut rng, &app[0]);
            let r: Vec<&[f32]> = f.iter().map(|v| v.as_slice()).collect();
            let s = appearance_score(&r, t.gallery.iter().map(|v| v.as_slice()), 10).unwrap();
            worst_same = worst_same.min(s);
            ms += s;
            for a in &app[1..] {
                let f = features(&mut rng, a);
                let r: Vec<&[f32]> = f.iter().map(|v| v.as_slice()).collect();
                let s = appearance_score(&r, t.gallery.iter().map(|v| v.as_slice()), 10).unwrap();
                best_other = best_other.max(s);
                mo += s;
            }
            n += 1.0;
        }
        println!(
            "top-10 score: same mean {:.3} min {worst_same:.3}; others mean {:.3} max {best_other:.3}",
            ms / n,
            mo / (7.0 * n)
        );
        let th = TargetConfig::default().min_appearance;
        assert!(worst_same > th, "the same person always passes");
        assert!(
            mo / (7.0 * n) < th - 0.03,
            "others fall well short on average"
        );
    }

    #[test]
    fn look_alike_in_the_wrong_place_is_refused() {
        let mut rng = SplitMix(5);
        let app = appearances(&mut rng, 2);
        let mut t = tagged_target(&mut rng, &app[0]);
        t.set_prior(Some(ReacquisitionPrior {
            hypotheses: vec![WeightedPoint {
                position: Point2::new(10.0, 0.0),
                weight: 1.0,
                sigma: 0.5,
            }],
        }));
        // Same appearance as the target (the worst look-alike), 4 m from the belief.
        let f = features(&mut rng, &app[0]);
        let r: Vec<&[f32]> = f.iter().map(|v| v.as_slice()).collect();
        let d = t.evaluate_candidate(&r, Point2::new(14.0, 0.0), None);
        assert!(d.appearance >= t.config.min_appearance, "{d:?}");
        assert!(!d.accepted, "{d:?}");
        // And a different person where the belief says is refused on appearance.
        let f = features(&mut rng, &app[1]);
        let r: Vec<&[f32]> = f.iter().map(|v| v.as_slice()).collect();
        assert!(
            !t.evaluate_candidate(&r, Point2::new(10.2, 0.1), None)
                .accepted
        );
    }

    #[test]
    fn true_target_in_the_prior_is_accepted() {
        let mut rng = SplitMix(6);
        let app = appearances(&mut rng, 2);
        let mut t = tagged_target(&mut rng, &app[0]);
        t.set_prior(Some(ReacquisitionPrior {
            hypotheses: vec![
                WeightedPoint {
                    position: Point2::new(10.0, 0.0),
                    weight: 0.6,
                    sigma: 0.8,
                },
                WeightedPoint {
                    position: Point2::new(6.0, 4.0),
                    weight: 0.4,
                    sigma: 0.8,
                },
            ],
        }));
        let f = features(&mut rng, &app[0]);
        let r: Vec<&[f32]> = f.iter().map(|v| v.as_slice()).collect();
        assert!(
            t.evaluate_candidate(&r, Point2::new(6.5, 4.6), None)
                .accepted
        );
    }

    #[test]
    fn without_prior_the_coasting_ekf_gates_position() {
        let mut rng = SplitMix(8);
        let app = appearances(&mut rng, 1);
        let t = tagged_target(&mut rng, &app[0]);
        let ekf = PersonEkf::new(PersonEkfConfig::default());
        let b = ekf.predict(&ekf.init(Point2::new(3.0, 0.0)), 1.0);
        let f = features(&mut rng, &app[0]);
        let r: Vec<&[f32]> = f.iter().map(|v| v.as_slice()).collect();
        assert!(
            t.evaluate_candidate(&r, Point2::new(3.5, 0.3), Some((&ekf, &b)))
                .accepted
        );
        assert!(
            !t.evaluate_candidate(&r, Point2::new(7.0, 0.0), Some((&ekf, &b)))
                .accepted
        );
    }

    #[test]
    fn state_follows_sensor_freshness() {
        let mut t = TargetTracker::new(TargetConfig::default());
        t.refresh(Stamp(0.0));
        assert_eq!(t.state, TargetState::Untagged);
        t.tag(4, Some(2), std::iter::empty());
        t.last_camera = Some(Stamp(0.0));
        t.last_lidar = Some(Stamp(0.0));
        t.refresh(Stamp(0.1));
        assert_eq!(t.state, TargetState::Tracking);
        t.refresh(Stamp(0.4));
        assert_eq!(t.state, TargetState::Coasting);
        // The LiDAR picks a cluster up again, the camera has not seen the target since before
        // the coast: unconfirmed, still coasting.
        t.last_lidar = Some(Stamp(0.6));
        t.refresh(Stamp(0.7));
        assert_eq!(t.state, TargetState::Coasting);
        // The camera confirms it; from then on the LiDAR alone holds it.
        t.last_camera = Some(Stamp(0.75));
        t.last_lidar = Some(Stamp(0.8));
        t.refresh(Stamp(0.8));
        assert_eq!(t.state, TargetState::Tracking);
        t.last_lidar = Some(Stamp(1.5));
        t.refresh(Stamp(1.5));
        assert_eq!(t.state, TargetState::LidarOnly);
        t.person_id = None;
        t.refresh(Stamp(6.0));
        assert_eq!(t.state, TargetState::Lost);
        t.set_prior(Some(ReacquisitionPrior {
            hypotheses: vec![WeightedPoint {
                position: Point2::ZERO,
                weight: 1.0,
                sigma: 1.0,
            }],
        }));
        t.refresh(Stamp(6.1));
        assert_eq!(t.state, TargetState::Searching);
        t.reacquire(9);
        t.person_id = Some(3);
        t.last_camera = Some(Stamp(6.2));
        t.last_lidar = Some(Stamp(6.2));
        t.refresh(Stamp(6.2));
        assert_eq!(t.state, TargetState::Reacquired);
        t.refresh(Stamp(6.21));
        assert_eq!(
            t.state,
            TargetState::Reacquired,
            "held until the next sensor input"
        );
        t.end_transient();
        t.refresh(Stamp(6.25));
        assert_eq!(t.state, TargetState::Tracking);
    }
}
