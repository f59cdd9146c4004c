//! Fast wall ray casting shared by the LiDAR and the camera: sphere tracing over a
//! conservative clearance field, finished by an exact Amanatides–Woo traversal, so results equal
//! `OccupancyGrid::raycast` while free space is crossed in a few big steps.

use tagalong_core::{DistanceField, OccupancyGrid, Point2};

/// Below this clearance (cells) sphere tracing hands over to the exact grid traversal.
const HANDOVER_CELLS: f64 = 2.0;

/// A grid plus its clearance field.
#[derive(Debug, Clone)]
pub(crate) struct WallTracer {
    grid: OccupancyGrid,
    /// Per cell, a lower bound (whole cells, saturating at 255) on the distance from any point
    /// of the cell to any occupied cell: the centre-to-centre distance field minus one cell
    /// diagonal, rounded down. One byte per cell keeps the field cache-resident.
    clearance: Vec<u8>,
}

impl WallTracer {
    /// The clearance field from `grid`'s distance field (`grid.distance_field()`, built once
    /// per world); a field that does not [fit](DistanceField::fits) `grid` is not used (the
    /// tracer builds its own).
    pub(crate) fn with_distance_field(grid: &OccupancyGrid, df: &DistanceField) -> Self {
        let own;
        let df = if df.fits(grid) {
            df
        } else {
            own = grid.distance_field();
            &own
        };
        let inv_res = (1.0 / grid.resolution) as f32;
        let diag = std::f32::consts::SQRT_2;
        // `x as u8` saturates (below 0 and NaN give 0, above 255 gives 255) and truncates,
        // which is the floor for x ≥ 0: the same bytes as `x.clamp(0.0, 255.0).floor() as u8`
        // without a call to `floorf` per cell.
        let clearance = df
            .distances
            .iter()
            .map(|&d| (d * inv_res - diag) as u8)
            .collect();
        Self {
            grid: grid.clone(),
            clearance,
        }
    }

    /// Same contract as `OccupancyGrid::line_of_sight`.
    pub(crate) fn line_of_sight(&self, a: Point2, b: Point2) -> bool {
        let d = b - a;
        let len = d.norm();
        if len < 1e-9 {
            return !self.grid.is_occupied(a);
        }
        self.cast(a, d.angle(), len).is_none()
    }

    /// Distance (m) along the map-frame ray to the first occupied cell, if within `max_range`.
    /// Sphere-traces in grid units over the clearance field, then finishes with an exact
    /// Amanatides–Woo traversal (the same cell-boundary semantics as `OccupancyGrid::raycast`).
    pub(crate) fn cast(&self, origin: Point2, angle: f64, max_range: f64) -> Option<f64> {
        match self.grid_point(origin) {
            Some((gx, gy)) => {
                let (dy, dx) = (angle - self.grid.origin.theta).sin_cos();
                self.cast_in_grid(gx, gy, dx, dy, max_range)
            }
            // Outside the grid (rare): let the core enter it.
            None => self.grid.raycast(origin, angle, max_range),
        }
    }

    /// The map point in grid units (cells from the grid's corner), if inside the grid.
    pub(crate) fn grid_point(&self, p: Point2) -> Option<(f64, f64)> {
        let g = &self.grid;
        let local = g.origin.inverse() * p;
        let (gx, gy) = (local.x / g.resolution, local.y / g.resolution);
        (gx >= 0.0 && gy >= 0.0 && gx < g.width as f64 && gy < g.height as f64).then_some((gx, gy))
    }

    /// Map-frame angle (rad) expressed in the grid frame.
    pub(crate) fn grid_angle(&self, map_angle: f64) -> f64 {
        map_angle - self.grid.origin.theta
    }

    /// [`Self::cast`] from grid point (gx, gy) inside the grid along the grid-frame unit
    /// direction (dx, dy); metres.
    pub(crate) fn cast_in_grid(
        &self,
        gx: f64,
        gy: f64,
        dx: f64,
        dy: f64,
        max_range: f64,
    ) -> Option<f64> {
        let g = &self.grid;
        let res = g.resolution;
        let (w, h) = (g.width as f64, g.height as f64);
        let max_t = max_range / res;
        let mut t = 0.0;
        loop {
            if t > max_t {
                return None;
            }
            let (px, py) = (gx + dx * t, gy + dy * t);
            // A ray that left the (convex) grid never comes back.
            if !(px >= 0.0 && py >= 0.0 && px < w && py < h) {
                return None;
            }
            let c = self.clearance[py as usize * g.width + px as usize] as f64;
            if c > HANDOVER_CELLS {
                t += c;
            } else {
                // Close to a wall: finish with the core's exact traversal.
                return g
                    .traverse_cells(px, py, Point2::new(dx, dy), 0.0, max_t - t)
                    .map(|r| (t + r) * res);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_saturating_cast_equals_clamp_then_floor() {
        // Every float bit pattern of a coarse sweep, plus the edges.
        let mut xs: Vec<f32> = (0..=u32::MAX / 65_521)
            .map(|i| f32::from_bits(i * 65_521))
            .collect();
        xs.extend([
            0.0,
            -0.0,
            0.999_999,
            1.0,
            254.999_98,
            255.0,
            255.5,
            256.0,
            -1e-30,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
        ]);
        for x in xs {
            assert_eq!(x as u8, x.clamp(0.0, 255.0).floor() as u8, "{x:e}");
        }
    }
}
