//! Persistent person identities around the paper's per-person EKF tracker ([`crate::people`]).
//!
//! The paper prunes a LiDAR track 5 s after its last update; a person who is out of sight for
//! longer comes back as a new track with a new id, and a person who reappears away from
//! where their track coasts gets a second track while the first one still coasts. This layer
//! keeps what the tracker forgets, and leaves the EKF (state, P0, Q, R, 1 m reset, 5 s prune)
//! as the paper specifies it:
//!
//! - every confirmed track has an appearance gallery: the camera embeddings of the image
//!   track bound to it, fed frame by frame ([`IdentityLayer::observe_feature`]);
//! - when a confirmed track is pruned, its identity goes *dormant*: last measured position,
//!   stamp and gallery, kept for `dormant_max_s`;
//! - a newly confirmed track may, within `link_window_s` of its confirmation, be *linked* to a
//!   dormant identity — or to a confirmed track that has coasted unmeasured for at least
//!   `merge_coasting_after_s` (a duplicate: the coasting track is removed) — when the person
//!   could have walked the distance in the gap (`walk_speed`), the galleries' centroids agree
//!   (`appearance_gate`; without appearance only over short gaps), and the choice is
//!   unambiguous: one global assignment between the new tracks and the candidates, each link
//!   beating every other candidate in its row and column by `margin`. A linked track takes
//!   the identity's id (the id the planner, the target and the evaluation see).
//!
//! Everything is deterministic (ordered maps, no clocks); off by default
//! ([`IdentityConfig::enabled`]).

use crate::assignment::{assign_gated, CostMatrix};
use crate::deepsort::cosine_similarity;
use crate::people::PeopleTracker;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, VecDeque};
use tagalong_core::{Point2, Stamp};

/// Re-identification of people across the paper's prune and of duplicates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IdentityConfig {
    /// Keep identities past the prune and link new tracks to them. Default false (the
    /// paper's ids: every new track is a new person).
    pub enabled: bool,
    /// A dormant identity is forgotten this long after its last LiDAR update, s. Default 60.
    pub dormant_max_s: f64,
    /// The fastest a person is assumed to walk while unseen, m/s. Default 1.6.
    pub walk_speed: f64,
    /// Added to the reach `walk_speed` × gap (localisation and cluster-centre error), m.
    /// Default 0.5.
    pub reach_slack_m: f64,
    /// Reach cap: no link farther than this from where the identity was last measured, m
    /// (≤ 0: no cap). Default 15.
    pub max_link_distance_m: f64,
    /// A track may be linked this long after it was confirmed (appearance evidence builds up
    /// over the first frames), s. 0: only in the scan it is confirmed. Default 1.0.
    pub link_window_s: f64,
    /// Features each gallery needs before appearance is compared. Default 5.
    pub min_features: usize,
    /// Largest cosine distance between the two galleries' centroids for a link. The
    /// simulator's embeddings measure (centroid against a mature gallery) median 0.078 / p90
    /// 0.134 for the same person and p10 0.135 / median 0.190 for others. Default 0.12.
    pub appearance_gate: f64,
    /// Without appearance on both sides, a link needs a gap of at most this, s (≤ 0: never).
    /// The paper prunes at 5 s, so the default only merges duplicates. Default 3.0.
    pub geometry_only_max_gap_s: f64,
    /// The cost margin by which a link must beat every other candidate of its new track and
    /// every other new track of its candidate (costs: geometry (d / reach)² ∈ [0, 1] plus
    /// appearance distance / gate ∈ [0, 1], or 1 when not compared). Default 0.3.
    pub margin: f64,
    /// A confirmed track unmeasured for at least this long is a candidate too (a duplicate:
    /// merged into the new track that takes its id), s; ≤ 0 turns merging off. Default 1.0.
    pub merge_coasting_after_s: f64,
    /// Features kept per identity (newest). Default 100.
    pub gallery_budget: usize,
    /// A frame's feature feeds a track's gallery only if the image track's floor seed lies
    /// within this of the track, m. Default 0.6.
    pub feature_max_offset_m: f64,
}

impl Default for IdentityConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            dormant_max_s: 60.0,
            walk_speed: 1.6,
            reach_slack_m: 0.5,
            max_link_distance_m: 15.0,
            link_window_s: 1.0,
            min_features: 5,
            appearance_gate: 0.12,
            geometry_only_max_gap_s: 3.0,
            margin: 0.3,
            merge_coasting_after_s: 1.0,
            gallery_budget: 100,
            feature_max_offset_m: 0.6,
        }
    }
}

/// Unit appearance features, newest last, with their running sum (the centroid's direction).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Gallery {
    features: VecDeque<Vec<f32>>,
    sum: Vec<f64>,
}

impl Gallery {
    pub fn len(&self) -> usize {
        self.features.len()
    }

    pub fn is_empty(&self) -> bool {
        self.features.is_empty()
    }

    /// Add a feature (of the gallery's length; a first feature sets it), dropping the oldest
    /// beyond `budget`. Non-finite features are ignored.
    pub fn push(&mut self, f: &[f32], budget: usize) {
        if f.is_empty() || f.iter().any(|x| !x.is_finite()) || budget == 0 {
            return;
        }
        if self.sum.is_empty() {
            self.sum = vec![0.0; f.len()];
        } else if self.sum.len() != f.len() {
            return;
        }
        for (s, &x) in self.sum.iter_mut().zip(f) {
            *s += x as f64;
        }
        self.features.push_back(f.to_vec());
        while self.features.len() > budget {
            if let Some(old) = self.features.pop_front() {
                for (s, &x) in self.sum.iter_mut().zip(&old) {
                    *s -= x as f64;
                }
            }
        }
    }

    /// Append another gallery (older features first: `self` then `newer`).
    pub fn extend(&mut self, newer: &Gallery, budget: usize) {
        for f in &newer.features {
            self.push(f, budget);
        }
    }

    fn centroid(&self) -> Option<Vec<f32>> {
        (!self.features.is_empty()).then(|| self.sum.iter().map(|&s| s as f32).collect())
    }

    /// Cosine distance between the two centroids; `None` when either is empty or the lengths
    /// differ.
    pub fn centroid_distance(&self, other: &Gallery) -> Option<f64> {
        let (a, b) = (self.centroid()?, other.centroid()?);
        cosine_similarity(&a, &b).map(|s| 1.0 - s)
    }
}

/// What the layer knows of a live track.
#[derive(Debug, Clone)]
struct Live {
    born: Stamp,
    /// Where the track was first measured.
    first_pos: Point2,
    last_pos: Point2,
    last_seen: Stamp,
    confirmed_at: Option<Stamp>,
    /// Linked, or its link window closed: it is its own identity now.
    decided: bool,
    gallery: Gallery,
}

/// A pruned person.
#[derive(Debug, Clone)]
struct Dormant {
    id: u64,
    last_pos: Point2,
    last_seen: Stamp,
    gallery: Gallery,
}

/// One link the layer made (for diagnosis and tests).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Link {
    /// The new track's id before the link.
    pub from: u64,
    /// The identity's id it now carries.
    pub to: u64,
    /// Whether the identity was a coasting duplicate (removed) rather than a pruned person.
    pub merged_duplicate: bool,
    pub stamp: Stamp,
}

/// The dormant identities, the live tracks' galleries, and the linking.
#[derive(Debug, Clone)]
pub struct IdentityLayer {
    pub config: IdentityConfig,
    live: BTreeMap<u64, Live>,
    dormant: Vec<Dormant>,
    links: Vec<Link>,
}

/// A linking candidate: a dormant identity or a coasting live track.
struct Candidate<'a> {
    id: u64,
    last_pos: Point2,
    last_seen: Stamp,
    gallery: &'a Gallery,
    coasting: bool,
}

impl IdentityLayer {
    pub fn new(config: IdentityConfig) -> Self {
        Self {
            config,
            live: BTreeMap::new(),
            dormant: Vec::new(),
            links: Vec::new(),
        }
    }

    /// Links made so far, oldest first.
    pub fn links(&self) -> &[Link] {
        &self.links
    }

    /// Ids of the dormant identities, oldest pruned first.
    pub fn dormant_ids(&self) -> Vec<u64> {
        self.dormant.iter().map(|d| d.id).collect()
    }

    /// Features in the gallery of live track `id` (0 if unknown).
    pub fn gallery_len(&self, id: u64) -> usize {
        self.live.get(&id).map_or(0, |l| l.gallery.len())
    }

    /// A camera feature of the person on LiDAR track `person_id` (a unit embedding of the
    /// image track bound to it). Ignored when the layer is off or the track is unknown.
    pub fn observe_feature(&mut self, person_id: u64, feature: &[f32]) {
        if !self.config.enabled {
            return;
        }
        let budget = self.config.gallery_budget;
        if let Some(l) = self.live.get_mut(&person_id) {
            l.gallery.push(feature, budget);
        }
    }

    /// After a scan's update: learn the tracks' states, make the pruned ones dormant, forget
    /// old identities, and link newly confirmed tracks (renaming them in `people`). Tracks in
    /// `exclude` (the target's LiDAR track: its re-acquisition is the target tracker's) are
    /// neither linked nor merged. Returns the links made in this step.
    pub fn step(&mut self, now: Stamp, people: &mut PeopleTracker, exclude: &[u64]) -> Vec<Link> {
        if !self.config.enabled || !now.is_finite() {
            return Vec::new();
        }
        self.observe_tracks(now, people);
        let cfg = self.config.clone();
        // Link windows close.
        for l in self.live.values_mut() {
            if let Some(c) = l.confirmed_at {
                if !l.decided && now.since(c) > cfg.link_window_s.max(0.0) {
                    l.decided = true;
                }
            }
        }
        let rows: Vec<u64> = self
            .live
            .iter()
            .filter(|(id, l)| l.confirmed_at.is_some() && !l.decided && !exclude.contains(id))
            .map(|(&id, _)| id)
            .collect();
        if rows.is_empty() {
            return Vec::new();
        }
        let mut cands: Vec<Candidate<'_>> = self
            .dormant
            .iter()
            .map(|d| Candidate {
                id: d.id,
                last_pos: d.last_pos,
                last_seen: d.last_seen,
                gallery: &d.gallery,
                coasting: false,
            })
            .collect();
        if cfg.merge_coasting_after_s > 0.0 {
            cands.extend(
                self.live
                    .iter()
                    .filter(|(id, l)| {
                        l.confirmed_at.is_some()
                            && !rows.contains(id)
                            && !exclude.contains(id)
                            && now.since(l.last_seen) >= cfg.merge_coasting_after_s
                    })
                    .map(|(&id, l)| Candidate {
                        id,
                        last_pos: l.last_pos,
                        last_seen: l.last_seen,
                        gallery: &l.gallery,
                        coasting: true,
                    }),
            );
        }
        if cands.is_empty() {
            return Vec::new();
        }
        let cost = CostMatrix::from_fn(rows.len(), cands.len(), |r, c| {
            self.link_cost(&self.live[&rows[r]], &cands[c])
        });
        let mut accepted: Vec<(u64, u64, bool)> = Vec::new();
        for (r, c) in assign_gated(&cost, 2.0) {
            let x = cost.get(r, c);
            let rival = (0..cands.len())
                .filter(|&k| k != c)
                .map(|k| cost.get(r, k))
                .chain((0..rows.len()).filter(|&k| k != r).map(|k| cost.get(k, c)))
                .any(|y| y.is_finite() && y < x + cfg.margin);
            if !rival {
                accepted.push((rows[r], cands[c].id, cands[c].coasting));
            }
        }
        drop(cands);
        let mut made = Vec::new();
        for (from, to, coasting) in accepted {
            if coasting {
                people.remove(to);
            }
            if !people.rename(from, to) {
                continue;
            }
            let Some(mut l) = self.live.remove(&from) else {
                continue;
            };
            let old = if coasting {
                self.live.remove(&to).map(|o| o.gallery)
            } else {
                let i = self.dormant.iter().position(|d| d.id == to);
                i.map(|i| self.dormant.remove(i).gallery)
            };
            if let Some(mut g) = old {
                g.extend(&l.gallery, cfg.gallery_budget);
                l.gallery = g;
            }
            l.decided = true;
            self.live.insert(to, l);
            let link = Link {
                from,
                to,
                merged_duplicate: coasting,
                stamp: now,
            };
            self.links.push(link);
            made.push(link);
        }
        made
    }

    /// Learn the live tracks; the confirmed ones that are gone become dormant.
    fn observe_tracks(&mut self, now: Stamp, people: &PeopleTracker) {
        for t in people.tracks() {
            let pos = t.last_z.unwrap_or_else(|| t.belief.position());
            let l = self.live.entry(t.id).or_insert_with(|| Live {
                born: t.born,
                first_pos: pos,
                last_pos: pos,
                last_seen: t.last_lidar.unwrap_or(t.born),
                confirmed_at: None,
                decided: false,
                gallery: Gallery::default(),
            });
            l.last_pos = pos;
            l.last_seen = t.last_lidar.unwrap_or(t.born);
            if t.confirmed && l.confirmed_at.is_none() {
                l.confirmed_at = Some(now);
            }
        }
        let gone: Vec<u64> = self
            .live
            .keys()
            .copied()
            .filter(|&id| people.track(id).is_none())
            .collect();
        for id in gone {
            if let Some(l) = self.live.remove(&id) {
                if l.confirmed_at.is_some() {
                    self.dormant.push(Dormant {
                        id,
                        last_pos: l.last_pos,
                        last_seen: l.last_seen,
                        gallery: l.gallery,
                    });
                }
            }
        }
        let keep = self.config.dormant_max_s;
        self.dormant.retain(|d| now.since(d.last_seen) <= keep);
    }

    /// Cost of giving the new track `n` the identity `c` (∞: not allowed).
    fn link_cost(&self, n: &Live, c: &Candidate<'_>) -> f64 {
        let cfg = &self.config;
        let gap = n.born.since(c.last_seen);
        // NaN fails too.
        if gap.is_nan() || gap <= 0.0 {
            return f64::INFINITY;
        }
        let mut reach = cfg.walk_speed * gap + cfg.reach_slack_m;
        if cfg.max_link_distance_m > 0.0 {
            reach = reach.min(cfg.max_link_distance_m);
        }
        let d = c.last_pos.distance(n.first_pos);
        if d.is_nan() || d > reach {
            return f64::INFINITY;
        }
        let geometry = (d / reach).powi(2);
        let enough = n.gallery.len() >= cfg.min_features && c.gallery.len() >= cfg.min_features;
        let appearance = match enough.then(|| n.gallery.centroid_distance(c.gallery)) {
            Some(Some(a)) if a <= cfg.appearance_gate => a / cfg.appearance_gate,
            Some(Some(_)) => return f64::INFINITY,
            _ if gap <= cfg.geometry_only_max_gap_s => 1.0,
            _ => return f64::INFINITY,
        };
        geometry + appearance
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clustering::Cluster;
    use crate::people::FusionConfig;
    use crate::person_ekf::{PersonEkf, PersonEkfConfig};

    fn cluster(c: Point2) -> Cluster {
        Cluster::person_at(c)
    }

    fn layer() -> IdentityLayer {
        IdentityLayer::new(IdentityConfig {
            enabled: true,
            ..IdentityConfig::default()
        })
    }

    fn tracker() -> PeopleTracker {
        PeopleTracker::new(
            PersonEkf::new(PersonEkfConfig::default()),
            FusionConfig::default(),
        )
    }

    /// A unit feature pointing mostly along axis `k` of 8, with a per-frame wobble.
    fn feature(k: usize, frame: usize) -> Vec<f32> {
        let mut f = vec![0.05f32; 8];
        f[k] = 1.0;
        f[(k + 1 + frame % 3) % 8] += 0.1;
        f
    }

    /// Scans of the given people (positions at t) from `t0` to `t1`, at 10 Hz; person `i`
    /// shows appearance `looks[i]` (None: outside the camera's view).
    #[allow(clippy::too_many_arguments)]
    fn run(
        pt: &mut PeopleTracker,
        il: &mut IdentityLayer,
        t0: f64,
        t1: f64,
        people: &dyn Fn(f64) -> Vec<Point2>,
        looks: &[Option<usize>],
    ) {
        let n = ((t1 - t0) / 0.1).round() as usize;
        for k in 0..=n {
            let t = t0 + k as f64 * 0.1;
            let ps = people(t);
            let cl: Vec<Cluster> = ps.iter().map(|&p| cluster(p)).collect();
            pt.update(Stamp(t), &cl, &[], &|_| false);
            for (i, &p) in ps.iter().enumerate() {
                if let Some(Some(look)) = looks.get(i) {
                    let id = pt
                        .tracks()
                        .iter()
                        .filter(|tr| tr.confirmed && tr.belief.position().distance(p) < 0.3)
                        .map(|tr| tr.id)
                        .next();
                    if let Some(id) = id {
                        il.observe_feature(id, &feature(*look, k));
                    }
                }
            }
            il.step(Stamp(t), pt, &[]);
        }
    }

    fn id_near(pt: &PeopleTracker, p: Point2) -> Option<u64> {
        pt.tracks()
            .iter()
            .filter(|t| t.confirmed && t.belief.position().distance(p) < 0.5)
            .map(|t| t.id)
            .next()
    }

    #[test]
    fn a_person_back_after_the_prune_gets_their_old_id() {
        let mut pt = tracker();
        let mut il = layer();
        let a = Point2::new(2.0, 0.0);
        run(&mut pt, &mut il, 0.0, 2.0, &|_| vec![a], &[Some(0)]);
        let id = id_near(&pt, a).expect("tracked");
        // Hidden for 8 s (pruned at 7 s), back 3 m away.
        run(&mut pt, &mut il, 2.1, 10.0, &|_| vec![], &[]);
        assert!(pt.tracks().is_empty(), "pruned");
        assert_eq!(il.dormant_ids(), vec![id]);
        let b = Point2::new(5.0, 0.0);
        run(&mut pt, &mut il, 10.1, 12.0, &|_| vec![b], &[Some(0)]);
        assert_eq!(id_near(&pt, b), Some(id), "the old identity");
        assert_eq!(il.links().len(), 1);
        assert!(il.dormant_ids().is_empty());
    }

    #[test]
    fn no_link_when_unreachable_or_when_the_layer_is_off_or_appearance_differs() {
        let scene = |cfg: IdentityConfig, back: Point2, look: usize| {
            let mut pt = tracker();
            let mut il = IdentityLayer::new(cfg);
            let a = Point2::new(2.0, 0.0);
            run(&mut pt, &mut il, 0.0, 2.0, &|_| vec![a], &[Some(0)]);
            let id = id_near(&pt, a).unwrap();
            run(&mut pt, &mut il, 2.1, 10.0, &|_| vec![], &[]);
            run(&mut pt, &mut il, 10.1, 12.0, &|_| vec![back], &[Some(look)]);
            (id, id_near(&pt, back).unwrap())
        };
        let on = IdentityConfig {
            enabled: true,
            ..IdentityConfig::default()
        };
        let (old, new) = scene(on.clone(), Point2::new(5.0, 0.0), 0);
        assert_eq!(old, new, "set-up: reachable and alike links");
        // 6 m in 8 s is within 1.6 m/s, not within a 4 m cap.
        let capped = IdentityConfig {
            max_link_distance_m: 4.0,
            ..on.clone()
        };
        let (old, new) = scene(capped, Point2::new(8.0, 0.0), 0);
        assert_ne!(old, new, "6 m away with a 4 m reach");
        let slow = IdentityConfig {
            walk_speed: 0.2,
            ..on.clone()
        };
        let (old, new) = scene(slow, Point2::new(5.0, 0.0), 0);
        assert_ne!(old, new, "3 m in 8 s at 0.2 m/s");
        let (old, new) = scene(on.clone(), Point2::new(5.0, 0.0), 3);
        assert_ne!(old, new, "another person's look");
        let (old, new) = scene(IdentityConfig::default(), Point2::new(5.0, 0.0), 0);
        assert_ne!(old, new, "off by default");
    }

    #[test]
    fn two_look_alikes_coming_back_are_refused_when_ambiguous() {
        // Two people with the same look pruned side by side; one comes back: either could be
        // it, so no link. With different looks the right one is linked.
        let scene = |look_b: usize| {
            let mut pt = tracker();
            let mut il = layer();
            let (a, b) = (Point2::new(2.0, 0.0), Point2::new(2.0, 1.5));
            run(
                &mut pt,
                &mut il,
                0.0,
                2.0,
                &|_| vec![a, b],
                &[Some(0), Some(look_b)],
            );
            let (ia, ib) = (id_near(&pt, a).unwrap(), id_near(&pt, b).unwrap());
            run(&mut pt, &mut il, 2.1, 10.0, &|_| vec![], &[]);
            let back = Point2::new(4.0, 0.7);
            run(
                &mut pt,
                &mut il,
                10.1,
                12.0,
                &|_| vec![back],
                &[Some(look_b)],
            );
            (ia, ib, id_near(&pt, back).unwrap())
        };
        let (ia, ib, n) = scene(0);
        assert!(n != ia && n != ib, "ambiguous: a new identity");
        let (ia, ib, n) = scene(5);
        assert_eq!(n, ib, "B's look is B");
        assert_ne!(n, ia);
    }

    #[test]
    fn a_newborn_beside_its_coasting_duplicate_is_merged() {
        // Out of the camera's view: a person hidden for 1.2 s reappears 2.5 m from where their
        // track coasts (beyond the 2 m recovery); the new track takes the coasting one's id.
        let mut pt = tracker();
        let mut il = layer();
        run(&mut pt, &mut il, 0.0, 2.0, &|_| vec![Point2::ZERO], &[None]);
        let id = id_near(&pt, Point2::ZERO).unwrap();
        run(&mut pt, &mut il, 2.1, 3.3, &|_| vec![], &[]);
        let back = Point2::new(0.0, 2.5);
        run(&mut pt, &mut il, 3.4, 5.0, &|_| vec![back], &[None]);
        assert_eq!(id_near(&pt, back), Some(id));
        assert_eq!(pt.tracks().iter().filter(|t| t.confirmed).count(), 1);
        assert!(il.links()[0].merged_duplicate);
    }

    #[test]
    fn linking_is_deterministic_and_excluded_tracks_are_left_alone() {
        let go = |exclude_all: bool| {
            let mut pt = tracker();
            let mut il = layer();
            let a = Point2::new(2.0, 0.0);
            run(&mut pt, &mut il, 0.0, 2.0, &|_| vec![a], &[Some(0)]);
            run(&mut pt, &mut il, 2.1, 10.0, &|_| vec![], &[]);
            let b = Point2::new(5.0, 0.0);
            for k in 0..20 {
                let t = 10.1 + k as f64 * 0.1;
                pt.update(Stamp(t), &[cluster(b)], &[], &|_| false);
                if let Some(id) = id_near(&pt, b) {
                    il.observe_feature(id, &feature(0, k));
                }
                let ex: Vec<u64> = if exclude_all {
                    pt.tracks().iter().map(|t| t.id).collect()
                } else {
                    Vec::new()
                };
                il.step(Stamp(t), &mut pt, &ex);
            }
            (il.links().to_vec(), id_near(&pt, b))
        };
        assert_eq!(go(false), go(false));
        assert_eq!(go(false).0.len(), 1);
        assert!(go(true).0.is_empty(), "the target's track is not relinked");
    }

    #[test]
    fn gallery_ignores_hostile_features_and_keeps_its_budget() {
        let mut g = Gallery::default();
        g.push(&[1.0, 0.0], 2);
        g.push(&[f32::NAN, 0.0], 2);
        g.push(&[1.0, 0.0, 0.0], 2);
        g.push(&[], 2);
        assert_eq!(g.len(), 1);
        g.push(&[0.0, 1.0], 2);
        g.push(&[0.0, 1.0], 2);
        assert_eq!(g.len(), 2);
        let mut h = Gallery::default();
        h.push(&[0.0, 1.0], 5);
        assert!(g.centroid_distance(&h).unwrap() < 1e-6, "oldest dropped");
        assert!(Gallery::default().centroid_distance(&h).is_none());
    }
}
