//! Appearance embeddings as a re-identification network would produce them (paper §III-A.2:
//! DeepSORT's visual features). Not pixels: each person owns a true unit vector and every
//! detection observes a noisy unit copy of it.
//!
//! Model (dimension `D`, a fixed shared direction `c`, which makes everyone look somewhat
//! alike as real pedestrian crops do):
//! - identity `t = α·c + √(1−α²)·e`, `e` a random unit vector ⊥ `c`, `α ~ N(ᾱ, identity_spread)`;
//! - observation `o = normalize(t + σ·n)`, `n ~ N(0, I/D)`,
//!   `σ = σ₀ · exp(observation_noise_spread · z) · (1 + occlusion_noise_gain · (1 − visible))`;
//! - look-alike of `t`: `normalize(ρ·t + √(1−ρ²)·u)`, `u` a random unit vector ⊥ `t`.
//!
//! Then `E[cos(o₁, o₂)] ≈ E[t₁·t₂] · g(σ₀)²` with `g = E_z[1/√(1+σ²)]`, so `σ₀` solves
//! `g² = same_person_cos`, `ᾱ = √(different/same)` and `ρ = lookalike/same` (derivation in
//! docs/sensors.md; the calibration test checks it over thousands of samples).

use rand::Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

/// Parameters of the embedding model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EmbeddingConfig {
    /// Embedding dimension. Default 128.
    pub dim: usize,
    /// Target mean cosine between two fully visible observations of the same person.
    /// Default 0.83 (a MobileNetV2 re-ID embedder on pedestrian crops).
    pub same_person_cos: f64,
    /// Target mean cosine between observations of two different people. Default 0.72.
    pub different_person_cos: f64,
    /// Target mean cosine between observations of a person and of a look-alike (dressed
    /// alike). Default 0.80.
    pub lookalike_cos: f64,
    /// Std of the identities' shared-direction weight α: spreads the different-person
    /// cosines. Default 0.03.
    pub identity_spread: f64,
    /// Log-normal spread of the per-observation noise scale (blur, pose, lighting): spreads
    /// the same-person cosines. Default 0.25.
    pub observation_noise_spread: f64,
    /// Extra relative noise of a fully hidden crop: σ grows by `gain · (1 − visible_fraction)`.
    /// Default 1.0.
    pub occlusion_noise_gain: f64,
}

impl Default for EmbeddingConfig {
    fn default() -> Self {
        Self {
            dim: 128,
            same_person_cos: 0.83,
            different_person_cos: 0.72,
            lookalike_cos: 0.80,
            identity_spread: 0.03,
            observation_noise_spread: 0.25,
            occlusion_noise_gain: 1.0,
        }
    }
}

/// The embedding model: samples identities and observes them. Holds the calibrated constants.
#[derive(Debug, Clone, PartialEq)]
pub struct AppearanceModel {
    cfg: EmbeddingConfig,
    dim: usize,
    /// Mean weight of the shared direction in an identity.
    alpha_mean: f64,
    /// Median observation noise scale σ₀ (per-component std × √D).
    sigma0: f64,
    /// Cosine between a truth and its look-alike's truth.
    lookalike_rho: f64,
}

impl AppearanceModel {
    /// Calibrates σ₀, ᾱ and ρ from the target cosines (clamped to sane ranges, so a hostile
    /// config still yields a working model).
    pub fn new(cfg: EmbeddingConfig) -> Self {
        let dim = cfg.dim.max(2);
        let finite_or = |x: f64, d: f64| if x.is_finite() { x } else { d };
        let same = finite_or(cfg.same_person_cos, 0.83).clamp(0.05, 0.999);
        let diff = finite_or(cfg.different_person_cos, 0.72).clamp(0.0, same);
        let look = finite_or(cfg.lookalike_cos, 0.80).clamp(0.0, same);
        let spread = finite_or(cfg.observation_noise_spread, 0.0).clamp(0.0, 2.0);
        let sigma0 = solve_sigma0(same, spread);
        Self {
            dim,
            alpha_mean: (diff / same).sqrt(),
            sigma0,
            lookalike_rho: (look / same).clamp(0.0, 1.0),
            cfg,
        }
    }

    /// The configuration this model was built from.
    pub fn config(&self) -> &EmbeddingConfig {
        &self.cfg
    }

    /// Embedding dimension (at least 2).
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The calibrated median noise scale σ₀.
    pub fn sigma0(&self) -> f64 {
        self.sigma0
    }

    /// A new person's true appearance (unit vector).
    pub fn sample_identity(&self, rng: &mut impl Rng) -> Vec<f32> {
        let s = finite_nonneg(self.cfg.identity_spread);
        let z: f64 = rng.sample(StandardNormal);
        let alpha = (self.alpha_mean + s * z).clamp(0.0, 0.995);
        let c = shared_direction(self.dim);
        let e = random_unit_orthogonal(&c, rng);
        let beta = (1.0 - alpha * alpha).sqrt();
        let t: Vec<f64> = c
            .iter()
            .zip(&e)
            .map(|(ci, ei)| alpha * ci + beta * ei)
            .collect();
        to_unit_f32(&t)
    }

    /// Someone dressed like `of`: their truths have cosine ρ, so observations score like the
    /// same person's.
    pub fn sample_lookalike(&self, of: &[f32], rng: &mut impl Rng) -> Vec<f32> {
        let t = match sanitize(of, self.dim) {
            Some(t) => t,
            None => return self.sample_identity(rng),
        };
        let u = random_unit_orthogonal(&t, rng);
        let rho = self.lookalike_rho;
        let k = (1.0 - rho * rho).sqrt();
        let l: Vec<f64> = t.iter().zip(&u).map(|(ti, ui)| rho * ti + k * ui).collect();
        to_unit_f32(&l)
    }

    /// A noisy unit-norm observation of `truth`; noisier when the person is partly hidden
    /// (`visible_fraction` in [0, 1]; non-finite counts as 0). A malformed truth (wrong length,
    /// NaN, zero) is repaired or replaced, never a panic.
    pub fn observe(&self, truth: &[f32], visible_fraction: f64, rng: &mut impl Rng) -> Vec<f32> {
        let t = sanitize(truth, self.dim).unwrap_or_else(|| shared_direction(self.dim));
        let vis = if visible_fraction.is_finite() {
            visible_fraction.clamp(0.0, 1.0)
        } else {
            0.0
        };
        let z: f64 = rng.sample(StandardNormal);
        let gain = finite_nonneg(self.cfg.occlusion_noise_gain);
        let spread = finite_nonneg(self.cfg.observation_noise_spread).min(2.0);
        let sigma = self.sigma0 * (spread * z).exp() * (1.0 + gain * (1.0 - vis));
        let per_component = sigma / (self.dim as f64).sqrt();
        let o: Vec<f64> = t
            .iter()
            .map(|&ti| {
                let n: f64 = rng.sample(StandardNormal);
                ti + per_component * n
            })
            .collect();
        to_unit_f32(&o)
    }
}

/// Cosine similarity of two embeddings (0 when either is empty, zero or non-finite).
pub fn cosine(a: &[f32], b: &[f32]) -> f64 {
    let (mut ab, mut aa, mut bb) = (0.0f64, 0.0f64, 0.0f64);
    for (&x, &y) in a.iter().zip(b) {
        let (x, y) = (x as f64, y as f64);
        ab += x * y;
        aa += x * x;
        bb += y * y;
    }
    let d = (aa * bb).sqrt();
    if d.is_finite() && d > 0.0 && ab.is_finite() {
        ab / d
    } else {
        0.0
    }
}

/// `E_z[1/√(1 + σ²)]` with `σ = σ₀·exp(spread·z)`, `z ~ N(0,1)`, by a fixed midpoint rule.
fn mean_shrink(sigma0: f64, spread: f64) -> f64 {
    const N: usize = 241;
    let (lo, hi) = (-6.0, 6.0);
    let h = (hi - lo) / N as f64;
    let (mut acc, mut wsum) = (0.0, 0.0);
    for k in 0..N {
        let z: f64 = lo + (k as f64 + 0.5) * h;
        let w = (-0.5 * z * z).exp();
        let s = sigma0 * (spread * z).exp();
        acc += w / (1.0 + s * s).sqrt();
        wsum += w;
    }
    acc / wsum
}

/// σ₀ such that `mean_shrink(σ₀)² = same_cos` (bisection: `mean_shrink` falls with σ₀).
fn solve_sigma0(same_cos: f64, spread: f64) -> f64 {
    let (mut lo, mut hi) = (0.0, 20.0);
    for _ in 0..80 {
        let mid = 0.5 * (lo + hi);
        if mean_shrink(mid, spread).powi(2) > same_cos {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The direction all identities share: the normalised all-ones vector.
fn shared_direction(dim: usize) -> Vec<f64> {
    vec![1.0 / (dim as f64).sqrt(); dim]
}

/// A random unit vector orthogonal to the unit vector `to` (Gram–Schmidt on a Gaussian draw).
fn random_unit_orthogonal(to: &[f64], rng: &mut impl Rng) -> Vec<f64> {
    loop {
        let mut g: Vec<f64> = (0..to.len()).map(|_| rng.sample(StandardNormal)).collect();
        let p: f64 = g.iter().zip(to).map(|(a, b)| a * b).sum();
        g.iter_mut().zip(to).for_each(|(a, b)| *a -= p * b);
        let n = g.iter().map(|a| a * a).sum::<f64>().sqrt();
        if n > 1e-9 {
            g.iter_mut().for_each(|a| *a /= n);
            return g;
        }
    }
}

/// `truth` as a unit f64 vector of length `dim` (non-finite entries dropped to 0, padded or
/// truncated), or `None` when nothing usable is left.
fn sanitize(truth: &[f32], dim: usize) -> Option<Vec<f64>> {
    let mut t: Vec<f64> = (0..dim)
        .map(|i| {
            truth
                .get(i)
                .map_or(0.0, |&x| if x.is_finite() { x as f64 } else { 0.0 })
        })
        .collect();
    let n = t.iter().map(|a| a * a).sum::<f64>().sqrt();
    if !(n.is_finite() && n > 1e-12) {
        return None;
    }
    t.iter_mut().for_each(|a| *a /= n);
    Some(t)
}

fn to_unit_f32(v: &[f64]) -> Vec<f32> {
    let n = v.iter().map(|a| a * a).sum::<f64>().sqrt();
    if !(n.is_finite() && n > 1e-12) {
        return to_unit_f32(&shared_direction(v.len().max(1)));
    }
    let out: Vec<f32> = v.iter().map(|a| (a / n) as f32).collect();
    debug_assert!((out.iter().map(|&a| (a as f64).powi(2)).sum::<f64>() - 1.0).abs() < 1e-4);
    out
}

fn finite_nonneg(x: f64) -> f64 {
    if x.is_finite() {
        x.max(0.0)
    } else {
        0.0
    }
}
