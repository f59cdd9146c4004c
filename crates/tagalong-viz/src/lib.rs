//! # tagalong-viz
//!
//! SVG pictures people would rather look at than read: a run drawn over its map (walls, lanes,
//! robot path, target path, other people, hypotheses) and the report's charts (bars with
//! confidence intervals, CDFs, histograms). Knows nothing of the simulator or the stack: it
//! draws plain polylines and numbers, and returns SVG text (no files, no fonts to install).

pub mod chart;
pub mod scene;

pub use chart::{bar_chart, cdf_chart, histogram, BarGroup};
pub use scene::{Scene, Style};

/// Escape text for inclusion in SVG/XML.
pub(crate) fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A categorical palette (colour-blind friendly, Okabe–Ito).
pub const PALETTE: [&str; 8] = [
    "#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#F0E442", "#000000",
];
