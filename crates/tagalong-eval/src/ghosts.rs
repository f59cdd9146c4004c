//! Ghost tracks: person tracks that the LiDAR keeps measuring where nobody is (a door recess,
//! a wall fragment, clutter).
//!
//! Definition (docs/evaluation.md): a hypothesis sample is *far* when the track is measured
//! in it (the latest scan updated it) and it lies farther than `radius` from every true
//! person (all of them, seen or not). A track is a **ghost** when it has a run of consecutive
//! far samples spanning at least `min_duration` seconds (first to last sample of the run).
//! Each track counts once. Coasting samples neither extend nor break a run (a coasting track
//! is a memory of someone, not a detection); a measured sample near somebody breaks it.
//! Ghost tracks per minute divide the count by the sequence's duration.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use tagalong_core::Point2;

/// One sample in time: every true person, and every reported track.
#[derive(Debug, Clone, PartialEq)]
pub struct GhostFrame {
    /// Time, s.
    pub t: f64,
    /// Every true person's position (map frame, m), visible or not.
    pub truth: Vec<Point2>,
    /// `(track id, position, measured by the latest scan)`.
    pub hyp: Vec<(u64, Point2, bool)>,
}

/// Ghost definition parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GhostConfig {
    /// A measured sample farther than this from every true person is far, m. Default 1.0.
    pub radius: f64,
    /// A run of far samples this long makes a ghost, s. Default 1.0.
    pub min_duration: f64,
}

impl Default for GhostConfig {
    fn default() -> Self {
        Self {
            radius: 1.0,
            min_duration: 1.0,
        }
    }
}

/// The ghosts of a sequence.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GhostSummary {
    /// Tracks that were ghosts.
    pub ghost_tracks: usize,
    /// Distinct track ids seen.
    pub tracks: usize,
    /// Ghost tracks per minute of sequence (0 for an empty or instantaneous one).
    pub per_minute: f64,
    /// Total time covered by far runs that made ghosts, s.
    pub ghost_seconds: f64,
}

/// Ghost tracks of a sequence of frames (in time order; out-of-order frames are skipped, and
/// non-finite positions are never near anyone).
pub fn ghost_tracks(frames: &[GhostFrame], cfg: &GhostConfig) -> GhostSummary {
    // Per track: start of the current far run, whether it already counted, and its ghost time.
    #[derive(Default)]
    struct Run {
        start: Option<f64>,
        last: f64,
        ghost: bool,
        seconds: f64,
        counted_until: f64,
    }
    let mut runs: BTreeMap<u64, Run> = BTreeMap::new();
    let mut last_t = f64::NEG_INFINITY;
    let (mut t0, mut t1) = (f64::NAN, f64::NAN);
    for f in frames {
        if !f.t.is_finite() || f.t < last_t {
            continue;
        }
        last_t = f.t;
        if t0.is_nan() {
            t0 = f.t;
        }
        t1 = f.t;
        for &(id, p, measured) in &f.hyp {
            let run = runs.entry(id).or_default();
            if !measured {
                continue;
            }
            let near = p.is_finite() && f.truth.iter().any(|q| q.distance(p) <= cfg.radius);
            if near {
                run.start = None;
                continue;
            }
            let start = *run.start.get_or_insert(f.t);
            run.last = f.t;
            if run.last - start >= cfg.min_duration {
                run.ghost = true;
                let from = start.max(run.counted_until);
                run.seconds += (run.last - from).max(0.0);
                run.counted_until = run.last;
            }
        }
    }
    let ghost_tracks = runs.values().filter(|r| r.ghost).count();
    let minutes = if t0.is_finite() {
        (t1 - t0) / 60.0
    } else {
        0.0
    };
    GhostSummary {
        ghost_tracks,
        tracks: runs.len(),
        per_minute: if minutes > 0.0 {
            ghost_tracks as f64 / minutes
        } else {
            0.0
        },
        ghost_seconds: runs.values().map(|r| r.seconds).sum(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(t: f64, truth: &[Point2], hyp: &[(u64, Point2, bool)]) -> GhostFrame {
        GhostFrame {
            t,
            truth: truth.to_vec(),
            hyp: hyp.to_vec(),
        }
    }

    #[test]
    fn a_track_measured_on_a_wall_for_a_second_is_one_ghost() {
        let person = Point2::new(0.0, 0.0);
        let wall = Point2::new(5.0, 2.0);
        let frames: Vec<GhostFrame> = (0..=50)
            .map(|k| {
                let t = k as f64 * 0.2;
                frame(t, &[person], &[(1, person, true), (2, wall, true)])
            })
            .collect();
        let g = ghost_tracks(&frames, &GhostConfig::default());
        assert_eq!(g.ghost_tracks, 1);
        assert_eq!(g.tracks, 2);
        assert!((g.per_minute - 6.0).abs() < 1e-9, "{g:?}"); // 1 ghost in 10 s
        assert!((g.ghost_seconds - 10.0).abs() < 1e-9, "{g:?}");
    }

    #[test]
    fn short_far_runs_and_coasting_drift_are_not_ghosts() {
        let person = Point2::new(0.0, 0.0);
        let far = Point2::new(3.0, 0.0);
        let mut frames = Vec::new();
        for k in 0..40 {
            let t = k as f64 * 0.2;
            // Track 1: far for 0.8 s, near, far again for 0.8 s: never a 1 s run.
            let p1 = if k % 10 < 5 { far } else { person };
            // Track 2: coasting far away (not measured) the whole time.
            frames.push(frame(t, &[person], &[(1, p1, true), (2, far, false)]));
        }
        let g = ghost_tracks(&frames, &GhostConfig::default());
        assert_eq!(g.ghost_tracks, 0, "{g:?}");
        // Coasting samples do not break a run: far, coast, far spanning 1.2 s is a ghost.
        let frames = vec![
            frame(0.0, &[person], &[(3, far, true)]),
            frame(0.6, &[person], &[(3, far, false)]),
            frame(1.2, &[person], &[(3, far, true)]),
        ];
        assert_eq!(
            ghost_tracks(&frames, &GhostConfig::default()).ghost_tracks,
            1
        );
    }

    #[test]
    fn hostile_frames_do_not_panic() {
        let frames = vec![
            frame(f64::NAN, &[], &[(1, Point2::new(f64::NAN, 0.0), true)]),
            frame(1.0, &[], &[(1, Point2::new(f64::NAN, 0.0), true)]),
            frame(0.5, &[], &[(1, Point2::ZERO, true)]),
        ];
        let g = ghost_tracks(&frames, &GhostConfig::default());
        assert_eq!(g.tracks, 1);
        assert_eq!(g.per_minute, 0.0);
        assert_eq!(ghost_tracks(&[], &GhostConfig::default()).ghost_tracks, 0);
    }
}
