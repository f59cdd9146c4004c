//! Adaptive Monte Carlo localisation on an occupancy grid (paper §III), following Nav2 AMCL
//! and Thrun, Burgard & Fox, *Probabilistic Robotics* (ch. 5 motion models, ch. 6
//! likelihood field, ch. 8 MCL / Augmented MCL, and Fox 2003 for KLD-sampling).
//!
//! One [`Amcl::update`] is the textbook loop, gated on motion like Nav2:
//! 1. moved less than `update_min_d` / `update_min_a` since the last filter update → nothing
//!    but re-anchoring the output on the new odometry;
//! 2. move every particle with `sample_motion_model_odometry`;
//! 3. weight by the likelihood field over ≤ `max_beams` valid beams, normalise;
//! 4. estimate = mean and covariance of the heaviest particle cluster; `map_from_odom`
//!    follows from it;
//! 5. track the short- and long-term averages (`w_fast`, `w_slow`) of the scan's fit to
//!    the estimate;
//! 6. low-variance resampling with KLD-adaptive size; once `w_fast` falls below
//!    `recovery_trigger_ratio · w_slow`, particles are replaced with uniformly drawn
//!    free-space poses at rate `min(1 - w_fast / w_slow, recovery_max_fraction)`.
//!
//! Recovery departs from Nav2 in named ways (see [`AmclConfig`]): the averages follow the
//! scan's fit to the estimate rather than the mean particle weight and are not reset after
//! an injection, and injection has a trigger ratio and a cap.

mod kld;
mod likelihood;
mod motion;

use crate::frame::Frame;
use crate::scan_match::{fuse_pose, ScanMatchConfig, ScanMatcher};
use kld::{kld_particle_bound, BinCounter, BinSpec, Clusterer};
use likelihood::{EndColumns, LikelihoodField};
use motion::OdomMotion;
use rand::seq::SliceRandom;
use rand::Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};
use tagalong_core::{
    wrap_angle, DistanceField, LaserScan, OccupancyGrid, OccupancyState, Point2, Pose2,
};

/// AMCL parameters. Names and defaults are Nav2 AMCL's (`nav2_amcl` parameter list) unless
/// a comment says otherwise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AmclConfig {
    /// Fewest particles KLD-sampling may keep. Default 500.
    pub min_particles: usize,
    /// Most particles; also the size of a fresh (pose or global) initialisation. Default 2000.
    pub max_particles: usize,
    /// KLD-sampling's bound on the KL divergence (`pf_err`). Default 0.05.
    pub pf_err: f64,
    /// KLD-sampling's standard-normal quantile (`pf_z`, used as the quantile itself, as Nav2
    /// does). Default 0.99.
    pub pf_z: f64,
    /// KLD histogram bin size in x and y, m. Default 0.5 (Nav2's kd-tree leaf size).
    pub kld_bin_xy: f64,
    /// KLD histogram bin size in heading, rad. Default 10° (Nav2's kd-tree leaf size).
    pub kld_bin_theta: f64,
    /// Rotation noise from rotation (Thrun's α1), dimensionless. Default 0.2.
    pub alpha1: f64,
    /// Rotation noise from translation (α2), rad²/m². Default 0.2.
    pub alpha2: f64,
    /// Translation noise from translation (α3), dimensionless. Default 0.2.
    pub alpha3: f64,
    /// Translation noise from rotation (α4), m²/rad². Default 0.2.
    pub alpha4: f64,
    /// Weight of the Gaussian hit component. Default 0.5.
    pub z_hit: f64,
    /// Weight of the uniform random component (absorbs people and other unmapped
    /// obstacles). Default 0.5.
    pub z_rand: f64,
    /// Std. dev. of the hit component, m. Default 0.2.
    pub sigma_hit: f64,
    /// Distance to the nearest obstacle beyond which the field is flat, m. Default 2.0.
    pub laser_likelihood_max_dist: f64,
    /// Longest range used, m; readings at or beyond it are treated as no-return and
    /// skipped. `z_rand` is spread uniformly over it. ≤ 0 uses the scan's `range_max`.
    /// Default 100.0.
    pub laser_max_range: f64,
    /// Shortest range used, m; ≤ 0 uses the scan's `range_min`. Default -1.0.
    pub laser_min_range: f64,
    /// Most beams evaluated per particle, spread evenly over the valid beams. Default 60.
    pub max_beams: usize,
    /// Translation that triggers a filter update, m. Default 0.25.
    pub update_min_d: f64,
    /// Rotation that triggers a filter update, rad. Default 0.2.
    pub update_min_a: f64,
    /// Filter updates between resamplings. Default 1.
    pub resample_interval: usize,
    /// Smoothing rate of the long-term likelihood average `w_slow`. Default 0.001
    /// (Nav2's default 0.0 disables recovery; 0.001 is the value its docs suggest).
    pub recovery_alpha_slow: f64,
    /// Smoothing rate of the short-term average `w_fast`. Default 0.1. Either rate ≤ 0
    /// disables random injection (Nav2's default of 0.0 for both).
    pub recovery_alpha_fast: f64,
    /// Fraction of the worst-fitting beams left out of the fit that drives recovery, so that
    /// people occluding part of the scan do not trigger injection. Default 0.3. (Not a Nav2
    /// parameter: Nav2 averages the particle likelihoods.)
    pub recovery_outlier_fraction: f64,
    /// Injection starts only once `w_fast < recovery_trigger_ratio · w_slow`. Default 0.9:
    /// the fit varies a few per cent from place to place, and the textbook's trigger at any
    /// dip would inject in every such place, keeping KLD at `max_particles`. (Not a Nav2
    /// parameter.)
    pub recovery_trigger_ratio: f64,
    /// Largest fraction of particles replaced by random poses in one resampling. Default
    /// 0.1: the textbook rate `1 - w_fast / w_slow` reaches 0.5 and more while the robot is
    /// lost, which erodes a cluster that found the true pose faster than it can grow. (Not
    /// a Nav2 parameter.)
    pub recovery_max_fraction: f64,
    /// Pose of the LiDAR in the base frame. Default identity.
    pub base_from_laser: Pose2,
    /// Scan-matching refinement of the estimate after each sensor update (not a Nav2
    /// feature; see [`crate::scan_match`]). Default on.
    pub refine: ScanMatchConfig,
}

impl Default for AmclConfig {
    fn default() -> Self {
        Self {
            min_particles: 500,
            max_particles: 2000,
            pf_err: 0.05,
            pf_z: 0.99,
            kld_bin_xy: 0.5,
            kld_bin_theta: 10f64.to_radians(),
            alpha1: 0.2,
            alpha2: 0.2,
            alpha3: 0.2,
            alpha4: 0.2,
            z_hit: 0.5,
            z_rand: 0.5,
            sigma_hit: 0.2,
            laser_likelihood_max_dist: 2.0,
            laser_max_range: 100.0,
            laser_min_range: -1.0,
            max_beams: 60,
            update_min_d: 0.25,
            update_min_a: 0.2,
            resample_interval: 1,
            recovery_alpha_slow: 0.001,
            recovery_alpha_fast: 0.1,
            recovery_outlier_fraction: 0.3,
            recovery_trigger_ratio: 0.9,
            recovery_max_fraction: 0.1,
            base_from_laser: Pose2::IDENTITY,
            refine: ScanMatchConfig::default(),
        }
    }
}

/// One pose hypothesis with its normalised weight.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Particle {
    pub map_from_base: Pose2,
    /// Normalised: the set's weights sum to 1.
    pub weight: f64,
}

/// What AMCL tells the rest of the stack. `map_from_base = map_from_odom * odom_from_base`
/// for the most recent `odom_from_base` passed to [`Amcl::update`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LocalizationEstimate {
    pub map_from_base: Pose2,
    /// The correction AMCL publishes (the `map → odom` transform).
    pub map_from_odom: Pose2,
    /// Covariance of `map_from_base` as `[x, y, θ]`, m² / m·rad / rad², of the heaviest
    /// particle cluster at the last filter update. Infinite diagonal before initialisation.
    pub covariance: [[f64; 3]; 3],
    /// Particles in the filter; 0 before initialisation.
    pub particles: usize,
}

/// Adaptive Monte Carlo localisation. Holds the particle set and reusable buffers; all
/// randomness comes from the `rng` arguments.
#[derive(Debug, Clone)]
pub struct Amcl {
    cfg: AmclConfig,
    bins: BinSpec,
    field: LikelihoodField,
    /// Map-frame centres of the free cells (uniform global init and recovery draws).
    free_cells: Vec<Point2>,
    resolution: f64,
    particles: Vec<Particle>,
    // Scratch buffers reused on every update (hot path).
    next: Vec<Particle>,
    candidates: Vec<usize>,
    ends_in_base: Vec<Point2>,
    /// `ends_in_base` as the likelihood kernel's columns.
    end_columns: EndColumns,
    valid_beams: Vec<usize>,
    beam_pz: Vec<f64>,
    counter: BinCounter,
    clusterer: Clusterer,
    /// The refinement's matcher (when `refine.enabled`) and its beam end points.
    matcher: Option<ScanMatcher>,
    refine_ends_in_base: Vec<Point2>,
    refinements: u64,
    /// Odometry at the last filter update, the reference of the next motion.
    odom_at_update: Option<Pose2>,
    /// Most recent odometry seen (the output's anchor), and whether any was seen.
    odom_latest: Pose2,
    odom_seen: bool,
    /// The map-frame pose estimate at `odom_at_update` (or at the init).
    mean_at_update: Pose2,
    /// Run the sensor update on the next valid scan even without motion (after init).
    force_update: bool,
    w_slow: f64,
    w_fast: f64,
    updates_since_resample: usize,
    map_from_odom: Pose2,
    covariance: [[f64; 3]; 3],
    sensor_updates: u64,
}

impl Amcl {
    /// Build the filter for `grid`: precompute the likelihood field and the free cells. The
    /// filter starts uninitialised; call [`Amcl::init_pose`] or [`Amcl::init_global`].
    pub fn new(cfg: AmclConfig, grid: &OccupancyGrid) -> Self {
        Self::build(cfg, grid, None)
    }

    /// [`Amcl::new`] with `grid`'s distance field already built (`grid.distance_field()`,
    /// shared with the planner's static map), for the scan matcher; a field that does not
    /// [fit](DistanceField::fits) `grid` is not used.
    pub fn with_distance_field(
        cfg: AmclConfig,
        grid: &OccupancyGrid,
        to_occupied: &DistanceField,
    ) -> Self {
        Self::build(cfg, grid, Some(to_occupied))
    }

    fn build(cfg: AmclConfig, grid: &OccupancyGrid, to_occupied: Option<&DistanceField>) -> Self {
        let own;
        let to_occupied = match to_occupied {
            Some(field) if field.fits(grid) => field,
            _ => {
                own = grid.distance_field();
                &own
            }
        };
        // `grid.cell_center` of every free cell, row by row, with the origin's sine and cosine
        // computed once (`Frame::apply` is `Pose2 * Point2` term for term).
        let map_from_grid = Frame::of(grid.origin);
        let mut free_cells = Vec::new();
        let rows = grid.cells.chunks(grid.width.max(1)).take(grid.height);
        for (iy, row) in rows.enumerate().filter(|_| grid.width > 0) {
            for (ix, &c) in row.iter().enumerate() {
                if c == OccupancyState::Free {
                    free_cells.push(map_from_grid.apply(Point2::new(
                        (ix as f64 + 0.5) * grid.resolution,
                        (iy as f64 + 0.5) * grid.resolution,
                    )));
                }
            }
        }
        let inf = f64::INFINITY;
        Self {
            bins: BinSpec::new(cfg.kld_bin_xy, cfg.kld_bin_theta),
            field: LikelihoodField::new(
                grid,
                to_occupied,
                cfg.sigma_hit,
                cfg.laser_likelihood_max_dist,
            ),
            free_cells,
            resolution: grid.resolution,
            particles: Vec::with_capacity(cfg.max_particles),
            next: Vec::with_capacity(cfg.max_particles),
            candidates: Vec::with_capacity(cfg.max_particles),
            ends_in_base: Vec::with_capacity(cfg.max_beams),
            end_columns: EndColumns::default(),
            valid_beams: Vec::new(),
            beam_pz: Vec::with_capacity(cfg.max_beams),
            counter: BinCounter::default(),
            clusterer: Clusterer::default(),
            matcher: cfg
                .refine
                .enabled
                .then(|| ScanMatcher::with_distance_field(cfg.refine, grid, to_occupied)),
            refine_ends_in_base: Vec::with_capacity(cfg.refine.max_points),
            refinements: 0,
            odom_at_update: None,
            odom_latest: Pose2::IDENTITY,
            odom_seen: false,
            mean_at_update: Pose2::IDENTITY,
            force_update: false,
            w_slow: 0.0,
            w_fast: 0.0,
            updates_since_resample: 0,
            map_from_odom: Pose2::IDENTITY,
            covariance: [[inf, 0.0, 0.0], [0.0, inf, 0.0], [0.0, 0.0, inf]],
            sensor_updates: 0,
            cfg,
        }
    }

    pub fn config(&self) -> &AmclConfig {
        &self.cfg
    }

    /// Initialise `max_particles` particles around `map_from_base` with independent Gaussian
    /// noise of variances `cov_xx_yy_tt` (m², m², rad²), like Nav2's `initialpose`. The
    /// pose is taken to hold at the most recent odometry passed to `update`. Non-finite
    /// inputs are ignored.
    pub fn init_pose(&mut self, map_from_base: Pose2, cov_xx_yy_tt: [f64; 3], rng: &mut impl Rng) {
        if !map_from_base.is_finite() || !cov_xx_yy_tt.iter().all(|v| v.is_finite()) {
            return;
        }
        let sd = cov_xx_yy_tt.map(|v| v.max(0.0).sqrt());
        let n = self.cfg.max_particles.max(1);
        let w = 1.0 / n as f64;
        self.particles.clear();
        for _ in 0..n {
            let (a, b, c): (f64, f64, f64) = (
                rng.sample(StandardNormal),
                rng.sample(StandardNormal),
                rng.sample(StandardNormal),
            );
            let pose = Pose2::new(
                map_from_base.x + sd[0] * a,
                map_from_base.y + sd[1] * b,
                wrap_angle(map_from_base.theta + sd[2] * c),
            );
            self.particles.push(Particle {
                map_from_base: pose,
                weight: w,
            });
        }
        self.covariance = [
            [cov_xx_yy_tt[0].max(0.0), 0.0, 0.0],
            [0.0, cov_xx_yy_tt[1].max(0.0), 0.0],
            [0.0, 0.0, cov_xx_yy_tt[2].max(0.0)],
        ];
        self.mean_at_update = map_from_base;
        self.map_from_odom = map_from_base * self.odom_latest.inverse();
        self.after_init();
    }

    /// Initialise `max_particles` particles uniformly over the free cells with uniform
    /// headings (Nav2's global localisation). A map without free cells leaves the filter as
    /// it was.
    pub fn init_global(&mut self, rng: &mut impl Rng) {
        if self.free_cells.is_empty() {
            return;
        }
        let n = self.cfg.max_particles.max(1);
        let w = 1.0 / n as f64;
        self.particles.clear();
        for _ in 0..n {
            let pose = self.random_free_pose(rng);
            self.particles.push(Particle {
                map_from_base: pose,
                weight: w,
            });
        }
        self.after_init();
        self.refresh_estimate();
    }

    fn after_init(&mut self) {
        // The next motion is measured from the odometry at which the init holds; the next
        // valid scan updates the weights even if the robot has not moved (as Nav2 does).
        self.odom_at_update = self.odom_seen.then_some(self.odom_latest);
        self.force_update = true;
        self.w_slow = 0.0;
        self.w_fast = 0.0;
        self.updates_since_resample = 0;
    }

    /// One AMCL step: motion update from the odometry change since the last filter update
    /// and, once the robot moved `update_min_d` / `update_min_a` (or right after an init),
    /// a sensor update and resampling. A scan without valid beams (or with a broken header)
    /// means a motion-only update; non-finite odometry is ignored.
    pub fn update(
        &mut self,
        odom_from_base: Pose2,
        scan: &LaserScan,
        rng: &mut impl Rng,
    ) -> LocalizationEstimate {
        if !odom_from_base.is_finite() {
            return self.estimate();
        }
        self.odom_latest = odom_from_base;
        self.odom_seen = true;
        if self.particles.is_empty() {
            return self.estimate();
        }
        let Some(odom_prev) = self.odom_at_update else {
            // First odometry after init: the reference of all later motion.
            self.odom_at_update = Some(odom_from_base);
            self.map_from_odom = self.mean_at_update * odom_from_base.inverse();
            if self.force_update {
                self.sensor_step(scan, rng);
            }
            return self.estimate();
        };
        let delta = odom_prev.between(odom_from_base);
        let moved = delta.translation().norm() >= self.cfg.update_min_d
            || delta.theta.abs() >= self.cfg.update_min_a;
        if !moved && !self.force_update {
            return self.estimate();
        }
        let motion = OdomMotion::new(
            odom_prev,
            odom_from_base,
            [
                self.cfg.alpha1,
                self.cfg.alpha2,
                self.cfg.alpha3,
                self.cfg.alpha4,
            ],
        );
        for p in &mut self.particles {
            p.map_from_base = motion.sample(p.map_from_base, rng);
        }
        self.odom_at_update = Some(odom_from_base);
        self.sensor_step(scan, rng);
        self.estimate()
    }

    /// Weight, estimate and resample if the scan has valid beams; otherwise only re-estimate
    /// from the moved particles.
    fn sensor_step(&mut self, scan: &LaserScan, rng: &mut impl Rng) {
        let z_rand_term = self.collect_beams(scan);
        if self.ends_in_base.is_empty() {
            self.refresh_estimate();
            return;
        }
        self.force_update = false;
        self.sensor_updates += 1;
        self.field.prepare(self.cfg.z_hit, z_rand_term);
        self.end_columns.assign(&self.ends_in_base);
        let ends = &self.end_columns;
        let mut total = 0.0;
        for p in &mut self.particles {
            p.weight *= self.field.particle_likelihood(p.map_from_base, ends);
            total += p.weight;
        }
        if !(total.is_finite() && total > 0.0) {
            // Degenerate weights (cannot happen with p ≥ 1, but data is hostile): restart
            // from uniform rather than divide by zero.
            let w = 1.0 / self.particles.len() as f64;
            self.particles.iter_mut().for_each(|p| p.weight = w);
        } else {
            self.particles.iter_mut().for_each(|p| p.weight /= total);
        }
        debug_assert_weights_normalised(&self.particles);
        self.refresh_estimate();
        self.refine_estimate();
        self.track_fit(z_rand_term);
        self.updates_since_resample += 1;
        if self.updates_since_resample >= self.cfg.resample_interval.max(1) {
            self.updates_since_resample = 0;
            self.resample(rng);
        }
    }

    /// Feed Augmented MCL's averages (Prob. Rob. Table 8.3) with how well the scan fits the
    /// estimate: Nav2's `1 + Σ pz³` at the estimated pose over the best-fitting
    /// `1 - recovery_outlier_fraction` of the beams. Two deliberate departures from the
    /// textbook's particle-average `w_avg`: (1) the average over particles falls whenever
    /// the cloud spreads, and injection spreads it, a feedback loop that turns a dip into
    /// lasting injection; the fit of the estimate does not depend on the spread. (2) People
    /// occluding part of the scan lower every pose's likelihood alike; leaving out the
    /// worst-fitting beams keeps a crowd from looking like a kidnapping, while a kidnapped
    /// robot's estimate misfits most beams.
    fn track_fit(&mut self, z_rand_term: f64) {
        let pose = self.mean_at_update;
        self.field.beam_probabilities(
            pose,
            &self.ends_in_base,
            self.cfg.z_hit,
            z_rand_term,
            &mut self.beam_pz,
        );
        self.beam_pz.sort_unstable_by(|a, b| b.total_cmp(a));
        let keep_fraction = (1.0 - self.cfg.recovery_outlier_fraction).clamp(0.0, 1.0);
        let keep = ((self.beam_pz.len() as f64 * keep_fraction).ceil() as usize).max(1);
        let fit = 1.0
            + self
                .beam_pz
                .iter()
                .take(keep)
                .map(|pz| pz * pz * pz)
                .sum::<f64>();
        let (slow, fast) = (self.cfg.recovery_alpha_slow, self.cfg.recovery_alpha_fast);
        self.w_slow = if self.w_slow == 0.0 {
            fit
        } else {
            self.w_slow + slow * (fit - self.w_slow)
        };
        self.w_fast = if self.w_fast == 0.0 {
            fit
        } else {
            self.w_fast + fast * (fit - self.w_fast)
        };
    }

    /// Fill `ends_in_base` with up to `max_beams` beam end points (base frame), spread evenly
    /// over the valid beams, and `refine_ends_in_base` likewise with up to
    /// `refine.max_points`; returns `z_rand / max_range`.
    fn collect_beams(&mut self, scan: &LaserScan) -> f64 {
        self.ends_in_base.clear();
        self.refine_ends_in_base.clear();
        self.valid_beams.clear();
        if !scan.header_is_sane() || self.cfg.max_beams == 0 {
            return 0.0;
        }
        let max_range = if self.cfg.laser_max_range > 0.0 {
            self.cfg.laser_max_range.min(scan.range_max)
        } else {
            scan.range_max
        };
        let min_range = if self.cfg.laser_min_range > 0.0 {
            self.cfg.laser_min_range
        } else {
            scan.range_min
        };
        let uniform_over = if self.cfg.laser_max_range > 0.0 {
            self.cfg.laser_max_range
        } else {
            scan.range_max
        };
        self.valid_beams.extend((0..scan.ranges.len()).filter(|&i| {
            let r = scan.ranges[i] as f64;
            r.is_finite() && r >= min_range && r < max_range
        }));
        let n = self.valid_beams.len();
        let base_from_laser = self.cfg.base_from_laser;
        let end = |beam: usize| {
            let (r, a) = (scan.ranges[beam] as f64, scan.beam_angle(beam));
            base_from_laser * Point2::new(r * a.cos(), r * a.sin())
        };
        // Evenly spaced picks over the valid beams, first and last included.
        let pick = |j: usize, m: usize| if m == 1 { 0 } else { j * (n - 1) / (m - 1) };
        let m = self.cfg.max_beams.min(n);
        for j in 0..m {
            self.ends_in_base.push(end(self.valid_beams[pick(j, m)]));
        }
        if self.matcher.is_some() {
            let m = self.cfg.refine.max_points.min(n);
            for j in 0..m {
                self.refine_ends_in_base
                    .push(end(self.valid_beams[pick(j, m)]));
            }
        }
        self.cfg.z_rand / uniform_over
    }

    /// Low-variance resampling (Prob. Rob. Table 4.4) of `max_particles` candidates, admitted
    /// in random order until KLD-sampling's bound for the bins occupied so far is met (a
    /// random subset of a systematic sample is still an unbiased draw). Each admitted
    /// particle is replaced by a uniform free-space pose with probability
    /// `1 - w_fast / w_slow` (Augmented MCL, Prob. Rob. Table 8.3), once below the trigger
    /// ratio and capped at `recovery_max_fraction`.
    fn resample(&mut self, rng: &mut impl Rng) {
        if self.particles.is_empty() {
            return;
        }
        let m = self.cfg.max_particles.max(1);
        let min = self.cfg.min_particles.clamp(1, m);
        self.candidates.clear();
        let step = 1.0 / m as f64;
        let mut u = rng.gen::<f64>() * step;
        let mut i = 0usize;
        let mut c = self.particles[0].weight;
        let last = self.particles.len() - 1;
        for _ in 0..m {
            while u > c && i < last {
                i += 1;
                c += self.particles[i].weight;
            }
            self.candidates.push(i);
            u += step;
        }
        self.candidates.shuffle(rng);
        let recovery = self.cfg.recovery_alpha_slow > 0.0 && self.cfg.recovery_alpha_fast > 0.0;
        let ratio = if self.w_slow > 0.0 {
            self.w_fast / self.w_slow
        } else {
            1.0
        };
        let inject =
            if recovery && ratio < self.cfg.recovery_trigger_ratio && !self.free_cells.is_empty() {
                (1.0 - ratio).clamp(0.0, self.cfg.recovery_max_fraction)
            } else {
                0.0
            };
        // Unlike ROS AMCL the averages are not reset after an injection (Table 8.3 does
        // not): injection goes on until the short-term fit recovers.
        self.next.clear();
        self.counter.clear();
        for ci in 0..self.candidates.len() {
            let pose = if inject > 0.0 && rng.gen::<f64>() < inject {
                self.random_free_pose(rng)
            } else {
                self.particles[self.candidates[ci]].map_from_base
            };
            let k = self.counter.insert(&self.bins, pose);
            self.next.push(Particle {
                map_from_base: pose,
                weight: 0.0,
            });
            let n = self.next.len();
            if n >= min && n >= kld_particle_bound(k, self.cfg.pf_err, self.cfg.pf_z, min, m) {
                break;
            }
        }
        let w = 1.0 / self.next.len() as f64;
        self.next.iter_mut().for_each(|p| p.weight = w);
        std::mem::swap(&mut self.particles, &mut self.next);
        debug_assert_weights_normalised(&self.particles);
    }

    fn random_free_pose(&self, rng: &mut impl Rng) -> Pose2 {
        let c = self.free_cells[rng.gen_range(0..self.free_cells.len())];
        let h = 0.5 * self.resolution;
        let mut jitter = || {
            if h > 0.0 && h.is_finite() {
                rng.gen_range(-h..h)
            } else {
                0.0
            }
        };
        let (dx, dy) = (jitter(), jitter());
        Pose2::new(
            c.x + dx,
            c.y + dy,
            rng.gen_range(-std::f64::consts::PI..std::f64::consts::PI),
        )
    }

    /// Recompute the estimate from the heaviest cluster and re-anchor `map_from_odom` on the
    /// odometry of this update.
    fn refresh_estimate(&mut self) {
        if let Some(s) = self.clusterer.heaviest(&self.particles, &self.bins) {
            self.covariance = s.cov;
            self.mean_at_update = s.mean;
            let odom = self.odom_at_update.unwrap_or(self.odom_latest);
            self.map_from_odom = s.mean * odom.inverse();
        }
    }

    /// Refine the cluster's mean by scan matching and fuse the two, each weighed by its
    /// covariance: where the map constrains the pose (a door, a junction) the scan's fit
    /// sharpens AMCL's estimate; along a featureless corridor the refinement's covariance is
    /// large and the estimate stays AMCL's. A refinement outside the gate, or one with too
    /// few points on the map, is dropped. The particles are shifted by the correction
    /// (when `refine.correct_particles`), so the filter goes on from the refined pose.
    fn refine_estimate(&mut self) {
        let Some(matcher) = &self.matcher else {
            return;
        };
        let prior = self.mean_at_update;
        let Ok(m) = matcher.refine(prior, &self.refine_ends_in_base) else {
            return;
        };
        let Some((fused, cov)) = fuse_pose(
            prior,
            &self.covariance,
            m.map_from_base,
            &m.covariance,
            self.cfg.refine.gate_chi2,
        ) else {
            return;
        };
        self.refinements += 1;
        if self.cfg.refine.correct_particles {
            let (dx, dy) = (fused.x - prior.x, fused.y - prior.y);
            let dth = wrap_angle(fused.theta - prior.theta);
            for p in &mut self.particles {
                // Rotate the cloud about its mean and translate it with the correction.
                let rel = Pose2::new(0.0, 0.0, dth)
                    * (p.map_from_base.translation() - prior.translation());
                p.map_from_base = Pose2::new(
                    prior.x + rel.x + dx,
                    prior.y + rel.y + dy,
                    wrap_angle(p.map_from_base.theta + dth),
                );
            }
        }
        self.mean_at_update = fused;
        self.covariance = cov;
        let odom = self.odom_at_update.unwrap_or(self.odom_latest);
        self.map_from_odom = fused * odom.inverse();
    }

    /// How many scan-matching refinements were fused (see [`AmclConfig::refine`]).
    pub fn refinements(&self) -> u64 {
        self.refinements
    }

    /// The current estimate: the last filter update's correction applied to the most
    /// recent odometry.
    pub fn estimate(&self) -> LocalizationEstimate {
        LocalizationEstimate {
            map_from_base: self.map_from_odom * self.odom_latest,
            map_from_odom: self.map_from_odom,
            covariance: self.covariance,
            particles: self.particles.len(),
        }
    }

    /// The particle set (weights sum to 1).
    pub fn particles(&self) -> &[Particle] {
        &self.particles
    }

    /// How many sensor updates (weightings) have run: lets callers and tests see the
    /// `update_min_d` / `update_min_a` gate.
    pub fn sensor_updates(&self) -> u64 {
        self.sensor_updates
    }

    /// The long- and short-term averages `(w_slow, w_fast)` of the scan's fit to the
    /// estimate (Augmented MCL; see `recovery_outlier_fraction`).
    pub fn likelihood_averages(&self) -> (f64, f64) {
        (self.w_slow, self.w_fast)
    }
}

fn debug_assert_weights_normalised(ps: &[Particle]) {
    debug_assert!(
        ps.is_empty() || (ps.iter().map(|p| p.weight).sum::<f64>() - 1.0).abs() < 1e-9,
        "particle weights do not sum to 1"
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use tagalong_core::CellIndex;

    #[test]
    fn free_cells_are_the_grids_free_cell_centres_bit_for_bit() {
        for origin in [
            Pose2::new(-3.2, 1.7, 0.0),
            Pose2::new(0.4, -12.0, 0.7),
            Pose2::new(5.0, 5.0, -2.9),
        ] {
            let mut g = OccupancyGrid::new(37, 23, 0.05, origin, OccupancyState::Free);
            for (i, c) in g.cells.iter_mut().enumerate() {
                *c = match i % 7 {
                    0 | 3 => OccupancyState::Occupied,
                    5 => OccupancyState::Unknown,
                    _ => OccupancyState::Free,
                };
            }
            let want: Vec<Point2> = (0..g.height)
                .flat_map(|iy| (0..g.width).map(move |ix| CellIndex { ix, iy }))
                .filter(|&c| g.get(c) == OccupancyState::Free)
                .map(|c| g.cell_center(c))
                .collect();
            let amcl = Amcl::new(AmclConfig::default(), &g);
            assert_eq!(amcl.free_cells.len(), want.len());
            for (a, b) in amcl.free_cells.iter().zip(&want) {
                assert_eq!(
                    (a.x.to_bits(), a.y.to_bits()),
                    (b.x.to_bits(), b.y.to_bits())
                );
            }
        }
    }
}
