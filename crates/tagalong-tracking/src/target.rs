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

use crate::deepsort::{unit_embedding, DeepSort, ImageTrack};
use crate::people::{PeopleTracker, PersonTrack, Seed, CHI2_99_2DOF};
use crate::person_ekf::{PersonBelief, PersonEkf};
use rustc_hash::{FxHashMap, FxHasher};
use serde::{Deserialize, Serialize};
use std::cell::RefCell;
use std::collections::VecDeque;
use std::hash::{Hash, Hasher};
use tagalong_core::{DetectionFrame, Point2, ReacquisitionPrior, Stamp, TrackedPerson};

/// A camera seed farther than this from the target's LiDAR-measured estimate disagrees with
/// it: its features do not enter the gallery, m (one body width plus localisation error).
const CAMERA_LIDAR_AGREEMENT_M: f64 = 0.6;
/// Farther than this, the image track has jumped to someone else and the target lets go of
/// it, m (the paper's reset distance: closer, a homography seed at range is just noisy).
const CAMERA_LIDAR_JUMP_M: f64 = 1.0;

/// A camera frame's floor seed with the detection it came from.
#[derive(Debug, Clone, Copy)]
pub(crate) struct FrameSeed {
    pub seed: Seed,
    pub detection: usize,
    /// False when the box was cut by the image's bottom edge and no LiDAR cluster lay on its
    /// bearing: the feet are out of view, so the floor point is only a bound on the range.
    pub reliable: bool,
}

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
    /// While the target's EKF still lives (coasting, not yet pruned), a re-acquisition
    /// candidate must lie inside the EKF's gate (`ekf_gate_chi2`) as well as inside the
    /// prior: the prior is a belief about a target nobody measures, the EKF was measuring
    /// it moments ago. Default true (`false` = the prior alone, the session-3 test).
    pub gate_by_coasting_ekf: bool,
    /// Tentative re-acquisition: a candidate image track is taken as the target only after
    /// it passed the position test on this many camera frames (not necessarily
    /// consecutive; a failed position test restarts it) with the mean of its per-frame
    /// appearance scores ≥ `min_mean_appearance`: one lucky frame of a passer-by is not
    /// enough. Default 1 (the single-frame test): 3 frames cost re-acquisition in the closed
    /// loop on the tuning seeds (map 61.7 % → 46.3 %, docs/results/identity-session4.md);
    /// kept switchable for ablation.
    pub evidence_frames: u32,
    /// Minimum mean appearance score over the `evidence_frames` frames. Default 0.88, the
    /// single-frame threshold: an absolute score depends on the gallery's size (a young
    /// gallery scores its own person 0.87–0.89 in the corridor fixture, a full one ≈0.925),
    /// so look-alikes are told apart by the distractor margin, not by a higher threshold.
    pub min_mean_appearance: f64,
    /// While held: when the target's image track (scoring ≥ `min_appearance` over its latest
    /// `candidate_features` features) is seen more than 0.6 m from the target's LiDAR track
    /// and another fresh LiDAR person track lies within 0.6 m of the camera point, the
    /// LiDAR track slid onto a neighbour in a crossing: the target moves to the track under
    /// the camera point instead of resetting its own. Default true.
    pub rebind_to_camera_track: bool,
    /// Distractor gallery budget (features; 0 = off). While the target is held and seen,
    /// the features of other people in the same frame, at least
    /// `distractor_min_distance_m` from it, that score ≥ `distractor_min_appearance`
    /// against the target's gallery (look-alikes) are kept as negatives. Default 100.
    pub distractor_budget: usize,
    /// Minimum distance from the target's camera point for another person's features to
    /// enter the distractor gallery, m. Default 1.0 (the paper's reset distance).
    pub distractor_min_distance_m: f64,
    /// Only people this much like the target become distractors. Default 0.85 (the
    /// simulator's others p95 ≈ 0.88: look-alikes and the few others close to them).
    pub distractor_min_appearance: f64,
    /// With a non-empty distractor gallery, a re-acquisition candidate must score at least
    /// this much higher against the target's gallery than against the distractors. The
    /// common noise of a crop (blur, occlusion) cancels in the difference: with the
    /// simulator's embeddings and 5 features, the target's margin is +0.023…+0.044
    /// (p5…p95), a look-alike's −0.030…−0.008. Default 0.005.
    pub min_distractor_margin: f64,
    /// Appearance veto while held (0 = off; default 8, on since it won on the paper suite's
    /// held-out seeds 1–24 for `map` and `belief`, docs/results/reacq-session6.md):
    /// the target lets go of its image track and LiDAR track after this many consecutive
    /// camera frames on which the person it holds — its own image track, or, while only the
    /// LiDAR holds it, the image track seen within 0.6 m of its LiDAR estimate — does not
    /// look like the target (see `veto_max_appearance`, `veto_max_margin`). A held target can
    /// slide onto a neighbour during an occlusion with camera and LiDAR agreeing (both on the
    /// neighbour), and nothing else ever checks it; the stack then follows the wrong person
    /// while reporting `Tracking`/`LidarOnly`. Frames at 16 Hz: 8 ≈ 0.5 s.
    pub appearance_veto_frames: u32,
    /// A held frame counts against the target when the appearance over the image track's
    /// latest `candidate_features` features is below this. Default 0.86: under the same
    /// person's p1 (0.890) and a young gallery's 0.87, above the others' median (0.826).
    pub veto_max_appearance: f64,
    /// …or when its distractor margin (target gallery minus distractors) is below this.
    /// Default 0.0: the target's 5-feature margin is +0.023…+0.044 (p5…p95), a known
    /// look-alike's −0.030…−0.008.
    pub veto_max_margin: f64,
    /// After the appearance veto lets go of the target, predict the loss from the last
    /// estimate its own look vouched for (the latest frame on which camera and LiDAR agreed
    /// and the person looked like the target), not from the neighbour it slid onto.
    /// [`TargetReport::lost_from`] carries it. Default false.
    pub resume_after_veto: bool,
    /// Re-acquisition ignores the target's LiDAR track while the LiDAR alone has kept
    /// measuring it since the camera last confirmed it (state `Coasting` with fresh LiDAR):
    /// such a track has likely picked up a passer-by, and its tight gate
    /// (`gate_by_coasting_ekf`) would refuse the target wherever it reappears. Only a track
    /// that truly coasts (no LiDAR) keeps gating. Default false.
    pub ignore_unconfirmed_lidar_track: bool,
    /// Re-acquisition on appearance alone (0 = off, the default): a candidate that fails the
    /// position test is still taken after this many consecutive camera frames on which it
    /// scores ≥ `min_appearance_blind` and its distractor margin is ≥
    /// `appearance_only_margin`. Once the prior has lost the person, it would otherwise
    /// refuse the target wherever it reappears — stricter than having no prior at all,
    /// which accepts on `min_appearance_blind` alone.
    pub appearance_only_frames: u32,
    /// Distractor margin the appearance-only test needs (with an empty distractor gallery,
    /// the test needs no margin). Default 0.01: the target's 5-feature margin is
    /// +0.023…+0.044 (p5…p95), a known look-alike's −0.030…−0.008.
    pub appearance_only_margin: f64,
    /// …and it must stand within this many sigmas of the prior's nearest hypothesis (the
    /// prior may be off, not wholly wrong: an identical look-alike elsewhere in the building
    /// is still refused). Default 6.
    pub appearance_only_gate_sigmas: f64,
    /// A candidate the re-acquisition test has just taken is judged again, on the same frame,
    /// on its latest feature alone (the test for an image track coming back after the camera
    /// went stale). That second, one-feature test undoes acceptances the test over
    /// `candidate_features` features made. False skips it for the track just taken.
    /// Default true.
    pub rejudge_just_reacquired: bool,
    /// Motion continuity in re-acquisition, while the LiDAR holds the target on its own (its
    /// track freshly measured, and vouched for by the camera since the LiDAR last kept it
    /// alone: state `LidarOnly`). See [`LidarContinuity`]. Default `off`.
    pub lidar_continuity: LidarContinuity,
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
            gate_by_coasting_ekf: true,
            evidence_frames: 1,
            min_mean_appearance: 0.88,
            rebind_to_camera_track: true,
            distractor_budget: 100,
            distractor_min_distance_m: 1.0,
            distractor_min_appearance: 0.85,
            min_distractor_margin: 0.005,
            appearance_veto_frames: 8,
            veto_max_appearance: 0.86,
            veto_max_margin: 0.0,
            resume_after_veto: false,
            ignore_unconfirmed_lidar_track: false,
            appearance_only_frames: 0,
            appearance_only_margin: 0.01,
            appearance_only_gate_sigmas: 6.0,
            rejudge_just_reacquired: true,
            lidar_continuity: LidarContinuity::Off,
        }
    }
}

/// How re-acquiring an image track treats the target's own LiDAR track while the LiDAR holds
/// the target on its own (`TargetConfig::lidar_continuity`). Without a rule the best-looking
/// candidate anywhere inside the gates wins, and a look-alike a step beside the person the
/// LiDAR holds (look-alikes score 0.83–0.89 against the target's 0.87–0.92) can outscore them
/// and pull the target's LiDAR track onto itself.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LidarContinuity {
    /// The best-looking candidate inside the gates (the behaviour before session 15).
    #[default]
    Off,
    /// A passing candidate on the target's LiDAR track (within 0.6 m) is taken before any
    /// candidate elsewhere; the best-looking of each.
    Prefer,
    /// Only a candidate on the target's LiDAR track is eligible. A LiDAR track that slid onto
    /// someone else is let go by the appearance veto (`appearance_veto_frames`) or goes stale,
    /// and the test is open again.
    Require,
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
    /// Whether the position test alone passed (the prior's and, if configured, the coasting
    /// EKF's gate; with no position evidence, true).
    pub position_ok: bool,
    /// Appearance against the target's gallery minus against the distractor gallery (None
    /// while the distractor gallery is empty).
    pub margin: Option<f64>,
    /// Whether this frame's test passed (position and appearance).
    pub accepted: bool,
    /// Whether it passed the appearance-only test (`appearance_only_frames`) this frame.
    #[serde(default)]
    pub appearance_only: bool,
}

/// Mean of the `k` largest cosine similarities between any candidate feature and any gallery
/// feature (NaN-free; `None` if nothing comparable).
pub fn appearance_score<'g>(
    candidate: &[&[f32]],
    gallery: impl Iterator<Item = &'g [f32]> + Clone,
    k: usize,
) -> Option<f64> {
    use crate::deepsort::{cosine_with_norms, squared_norm};
    // Every pair's `cosine_similarity`, each vector's norm summed once.
    let gallery: Vec<(&[f32], f64)> = gallery.map(|g| (g, squared_norm(g))).collect();
    let mut sims: Vec<f64> = Vec::with_capacity(candidate.len() * gallery.len());
    for c in candidate {
        let cc = squared_norm(c);
        sims.extend(
            gallery
                .iter()
                .filter_map(|&(g, gg)| cosine_with_norms(c, g, cc, gg))
                .filter(|s| s.is_finite()),
        );
    }
    top_k_mean(&mut sims, k)
}

/// The mean of the `k` largest of `sims` (at least one), summed from the largest down (the
/// order a full descending sort gives; values equal under `total_cmp` have the same bits);
/// `None` when empty.
fn top_k_mean(sims: &mut [f64], k: usize) -> Option<f64> {
    if sims.is_empty() {
        return None;
    }
    let k = k.clamp(1, sims.len());
    if k < sims.len() {
        sims.select_nth_unstable_by(k - 1, |a, b| b.total_cmp(a));
    }
    let top = &mut sims[..k];
    top.sort_unstable_by(|a, b| b.total_cmp(a));
    Some(top.iter().sum::<f64>() / k as f64)
}

/// A bounded gallery of features, each with an id (unique over the tracker's life, for
/// [`SimilarityMemo`]) and its squared norm, oldest first.
#[derive(Debug, Clone, Default)]
struct Gallery {
    features: VecDeque<(Vec<f32>, u64, f64)>,
}

impl Gallery {
    fn push(&mut self, f: &[f32], id: u64, budget: usize) {
        self.features
            .push_back((f.to_vec(), id, crate::deepsort::squared_norm(f)));
        while self.features.len() > budget {
            self.features.pop_front();
        }
    }

    fn clear(&mut self) {
        self.features.clear();
    }

    fn len(&self) -> usize {
        self.features.len()
    }

    #[cfg(test)]
    fn slices(&self) -> impl Iterator<Item = &[f32]> + Clone {
        self.features.iter().map(|(f, _, _)| f.as_slice())
    }
}

/// A candidate feature the memo knows: its bits, its id and its squared norm.
type Interned = (Box<[u32]>, u64, f64);

/// At most this many remembered pairs (then the memo starts over).
const MEMO_MAX_PAIRS: usize = 1 << 16;

/// The similarities [`appearance_score`] computes, remembered: the veto and re-acquisition
/// score a candidate's latest features against a gallery every frame, and from one frame to
/// the next both change by about one feature, so most pairs come back. A candidate feature
/// is known by its exact bits (hashed, then compared in full), a gallery feature by its id;
/// a remembered value is the one `cosine_with_norms` gives for that pair, so scores are the
/// same bit for bit (test `the_memo_scores_as_appearance_score_bit_for_bit`). Starting over
/// when full only costs recomputation.
#[derive(Debug, Clone, Default)]
struct SimilarityMemo {
    /// Hash of a candidate feature's bits → the features with that hash.
    candidates: FxHashMap<u64, Vec<Interned>>,
    next_id: u64,
    /// (candidate id, gallery feature id) → `cosine_with_norms`.
    pairs: FxHashMap<(u64, u64), Option<f64>>,
}

impl SimilarityMemo {
    /// [`appearance_score`]`(candidate, gallery, k)`, bit for bit.
    fn score(&mut self, candidate: &[&[f32]], gallery: &Gallery, k: usize) -> Option<f64> {
        use crate::deepsort::cosine_with_norms;
        if self.pairs.len() + candidate.len() * gallery.len() > MEMO_MAX_PAIRS {
            self.pairs.clear();
            self.candidates.clear();
        }
        let mut sims = Vec::with_capacity(candidate.len() * gallery.len());
        for c in candidate {
            let (cid, cc) = self.intern(c);
            for (g, gid, gg) in &gallery.features {
                let s = *self
                    .pairs
                    .entry((cid, *gid))
                    .or_insert_with(|| cosine_with_norms(c, g, cc, *gg));
                sims.extend(s.filter(|s| s.is_finite()));
            }
        }
        top_k_mean(&mut sims, k)
    }

    /// The id and squared norm of a candidate feature, by its bits.
    fn intern(&mut self, f: &[f32]) -> (u64, f64) {
        let mut h = FxHasher::default();
        f.len().hash(&mut h);
        for x in f {
            h.write_u32(x.to_bits());
        }
        let same = self.candidates.entry(h.finish()).or_default();
        if let Some((_, id, norm)) = same.iter().find(|(bits, _, _)| {
            bits.len() == f.len() && bits.iter().zip(f).all(|(b, x)| *b == x.to_bits())
        }) {
            return (*id, *norm);
        }
        self.next_id += 1;
        let norm = crate::deepsort::squared_norm(f);
        same.push((f.iter().map(|x| x.to_bits()).collect(), self.next_id, norm));
        (self.next_id, norm)
    }
}

/// Per-image-track evidence after a frame: `fresh`, the evidence of the tracks seen in it,
/// after what `kept` holds for the tracks not seen (still alive); a track seen without
/// fresh evidence loses its old.
fn carry_over<T>(kept: &mut Vec<(u64, T)>, fresh: Vec<(u64, T)>, seen: &[u64], ds: &DeepSort) {
    let old = std::mem::take(kept)
        .into_iter()
        .filter(|(id, _)| !seen.contains(id) && ds.track(*id).is_some());
    *kept = old.chain(fresh).collect();
}

/// The target: its tag, gallery, bindings and state. The caller (perception) feeds each
/// camera frame (`on_frame`) and each LiDAR update
/// ([`TargetTracker::follow_people`]); the target binds itself to an image track and a LiDAR
/// track, lets go of them and re-acquires.
#[derive(Debug, Clone)]
pub struct TargetTracker {
    config: TargetConfig,
    state: TargetState,
    tagged: bool,
    /// Image track currently carrying the target.
    image_track_id: Option<u64>,
    /// LiDAR person track carrying the target.
    person_id: Option<u64>,
    last_camera: Option<Stamp>,
    last_lidar: Option<Stamp>,
    /// Index in the latest frame of the detection that fed the target.
    matched_detection: Option<usize>,
    /// A re-acquisition candidate (image track id) and the consecutive frames it passed.
    pending_reacquisition: Option<(u64, u32)>,
    /// Tentative re-acquisition candidates: image track id → its appearance scores on the
    /// latest frames where it passed the position test (newest last).
    tentative: Vec<(u64, Vec<f64>)>,
    /// The re-acquisition verdicts of the latest camera frame, per candidate image track.
    last_decisions: Vec<(u64, ReacquisitionDecision)>,
    /// Image track id → consecutive frames it passed the appearance-only test.
    appearance_only_runs: Vec<(u64, u32)>,
    prior: Option<ReacquisitionPrior>,
    gallery: Gallery,
    /// Features of other people who look like the target (negatives).
    distractors: Gallery,
    /// Ids for the galleries' features ([`SimilarityMemo`]).
    next_feature_id: u64,
    /// Similarities already computed against the galleries (exact; see [`SimilarityMemo`]).
    memo: RefCell<SimilarityMemo>,
    reacquired_pending: bool,
    /// False from the moment the LiDAR track coasted until the camera saw the target again:
    /// a coasting track that picks up a cluster without the camera may have picked up a
    /// passer-by, so it is not trusted as `LidarOnly` until then.
    lidar_confirmed: bool,
    /// Appearance veto: the image track judged on the latest held frames and how many
    /// consecutive ones looked like someone else.
    veto: Option<(u64, u32)>,
    /// How many times the veto let go of the target (for probes and tests).
    vetoes: u64,
    /// The target's estimate on the latest frame its own look vouched for
    /// (`resume_after_veto`).
    vouched: Option<LostFrom>,
    /// The veto let go of the target and nothing has been bound to it since: the loss is
    /// predicted from `vouched`.
    vetoed: bool,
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
            pending_reacquisition: None,
            tentative: Vec::new(),
            last_decisions: Vec::new(),
            appearance_only_runs: Vec::new(),
            prior: None,
            gallery: Gallery::default(),
            distractors: Gallery::default(),
            next_feature_id: 0,
            memo: RefCell::new(SimilarityMemo::default()),
            reacquired_pending: false,
            lidar_confirmed: true,
            veto: None,
            vetoes: 0,
            vouched: None,
            vetoed: false,
        }
    }

    /// How many times the appearance veto let go of the target.
    pub fn vetoes(&self) -> u64 {
        self.vetoes
    }

    pub fn is_tagged(&self) -> bool {
        self.tagged
    }

    pub fn config(&self) -> &TargetConfig {
        &self.config
    }

    pub fn state(&self) -> TargetState {
        self.state
    }

    /// The image track carrying the target, if any.
    pub fn image_track_id(&self) -> Option<u64> {
        self.image_track_id
    }

    /// The LiDAR track carrying the target, if any.
    pub fn person_id(&self) -> Option<u64> {
        self.person_id
    }

    /// The re-acquisition verdicts of the latest camera frame, per candidate image track.
    pub fn last_decisions(&self) -> &[(u64, ReacquisitionDecision)] {
        &self.last_decisions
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
        self.distractors.clear();
        for f in features {
            self.add_feature(f);
        }
        self.tentative.clear();
        self.appearance_only_runs.clear();
        self.pending_reacquisition = None;
        self.reacquired_pending = false;
        self.lidar_confirmed = true;
        self.veto = None;
        self.vouched = None;
        self.vetoed = false;
        self.state = TargetState::Tracking;
    }

    pub fn add_feature(&mut self, f: &[f32]) {
        self.next_feature_id += 1;
        self.gallery
            .push(f, self.next_feature_id, self.config.gallery_budget);
    }

    /// Appearance score of a candidate's features against the gallery (mean of the top-k
    /// similarities).
    pub fn appearance_of(&self, features: &[&[f32]]) -> Option<f64> {
        self.memo
            .borrow_mut()
            .score(features, &self.gallery, self.config.top_k)
    }

    pub fn gallery_len(&self) -> usize {
        self.gallery.len()
    }

    /// Keep `f` as a negative: someone else who looks like the target.
    pub fn add_distractor(&mut self, f: &[f32]) {
        if self.config.distractor_budget == 0 {
            return;
        }
        self.next_feature_id += 1;
        self.distractors
            .push(f, self.next_feature_id, self.config.distractor_budget);
    }

    pub fn distractor_len(&self) -> usize {
        self.distractors.len()
    }

    /// Appearance against the target's gallery minus against the distractors (None while
    /// there are no distractors).
    pub fn distractor_margin(&self, features: &[&[f32]], appearance: f64) -> Option<f64> {
        let negative =
            self.memo
                .borrow_mut()
                .score(features, &self.distractors, self.config.top_k)?;
        Some(appearance - negative)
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
        // The coasting EKF's gate too, when configured and the EKF lives.
        let in_ekf_gate = !self.config.gate_by_coasting_ekf
            || coasting.is_none_or(|(ekf, b)| {
                ground.is_finite() && ekf.mahalanobis2(b, ground) <= self.config.ekf_gate_chi2
            });
        let position_ok = match position {
            PositionEvidence::Prior { sigmas } => {
                sigmas <= self.config.prior_gate_sigmas && in_ekf_gate
            }
            PositionEvidence::Ekf { mahalanobis2 } => mahalanobis2 <= self.config.ekf_gate_chi2,
            PositionEvidence::None => true,
        };
        let min_appearance = match position {
            PositionEvidence::None => self.config.min_appearance_blind,
            _ => self.config.min_appearance,
        };
        let margin = self.distractor_margin(features, appearance);
        let distinct = margin.is_none_or(|m| m >= self.config.min_distractor_margin);
        let near_enough = match position {
            PositionEvidence::Prior { sigmas } => sigmas <= self.config.appearance_only_gate_sigmas,
            PositionEvidence::Ekf { .. } | PositionEvidence::None => true,
        };
        let appearance_only = self.config.appearance_only_frames > 0
            && near_enough
            && appearance >= self.config.min_appearance_blind
            && margin.is_none_or(|m| m >= self.config.appearance_only_margin);
        ReacquisitionDecision {
            appearance,
            position,
            position_ok,
            margin,
            accepted: position_ok && appearance >= min_appearance && distinct,
            appearance_only,
        }
    }

    /// A new image track was accepted as the target.
    pub fn reacquire(&mut self, image_track_id: u64) {
        self.image_track_id = Some(image_track_id);
        self.reacquired_pending = true;
        self.vetoed = false;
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

/// The bindings: which image track and which LiDAR track carry the target, kept up to date
/// from each camera frame and each LiDAR update (paper §III-B: the camera selects the person,
/// the LiDAR measures them, the 1 m camera reset corrects a coasting EKF).
impl TargetTracker {
    /// Tag `track` (it must be confirmed; the caller checks) and bind the LiDAR track it is
    /// bound to, or start one from its seed in the latest frame.
    pub(crate) fn tag_image_track(
        &mut self,
        track: &ImageTrack,
        seeds: &[FrameSeed],
        people: &mut PeopleTracker,
        now: Option<Stamp>,
    ) {
        let person = people.bound_to(track.id).map(|t| t.id);
        let feats: Vec<Vec<f32>> = track.gallery().map(|f| f.to_vec()).collect();
        self.tag(track.id, person, feats.iter().map(|f| f.as_slice()));
        self.last_camera = Some(track.last_update);
        self.last_lidar = person
            .and_then(|p| people.track(p))
            .and_then(|t| t.last_lidar);
        if person.is_none() {
            if let Some(fs) = seeds
                .iter()
                .find(|s| s.seed.image_track_id == track.id)
                .copied()
            {
                self.bind_camera_seed(fs.seed, fs.reliable, false, people, now);
            }
        }
    }

    /// One camera frame: keep, let go of or re-acquire the target's image track; when the
    /// target is seen, learn its look and bind (or reset) its LiDAR track from the seed.
    pub(crate) fn on_frame(
        &mut self,
        frame: &DetectionFrame,
        seeds: &[FrameSeed],
        deepsort: &DeepSort,
        people: &mut PeopleTracker,
        now: Option<Stamp>,
    ) {
        let stamp = frame.stamp;
        self.matched_detection = None;
        self.last_decisions.clear();
        if !self.tagged {
            return;
        }
        if let Some(id) = self.image_track_id {
            if deepsort.track(id).is_none() {
                self.image_track_id = None;
            }
        }
        let mut just_reacquired = false;
        if self.image_track_id.is_none() {
            self.try_reacquire(stamp, seeds, deepsort, people);
            just_reacquired = self.image_track_id.is_some();
        } else {
            self.tentative.clear();
        }
        let Some(id) = self.image_track_id else {
            self.veto_lidar_only(seeds, deepsort, people);
            return;
        };
        let Some(fs) = seeds.iter().find(|s| s.seed.image_track_id == id).copied() else {
            return;
        };
        // After the camera went stale, the image track coming back is re-acquisition evidence
        // like any other (DeepSORT may have re-matched it to someone else): it must pass the
        // same test, or the target lets go of it.
        // (Not for the track just taken when `rejudge_just_reacquired` is off.)
        let rejudge = self.config.rejudge_just_reacquired || !just_reacquired;
        let stale = rejudge
            && self
                .last_camera
                .is_none_or(|t| stamp.since(t) > self.config.camera_timeout);
        let feature = frame.detections.get(fs.detection).and_then(unit_embedding);
        if stale {
            // Judge what the track shows *now*: its older features are the target's own from
            // before the gap, and would vouch for whoever DeepSORT re-matched it to.
            if let Some(d) = self.evaluate_image_track(
                id,
                fs.seed.position,
                stamp,
                feature.as_deref(),
                deepsort,
                people,
            ) {
                self.last_decisions.push((id, d));
                if !d.accepted {
                    self.image_track_id = None;
                    return;
                }
            }
        }
        // Camera and LiDAR must agree. When two people cross, the image track may jump to the
        // other one: if the LiDAR still measures the target elsewhere, the target lets go of
        // that image track (the re-acquisition test then finds its own box again) and its
        // features never enter the target's gallery.
        let mut gap = self.camera_lidar_gap(fs.seed, people);
        // The LiDAR track slid onto a neighbour (two people close in a crossing) while the
        // camera still shows the target: move the target to the LiDAR track under the
        // camera point, if the image track looks like the target over its latest features.
        if self.config.rebind_to_camera_track
            && fs.reliable
            && gap.is_some_and(|g| g > CAMERA_LIDAR_AGREEMENT_M)
        {
            let clearly_nearer = |(_, d): &(u64, f64)| gap.is_some_and(|g| *d < 0.5 * g);
            if let Some((other, _)) = self
                .fresh_track_under(fs.seed, people)
                .filter(clearly_nearer)
            {
                let recent = self.image_track_appearance(id, deepsort);
                if recent.is_some_and(|a| a >= self.config.min_appearance) {
                    self.person_id = Some(other);
                    self.last_lidar = people.track(other).and_then(|t| t.last_lidar);
                    gap = self.camera_lidar_gap(fs.seed, people);
                }
            }
        }
        let disagrees = gap.is_some_and(|g| g > CAMERA_LIDAR_AGREEMENT_M);
        // Who is right, the camera or the LiDAR? The box's appearance decides: the target's
        // look → the LiDAR track slipped to someone else, reset it to the camera (paper's 1 m
        // reset); another look → the image track jumped, let go of it.
        let looks_like_target = feature
            .as_deref()
            .and_then(|f| self.appearance_of(&[f]))
            .is_some_and(|a| a >= self.config.min_appearance);
        let jumped = gap.is_some_and(|g| g > CAMERA_LIDAR_JUMP_M) && fs.reliable;
        if jumped && !looks_like_target {
            self.image_track_id = None;
            return;
        }
        // The person the target's image track shows has not looked like the target for
        // `appearance_veto_frames` frames: the target slid onto someone else. Let go of the
        // image track, and of the LiDAR track too where it agrees with the camera (it is on
        // the same person); the re-acquisition test then looks for the target again.
        if self.veto_frame(id, deepsort) {
            self.image_track_id = None;
            if !disagrees {
                self.person_id = None;
                self.vetoed = true;
            }
            self.vetoes += 1;
            return;
        }
        // The target was seen in this frame.
        self.last_camera = Some(stamp);
        self.matched_detection = Some(fs.detection);
        // Learn only confident looks: a feature enters the gallery where camera and LiDAR
        // agree and it already resembles the gallery (or the gallery is still young), so a
        // person crossing close by cannot slowly become the target's appearance.
        let young = self.gallery_len() < self.config.top_k;
        if !disagrees && (young || looks_like_target) {
            if let Some(f) = &feature {
                self.add_feature(f);
            }
        }
        if !disagrees {
            self.learn_distractors(frame, seeds, &fs);
        }
        let trust_camera = jumped && looks_like_target;
        self.bind_camera_seed(fs.seed, fs.reliable, trust_camera, people, now);
        // Camera and LiDAR agree on a person who looks like the target (the veto's latest
        // judgement of this track was good): this estimate is vouched for.
        let looked_right = matches!(self.veto, Some((v, 0)) if v == id);
        if self.config.resume_after_veto && !disagrees && looked_right {
            self.vouched = self
                .person_id
                .and_then(|pid| people.track(pid))
                .map(|t| LostFrom {
                    stamp: t.last_lidar.unwrap_or(stamp),
                    person: t.to_tracked_person(),
                });
        }
    }

    /// After a LiDAR update (or a coast and prune): follow the target's LiDAR track, drop it
    /// when it was pruned, and pick up the track bound to the target's image track.
    pub fn follow_people(&mut self, people: &PeopleTracker) {
        if let Some(pid) = self.person_id {
            match people.track(pid) {
                Some(t) => self.last_lidar = t.last_lidar.or(self.last_lidar),
                None => self.person_id = None,
            }
        }
        if self.person_id.is_none() {
            if let Some(img) = self.image_track_id {
                if let Some(t) = people.bound_to(img) {
                    self.person_id = Some(t.id);
                    self.last_lidar = t.last_lidar;
                }
            }
        }
    }

    /// The state, the estimate (the LiDAR track's EKF) and the bindings, for the runtime.
    pub fn report(&self, people: &PeopleTracker) -> TargetReport {
        let estimate = self
            .person_id
            .and_then(|pid| people.track(pid))
            .map(|t| t.to_tracked_person());
        TargetReport {
            state: self.state,
            estimate,
            image_track_id: self.image_track_id,
            last_lidar_update: self.last_lidar,
            last_camera_update: self.last_camera,
            matched_detection: self.matched_detection,
            lost_from: self
                .vouched
                .clone()
                .filter(|_| self.config.resume_after_veto && self.vetoed)
                .filter(|_| self.person_id.is_none()),
        }
    }

    /// The target was seen in `frame` at `target` (camera and LiDAR agreeing): the other
    /// people of the frame far enough from it who look like it become distractors.
    fn learn_distractors(
        &mut self,
        frame: &DetectionFrame,
        seeds: &[FrameSeed],
        target: &FrameSeed,
    ) {
        if self.config.distractor_budget == 0 {
            return;
        }
        for other in seeds {
            if other.seed.image_track_id == target.seed.image_track_id
                || other.detection == target.detection
                || other.seed.position.distance(target.seed.position)
                    < self.config.distractor_min_distance_m
            {
                continue;
            }
            let Some(f) = frame
                .detections
                .get(other.detection)
                .and_then(unit_embedding)
            else {
                continue;
            };
            if self
                .appearance_of(&[&f])
                .is_some_and(|a| a >= self.config.distractor_min_appearance)
            {
                self.add_distractor(&f);
            }
        }
    }

    /// One held frame of the appearance veto for image track `id`: whether the person it
    /// shows has now looked like someone else on `appearance_veto_frames` consecutive frames.
    fn veto_frame(&mut self, id: u64, deepsort: &DeepSort) -> bool {
        let frames = self.config.appearance_veto_frames;
        if frames == 0 {
            return false;
        }
        let Some(track) = deepsort.track(id) else {
            return false;
        };
        let all: Vec<&[f32]> = track.gallery().collect();
        let feats = &all[all.len().saturating_sub(self.config.candidate_features)..];
        let Some(appearance) = self.appearance_of(feats) else {
            return false;
        };
        let bad = appearance < self.config.veto_max_appearance
            || self
                .distractor_margin(feats, appearance)
                .is_some_and(|m| m < self.config.veto_max_margin);
        let count = match self.veto {
            Some((v, n)) if v == id && bad => n + 1,
            _ if bad => 1,
            _ => 0,
        };
        self.veto = Some((id, count));
        if count >= frames {
            self.veto = None;
            true
        } else {
            false
        }
    }

    /// While the LiDAR alone holds the target (no image track): the image track seen within
    /// `CAMERA_LIDAR_AGREEMENT_M` of the target's fresh LiDAR estimate is the person that
    /// track measures; if it keeps not looking like the target, the LiDAR track slid onto a
    /// neighbour and the target lets go of it.
    fn veto_lidar_only(
        &mut self,
        seeds: &[FrameSeed],
        deepsort: &DeepSort,
        people: &PeopleTracker,
    ) {
        if self.config.appearance_veto_frames == 0 {
            return;
        }
        let Some(track) = self.person_id.and_then(|pid| people.track(pid)) else {
            return;
        };
        let at = track.belief.position();
        let under = seeds
            .iter()
            .filter(|s| s.reliable && self.lidar_fresh(track, s.seed.stamp))
            .map(|s| (s.seed.image_track_id, s.seed.position.distance(at)))
            .filter(|&(_, d)| d <= CAMERA_LIDAR_AGREEMENT_M)
            .min_by(|a, b| a.1.total_cmp(&b.1));
        let Some((id, _)) = under else {
            return;
        };
        if self.veto_frame(id, deepsort) {
            self.person_id = None;
            self.vetoed = true;
            self.vetoes += 1;
        }
    }

    /// Distance from a camera seed to the target's LiDAR track, if that track is fresh, m.
    fn camera_lidar_gap(&self, seed: Seed, people: &PeopleTracker) -> Option<f64> {
        self.person_id
            .and_then(|pid| people.track(pid))
            .filter(|t| self.lidar_fresh(t, seed.stamp))
            .map(|t| t.belief.position().distance(seed.position))
    }

    /// Whether the LiDAR holds the target on its own at `stamp` (false with
    /// `lidar_continuity` off): its track freshly measured and vouched for by the camera since
    /// the LiDAR last kept it alone (`lidar_confirmed`).
    fn held_by_lidar(&self, stamp: Stamp, people: &PeopleTracker) -> bool {
        self.config.lidar_continuity != LidarContinuity::Off
            && self.lidar_confirmed
            && self
                .person_id
                .and_then(|pid| people.track(pid))
                .is_some_and(|t| self.lidar_fresh(t, stamp))
    }

    /// The confirmed, freshly measured LiDAR track nearest to the camera seed within
    /// `CAMERA_LIDAR_AGREEMENT_M`, other than the target's, with its distance (m).
    fn fresh_track_under(&self, seed: Seed, people: &PeopleTracker) -> Option<(u64, f64)> {
        people
            .tracks()
            .iter()
            .filter(|t| Some(t.id) != self.person_id && t.confirmed)
            .filter(|t| self.lidar_fresh(t, seed.stamp))
            .map(|t| (t.id, t.belief.position().distance(seed.position)))
            .filter(|&(_, d)| d <= CAMERA_LIDAR_AGREEMENT_M)
            .min_by(|a, b| a.1.total_cmp(&b.1))
    }

    /// Appearance score of an image track's latest `candidate_features` features.
    fn image_track_appearance(&self, id: u64, deepsort: &DeepSort) -> Option<f64> {
        let track = deepsort.track(id)?;
        let all: Vec<&[f32]> = track.gallery().collect();
        let feats = &all[all.len().saturating_sub(self.config.candidate_features)..];
        self.appearance_of(feats)
    }

    /// Whether the LiDAR measured `track` within `lidar_timeout` of `stamp`.
    fn lidar_fresh(&self, track: &PersonTrack, stamp: Stamp) -> bool {
        track
            .last_lidar
            .is_some_and(|l| stamp.since(l).abs() <= self.config.lidar_timeout)
    }

    /// Bind the target's LiDAR track to the camera seed: the 1 m reset (or a camera-born EKF
    /// when none exists). `trust_camera`: the camera's box looks like the target although the
    /// LiDAR measures it elsewhere — reset even though the LiDAR is fresh.
    fn bind_camera_seed(
        &mut self,
        seed: Seed,
        reliable: bool,
        trust_camera: bool,
        people: &mut PeopleTracker,
        now: Option<Stamp>,
    ) {
        if self.person_id.is_none() {
            self.person_id = people.bound_to(seed.image_track_id).map(|t| t.id);
        }
        // The reset corrects a *coasting* EKF (paper §III-B): while the LiDAR still measures
        // the person, a camera point 1 m away means one of the two jumped to someone else,
        // and only `trust_camera` (the box looks like the target) says it was the LiDAR. A
        // bound on the range is no measurement to reset to.
        let existing = self
            .person_id
            .and_then(|pid| people.track(pid))
            .map(|track| {
                let may_reset = reliable && (!self.lidar_fresh(track, seed.stamp) || trust_camera);
                (track.id, may_reset)
            });
        match existing {
            Some((pid, may_reset)) => {
                if may_reset {
                    people.reset_to_camera(pid, seed.position, seed.stamp);
                }
                people.bind(pid, seed.image_track_id);
            }
            None => {
                // Born no earlier than the latest input (frames arrive late).
                let now = now.unwrap_or(seed.stamp);
                let at = if seed.stamp > now { seed.stamp } else { now };
                self.person_id = people.spawn_from_camera(seed.position, at, seed.image_track_id);
            }
        }
    }

    /// The re-acquisition verdict for image track `id` seen at `ground` (map frame): its
    /// latest features (or only `only`) against the gallery, its position against the prior
    /// or the target's EKF coasted to `stamp`.
    fn evaluate_image_track(
        &self,
        id: u64,
        ground: Point2,
        stamp: Stamp,
        only: Option<&[f32]>,
        deepsort: &DeepSort,
        people: &PeopleTracker,
    ) -> Option<ReacquisitionDecision> {
        let track = deepsort.track(id)?;
        let all: Vec<&[f32]> = match only {
            Some(f) => vec![f],
            None => track.gallery().collect(),
        };
        let feats = &all[all.len().saturating_sub(self.config.candidate_features)..];
        if feats.is_empty() {
            return None;
        }
        // A track the LiDAR alone kept measuring since the camera last saw the target may be
        // on someone else: it is no evidence of where the target is.
        let unconfirmed = |t: &&PersonTrack| {
            self.config.ignore_unconfirmed_lidar_track
                && !self.lidar_confirmed
                && self.lidar_fresh(t, stamp)
        };
        let coasting = self
            .person_id
            .and_then(|pid| people.track(pid))
            .filter(|t| !unconfirmed(t))
            .and_then(|t| people.belief_at(t.id, stamp));
        let ekf = people.ekf();
        Some(self.evaluate_candidate(feats, ground, coasting.as_ref().map(|b| (ekf, b))))
    }

    /// Test every seeded image track of this frame; take the best-looking one that passes on
    /// `confirm_frames` consecutive frames. While the LiDAR holds the target, candidates on
    /// its track come first or alone (`lidar_continuity`).
    fn try_reacquire(
        &mut self,
        stamp: Stamp,
        seeds: &[FrameSeed],
        deepsort: &DeepSort,
        people: &PeopleTracker,
    ) {
        // (image track, on the target's LiDAR track, score)
        let mut best: Option<(u64, bool, f64)> = None;
        let held = self.held_by_lidar(stamp, people);
        let require = self.config.lidar_continuity == LidarContinuity::Require;
        let better = |on: bool, score: f64, best: Option<(u64, bool, f64)>| {
            best.is_none_or(|(_, b_on, b)| (on && !b_on) || (on == b_on && score > b))
        };
        let mut tentative = Vec::with_capacity(seeds.len());
        let mut appearance_only_runs = Vec::new();
        for fs in seeds {
            let (id, ground) = (fs.seed.image_track_id, fs.seed.position);
            let Some(d) = self.evaluate_image_track(id, ground, stamp, None, deepsort, people)
            else {
                continue;
            };
            self.last_decisions.push((id, d));
            let on_track = held
                && self
                    .camera_lidar_gap(fs.seed, people)
                    .is_some_and(|g| g <= CAMERA_LIDAR_AGREEMENT_M);
            let eligible = on_track || !(held && require);
            // Appearance alone, on enough consecutive frames (a frame that fails restarts it).
            if d.appearance_only {
                let run = self
                    .appearance_only_runs
                    .iter()
                    .find(|(t, _)| *t == id)
                    .map_or(1, |(_, n)| n + 1);
                appearance_only_runs.push((id, run));
                if run >= self.config.appearance_only_frames
                    && eligible
                    && better(on_track, d.appearance, best)
                {
                    best = Some((id, on_track, d.appearance));
                }
            }
            // Tentative evidence: the appearance scores of the frames this track stood where
            // the target may be; a frame outside the gate restarts it.
            if d.position_ok && d.appearance.is_finite() {
                let mut scores = self
                    .tentative
                    .iter()
                    .find(|(t, _)| *t == id)
                    .map(|(_, s)| s.clone())
                    .unwrap_or_default();
                scores.push(d.appearance);
                let keep = self.config.evidence_frames.max(1) as usize;
                let excess = scores.len().saturating_sub(keep);
                scores.drain(..excess);
                let enough = scores.len() >= keep;
                let mean = scores.iter().sum::<f64>() / scores.len() as f64;
                let passes = d.accepted && enough && mean >= self.config.min_mean_appearance;
                if passes && eligible && better(on_track, mean, best) {
                    best = Some((id, on_track, mean));
                }
                tentative.push((id, scores));
            }
        }
        // Tracks not seen in this frame keep their evidence (a missed detection is no
        // evidence against), tracks seen outside the gate lose it.
        let seen: Vec<u64> = seeds.iter().map(|s| s.seed.image_track_id).collect();
        carry_over(&mut self.tentative, tentative, &seen, deepsort);
        carry_over(
            &mut self.appearance_only_runs,
            appearance_only_runs,
            &seen,
            deepsort,
        );
        // The same image track must pass on `confirm_frames` consecutive frames: a look-alike
        // passes one frame's test often, several in a row (moving where the belief says)
        // much less.
        self.pending_reacquisition = match (best, self.pending_reacquisition) {
            (Some((id, _, _)), Some((p, n))) if p == id => Some((id, n + 1)),
            (Some((id, _, _)), _) => Some((id, 1)),
            (None, _) => None,
        };
        let confirmed = self
            .pending_reacquisition
            .filter(|&(_, n)| n >= self.config.confirm_frames.max(1))
            .map(|(id, _)| id);
        if let Some(id) = confirmed {
            self.pending_reacquisition = None;
            self.tentative.clear();
            self.appearance_only_runs.clear();
            self.reacquire(id);
            if let Some(pid) = self.person_id {
                if people.track(pid).is_none() {
                    self.person_id = None;
                }
            }
            if self.person_id.is_none() {
                self.person_id = people.bound_to(id).map(|t| t.id);
            }
            if let Some(track) = deepsort.track(id) {
                let feats: Vec<Vec<f32>> = track.gallery().map(|f| f.to_vec()).collect();
                for f in &feats {
                    self.add_feature(f);
                }
            }
        }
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
    /// Where to predict the loss from, when it is not the latest held estimate: after the
    /// appearance veto let go of a target that had slid onto someone else, the last estimate
    /// its own look vouched for (`TargetConfig::resume_after_veto`; None otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lost_from: Option<LostFrom>,
}

/// A past estimate of the target and when it was measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LostFrom {
    pub stamp: Stamp,
    pub person: TrackedPerson,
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
    fn appearance_score_is_the_mean_of_the_fully_sorted_top_k_bit_for_bit() {
        // The score as first written: every pair's cosine, one full descending sort.
        fn reference(candidate: &[&[f32]], gallery: &[&[f32]], k: usize) -> Option<f64> {
            let mut sims: Vec<f64> = candidate
                .iter()
                .flat_map(|c| {
                    gallery
                        .iter()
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
        let mut rng = SplitMix(23);
        let people = appearances(&mut rng, 3);
        let mut next = tagalong_core::test_rng::xorshift_below(5);
        for case in 0..300 {
            let mut pool: Vec<Vec<f32>> = (0..1 + next(30))
                .map(|_| observe(&mut rng, &people[next(3) as usize]))
                .collect();
            // Repeated features (equal similarities at the top-k edge), a zero vector and
            // a feature of another length.
            if case % 3 == 0 {
                pool.push(pool[0].clone());
                pool.push(pool[0].clone());
            }
            let dim = pool[0].len();
            if case % 7 == 0 {
                pool.push(vec![0.0; dim]);
            }
            if case % 11 == 0 {
                pool.push(vec![1.0; dim - 1]);
            }
            let split = next(pool.len() as u64) as usize;
            let (cands, gallery) = pool.split_at(split);
            let cands: Vec<&[f32]> = cands.iter().map(|v| v.as_slice()).collect();
            let gallery: Vec<&[f32]> = gallery.iter().map(|v| v.as_slice()).collect();
            for k in [0, 1, 2, 5, 10, 1000] {
                let got = appearance_score(&cands, gallery.iter().copied(), k);
                let want = reference(&cands, &gallery, k);
                assert_eq!(
                    got.map(f64::to_bits),
                    want.map(f64::to_bits),
                    "case {case} k {k}"
                );
            }
        }
    }

    #[test]
    fn the_memo_scores_as_appearance_score_bit_for_bit() {
        // Frames of a veto: a candidate's sliding window of features against a gallery that
        // rotates under its budget, with look-alikes, repeats, zero and odd-length features,
        // long enough for the memo to start over several times.
        let mut rng = SplitMix(29);
        let people = appearances(&mut rng, 3);
        let mut next = tagalong_core::test_rng::xorshift_below(13);
        let mut memo = SimilarityMemo::default();
        let (mut gallery, mut id) = (Gallery::default(), 0u64);
        let mut distractors = Gallery::default();
        let mut window: VecDeque<Vec<f32>> = VecDeque::new();
        let mut restarts = 0;
        for frame in 0..1_500 {
            let who = next(3) as usize;
            let f = match next(50) {
                0 => vec![0.0; 128],
                1 => vec![0.5; 127],
                2 if !window.is_empty() => window[0].clone(),
                _ => observe(&mut rng, &people[who]),
            };
            window.push_back(f);
            while window.len() > 1 + (frame % 10) {
                window.pop_front();
            }
            if next(3) > 0 {
                id += 1;
                gallery.push(&observe(&mut rng, &people[0]), id, 100);
            }
            // The distractors: a second gallery whose ids interleave with the first's.
            if next(4) == 0 {
                id += 1;
                distractors.push(&observe(&mut rng, &people[1 + who % 2]), id, 20);
            }
            let cands: Vec<&[f32]> = window.iter().map(|v| v.as_slice()).collect();
            let k = [1, 5, 10, 1000][frame % 4];
            let want = appearance_score(&cands, gallery.slices(), k);
            let before = memo.pairs.len();
            let got = memo.score(&cands, &gallery, k);
            assert_eq!(
                got.map(f64::to_bits),
                want.map(f64::to_bits),
                "frame {frame}"
            );
            let want = appearance_score(&cands, distractors.slices(), k);
            let got = memo.score(&cands, &distractors, k);
            assert_eq!(
                got.map(f64::to_bits),
                want.map(f64::to_bits),
                "frame {frame}, distractors"
            );
            restarts += usize::from(memo.pairs.len() < before);
        }
        assert!(restarts >= 2, "the memo started over {restarts} times");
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
            let s = appearance_score(&r, t.gallery.slices(), 10).unwrap();
            worst_same = worst_same.min(s);
            ms += s;
            for a in &app[1..] {
                let f = features(&mut rng, a);
                let r: Vec<&[f32]> = f.iter().map(|v| v.as_slice()).collect();
                let s = appearance_score(&r, t.gallery.slices(), 10).unwrap();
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

    /// Someone dressed like `of`: true appearances at cosine 0.80/0.83 (the simulator's
    /// look-alike model), so that observations score almost like the same person's.
    fn look_alike(rng: &mut SplitMix, of: &[f64]) -> Vec<f64> {
        let rho = 0.80 / 0.83;
        let mut u: Vec<f64> = (0..of.len()).map(|_| rng.normal()).collect();
        let d: f64 = u.iter().zip(of).map(|(a, b)| a * b).sum();
        u.iter_mut().zip(of).for_each(|(x, t)| *x -= d * t);
        let n = u.iter().map(|x| x * x).sum::<f64>().sqrt();
        of.iter()
            .zip(&u)
            .map(|(t, x)| rho * t + (1.0 - rho * rho).sqrt() * x / n)
            .collect()
    }

    #[test]
    fn distractor_gallery_refuses_a_look_alike_seen_beside_the_target() {
        let mut rng = SplitMix(21);
        let app = appearances(&mut rng, 1);
        let look = look_alike(&mut rng, &app[0]);
        let mut t = tagged_target(&mut rng, &app[0]);
        let prior = ReacquisitionPrior {
            hypotheses: vec![WeightedPoint {
                position: Point2::new(10.0, 0.0),
                weight: 1.0,
                sigma: 1.0,
            }],
        };
        t.set_prior(Some(prior));
        let at = Point2::new(10.2, 0.1);
        // Without distractors, the look-alike in the right place passes often.
        let trials = 40;
        let (mut look_before, mut look_after, mut target_after) = (0, 0, 0);
        for _ in 0..trials {
            let f = features(&mut rng, &look);
            let r: Vec<&[f32]> = f.iter().map(|v| v.as_slice()).collect();
            look_before += usize::from(t.evaluate_candidate(&r, at, None).accepted);
        }
        // The look-alike was seen beside the target while it was held.
        for _ in 0..100 {
            t.add_distractor(&observe(&mut rng, &look));
        }
        for _ in 0..trials {
            let f = features(&mut rng, &look);
            let r: Vec<&[f32]> = f.iter().map(|v| v.as_slice()).collect();
            let d = t.evaluate_candidate(&r, at, None);
            assert!(d.margin.is_some());
            look_after += usize::from(d.accepted);
            let f = features(&mut rng, &app[0]);
            let r: Vec<&[f32]> = f.iter().map(|v| v.as_slice()).collect();
            target_after += usize::from(t.evaluate_candidate(&r, at, None).accepted);
        }
        println!(
            "look-alike accepted {look_before} → {look_after} of {trials}, target {target_after}"
        );
        assert!(
            look_before >= trials / 4,
            "the look-alike is a real threat: {look_before}"
        );
        assert_eq!(look_after, 0, "refused once known as a distractor");
        assert!(
            target_after >= trials * 9 / 10,
            "the target still passes: {target_after}"
        );
    }

    #[test]
    fn a_living_ekf_gates_reacquisition_together_with_the_prior() {
        let mut rng = SplitMix(9);
        let app = appearances(&mut rng, 1);
        let mut t = tagged_target(&mut rng, &app[0]);
        // A broad prior around (5, 0); the EKF coasted 0.5 s from (3, 0), still sharp.
        t.set_prior(Some(ReacquisitionPrior {
            hypotheses: vec![WeightedPoint {
                position: Point2::new(5.0, 0.0),
                weight: 1.0,
                sigma: 1.5,
            }],
        }));
        let ekf = PersonEkf::new(PersonEkfConfig::default());
        let b = ekf.predict(&ekf.init(Point2::new(3.0, 0.0)), 0.5);
        let f = features(&mut rng, &app[0]);
        let r: Vec<&[f32]> = f.iter().map(|v| v.as_slice()).collect();
        // Inside the prior but far outside the EKF's gate: refused; inside both: accepted.
        let far = t.evaluate_candidate(&r, Point2::new(6.5, 0.0), Some((&ekf, &b)));
        assert!(!far.position_ok && !far.accepted, "{far:?}");
        let near = t.evaluate_candidate(&r, Point2::new(3.4, 0.2), Some((&ekf, &b)));
        assert!(near.accepted, "{near:?}");
        // Switched off, the prior alone decides.
        t.config.gate_by_coasting_ekf = false;
        assert!(
            t.evaluate_candidate(&r, Point2::new(6.5, 0.0), Some((&ekf, &b)))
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

    fn people() -> PeopleTracker {
        let ekf = PersonEkf::new(PersonEkfConfig::default());
        PeopleTracker::new(ekf, crate::people::FusionConfig::default())
    }

    #[test]
    fn target_follows_the_lidar_track_bound_to_its_image_track_and_drops_a_pruned_one() {
        let mut people = people();
        let mut t = TargetTracker::new(TargetConfig::default());
        t.tag(4, None, std::iter::empty());
        let pid = people
            .spawn_from_camera(Point2::new(2.0, 0.0), Stamp(1.0), 4)
            .unwrap();
        t.follow_people(&people);
        assert_eq!(
            t.person_id(),
            Some(pid),
            "picked up through the image track"
        );
        let report = t.report(&people);
        assert_eq!(report.estimate.map(|e| e.id), Some(pid));
        // The 5 s prune removes the LiDAR track: the target lets go of it.
        people.predict_to(Stamp(7.0));
        people.prune(Stamp(7.0));
        t.follow_people(&people);
        assert_eq!(t.person_id(), None);
        assert_eq!(t.report(&people).estimate, None);
        t.refresh(Stamp(7.0));
        assert_eq!(t.state(), TargetState::Lost);
    }

    #[test]
    fn a_camera_seed_far_from_a_coasting_track_resets_it_and_binds_it() {
        let mut people = people();
        let mut t = TargetTracker::new(TargetConfig::default());
        let pid = people
            .spawn_from_camera(Point2::new(2.0, 0.0), Stamp(0.0), 7)
            .unwrap();
        t.tag(4, Some(pid), std::iter::empty());
        let seed = Seed {
            image_track_id: 4,
            position: Point2::new(3.5, 0.0),
            stamp: Stamp(0.0),
        };
        // No LiDAR update ever: the track coasts, so the camera point 1.5 m away resets it
        // (the paper's 1 m reset), and the target's image track binds to it.
        t.bind_camera_seed(seed, true, false, &mut people, Some(Stamp(0.0)));
        let track = people.track(pid).unwrap();
        assert!(track.belief.position().distance(seed.position) < 1e-9);
        assert_eq!(track.image_track_id, Some(4));
        // An unreliable seed (feet cut off) only bounds the range: no reset.
        let far = Seed {
            position: Point2::new(6.0, 0.0),
            ..seed
        };
        t.bind_camera_seed(far, false, false, &mut people, Some(Stamp(0.0)));
        let track = people.track(pid).unwrap();
        assert!(track.belief.position().distance(seed.position) < 1e-9);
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
