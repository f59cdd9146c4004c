//! Range checks for every sensor parameter, run where a configuration is loaded (the
//! scenario loader calls [`SensorsConfig::validate`]). The models themselves still coerce
//! hostile numbers ([`crate::sanitize`]) so that code building a config by hand cannot
//! poison a run; validation is what tells the person who wrote the file. The limits are
//! listed in docs/scenarios.md ("Limits").

use crate::SensorsConfig;
use crate::{CameraConfig, EmbeddingConfig, ImuConfig, LidarConfig, OdometryConfig};

/// Most beams in one LiDAR scan (0.036° spacing). Each beam costs a ray cast per scan.
pub const MAX_LIDAR_BEAMS: usize = 10_000;
/// Largest embedding dimension (re-ID embedders use 128–2048).
pub const MAX_EMBEDDING_DIM: usize = 4096;
/// Largest camera image side, px.
pub const MAX_IMAGE_SIDE_PX: u32 = 16_384;
/// Most false-positive boxes per frame on average (each frame draws a Poisson count).
pub const MAX_FALSE_POSITIVES_PER_FRAME: f64 = 100.0;

/// A sensor parameter outside its allowed range; `field` is the path below `[sensors]`
/// (`lidar.beams`, `camera.intrinsics.fx`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {problem}")]
pub struct SensorConfigError {
    pub field: String,
    pub problem: String,
}

/// A number for an error message: whole numbers as written, others in Rust's shortest
/// round-trip form (`1e300`, not 300 digits).
fn num(x: f64) -> String {
    if x.is_finite() && x == x.trunc() && x.abs() < 1e15 {
        format!("{x}")
    } else {
        format!("{x:?}")
    }
}

/// Collects the first failure.
struct Check {
    error: Option<SensorConfigError>,
}

impl Check {
    fn fail(&mut self, field: &str, problem: String) {
        if self.error.is_none() {
            self.error = Some(SensorConfigError {
                field: field.to_string(),
                problem,
            });
        }
    }

    /// `lo ≤ x ≤ hi`, finite.
    fn range(&mut self, field: &str, x: f64, lo: f64, hi: f64) {
        if !(x.is_finite() && x >= lo && x <= hi) {
            self.fail(
                field,
                format!("must be a number in [{lo}, {hi}], got {}", num(x)),
            );
        }
    }

    /// `0 < x ≤ hi`, finite.
    fn positive(&mut self, field: &str, x: f64, hi: f64) {
        if !(x.is_finite() && x > 0.0 && x <= hi) {
            self.fail(
                field,
                format!("must be a number in (0, {hi}], got {}", num(x)),
            );
        }
    }

    fn count(&mut self, field: &str, n: usize, lo: usize, hi: usize) {
        if !(lo..=hi).contains(&n) {
            self.fail(
                field,
                format!("must be a whole number in [{lo}, {hi}], got {n}"),
            );
        }
    }
}

impl SensorsConfig {
    /// Check every parameter against its documented range; the error names the first field
    /// out of range, relative to `[sensors]`.
    pub fn validate(&self) -> Result<(), SensorConfigError> {
        let mut c = Check { error: None };
        lidar(&mut c, &self.lidar);
        camera(&mut c, &self.camera);
        odometry(&mut c, &self.odometry);
        imu(&mut c, &self.imu);
        c.error.map_or(Ok(()), Err)
    }
}

fn lidar(c: &mut Check, l: &LidarConfig) {
    c.range("lidar.rate_hz", l.rate_hz, 0.1, 1000.0);
    c.count("lidar.beams", l.beams, 1, MAX_LIDAR_BEAMS);
    let tau = std::f64::consts::TAU;
    c.range("lidar.angle_min", l.angle_min, -tau, tau);
    c.range("lidar.range_min", l.range_min, 0.0, 100.0);
    c.positive("lidar.range_max", l.range_max, 1000.0);
    if l.range_max.is_finite() && l.range_min.is_finite() && l.range_max <= l.range_min {
        c.fail(
            "lidar.range_max",
            format!(
                "must be above lidar.range_min ({}), got {}",
                l.range_min, l.range_max
            ),
        );
    }
    c.range("lidar.range_noise_std", l.range_noise_std, 0.0, 10.0);
    c.range("lidar.dropout_prob", l.dropout_prob, 0.0, 1.0);
    c.range("lidar.mount_x", l.mount_x, -10.0, 10.0);
    c.range("lidar.mount_y", l.mount_y, -10.0, 10.0);
}

fn camera(c: &mut Check, k: &CameraConfig) {
    let i = &k.intrinsics;
    let side = MAX_IMAGE_SIDE_PX as usize;
    c.count("camera.intrinsics.width", i.width as usize, 1, side);
    c.count("camera.intrinsics.height", i.height as usize, 1, side);
    c.positive("camera.intrinsics.fx", i.fx, 1e5);
    c.positive("camera.intrinsics.fy", i.fy, 1e5);
    c.range("camera.intrinsics.cx", i.cx, 0.0, i.width as f64);
    c.range("camera.intrinsics.cy", i.cy, 0.0, i.height as f64);
    c.range("camera.intrinsics.mount_height", i.mount_height, 0.0, 10.0);
    c.range("camera.intrinsics.mount_x", i.mount_x, -10.0, 10.0);
    c.range("camera.intrinsics.mount_y", i.mount_y, -10.0, 10.0);
    let half_pi = std::f64::consts::FRAC_PI_2;
    c.range("camera.intrinsics.pitch", i.pitch, -half_pi, half_pi);
    c.range("camera.rate_hz", k.rate_hz, 0.1, 1000.0);
    c.range("camera.latency_s", k.latency_s, 0.0, 10.0);
    c.positive("camera.max_range_m", k.max_range_m, 1000.0);
    c.range(
        "camera.min_visible_fraction",
        k.min_visible_fraction,
        0.0,
        1.0,
    );
    c.range("camera.box_jitter_px", k.box_jitter_px, 0.0, 1000.0);
    c.range("camera.miss_prob_near", k.miss_prob_near, 0.0, 1.0);
    c.range("camera.miss_prob_far", k.miss_prob_far, 0.0, 1.0);
    c.range("camera.near_range_m", k.near_range_m, 0.0, 1000.0);
    c.range(
        "camera.occluded_detect_factor",
        k.occluded_detect_factor,
        0.0,
        1.0,
    );
    c.range(
        "camera.false_positives_per_frame",
        k.false_positives_per_frame,
        0.0,
        MAX_FALSE_POSITIVES_PER_FRAME,
    );
    embedding(c, &k.embedding);
}

fn embedding(c: &mut Check, e: &EmbeddingConfig) {
    c.count("camera.embedding.dim", e.dim, 1, MAX_EMBEDDING_DIM);
    c.range(
        "camera.embedding.same_person_cos",
        e.same_person_cos,
        0.05,
        0.999,
    );
    let same = if e.same_person_cos.is_finite() {
        e.same_person_cos
    } else {
        1.0
    };
    c.range(
        "camera.embedding.different_person_cos",
        e.different_person_cos,
        0.0,
        same,
    );
    c.range("camera.embedding.lookalike_cos", e.lookalike_cos, 0.0, same);
    c.range(
        "camera.embedding.identity_spread",
        e.identity_spread,
        0.0,
        1.0,
    );
    c.range(
        "camera.embedding.observation_noise_spread",
        e.observation_noise_spread,
        0.0,
        5.0,
    );
    c.range(
        "camera.embedding.occlusion_noise_gain",
        e.occlusion_noise_gain,
        0.0,
        100.0,
    );
}

fn odometry(c: &mut Check, o: &OdometryConfig) {
    c.range("odometry.rate_hz", o.rate_hz, 0.1, 1000.0);
    c.range("odometry.scale_error_std", o.scale_error_std, 0.0, 0.5);
    c.range(
        "odometry.wheel_mismatch_std",
        o.wheel_mismatch_std,
        0.0,
        0.5,
    );
    c.range(
        "odometry.track_width_error_std",
        o.track_width_error_std,
        0.0,
        0.5,
    );
    c.range("odometry.slip_noise_std", o.slip_noise_std, 0.0, 1.0);
    c.positive("odometry.track_width", o.track_width, 10.0);
    c.range("odometry.latency_s", o.latency_s, 0.0, 10.0);
}

fn imu(c: &mut Check, m: &ImuConfig) {
    c.range("imu.rate_hz", m.rate_hz, 0.1, 1000.0);
    c.range("imu.gyro_noise_std", m.gyro_noise_std, 0.0, 10.0);
    c.range("imu.bias_std", m.bias_std, 0.0, 10.0);
    c.range("imu.bias_walk", m.bias_walk, 0.0, 10.0);
    c.range("imu.accel_noise_std", m.accel_noise_std, 0.0, 100.0);
    c.range("imu.latency_s", m.latency_s, 0.0, 10.0);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_hostile_values_name_their_field() {
        assert_eq!(SensorsConfig::default().validate(), Ok(()));
        let bad = |f: &dyn Fn(&mut SensorsConfig)| {
            let mut s = SensorsConfig::default();
            f(&mut s);
            s.validate().unwrap_err().to_string()
        };
        assert_eq!(
            bad(&|s| s.camera.intrinsics.fx = f64::NAN),
            "camera.intrinsics.fx: must be a number in (0, 100000], got NaN"
        );
        assert!(bad(&|s| s.lidar.beams = 1 << 40).starts_with("lidar.beams: must be a whole"));
        assert!(bad(&|s| s.lidar.beams = 0).starts_with("lidar.beams"));
        assert!(bad(&|s| s.camera.embedding.dim = usize::MAX).starts_with("camera.embedding.dim"));
        assert!(bad(&|s| s.lidar.range_noise_std = -0.1).starts_with("lidar.range_noise_std"));
        assert!(bad(&|s| s.lidar.range_max = 0.05).starts_with("lidar.range_max: must be above"));
        assert!(bad(&|s| s.imu.bias_walk = f64::INFINITY).starts_with("imu.bias_walk"));
        assert!(bad(&|s| s.odometry.track_width = -1.0).starts_with("odometry.track_width"));
        assert!(bad(&|s| s.camera.embedding.lookalike_cos = 0.9)
            .starts_with("camera.embedding.lookalike_cos: must be a number in [0, 0.83]"));
        assert!(bad(&|s| s.camera.false_positives_per_frame = 1e9)
            .starts_with("camera.false_positives_per_frame"));
    }
}
