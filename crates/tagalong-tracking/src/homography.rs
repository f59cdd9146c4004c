//! Ground-plane homography (paper §III-B): a pixel on the floor (a box's bottom centre) to a
//! point in the base frame, and back. The paper uses it only as a *seed* for the LiDAR search
//! because it is sensitive to the camera pitch (see `two_degree_pitch_error_shifts_a_5m_point`).
//!
//! Built from [`CameraIntrinsics`] (pinhole, mount height, pitch, position; optical frame z
//! forward, x right, y down) or loaded as a calibrated 3×3 matrix.

use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};
use tagalong_core::{CameraIntrinsics, Point2};

/// `ground_h ∝ H · (u, v, 1)ᵀ` with `ground_h = (x, y, w)`, base frame (x forward, y left, m).
/// The sign convention: `w > 0` for pixels below the horizon (points in front of the camera).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GroundHomography {
    /// Row-major pixel → ground matrix.
    pub matrix: [[f64; 3]; 3],
    /// Its inverse (ground → pixel).
    inverse: [[f64; 3]; 3],
}

/// Smallest homogeneous scale accepted: pixels at or above the horizon are rejected.
const MIN_W: f64 = 1e-9;

fn to_na(m: &[[f64; 3]; 3]) -> Matrix3<f64> {
    Matrix3::from_fn(|r, c| m[r][c])
}

fn from_na(m: &Matrix3<f64>) -> [[f64; 3]; 3] {
    let mut a = [[0.0; 3]; 3];
    for (r, row) in a.iter_mut().enumerate() {
        for (c, x) in row.iter_mut().enumerate() {
            *x = m[(r, c)];
        }
    }
    a
}

impl GroundHomography {
    /// From a calibrated pixel → ground matrix (any scale; sign such that pixels on the floor
    /// in front of the robot give a positive third coordinate). `None` if singular/non-finite.
    pub fn from_matrix(matrix: [[f64; 3]; 3]) -> Option<Self> {
        let m = to_na(&matrix);
        if m.iter().any(|x| !x.is_finite()) {
            return None;
        }
        let inv = m.try_inverse()?;
        Some(Self {
            matrix,
            inverse: from_na(&inv),
        })
    }

    /// From the pinhole model and the mount. Derivation: a pixel's ray in the optical frame is
    /// `d_c = K⁻¹ (u, v, 1)`; with downward pitch `p` its base-frame direction is
    /// `d = (cos p − y_n sin p, −x_n, −sin p − y_n cos p)`; the ray from the optical centre at
    /// height `h` meets the floor at `t = h / (−d_z)`, i.e. `(x, y, w) = (m_x w + h d_x,
    /// m_y w + h d_y, −d_z)`, linear in `(u, v, 1)`.
    pub fn from_camera(cam: &CameraIntrinsics) -> Option<Self> {
        if !(cam.fx.is_finite() && cam.fy.is_finite() && cam.fx.abs() > 0.0 && cam.fy.abs() > 0.0) {
            return None;
        }
        let k_inv = Matrix3::new(
            1.0 / cam.fx,
            0.0,
            -cam.cx / cam.fx,
            0.0,
            1.0 / cam.fy,
            -cam.cy / cam.fy,
            0.0,
            0.0,
            1.0,
        );
        let (s, c) = cam.pitch.sin_cos();
        // Base-frame direction from normalised optical coordinates (x_n, y_n, 1).
        let rot = Matrix3::new(
            0.0, -s, c, // forward
            -1.0, 0.0, 0.0, // left
            0.0, -c, -s, // up
        );
        let h = cam.mount_height;
        let a = Matrix3::new(
            h,
            0.0,
            -cam.mount_x, // x·w = m_x·w + h d_x, with w = −d_z
            0.0,
            h,
            -cam.mount_y,
            0.0,
            0.0,
            -1.0,
        );
        Self::from_matrix(from_na(&(a * rot * k_inv)))
    }

    /// Ground point (base frame, m) under pixel `(u, v)`; `None` at or above the horizon or
    /// for non-finite input.
    pub fn pixel_to_ground(&self, u: f64, v: f64) -> Option<Point2> {
        let m = &self.matrix;
        let x = m[0][0] * u + m[0][1] * v + m[0][2];
        let y = m[1][0] * u + m[1][1] * v + m[1][2];
        let w = m[2][0] * u + m[2][1] * v + m[2][2];
        if !(w.is_finite() && w > MIN_W) {
            return None;
        }
        let p = Point2::new(x / w, y / w);
        p.is_finite().then_some(p)
    }

    /// Pixel `(u, v)` where the floor point `p` (base frame, m) appears; `None` for points
    /// behind the camera or non-finite input. Not clipped to the image.
    pub fn ground_to_pixel(&self, p: Point2) -> Option<(f64, f64)> {
        let m = &self.inverse;
        let u = m[0][0] * p.x + m[0][1] * p.y + m[0][2];
        let v = m[1][0] * p.x + m[1][1] * p.y + m[1][2];
        let s = m[2][0] * p.x + m[2][1] * p.y + m[2][2];
        if !(s.is_finite() && s > MIN_W) {
            return None;
        }
        let (u, v) = (u / s, v / s);
        (u.is_finite() && v.is_finite()).then_some((u, v))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cam(pitch: f64) -> CameraIntrinsics {
        CameraIntrinsics {
            pitch,
            ..CameraIntrinsics::default()
        }
    }

    #[test]
    fn principal_point_maps_to_where_the_optical_axis_meets_the_floor() {
        let c = cam(0.1);
        let h = GroundHomography::from_camera(&c).unwrap();
        let p = h.pixel_to_ground(c.cx, c.cy).unwrap();
        let expect = c.mount_x + c.mount_height / c.pitch.tan();
        assert!(
            (p.x - expect).abs() < 1e-9 && p.y.abs() < 1e-9,
            "{p:?} vs {expect}"
        );
    }

    #[test]
    fn known_pixels_map_to_known_ground_points() {
        let c = cam(0.1);
        let h = GroundHomography::from_camera(&c).unwrap();
        // A floor point 4 m ahead, 1 m to the left: project by hand with the pinhole model.
        let (gx, gy) = (4.0, 1.0);
        let (dx, dy, dz) = (gx - c.mount_x, gy - c.mount_y, -c.mount_height);
        let (s, co) = c.pitch.sin_cos();
        let zc = co * dx - s * dz; // along the optical axis
        let xc = -dy; // right
        let yc = -s * dx - co * dz; // down
        let (u, v) = (c.fx * xc / zc + c.cx, c.fy * yc / zc + c.cy);
        let p = h.pixel_to_ground(u, v).unwrap();
        assert!((p.x - gx).abs() < 1e-9 && (p.y - gy).abs() < 1e-9, "{p:?}");
        let (u2, v2) = h.ground_to_pixel(Point2::new(gx, gy)).unwrap();
        assert!((u2 - u).abs() < 1e-6 && (v2 - v).abs() < 1e-6);
    }

    #[test]
    fn above_the_horizon_and_behind_are_none() {
        let c = cam(0.1);
        let h = GroundHomography::from_camera(&c).unwrap();
        let horizon_v = c.cy - c.fy * c.pitch.tan();
        assert!(h.pixel_to_ground(c.cx, horizon_v - 1.0).is_none());
        assert!(h.pixel_to_ground(c.cx, horizon_v + 1.0).is_some());
        assert!(h.ground_to_pixel(Point2::new(-3.0, 0.0)).is_none());
        assert!(h.pixel_to_ground(f64::NAN, 400.0).is_none());
    }

    #[test]
    fn from_matrix_round_trips() {
        let h = GroundHomography::from_camera(&cam(0.2)).unwrap();
        let scaled = h.matrix.map(|r| r.map(|x| 3.5 * x));
        let h2 = GroundHomography::from_matrix(scaled).unwrap();
        let a = h.pixel_to_ground(500.0, 600.0).unwrap();
        let b = h2.pixel_to_ground(500.0, 600.0).unwrap();
        assert!(a.distance(b) < 1e-9);
        assert!(GroundHomography::from_matrix([[0.0; 3]; 3]).is_none());
    }

    /// The pixel of a point 5 m ahead of the optical centre (camera 1 m high) lies
    /// atan(1/5) = 11.31° below the horizon; read with a pitch 2° too large it lands at
    /// 1/tan(13.31°) = 4.227 m (−0.773 m), with 2° too small at 1/tan(9.31°) = 6.100 m
    /// (+1.100 m). Computed by hand here, checked against the homography.
    #[test]
    fn two_degree_pitch_error_shifts_a_5m_point() {
        let truth = cam(0.1);
        let h_true = GroundHomography::from_camera(&truth).unwrap();
        let p = Point2::new(truth.mount_x + 5.0, 0.0);
        let (u, v) = h_true.ground_to_pixel(p).unwrap();
        let delta = 2f64.to_radians();
        for (sign, expect_shift) in [(1.0, -0.773), (-1.0, 1.100)] {
            let h = GroundHomography::from_camera(&cam(0.1 + sign * delta)).unwrap();
            let q = h.pixel_to_ground(u, v).unwrap();
            let alpha = (1.0f64 / 5.0).atan();
            let exact = 1.0 / (alpha + sign * delta).tan() - 5.0;
            assert!(
                (q.x - p.x - exact).abs() < 1e-9,
                "shift {} vs {exact}",
                q.x - p.x
            );
            assert!((exact - expect_shift).abs() < 1e-3, "hand value {exact}");
        }
    }
}
