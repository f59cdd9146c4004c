//! A short history of `odom_from_base`, to place camera frames (stamped at capture, delivered
//! after the detector's latency) at the pose the robot had when the image was taken.

use std::collections::VecDeque;
use tagalong_core::{wrap_angle, Pose2, Stamp};

/// Stamped poses, oldest first, bounded in length.
#[derive(Debug, Clone)]
pub struct PoseHistory {
    poses: VecDeque<(Stamp, Pose2)>,
    capacity: usize,
}

impl PoseHistory {
    pub fn new(capacity: usize) -> Self {
        Self {
            poses: VecDeque::with_capacity(capacity),
            capacity: capacity.max(2),
        }
    }

    /// Append a pose; stamps not after the newest are ignored (time going backwards).
    pub fn push(&mut self, stamp: Stamp, pose: Pose2) {
        if !stamp.is_finite() || !pose.is_finite() {
            return;
        }
        if self
            .poses
            .back()
            .is_some_and(|&(s, _)| stamp.secs() <= s.secs())
        {
            return;
        }
        if self.poses.len() == self.capacity {
            self.poses.pop_front();
        }
        self.poses.push_back((stamp, pose));
    }

    /// Forget the poses stamped at or after `from` (a late message changed them; the caller
    /// pushes their replacements).
    pub fn truncate_from(&mut self, from: Stamp) {
        let keep = self.poses.partition_point(|&(s, _)| s.secs() < from.secs());
        self.poses.truncate(keep);
    }

    /// The pose at `stamp`, interpolated; clamped to the oldest/newest pose outside the span.
    pub fn at(&self, stamp: Stamp) -> Option<Pose2> {
        let (first, last) = (self.poses.front()?, self.poses.back()?);
        if stamp.secs() <= first.0.secs() {
            return Some(first.1);
        }
        if stamp.secs() >= last.0.secs() {
            return Some(last.1);
        }
        let k = self
            .poses
            .partition_point(|&(s, _)| s.secs() <= stamp.secs());
        Some(lerp(self.poses[k - 1], self.poses[k], stamp))
    }

    /// [`at`](Self::at), with `head` (a newer pose than any kept: the filter's at its newest
    /// message) closing the span: a stamp between the newest kept pose and `head` is
    /// interpolated toward `head` instead of clamped to the newest kept one.
    pub fn at_toward(&self, stamp: Stamp, head: (Stamp, Pose2)) -> Option<Pose2> {
        match self.poses.back() {
            Some(&last) if stamp.secs() > last.0.secs() && head.0.secs() > last.0.secs() => {
                Some(if stamp.secs() >= head.0.secs() {
                    head.1
                } else {
                    lerp(last, head, stamp)
                })
            }
            _ => self.at(stamp),
        }
    }
}

/// The pose at `stamp` on the straight blend of `(s0, p0)` and `(s1, p1)`.
fn lerp((s0, p0): (Stamp, Pose2), (s1, p1): (Stamp, Pose2), stamp: Stamp) -> Pose2 {
    let a = (stamp.since(s0) / s1.since(s0)).clamp(0.0, 1.0);
    Pose2::new(
        p0.x + (p1.x - p0.x) * a,
        p0.y + (p1.y - p0.y) * a,
        wrap_angle(p0.theta + wrap_angle(p1.theta - p0.theta) * a),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolates_and_ignores_backwards_time() {
        let mut h = PoseHistory::new(10);
        h.push(Stamp(0.0), Pose2::new(0.0, 0.0, 0.0));
        h.push(Stamp(1.0), Pose2::new(1.0, 0.0, 0.2));
        h.push(Stamp(0.5), Pose2::new(9.0, 9.0, 0.0));
        let p = h.at(Stamp(0.25)).unwrap();
        assert!((p.x - 0.25).abs() < 1e-12 && (p.theta - 0.05).abs() < 1e-12);
        assert_eq!(h.at(Stamp(5.0)).unwrap().x, 1.0);
        h.push(Stamp(2.0), Pose2::new(2.0, 0.0, 0.0));
        h.truncate_from(Stamp(1.0));
        assert_eq!(h.at(Stamp(5.0)).unwrap().x, 0.0);
        h.push(Stamp(1.0), Pose2::new(5.0, 0.0, 0.0));
        assert_eq!(h.at(Stamp(5.0)).unwrap().x, 5.0);
        // Past the newest kept pose, toward a newer head: interpolated, then the head.
        let head = (Stamp(2.0), Pose2::new(7.0, 0.0, 0.0));
        assert_eq!(h.at_toward(Stamp(1.5), head).unwrap().x, 6.0);
        assert_eq!(h.at_toward(Stamp(3.0), head).unwrap().x, 7.0);
        assert_eq!(h.at_toward(Stamp(0.25), head), h.at(Stamp(0.25)));
        // A head no newer than the kept poses changes nothing.
        let old = (Stamp(1.0), Pose2::new(9.0, 0.0, 0.0));
        assert_eq!(h.at_toward(Stamp(1.5), old), h.at(Stamp(1.5)));
    }
}
