//! Multi-person LiDAR tracking (paper §III-B): one [`PersonEkf`] belief per person-like cluster
//! that a confirmed image track's seed selects, plus every person-like cluster outside the
//! camera's view (the planner must avoid people it cannot see). Clusters are associated with
//! tracks by gated nearest neighbour with an optimal assignment; an image-track id carried by
//! a seed binds to the LiDAR track it lands on, and conflicting ids never associate.

use crate::assignment::{assign_gated, CostMatrix};
use crate::clustering::Cluster;
use crate::lifecycle::TrackLifecycleConfig;
use crate::person_ekf::{PersonBelief, PersonEkf};
use nalgebra::{Matrix4, Vector4};
use serde::{Deserialize, Serialize};
use tagalong_core::{Point2, Stamp, TrackedPerson};

/// χ²(0.99) for 2 degrees of freedom: the cluster ↔ EKF gate on the squared Mahalanobis
/// distance.
pub const CHI2_99_2DOF: f64 = 9.2103;

/// Camera–LiDAR fusion and association parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FusionConfig {
    /// Search radius around the homography seed, m. Default 0.5 (paper §III-B-1).
    pub seed_radius: f64,
    /// Seeds older than this at scan time are not used, s. Default 0.3 (≈5 camera frames).
    pub seed_max_age: f64,
    /// Seeds farther than this from the robot are ignored (the homography is poor near the
    /// horizon), m. Default 15.
    pub max_seed_range: f64,
    /// Gate on the squared Mahalanobis distance cluster ↔ track. Default χ²₀.₉₉(2) = 9.21.
    pub gate_chi2: f64,
    /// And on the Euclidean distance, m. Default 1.0.
    pub max_gate_distance: f64,
    /// Euclidean gate when the cluster's seed carries the track's own image id, m. Default 1.5.
    pub same_id_gate_distance: f64,
    /// Start tracks for person-like clusters outside the camera's view. Default true.
    pub track_outside_camera: bool,
    /// A box whose bottom edge lies within this many pixels of the image's bottom is cut:
    /// its feet are out of view, and its seed comes from the LiDAR cluster on its bearing
    /// instead of the floor point, px. Default 2.
    pub truncation_margin_px: f64,
    /// Births and deaths of tracks (tentative until a person is evidenced), see
    /// [`crate::lifecycle`].
    pub lifecycle: TrackLifecycleConfig,
    /// A confirmed track counts as *seen* — the tracker's claim that a person stands there
    /// now, what it reports to a multi-object tracking evaluation — while its latest LiDAR
    /// update is at most this old, s. Older tracks coast (the paper's EKF prediction) and stay
    /// in the planner's people list until the paper's 5 s prune: a memory of someone, not a
    /// detection (as SORT-style trackers report only recently updated tracks). At or above the
    /// prune time every confirmed track is seen (the earlier behaviour). Default 0.5 (five
    /// scans at 10 Hz: a dropped beam or a missed scan does not hide a person).
    pub seen_max_coast_s: f64,
}

impl Default for FusionConfig {
    fn default() -> Self {
        Self {
            seed_radius: 0.5,
            seed_max_age: 0.3,
            max_seed_range: 15.0,
            gate_chi2: CHI2_99_2DOF,
            max_gate_distance: 1.0,
            same_id_gate_distance: 1.5,
            track_outside_camera: true,
            truncation_margin_px: 2.0,
            lifecycle: TrackLifecycleConfig::default(),
            seen_max_coast_s: 0.5,
        }
    }
}

/// A camera seed: where a confirmed image track's feet project on the floor (map frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Seed {
    pub image_track_id: u64,
    /// Map frame, m.
    pub position: Point2,
    /// Capture stamp of the frame.
    pub stamp: Stamp,
}

/// One LiDAR-tracked person.
#[derive(Debug, Clone, PartialEq)]
pub struct PersonTrack {
    pub id: u64,
    pub belief: PersonBelief,
    /// Time of `belief`.
    pub stamp: Stamp,
    pub born: Stamp,
    /// Last LiDAR update (None: created from the camera, not yet seen by the LiDAR).
    pub last_lidar: Option<Stamp>,
    /// LiDAR updates so far.
    pub updates: u32,
    /// The image track bound to this person, if any.
    pub image_track_id: Option<u64>,
    /// Whether the latest scan updated it.
    pub measured: bool,
    /// A person is evidenced (camera seed, or enough body-shaped hits); tentative tracks are
    /// not reported as people ([`crate::lifecycle`]).
    pub confirmed: bool,
    /// Evidence-bearing hits while tentative.
    pub hits: u32,
    /// Consecutive scans without an update.
    pub misses: u32,
    /// Last update by a cluster that evidenced a person (seeded, or body-shaped away from
    /// the walls).
    pub last_evidence: Option<Stamp>,
    /// The latest cluster centre that updated it (map frame, m).
    pub last_z: Option<Point2>,
    /// Updates by clusters without evidence since the last one with evidence: how long the
    /// track has lived on evidence-less clusters alone (coasting does not count).
    pub evidence_free_updates: u32,
    first: Option<(Point2, Stamp)>,
}

impl PersonTrack {
    pub fn to_tracked_person(&self) -> TrackedPerson {
        TrackedPerson {
            id: self.id,
            position: self.belief.position(),
            heading: self.belief.heading(),
            speed: self.belief.speed(),
            position_cov: self.belief.position_cov(),
            measured: self.measured,
        }
    }

    /// Time the prune clock runs from.
    fn prune_reference(&self) -> Stamp {
        self.last_lidar.unwrap_or(self.born)
    }
}

/// Largest spread penalty charged (a track more diffuse than this is not associated).
const MAX_SPREAD_PENALTY: f64 = 12.0;

/// `ln(det S / det R)`: the log-determinant term of the Gaussian negative log-likelihood of a
/// cluster under a track, relative to the measurement noise (≥ 0). The squared Mahalanobis
/// distance alone favours diffuse tracks — a stale track coasting beside the target "fits" its
/// cluster better than the target's own tight track and steals it; with this term the
/// assignment compares likelihoods instead. Capped at [`MAX_SPREAD_PENALTY`].
fn spread_penalty(ekf: &PersonEkf, b: &PersonBelief) -> f64 {
    let s = ekf.innovation_cov(b).determinant();
    let r = ekf.params.r_diag[0] * ekf.params.r_diag[1];
    let p = (s / r).ln();
    if p.is_finite() {
        p.clamp(0.0, MAX_SPREAD_PENALTY)
    } else {
        MAX_SPREAD_PENALTY
    }
}

/// All LiDAR person tracks.
#[derive(Debug, Clone)]
pub struct PeopleTracker {
    ekf: PersonEkf,
    pub config: FusionConfig,
    tracks: Vec<PersonTrack>,
    next_id: u64,
    /// A track held to the time rule of `shape_memory` whatever `shape_memory_updates` says
    /// (the target's: [`Self::hold_to_evidence_time`]).
    time_rule_track: Option<u64>,
}

impl PeopleTracker {
    pub fn new(ekf: PersonEkf, config: FusionConfig) -> Self {
        Self {
            ekf,
            config,
            tracks: Vec::new(),
            next_id: 1,
            time_rule_track: None,
        }
    }

    pub fn tracks(&self) -> &[PersonTrack] {
        &self.tracks
    }

    pub fn track(&self, id: u64) -> Option<&PersonTrack> {
        self.tracks.iter().find(|t| t.id == id)
    }

    pub fn track_mut(&mut self, id: u64) -> Option<&mut PersonTrack> {
        self.tracks.iter_mut().find(|t| t.id == id)
    }

    /// The track bound to an image track.
    pub fn bound_to(&self, image_track_id: u64) -> Option<&PersonTrack> {
        self.tracks
            .iter()
            .find(|t| t.image_track_id == Some(image_track_id))
    }

    /// Bind an image id to one track (and unbind it from every other).
    pub fn bind(&mut self, person_id: u64, image_track_id: u64) {
        for t in &mut self.tracks {
            if t.image_track_id == Some(image_track_id) {
                t.image_track_id = None;
            }
            if t.id == person_id {
                t.image_track_id = Some(image_track_id);
            }
        }
    }

    /// Give track `from` the id `to` (the identity layer's link, [`crate::identity`]). Refused
    /// (false) when `from` is unknown or `to` is taken.
    pub fn rename(&mut self, from: u64, to: u64) -> bool {
        if from == to || self.tracks.iter().any(|t| t.id == to) {
            return false;
        }
        match self.track_mut(from) {
            Some(t) => {
                t.id = to;
                true
            }
            None => false,
        }
    }

    /// Remove track `id` (a duplicate the identity layer merged), returning it.
    pub fn remove(&mut self, id: u64) -> Option<PersonTrack> {
        let i = self.tracks.iter().position(|t| t.id == id)?;
        Some(self.tracks.remove(i))
    }

    /// Start a track from the camera alone (no LiDAR yet) with the reset covariance.
    pub fn spawn_from_camera(
        &mut self,
        z: Point2,
        stamp: Stamp,
        image_track_id: u64,
    ) -> Option<u64> {
        if !z.is_finite() || !stamp.is_finite() {
            return None;
        }
        let id = self.next_id;
        self.next_id += 1;
        let mut belief = self.ekf.init(z);
        belief.cov = Matrix4::from_diagonal(&Vector4::from(self.ekf.params.reset_cov_diag));
        self.tracks.push(PersonTrack {
            id,
            belief,
            stamp,
            born: stamp,
            last_lidar: None,
            updates: 0,
            image_track_id: None,
            measured: false,
            confirmed: true,
            hits: 0,
            misses: 0,
            last_evidence: None,
            last_z: None,
            evidence_free_updates: 0,
            first: None,
        });
        self.bind(id, image_track_id);
        Some(id)
    }

    /// Coast every track to `stamp` (tracks already newer are left alone).
    pub fn predict_to(&mut self, stamp: Stamp) {
        if !stamp.is_finite() {
            return;
        }
        for t in &mut self.tracks {
            let dt = stamp.since(t.stamp);
            if dt > 0.0 {
                t.belief = self.ekf.predict(&t.belief, dt);
                t.stamp = stamp;
            }
        }
    }

    /// Hold track `id` (the target's) to the session-4 rule for evidence-less clusters —
    /// within `shape_memory` seconds of its last evidence — whatever `shape_memory_updates`
    /// says. A bystander's track that takes a wrong arc after coasting costs one identity; the
    /// target's costs the pursuit, and re-acquisition (camera, appearance, the predictor's
    /// prior) is there to find the target again, so its LiDAR track does not guess.
    pub fn hold_to_evidence_time(&mut self, id: Option<u64>) {
        self.time_rule_track = id;
    }

    /// Drop tracks without a LiDAR update for `prune_after` seconds.
    pub fn prune(&mut self, now: Stamp) {
        let ekf = &self.ekf;
        self.tracks
            .retain(|t| !ekf.is_pruned(t.prune_reference(), now));
    }

    /// One scan: predict to `stamp`, pick the clusters the seeds select, associate clusters
    /// with tracks, update, start new tracks, prune. `in_camera_view(p)` says whether a map
    /// point is inside the camera's field of view.
    pub fn update(
        &mut self,
        stamp: Stamp,
        clusters: &[Cluster],
        seeds: &[Seed],
        in_camera_view: &dyn Fn(Point2) -> bool,
    ) {
        if !stamp.is_finite() {
            return;
        }
        self.predict_to(stamp);
        let cfg = self.config.clone();
        let people: Vec<&Cluster> = clusters
            .iter()
            .filter(|c| c.is_person() && c.centre.is_finite())
            .collect();

        // Seeds select clusters (optimal, within the seed radius).
        let mut cluster_seed: Vec<Option<u64>> = vec![None; people.len()];
        let seed_cost = CostMatrix::from_fn(seeds.len(), people.len(), |s, c| {
            seeds[s].position.distance(people[c].centre)
        });
        for (s, c) in assign_gated(&seed_cost, cfg.seed_radius) {
            cluster_seed[c] = Some(seeds[s].image_track_id);
        }

        // Clusters ↔ tracks. Each track's nearest cluster: a seed carrying the track's own
        // image id pulls it to a cluster only if no other cluster lies nearer to its
        // prediction — when two people cross, the image tracker may swap ids, and geometry
        // must then win over the id.
        let lc = &cfg.lifecycle;
        let gated = lc.enabled;
        // Evidence that a person is there, enough to start or confirm a track.
        let evidence: Vec<bool> = (0..people.len())
            .map(|c| {
                !gated
                    || cluster_seed[c].is_some()
                    || (people[c].body_shaped && people[c].wall_distance >= lc.min_wall_distance)
            })
            .collect();
        let nearest: Vec<Option<usize>> = self
            .tracks
            .iter()
            .map(|tr| {
                let p = tr.belief.position();
                (0..people.len()).min_by(|&a, &b| {
                    p.distance(people[a].centre)
                        .total_cmp(&p.distance(people[b].centre))
                })
            })
            .collect();
        let spread: Vec<f64> = self
            .tracks
            .iter()
            .map(|tr| spread_penalty(&self.ekf, &tr.belief))
            .collect();
        let cost = |t: usize, c: usize| -> f64 {
            let tr = &self.tracks[t];
            if gated && !evidence[c] {
                // No evidence of a person (not body-shaped, or against a wall): only a
                // confirmed track that had evidence lately takes it (a grazing or occluded
                // view of its person), never a hypothesis. "Lately": within `shape_memory`
                // seconds, or with `shape_memory_updates`, fewer evidence-less updates in a
                // row than that (a coasted track only within `shape_memory_return_m`).
                let within_memory = tr
                    .last_evidence
                    .is_some_and(|s| stamp.since(s) <= lc.shape_memory);
                let recent = if lc.shape_memory_updates > 0 && self.time_rule_track != Some(tr.id) {
                    let close = lc.shape_memory_return_m <= 0.0
                        || tr.belief.position().distance(people[c].centre)
                            <= lc.shape_memory_return_m;
                    tr.last_evidence.is_some()
                        && tr.evidence_free_updates < lc.shape_memory_updates
                        && (within_memory || close)
                } else {
                    within_memory
                };
                if !(tr.confirmed && recent) {
                    return f64::INFINITY;
                }
            }
            let z = people[c].centre;
            let d = tr.belief.position().distance(z);
            let is_nearest = nearest[t] == Some(c);
            match (tr.image_track_id, cluster_seed[c]) {
                // The track's own id on its nearest cluster: the camera vouches for it.
                (Some(a), Some(b)) if a == b && is_nearest => {
                    if d <= cfg.same_id_gate_distance {
                        0.0
                    } else {
                        f64::INFINITY
                    }
                }
                // Another id on a cluster that is not the track's nearest never matches; on
                // the nearest one the ids may have swapped in the image, so (as for an own id
                // elsewhere, or no id) the likelihood decides.
                (Some(a), Some(b)) if a != b && !is_nearest => f64::INFINITY,
                _ => {
                    let m2 = self.ekf.mahalanobis2(&tr.belief, z);
                    if d > cfg.max_gate_distance || m2.is_nan() || m2 > cfg.gate_chi2 {
                        f64::INFINITY
                    } else {
                        m2 + spread[t]
                    }
                }
            }
        };
        // With `confirmed_first`, two stages: confirmed tracks first, on every cluster;
        // tentative ones on what is left. Otherwise one joint assignment, in which a
        // newcomer's tight tentative track keeps its cluster against a coasting confirmed
        // one (the likelihood decides). Gated by the
        // Mahalanobis distance above; the assignment's own gate only bounds the cost of
        // leaving a track unmatched.
        let gate = cfg.gate_chi2 + MAX_SPREAD_PENALTY;
        let (first_rows, second_rows): (Vec<usize>, Vec<usize>) = (0..self.tracks.len())
            .partition(|&t| !gated || !lc.confirmed_first || self.tracks[t].confirmed);
        let mut pairs: Vec<(usize, usize)> = Vec::new();
        let m1 = CostMatrix::from_fn(first_rows.len(), people.len(), |r, c| {
            cost(first_rows[r], c)
        });
        pairs.extend(
            assign_gated(&m1, gate)
                .into_iter()
                .map(|(r, c)| (first_rows[r], c)),
        );
        // Observation-centric recovery (after OC-SORT): a confirmed track that has coasted
        // past its gate takes an evidenced cluster still left near where it was last seen,
        // within the distance a person walks in the gap — the person came back out of an
        // occlusion, and is not a new person. With `recovery_first` it runs before the
        // tentative tracks take what the confirmed ones left (a hypothesis born on the
        // person's return would otherwise keep the cluster and start a second identity).
        let seeded_now: Vec<u64> = cluster_seed.iter().flatten().copied().collect();
        let recover = |pairs: &mut Vec<(usize, usize)>| {
            if !(gated && lc.recovery_max_distance > 0.0) {
                return;
            }
            let mut used = vec![false; people.len()];
            let mut matched = vec![false; self.tracks.len()];
            for &(t, c) in pairs.iter() {
                used[c] = true;
                matched[t] = true;
            }
            let rows: Vec<usize> = (0..self.tracks.len())
                .filter(|&t| {
                    let tr = &self.tracks[t];
                    !matched[t]
                        && tr.confirmed
                        && tr.last_z.is_some()
                        && tr
                            .last_lidar
                            .is_some_and(|l| stamp.since(l) >= lc.recovery_min_gap)
                })
                .collect();
            let cols: Vec<usize> = (0..people.len())
                .filter(|&c| !used[c] && evidence[c])
                .collect();
            if rows.is_empty() || cols.is_empty() {
                return;
            }
            let m3 = CostMatrix::from_fn(rows.len(), cols.len(), |r, c| {
                let tr = &self.tracks[rows[r]];
                let (ci, z) = (cols[c], people[cols[c]].centre);
                if let (Some(a), Some(b)) = (tr.image_track_id, cluster_seed[ci]) {
                    // Another image id on the cluster refuses it — unless the camera does not
                    // see the track's own image track now (`recovery_id_conflict_needs_own_seed`): after
                    // an occlusion the image tracker often starts a new id for the same person.
                    let own_seen =
                        !lc.recovery_id_conflict_needs_own_seed || seeded_now.contains(&a);
                    if a != b && own_seen {
                        return f64::INFINITY;
                    }
                }
                let gap = tr.last_lidar.map_or(0.0, |l| stamp.since(l));
                let reach = (lc.recovery_speed * gap).min(lc.recovery_max_distance);
                let d = tr.last_z.map_or(f64::INFINITY, |p| p.distance(z));
                if d <= reach {
                    d
                } else {
                    f64::INFINITY
                }
            });
            pairs.extend(
                assign_gated(&m3, lc.recovery_max_distance)
                    .into_iter()
                    .map(|(r, c)| (rows[r], cols[c])),
            );
        };
        if lc.recovery_first {
            recover(&mut pairs);
        }
        let mut cluster_used = vec![false; people.len()];
        for &(_, c) in &pairs {
            cluster_used[c] = true;
        }
        if !second_rows.is_empty() {
            let cols: Vec<usize> = (0..people.len()).filter(|&c| !cluster_used[c]).collect();
            let m2 = CostMatrix::from_fn(second_rows.len(), cols.len(), |r, c| {
                cost(second_rows[r], cols[c])
            });
            pairs.extend(
                assign_gated(&m2, gate)
                    .into_iter()
                    .map(|(r, c)| (second_rows[r], cols[c])),
            );
        }
        if !lc.recovery_first {
            recover(&mut pairs);
        }
        for t in &mut self.tracks {
            t.measured = false;
        }
        let mut bindings = Vec::new();
        for &(ti, ci) in &pairs {
            cluster_used[ci] = true;
            let z = people[ci].centre;
            let t = &mut self.tracks[ti];
            let updated = match (t.updates, t.first) {
                (1, Some((z0, t0))) => Ok(self.ekf.init_from_two(z0, z, stamp.since(t0))),
                _ => self.ekf.update(&t.belief, z),
            };
            if let Ok(b) = updated {
                t.belief = b;
                t.updates += 1;
                t.last_lidar = Some(stamp);
                t.measured = true;
                t.misses = 0;
                t.last_z = Some(z);
                if evidence[ci] {
                    t.last_evidence = Some(stamp);
                    t.evidence_free_updates = 0;
                } else {
                    t.evidence_free_updates = t.evidence_free_updates.saturating_add(1);
                }
                if !t.confirmed && evidence[ci] {
                    t.hits += 1;
                    let seeded = cluster_seed[ci].is_some() && lc.seed_confirms;
                    t.confirmed = seeded || t.hits >= lc.confirm_hits;
                }
                if t.first.is_none() {
                    t.first = Some((z, stamp));
                }
                // A track keeps its image id against a conflicting seed (see above); only a
                // confirmed track carries one.
                if let Some(img) = cluster_seed[ci] {
                    if t.confirmed && t.image_track_id.is_none_or(|own| own == img) {
                        bindings.push((t.id, img));
                    }
                }
            }
        }
        for t in &mut self.tracks {
            if !t.measured {
                t.misses = t.misses.saturating_add(1);
            }
        }
        // Tentative tracks die on misses.
        self.tracks
            .retain(|t| t.confirmed || t.misses <= lc.max_tentative_misses);
        for ci in 0..people.len() {
            if cluster_used[ci] || !evidence[ci] {
                continue;
            }
            let z = people[ci].centre;
            let seeded = cluster_seed[ci].is_some();
            if !(seeded || (cfg.track_outside_camera && !in_camera_view(z))) {
                continue;
            }
            let id = self.next_id;
            self.next_id += 1;
            let confirmed = !gated || (seeded && lc.seed_confirms) || lc.confirm_hits <= 1;
            self.tracks.push(PersonTrack {
                id,
                belief: self.ekf.init(z),
                stamp,
                born: stamp,
                last_lidar: Some(stamp),
                updates: 1,
                image_track_id: None,
                measured: true,
                confirmed,
                hits: 1,
                misses: 0,
                last_evidence: Some(stamp),
                last_z: Some(z),
                evidence_free_updates: 0,
                first: Some((z, stamp)),
            });
            if let Some(img) = cluster_seed[ci] {
                if confirmed {
                    bindings.push((id, img));
                }
            }
        }
        for (pid, img) in bindings {
            self.bind(pid, img);
        }
        self.prune(stamp);
        for t in &self.tracks {
            debug_assert!(t.belief.cov_is_valid());
        }
    }

    /// Every confirmed track as the planner's [`TrackedPerson`], in id order (tentative
    /// tracks are hypotheses, not people).
    pub fn people(&self) -> Vec<TrackedPerson> {
        self.tracks
            .iter()
            .filter(|t| t.confirmed)
            .map(PersonTrack::to_tracked_person)
            .collect()
    }

    /// Ids of the confirmed tracks seen at `now` (LiDAR-updated within
    /// [`FusionConfig::seen_max_coast_s`]), in id order; the rest of [`Self::people`] coasts.
    pub fn seen_ids(&self, now: Stamp) -> Vec<u64> {
        let window = self.config.seen_max_coast_s;
        self.tracks
            .iter()
            .filter(|t| t.confirmed)
            .filter(|t| {
                // NaN or negative windows see nothing; an infinite one sees every track.
                window >= self.ekf.params.prune_after
                    || t.last_lidar.is_some_and(|l| now.since(l) <= window)
            })
            .map(|t| t.id)
            .collect()
    }

    /// The paper's per-person EKF every track runs (read-only).
    pub fn ekf(&self) -> &PersonEkf {
        &self.ekf
    }

    /// Track `id`'s belief coasted to `stamp` (as it is when `stamp` is not later).
    pub fn belief_at(&self, id: u64, stamp: Stamp) -> Option<PersonBelief> {
        self.track(id).map(|t| {
            let dt = stamp.since(t.stamp);
            if dt > 0.0 {
                self.ekf.predict(&t.belief, dt)
            } else {
                t.belief.clone()
            }
        })
    }

    /// The paper's 1 m camera reset (§III-B) of track `id` against a camera point taken at
    /// `stamp`. Frames arrive late: the track is compared where it was at the capture time
    /// (shifted back along its motion) and the reset belief is shifted forward again.
    /// Returns whether the track was reset.
    pub fn reset_to_camera(&mut self, id: u64, position: Point2, stamp: Stamp) -> bool {
        let Some(track) = self.tracks.iter_mut().find(|t| t.id == id) else {
            return false;
        };
        let back = stamp.since(track.stamp);
        let mut shifted = track.belief.clone();
        let v = track.belief.speed() * back;
        shifted.mean[0] += v * track.belief.heading().cos();
        shifted.mean[1] += v * track.belief.heading().sin();
        let Some(mut reset) = self.ekf.reset_if_drifted(&shifted, position) else {
            return false;
        };
        reset.mean[0] -= v * reset.mean[2].cos();
        reset.mean[1] -= v * reset.mean[2].sin();
        track.belief = reset;
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::person_ekf::PersonEkfConfig;

    fn cluster(c: Point2) -> Cluster {
        Cluster::person_at(c)
    }

    fn tracker() -> PeopleTracker {
        PeopleTracker::new(
            PersonEkf::new(PersonEkfConfig::default()),
            FusionConfig::default(),
        )
    }

    #[test]
    fn seeded_and_out_of_view_clusters_get_tracks_unseeded_in_view_do_not() {
        let mut pt = tracker();
        let in_view = |p: Point2| p.x > 0.0;
        let seeds = [Seed {
            image_track_id: 7,
            position: Point2::new(3.1, 0.0),
            stamp: Stamp(0.0),
        }];
        let cl = [
            cluster(Point2::new(3.0, 0.0)),
            cluster(Point2::new(4.0, 2.0)),
            cluster(Point2::new(-2.0, 0.0)),
        ];
        pt.update(Stamp(0.0), &cl, &seeds, &in_view);
        assert_eq!(pt.tracks().len(), 2);
        assert_eq!(
            pt.bound_to(7).unwrap().belief.position(),
            Point2::new(3.0, 0.0)
        );
    }

    #[test]
    fn walkers_crossing_keep_their_lidar_ids() {
        let mut pt = tracker();
        let in_view = |_: Point2| false;
        let mut ids = None;
        for k in 0..60 {
            let t = k as f64 * 0.1;
            let a = Point2::new(t, 0.0);
            let b = Point2::new(6.0 - t, 0.8);
            pt.update(Stamp(t), &[cluster(a), cluster(b)], &[], &in_view);
            let near = |p: Point2| {
                pt.tracks()
                    .iter()
                    .min_by(|x, y| {
                        x.belief
                            .position()
                            .distance(p)
                            .total_cmp(&y.belief.position().distance(p))
                    })
                    .unwrap()
                    .id
            };
            let now = (near(a), near(b));
            if let Some(prev) = ids {
                assert_eq!(prev, now, "ids swapped at t = {t}");
            }
            ids = Some(now);
        }
        assert_eq!(pt.tracks().len(), 2);
        let tp = pt.people();
        assert!(tp.iter().all(|p| (p.speed - 1.0).abs() < 0.3), "{tp:?}");
    }

    #[test]
    fn a_stale_diffuse_track_does_not_steal_a_walkers_cluster() {
        // A walker tracked for 3 s, and beside it a track that has coasted unobserved for 3 s
        // (another person who walked out of sight): the walker's cluster lies closer, in
        // Mahalanobis terms, to the diffuse one. The walker's own track must keep it.
        let mut pt = tracker();
        let in_view = |_: Point2| false;
        // The other person, seen long enough to be confirmed (the lifecycle's 4 hits).
        for k in -3..=0 {
            let t = Stamp(k as f64 * 0.1);
            pt.update(t, &[cluster(Point2::new(5.0, 5.0))], &[], &in_view);
        }
        let stale = pt.tracks()[0].id;
        for k in 0..=30 {
            let t = k as f64 * 0.1;
            let a = Point2::new(0.3 * t, 0.0);
            pt.update(Stamp(t + 0.05), &[cluster(a)], &[], &in_view);
        }
        let walker = pt
            .tracks()
            .iter()
            .find(|t| t.id != stale)
            .expect("walker track")
            .id;
        // The stale track now sits beside the walker, with a much wider covariance, and the
        // walker's cluster comes 0.3 m off its prediction (localisation error, body shape).
        pt.track_mut(stale).unwrap().belief.mean[0] = 0.92;
        pt.track_mut(stale).unwrap().belief.mean[1] = 0.35;
        let z = Point2::new(0.92, 0.3);
        let (w, s) = (pt.track(walker).unwrap(), pt.track(stale).unwrap());
        let (wb, sb) = (
            pt.ekf.predict(&w.belief, 0.05),
            pt.ekf.predict(&s.belief, 0.05),
        );
        assert!(
            pt.ekf.mahalanobis2(&sb, z) < pt.ekf.mahalanobis2(&wb, z),
            "set-up: the stale track must fit better by Mahalanobis alone"
        );
        pt.update(Stamp(3.1), &[cluster(z)], &[], &in_view);
        assert!(
            pt.track(walker).unwrap().measured,
            "the walker kept its cluster"
        );
        assert!(!pt.track(stale).unwrap().measured);
    }

    #[test]
    fn swapped_image_ids_do_not_swap_two_close_walkers() {
        // Two walkers side by side 0.6 m apart, bound to image tracks 1 and 2. The image
        // tracker swaps their ids for a frame: seed 1 lands on walker B, seed 2 on walker A.
        // Each LiDAR track must stay on its own walker and keep its id.
        let mut pt = tracker();
        let in_view = |_: Point2| true;
        let seeds_at = |t: f64, a: Point2, b: Point2| {
            [
                Seed {
                    image_track_id: 1,
                    position: a,
                    stamp: Stamp(t),
                },
                Seed {
                    image_track_id: 2,
                    position: b,
                    stamp: Stamp(t),
                },
            ]
        };
        let (mut a, mut b) = (Point2::ZERO, Point2::new(0.0, 0.6));
        for k in 0..20 {
            let t = k as f64 * 0.1;
            a = Point2::new(0.3 * t, 0.0);
            b = Point2::new(0.3 * t, 0.6);
            pt.update(
                Stamp(t),
                &[cluster(a), cluster(b)],
                &seeds_at(t, a, b),
                &in_view,
            );
        }
        let (ta, tb) = (pt.bound_to(1).unwrap().id, pt.bound_to(2).unwrap().id);
        let t = 2.0;
        let (a2, b2) = (Point2::new(a.x + 0.03, 0.0), Point2::new(b.x + 0.03, 0.6));
        pt.update(
            Stamp(t),
            &[cluster(a2), cluster(b2)],
            &seeds_at(t, b2, a2),
            &in_view,
        );
        assert!(pt.track(ta).unwrap().belief.position().distance(a2) < 0.2);
        assert!(pt.track(tb).unwrap().belief.position().distance(b2) < 0.2);
        assert_eq!(pt.bound_to(1).map(|t| t.id), Some(ta), "ids kept");
        assert_eq!(pt.bound_to(2).map(|t| t.id), Some(tb));
    }

    #[test]
    fn a_person_back_under_a_new_image_id_is_recovered_only_with_the_switch() {
        // A confirmed person bound to image track 1, standing at the origin, hidden for 1 s,
        // back 1.4 m away (beyond the 1 m gate, within the 1.5 m/s recovery reach) under a
        // new image id 2 while image track 1 has no seed.
        let run = |switch: bool| {
            let mut pt = tracker();
            pt.config.lifecycle.recovery_id_conflict_needs_own_seed = switch;
            let in_view = |_: Point2| true;
            let seed = |id: u64, p: Point2, t: f64| Seed {
                image_track_id: id,
                position: p,
                stamp: Stamp(t),
            };
            for k in 0..5 {
                let t = k as f64 * 0.1;
                pt.update(
                    Stamp(t),
                    &[cluster(Point2::ZERO)],
                    &[seed(1, Point2::ZERO, t)],
                    &in_view,
                );
            }
            let id = pt.bound_to(1).expect("bound").id;
            for k in 5..14 {
                pt.update(Stamp(k as f64 * 0.1), &[], &[], &in_view);
            }
            let back = Point2::new(1.4, 0.0);
            pt.update(
                Stamp(1.4),
                &[cluster(back)],
                &[seed(2, back, 1.4)],
                &in_view,
            );
            (id, pt)
        };
        let (id, pt) = run(true);
        assert_eq!(pt.tracks().len(), 1, "no second identity");
        assert!(
            pt.track(id).unwrap().measured,
            "the coasting track took its person back"
        );
        let (id, pt) = run(false);
        assert!(
            !pt.track(id).unwrap().measured,
            "the session-4 rule refuses another id"
        );
        assert_eq!(pt.tracks().len(), 2);
    }

    #[test]
    fn a_coasting_track_is_kept_for_the_planner_but_not_reported_as_seen() {
        // A confirmed person (4 hits), last seen at t = 0, then hidden.
        let mut pt = tracker();
        let in_view = |_: Point2| false;
        for k in -3..=0 {
            let t = Stamp(k as f64 * 0.1);
            pt.update(t, &[cluster(Point2::new(2.0, 1.0))], &[], &in_view);
        }
        let id = pt.tracks()[0].id;
        assert_eq!(pt.seen_ids(Stamp(0.0)), vec![id]);
        // 0.4 s of missed scans: still seen (a dropped scan does not hide a person).
        for k in 1..=4 {
            pt.update(Stamp(k as f64 * 0.1), &[], &[], &in_view);
        }
        assert_eq!(pt.seen_ids(Stamp(0.4)), vec![id]);
        // 2 s: coasting — still a person for the planner, no longer seen.
        pt.predict_to(Stamp(2.0));
        assert_eq!(pt.people().len(), 1);
        assert!(pt.seen_ids(Stamp(2.0)).is_empty());
        // A window at or above the prune time reports every confirmed track (the old output).
        pt.config.seen_max_coast_s = 5.0;
        assert_eq!(pt.seen_ids(Stamp(2.0)), vec![id]);
        pt.config.seen_max_coast_s = f64::NAN;
        assert!(pt.seen_ids(Stamp(0.0)).is_empty(), "NaN sees nothing");
    }

    #[test]
    fn unobserved_tracks_are_pruned_after_five_seconds() {
        // A confirmed person (4 hits, the lifecycle's default), last seen at t = 0.
        let mut pt = tracker();
        for k in -3..=0 {
            let t = Stamp(k as f64 * 0.1);
            pt.update(t, &[cluster(Point2::new(1.0, 1.0))], &[], &|_| false);
        }
        assert_eq!(pt.people().len(), 1);
        pt.update(Stamp(4.9), &[], &[], &|_| false);
        assert_eq!(pt.tracks().len(), 1);
        pt.update(Stamp(5.0), &[], &[], &|_| false);
        assert!(pt.tracks().is_empty());
    }

    #[test]
    fn a_person_who_turns_back_while_hidden_keeps_their_track() {
        // A walker at 1 m/s, hidden for 1 s in which they turn back: they reappear 1.3 m
        // behind the coasting prediction, outside the association gate. The recovery stage
        // gives the cluster to the person's own track instead of a new hypothesis.
        let run = |recovery: bool| {
            let mut pt = tracker();
            if !recovery {
                pt.config.lifecycle.recovery_max_distance = 0.0;
            }
            for k in 0..=20 {
                let t = k as f64 * 0.1;
                pt.update(Stamp(t), &[cluster(Point2::new(t, 0.0))], &[], &|_| false);
            }
            let id = pt.people()[0].id;
            for k in 21..30 {
                pt.update(Stamp(k as f64 * 0.1), &[], &[], &|_| false);
            }
            pt.update(Stamp(3.0), &[cluster(Point2::new(1.7, 0.0))], &[], &|_| {
                false
            });
            (id, pt.track(id).unwrap().measured)
        };
        assert!(!run(false).1, "set-up: outside the ordinary gate");
        assert!(run(true).1, "recovered by its own track");
    }

    #[test]
    fn a_tentative_track_dies_on_misses_and_is_not_a_person() {
        let mut pt = tracker();
        pt.update(Stamp(0.0), &[cluster(Point2::new(1.0, 1.0))], &[], &|_| {
            false
        });
        assert_eq!(pt.tracks().len(), 1);
        assert!(pt.people().is_empty(), "one scan is no person");
        pt.update(Stamp(0.1), &[], &[], &|_| false);
        assert_eq!(pt.tracks().len(), 1, "one miss is allowed");
        pt.update(Stamp(0.2), &[], &[], &|_| false);
        assert!(pt.tracks().is_empty(), "two misses kill a hypothesis");
    }

    #[test]
    fn a_seeded_cluster_is_a_person_at_once_and_an_unshaped_one_starts_nothing() {
        let mut pt = tracker();
        let seeds = [Seed {
            image_track_id: 3,
            position: Point2::new(2.0, 0.0),
            stamp: Stamp(0.0),
        }];
        let mut flat = cluster(Point2::new(-3.0, 0.0));
        flat.body_shaped = false;
        pt.update(
            Stamp(0.0),
            &[cluster(Point2::new(2.0, 0.1)), flat],
            &seeds,
            &|p| p.x > 0.0,
        );
        assert_eq!(pt.tracks().len(), 1);
        assert_eq!(pt.people().len(), 1);
        assert!(pt.bound_to(3).is_some());
    }

    #[test]
    fn a_person_back_from_behind_someone_as_a_partial_arc_keeps_their_track() {
        // Two walkers in file at 1 m/s, 0.75 m apart (paper-11 seed 3, 117 s): the rear one
        // walks behind the front one for 2 s (no cluster), then reappears as a partly hidden
        // arc — not body-shaped, no evidence. Counted from the last evidence (the session-4
        // rule) the rear track may not take that arc, and the assignment hands it the front
        // walker's cluster, the front track the arc: both identities swap. Counted over
        // evidence-less updates, coasting is no reason to refuse — except for the track held
        // to the time rule (the target's, `hold_to_evidence_time`).
        let run = |updates: u32, hold_rear: bool| {
            let mut pt = tracker();
            pt.config.lifecycle.shape_memory_updates = updates;
            let front = |t: f64| Point2::new(0.75 + t, 0.0);
            let rear = |t: f64| Point2::new(t, 0.1);
            for k in 0..=20 {
                let t = k as f64 * 0.1;
                pt.update(
                    Stamp(t),
                    &[cluster(front(t)), cluster(rear(t))],
                    &[],
                    &|_| false,
                );
            }
            let id_of = |pt: &PeopleTracker, p: Point2| {
                pt.tracks()
                    .iter()
                    .min_by(|a, b| {
                        a.belief
                            .position()
                            .distance(p)
                            .total_cmp(&b.belief.position().distance(p))
                    })
                    .map(|t| t.id)
            };
            let (f0, r0) = (id_of(&pt, front(2.0)), id_of(&pt, rear(2.0)));
            if hold_rear {
                pt.hold_to_evidence_time(r0);
            }
            for k in 21..=40 {
                let t = k as f64 * 0.1;
                pt.update(Stamp(t), &[cluster(front(t))], &[], &|_| false);
            }
            let t = 4.1;
            let mut arc = cluster(rear(t));
            arc.body_shaped = false;
            pt.update(Stamp(t), &[cluster(front(t)), arc], &[], &|_| false);
            let holds = |id: Option<u64>, p: Point2| {
                pt.track(id.unwrap()).is_some_and(|tr| {
                    tr.measured && tr.last_z.is_some_and(|z| z.distance(p) < 1e-9)
                })
            };
            (holds(f0, front(t)), holds(r0, rear(t)))
        };
        assert_eq!(
            run(0, false),
            (false, false),
            "set-up: the session-4 rule swaps them"
        );
        assert_eq!(run(10, false), (true, true), "each keeps their own");
        assert_eq!(
            run(10, true),
            (false, false),
            "a track held to the time rule (the target's) is refused the arc"
        );
    }
}
