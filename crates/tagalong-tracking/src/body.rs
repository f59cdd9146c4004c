//! The centre of a partly seen body: a circle fit whose radius is estimated too, within the
//! range of human bodies, pulled toward the nominal radius where the arc does not tell.
//!
//! With a known radius r₀ ([`body_centre`]) a body of radius r ≠ r₀ seen from one
//! side is placed |r − r₀| too near or too far along the ray: 5 cm for a 0.25 m body fitted
//! as 0.2 m. Here the fit minimises Σ(|pᵢ − c| − ρ)² + w²(ρ − r₀)² over (c, ρ) by
//! Gauss–Newton, with ρ kept in [`r_min`, `r_max`] and w = σ_range / σ_ρ: a wide arc fixes ρ
//! from its curvature, a narrow or short one leaves it near r₀. It starts from the known-radius
//! fit and falls back to it when the joint fit degenerates or wanders (> r_max from it).

use tagalong_core::Point2;

/// Prior weight of the nominal radius: range noise over the spread of body radii
/// (1 cm / 3 cm).
const RADIUS_PRIOR_WEIGHT: f64 = 1.0 / 3.0;

/// Centre and radius of the body whose visible arc is `points` (seen from `sensor`), the
/// radius kept in `[r_min, r_max]` around the nominal `r0`. With `r_max ≤ r_min` this is the
/// known-radius fit at `r0`.
pub fn fit_body(
    points: &[Point2],
    sensor: Point2,
    r0: f64,
    r_min: f64,
    r_max: f64,
) -> (Point2, f64) {
    let start = body_centre(points, sensor, r0);
    let greater = |a: f64, b: f64| a.partial_cmp(&b) == Some(std::cmp::Ordering::Greater);
    if points.len() < 4 || !greater(r_max, r_min) || !greater(r0, 0.0) {
        return (start, r0);
    }
    let (mut c, mut rho) = (start, r0.clamp(r_min, r_max));
    for _ in 0..10 {
        // Unknowns (cx, cy, ρ); rᵢ = |pᵢ − c| − ρ, ∂rᵢ/∂c = −(pᵢ − c)/|pᵢ − c|, ∂rᵢ/∂ρ = −1;
        // prior residual w(ρ − r₀), ∂/∂ρ = w.
        let mut a = [[0.0f64; 3]; 3];
        let mut b = [0.0f64; 3];
        for &p in points {
            let d = p - c;
            let n = d.norm();
            if n < 1e-9 {
                continue;
            }
            let j = [-d.x / n, -d.y / n, -1.0];
            let r = n - rho;
            for (i, ji) in j.iter().enumerate() {
                for (k, jk) in j.iter().enumerate() {
                    a[i][k] += ji * jk;
                }
                b[i] -= ji * r;
            }
        }
        let w = RADIUS_PRIOR_WEIGHT;
        a[2][2] += w * w;
        b[2] -= w * w * (rho - r0);
        let Some(step) = solve3(a, b) else {
            return (start, r0);
        };
        c = c + Point2::new(step[0], step[1]);
        rho = (rho + step[2]).clamp(r_min, r_max);
        if step.iter().map(|s| s * s).sum::<f64>() < 1e-12 {
            break;
        }
    }
    if c.is_finite() && rho.is_finite() && c.distance(start) <= r_max {
        (c, rho)
    } else {
        (start, r0)
    }
}

/// Solve the 3×3 system `a x = b` (Cramer's rule); None when singular.
fn solve3(a: [[f64; 3]; 3], b: [f64; 3]) -> Option<[f64; 3]> {
    let det = |m: [[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(a);
    if !d.is_finite() || d.abs() < 1e-14 {
        return None;
    }
    let mut x = [0.0; 3];
    for (col, xi) in x.iter_mut().enumerate() {
        let mut m = a;
        for row in 0..3 {
            m[row][col] = b[row];
        }
        *xi = det(m) / d;
    }
    Some(x)
}

/// Mean of the points (the origin for none).
pub fn mean(points: &[Point2]) -> Point2 {
    let s = points.iter().fold(Point2::ZERO, |a, &p| a + p);
    s * (1.0 / points.len().max(1) as f64)
}

/// Mean of the points pushed back by `radius` along their rays from `sensor`.
pub fn pushed_back_mean(points: &[Point2], sensor: Point2, radius: f64) -> Point2 {
    let pushed: Vec<Point2> = points
        .iter()
        .map(|&p| p + (p - sensor).normalized().unwrap_or(Point2::ZERO) * radius)
        .collect();
    mean(&pushed)
}

/// Body centre: known-radius circle fit (Gauss–Newton on Σ(|pᵢ − c| − r)²) started from the
/// pushed-back mean; falls back to the pushed-back mean if the fit wanders off (> r) or
/// degenerates.
pub fn body_centre(points: &[Point2], sensor: Point2, radius: f64) -> Point2 {
    let start = pushed_back_mean(points, sensor, radius);
    if points.len() < 3 || radius <= 0.0 {
        return start;
    }
    let mut c = start;
    for _ in 0..8 {
        // Normal equations JᵀJ δ = −Jᵀ r with rᵢ = |pᵢ − c| − R, ∂rᵢ/∂c = −(pᵢ − c)/|pᵢ − c|.
        let (mut a11, mut a12, mut a22, mut b1, mut b2) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for &p in points {
            let d = p - c;
            let n = d.norm();
            if n < 1e-9 {
                continue;
            }
            let j = d * (-1.0 / n);
            let r = n - radius;
            a11 += j.x * j.x;
            a12 += j.x * j.y;
            a22 += j.y * j.y;
            b1 -= j.x * r;
            b2 -= j.y * r;
        }
        let det = a11 * a22 - a12 * a12;
        if det.abs() < 1e-12 {
            break;
        }
        let step = Point2::new((a22 * b1 - a12 * b2) / det, (a11 * b2 - a12 * b1) / det);
        c = c + step;
        if step.norm() < 1e-6 {
            break;
        }
    }
    if c.is_finite() && c.distance(start) <= radius {
        c
    } else {
        start
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arc(c: Point2, r: f64, sensor: Point2, half_angle: f64, n: usize) -> Vec<Point2> {
        // Points on the side of the circle facing the sensor.
        let facing = (sensor - c).angle();
        (0..n)
            .map(|i| {
                let a = facing - half_angle + 2.0 * half_angle * i as f64 / (n - 1) as f64;
                c + Point2::from_angle(a) * r
            })
            .collect()
    }

    #[test]
    fn a_wide_arc_of_a_larger_body_is_placed_at_its_centre() {
        let c = Point2::new(3.0, 1.0);
        let pts = arc(c, 0.25, Point2::ZERO, 1.2, 20);
        let known = body_centre(&pts, Point2::ZERO, 0.2);
        let (fit, rho) = fit_body(&pts, Point2::ZERO, 0.2, 0.15, 0.3);
        assert!(
            known.distance(c) > 0.03,
            "set-up: the known radius misplaces it"
        );
        assert!(fit.distance(c) < 0.01, "{fit:?} ρ = {rho}");
        assert!((rho - 0.25).abs() < 0.01);
    }

    #[test]
    fn degenerate_input_falls_back_to_the_known_radius_fit() {
        let p = [Point2::new(1.0, 0.0); 5];
        let (c, rho) = fit_body(&p, Point2::ZERO, 0.2, 0.15, 0.3);
        assert!(c.is_finite());
        assert_eq!(rho, 0.2);
        let (_, rho) = fit_body(&p[..2], Point2::ZERO, 0.2, 0.15, 0.3);
        assert_eq!(rho, 0.2);
    }
}
