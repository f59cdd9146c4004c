//! A pose with its heading's sine and cosine computed once, for transforming many points by
//! the same pose. [`Frame::apply`] and [`Frame::rotate`] repeat [`Pose2::transform_point`]'s
//! and [`Pose2::rotate_vector`]'s expressions term for term, so they give the same bits; they
//! only skip the `sin_cos` that those compute on every call.

use tagalong_core::{Point2, Pose2};

/// `parent_from_child` with `sin θ`, `cos θ` precomputed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Frame {
    x: f64,
    y: f64,
    s: f64,
    c: f64,
}

impl Frame {
    pub(crate) fn of(p: Pose2) -> Self {
        let (s, c) = p.theta.sin_cos();
        Self {
            x: p.x,
            y: p.y,
            s,
            c,
        }
    }

    /// `sin θ`, `cos θ`.
    pub(crate) fn sin_cos(&self) -> (f64, f64) {
        (self.s, self.c)
    }

    /// The point `p` (child frame) in the parent frame: `pose * p`, bit for bit.
    #[inline]
    pub(crate) fn apply(&self, p: Point2) -> Point2 {
        Point2::new(
            self.x + self.c * p.x - self.s * p.y,
            self.y + self.s * p.x + self.c * p.y,
        )
    }

    /// The vector `v` rotated into the parent frame: `pose.rotate_vector(v)`, bit for bit.
    #[inline]
    pub(crate) fn rotate(&self, v: Point2) -> Point2 {
        Point2::new(self.c * v.x - self.s * v.y, self.s * v.x + self.c * v.y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn frame_transforms_equal_the_pose_transforms_bit_for_bit() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
        for _ in 0..20_000 {
            let pose = Pose2::new(
                rng.gen_range(-100.0..100.0),
                rng.gen_range(-100.0..100.0),
                rng.gen_range(-7.0..7.0),
            );
            let p = Point2::new(rng.gen_range(-30.0..30.0), rng.gen_range(-30.0..30.0));
            let f = Frame::of(pose);
            let (a, b) = (f.apply(p), pose * p);
            assert_eq!(
                (a.x.to_bits(), a.y.to_bits()),
                (b.x.to_bits(), b.y.to_bits())
            );
            let (a, b) = (f.rotate(p), pose.rotate_vector(p));
            assert_eq!(
                (a.x.to_bits(), a.y.to_bits()),
                (b.x.to_bits(), b.y.to_bits())
            );
        }
    }
}
