//! The likelihood-field laser model (Thrun et al., *Probabilistic Robotics*, Table 6.3) as
//! Nav2 AMCL evaluates it (`LikelihoodFieldModel`): each beam end point is looked up in a
//! precomputed field of distances to the nearest obstacle, clamped at
//! `laser_likelihood_max_dist`; the beam's probability is
//! `pz = z_hit · exp(-d² / 2σ_hit²) + z_rand / max_range`, and a particle's likelihood is
//! Nav2's `p = 1 + Σ pz³` over the used beams (an ad-hoc product replacement that keeps a few
//! unexplained beams — people in front of the LiDAR — from zeroing a good particle).

use tagalong_core::{wrap_angle, CellIndex, OccupancyGrid, OccupancyState, Point2, Pose2};

/// The grid with only the occupied cells that touch a non-occupied cell (8-neighbourhood)
/// kept occupied; the interior of solid regions becomes unknown.
pub(crate) fn obstacle_surface(grid: &OccupancyGrid) -> OccupancyGrid {
    let mut out = grid.clone();
    let (w, h) = (grid.width, grid.height);
    for iy in 0..h {
        for ix in 0..w {
            if grid.get(CellIndex { ix, iy }) != OccupancyState::Occupied {
                continue;
            }
            let mut interior = true;
            'n: for dy in -1i64..=1 {
                for dx in -1i64..=1 {
                    let (nx, ny) = (ix as i64 + dx, iy as i64 + dy);
                    if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                        continue;
                    }
                    let c = CellIndex {
                        ix: nx as usize,
                        iy: ny as usize,
                    };
                    if grid.get(c) != OccupancyState::Occupied {
                        interior = false;
                        break 'n;
                    }
                }
            }
            if interior {
                out.set(CellIndex { ix, iy }, OccupancyState::Unknown);
            }
        }
    }
    out
}

/// `exp(-d² / 2σ²)` per grid cell, with `d` the distance to the nearest occupied cell
/// clamped at `max_dist`. Built once per map in [`super::Amcl::new`].
#[derive(Debug, Clone)]
pub(crate) struct LikelihoodField {
    /// Grid-corner frame from the map frame, scaled lookups use cells = metres / resolution.
    grid_from_map: Pose2,
    /// `grid_from_map.theta.sin_cos()`.
    grid_sin_cos: (f64, f64),
    inv_resolution: f64,
    width: usize,
    height: usize,
    gauss: Vec<f32>,
    /// The value for end points outside the grid: as far as `max_dist` from everything.
    gauss_outside: f32,
    /// `pz³` per cell for the `(z_hit, z_rand_term)` in `pz3_for`, the hot path's table.
    pz3: Vec<f32>,
    pz3_outside: f32,
    pz3_for: (f64, f64),
}

impl LikelihoodField {
    pub(crate) fn new(grid: &OccupancyGrid, sigma_hit: f64, max_dist: f64) -> Self {
        // Distances to the *surface* of obstacles: an end point deep inside a solid region
        // (a building map drawn with everything outside the corridors occupied) must not fit
        // as well as one on a wall, or particles drift into the walls.
        let df = obstacle_surface(grid).distance_field();
        let two_s2 = 2.0 * sigma_hit * sigma_hit;
        let g = |d: f64| (-(d * d) / two_s2).exp() as f32;
        let max_dist = max_dist.max(0.0);
        let gauss = df
            .distances
            .iter()
            .map(|&d| g((d as f64).min(max_dist)))
            .collect();
        Self {
            grid_from_map: grid.origin.inverse(),
            grid_sin_cos: grid.origin.inverse().theta.sin_cos(),
            inv_resolution: 1.0 / grid.resolution,
            width: grid.width,
            height: grid.height,
            gauss,
            gauss_outside: g(max_dist),
            pz3: Vec::new(),
            pz3_outside: 0.0,
            pz3_for: (f64::NAN, f64::NAN),
        }
    }

    /// Build the `pz³` table for these model weights, unless it is already built (the
    /// weights only change when the scan's `range_max` does).
    pub(crate) fn prepare(&mut self, z_hit: f64, z_rand_term: f64) {
        if self.pz3_for == (z_hit, z_rand_term) {
            return;
        }
        let cube = |g: f32| {
            let pz = z_hit * g as f64 + z_rand_term;
            (pz * pz * pz) as f32
        };
        self.pz3.clear();
        self.pz3.extend(self.gauss.iter().map(|&g| cube(g)));
        self.pz3_outside = cube(self.gauss_outside);
        self.pz3_for = (z_hit, z_rand_term);
    }

    /// Each beam's `pz` at `map_from_base`, into `out` (cleared first).
    pub(crate) fn beam_probabilities(
        &self,
        map_from_base: Pose2,
        ends_in_base: &[Point2],
        z_hit: f64,
        z_rand_term: f64,
        out: &mut Vec<f64>,
    ) {
        out.clear();
        out.extend(ends_in_base.iter().map(|&e| {
            let g = self.gauss_at(map_from_base * e);
            z_hit * g as f64 + z_rand_term
        }));
    }

    fn gauss_at(&self, p_in_map: Point2) -> f32 {
        let q = self.grid_from_map * p_in_map;
        let (gx, gy) = (q.x * self.inv_resolution, q.y * self.inv_resolution);
        if gx >= 0.0 && gy >= 0.0 && gx < self.width as f64 && gy < self.height as f64 {
            self.gauss[gy as usize * self.width + gx as usize]
        } else {
            self.gauss_outside
        }
    }

    /// Nav2's particle likelihood `1 + Σ pz³` for beam end points `ends_in_base` (m, base
    /// frame) seen from `map_from_base`, with the table of the last [`Self::prepare`].
    /// Four partial sums break the addition's dependency chain; the order is fixed, so the
    /// result is still bit-for-bit reproducible.
    #[inline]
    pub(crate) fn particle_likelihood(&self, map_from_base: Pose2, ends_in_base: &[Point2]) -> f64 {
        debug_assert!(self.pz3.len() == self.gauss.len(), "prepare() not called");
        // `grid_from_map * map_from_base`, term for term, with the grid's sine and cosine
        // computed once per map rather than once per particle.
        let (gs, gc) = self.grid_sin_cos;
        let g = self.grid_from_map;
        let grid_from_base = Pose2::new(
            g.x + gc * map_from_base.x - gs * map_from_base.y,
            g.y + gs * map_from_base.x + gc * map_from_base.y,
            wrap_angle(g.theta + map_from_base.theta),
        );
        let k = self.inv_resolution;
        let (s, c) = grid_from_base.theta.sin_cos();
        let (s, c, tx, ty) = (s * k, c * k, grid_from_base.x * k, grid_from_base.y * k);
        let (w, h) = (self.width as f64, self.height as f64);
        let (width, pz3, outside) = (self.width, &self.pz3[..], self.pz3_outside);
        let lookup = |e: &Point2| {
            let gx = tx + c * e.x - s * e.y;
            let gy = ty + s * e.x + c * e.y;
            // Both in [0, dimension) here, and a grid side is far below 2³¹ cells, so the
            // `i32` casts truncate exactly like the `usize` ones (and need no range code).
            if (gx >= 0.0) & (gy >= 0.0) & (gx < w) & (gy < h) {
                let i = gy as i32 as usize * width + gx as i32 as usize;
                pz3.get(i).copied().unwrap_or(outside)
            } else {
                outside
            }
        };
        let mut acc = [0f32; 4];
        let chunks = ends_in_base.chunks_exact(4);
        let rest = chunks.remainder();
        for q in chunks {
            for (a, e) in acc.iter_mut().zip(q) {
                *a += lookup(e);
            }
        }
        for (a, e) in acc.iter_mut().zip(rest) {
            *a += lookup(e);
        }
        1.0 + ((acc[0] + acc[1]) + (acc[2] + acc[3])) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tagalong_core::{CellIndex, OccupancyState};

    #[test]
    fn end_point_on_a_wall_scores_higher_than_one_in_free_space() {
        let mut g = OccupancyGrid::new(
            100,
            100,
            0.05,
            Pose2::new(-1.0, -1.0, 0.0),
            OccupancyState::Free,
        );
        for iy in 0..100 {
            g.set(CellIndex { ix: 60, iy }, OccupancyState::Occupied);
        }
        let mut f = LikelihoodField::new(&g, 0.2, 2.0);
        f.prepare(0.5, 0.0);
        let wall_x = g.cell_center(CellIndex { ix: 60, iy: 0 }).x;
        let on_wall = f.particle_likelihood(Pose2::IDENTITY, &[Point2::new(wall_x, 0.0)]);
        let off = f.particle_likelihood(Pose2::IDENTITY, &[Point2::new(wall_x - 0.5, 0.0)]);
        let outside = f.particle_likelihood(Pose2::IDENTITY, &[Point2::new(50.0, 0.0)]);
        assert!((on_wall - (1.0 + 0.125)).abs() < 1e-6, "{on_wall}");
        assert!(on_wall > off && off > outside);
    }
}

#[cfg(test)]
mod surface_tests {
    use super::*;

    #[test]
    fn end_points_deep_inside_solid_regions_fit_worse_than_on_the_wall() {
        // A 4 m wide free band between two 3 m thick solid blocks.
        let mut g = OccupancyGrid::new(100, 200, 0.05, Pose2::IDENTITY, OccupancyState::Occupied);
        for iy in 60..140 {
            for ix in 0..100 {
                g.set(CellIndex { ix, iy }, OccupancyState::Free);
            }
        }
        let f = LikelihoodField::new(&g, 0.2, 2.0);
        let on_wall = f.gauss_at(Point2::new(2.5, 2.975));
        let deep = f.gauss_at(Point2::new(2.5, 1.0));
        assert!(on_wall > 0.9, "{on_wall}");
        assert!(deep < 0.01, "{deep}");
    }
}
