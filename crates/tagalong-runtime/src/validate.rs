//! [`StackConfig::validate`](crate::StackConfig::validate): every numeric field finite and
//! within a documented range, so no configuration makes the stack allocate without bound,
//! loop for ever or divide by zero. Checked where a configuration is loaded, before any work.
//!
//! The check walks the configuration as serialised (so a field added to any stage's config is
//! covered the day it appears) and reads each field's range from [`RULES`] by its dotted
//! path; a field without its own rule gets [`DEFAULT_FLOAT`] or [`DEFAULT_INT`].

use crate::config::StackConfig;

/// A configuration field out of its range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field} = {value}: {allowed}")]
pub struct ConfigFieldError {
    /// Dotted path of the field, as in the TOML file (`amcl.max_particles`,
    /// `perception.ekf.q_diag[2]`).
    pub field: String,
    /// The offending value as written.
    pub value: String,
    /// What the field accepts.
    pub allowed: String,
}

/// An allowed closed range; `positive` excludes `min` itself.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    pub min: f64,
    pub max: f64,
    pub positive: bool,
}

const fn between(min: f64, max: f64) -> Range {
    Range {
        min,
        max,
        positive: false,
    }
}

const fn above(min: f64, max: f64) -> Range {
    Range {
        min,
        max,
        positive: true,
    }
}

/// Any float field without its own rule: finite, in [0, 10⁴] (m, s, rad, weights).
pub const DEFAULT_FLOAT: Range = between(0.0, 1e4);
/// Any integer field without its own rule: [0, 10⁴] (counts, frames, cells).
pub const DEFAULT_INT: Range = between(0.0, 1e4);
const PROBABILITY: Range = between(0.0, 1.0);

/// Fields with their own range, by path; `*` matches one path segment.
pub const RULES: &[(&str, Range)] = &[
    ("robot.control_period_s", above(0.001, 10.0)),
    ("robot.footprint_radius_m", above(0.0, 10.0)),
    ("robot.limits.v_max", between(0.0, 10.0)),
    ("robot.limits.v_reverse_max", between(0.0, 10.0)),
    ("robot.limits.omega_max", between(0.0, 20.0)),
    ("robot.limits.accel_v", above(0.0, 100.0)),
    ("robot.limits.accel_omega", above(0.0, 100.0)),
    ("camera_range_m", above(0.0, 200.0)),
    ("rng_seed", between(0.0, 9.223_372_036_854_776e18)),
    // Image tracker (frames, boxes, appearance).
    ("perception.deepsort.n_init", above(0.0, 1000.0)),
    ("perception.deepsort.max_age", above(0.0, 10_000.0)),
    ("perception.deepsort.max_cosine_distance", between(0.0, 2.0)),
    ("perception.deepsort.max_iou_distance", PROBABILITY),
    ("perception.deepsort.budget", above(0.0, 10_000.0)),
    ("perception.deepsort.frame_period", above(0.0, 10.0)),
    ("perception.deepsort.min_score", PROBABILITY),
    ("perception.fusion.track_outside_camera", DEFAULT_INT),
    ("perception.clustering.jump_distance", above(0.0, 10.0)),
    ("perception.clustering.max_gap_beams", between(0.0, 100.0)),
    ("perception.clustering.min_points", above(0.0, 1000.0)),
    ("perception.clustering.max_person_width", above(0.0, 10.0)),
    ("perception.clustering.body_radius", above(0.0, 2.0)),
    (
        "perception.clustering.wall_dilation_cells",
        between(0.0, 20.0),
    ),
    ("perception.clustering.wall_fraction", PROBABILITY),
    ("perception.ekf.dt_ref", above(0.0, 10.0)),
    ("perception.ekf.r_diag[*]", above(0.0, 1e4)),
    ("perception.target.gallery_budget", above(0.0, 10_000.0)),
    ("perception.target.top_k", above(0.0, 1000.0)),
    ("perception.target.candidate_features", above(0.0, 1000.0)),
    ("perception.target.min_appearance", PROBABILITY),
    ("perception.target.min_appearance_blind", PROBABILITY),
    ("perception.target.confirm_frames", above(0.0, 1000.0)),
    ("perception.target.evidence_frames", above(0.0, 1000.0)),
    ("perception.target.min_mean_appearance", PROBABILITY),
    ("perception.target.distractor_min_appearance", PROBABILITY),
    (
        "perception.target.min_distractor_margin",
        between(-1.0, 1.0),
    ),
    ("perception.camera.width", above(0.0, 20_000.0)),
    ("perception.camera.height", above(0.0, 20_000.0)),
    ("perception.camera.fx", above(0.0, 1e5)),
    ("perception.camera.fy", above(0.0, 1e5)),
    ("perception.camera.cx", between(0.0, 20_000.0)),
    ("perception.camera.cy", between(0.0, 20_000.0)),
    ("perception.camera.mount_height", above(0.0, 10.0)),
    ("perception.camera.mount_x", between(-10.0, 10.0)),
    ("perception.camera.mount_y", between(-10.0, 10.0)),
    ("perception.camera.pitch", between(-1.5, 1.5)),
    // Point cloud flattening.
    ("cloud.z_min", between(-100.0, 100.0)),
    ("cloud.z_max", between(-100.0, 100.0)),
    ("cloud.angle_min", between(-7.0, 7.0)),
    ("cloud.angle_increment", above(0.0, 7.0)),
    ("cloud.beams", above(0.0, 100_000.0)),
    ("cloud.range_max", above(0.0, 1000.0)),
    // Odometry EKF: noise densities must be positive for the innovations to invert.
    ("odometry.wheel_v_sigma", above(0.0, 1e4)),
    ("odometry.wheel_omega_sigma", above(0.0, 1e4)),
    ("odometry.imu_yaw_rate_sigma", above(0.0, 1e4)),
    ("odometry.reorder_window_s", between(0.0, 10.0)),
    // AMCL.
    ("amcl.min_particles", above(0.0, 100_000.0)),
    ("amcl.max_particles", above(0.0, 100_000.0)),
    ("amcl.pf_err", above(0.0, 1.0)),
    ("amcl.pf_z", above(0.0, 1.0)),
    ("amcl.kld_bin_xy", above(0.0, 100.0)),
    ("amcl.kld_bin_theta", above(0.0, 7.0)),
    ("amcl.alpha1", between(0.0, 10.0)),
    ("amcl.alpha2", between(0.0, 10.0)),
    ("amcl.alpha3", between(0.0, 10.0)),
    ("amcl.alpha4", between(0.0, 10.0)),
    ("amcl.z_hit", PROBABILITY),
    ("amcl.z_rand", PROBABILITY),
    ("amcl.sigma_hit", above(0.0, 100.0)),
    ("amcl.laser_likelihood_max_dist", above(0.0, 100.0)),
    ("amcl.laser_min_range", between(-1.0, 1e4)),
    ("amcl.max_beams", above(0.0, 100_000.0)),
    ("amcl.resample_interval", above(0.0, 1000.0)),
    ("amcl.recovery_alpha_slow", PROBABILITY),
    ("amcl.recovery_alpha_fast", PROBABILITY),
    ("amcl.recovery_outlier_fraction", PROBABILITY),
    ("amcl.recovery_trigger_ratio", PROBABILITY),
    ("amcl.recovery_max_fraction", PROBABILITY),
    ("amcl.base_from_laser.x", between(-10.0, 10.0)),
    ("amcl.base_from_laser.y", between(-10.0, 10.0)),
    ("amcl.base_from_laser.theta", between(-7.0, 7.0)),
    // Planner: at most 200 × 200 candidates of at most 1000 rollout steps.
    ("planner.v_samples", above(0.0, 200.0)),
    ("planner.w_samples", above(0.0, 200.0)),
    ("planner.horizon_s", above(0.0, 10.0)),
    ("planner.rollout_dt_s", above(0.01, 10.0)),
    ("planner.follow.camera_hfov_rad", above(0.0, 6.3)),
    ("planner.follow.fov_margin_rad", between(0.0, 3.2)),
    // Navigation field: at most (100 / 0.02)² = 25 M cells… bounded to 4 M by the ranges.
    ("planner.nav.enabled", DEFAULT_INT),
    ("planner.nav.resolution_m", above(0.05, 10.0)),
    ("planner.nav.max_side_m", above(0.0, 100.0)),
    ("planner.nav.margin_m", between(0.0, 100.0)),
    ("planner.nav.band_m", between(0.0, 100.0)),
    ("planner.nav.people_factor", between(1.0, 1000.0)),
    ("safety.scan_timeout_s", above(0.0, 100.0)),
    ("safety.odom_timeout_s", above(0.0, 100.0)),
    // Prediction: at most 1024 hypotheses of at most 10⁵ points.
    ("prediction.lanes.max_heading_diff_deg", between(0.0, 180.0)),
    ("prediction.lanes.max_path_length_m", above(0.0, 1000.0)),
    ("prediction.lanes.horizon_s", above(0.0, 600.0)),
    ("prediction.lanes.min_speed_mps", above(0.0, 10.0)),
    ("prediction.lanes.max_speed_mps", above(0.0, 10.0)),
    ("prediction.lanes.default_speed_mps", above(0.0, 10.0)),
    ("prediction.lanes.point_spacing_m", above(0.01, 100.0)),
    ("prediction.lanes.max_hypotheses", above(0.0, 1024.0)),
    ("prediction.lanes.straight_max_deg", between(0.0, 180.0)),
    ("prediction.lanes.u_turn_min_deg", between(0.0, 180.0)),
    ("prediction.occlusion.visible_fraction", PROBABILITY),
    ("prediction.occlusion.belief_factor", PROBABILITY),
    ("prediction.belief.typical_speed_mps", above(0.0, 10.0)),
    ("prediction.belief.stop_prior", PROBABILITY),
    ("prediction.belief.outside_prior", PROBABILITY),
    ("prediction.belief.miss_factor", PROBABILITY),
    ("prediction.belief.timing_sigma_s", above(0.0, 100.0)),
    ("prediction.belief.fov_margin_deg", between(0.0, 180.0)),
    ("prediction.belief.lidar_range_m", between(0.0, 100.0)),
    ("look.max_distance_m", between(0.0, 100.0)),
    ("look.gate_sigmas", between(0.0, 100.0)),
    ("look.fov_margin_deg", between(0.0, 90.0)),
    ("look.dwell_s", between(0.0, 60.0)),
    ("look.max_s", between(0.0, 600.0)),
    ("look.recheck_s", between(0.0, 3600.0)),
    ("look.turn_fraction", PROBABILITY),
    ("look.min_lost_s", between(0.0, 3600.0)),
    ("prediction.belief.hypothesis_floor", PROBABILITY),
    ("prediction.belief.spent_floor", PROBABILITY),
    ("prediction.belief.speed_cells", above(0.0, 64.0)),
    ("prediction.belief.speed_sigma_rel", between(0.0, 10.0)),
    ("prediction.belief.speed_sigma_mps", between(0.0, 10.0)),
    ("prediction.belief.cell_horizon_s", above(0.0, 1000.0)),
    ("prediction.belief.cluster_radius_m", above(0.05, 100.0)),
    ("prediction.belief.prior_min_mass", PROBABILITY),
    ("prediction.belief.prior_max_points", above(0.0, 1024.0)),
    ("prediction.belief.lateral_sigma_m", between(0.0, 100.0)),
    ("prediction.belief.turn_priors.*.*", PROBABILITY),
    ("prediction.viewpoint.enabled", DEFAULT_INT),
    (
        "prediction.viewpoint.candidate_spacing_m",
        above(0.05, 100.0),
    ),
    ("prediction.viewpoint.max_candidates", above(0.0, 1000.0)),
    (
        "prediction.viewpoint.max_scored_hypotheses",
        above(0.0, 1024.0),
    ),
    ("prediction.viewpoint.time_samples", above(0.0, 100.0)),
    ("prediction.viewpoint.robot_speed_mps", above(0.0, 10.0)),
    // Lookout pursuit: at most 200 instants × 1024 plans × the cells.
    ("prediction.belief_pursuit.abandon_weight", PROBABILITY),
    ("prediction.lookout.horizon_s", between(0.0, 120.0)),
    ("prediction.lookout.time_step_s", above(0.05, 10.0)),
    ("prediction.lookout.discount_s", above(0.0, 1000.0)),
    ("prediction.lookout.robot_speed_mps", between(0.0, 10.0)),
    ("prediction.lookout.max_plans", above(0.0, 1024.0)),
    ("prediction.lookout.min_cell_share", PROBABILITY),
    ("prediction.lookout.switch_ratio", between(1.0, 100.0)),
    ("prediction.lookout.min_score", PROBABILITY),
    ("prediction.lookout.lead_quantile", PROBABILITY),
    ("prediction.search.max_junctions", between(0.0, 100.0)),
    ("prediction.prior.min_relative_weight", PROBABILITY),
];

/// The rule for `path` (`a.b[3]` is looked up as `a.b[*]`).
pub fn rule_for(path: &str, is_int: bool) -> Range {
    let generic: String = match path.find('[') {
        Some(i) => format!("{}[*]", &path[..i]),
        None => path.to_string(),
    };
    RULES
        .iter()
        .find(|(pattern, _)| matches(pattern, &generic))
        .map(|(_, r)| *r)
        .unwrap_or(if is_int { DEFAULT_INT } else { DEFAULT_FLOAT })
}

fn matches(pattern: &str, path: &str) -> bool {
    let (p, s): (Vec<&str>, Vec<&str>) = (pattern.split('.').collect(), path.split('.').collect());
    p.len() == s.len() && p.iter().zip(&s).all(|(a, b)| *a == "*" || a == b)
}

fn describe(r: Range) -> String {
    format!(
        "must be a finite number {} {} and ≤ {}",
        if r.positive { ">" } else { "≥" },
        r.min,
        r.max
    )
}

fn check(path: &str, x: f64, is_int: bool, written: String) -> Result<(), ConfigFieldError> {
    let r = rule_for(path, is_int);
    let ok = x.is_finite() && x <= r.max && if r.positive { x > r.min } else { x >= r.min };
    if ok {
        Ok(())
    } else {
        Err(ConfigFieldError {
            field: path.to_string(),
            value: written,
            allowed: describe(r),
        })
    }
}

fn walk(path: &str, v: &toml::Value) -> Result<(), ConfigFieldError> {
    match v {
        toml::Value::Float(x) => check(path, *x, false, x.to_string()),
        toml::Value::Integer(i) => check(path, *i as f64, true, i.to_string()),
        toml::Value::Array(items) => items
            .iter()
            .enumerate()
            .try_for_each(|(k, item)| walk(&format!("{path}[{k}]"), item)),
        toml::Value::Table(t) => t.iter().try_for_each(|(key, item)| {
            let p = if path.is_empty() {
                key.clone()
            } else {
                format!("{path}.{key}")
            };
            walk(&p, item)
        }),
        toml::Value::String(_) | toml::Value::Boolean(_) | toml::Value::Datetime(_) => Ok(()),
    }
}

fn relation(field: &str, ok: bool, allowed: &str, value: String) -> Result<(), ConfigFieldError> {
    if ok {
        Ok(())
    } else {
        Err(ConfigFieldError {
            field: field.to_string(),
            value,
            allowed: allowed.to_string(),
        })
    }
}

impl StackConfig {
    /// Check every numeric field against its range and the relations between fields; the
    /// error names the first offending field by its TOML path.
    pub fn validate(&self) -> Result<(), ConfigFieldError> {
        let value = toml::Value::try_from(self).map_err(|e| ConfigFieldError {
            field: "(configuration)".into(),
            value: String::new(),
            allowed: format!("must be representable as TOML: {e}"),
        })?;
        walk("", &value)?;
        relation(
            "amcl.min_particles",
            self.amcl.min_particles <= self.amcl.max_particles,
            "must be ≤ amcl.max_particles",
            self.amcl.min_particles.to_string(),
        )?;
        relation(
            "cloud.z_max",
            self.cloud.z_max > self.cloud.z_min,
            "must be > cloud.z_min",
            self.cloud.z_max.to_string(),
        )?;
        relation(
            "cloud.range_max",
            self.cloud.range_max > self.cloud.range_min,
            "must be > cloud.range_min",
            self.cloud.range_max.to_string(),
        )?;
        relation(
            "prediction.lanes.max_speed_mps",
            self.prediction.lanes.max_speed_mps >= self.prediction.lanes.min_speed_mps,
            "must be ≥ prediction.lanes.min_speed_mps",
            self.prediction.lanes.max_speed_mps.to_string(),
        )?;
        Ok(())
    }
}
