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
    kernel: Kernel,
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
            kernel: Kernel::detect(grid.width * grid.height),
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

    /// The lookup frame of [`Self::particle_likelihood`] at `map_from_base`: `(s, c, tx, ty)`,
    /// the sine, cosine and translation of `grid_from_base` in cells, so that a beam end
    /// `e` (m, base frame) falls at `(tx + c·e.x − s·e.y, ty + s·e.x + c·e.y)` cells.
    #[inline]
    fn lookup_frame(&self, map_from_base: Pose2) -> [f64; 4] {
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
        [s * k, c * k, grid_from_base.x * k, grid_from_base.y * k]
    }

    /// Nav2's particle likelihood `1 + Σ pz³` for beam end points `ends` (m, base frame)
    /// seen from `map_from_base`, with the table of the last [`Self::prepare`].
    /// Four partial sums break the addition's dependency chain: beam `j` goes to sum
    /// `j mod 4` of the whole chunks of four, the last `len mod 4` beams to the first sums,
    /// and the sums are added in a fixed order, so the result is bit-for-bit reproducible.
    /// Where the CPU has AVX2 the whole chunks are four beams at once (the same operations
    /// in the same order, so the same bits: test
    /// `the_vector_kernel_sums_as_the_scalar_one_bit_for_bit`).
    #[inline]
    pub(crate) fn particle_likelihood(&self, map_from_base: Pose2, ends: &EndColumns) -> f64 {
        debug_assert!(self.pz3.len() == self.gauss.len(), "prepare() not called");
        let frame = self.lookup_frame(map_from_base);
        let acc = match self.kernel {
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2 => {
                let whole = ends.len() / 4 * 4;
                // SAFETY: `Kernel::Avx2` is only chosen when the CPU reports AVX2 and the
                // grid's cell count fits an `i32` (`Self::new`); `pz3` is one value per cell.
                #[allow(unsafe_code)]
                let mut acc = unsafe {
                    avx2::sum_pz3(
                        frame,
                        [self.width as f64, self.height as f64],
                        self.width as i32,
                        &self.pz3,
                        self.pz3_outside,
                        &ends.xs[..whole],
                        &ends.ys[..whole],
                    )
                };
                self.sum_scalar(frame, &ends.xs[whole..], &ends.ys[whole..], &mut acc);
                acc
            }
            Kernel::Scalar => {
                let mut acc = [0f32; 4];
                self.sum_scalar(frame, &ends.xs, &ends.ys, &mut acc);
                acc
            }
        };
        1.0 + ((acc[0] + acc[1]) + (acc[2] + acc[3])) as f64
    }

    /// Add each beam's `pz³` to `acc[j mod 4]` (the scalar kernel).
    #[inline]
    fn sum_scalar(&self, frame: [f64; 4], xs: &[f64], ys: &[f64], acc: &mut [f32; 4]) {
        let [s, c, tx, ty] = frame;
        let (w, h) = (self.width as f64, self.height as f64);
        let (width, pz3, outside) = (self.width, &self.pz3[..], self.pz3_outside);
        let lookup = |x: f64, y: f64| {
            let gx = tx + c * x - s * y;
            let gy = ty + s * x + c * y;
            // Both in [0, dimension) here, and a grid side is far below 2³¹ cells, so the
            // `i32` casts truncate exactly like the `usize` ones (and need no range code).
            if (gx >= 0.0) & (gy >= 0.0) & (gx < w) & (gy < h) {
                let i = gy as i32 as usize * width + gx as i32 as usize;
                pz3.get(i).copied().unwrap_or(outside)
            } else {
                outside
            }
        };
        for (j, (&x, &y)) in xs.iter().zip(ys).enumerate() {
            acc[j % 4] += lookup(x, y);
        }
    }

    /// Which kernel [`Self::particle_likelihood`] uses (tests compare the two).
    #[cfg(test)]
    pub(crate) fn set_kernel(&mut self, kernel: Kernel) {
        self.kernel = kernel;
    }
}

/// The kernels of [`LikelihoodField::particle_likelihood`]; they give the same bits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Kernel {
    Scalar,
    #[cfg(target_arch = "x86_64")]
    Avx2,
}

impl Kernel {
    /// The fastest kernel this CPU runs for a grid of `cells` cells.
    fn detect(cells: usize) -> Self {
        #[cfg(target_arch = "x86_64")]
        if cells <= i32::MAX as usize && std::arch::is_x86_feature_detected!("avx2") {
            return Kernel::Avx2;
        }
        let _ = cells;
        Kernel::Scalar
    }
}

/// Beam end points (m, base frame) as two columns, the layout the vector kernel loads.
#[derive(Debug, Clone, Default)]
pub(crate) struct EndColumns {
    xs: Vec<f64>,
    ys: Vec<f64>,
}

impl EndColumns {
    /// Refill from `ends`.
    pub(crate) fn assign(&mut self, ends: &[Point2]) {
        self.xs.clear();
        self.ys.clear();
        self.xs.extend(ends.iter().map(|e| e.x));
        self.ys.extend(ends.iter().map(|e| e.y));
    }

    pub(crate) fn len(&self) -> usize {
        self.xs.len()
    }
}

impl From<&[Point2]> for EndColumns {
    fn from(ends: &[Point2]) -> Self {
        let mut c = Self::default();
        c.assign(ends);
        c
    }
}

/// The AVX2 kernel: four beams per step, each lane the scalar kernel's operations in its
/// order (no fused multiply-add), the table read by a masked gather.
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod avx2 {
    use std::arch::x86_64::*;

    /// `[Σ pz³ over beams 4i + j]` for `j` in 0..4, beams `(xs[k], ys[k])`.
    ///
    /// # Safety
    /// The CPU supports AVX2; `xs.len() == ys.len()`, a multiple of 4;
    /// `pz3.len() == width · height` for the grid `size = [width, height]` (cells), and
    /// `width · height ≤ i32::MAX`.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn sum_pz3(
        frame: [f64; 4],
        size: [f64; 2],
        width: i32,
        pz3: &[f32],
        outside: f32,
        xs: &[f64],
        ys: &[f64],
    ) -> [f32; 4] {
        debug_assert!(xs.len() == ys.len() && xs.len().is_multiple_of(4));
        debug_assert!(pz3.len() as f64 == size[0] * size[1]);
        let [s, c, tx, ty] = frame;
        let (vs, vc) = (_mm256_set1_pd(s), _mm256_set1_pd(c));
        let (vtx, vty) = (_mm256_set1_pd(tx), _mm256_set1_pd(ty));
        let (vw, vh) = (_mm256_set1_pd(size[0]), _mm256_set1_pd(size[1]));
        let zero = _mm256_setzero_pd();
        let vwidth = _mm_set1_epi32(width);
        let voutside = _mm_set1_ps(outside);
        // The low halves of the four 64-bit lane masks, as four 32-bit lane masks.
        let low_halves = _mm256_setr_epi32(0, 2, 4, 6, 0, 2, 4, 6);
        let mut acc = _mm_setzero_ps();
        for (x4, y4) in xs.chunks_exact(4).zip(ys.chunks_exact(4)) {
            // SAFETY: each chunk is four f64s.
            let (ex, ey) = unsafe { (_mm256_loadu_pd(x4.as_ptr()), _mm256_loadu_pd(y4.as_ptr())) };
            let gx = _mm256_sub_pd(
                _mm256_add_pd(vtx, _mm256_mul_pd(vc, ex)),
                _mm256_mul_pd(vs, ey),
            );
            let gy = _mm256_add_pd(
                _mm256_add_pd(vty, _mm256_mul_pd(vs, ex)),
                _mm256_mul_pd(vc, ey),
            );
            // Ordered comparisons: a NaN coordinate is outside, as in the scalar kernel.
            let inside = _mm256_and_pd(
                _mm256_and_pd(
                    _mm256_cmp_pd::<_CMP_GE_OQ>(gx, zero),
                    _mm256_cmp_pd::<_CMP_GE_OQ>(gy, zero),
                ),
                _mm256_and_pd(
                    _mm256_cmp_pd::<_CMP_LT_OQ>(gx, vw),
                    _mm256_cmp_pd::<_CMP_LT_OQ>(gy, vh),
                ),
            );
            let mask = _mm256_castsi256_si128(_mm256_permutevar8x32_epi32(
                _mm256_castpd_si256(inside),
                low_halves,
            ));
            // Truncation, as the scalar `as i32`; lanes outside are masked off below (their
            // index may be anything).
            let idx = _mm_add_epi32(
                _mm_mullo_epi32(_mm256_cvttpd_epi32(gy), vwidth),
                _mm256_cvttpd_epi32(gx),
            );
            #[cfg(debug_assertions)]
            {
                let (mut lanes, mut on) = ([0i32; 4], [0i32; 4]);
                // SAFETY: each array holds four i32s.
                unsafe {
                    _mm_storeu_si128(lanes.as_mut_ptr().cast(), idx);
                    _mm_storeu_si128(on.as_mut_ptr().cast(), mask);
                }
                for (&i, &m) in lanes.iter().zip(&on) {
                    debug_assert!(m == 0 || (i >= 0 && (i as usize) < pz3.len()), "lane {i}");
                }
            }
            // SAFETY: a lane inside has 0 ≤ gx < width and 0 ≤ gy < height, so its index
            // is below width · height = pz3.len(); the other lanes are not read.
            let v = unsafe {
                _mm_mask_i32gather_ps::<4>(voutside, pz3.as_ptr(), idx, _mm_castsi128_ps(mask))
            };
            acc = _mm_add_ps(acc, v);
        }
        let mut out = [0f32; 4];
        // SAFETY: `out` holds four f32s.
        unsafe { _mm_storeu_ps(out.as_mut_ptr(), acc) };
        out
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
        let on_wall = f.particle_likelihood(
            Pose2::IDENTITY,
            &EndColumns::from(&[Point2::new(wall_x, 0.0)][..]),
        );
        let off = f.particle_likelihood(
            Pose2::IDENTITY,
            &EndColumns::from(&[Point2::new(wall_x - 0.5, 0.0)][..]),
        );
        let outside = f.particle_likelihood(
            Pose2::IDENTITY,
            &EndColumns::from(&[Point2::new(50.0, 0.0)][..]),
        );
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

    /// The vector kernel (where this CPU has one) gives the scalar kernel's bits for every
    /// pose and beam end: inside, outside, on the grid's edges, NaN and ±∞, and beam counts
    /// with and without a remainder. Fails if a lane's arithmetic is reordered or fused.
    #[test]
    fn the_vector_kernel_sums_as_the_scalar_one_bit_for_bit() {
        use rand::{Rng, SeedableRng};
        let vector = Kernel::detect(1);
        if vector == Kernel::Scalar {
            eprintln!("no vector kernel on this CPU: nothing to compare");
            return;
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(12);
        let mut compared = 0usize;
        for grid_case in 0..6 {
            let (w, h) = (37 + 29 * grid_case, 23 + 41 * (5 - grid_case));
            let origin = Pose2::new(-2.0, -1.5, 0.3 * grid_case as f64 - 0.7);
            let mut g = OccupancyGrid::new(w, h, 0.05, origin, OccupancyState::Free);
            for _ in 0..(w * h / 8) {
                let c = CellIndex {
                    ix: rng.gen_range(0..w),
                    iy: rng.gen_range(0..h),
                };
                g.set(c, OccupancyState::Occupied);
            }
            let mut f = LikelihoodField::new(&g, &g.distance_field(), 0.2, 2.0);
            f.prepare(0.5, 0.01);
            let odd = [
                f64::NAN,
                f64::INFINITY,
                f64::NEG_INFINITY,
                -0.0,
                1e300,
                -1e-300,
            ];
            let (span_x, span_y) = (w as f64 * 0.05 + 4.0, h as f64 * 0.05 + 4.0);
            for _ in 0..400 {
                let n = rng.gen_range(0..70);
                let pose = Pose2::new(
                    rng.gen_range(-3.0..span_x),
                    rng.gen_range(-3.0..span_y),
                    rng.gen_range(-4.0..4.0),
                );
                let base_from_map = pose.inverse();
                let ends: Vec<Point2> = (0..n)
                    .map(|_| {
                        if rng.gen_bool(0.5) {
                            // On a cell corner (edges of the grid included), where the last
                            // bit of the transform decides the cell.
                            let corner = Point2::new(
                                rng.gen_range(0..=w) as f64 * 0.05,
                                rng.gen_range(0..=h) as f64 * 0.05,
                            );
                            return base_from_map * (origin * corner);
                        }
                        let mut v = || {
                            if rng.gen_bool(0.03) {
                                odd[rng.gen_range(0..odd.len())]
                            } else {
                                rng.gen_range(-span_x.max(span_y)..span_x.max(span_y))
                            }
                        };
                        Point2::new(v(), v())
                    })
                    .collect();
                let cols = EndColumns::from(&ends[..]);
                f.set_kernel(Kernel::Scalar);
                let scalar = f.particle_likelihood(pose, &cols);
                f.set_kernel(vector);
                let fast = f.particle_likelihood(pose, &cols);
                assert_eq!(scalar.to_bits(), fast.to_bits(), "{pose:?} {ends:?}");
                compared += 1;
            }
        }
        assert_eq!(compared, 2400);
    }
}
