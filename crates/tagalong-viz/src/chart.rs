//! Report charts as SVG: grouped bars with confidence intervals, empirical CDFs, histograms.

use crate::{esc, PALETTE};
use std::fmt::Write;

const W: f64 = 720.0;
const H: f64 = 420.0;
const L: f64 = 70.0; // left margin
const R: f64 = 170.0; // right margin (legend)
const T: f64 = 40.0;
const B: f64 = 60.0;

/// One series of a grouped bar chart: a value per category, with an optional interval.
pub struct BarGroup {
    pub name: String,
    pub values: Vec<f64>,
    pub intervals: Vec<Option<(f64, f64)>>,
}

fn frame(s: &mut String, title: &str, x_label: &str, y_label: &str) {
    let _ = write!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" viewBox="0 0 {W} {H}" font-family="sans-serif" font-size="12"><rect width="100%" height="100%" fill="white"/><text x="{}" y="24" font-size="15" text-anchor="middle">{}</text><text x="{}" y="{}" text-anchor="middle">{}</text><text transform="translate(18 {}) rotate(-90)" text-anchor="middle">{}</text>"#,
        (L + W - R) / 2.0,
        esc(title),
        (L + W - R) / 2.0,
        H - 12.0,
        esc(x_label),
        (T + H - B) / 2.0,
        esc(y_label)
    );
}

fn y_axis(s: &mut String, y_max: f64, ticks: usize, fmt: impl Fn(f64) -> String) {
    for k in 0..=ticks {
        let v = y_max * k as f64 / ticks as f64;
        let y = H - B - (H - T - B) * k as f64 / ticks as f64;
        let _ = write!(
            s,
            r##"<line x1="{L}" x2="{}" y1="{y:.1}" y2="{y:.1}" stroke="#ddd"/><text x="{}" y="{:.1}" text-anchor="end">{}</text>"##,
            W - R,
            L - 6.0,
            y + 4.0,
            fmt(v)
        );
    }
    let _ = write!(
        s,
        r##"<line x1="{L}" x2="{L}" y1="{T}" y2="{}" stroke="#333"/><line x1="{L}" x2="{}" y1="{}" y2="{}" stroke="#333"/>"##,
        H - B,
        W - R,
        H - B,
        H - B
    );
}

fn legend(s: &mut String, names: &[&str]) {
    for (i, n) in names.iter().enumerate() {
        let y = T + 10.0 + 20.0 * i as f64;
        let _ = write!(
            s,
            r#"<rect x="{}" y="{:.1}" width="14" height="14" fill="{}"/><text x="{}" y="{:.1}">{}</text>"#,
            W - R + 16.0,
            y - 11.0,
            PALETTE[i % PALETTE.len()],
            W - R + 36.0,
            y,
            esc(n)
        );
    }
}

/// Grouped bars: one group per category, one bar per series; values in [0, y_max].
pub fn bar_chart(
    title: &str,
    y_label: &str,
    categories: &[String],
    series: &[BarGroup],
    y_max: f64,
) -> String {
    let mut s = String::new();
    frame(&mut s, title, "", y_label);
    y_axis(&mut s, y_max, 5, |v| format!("{v:.2}"));
    let n_cat = categories.len().max(1) as f64;
    let group_w = (W - R - L) / n_cat;
    let bar_w = group_w * 0.8 / series.len().max(1) as f64;
    let y_of = |v: f64| H - B - (H - T - B) * (v / y_max).clamp(0.0, 1.0);
    for (c, cat) in categories.iter().enumerate() {
        let x0 = L + group_w * c as f64 + group_w * 0.1;
        for (k, ser) in series.iter().enumerate() {
            let v = ser.values.get(c).copied().unwrap_or(f64::NAN);
            let x = x0 + bar_w * k as f64;
            if v.is_finite() {
                let _ = write!(
                    s,
                    r#"<rect x="{x:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="{}"><title>{}: {v:.3}</title></rect>"#,
                    y_of(v),
                    bar_w * 0.95,
                    (H - B) - y_of(v),
                    PALETTE[k % PALETTE.len()],
                    esc(&ser.name)
                );
            }
            if let Some(Some((lo, hi))) = ser.intervals.get(c) {
                let xm = x + bar_w * 0.475;
                let _ = write!(
                    s,
                    r##"<line x1="{xm:.1}" x2="{xm:.1}" y1="{:.1}" y2="{:.1}" stroke="#000"/><line x1="{:.1}" x2="{:.1}" y1="{:.1}" y2="{:.1}" stroke="#000"/><line x1="{:.1}" x2="{:.1}" y1="{:.1}" y2="{:.1}" stroke="#000"/>"##,
                    y_of(*lo),
                    y_of(*hi),
                    xm - 3.0,
                    xm + 3.0,
                    y_of(*lo),
                    y_of(*lo),
                    xm - 3.0,
                    xm + 3.0,
                    y_of(*hi),
                    y_of(*hi)
                );
            }
        }
        let _ = write!(
            s,
            r#"<text x="{:.1}" y="{}" text-anchor="middle">{}</text>"#,
            L + group_w * (c as f64 + 0.5),
            H - B + 18.0,
            esc(cat)
        );
    }
    let names: Vec<&str> = series.iter().map(|g| g.name.as_str()).collect();
    legend(&mut s, &names);
    s.push_str("</svg>\n");
    s
}

/// Empirical CDFs of several samples over [0, x_max]. A series' curve ends at the fraction of
/// its `n_total` (e.g. events) that reached a value, so failures show as a curve below 1.
pub fn cdf_chart(
    title: &str,
    x_label: &str,
    series: &[(String, Vec<f64>, usize)],
    x_max: f64,
) -> String {
    let mut s = String::new();
    frame(&mut s, title, x_label, "fraction of events");
    y_axis(&mut s, 1.0, 5, |v| format!("{v:.1}"));
    let x_of = |x: f64| L + (W - R - L) * (x / x_max).clamp(0.0, 1.0);
    let y_of = |f: f64| H - B - (H - T - B) * f.clamp(0.0, 1.0);
    for k in 0..=5 {
        let x = x_max * k as f64 / 5.0;
        let _ = write!(
            s,
            r#"<text x="{:.1}" y="{}" text-anchor="middle">{x:.1}</text>"#,
            x_of(x),
            H - B + 16.0
        );
    }
    for (i, (_, values, n_total)) in series.iter().enumerate() {
        let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
        v.sort_by(|a, b| a.total_cmp(b));
        let n = (*n_total).max(v.len()).max(1) as f64;
        let mut d = format!("{:.1},{:.1}", x_of(0.0), y_of(0.0));
        for (j, x) in v.iter().enumerate() {
            let _ = write!(d, " {:.1},{:.1}", x_of(*x), y_of(j as f64 / n));
            let _ = write!(d, " {:.1},{:.1}", x_of(*x), y_of((j + 1) as f64 / n));
        }
        let _ = write!(d, " {:.1},{:.1}", x_of(x_max), y_of(v.len() as f64 / n));
        let _ = write!(
            s,
            r#"<polyline points="{d}" fill="none" stroke="{}" stroke-width="2"/>"#,
            PALETTE[i % PALETTE.len()]
        );
    }
    let names: Vec<&str> = series.iter().map(|g| g.0.as_str()).collect();
    legend(&mut s, &names);
    s.push_str("</svg>\n");
    s
}

/// A histogram of `values` with `bins` equal bins over [lo, hi].
pub fn histogram(
    title: &str,
    x_label: &str,
    values: &[f64],
    lo: f64,
    hi: f64,
    bins: usize,
) -> String {
    let bins = bins.max(1);
    let mut counts = vec![0usize; bins];
    for &v in values.iter().filter(|v| v.is_finite()) {
        let k = (((v - lo) / (hi - lo)) * bins as f64).floor();
        let k = (k.max(0.0) as usize).min(bins - 1);
        counts[k] += 1;
    }
    let y_max = (*counts.iter().max().unwrap_or(&1)).max(1) as f64 * 1.1;
    let mut s = String::new();
    frame(&mut s, title, x_label, "events");
    y_axis(&mut s, y_max, 5, |v| format!("{v:.0}"));
    let bw = (W - R - L) / bins as f64;
    for (k, &c) in counts.iter().enumerate() {
        let h = (H - T - B) * c as f64 / y_max;
        let _ = write!(
            s,
            r#"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{h:.1}" fill="{}"><title>{c}</title></rect>"#,
            L + bw * k as f64,
            H - B - h,
            bw * 0.95,
            PALETTE[0]
        );
    }
    for k in 0..=bins {
        if bins <= 12 || k % 2 == 0 {
            let _ = write!(
                s,
                r#"<text x="{:.1}" y="{}" text-anchor="middle">{:.1}</text>"#,
                L + bw * k as f64,
                H - B + 16.0,
                lo + (hi - lo) * k as f64 / bins as f64
            );
        }
    }
    s.push_str("</svg>\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn charts_are_well_formed_and_carry_their_labels() {
        let cats = vec!["paper-4".to_string(), "paper-6".to_string()];
        let series = vec![BarGroup {
            name: "belief".into(),
            values: vec![0.9, 0.95],
            intervals: vec![Some((0.8, 0.97)), None],
        }];
        let svg = bar_chart("Re-acquisition", "rate", &cats, &series, 1.0);
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        assert!(svg.contains("paper-6") && svg.contains("belief"));
        let cdf = cdf_chart("t", "s", &[("a".into(), vec![1.0, 2.0], 3)], 10.0);
        assert!(cdf.contains("polyline"));
        let h = histogram("d", "s", &[1.0, 1.5, 6.9, f64::NAN], 1.0, 7.0, 6);
        assert_eq!(h.matches("<rect x=").count(), 6);
    }
}
