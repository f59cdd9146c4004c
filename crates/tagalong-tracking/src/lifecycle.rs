//! Track lifecycle around the paper's per-person EKF: when a LiDAR track is taken to be a
//! person (births), and when a track that was never more than a hypothesis dies.
//!
//! The paper starts a track for every person-like cluster (seeded by the camera, or outside
//! its view) and prunes it after 5 s without a LiDAR update. A door recess, a wall fragment
//! shifted off the static map by a few centimetres of localisation error, or clutter then
//! becomes a "person" that lives as long as it stays in sight. Here a track is *tentative*
//! until the evidence says a person is there:
//!
//! - a camera seed on its cluster (a confirmed image track on its bearing) confirms it at
//!   once (`seed_confirms`);
//! - otherwise it needs `confirm_hits` LiDAR hits by body-shaped clusters (convex toward the
//!   sensor, `ClusteringConfig::min_bulge`) lying at least `min_wall_distance` from the
//!   static map's occupied cells, with no more than `max_tentative_misses` consecutive scans
//!   without one; a tentative track that misses more dies at once.
//!
//! Tentative tracks are associated after the confirmed ones, with the clusters those left
//! (`confirmed_first`; or in one joint assignment), are not reported as people, and are never
//! bound to an image track. A confirmed track accepts a cluster without evidence (not body-
//! shaped, or against a wall: an occluded or grazing view of its person) only within
//! `shape_memory` seconds of its last cluster with evidence, so a track dragged onto a wall
//! corner by a passing person stops being updated and the paper's 5 s prune removes it. The
//! EKF itself (state, P0, Q, R, reset, prune) is untouched.

use serde::{Deserialize, Serialize};

/// Births and deaths of LiDAR person tracks.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrackLifecycleConfig {
    /// Tracks start tentative and must earn confirmation. `false`: the paper's behaviour
    /// (every track is a person from its first cluster; no shape or wall test). Default true.
    pub enabled: bool,
    /// Evidence-bearing LiDAR hits that confirm an unseeded track (its birth counts). At 10 Hz,
    /// 4 is 0.3 s of a person standing still. Default 4.
    pub confirm_hits: u32,
    /// A tentative track dies when it misses more consecutive scans than this. Default 1.
    pub max_tentative_misses: u32,
    /// A camera seed on the cluster confirms the track at once. Default true.
    pub seed_confirms: bool,
    /// An unseeded cluster is evidence only if its estimated centre lies at least this far
    /// from the nearest occupied map cell, m. A body's centre is ≥ its radius (0.2 m) from a
    /// wall it touches; a wall feature's "centre", pushed back by the body radius along the
    /// rays, lands in or next to the wall (0.11–0.17 m measured with 0.3 m of along-track
    /// localisation error). Default 0.2.
    pub min_wall_distance: f64,
    /// With `shape_memory_updates` = 0, a confirmed track accepts clusters without evidence of
    /// a person only within this many seconds of its last cluster with evidence, s. Default 1.0.
    pub shape_memory: f64,
    /// A confirmed track accepts clusters without evidence while it has taken fewer than this
    /// many of them since its last cluster with evidence (10 ≈ 1 s of scans at 10 Hz). Time
    /// spent coasting does not count: a person who walked behind someone and comes back as a
    /// partly hidden arc (not body-shaped) is still their track's. 0: the session-4 rule,
    /// within `shape_memory` seconds of the last evidence whatever happened since — which
    /// refused a track its returning person's arc, and the assignment then handed it a
    /// neighbour's cluster (an identity swap). Default 10 since session 17, with
    /// `[planner.nav] follow`: alone it cut the truth driver's MOT ID switches by a fifth and
    /// lost re-acquisition in closed loop; with the follower that goes round what blocks it,
    /// it gains (docs/benchmarks.md, sessions 16 and 17).
    pub shape_memory_updates: u32,
    /// With `shape_memory_updates`, a track whose last evidence is older than `shape_memory`
    /// (it coasted) takes an evidence-less cluster only this close to its prediction, m;
    /// ≤ 0: anywhere in its gate. Default 0.
    pub shape_memory_return_m: f64,
    /// With `shape_memory_updates`, the target's own track keeps the time rule (`Perception`
    /// hands it to `PeopleTracker::hold_to_evidence_time`). Default false.
    pub target_time_rule: bool,
    /// Observation-centric recovery: a confirmed track unseen for at least `recovery_min_gap`
    /// s takes an evidenced cluster left unmatched within `recovery_speed` × gap (at most
    /// `recovery_max_distance`) of where it was last measured, before a new track is born
    /// there. `recovery_max_distance` ≤ 0 turns it off. Defaults 0.3 s, 1.5 m/s, 2.0 m.
    pub recovery_min_gap: f64,
    /// Associate confirmed tracks first and tentative ones with what they left (ByteTrack-
    /// like stages); false: one joint assignment (truth-driver bench: the same MOTA/IDF1,
    /// 20 instead of 21 target ID switches in 60 min, docs/benchmarks.md). Default true.
    pub confirmed_first: bool,
    pub recovery_speed: f64,
    pub recovery_max_distance: f64,
    /// Run the recovery before the tentative tracks are associated (a hypothesis born on a
    /// person's return must not keep the cluster their coasting track could take). Default
    /// false (the session-4 order: confirmed, tentative, recovery).
    pub recovery_first: bool,
    /// In the recovery, another image id on the cluster refuses it only while the track's own
    /// image track has a seed in this scan (the camera sees its person elsewhere); false:
    /// any other id refuses (the session-4 rule). Default false.
    pub recovery_id_conflict_needs_own_seed: bool,
}

impl Default for TrackLifecycleConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            confirm_hits: 4,
            max_tentative_misses: 1,
            seed_confirms: true,
            min_wall_distance: 0.2,
            shape_memory: 1.0,
            shape_memory_updates: 10,
            shape_memory_return_m: 0.0,
            target_time_rule: false,
            recovery_min_gap: 0.3,
            confirmed_first: true,
            recovery_speed: 1.5,
            recovery_max_distance: 2.0,
            recovery_first: false,
            recovery_id_conflict_needs_own_seed: false,
        }
    }
}
