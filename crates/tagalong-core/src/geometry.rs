//! Planar geometry: points, rigid transforms (`Pose2`) and angle arithmetic.
//!
//! A `Pose2` is both a pose and a transform. Name values after the frames they map between:
//! `map_from_base: Pose2` takes points in the base frame to the map frame, so
//! `map_from_base * p_in_base == p_in_map` and `map_from_odom * odom_from_base == map_from_base`.

use serde::{Deserialize, Serialize};
use std::ops::{Add, Mul, Neg, Sub};

/// Wrap an angle to (-π, π] radians.
pub fn wrap_angle(a: f64) -> f64 {
    // Already in range (the common case): `a % TAU` is exactly `a` there and no branch
    // below adjusts it, so returning early changes no bit; it only skips the fmod.
    if a > -std::f64::consts::PI && a <= std::f64::consts::PI {
        return a;
    }
    if !a.is_finite() {
        return a;
    }
    let two_pi = std::f64::consts::TAU;
    let mut r = a % two_pi;
    if r <= -std::f64::consts::PI {
        r += two_pi;
    } else if r > std::f64::consts::PI {
        r -= two_pi;
    }
    r
}

#[cfg(test)]
mod wrap_tests {
    use super::wrap_angle;

    /// The textbook form, without the in-range shortcut.
    fn wrap_reference(a: f64) -> f64 {
        if !a.is_finite() {
            return a;
        }
        let two_pi = std::f64::consts::TAU;
        let mut r = a % two_pi;
        if r <= -std::f64::consts::PI {
            r += two_pi;
        } else if r > std::f64::consts::PI {
            r -= two_pi;
        }
        r
    }

    #[test]
    fn in_range_shortcut_changes_no_bit() {
        use std::f64::consts::PI;
        let mut specials = vec![
            0.0,
            -0.0,
            PI,
            -PI,
            2.0 * PI,
            -2.0 * PI,
            1e-300,
            1e300,
            -1e300,
        ];
        specials.extend([
            f64::from_bits(PI.to_bits() + 1),
            f64::from_bits(PI.to_bits() - 1),
        ]);
        specials.extend([
            -f64::from_bits(PI.to_bits() + 1),
            -f64::from_bits(PI.to_bits() - 1),
        ]);
        let mut s = 0x2545_f491_4f6c_dd1du64;
        for _ in 0..200_000 {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            specials.push(((s >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 40.0);
        }
        for a in specials {
            assert_eq!(wrap_angle(a).to_bits(), wrap_reference(a).to_bits(), "{a}");
        }
        assert!(wrap_angle(f64::NAN).is_nan());
        assert_eq!(wrap_angle(f64::INFINITY), f64::INFINITY);
    }
}

/// A point (or vector) in the plane, metres.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Point2 {
    /// m
    pub x: f64,
    /// m
    pub y: f64,
}

impl Point2 {
    pub const ZERO: Point2 = Point2 { x: 0.0, y: 0.0 };

    pub const fn new(x: f64, y: f64) -> Self {
        Self { x, y }
    }

    /// Unit vector at angle `theta` (rad).
    pub fn from_angle(theta: f64) -> Self {
        Self::new(theta.cos(), theta.sin())
    }

    /// Euclidean length. `sqrt(x² + y²)` rather than `hypot`: the planner and the sensor
    /// models call this millions of times a second and our magnitudes (metres) cannot
    /// overflow, so hypot's care is only cost (it was 18 % of a closed-loop run).
    pub fn norm(self) -> f64 {
        (self.x * self.x + self.y * self.y).sqrt()
    }

    pub fn norm_squared(self) -> f64 {
        self.x * self.x + self.y * self.y
    }

    pub fn distance(self, other: Point2) -> f64 {
        (self - other).norm()
    }

    pub fn dot(self, other: Point2) -> f64 {
        self.x * other.x + self.y * other.y
    }

    /// z component of the 3D cross product.
    pub fn cross(self, other: Point2) -> f64 {
        self.x * other.y - self.y * other.x
    }

    /// Angle of the vector, rad.
    pub fn angle(self) -> f64 {
        self.y.atan2(self.x)
    }

    /// The vector rotated +90° (to its left).
    pub fn perp_left(self) -> Point2 {
        Point2::new(-self.y, self.x)
    }

    /// The unit vector in this direction, or `None` for a (near-)zero or non-finite vector.
    pub fn normalized(self) -> Option<Point2> {
        let n = self.norm();
        (n.is_finite() && n > 1e-12).then(|| self * (1.0 / n))
    }

    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite()
    }

    /// Linear interpolation: `self` at `t = 0`, `other` at `t = 1`.
    pub fn lerp(self, other: Point2, t: f64) -> Point2 {
        self + (other - self) * t
    }
}

impl Add for Point2 {
    type Output = Point2;
    fn add(self, o: Point2) -> Point2 {
        Point2::new(self.x + o.x, self.y + o.y)
    }
}

impl Sub for Point2 {
    type Output = Point2;
    fn sub(self, o: Point2) -> Point2 {
        Point2::new(self.x - o.x, self.y - o.y)
    }
}

impl Mul<f64> for Point2 {
    type Output = Point2;
    fn mul(self, s: f64) -> Point2 {
        Point2::new(self.x * s, self.y * s)
    }
}

impl Neg for Point2 {
    type Output = Point2;
    fn neg(self) -> Point2 {
        Point2::new(-self.x, -self.y)
    }
}

/// A planar rigid transform / pose: translation (m) and rotation `theta` (rad, CCW).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose2 {
    /// m
    pub x: f64,
    /// m
    pub y: f64,
    /// rad, counter-clockwise from the parent frame's x axis
    pub theta: f64,
}

impl Pose2 {
    pub const IDENTITY: Pose2 = Pose2 {
        x: 0.0,
        y: 0.0,
        theta: 0.0,
    };

    pub const fn new(x: f64, y: f64, theta: f64) -> Self {
        Self { x, y, theta }
    }

    pub fn from_parts(translation: Point2, theta: f64) -> Self {
        Self::new(translation.x, translation.y, theta)
    }

    pub fn translation(self) -> Point2 {
        Point2::new(self.x, self.y)
    }

    /// Unit vector along the pose's heading.
    pub fn heading(self) -> Point2 {
        Point2::from_angle(self.theta)
    }

    /// `a_from_c = a_from_b.compose(b_from_c)`.
    pub fn compose(self, other: Pose2) -> Pose2 {
        let (s, c) = self.theta.sin_cos();
        Pose2::new(
            self.x + c * other.x - s * other.y,
            self.y + s * other.x + c * other.y,
            wrap_angle(self.theta + other.theta),
        )
    }

    /// `b_from_a = a_from_b.inverse()`.
    pub fn inverse(self) -> Pose2 {
        let (s, c) = self.theta.sin_cos();
        Pose2::new(
            -(c * self.x + s * self.y),
            -(-s * self.x + c * self.y),
            wrap_angle(-self.theta),
        )
    }

    /// Map a point from the child frame into the parent frame.
    pub fn transform_point(self, p: Point2) -> Point2 {
        let (s, c) = self.theta.sin_cos();
        Point2::new(self.x + c * p.x - s * p.y, self.y + s * p.x + c * p.y)
    }

    /// Rotate a vector (no translation) from the child frame into the parent frame.
    pub fn rotate_vector(self, v: Point2) -> Point2 {
        let (s, c) = self.theta.sin_cos();
        Point2::new(c * v.x - s * v.y, s * v.x + c * v.y)
    }

    /// The relative transform `self_from_other = self⁻¹ · other`.
    pub fn between(self, other: Pose2) -> Pose2 {
        self.inverse().compose(other)
    }

    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.theta.is_finite()
    }
}

impl Mul for Pose2 {
    type Output = Pose2;
    fn mul(self, rhs: Pose2) -> Pose2 {
        self.compose(rhs)
    }
}

impl Mul<Point2> for Pose2 {
    type Output = Point2;
    fn mul(self, rhs: Point2) -> Point2 {
        self.transform_point(rhs)
    }
}

/// Shortest distance from `p` to the segment `a`–`b`, and the segment parameter `t ∈ [0, 1]`
/// of the closest point.
pub fn point_segment_distance(p: Point2, a: Point2, b: Point2) -> (f64, f64) {
    let ab = b - a;
    let len2 = ab.norm_squared();
    let t = if len2 > 0.0 {
        ((p - a).dot(ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    ((a + ab * t).distance(p), t)
}

/// `x.floor()` as an integer, for finite `|x| < 2⁵²` (the caller checks; outside that the
/// value is unspecified but no panic): truncation toward zero is exact there and one step
/// down for a negative fraction is the floor. No libm call, which `f64::floor` is on an
/// x86-64 target without SSE4.1.
#[inline]
pub fn floor_i64(x: f64) -> i64 {
    let t = x as i64;
    if t as f64 > x {
        t.wrapping_sub(1)
    } else {
        t
    }
}

/// `x.floor()`, bit for bit (signed zeros, NaN and infinities included), without the libm
/// call: [`floor_i64`] below 2⁵² in magnitude; larger magnitudes (already integers), NaN and
/// infinities take `f64::floor`.
#[inline]
pub fn floor_exact(x: f64) -> f64 {
    if x.abs() < 4_503_599_627_370_496.0 {
        let r = floor_i64(x) as f64;
        // The integer path gives +0 for x in [−0, 1); floor keeps the sign of a zero.
        if r == 0.0 {
            0.0f64.copysign(x)
        } else {
            r
        }
    } else {
        x.floor()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn floor_exact_and_floor_i64_are_floor_bit_for_bit() {
        let v = crate::test_rng::awkward_f64s(200_000);
        for x in v {
            let (a, b) = (floor_exact(x), x.floor());
            assert!(
                a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()),
                "{x:e}: {a:e} vs {b:e}"
            );
            if x.abs() < 4_503_599_627_370_496.0 {
                assert_eq!(floor_i64(x) as f64, b, "{x:e}");
            }
        }
    }

    #[test]
    fn wrap_angle_stays_in_half_open_interval() {
        use std::f64::consts::PI;
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(0.5) - 0.5).abs() < 1e-15);
    }

    #[test]
    fn map_from_base_times_point_reads_as_frames() {
        let map_from_base = Pose2::new(1.0, 2.0, std::f64::consts::FRAC_PI_2);
        let p_in_map = map_from_base * Point2::new(1.0, 0.0);
        assert!((p_in_map.x - 1.0).abs() < 1e-12 && (p_in_map.y - 3.0).abs() < 1e-12);
    }

    proptest! {
        #[test]
        fn compose_with_inverse_is_identity(x in -50.0..50.0f64, y in -50.0..50.0f64, t in -7.0..7.0f64) {
            let p = Pose2::new(x, y, t);
            let id = p * p.inverse();
            prop_assert!(id.x.abs() < 1e-9 && id.y.abs() < 1e-9 && id.theta.abs() < 1e-9);
        }

        #[test]
        fn composition_is_associative(a in -5.0..5.0f64, b in -5.0..5.0f64, c in -3.0..3.0f64) {
            let p = Pose2::new(a, b, c);
            let q = Pose2::new(b, c, a);
            let r = Pose2::new(c, a, b);
            let l = (p * q) * r;
            let rr = p * (q * r);
            prop_assert!((l.x - rr.x).abs() < 1e-9 && (l.y - rr.y).abs() < 1e-9);
            prop_assert!(wrap_angle(l.theta - rr.theta).abs() < 1e-9);
        }
    }
}
