//! Static-map queries the dynamics need every step: a smooth wall distance with its gradient
//! (for the social force's wall term) and an exact footprint clearance (for collisions).

use std::sync::Arc;
use tagalong_core::{CellIndex, DistanceField, OccupancyGrid, OccupancyState, Point2, Pose2};

/// Bilinear wall-distance field over the grid's Euclidean distance transform (built once per
/// world and shared: the simulator, its sensors and the truth follower read the same one).
#[derive(Debug, Clone)]
pub(crate) struct WallField {
    df: Arc<DistanceField>,
    grid_from_map: Pose2,
}

/// Distances beyond this are clamped (a grid without walls holds `inf`), m.
const FAR_M: f64 = 1.0e3;

impl WallField {
    /// The field of `grid`: `df` when it [fits](DistanceField::fits) `grid`, else a new one.
    pub(crate) fn new(grid: &OccupancyGrid, df: Arc<DistanceField>) -> Self {
        let df = if df.fits(grid) {
            df
        } else {
            Arc::new(grid.distance_field())
        };
        Self {
            df,
            grid_from_map: grid.origin.inverse(),
        }
    }

    /// The distance field underneath (to hand the sensors the same one).
    pub(crate) fn distance_field(&self) -> &Arc<DistanceField> {
        &self.df
    }

    fn cell_distance(&self, ix: isize, iy: isize) -> f64 {
        let ix = ix.clamp(0, self.df.width as isize - 1) as usize;
        let iy = iy.clamp(0, self.df.height as isize - 1) as usize;
        let d = self.df.distances[iy * self.df.width + ix] as f64;
        d.min(FAR_M)
    }

    /// Approximate distance (m) from `p` to the nearest occupied cell's surface: the
    /// bilinearly interpolated centre-to-centre distance less half a cell. Off the grid or
    /// non-finite input gives 0 (treated as touching a wall).
    pub(crate) fn distance(&self, p: Point2) -> f64 {
        if self.df.width == 0 || self.df.height == 0 {
            return FAR_M;
        }
        let q = self.grid_from_map * p;
        let res = self.df.resolution;
        let fx = q.x / res - 0.5;
        let fy = q.y / res - 0.5;
        if !(fx.is_finite() && fy.is_finite())
            || fx < -0.5
            || fy < -0.5
            || fx > self.df.width as f64 - 0.5
            || fy > self.df.height as f64 - 0.5
        {
            return 0.0;
        }
        let (x0, y0) = (fx.floor(), fy.floor());
        let (tx, ty) = (fx - x0, fy - y0);
        let (ix, iy) = (x0 as isize, y0 as isize);
        let d00 = self.cell_distance(ix, iy);
        let d10 = self.cell_distance(ix + 1, iy);
        let d01 = self.cell_distance(ix, iy + 1);
        let d11 = self.cell_distance(ix + 1, iy + 1);
        let d = (d00 * (1.0 - tx) + d10 * tx) * (1.0 - ty) + (d01 * (1.0 - tx) + d11 * tx) * ty;
        d - 0.5 * res
    }

    /// Unit vector pointing away from the nearest walls (central differences of
    /// [`Self::distance`]), or zero where the field is flat.
    pub(crate) fn away_from_walls(&self, p: Point2) -> Point2 {
        let h = self.df.resolution;
        let gx = self.distance(p + Point2::new(h, 0.0)) - self.distance(p - Point2::new(h, 0.0));
        let gy = self.distance(p + Point2::new(0.0, h)) - self.distance(p - Point2::new(0.0, h));
        Point2::new(gx, gy).normalized().unwrap_or(Point2::ZERO)
    }
}

/// Exact distance (m) from `p` to the nearest non-free cell square (occupied or unknown; off
/// the grid counts as a wall), searched up to `search_m`; returns `search_m` when nothing is
/// that close and 0 when `p` is itself in a non-free cell or not finite.
pub(crate) fn wall_clearance(grid: &OccupancyGrid, p: Point2, search_m: f64) -> f64 {
    if !p.is_finite() {
        return 0.0;
    }
    let q = grid.origin.inverse() * p;
    let res = grid.resolution;
    let (gx, gy) = (q.x / res, q.y / res);
    let reach = (search_m / res).ceil() as isize + 1;
    let (cx, cy) = (gx.floor() as isize, gy.floor() as isize);
    let mut best2 = search_m * search_m;
    for iy in (cy - reach)..=(cy + reach) {
        // Distance along y to the cell row's nearest edge, in cells.
        let dy = if gy < iy as f64 {
            iy as f64 - gy
        } else if gy > (iy + 1) as f64 {
            gy - (iy + 1) as f64
        } else {
            0.0
        };
        if (dy * res).powi(2) >= best2 {
            continue;
        }
        for ix in (cx - reach)..=(cx + reach) {
            let blocked =
                if ix < 0 || iy < 0 || ix >= grid.width as isize || iy >= grid.height as isize {
                    true
                } else {
                    grid.get(CellIndex {
                        ix: ix as usize,
                        iy: iy as usize,
                    }) != OccupancyState::Free
                };
            if !blocked {
                continue;
            }
            let dx = if gx < ix as f64 {
                ix as f64 - gx
            } else if gx > (ix + 1) as f64 {
                gx - (ix + 1) as f64
            } else {
                0.0
            };
            let d2 = (dx * dx + dy * dy) * res * res;
            if d2 < best2 {
                best2 = d2;
            }
        }
    }
    best2.sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn box_grid() -> OccupancyGrid {
        // 4 m × 2 m free room with 0.25 m walls all round.
        let mut g = OccupancyGrid::new(
            90,
            50,
            0.05,
            Pose2::new(-0.25, -0.25, 0.0),
            OccupancyState::Occupied,
        );
        for iy in 5..45 {
            for ix in 5..85 {
                g.set(CellIndex { ix, iy }, OccupancyState::Free);
            }
        }
        g
    }

    #[test]
    fn clearance_is_exact_to_the_cell_edge() {
        let g = box_grid();
        let c = wall_clearance(&g, Point2::new(1.0, 0.6), 2.0);
        assert!((c - 0.6).abs() < 1e-9, "{c}");
        assert_eq!(wall_clearance(&g, Point2::new(-0.1, 0.6), 2.0), 0.0);
    }

    #[test]
    fn field_distance_and_gradient_point_away_from_walls() {
        let g = box_grid();
        let f = WallField::new(&g, Arc::new(g.distance_field()));
        let d = f.distance(Point2::new(2.0, 0.3));
        assert!((d - 0.3).abs() < 0.05, "{d}");
        let n = f.away_from_walls(Point2::new(2.0, 0.3));
        assert!(n.y > 0.9, "{n:?}");
    }
}
