//! Scan-to-map refinement of a pose estimate: a correlative search over a small window
//! (in the spirit of Olson 2009 and Cartographer's real-time correlative matcher), then a
//! damped Gauss-Newton point-to-map least-squares refinement on the map's distance field
//! (the smooth-field form of point-to-line ICP). The result comes with the covariance the
//! fit supports: `σ² H⁻¹` from the Gauss-Newton Hessian `H = Σ Jᵀ J`, so a featureless
//! corridor reports a large variance along its axis and a junction reports a small one.
//!
//! The matcher knows nothing of particles, odometry or time: a grid, beam end points in the
//! base frame and an initial `map_from_base` go in; a refined pose and covariance come out.

use crate::frame::Frame;
use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use serde::{Deserialize, Serialize};
use tagalong_core::{wrap_angle, DistanceField, OccupancyGrid, OccupancyState, Point2, Pose2};

/// Scan-matching parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ScanMatchConfig {
    /// Refine AMCL's estimate by scan matching and fuse the result. Default true.
    pub enabled: bool,
    /// Most beam end points used, spread evenly over the valid beams. Default 240.
    pub max_points: usize,
    /// Points scored by the correlative search (every k-th of the points), so that its
    /// cost stays a fraction of the AMCL update's. Default 60.
    pub correlative_points: usize,
    /// Half-width of the correlative search window in x and y, m. Default 0.1.
    pub window_xy: f64,
    /// Step of the correlative search in x and y, m. Default 0.05.
    pub step_xy: f64,
    /// Half-width of the correlative search window in heading, rad. Default 0.026 (1.5°).
    pub window_theta: f64,
    /// Step of the correlative search in heading, rad. Default 0.013 (0.75°).
    pub step_theta: f64,
    /// Gauss-Newton iterations at most. Default 10.
    pub iterations: usize,
    /// A point farther than this from the map after the search is an outlier (a person, an
    /// unmapped object) and is left out of the refinement, m. Default 0.25.
    pub max_residual: f64,
    /// Smallest per-point residual standard deviation the covariance assumes, m. Default
    /// 0.03 (map discretisation and range noise).
    pub min_sigma: f64,
    /// Neighbouring beams on one wall do not carry independent errors (the wall's drawing
    /// error is common to them): the covariance is inflated by this many points per
    /// independent measurement. Default 8.
    pub points_per_independent: f64,
    /// Fewest inlier points for a result. Default 20.
    pub min_inliers: usize,
    /// Largest variance reported in a direction the scan does not observe, m² or rad².
    /// Default 100.
    pub max_variance: f64,
    /// Mahalanobis gate (squared, 3 dof) between AMCL's estimate and the refined pose; a
    /// refinement farther than this is rejected as a wrong local minimum. Default 16.3
    /// (χ²₃ at 0.999).
    pub gate_chi2: f64,
    /// Shift AMCL's particles by the fused correction, so that the filter continues from
    /// the refined pose rather than only the output being refined. Default true.
    pub correct_particles: bool,
}

impl Default for ScanMatchConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            max_points: 240,
            correlative_points: 60,
            window_xy: 0.1,
            step_xy: 0.05,
            window_theta: 0.026,
            step_theta: 0.013,
            iterations: 10,
            max_residual: 0.25,
            min_sigma: 0.03,
            points_per_independent: 8.0,
            min_inliers: 20,
            max_variance: 100.0,
            gate_chi2: 16.3,
            correct_particles: true,
        }
    }
}

/// A refined pose with the covariance its fit supports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanMatch {
    pub map_from_base: Pose2,
    /// Covariance of `map_from_base` as `[x, y, θ]`, m² / m·rad / rad².
    pub covariance: [[f64; 3]; 3],
    /// Points that fit the map within `max_residual`.
    pub inliers: usize,
    /// RMS distance of the inliers to the map, m.
    pub rms_m: f64,
}

/// Why no refinement came out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum ScanMatchError {
    #[error("the initial pose is not finite")]
    NonFinitePose,
    #[error("only {inliers} of the scan's points fit the map (need {needed})")]
    TooFewInliers { inliers: usize, needed: usize },
}

/// The map's signed distance field (positive in free space, negative inside obstacles, zero
/// on the obstacles' faces) with bilinear interpolation and its gradient.
#[derive(Debug, Clone)]
pub struct ScanMatcher {
    cfg: ScanMatchConfig,
    grid_from_map: Frame,
    /// The grid's rotation in the map frame, to turn gradients back into the map frame.
    map_from_grid_rotation: Frame,
    inv_resolution: f64,
    width: usize,
    /// `width − 1`, `height − 1` as floats: the last cell centre a bilinear lookup can start
    /// from (converted once, not on every lookup).
    last_x: f64,
    last_y: f64,
    /// Signed distance at each cell centre to the nearest obstacle face, m, clamped to
    /// `±clamp`.
    sdf: Vec<f32>,
    clamp: f64,
    /// Whether the correlative search gives up on a pose that cannot win (always, but in
    /// the test that checks it changes nothing).
    give_up_early: bool,
}

impl ScanMatcher {
    /// Precompute the signed distance field of `grid`. A LiDAR beam ends on the face of an
    /// occupied cell, half a cell short of its centre; the field is zero there. A field that
    /// is unsigned (distance to the nearest occupied centre) has a second zero on the far
    /// face of every wall cell, a spurious minimum one cell behind the true one.
    pub fn new(cfg: ScanMatchConfig, grid: &OccupancyGrid) -> Self {
        Self::with_distance_field(cfg, grid, &grid.distance_field())
    }

    /// [`Self::new`] with `grid`'s distance field already built (`grid.distance_field()`,
    /// shared with the planner's static map). A field that does not
    /// [fit](DistanceField::fits) `grid` is not used; the matcher builds its own.
    pub fn with_distance_field(
        cfg: ScanMatchConfig,
        grid: &OccupancyGrid,
        to_occupied: &DistanceField,
    ) -> Self {
        let own;
        let to_occupied = if to_occupied.fits(grid) {
            to_occupied
        } else {
            own = grid.distance_field();
            &own
        };
        let mut inverted = grid.clone();
        for c in inverted.cells.iter_mut() {
            *c = if *c == OccupancyState::Occupied {
                OccupancyState::Free
            } else {
                OccupancyState::Occupied
            };
        }
        let clamp = 1.0f64.max(2.0 * cfg.max_residual);
        let half = 0.5 * grid.resolution;
        // Inside obstacles only distances up to `clamp + half` survive the clamp below, so
        // the transform stops a cell beyond (farther cells come back infinite and clamp to
        // `-clamp`, as their true distance would): deep inside solid regions it costs little.
        let to_free = DistanceField::from_grid_within(&inverted, clamp + half + grid.resolution);
        let sdf = grid
            .cells
            .iter()
            .enumerate()
            .map(|(i, &c)| {
                let d = if c == OccupancyState::Occupied {
                    -(to_free.distances[i] as f64 - half)
                } else {
                    to_occupied.distances[i] as f64 - half
                };
                d.clamp(-clamp, clamp) as f32
            })
            .collect();
        Self {
            grid_from_map: Frame::of(grid.origin.inverse()),
            map_from_grid_rotation: Frame::of(Pose2::new(0.0, 0.0, grid.origin.theta)),
            inv_resolution: 1.0 / grid.resolution,
            width: grid.width,
            last_x: grid.width as f64 - 1.0,
            last_y: grid.height as f64 - 1.0,
            sdf,
            clamp,
            give_up_early: true,
            cfg,
        }
    }

    pub fn config(&self) -> &ScanMatchConfig {
        &self.cfg
    }

    /// Signed distance (m) from `p` (map frame) to the nearest obstacle face and its
    /// gradient, bilinear between cell centres. Outside the grid: the clamp, no gradient.
    fn distance(&self, p: Point2) -> (f64, Point2) {
        let Some((fx, fy, [d00, d10, d01, d11])) = self.corners(p) else {
            return (self.clamp, Point2::ZERO);
        };
        let d = d00 * (1.0 - fx) * (1.0 - fy)
            + d10 * fx * (1.0 - fy)
            + d01 * (1.0 - fx) * fy
            + d11 * fx * fy;
        let ddx = ((d10 - d00) * (1.0 - fy) + (d11 - d01) * fy) * self.inv_resolution;
        let ddy = ((d01 - d00) * (1.0 - fx) + (d11 - d10) * fx) * self.inv_resolution;
        // The gradient in the map frame (the grid may be rotated).
        let g = self.map_from_grid_rotation.rotate(Point2::new(ddx, ddy));
        (d, g)
    }

    /// The signed distance alone (the correlative search's hot path).
    fn distance_only(&self, p: Point2) -> f64 {
        let Some((fx, fy, [d00, d10, d01, d11])) = self.corners(p) else {
            return self.clamp;
        };
        let top = d01 + (d11 - d01) * fx;
        let bottom = d00 + (d10 - d00) * fx;
        bottom + (top - bottom) * fy
    }

    /// The fractional position within, and the field at the four corners of, the cell
    /// square of centres around `p`; `None` outside the grid.
    #[inline]
    fn corners(&self, p: Point2) -> Option<(f64, f64, [f64; 4])> {
        let q = self.grid_from_map.apply(p);
        let gx = q.x * self.inv_resolution - 0.5;
        let gy = q.y * self.inv_resolution - 0.5;
        if !(gx >= 0.0 && gy >= 0.0 && gx < self.last_x && gy < self.last_y) {
            return None;
        }
        // In [0, side − 1) here: the signed conversion truncates as the unsigned one would,
        // with fewer instructions than a saturating `as usize`.
        let (ix, iy) = (gx as i64 as usize, gy as i64 as usize);
        let i = iy * self.width + ix;
        let at = |k: usize| self.sdf[k] as f64;
        Some((
            gx - ix as f64,
            gy - iy as f64,
            [at(i), at(i + 1), at(i + self.width), at(i + self.width + 1)],
        ))
    }

    /// The correlative score of a pose: Σ exp(-r²/2σ²) over every `stride`-th point,
    /// σ = the search step; −∞ as soon as the points left cannot bring the score times
    /// `prior` (> 0) above `best` (each term is at most 1, so the sum can rise by at most
    /// the number of points left; the bound carries a 2⁻³⁰ relative margin, far above the
    /// rounding of 2²⁰ additions, so a pose given up on could not have beaten `best`).
    /// `best = −∞` never gives up.
    fn correlative_score(
        &self,
        map_from_base: Frame,
        ends_in_base: &[Point2],
        stride: usize,
        prior: f64,
        best: f64,
    ) -> f64 {
        let s2 = 2.0 * self.cfg.step_xy.max(1e-3).powi(2);
        let n = ends_in_base.len().div_ceil(stride);
        let give_up = best.is_finite() && n < 1 << 20;
        let margin = 1.0 + 1.0 / (1u64 << 30) as f64;
        let mut sum = 0.0;
        for (k, &e) in ends_in_base.iter().step_by(stride).enumerate() {
            let r = self.distance_only(map_from_base.apply(e));
            sum += (-(r * r) / s2).exp();
            let left = (n - 1 - k) as f64;
            if give_up && ((sum + left) * margin) * prior <= best {
                return f64::NEG_INFINITY;
            }
        }
        sum
    }

    /// Refine `initial` (map_from_base) against the map with the beam end points
    /// `ends_in_base` (m, base frame): best pose of the correlative window around it, then
    /// damped Gauss-Newton on the inliers' point-to-map distances.
    pub fn refine(
        &self,
        initial: Pose2,
        ends_in_base: &[Point2],
    ) -> Result<ScanMatch, ScanMatchError> {
        if !initial.is_finite() {
            return Err(ScanMatchError::NonFinitePose);
        }
        let cfg = &self.cfg;
        // 1. Correlative search: exhaustive over the window, best score wins. A mild
        //    Gaussian prior on the offset (Cartographer's delta cost weights) makes a
        //    featureless direction keep the initial pose rather than the window's edge.
        let stride = ends_in_base
            .len()
            .div_ceil(cfg.correlative_points.max(1))
            .max(1);
        let whole = self.correlative_score(
            Frame::of(initial),
            ends_in_base,
            stride,
            1.0,
            f64::NEG_INFINITY,
        );
        let mut best = (whole, initial);
        let nxy = steps(cfg.window_xy, cfg.step_xy);
        let nth = steps(cfg.window_theta, cfg.step_theta);
        let prior = |ix: i64, iy: i64, it: i64| {
            let wx = (nxy.max(1) as f64).powi(2);
            let wt = (nth.max(1) as f64).powi(2);
            (-0.1 * (((ix * ix + iy * iy) as f64) / wx + (it * it) as f64 / wt)).exp()
        };
        for it in -nth..=nth {
            for iy in -nxy..=nxy {
                for ix in -nxy..=nxy {
                    if ix == 0 && iy == 0 && it == 0 {
                        continue;
                    }
                    let pose = Pose2::new(
                        initial.x + ix as f64 * cfg.step_xy,
                        initial.y + iy as f64 * cfg.step_xy,
                        wrap_angle(initial.theta + it as f64 * cfg.step_theta),
                    );
                    let w = prior(ix, iy, it);
                    let floor = if self.give_up_early {
                        best.0
                    } else {
                        f64::NEG_INFINITY
                    };
                    // A pose given up on scores −∞ · w = −∞: never above the best.
                    let s =
                        self.correlative_score(Frame::of(pose), ends_in_base, stride, w, floor) * w;
                    if s > best.0 {
                        best = (s, pose);
                    }
                }
            }
        }
        // 2. Levenberg-Marquardt-damped Gauss-Newton on the inliers (Huber-weighted).
        let mut pose = best.1;
        let huber = cfg.min_sigma.max(1e-3);
        let mut h = Matrix3::zeros();
        let mut inliers = 0usize;
        let mut sq = 0.0;
        let mut converged = false;
        for iter in 0..=cfg.iterations {
            h = Matrix3::zeros();
            let mut b = Vector3::zeros();
            inliers = 0;
            sq = 0.0;
            let frame = Frame::of(pose);
            let (s, c) = frame.sin_cos();
            for &e in ends_in_base {
                let (r, g) = self.distance(frame.apply(e));
                if r.abs() > cfg.max_residual {
                    continue;
                }
                // ∂(map point)/∂θ = R'(θ) e.
                let dp_dth = Point2::new(-s * e.x - c * e.y, c * e.x - s * e.y);
                let j = Vector3::new(g.x, g.y, g.x * dp_dth.x + g.y * dp_dth.y);
                let w = if r.abs() <= huber {
                    1.0
                } else {
                    huber / r.abs()
                };
                h += w * j * j.transpose();
                b += w * r * j;
                inliers += 1;
                sq += r * r;
            }
            if inliers < cfg.min_inliers {
                return Err(ScanMatchError::TooFewInliers {
                    inliers,
                    needed: cfg.min_inliers,
                });
            }
            if iter == cfg.iterations || converged {
                break;
            }
            // Damping keeps an unobserved direction (a corridor's axis) where it is.
            let damped =
                h + Matrix3::from_diagonal(&Vector3::new(1e-3, 1e-3, 1e-3)) * inliers as f64;
            let Some(inv) = damped.try_inverse() else {
                break;
            };
            let step = -(inv * b);
            pose = Pose2::new(
                pose.x + step[0],
                pose.y + step[1],
                wrap_angle(pose.theta + step[2]),
            );
            // Converged: one more pass for the Hessian at the final pose.
            converged = step[0].hypot(step[1]) < 1e-4 && step[2].abs() < 1e-4;
        }
        // 3. Covariance σ² H⁻¹, per eigen-direction, capped where H sees nothing.
        let rms = (sq / inliers as f64).sqrt();
        let sigma2 = rms.max(cfg.min_sigma).powi(2) * cfg.points_per_independent.max(1.0);
        let eig = SymmetricEigen::new(h);
        let mut cov = Matrix3::zeros();
        for k in 0..3 {
            let v = eig.eigenvectors.column(k);
            let var = (sigma2 / eig.eigenvalues[k].max(1e-12)).min(cfg.max_variance);
            cov += var * v * v.transpose();
        }
        Ok(ScanMatch {
            map_from_base: pose,
            covariance: to_array(&cov),
            inliers,
            rms_m: rms,
        })
    }
}

fn steps(window: f64, step: f64) -> i64 {
    if window > 0.0 && step > 0.0 && (window / step).is_finite() {
        (window / step).floor().min(20.0) as i64
    } else {
        0
    }
}

pub(crate) fn to_array(m: &Matrix3<f64>) -> [[f64; 3]; 3] {
    [
        [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
        [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
        [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
    ]
}

pub(crate) fn from_array(a: &[[f64; 3]; 3]) -> Matrix3<f64> {
    Matrix3::new(
        a[0][0], a[0][1], a[0][2], a[1][0], a[1][1], a[1][2], a[2][0], a[2][1], a[2][2],
    )
}

/// Fuse two Gaussian pose estimates (covariance-weighted, the Kalman update of `prior` by a
/// direct pose measurement `measured`). Returns `None` if the two disagree beyond
/// `gate_chi2` (squared Mahalanobis distance) or the covariances are degenerate.
pub fn fuse_pose(
    prior: Pose2,
    prior_cov: &[[f64; 3]; 3],
    measured: Pose2,
    measured_cov: &[[f64; 3]; 3],
    gate_chi2: f64,
) -> Option<(Pose2, [[f64; 3]; 3])> {
    let p = from_array(prior_cov);
    let r = from_array(measured_cov);
    if !(p.iter().all(|v| v.is_finite()) && r.iter().all(|v| v.is_finite())) {
        return None;
    }
    let innov = Vector3::new(
        measured.x - prior.x,
        measured.y - prior.y,
        wrap_angle(measured.theta - prior.theta),
    );
    let s_inv = (p + r).try_inverse()?;
    let d2 = (innov.transpose() * s_inv * innov)[(0, 0)];
    if !(d2.is_finite() && d2 <= gate_chi2) {
        return None;
    }
    let k = p * s_inv;
    let x = k * innov;
    let cov = (Matrix3::identity() - k) * p;
    let cov = (cov + cov.transpose()) * 0.5;
    Some((
        Pose2::new(
            prior.x + x[0],
            prior.y + x[1],
            wrap_angle(prior.theta + x[2]),
        ),
        to_array(&cov),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use tagalong_core::CellIndex;

    /// The signed field as it was first built: two full transforms.
    fn reference_sdf(cfg: &ScanMatchConfig, grid: &OccupancyGrid) -> Vec<f32> {
        let to_occupied = grid.distance_field();
        let mut inverted = grid.clone();
        for c in inverted.cells.iter_mut() {
            *c = if *c == OccupancyState::Occupied {
                OccupancyState::Free
            } else {
                OccupancyState::Occupied
            };
        }
        let to_free = inverted.distance_field();
        let clamp = 1.0f64.max(2.0 * cfg.max_residual);
        let half = 0.5 * grid.resolution;
        (0..grid.cells.len())
            .map(|i| {
                let d = if grid.cells[i] == OccupancyState::Occupied {
                    -(to_free.distances[i] as f64 - half)
                } else {
                    to_occupied.distances[i] as f64 - half
                };
                d.clamp(-clamp, clamp) as f32
            })
            .collect()
    }

    #[test]
    fn the_signed_field_equals_the_one_from_two_full_transforms_bit_for_bit() {
        use tagalong_core::test_rng::{random_rectangles, xorshift_below};
        let mut next = xorshift_below(0x3c6e_f372_fe94_f82bu64);
        for case in 0..120 {
            let (w, h) = (next(140) as usize + 1, next(140) as usize + 1);
            let solid = case % 2 == 0;
            let (base, cut) = if solid {
                (OccupancyState::Occupied, OccupancyState::Free)
            } else {
                (OccupancyState::Free, OccupancyState::Occupied)
            };
            let res = [0.05, 0.02, 0.1][case % 3];
            let mut g = OccupancyGrid::new(w, h, res, Pose2::new(0.3, -2.0, 0.0), base);
            let rooms = next(10);
            random_rectangles(
                &mut next,
                (w, h),
                rooms,
                70,
                |_| cut,
                |ix, iy, s| g.set(CellIndex { ix, iy }, s),
            );
            let cfg = ScanMatchConfig {
                max_residual: [0.25, 0.8, 0.1][case % 3],
                ..ScanMatchConfig::default()
            };
            let m = ScanMatcher::new(cfg, &g);
            let want = reference_sdf(&cfg, &g);
            for (i, (a, b)) in m.sdf.iter().zip(&want).enumerate() {
                assert_eq!(a.to_bits(), b.to_bits(), "case {case}: {w}x{h} cell {i}");
            }
        }
    }

    /// A 20 m long, 2 m wide corridor along x with one-cell walls; with `doors`, 1 m wide,
    /// 0.4 m deep recesses in the upper wall every 4 m.
    fn corridor(doors: bool) -> OccupancyGrid {
        let res = 0.05;
        let (w, h) = (440, 80);
        let mut g = OccupancyGrid::new(
            w,
            h,
            res,
            Pose2::new(-1.0, -2.0, 0.0),
            OccupancyState::Unknown,
        );
        for ix in 0..w {
            for iy in 0..h {
                let c = CellIndex { ix, iy };
                let p = g.cell_center(c);
                let inside = p.y > -1.0 && p.y < 1.0 && p.x > -0.9 && p.x < 20.9;
                let recess = doors && p.y >= 1.0 && p.y < 1.4 && (p.x.rem_euclid(4.0)) < 1.0;
                let wall = (p.y > -1.05 && p.y < 1.45) && (p.x > -0.95 && p.x < 20.95);
                let state = if inside || recess {
                    OccupancyState::Free
                } else if wall {
                    OccupancyState::Occupied
                } else {
                    OccupancyState::Unknown
                };
                g.set(c, state);
            }
        }
        g
    }

    /// Beam end points (base frame) of a noise-free 360-beam scan from `map_from_base`.
    fn scan_points(g: &OccupancyGrid, map_from_base: Pose2, max_range: f64) -> Vec<Point2> {
        (0..360)
            .filter_map(|i| {
                let a = -std::f64::consts::PI + i as f64 * std::f64::consts::TAU / 360.0;
                let hit = g.raycast(
                    map_from_base.translation(),
                    map_from_base.theta + a,
                    max_range,
                )?;
                Some(Point2::new(hit * a.cos(), hit * a.sin()))
            })
            .collect()
    }

    #[test]
    fn converges_from_offsets_within_its_window_in_a_corridor_with_doors() {
        let g = corridor(true);
        let m = ScanMatcher::new(ScanMatchConfig::default(), &g);
        let truth = Pose2::new(8.3, 0.1, 0.02);
        // Range 3 m: the ends of the corridor are out of sight; only the doors fix x.
        let pts = scan_points(&g, truth, 3.0);
        for (dx, dy, dth) in [
            (0.12, 0.0, 0.0),
            (-0.12, 0.08, 0.0),
            (0.05, -0.1, 0.025),
            (-0.08, -0.05, -0.025),
        ] {
            let init = Pose2::new(truth.x + dx, truth.y + dy, truth.theta + dth);
            let r = m.refine(init, &pts).expect("refined");
            let e = r.map_from_base.translation().distance(truth.translation());
            assert!(e < 0.015, "offset ({dx},{dy},{dth}): error {e} m");
            assert!(wrap_angle(r.map_from_base.theta - truth.theta).abs() < 0.005);
            assert!(
                r.covariance[0][0] < 0.01,
                "x observed by the doors: {:?}",
                r.covariance
            );
        }
    }

    /// Giving up on poses that cannot win changes no refinement: pose, covariance, inliers
    /// and RMS bit for bit, or the same error, over corridors with and without doors,
    /// offsets inside and beyond the window, clutter (people) among the points and
    /// points off the map. Fails if the bound counts each point left at 0.7 instead of 1.
    #[test]
    fn giving_up_on_poses_that_cannot_win_changes_no_refinement_bit_for_bit() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(21);
        let mut given_up = 0usize;
        for doors in [true, false] {
            let g = corridor(doors);
            let mut m = ScanMatcher::new(ScanMatchConfig::default(), &g);
            for _ in 0..120 {
                let truth = Pose2::new(
                    rng.gen_range(1.0..19.0),
                    rng.gen_range(-0.6..0.6),
                    rng.gen_range(-3.1..3.1),
                );
                let mut pts = scan_points(&g, truth, rng.gen_range(2.0..8.0));
                for _ in 0..rng.gen_range(0..40) {
                    let k = rng.gen_range(0..pts.len().max(1));
                    if let Some(p) = pts.get_mut(k) {
                        *p = *p * rng.gen_range(0.2..1.0);
                    }
                }
                if rng.gen_bool(0.1) {
                    pts.push(Point2::new(500.0, -300.0));
                }
                let init = Pose2::new(
                    truth.x + rng.gen_range(-0.3..0.3),
                    truth.y + rng.gen_range(-0.3..0.3),
                    truth.theta + rng.gen_range(-0.1..0.1),
                );
                m.give_up_early = false;
                let full = m.refine(init, &pts);
                m.give_up_early = true;
                let fast = m.refine(init, &pts);
                match (&full, &fast) {
                    (Ok(a), Ok(b)) => {
                        let bits = |r: &ScanMatch| {
                            let p = r.map_from_base;
                            let mut v = vec![p.x.to_bits(), p.y.to_bits(), p.theta.to_bits()];
                            v.extend(r.covariance.iter().flatten().map(|c| c.to_bits()));
                            v.push(r.rms_m.to_bits());
                            v.push(r.inliers as u64);
                            v
                        };
                        assert_eq!(bits(a), bits(b), "{truth:?} from {init:?}");
                    }
                    _ => assert_eq!(full, fast),
                }
                // How often the bound bites (the search over the window, at the initial pose).
                let stride = pts.len().div_ceil(m.cfg.correlative_points.max(1)).max(1);
                let all =
                    m.correlative_score(Frame::of(init), &pts, stride, 1.0, f64::NEG_INFINITY);
                let off = Pose2::new(init.x + 0.1, init.y - 0.1, init.theta + 0.026);
                given_up += (m.correlative_score(Frame::of(off), &pts, stride, 0.9, all)
                    == f64::NEG_INFINITY) as usize;
            }
        }
        assert!(given_up > 0, "the bound never gave up on a pose");
    }

    #[test]
    fn a_featureless_corridor_reports_a_large_variance_along_its_axis() {
        let g = corridor(false);
        let m = ScanMatcher::new(ScanMatchConfig::default(), &g);
        let truth = Pose2::new(8.0, 0.2, 0.0);
        let pts = scan_points(&g, truth, 3.0);
        let r = m
            .refine(Pose2::new(8.05, 0.25, 0.01), &pts)
            .expect("refined");
        let cov = r.covariance;
        assert!(cov[0][0] > 1.0, "along-axis variance {}", cov[0][0]);
        assert!(cov[1][1] < 1e-3, "cross-axis variance {}", cov[1][1]);
        // Across the corridor and in heading it converges; along it, it stays put.
        assert!((r.map_from_base.y - truth.y).abs() < 0.01);
        assert!(
            (r.map_from_base.x - 8.05).abs() < 0.06,
            "x wandered to {}",
            r.map_from_base.x
        );
    }

    #[test]
    fn too_few_fitting_points_is_a_typed_error() {
        let g = corridor(false);
        let m = ScanMatcher::new(ScanMatchConfig::default(), &g);
        let far = vec![Point2::new(0.0, 0.5); 5];
        assert!(matches!(
            m.refine(Pose2::new(8.0, 0.0, 0.0), &far),
            Err(ScanMatchError::TooFewInliers { .. })
        ));
        assert_eq!(
            m.refine(Pose2::new(f64::NAN, 0.0, 0.0), &far),
            Err(ScanMatchError::NonFinitePose)
        );
    }

    #[test]
    fn fusion_weighs_by_covariance_and_gates_outliers() {
        let prior = Pose2::new(0.0, 0.0, 0.0);
        let p = [[0.04, 0.0, 0.0], [0.0, 0.04, 0.0], [0.0, 0.0, 0.01]];
        // The measurement knows y and θ well, x hardly at all.
        let r = [[100.0, 0.0, 0.0], [0.0, 0.0001, 0.0], [0.0, 0.0, 0.0001]];
        let (f, cov) = fuse_pose(prior, &p, Pose2::new(0.3, 0.1, 0.02), &r, 16.3).unwrap();
        assert!(f.x.abs() < 0.001, "x follows the prior: {}", f.x);
        assert!((f.y - 0.1).abs() < 0.001 && (f.theta - 0.02).abs() < 0.001);
        assert!(cov[1][1] < 0.0002 && (cov[0][0] - 0.04).abs() < 1e-3);
        assert!(fuse_pose(prior, &p, Pose2::new(3.0, 0.0, 0.0), &p, 16.3).is_none());
    }
}
