//! The likelihood-field laser model (Thrun et al., *Probabilistic Robotics*, Table 6.3) as
//! Nav2 AMCL evaluates it (`LikelihoodFieldModel`): each beam end point is looked up in a
//! precomputed field of distances to the nearest obstacle, clamped at
//! `laser_likelihood_max_dist`; the beam's probability is
//! `pz = z_hit · exp(-d² / 2σ_hit²) + z_rand / max_range`, and a particle's likelihood is
//! Nav2's `p = 1 + Σ pz³` over the used beams (an ad-hoc product replacement that keeps a few
//! unexplained beams — people in front of the LiDAR — from zeroing a good particle).

use tagalong_core::{wrap_angle, DistanceField, OccupancyGrid, OccupancyState, Point2, Pose2};

/// Per cell, whether it is *interior*: occupied with every 8-neighbour inside the grid
/// occupied. The other occupied cells are the obstacles' surface.
pub(crate) fn interior_cells(grid: &OccupancyGrid) -> Vec<bool> {
    let (w, h) = (grid.width, grid.height);
    let occupied: Vec<bool> = grid
        .cells
        .iter()
        .map(|&c| c == OccupancyState::Occupied)
        .collect();
    // A cell and its left and right neighbours (those in the grid) all occupied; then the
    // same of the rows above and below.
    let mut row3 = vec![false; w * h];
    for (occ, out) in occupied.chunks(w.max(1)).zip(row3.chunks_mut(w.max(1))) {
        for ix in 0..occ.len() {
            out[ix] = occ[ix] && (ix == 0 || occ[ix - 1]) && (ix + 1 == occ.len() || occ[ix + 1]);
        }
    }
    let mut interior = vec![false; w * h];
    for iy in 0..h {
        for ix in 0..w {
            let i = iy * w + ix;
            interior[i] = row3[i] && (iy == 0 || row3[i - w]) && (iy + 1 == h || row3[i + w]);
        }
    }
    interior
}

/// The grid with only the occupied cells that touch a non-occupied cell (8-neighbourhood)
/// kept occupied; the interior of solid regions becomes unknown. (The reference that
/// [`LikelihoodField::new`]'s decomposition is tested against.)
#[cfg(test)]
pub(crate) fn obstacle_surface(grid: &OccupancyGrid) -> OccupancyGrid {
    use tagalong_core::CellIndex;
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
    /// The field of `grid`, whose distance field (`grid.distance_field()`) is `to_occupied`.
    pub(crate) fn new(
        grid: &OccupancyGrid,
        to_occupied: &DistanceField,
        sigma_hit: f64,
        max_dist: f64,
    ) -> Self {
        let two_s2 = 2.0 * sigma_hit * sigma_hit;
        let g = |d: f64| (-(d * d) / two_s2).exp() as f32;
        let max_dist = max_dist.max(0.0);
        // Distances to the *surface* of obstacles (occupied cells with a non-occupied
        // 8-neighbour): an end point deep inside a solid region (a building map drawn with
        // everything outside the corridors occupied) must not fit as well as one on a wall,
        // or particles drift into the walls. That field is pieced together without a
        // transform of its own:
        // - on a cell that is not occupied it is `to_occupied`: the nearest occupied cell is
        //   on the surface (were it interior, its neighbour one step towards the cell would
        //   be occupied and nearer);
        // - on the surface it is 0;
        // - on an interior cell the nearest surface cell is nearer than any non-occupied
        //   cell (one step back from that cell towards this one is a surface cell), so it
        //   is the distance to the nearest cell that is not interior: a transform that
        //   only the interior costs, and only up to `max_dist`, where `g` stops changing.
        let interior = interior_cells(grid);
        let mut not_interior = grid.clone();
        for (c, &inside) in not_interior.cells.iter_mut().zip(&interior) {
            *c = if inside {
                OccupancyState::Free
            } else {
                OccupancyState::Occupied
            };
        }
        let to_surface_inside = DistanceField::from_grid_within(&not_interior, max_dist);
        // Most cells sit on a wall (0) or at least `max_dist` from one, and the others take
        // one of the few values a transform yields, `(√k · res) as f32` for `k` squared
        // cells: `g` is evaluated once for each of those and looked up where a cell's
        // distance is that value bit for bit (else computed), so the bits are `g`'s.
        let (g_zero, g_far) = (g(0.0), g(max_dist));
        let res = grid.resolution;
        let k_max = (max_dist / res) * (max_dist / res);
        let k_max = if k_max.is_finite() && k_max < 65_536.0 {
            k_max.ceil() as usize
        } else {
            0
        };
        let table: Vec<(u32, f32)> = (0..=k_max)
            .map(|k| {
                let d = ((k as f64).sqrt() * res) as f32;
                (d.to_bits(), g((d as f64).min(max_dist)))
            })
            .collect();
        let gauss = interior
            .iter()
            .zip(&grid.cells)
            .zip(
                to_occupied
                    .distances
                    .iter()
                    .zip(&to_surface_inside.distances),
            )
            .map(|((&inside, &cell), (&outside, &inside_d))| {
                let d = if inside {
                    inside_d
                } else if cell == OccupancyState::Occupied {
                    0.0
                } else {
                    outside
                };
                let dm = (d as f64).min(max_dist);
                if dm == 0.0 {
                    return g_zero;
                }
                if dm == max_dist {
                    return g_far;
                }
                // The nearest k (saturating cast: NaN gives 0); only an index to try.
                let cells = d as f64 / res;
                match table.get((cells * cells + 0.5) as usize) {
                    Some(&(bits, gk)) if bits == d.to_bits() => gk,
                    _ => g(dm),
                }
            })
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
        let mut f = LikelihoodField::new(&g, &g.distance_field(), 0.2, 2.0);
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
    use tagalong_core::CellIndex;

    /// The gauss table as it was built before the decomposition: one transform of the
    /// obstacle surface.
    fn reference_gauss(grid: &OccupancyGrid, sigma_hit: f64, max_dist: f64) -> Vec<f32> {
        let df = obstacle_surface(grid).distance_field();
        let two_s2 = 2.0 * sigma_hit * sigma_hit;
        let g = |d: f64| (-(d * d) / two_s2).exp() as f32;
        let max_dist = max_dist.max(0.0);
        df.distances
            .iter()
            .map(|&d| g((d as f64).min(max_dist)))
            .collect()
    }

    #[test]
    fn the_pieced_surface_field_equals_the_surface_transform_bit_for_bit() {
        // Solid maps with rooms cut out, open maps with blocks and specks, thin and thick
        // walls, unknown patches; several widths of the Gaussian and clamps.
        use tagalong_core::test_rng::{random_cells, random_rectangles, xorshift_below};
        let mut next = xorshift_below(0xbb67_ae85_84ca_a73bu64);
        for case in 0..160 {
            let w = next(120) as usize + 1;
            let h = next(120) as usize + 1;
            let solid = case % 2 == 0;
            let (base, cut) = if solid {
                (OccupancyState::Occupied, OccupancyState::Free)
            } else {
                (OccupancyState::Free, OccupancyState::Occupied)
            };
            let mut g = OccupancyGrid::new(w, h, 0.05, Pose2::new(-1.0, 2.0, 0.0), base);
            let rooms = next(10);
            let room = |next: &mut dyn FnMut(u64) -> u64| {
                if next(6) == 0 {
                    OccupancyState::Unknown
                } else {
                    cut
                }
            };
            random_rectangles(&mut next, (w, h), rooms, 50, room, |ix, iy, s| {
                g.set(CellIndex { ix, iy }, s)
            });
            let specks = next(20);
            random_cells(&mut next, (w, h), specks, |ix, iy| {
                g.set(CellIndex { ix, iy }, OccupancyState::Occupied)
            });
            let (sigma, max_dist) = [(0.2, 2.0), (0.1, 0.5), (0.3, 0.0), (0.2, 1e9)][case % 4];
            let f = LikelihoodField::new(&g, &g.distance_field(), sigma, max_dist);
            let want = reference_gauss(&g, sigma, max_dist);
            for (i, (a, b)) in f.gauss.iter().zip(&want).enumerate() {
                assert_eq!(a.to_bits(), b.to_bits(), "case {case}: {w}x{h} cell {i}");
            }
        }
    }

    #[test]
    fn end_points_deep_inside_solid_regions_fit_worse_than_on_the_wall() {
        // A 4 m wide free band between two 3 m thick solid blocks.
        let mut g = OccupancyGrid::new(100, 200, 0.05, Pose2::IDENTITY, OccupancyState::Occupied);
        for iy in 60..140 {
            for ix in 0..100 {
                g.set(CellIndex { ix, iy }, OccupancyState::Free);
            }
        }
        let f = LikelihoodField::new(&g, &g.distance_field(), 0.2, 2.0);
        let on_wall = f.gauss_at(Point2::new(2.5, 2.975));
        let deep = f.gauss_at(Point2::new(2.5, 1.0));
        assert!(on_wall > 0.9, "{on_wall}");
        assert!(deep < 0.01, "{deep}");
    }
}
