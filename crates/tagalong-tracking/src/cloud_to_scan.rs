//! Flatten a 3D point cloud (a VLP-16's rings, points `x, y, z` in the laser frame) into a
//! planar [`LaserScan`] (paper §III-B-1: "the raw 3D point cloud … is first downsampled into a
//! 2D planar laser scan"), so a real `PointCloud2` feeds the same clustering as the simulator's
//! scan. Like `pointcloud_to_laserscan`: keep points in a height band, bin by azimuth, keep the
//! nearest return per bin.

use serde::{Deserialize, Serialize};
use tagalong_core::{LaserScan, Stamp};

/// Parameters of the flattening.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CloudToScanConfig {
    /// Lowest kept point, m in the laser frame. Default −0.3 (legs to hips for a laser ≈0.8 m up).
    pub z_min: f64,
    /// Highest kept point, m. Default 0.3.
    pub z_max: f64,
    /// First bin's angle, rad. Default −π.
    pub angle_min: f64,
    /// Bin width, rad. Default 2π/720 (0.5°; a VLP-16 at 10 Hz resolves 0.2°).
    pub angle_increment: f64,
    /// Number of bins. Default 720.
    pub beams: usize,
    /// Closer returns (the robot itself) are dropped, m. Default 0.3.
    pub range_min: f64,
    /// Farther returns are dropped, m. Default 30.0.
    pub range_max: f64,
}

impl Default for CloudToScanConfig {
    fn default() -> Self {
        Self {
            z_min: -0.3,
            z_max: 0.3,
            angle_min: -std::f64::consts::PI,
            angle_increment: std::f64::consts::TAU / 720.0,
            beams: 720,
            range_min: 0.3,
            range_max: 30.0,
        }
    }
}

/// Flatten `points` (`[x, y, z]` in the laser frame, m) into a scan stamped `stamp`. Bins with
/// no return hold `+inf`; NaN/inf points and points outside the band are skipped.
pub fn cloud_to_scan(points: &[[f32; 3]], stamp: Stamp, cfg: &CloudToScanConfig) -> LaserScan {
    let mut ranges = vec![f32::INFINITY; cfg.beams];
    let usable =
        cfg.angle_increment.is_finite() && cfg.angle_increment > 0.0 && cfg.angle_min.is_finite();
    if usable {
        for p in points {
            let (x, y, z) = (p[0] as f64, p[1] as f64, p[2] as f64);
            if !(x.is_finite() && y.is_finite() && z.is_finite()) || z < cfg.z_min || z > cfg.z_max
            {
                continue;
            }
            let r = x.hypot(y);
            if r < cfg.range_min || r > cfg.range_max {
                continue;
            }
            // Bin centred on angle_min + i·increment.
            let a = y.atan2(x);
            let mut rel = (a - cfg.angle_min) / cfg.angle_increment;
            let span = std::f64::consts::TAU / cfg.angle_increment;
            if rel < -0.5 {
                rel += span;
            }
            let i = (rel + 0.5).floor();
            if i < 0.0 {
                continue;
            }
            let mut i = i as usize;
            if i >= cfg.beams {
                // Wrap a full-circle scan's last half-bin onto bin 0.
                if (cfg.beams as f64 - span).abs() < 1e-6 && i == cfg.beams {
                    i = 0;
                } else {
                    continue;
                }
            }
            if (r as f32) < ranges[i] {
                ranges[i] = r as f32;
            }
        }
    }
    LaserScan {
        stamp,
        angle_min: cfg.angle_min,
        angle_increment: cfg.angle_increment,
        range_min: cfg.range_min,
        range_max: cfg.range_max,
        ranges,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn nearest_return_in_band_wins_per_bin() {
        let cfg = CloudToScanConfig::default();
        let pts = [
            [2.0, 0.0, 0.0], // bin at angle 0
            [3.0, 0.0, 0.1], // same bin, farther
            [1.0, 0.0, 1.5], // above the band (a table top, a head)
            [f32::NAN, 0.0, 0.0],
            [0.0, 4.0, -0.2],   // +90°
            [-5.0, -1e-4, 0.0], // just below +π → wraps onto bin 0 (−π)
        ];
        let scan = cloud_to_scan(&pts, Stamp(1.0), &cfg);
        assert!(scan.header_is_sane());
        assert_eq!(scan.ranges.len(), 720);
        let bin = |a: f64| ((a - cfg.angle_min) / cfg.angle_increment).round() as usize;
        assert_eq!(scan.ranges[bin(0.0)], 2.0);
        assert_eq!(scan.ranges[bin(std::f64::consts::FRAC_PI_2)], 4.0);
        assert_eq!(scan.ranges[0], 5.0);
        assert_eq!(scan.ranges.iter().filter(|r| r.is_finite()).count(), 3);
    }

    proptest! {
        #[test]
        fn points_land_in_their_bin(x in -20.0f32..20.0, y in -20.0f32..20.0) {
            let cfg = CloudToScanConfig::default();
            let scan = cloud_to_scan(&[[x, y, 0.0]], Stamp(0.0), &cfg);
            let r = (x as f64).hypot(y as f64);
            let hits: Vec<(usize, f32)> = scan.ranges.iter().copied().enumerate().filter(|(_, r)| r.is_finite()).collect();
            if r >= cfg.range_min && r <= cfg.range_max {
                prop_assert_eq!(hits.len(), 1);
                let a = scan.beam_angle(hits[0].0);
                let da = tagalong_core::wrap_angle(a - (y as f64).atan2(x as f64)).abs();
                prop_assert!(da <= 0.5 * cfg.angle_increment + 1e-6);
            } else {
                prop_assert!(hits.is_empty());
            }
        }
    }
}
