//! DeepSORT-style multi-person tracking in the image (paper §III-A-2; Wojke, Bewley & Paulus,
//! "Simple online and realtime tracking with a deep association metric", ICIP 2017).
//!
//! Per track an image-space Kalman filter over `[u, v, γ, h, u̇, v̇, γ̇, ḣ]` (box centre px,
//! aspect w/h, height px, and their rates per frame); a matching cascade by track age on the
//! appearance cosine distance gated by the Mahalanobis distance; then IoU matching for young and
//! tentative tracks; tentative → confirmed after `n_init` hits, deleted after `max_age` missed
//! frames. Every assignment is optimal ([`crate::assignment`]).
//!
//! Hostile input: detections with non-finite or empty boxes are skipped; embeddings that are
//! missing, of the wrong length, NaN or zero are ignored (that detection matches on IoU only);
//! a frame whose stamp is NaN or earlier than the previous frame is skipped.

use crate::assignment::{assign_gated, CostMatrix};
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use tagalong_core::{Detection, PixelBox, Stamp};

type Vec8 = SVector<f64, 8>;
type Mat8 = SMatrix<f64, 8, 8>;
type Vec4 = SVector<f64, 4>;
type Mat4 = SMatrix<f64, 4, 4>;
type Mat48 = SMatrix<f64, 4, 8>;

/// χ²(0.95) for 4 degrees of freedom: the Mahalanobis gate on `[u, v, γ, h]` (Wojke et al.).
pub const CHI2_95_4DOF: f64 = 9.4877;

/// Largest box coordinate (px, absolute) a detection may have: beyond it the box is not a
/// camera's (no sensor is 10⁶ px wide) and its squared height overflows the filter.
pub const MAX_BOX_COORD_PX: f64 = 1e6;

/// How a detection's embedding is compared with a track's gallery.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum AppearanceMetric {
    /// DeepSORT's nearest neighbour: the smallest cosine distance to any gallery feature.
    Nearest,
    /// Cosine distance to the (renormalised) mean of the gallery. Averaging removes the
    /// per-frame embedding noise, which separates our simulator's people much better than the
    /// nearest neighbour does (measured in `centroid_separates_simulator_embeddings`).
    Centroid,
}

/// DeepSORT parameters. Defaults follow Wojke et al. 2017 except where noted.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DeepSortConfig {
    /// Hits before a track is confirmed. Default 3.
    pub n_init: u32,
    /// Missed frames before a confirmed track is deleted. Default 30.
    pub max_age: u32,
    /// Appearance gate on the cosine distance (1 − cos). DeepSORT's default is 0.2 (with the
    /// nearest-neighbour metric and a re-id CNN). Against a mature gallery the simulator's
    /// embeddings measure, with the `Centroid` metric, median 0.078 / p90 0.134 for the same
    /// person and p10 0.135 / median 0.190 for others (`tests/sim_embeddings.rs`): default
    /// 0.13, near the equal-error point (≈12 % of same-person pairs fall to the IoU stage,
    /// ≈8 % of others pass, the Mahalanobis gate catches most of those).
    pub max_cosine_distance: f64,
    /// Gate on 1 − IoU in the IoU stage. Default 0.7.
    pub max_iou_distance: f64,
    /// Mahalanobis gate (squared) on `[u, v, γ, h]`. Default χ²₀.₉₅(4) = 9.4877.
    pub gating_threshold: f64,
    /// Feature gallery size per track. Default 100.
    pub budget: usize,
    /// Appearance comparison. Default `Centroid` (see the enum).
    pub metric: AppearanceMetric,
    /// Std of position noise as a fraction of box height. Default 1/20.
    pub std_weight_position: f64,
    /// Std of velocity noise as a fraction of box height (per frame). Default 1/160.
    pub std_weight_velocity: f64,
    /// Nominal camera frame period, s; the filter's "one frame". Default 1/16.2 (paper §IV-C).
    pub frame_period: f64,
    /// Detections below this score are ignored. Default 0.0.
    pub min_score: f64,
}

impl Default for DeepSortConfig {
    fn default() -> Self {
        Self {
            n_init: 3,
            max_age: 30,
            max_cosine_distance: 0.13,
            max_iou_distance: 0.7,
            gating_threshold: CHI2_95_4DOF,
            budget: 100,
            metric: AppearanceMetric::Centroid,
            std_weight_position: 1.0 / 20.0,
            std_weight_velocity: 1.0 / 160.0,
            frame_period: 1.0 / 16.2,
            min_score: 0.0,
        }
    }
}

/// Lifecycle of an image track.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum TrackStatus {
    Tentative,
    Confirmed,
    Deleted,
}

/// Gaussian over the box state `[u, v, γ, h, u̇, v̇, γ̇, ḣ]`.
#[derive(Debug, Clone, PartialEq)]
pub struct BoxBelief {
    pub mean: Vec8,
    pub cov: Mat8,
}

impl BoxBelief {
    /// Every entry of the mean and the covariance is finite.
    pub fn is_finite(&self) -> bool {
        self.mean
            .iter()
            .chain(self.cov.iter())
            .all(|x| x.is_finite())
    }
}

/// The image-space constant-velocity Kalman filter of Wojke et al. (their `kalman_filter.py`).
#[derive(Debug, Clone, PartialEq)]
pub struct BoxKalman {
    pub std_weight_position: f64,
    pub std_weight_velocity: f64,
}

/// `[u, v, γ, h]` of a box.
pub fn box_to_xyah(b: &PixelBox) -> Vec4 {
    let (u, v) = b.center();
    let h = b.height();
    Vec4::new(u, v, b.width() / h, h)
}

/// The box of `[u, v, γ, h]`.
pub fn xyah_to_box(m: &[f64]) -> PixelBox {
    let (u, v, a, h) = (m[0], m[1], m[2], m[3]);
    let w = a * h;
    PixelBox::new(u - 0.5 * w, v - 0.5 * h, u + 0.5 * w, v + 0.5 * h)
}

fn h_matrix() -> Mat48 {
    let mut h = Mat48::zeros();
    for i in 0..4 {
        h[(i, i)] = 1.0;
    }
    h
}

impl BoxKalman {
    /// New track from one measurement; velocities unknown (10× the velocity std).
    pub fn initiate(&self, z: &Vec4) -> BoxBelief {
        let mut mean = Vec8::zeros();
        mean.fixed_rows_mut::<4>(0).copy_from(z);
        let (p, v, h) = (self.std_weight_position, self.std_weight_velocity, z[3]);
        let std = [
            2.0 * p * h,
            2.0 * p * h,
            1e-2,
            2.0 * p * h,
            10.0 * v * h,
            10.0 * v * h,
            1e-5,
            10.0 * v * h,
        ];
        let cov = Mat8::from_diagonal(&Vec8::from_iterator(std.iter().map(|s| s * s)));
        BoxBelief { mean, cov }
    }

    /// Predict `dt` frames ahead (fractional frames allowed; the process noise scales with
    /// `dt`, the per-frame noise being Wojke's).
    pub fn predict(&self, b: &BoxBelief, dt: f64) -> BoxBelief {
        if !(dt.is_finite() && dt > 0.0) {
            return b.clone();
        }
        let mut f = Mat8::identity();
        for i in 0..4 {
            f[(i, i + 4)] = dt;
        }
        let (p, v, h) = (
            self.std_weight_position,
            self.std_weight_velocity,
            b.mean[3].abs(),
        );
        let std = [p * h, p * h, 1e-2, p * h, v * h, v * h, 1e-5, v * h];
        let q = Mat8::from_diagonal(&Vec8::from_iterator(std.iter().map(|s| s * s * dt)));
        let cov = f * b.cov * f.transpose() + q;
        BoxBelief {
            mean: f * b.mean,
            cov: 0.5 * (cov + cov.transpose()),
        }
    }

    /// Measurement space projection `(H x, H P Hᵀ + R)`.
    pub fn project(&self, b: &BoxBelief) -> (Vec4, Mat4) {
        let p = self.std_weight_position;
        let h = b.mean[3].abs();
        let std = [p * h, p * h, 1e-1, p * h];
        let r = Mat4::from_diagonal(&Vec4::from_iterator(std.iter().map(|s| s * s)));
        let hm = h_matrix();
        (hm * b.mean, hm * b.cov * hm.transpose() + r)
    }

    /// Kalman update with `[u, v, γ, h]`. Returns the prior if the innovation covariance is
    /// not positive definite (never on sane data).
    pub fn update(&self, b: &BoxBelief, z: &Vec4) -> BoxBelief {
        let (zp, s) = self.project(b);
        let Some(chol) = s.cholesky() else {
            return b.clone();
        };
        let hm = h_matrix();
        let pht = b.cov * hm.transpose(); // 8×4
        let k = chol.solve(&pht.transpose()).transpose(); // P Hᵀ S⁻¹
        let mean = b.mean + k * (z - zp);
        let cov = b.cov - k * s * k.transpose();
        let post = BoxBelief {
            mean,
            cov: 0.5 * (cov + cov.transpose()),
        };
        // Overflowing arithmetic (a hostile box of 1e300 px) must not poison the track with
        // NaN: keep the prior, which the caller drops when it is itself non-finite.
        if post.is_finite() {
            post
        } else {
            b.clone()
        }
    }

    /// Squared Mahalanobis distance of `z` from the predicted measurement.
    pub fn gating_distance(&self, b: &BoxBelief, z: &Vec4) -> f64 {
        let (zp, s) = self.project(b);
        match s.cholesky() {
            Some(chol) => {
                let d = z - zp;
                let x = chol.solve(&d);
                d.dot(&x)
            }
            None => f64::INFINITY,
        }
    }
}

/// One image track.
#[derive(Debug, Clone, PartialEq)]
pub struct ImageTrack {
    /// Unique, increasing from 1.
    pub id: u64,
    pub status: TrackStatus,
    pub belief: BoxBelief,
    /// Number of detections associated.
    pub hits: u32,
    /// Frames since creation.
    pub age: u32,
    /// Frames since the last associated detection (0 = matched this frame).
    pub time_since_update: u32,
    /// Index of the detection matched in the latest frame.
    pub matched_detection: Option<usize>,
    /// The latest matched detection's box (not the filtered one).
    pub last_box: PixelBox,
    /// Stamp of the latest matched detection.
    pub last_update: Stamp,
    gallery: VecDeque<Vec<f32>>,
}

impl ImageTrack {
    pub fn is_confirmed(&self) -> bool {
        self.status == TrackStatus::Confirmed
    }

    /// The filtered box at the latest frame.
    pub fn bbox(&self) -> PixelBox {
        xyah_to_box(self.belief.mean.as_slice())
    }

    /// The unit appearance features seen so far, oldest first (at most `budget`).
    pub fn gallery(&self) -> impl Iterator<Item = &[f32]> + '_ {
        self.gallery.iter().map(|v| v.as_slice())
    }

    pub fn gallery_len(&self) -> usize {
        self.gallery.len()
    }
}

/// A detection's embedding as a unit f32 vector, or `None` when absent, empty, non-finite or
/// zero.
pub fn unit_embedding(d: &Detection) -> Option<Vec<f32>> {
    let e = d.embedding.as_ref()?;
    if e.is_empty() || e.iter().any(|x| !x.is_finite()) {
        return None;
    }
    let n = e
        .iter()
        .map(|&x| (x as f64) * (x as f64))
        .sum::<f64>()
        .sqrt();
    (n > 1e-9 && n.is_finite()).then(|| e.iter().map(|&x| (x as f64 / n) as f32).collect())
}

/// Cosine similarity of two equal-length vectors (not assumed unit); `None` on a length
/// mismatch or a zero vector.
pub fn cosine_similarity(a: &[f32], b: &[f32]) -> Option<f64> {
    cosine_with_norms(a, b, squared_norm(a), squared_norm(b))
}

/// `Σ x²` in f64, summed in order: the `aa` of [`cosine_similarity`], bit for bit.
pub fn squared_norm(a: &[f32]) -> f64 {
    a.iter().fold(0.0f64, |s, &x| {
        let x = x as f64;
        s + x * x
    })
}

/// [`cosine_similarity`] of `a` and `b` given their [`squared_norm`]s (`aa`, `bb`), bit for
/// bit: a gallery's norms are then summed once, not once per pair.
pub fn cosine_with_norms(a: &[f32], b: &[f32], aa: f64, bb: f64) -> Option<f64> {
    if a.len() != b.len() || a.is_empty() {
        return None;
    }
    let ab = a
        .iter()
        .zip(b)
        .fold(0.0f64, |s, (&x, &y)| s + x as f64 * y as f64);
    let d = (aa * bb).sqrt();
    (d > 1e-12 && ab.is_finite()).then(|| ab / d)
}

/// Cosine distance from `feature` to a gallery under `metric`; `None` if nothing comparable.
pub fn gallery_distance<'a>(
    metric: AppearanceMetric,
    gallery: impl Iterator<Item = &'a [f32]>,
    feature: &[f32],
) -> Option<f64> {
    match metric {
        AppearanceMetric::Nearest => gallery
            .filter_map(|g| cosine_similarity(g, feature))
            .map(|s| 1.0 - s)
            .min_by(|a, b| a.total_cmp(b)),
        AppearanceMetric::Centroid => {
            let mut sum = vec![0.0f32; feature.len()];
            let mut n = 0;
            for g in gallery.filter(|g| g.len() == feature.len()) {
                for (s, &x) in sum.iter_mut().zip(g) {
                    *s += x;
                }
                n += 1;
            }
            if n == 0 {
                return None;
            }
            cosine_similarity(&sum, feature).map(|s| 1.0 - s)
        }
    }
}

struct CleanDetection {
    index: usize,
    z: Vec4,
    bbox: PixelBox,
    feature: Option<Vec<f32>>,
}

/// The tracker: its parameters and its tracks (state is owned here because the lifecycle,
/// ids and galleries belong together; the per-track filter is a step function).
#[derive(Debug, Clone)]
pub struct DeepSort {
    config: DeepSortConfig,
    kf: BoxKalman,
    tracks: Vec<ImageTrack>,
    next_id: u64,
    last_stamp: Option<Stamp>,
}

impl DeepSort {
    pub fn new(config: DeepSortConfig) -> Self {
        let kf = BoxKalman {
            std_weight_position: config.std_weight_position,
            std_weight_velocity: config.std_weight_velocity,
        };
        Self {
            config,
            kf,
            tracks: Vec::new(),
            next_id: 1,
            last_stamp: None,
        }
    }

    pub fn config(&self) -> &DeepSortConfig {
        &self.config
    }

    /// Live (tentative and confirmed) tracks, in creation order.
    pub fn tracks(&self) -> &[ImageTrack] {
        &self.tracks
    }

    pub fn track(&self, id: u64) -> Option<&ImageTrack> {
        self.tracks.iter().find(|t| t.id == id)
    }

    /// Stamp of the latest processed frame.
    pub fn last_stamp(&self) -> Option<Stamp> {
        self.last_stamp
    }

    /// Process one frame. Returns `false` (and changes nothing) when the frame was skipped
    /// because its stamp is NaN or earlier than the previous frame's.
    pub fn step(&mut self, stamp: Stamp, detections: &[Detection]) -> bool {
        if !stamp.is_finite() {
            return false;
        }
        let dt_frames = match self.last_stamp {
            Some(prev) if stamp.since(prev) < 0.0 => return false,
            Some(prev) => (stamp.since(prev) / self.config.frame_period)
                .min(10.0 * self.config.max_age as f64),
            None => 1.0,
        };
        self.last_stamp = Some(stamp);
        let missed = (dt_frames.round() as u32).max(1);

        // Predict every track to this frame.
        for t in &mut self.tracks {
            t.belief = self.kf.predict(&t.belief, dt_frames.max(1e-3));
            t.age += missed;
            t.time_since_update = t.time_since_update.saturating_add(missed);
            t.matched_detection = None;
        }

        let dets = self.clean(detections);
        let (matches, unmatched_tracks, unmatched_dets) = self.match_detections(&dets);

        for &(ti, di) in &matches {
            let d = &dets[di];
            let t = &mut self.tracks[ti];
            t.belief = self.kf.update(&t.belief, &d.z);
            t.hits += 1;
            t.time_since_update = 0;
            t.matched_detection = Some(d.index);
            t.last_box = d.bbox;
            t.last_update = stamp;
            if let Some(f) = &d.feature {
                t.gallery.push_back(f.clone());
                while t.gallery.len() > self.config.budget {
                    t.gallery.pop_front();
                }
            }
            if t.status == TrackStatus::Tentative && t.hits >= self.config.n_init {
                t.status = TrackStatus::Confirmed;
            }
        }
        for &ti in &unmatched_tracks {
            let t = &mut self.tracks[ti];
            if t.status == TrackStatus::Tentative || t.time_since_update > self.config.max_age {
                t.status = TrackStatus::Deleted;
            }
        }
        for &di in &unmatched_dets {
            let d = &dets[di];
            let mut gallery = VecDeque::new();
            if let Some(f) = &d.feature {
                gallery.push_back(f.clone());
            }
            let status = if self.config.n_init <= 1 {
                TrackStatus::Confirmed
            } else {
                TrackStatus::Tentative
            };
            self.tracks.push(ImageTrack {
                id: self.next_id,
                status,
                belief: self.kf.initiate(&d.z),
                hits: 1,
                age: 1,
                time_since_update: 0,
                matched_detection: Some(d.index),
                last_box: d.bbox,
                last_update: stamp,
                gallery,
            });
            self.next_id += 1;
        }
        // A track whose belief overflowed (boxes far outside any image) can never be matched
        // or drawn again: drop it rather than carry NaN into the gating.
        self.tracks
            .retain(|t| t.status != TrackStatus::Deleted && t.belief.is_finite());
        true
    }

    fn clean(&self, detections: &[Detection]) -> Vec<CleanDetection> {
        detections
            .iter()
            .enumerate()
            .filter(|(_, d)| {
                d.bbox.is_finite()
                    && [d.bbox.x_min, d.bbox.y_min, d.bbox.x_max, d.bbox.y_max]
                        .iter()
                        .all(|c| c.abs() <= MAX_BOX_COORD_PX)
                    && d.bbox.width() > 0.0
                    && d.bbox.height() > 0.0
                    && d.score.is_finite()
                    && d.score >= self.config.min_score
            })
            .map(|(index, d)| CleanDetection {
                index,
                z: box_to_xyah(&d.bbox),
                bbox: d.bbox,
                feature: unit_embedding(d),
            })
            .collect()
    }

    /// Matching cascade then IoU matching (Wojke et al. Listing 1). Returns (track, det) index
    /// pairs, unmatched track indices and unmatched detection indices.
    fn match_detections(
        &self,
        dets: &[CleanDetection],
    ) -> (Vec<(usize, usize)>, Vec<usize>, Vec<usize>) {
        let cfg = &self.config;
        let mut det_free = vec![true; dets.len()];
        let mut track_free = vec![true; self.tracks.len()];
        let mut matches = Vec::new();
        // Per-track work done once per frame, not once per pair: the projected measurement's
        // Cholesky factor and, for the centroid metric, the gallery's sum.
        let gates: Vec<Option<(Vec4, nalgebra::Cholesky<f64, nalgebra::U4>)>> = self
            .tracks
            .iter()
            .map(|t| {
                let (zp, s) = self.kf.project(&t.belief);
                s.cholesky().map(|c| (zp, c))
            })
            .collect();
        let gate_d2 = |ti: usize, z: &Vec4| match &gates[ti] {
            Some((zp, chol)) => {
                let d = z - zp;
                d.dot(&chol.solve(&d))
            }
            None => f64::INFINITY,
        };
        let centroids: Vec<Option<Vec<f32>>> = self
            .tracks
            .iter()
            .map(|t| {
                let first = t.gallery.front()?;
                let n = first.len();
                let mut sum = vec![0.0f32; n];
                for g in t.gallery.iter().filter(|g| g.len() == n) {
                    sum.iter_mut().zip(g).for_each(|(s, &x)| *s += x);
                }
                Some(sum)
            })
            .collect();
        let appearance = |ti: usize, f: &[f32]| -> f64 {
            match cfg.metric {
                AppearanceMetric::Centroid => centroids[ti]
                    .as_deref()
                    .and_then(|c| cosine_similarity(c, f))
                    .map_or(f64::INFINITY, |s| 1.0 - s),
                AppearanceMetric::Nearest => {
                    gallery_distance(cfg.metric, self.tracks[ti].gallery(), f)
                        .unwrap_or(f64::INFINITY)
                }
            }
        };

        // 1. Matching cascade: confirmed tracks, most recently seen first.
        for level in 1..=cfg.max_age {
            let rows: Vec<usize> = (0..self.tracks.len())
                .filter(|&i| {
                    track_free[i]
                        && self.tracks[i].is_confirmed()
                        && self.tracks[i].time_since_update == level
                        && !self.tracks[i].gallery.is_empty()
                })
                .collect();
            let cols: Vec<usize> = (0..dets.len())
                .filter(|&j| det_free[j] && dets[j].feature.is_some())
                .collect();
            if rows.is_empty() || cols.is_empty() {
                continue;
            }
            let cost = CostMatrix::from_fn(rows.len(), cols.len(), |r, c| {
                let d = &dets[cols[c]];
                if gate_d2(rows[r], &d.z) > cfg.gating_threshold {
                    return f64::INFINITY;
                }
                appearance(rows[r], d.feature.as_deref().unwrap_or(&[]))
            });
            for (r, c) in assign_gated(&cost, cfg.max_cosine_distance) {
                track_free[rows[r]] = false;
                det_free[cols[c]] = false;
                matches.push((rows[r], cols[c]));
            }
        }

        // 2. IoU matching: tentative tracks, tracks missed for one frame, and pairs where
        // appearance could not be compared (no embedding on either side).
        let rows: Vec<usize> = (0..self.tracks.len()).filter(|&i| track_free[i]).collect();
        let cols: Vec<usize> = (0..dets.len()).filter(|&j| det_free[j]).collect();
        if !rows.is_empty() && !cols.is_empty() {
            let cost = CostMatrix::from_fn(rows.len(), cols.len(), |r, c| {
                let t = &self.tracks[rows[r]];
                let d = &dets[cols[c]];
                let appearance_blind = d.feature.is_none() || t.gallery.is_empty();
                let eligible = t.status == TrackStatus::Tentative
                    || t.time_since_update == 1
                    || appearance_blind;
                if !eligible {
                    return f64::INFINITY;
                }
                if appearance_blind
                    && t.is_confirmed()
                    && gate_d2(rows[r], &d.z) > cfg.gating_threshold
                {
                    return f64::INFINITY;
                }
                1.0 - t.bbox().iou(&d.bbox)
            });
            for (r, c) in assign_gated(&cost, cfg.max_iou_distance) {
                track_free[rows[r]] = false;
                det_free[cols[c]] = false;
                matches.push((rows[r], cols[c]));
            }
        }
        let unmatched_tracks = (0..self.tracks.len()).filter(|&i| track_free[i]).collect();
        let unmatched_dets = (0..dets.len()).filter(|&j| det_free[j]).collect();
        matches.sort_unstable();
        (matches, unmatched_tracks, unmatched_dets)
    }
}

/// Synthetic detections and embeddings shaped like the simulator's (for tests and benches).
#[doc(hidden)]
pub mod synthetic {
    /// A tiny deterministic generator (SplitMix64) so benches need no RNG crate.
    #[derive(Debug, Clone)]
    pub struct SplitMix(pub u64);

    impl SplitMix {
        pub fn next_u64(&mut self) -> u64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        }

        /// Uniform in [0, 1).
        pub fn uniform(&mut self) -> f64 {
            (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
        }

        /// Standard normal (Box–Muller).
        pub fn normal(&mut self) -> f64 {
            let u1 = self.uniform().max(1e-300);
            let u2 = self.uniform();
            (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
        }
    }

    fn normalize(v: &mut [f64]) {
        let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        v.iter_mut().for_each(|x| *x /= n);
    }

    /// Embedding dimension of the synthetic model.
    pub const DIM: usize = 128;

    /// Log-normal spread of the per-observation noise scale (as the simulator's default).
    pub const NOISE_SPREAD: f64 = 0.25;
    /// Std of the identities' shared-direction weight (as the simulator's default).
    pub const IDENTITY_SPREAD: f64 = 0.03;

    /// `n` true appearances `t = α c + √(1−α²) e` (shared unit `c`, random unit `e ⊥ c`,
    /// `α ~ N(√(0.72/0.83), 0.03)`): the same shape as the simulator's appearance model, so
    /// observations give ≈0.72 between people and ≈0.83 for one person.
    pub fn appearances(rng: &mut SplitMix, n: usize) -> Vec<Vec<f64>> {
        let mut common: Vec<f64> = (0..DIM).map(|_| rng.normal()).collect();
        normalize(&mut common);
        let alpha_mean = (0.72f64 / 0.83).sqrt();
        (0..n)
            .map(|_| {
                let alpha = (alpha_mean + IDENTITY_SPREAD * rng.normal()).clamp(0.0, 0.995);
                let mut e: Vec<f64> = (0..DIM).map(|_| rng.normal()).collect();
                let d: f64 = e.iter().zip(&common).map(|(a, b)| a * b).sum();
                e.iter_mut().zip(&common).for_each(|(x, c)| *x -= d * c);
                normalize(&mut e);
                let beta = (1.0 - alpha * alpha).sqrt();
                common
                    .iter()
                    .zip(&e)
                    .map(|(c, x)| alpha * c + beta * x)
                    .collect()
            })
            .collect()
    }

    /// Median noise scale σ₀ such that E_z[1/√(1+σ²)]² = 0.83 with σ = σ₀·exp(0.25 z).
    pub fn sigma0() -> f64 {
        let g = |s0: f64| {
            let (mut num, mut den) = (0.0, 0.0);
            for k in -80..=80 {
                let z = k as f64 * 0.05;
                let w = (-0.5 * z * z).exp();
                let s = s0 * (NOISE_SPREAD * z).exp();
                num += w / (1.0 + s * s).sqrt();
                den += w;
            }
            num / den
        };
        let (mut lo, mut hi) = (0.01, 3.0);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if g(mid).powi(2) > 0.83 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }

    /// One noisy observation of an appearance (noise scale log-normal around σ₀).
    pub fn observe(rng: &mut SplitMix, appearance: &[f64]) -> Vec<f32> {
        let sigma = sigma0() * (NOISE_SPREAD * rng.normal()).exp();
        let mut v: Vec<f64> = appearance
            .iter()
            .map(|a| a + rng.normal() * sigma / (DIM as f64).sqrt())
            .collect();
        normalize(&mut v);
        v.into_iter().map(|x| x as f32).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::synthetic::{appearances, observe, SplitMix};
    use super::*;
    use proptest::prelude::*;

    /// The cosine as one loop of three sums (the definition the split one must equal).
    fn fused_cosine(a: &[f32], b: &[f32]) -> Option<f64> {
        if a.len() != b.len() || a.is_empty() {
            return None;
        }
        let (mut ab, mut aa, mut bb) = (0.0f64, 0.0f64, 0.0f64);
        for (&x, &y) in a.iter().zip(b) {
            let (x, y) = (x as f64, y as f64);
            ab += x * y;
            aa += x * x;
            bb += y * y;
        }
        let d = (aa * bb).sqrt();
        (d > 1e-12 && ab.is_finite()).then(|| ab / d)
    }

    #[test]
    fn the_cosine_from_norms_is_the_fused_loop_bit_for_bit() {
        let mut next = tagalong_core::test_rng::xorshift_below(17);
        let special = [
            0.0,
            -0.0,
            f32::NAN,
            f32::INFINITY,
            f32::MIN_POSITIVE,
            1e30,
            -1e-30,
        ];
        let vector = |n: usize, next: &mut dyn FnMut(u64) -> u64| -> Vec<f32> {
            (0..n)
                .map(|_| match next(40) {
                    0 => special[next(special.len() as u64) as usize],
                    1..=3 => 0.0,
                    _ => (next(2_000_001) as f32 - 1e6) * 1e-6,
                })
                .collect()
        };
        let bits = |s: Option<f64>| s.map(f64::to_bits);
        for case in 0..2_000 {
            let n = 1 + next(160) as usize;
            let a = vector(n, &mut next);
            let b = if case % 50 == 0 {
                vector(n + 1, &mut next)
            } else {
                vector(n, &mut next)
            };
            let fused = fused_cosine(&a, &b);
            assert_eq!(bits(cosine_similarity(&a, &b)), bits(fused), "case {case}");
            let (aa, bb) = (squared_norm(&a), squared_norm(&b));
            assert_eq!(bits(cosine_with_norms(&a, &b, aa, bb)), bits(fused));
        }
        assert_eq!(cosine_similarity(&[], &[]), None);
    }

    fn det(x: f64, y: f64, w: f64, h: f64, emb: Option<Vec<f32>>) -> Detection {
        Detection {
            bbox: PixelBox::from_tlwh(x, y, w, h),
            score: 0.9,
            class_id: 0,
            embedding: emb,
        }
    }

    fn frame_stamp(k: usize) -> Stamp {
        Stamp(k as f64 / 16.2)
    }

    #[test]
    fn tracks_confirm_after_n_init_hits() {
        let mut ds = DeepSort::new(DeepSortConfig::default());
        for k in 0..3 {
            ds.step(
                frame_stamp(k),
                &[det(100.0 + k as f64, 100.0, 50.0, 150.0, None)],
            );
            assert_eq!(ds.tracks().len(), 1);
            assert_eq!(ds.tracks()[0].is_confirmed(), k >= 2, "frame {k}");
        }
    }

    #[test]
    fn confirmed_track_deleted_after_max_age_misses() {
        let mut ds = DeepSort::new(DeepSortConfig::default());
        for k in 0..3 {
            ds.step(frame_stamp(k), &[det(100.0, 100.0, 50.0, 150.0, None)]);
        }
        for k in 3..(3 + 30) {
            ds.step(frame_stamp(k), &[]);
            assert_eq!(ds.tracks().len(), 1, "alive after {} misses", k - 2);
        }
        ds.step(frame_stamp(33), &[]);
        assert!(ds.tracks().is_empty());
    }

    #[test]
    fn nan_boxes_and_embeddings_never_panic_and_are_skipped() {
        let mut ds = DeepSort::new(DeepSortConfig::default());
        let bad = vec![
            det(f64::NAN, 0.0, 10.0, 10.0, None),
            det(0.0, 0.0, -5.0, 10.0, None),
            det(10.0, 10.0, 20.0, 60.0, Some(vec![f32::NAN; 4])),
            det(300.0, 10.0, 20.0, 60.0, Some(vec![])),
            det(500.0, 10.0, 20.0, 60.0, Some(vec![0.0; 4])),
        ];
        assert!(ds.step(Stamp(0.0), &bad));
        assert_eq!(ds.tracks().len(), 3);
        assert!(!ds.step(Stamp(f64::NAN), &bad));
        assert!(
            !ds.step(Stamp(-1.0), &bad),
            "time going backwards is skipped"
        );
    }

    #[test]
    fn boxes_beyond_any_image_are_skipped_and_an_overflowed_track_is_dropped() {
        let mut ds = DeepSort::new(DeepSortConfig::default());
        let huge = vec![
            det(1e300, 0.0, 10.0, 10.0, None),
            det(0.0, 0.0, 10.0, 1e300, None),
            det(0.0, 0.0, 2.0 * MAX_BOX_COORD_PX, 10.0, None),
        ];
        assert!(ds.step(Stamp(0.0), &huge));
        assert!(ds.tracks().is_empty());
        ds.step(Stamp(0.1), &[det(100.0, 100.0, 50.0, 150.0, None)]);
        assert_eq!(ds.tracks().len(), 1);
        // A belief that overflowed anyway (arithmetic far from any camera): the update keeps
        // no NaN and the frame drops the track instead of panicking.
        ds.tracks[0].belief.cov[(3, 3)] = f64::INFINITY;
        let kf = ds.kf.clone();
        let prior = ds.tracks[0].belief.clone();
        let post = kf.update(
            &prior,
            &box_to_xyah(&PixelBox::from_tlwh(100.0, 100.0, 50.0, 150.0)),
        );
        assert!(post.mean.iter().all(|x| !x.is_nan()));
        ds.step(Stamp(0.2), &[det(100.0, 100.0, 50.0, 150.0, None)]);
        assert!(ds.tracks().iter().all(|t| t.belief.is_finite()));
        assert!(
            ds.tracks().iter().all(|t| t.id != 1),
            "the overflowed track is gone"
        );
    }

    /// Two people cross in the image (their boxes overlap for several frames), one is missed
    /// for 3 frames near the crossing; with distinct embeddings the ids survive.
    #[test]
    fn keeps_ids_through_crossing_people_with_distinct_embeddings_and_a_short_miss() {
        let mut rng = SplitMix(7);
        // Distinct people: each call draws its own shared direction.
        let app = [
            appearances(&mut rng, 1).remove(0),
            appearances(&mut rng, 1).remove(0),
        ];
        let mut ds = DeepSort::new(DeepSortConfig::default());
        let n = 60;
        let mut ids_a = Vec::new();
        let mut ids_b = Vec::new();
        for k in 0..n {
            let t = k as f64;
            let xa = 200.0 + 12.0 * t; // left → right
            let xb = 200.0 + 12.0 * (n as f64 - 1.0) - 12.0 * t; // right → left
            let mut dets = Vec::new();
            let a_missed = (28..31).contains(&k);
            if !a_missed {
                dets.push(det(
                    xa,
                    200.0,
                    80.0,
                    240.0,
                    Some(observe(&mut rng, &app[0])),
                ));
            }
            dets.push(det(
                xb,
                205.0,
                80.0,
                240.0,
                Some(observe(&mut rng, &app[1])),
            ));
            ds.step(frame_stamp(k), &dets);
            for t in ds
                .tracks()
                .iter()
                .filter(|t| t.is_confirmed() && t.time_since_update == 0)
            {
                let idx = t.matched_detection.unwrap();
                let is_a = !a_missed && idx == 0;
                if is_a {
                    ids_a.push(t.id);
                } else {
                    ids_b.push(t.id);
                }
            }
        }
        ids_a.dedup();
        ids_b.dedup();
        assert_eq!(ids_a.len(), 1, "person A ids {ids_a:?}");
        assert_eq!(ids_b.len(), 1, "person B ids {ids_b:?}");
        assert_ne!(ids_a[0], ids_b[0]);
    }

    /// Measures the cosine distances of the synthetic (simulator-like) embeddings under both
    /// metrics against mature galleries (100 features), the basis of the default gate.
    #[test]
    fn centroid_separates_simulator_embeddings() {
        let mut rng = SplitMix(3);
        let app = appearances(&mut rng, 8);
        let galleries: Vec<Vec<Vec<f32>>> = app
            .iter()
            .map(|a| (0..100).map(|_| observe(&mut rng, a)).collect())
            .collect();
        let pct = |v: &mut Vec<f64>, q: f64| {
            v.sort_by(f64::total_cmp);
            v[((v.len() - 1) as f64 * q) as usize]
        };
        let mut rates = Vec::new();
        for metric in [AppearanceMetric::Nearest, AppearanceMetric::Centroid] {
            let (mut same, mut other) = (Vec::new(), Vec::new());
            for _ in 0..40 {
                for (i, a) in app.iter().enumerate() {
                    let f = observe(&mut rng, a);
                    for (j, g) in galleries.iter().enumerate() {
                        let d =
                            gallery_distance(metric, g.iter().map(|v| v.as_slice()), &f).unwrap();
                        if i == j {
                            same.push(d)
                        } else {
                            other.push(d)
                        }
                    }
                }
            }
            let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
            let (ms, mo) = (mean(&same), mean(&other));
            let (s99, o01) = (pct(&mut same, 0.99), pct(&mut other, 0.01));
            println!("{metric:?}: same mean {ms:.3} p99 {s99:.3}; other mean {mo:.3} p1 {o01:.3}");
            let gate = DeepSortConfig::default().max_cosine_distance;
            let frac = |v: &[f64], f: &dyn Fn(f64) -> bool| {
                v.iter().filter(|&&x| f(x)).count() as f64 / v.len() as f64
            };
            rates.push((frac(&same, &|d| d > gate), frac(&other, &|d| d <= gate)));
        }
        let gate = DeepSortConfig::default().max_cosine_distance;
        let (same_rejected, other_accepted) = rates[1];
        println!("centroid at {gate}: same rejected {same_rejected:.3}, others accepted {other_accepted:.3}");
        assert!(same_rejected < 0.15 && other_accepted < 0.15);
        assert!(
            rates[1].0 + rates[1].1 < rates[0].0 + rates[0].1,
            "centroid errs less than nearest"
        );
    }

    #[test]
    fn kalman_update_shrinks_and_predict_grows_covariance() {
        let kf = BoxKalman {
            std_weight_position: 0.05,
            std_weight_velocity: 1.0 / 160.0,
        };
        let z = Vec4::new(100.0, 100.0, 0.4, 200.0);
        let b = kf.initiate(&z);
        let p = kf.predict(&b, 1.0);
        assert!(p.cov.trace() > b.cov.trace());
        let u = kf.update(&p, &z);
        assert!(u.cov.trace() < p.cov.trace());
        assert!(kf.gating_distance(&u, &z) < 1.0);
    }

    proptest! {
        #[test]
        fn random_frames_never_panic(seed in any::<u64>(), frames in 1usize..20) {
            let mut rng = SplitMix(seed);
            let mut ds = DeepSort::new(DeepSortConfig::default());
            for k in 0..frames {
                let n = (rng.next_u64() % 6) as usize;
                let dets: Vec<Detection> = (0..n).map(|_| {
                    let pick = |r: &mut SplitMix| if r.uniform() < 0.1 { f64::NAN } else { r.uniform() * 1000.0 };
                    let emb = if rng.uniform() < 0.5 { None } else { Some((0..8).map(|_| rng.normal() as f32).collect()) };
                    det(pick(&mut rng), pick(&mut rng), pick(&mut rng) * 0.2, pick(&mut rng) * 0.4, emb)
                }).collect();
                let stamp = if rng.uniform() < 0.1 { Stamp(f64::NAN) } else { frame_stamp(k) };
                ds.step(stamp, &dets);
                for t in ds.tracks() {
                    prop_assert!(t.belief.mean.iter().all(|x| x.is_finite()));
                }
            }
        }
    }
}
