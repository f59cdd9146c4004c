//! A top-down picture of a run in the map frame.

use crate::esc;
use std::fmt::Write;
use tagalong_core::{OccupancyGrid, OccupancyState, Point2, TopoMap};

/// Stroke style of a polyline.
#[derive(Debug, Clone)]
pub struct Style {
    pub color: String,
    /// Line width in metres (the picture is drawn in map units).
    pub width_m: f64,
    pub opacity: f64,
    pub dashed: bool,
}

impl Style {
    pub fn new(color: &str, width_m: f64) -> Self {
        Self {
            color: color.into(),
            width_m,
            opacity: 1.0,
            dashed: false,
        }
    }

    pub fn opacity(mut self, o: f64) -> Self {
        self.opacity = o;
        self
    }

    pub fn dashed(mut self) -> Self {
        self.dashed = true;
        self
    }
}

/// An SVG scene over a map's extent. Map y points up; SVG y points down, so the content sits
/// in a group flipped about the x axis.
pub struct Scene {
    min: Point2,
    max: Point2,
    px_per_m: f64,
    body: String,
    legend: Vec<(String, String)>,
    title: String,
}

impl Scene {
    /// A scene covering the grid's extent, `px_per_m` pixels per metre.
    pub fn for_grid(grid: &OccupancyGrid, px_per_m: f64) -> Self {
        let (w, h) = grid.extent();
        let corners = [
            grid.origin * Point2::new(0.0, 0.0),
            grid.origin * Point2::new(w, 0.0),
            grid.origin * Point2::new(0.0, h),
            grid.origin * Point2::new(w, h),
        ];
        let min = Point2::new(
            corners.iter().map(|c| c.x).fold(f64::INFINITY, f64::min),
            corners.iter().map(|c| c.y).fold(f64::INFINITY, f64::min),
        );
        let max = Point2::new(
            corners
                .iter()
                .map(|c| c.x)
                .fold(f64::NEG_INFINITY, f64::max),
            corners
                .iter()
                .map(|c| c.y)
                .fold(f64::NEG_INFINITY, f64::max),
        );
        let mut s = Scene {
            min,
            max,
            px_per_m,
            body: String::new(),
            legend: Vec::new(),
            title: String::new(),
        };
        s.draw_grid(grid);
        s
    }

    /// Show only the region `[min, max]` of the map (a zoomed view).
    pub fn set_view(&mut self, min: Point2, max: Point2) {
        if min.is_finite() && max.is_finite() && max.x > min.x && max.y > min.y {
            self.min = min;
            self.max = max;
        }
    }

    pub fn title(&mut self, t: &str) {
        self.title = t.to_string();
    }

    /// Occupied cells as merged horizontal runs (a few thousand rectangles for a building).
    fn draw_grid(&mut self, grid: &OccupancyGrid) {
        let r = grid.resolution;
        let o = grid.origin;
        let _ = write!(
            self.body,
            r##"<g transform="translate({} {}) rotate({})" fill="#3a3a3a" stroke="none">"##,
            o.x,
            o.y,
            o.theta.to_degrees()
        );
        for iy in 0..grid.height {
            let mut ix = 0;
            while ix < grid.width {
                let row = &grid.cells[iy * grid.width..(iy + 1) * grid.width];
                if row[ix] != OccupancyState::Occupied {
                    ix += 1;
                    continue;
                }
                let start = ix;
                while ix < grid.width && row[ix] == OccupancyState::Occupied {
                    ix += 1;
                }
                let _ = write!(
                    self.body,
                    r#"<rect x="{:.3}" y="{:.3}" width="{:.3}" height="{:.3}"/>"#,
                    start as f64 * r,
                    iy as f64 * r,
                    (ix - start) as f64 * r,
                    r * 1.02
                );
            }
        }
        self.body.push_str("</g>");
    }

    /// The walking lines of every lane, thin, with a small arrow head at the end.
    pub fn draw_lanes(&mut self, topo: &TopoMap, color: &str) {
        for lane in 0..topo.lanes.len() {
            let (a, b) = topo.lane_line(lane);
            self.polyline(&[a, b], &Style::new(color, 0.05).opacity(0.6));
            let d = topo.lane_direction(lane);
            let tip = b - d * 0.3;
            let n = d.perp_left() * 0.15;
            self.polygon(&[b, tip + n, tip - n], color, 0.6);
        }
        for n in &topo.nodes {
            self.circle(n.position, 0.12, color, 0.8);
        }
    }

    pub fn polyline(&mut self, pts: &[Point2], style: &Style) {
        let finite: Vec<&Point2> = pts.iter().filter(|p| p.is_finite()).collect();
        if finite.len() < 2 {
            return;
        }
        let mut d = String::new();
        for (i, p) in finite.iter().enumerate() {
            let _ = write!(d, "{}{:.3},{:.3}", if i == 0 { "" } else { " " }, p.x, p.y);
        }
        let dash = if style.dashed {
            format!(
                r#" stroke-dasharray="{:.3} {:.3}""#,
                style.width_m * 4.0,
                style.width_m * 3.0
            )
        } else {
            String::new()
        };
        let _ = write!(
            self.body,
            r#"<polyline points="{d}" fill="none" stroke="{}" stroke-width="{:.3}" stroke-opacity="{:.2}" stroke-linejoin="round" stroke-linecap="round"{dash}/>"#,
            style.color, style.width_m, style.opacity
        );
    }

    pub fn circle(&mut self, c: Point2, r: f64, fill: &str, opacity: f64) {
        if !c.is_finite() {
            return;
        }
        let _ = write!(
            self.body,
            r#"<circle cx="{:.3}" cy="{:.3}" r="{:.3}" fill="{fill}" fill-opacity="{opacity:.2}"/>"#,
            c.x, c.y, r
        );
    }

    pub fn ring(&mut self, c: Point2, r: f64, stroke: &str, width_m: f64) {
        if !c.is_finite() {
            return;
        }
        let _ = write!(
            self.body,
            r#"<circle cx="{:.3}" cy="{:.3}" r="{:.3}" fill="none" stroke="{stroke}" stroke-width="{width_m:.3}"/>"#,
            c.x, c.y, r
        );
    }

    pub fn polygon(&mut self, pts: &[Point2], fill: &str, opacity: f64) {
        let mut d = String::new();
        for p in pts.iter().filter(|p| p.is_finite()) {
            let _ = write!(d, "{:.3},{:.3} ", p.x, p.y);
        }
        let _ = write!(
            self.body,
            r#"<polygon points="{}" fill="{fill}" fill-opacity="{opacity:.2}"/>"#,
            d.trim_end()
        );
    }

    /// Add a legend entry (drawn in the top-left corner).
    pub fn legend(&mut self, label: &str, color: &str) {
        self.legend.push((label.to_string(), color.to_string()));
    }

    /// Finish the picture.
    pub fn to_svg(&self) -> String {
        let w = (self.max.x - self.min.x) * self.px_per_m;
        let h = (self.max.y - self.min.y) * self.px_per_m;
        let k = self.px_per_m;
        let top = if self.title.is_empty() { 0.0 } else { 28.0 };
        let mut s = String::new();
        let _ = write!(
            s,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{:.0}" height="{:.0}" viewBox="0 0 {:.1} {:.1}" font-family="sans-serif">"#,
            w,
            h + top,
            w,
            h + top
        );
        s.push_str(r#"<rect width="100%" height="100%" fill="white"/>"#);
        if !self.title.is_empty() {
            let _ = write!(
                s,
                r#"<text x="8" y="20" font-size="16">{}</text>"#,
                esc(&self.title)
            );
        }
        let _ = write!(
            s,
            r#"<g transform="matrix({k} 0 0 {} {} {})">"#,
            -k,
            -k * self.min.x,
            top + k * self.max.y
        );
        s.push_str(&self.body);
        s.push_str("</g>");
        for (i, (label, color)) in self.legend.iter().enumerate() {
            let y = top + 18.0 + 18.0 * i as f64;
            let _ = write!(
                s,
                r#"<rect x="10" y="{:.1}" width="22" height="6" fill="{color}"/><text x="38" y="{:.1}" font-size="13">{}</text>"#,
                y - 6.0,
                y + 1.0,
                esc(label)
            );
        }
        s.push_str("</svg>\n");
        s
    }
}
