//! The odometry motion model: `sample_motion_model_odometry` (Thrun, Burgard & Fox,
//! *Probabilistic Robotics*, Table 5.6), with Nav2 AMCL's two refinements: no first rotation
//! for sub-centimetre translations, and rotation noise measured to the nearer of forward and
//! backward motion so that reversing is not treated as a half-turn.

use rand::Rng;
use rand_distr::StandardNormal;
use tagalong_core::{wrap_angle, Pose2};

/// The relative odometry motion `rot1 → trans → rot2` between two odom-frame poses, with the
/// noise standard deviations that the alphas assign to it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct OdomMotion {
    /// rad
    rot1: f64,
    /// m
    trans: f64,
    /// rad
    rot2: f64,
    /// 1σ of rot1, rad
    sigma_rot1: f64,
    /// 1σ of trans, m
    sigma_trans: f64,
    /// 1σ of rot2, rad
    sigma_rot2: f64,
}

impl OdomMotion {
    /// Decompose the motion from `odom_from_prev` to `odom_from_now` (both odom frame).
    /// `alphas` are Thrun's α1..α4: rotation noise from rotation, rotation noise from
    /// translation, translation noise from translation, translation noise from rotation.
    pub(crate) fn new(odom_from_prev: Pose2, odom_from_now: Pose2, alphas: [f64; 4]) -> Self {
        let dx = odom_from_now.x - odom_from_prev.x;
        let dy = odom_from_now.y - odom_from_prev.y;
        let trans = dx.hypot(dy);
        // Nav2: below 1 cm the direction of travel is noise; attribute it all to rot2.
        let rot1 = if trans < 0.01 {
            0.0
        } else {
            wrap_angle(dy.atan2(dx) - odom_from_prev.theta)
        };
        let rot2 = wrap_angle(odom_from_now.theta - odom_from_prev.theta - rot1);
        let rot_noise = |r: f64| r.abs().min(wrap_angle(r - std::f64::consts::PI).abs());
        let (n1, n2) = (rot_noise(rot1), rot_noise(rot2));
        let [a1, a2, a3, a4] = alphas;
        Self {
            rot1,
            trans,
            rot2,
            sigma_rot1: (a1 * n1 * n1 + a2 * trans * trans).sqrt(),
            sigma_trans: (a3 * trans * trans + a4 * n1 * n1 + a4 * n2 * n2).sqrt(),
            sigma_rot2: (a1 * n2 * n2 + a2 * trans * trans).sqrt(),
        }
    }

    /// Draw one successor of `map_from_base` under this motion.
    ///
    /// One departure from Table 5.6: the first rotation's noise `ε₁` moves the end point
    /// sideways by `trans · ε₁` instead of turning the whole translation by `ε₁`. Turning it
    /// shortens the expected forward travel by the factor `E[cos ε₁] = exp(-σ²/2)` (0.6 % per
    /// 0.25 m update with Nav2's default alphas), and along a corridor, where the scan cannot
    /// see along-track position, that shortfall accumulates: the estimate trails the robot
    /// (issue 12 measured 0.10–0.28 m behind). The linearised form has the same first-order
    /// covariance and an unbiased mean. The heading still takes both rotation noises.
    pub(crate) fn sample(&self, map_from_base: Pose2, rng: &mut impl Rng) -> Pose2 {
        let e1 = self.sigma_rot1 * rng.sample::<f64, _>(StandardNormal);
        let trans = self.trans - self.sigma_trans * rng.sample::<f64, _>(StandardNormal);
        let rot2 = self.rot2 - self.sigma_rot2 * rng.sample::<f64, _>(StandardNormal);
        let travel = map_from_base.theta + self.rot1;
        let (s, c) = travel.sin_cos();
        let side = self.trans * e1;
        Pose2::new(
            map_from_base.x + trans * c + side * s,
            map_from_base.y + trans * s - side * c,
            wrap_angle(travel - e1 + rot2),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn noiseless_motion_reproduces_the_odometry_delta_in_the_particle_frame() {
        let prev = Pose2::new(1.0, 1.0, 0.5);
        let now = prev * Pose2::new(0.3, 0.1, 0.2);
        let m = OdomMotion::new(prev, now, [0.0; 4]);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let start = Pose2::new(-4.0, 2.0, -1.0);
        let got = m.sample(start, &mut rng);
        let want = start * Pose2::new(0.3, 0.1, 0.2);
        assert!((got.x - want.x).abs() < 1e-12 && (got.y - want.y).abs() < 1e-12);
        assert!(wrap_angle(got.theta - want.theta).abs() < 1e-12);
    }

    #[test]
    fn reversing_gets_translation_noise_not_half_turn_noise() {
        let prev = Pose2::IDENTITY;
        let now = Pose2::new(-0.3, 0.0, 0.0);
        let m = OdomMotion::new(prev, now, [0.2; 4]);
        // rot1 = π, but its noise is measured from the nearest of 0 and π.
        assert!(m.sigma_rot1 < 0.2, "sigma_rot1 {}", m.sigma_rot1);
    }

    #[test]
    fn sampled_forward_travel_is_unbiased() {
        // Straight 0.25 m steps with Nav2's default alphas: the mean end point must be the
        // odometry's, not `exp(-σ²/2)` short of it (Table 5.6 as written falls 1.5 mm short
        // per step, 0.6 %).
        let m = OdomMotion::new(Pose2::IDENTITY, Pose2::new(0.25, 0.0, 0.0), [0.2; 4]);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let n = 200_000;
        let (mut sx, mut sy) = (0.0, 0.0);
        for _ in 0..n {
            let p = m.sample(Pose2::IDENTITY, &mut rng);
            sx += p.x;
            sy += p.y;
        }
        let (mx, my) = (sx / n as f64, sy / n as f64);
        // σ_trans = 0.112 m, so the mean's standard error is 0.25 mm.
        assert!((mx - 0.25).abs() < 0.0008, "mean forward travel {mx}");
        assert!(my.abs() < 0.0008, "mean sideways travel {my}");
    }

    #[test]
    fn motion_noise_grows_with_distance() {
        let a = OdomMotion::new(Pose2::IDENTITY, Pose2::new(0.25, 0.0, 0.0), [0.2; 4]);
        let b = OdomMotion::new(Pose2::IDENTITY, Pose2::new(1.0, 0.0, 0.0), [0.2; 4]);
        assert!(b.sigma_trans > a.sigma_trans && b.sigma_rot1 > a.sigma_rot1);
    }
}
