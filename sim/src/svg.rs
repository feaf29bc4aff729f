//! A small hand-written SVG line-plot writer: axes, ticks, labels, legend, rectangles and
//! markers, in panels on a grid.
//!
//! Written here rather than pulled in as a plotting dependency because the figures need
//! little (lines, a field-of-view rectangle, start/end markers) and a text format that is
//! stable byte for byte, so identical runs give identical files.

use core::fmt::Write as _;

/// Colours for series, in order (a colour-blind-safe palette).
pub const PALETTE: [&str; 8] = [
    "#0072b2", "#d55e00", "#009e73", "#cc79a7", "#e69f00", "#56b4e9", "#000000", "#f0e442",
];

/// One polyline.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Legend text (empty: not in the legend).
    pub label: String,
    /// `(x, y)` points; non-finite ones break the line.
    pub points: Vec<(f64, f64)>,
    /// Stroke colour.
    pub color: String,
    /// Dashed instead of solid.
    pub dashed: bool,
}

impl Series {
    /// A solid line.
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>, color: &str) -> Self {
        Self {
            label: label.into(),
            points,
            color: color.to_string(),
            dashed: false,
        }
    }

    /// The same line dashed.
    pub fn dashed(mut self) -> Self {
        self.dashed = true;
        self
    }
}

/// Marker shapes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shape {
    /// Filled circle.
    Circle,
    /// Open square.
    Square,
    /// Cross.
    Cross,
}

/// A point marker.
#[derive(Clone, Debug, PartialEq)]
pub struct Marker {
    /// Position.
    pub x: f64,
    /// Position.
    pub y: f64,
    /// Shape.
    pub shape: Shape,
    /// Colour.
    pub color: String,
}

/// An axis-aligned rectangle in data coordinates (the field of view).
#[derive(Clone, Debug, PartialEq)]
pub struct Rect {
    /// Left.
    pub x0: f64,
    /// Right.
    pub x1: f64,
    /// Bottom.
    pub y0: f64,
    /// Top.
    pub y1: f64,
    /// Text at the upper-left corner.
    pub label: String,
}

/// One panel.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Plot {
    /// Panel title.
    pub title: String,
    /// Horizontal axis label.
    pub x_label: String,
    /// Vertical axis label.
    pub y_label: String,
    /// Lines.
    pub series: Vec<Series>,
    /// Rectangles.
    pub rects: Vec<Rect>,
    /// Markers.
    pub markers: Vec<Marker>,
    /// Logarithmic vertical axis (non-positive values are dropped).
    pub log_y: bool,
    /// Same data units per pixel on both axes (image plots).
    pub equal_aspect: bool,
    /// Fixed horizontal range.
    pub x_range: Option<(f64, f64)>,
    /// Fixed vertical range.
    pub y_range: Option<(f64, f64)>,
    /// Extra legend lines (for markers and line styles).
    pub notes: Vec<String>,
}

const MARGIN_LEFT: f64 = 72.0;
const MARGIN_RIGHT: f64 = 16.0;
const MARGIN_TOP: f64 = 30.0;
const AXIS_BOTTOM: f64 = 44.0;
const LEGEND_ROW: f64 = 16.0;

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// Number formatting for ticks and coordinates: short, and identical across runs.
fn num(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e5).contains(&a) {
        let s = format!("{v:.0e}");
        return s.replace("e-0", "e-").replace("e0", "e");
    }
    let mut s = format!("{v:.4}");
    while s.contains('.') && (s.ends_with('0') || s.ends_with('.')) {
        s.pop();
    }
    s
}

fn px(v: f64) -> String {
    format!("{v:.2}")
}

/// Tick positions: steps of 1, 2 or 5 times a power of ten, about `target` of them.
pub fn nice_ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite()) || hi <= lo {
        return vec![lo];
    }
    let raw = (hi - lo) / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last)
        .map(|i| {
            let v = i as f64 * step;
            if v.abs() < 1e-12 * step { 0.0 } else { v }
        })
        .collect()
}

fn pad_range(lo: f64, hi: f64, frac: f64) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    if hi - lo <= 1e-300 * lo.abs().max(1.0) || hi <= lo {
        let d = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
        return (lo - d, hi + d);
    }
    let d = (hi - lo) * frac;
    (lo - d, hi + d)
}

impl Plot {
    fn data_ranges(&self) -> ((f64, f64), (f64, f64)) {
        let (mut x0, mut x1, mut y0, mut y1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        let mut take = |x: f64, y: f64| {
            if x.is_finite() && y.is_finite() && (!self.log_y || y > 0.0) {
                x0 = x0.min(x);
                x1 = x1.max(x);
                y0 = y0.min(y);
                y1 = y1.max(y);
            }
        };
        for s in &self.series {
            for &(x, y) in &s.points {
                take(x, y);
            }
        }
        for r in &self.rects {
            take(r.x0, r.y0);
            take(r.x1, r.y1);
        }
        for m in &self.markers {
            take(m.x, m.y);
        }
        let xr = self.x_range.unwrap_or_else(|| pad_range(x0, x1, 0.03));
        let yr = self.y_range.unwrap_or_else(|| {
            if self.log_y {
                let (a, b) = if y0.is_finite() {
                    (y0, y1)
                } else {
                    (1e-3, 1.0)
                };
                let lo = 10f64.powf(a.log10().floor());
                let hi = 10f64.powf(b.log10().ceil().max(lo.log10() + 1.0));
                (lo, hi)
            } else {
                pad_range(y0, y1, 0.05)
            }
        });
        (xr, yr)
    }

    fn legend_rows(&self) -> usize {
        self.series
            .iter()
            .filter(|s| !s.label.is_empty())
            .count()
            .div_ceil(3)
            + self.notes.len()
    }

    /// Draws the panel into `out` in the box `(ox, oy, w, h)` (pixels).
    fn render_into(&self, out: &mut String, ox: f64, oy: f64, w: f64, h: f64) {
        let legend_h = self.legend_rows() as f64 * LEGEND_ROW;
        let pw = w - MARGIN_LEFT - MARGIN_RIGHT;
        let ph = h - MARGIN_TOP - AXIS_BOTTOM - legend_h;
        let (mut xr, mut yr) = self.data_ranges();
        let (mut left, mut top, mut pw, mut ph) = (ox + MARGIN_LEFT, oy + MARGIN_TOP, pw, ph);
        if self.equal_aspect {
            // Shrink the drawing box so one data unit has the same size on both axes.
            let sx = pw / (xr.1 - xr.0);
            let sy = ph / (yr.1 - yr.0);
            let s = sx.min(sy);
            let (nw, nh) = (s * (xr.1 - xr.0), s * (yr.1 - yr.0));
            left += 0.5 * (pw - nw);
            top += 0.5 * (ph - nh);
            pw = nw;
            ph = nh;
        }
        if xr.1 <= xr.0 {
            xr.1 = xr.0 + 1.0;
        }
        if yr.1 <= yr.0 {
            yr.1 = yr.0 + 1.0;
        }
        let log = self.log_y;
        let ty = |y: f64| -> f64 {
            let (a, b, v) = if log {
                (yr.0.log10(), yr.1.log10(), y.log10())
            } else {
                (yr.0, yr.1, y)
            };
            top + ph * (1.0 - (v - a) / (b - a))
        };
        let tx = |x: f64| left + pw * (x - xr.0) / (xr.1 - xr.0);

        let _ = write!(
            out,
            r#"<text x="{}" y="{}" font-size="14" text-anchor="middle" font-weight="bold">{}</text>"#,
            px(ox + w / 2.0),
            px(oy + 18.0),
            esc(&self.title)
        );
        out.push('\n');
        // Frame and grid.
        let _ = writeln!(
            out,
            r##"<rect x="{}" y="{}" width="{}" height="{}" fill="white" stroke="#333" stroke-width="1"/>"##,
            px(left),
            px(top),
            px(pw),
            px(ph)
        );
        let xt = nice_ticks(xr.0, xr.1, if self.equal_aspect { 8 } else { 6 });
        for &v in &xt {
            let x = tx(v);
            let _ = writeln!(
                out,
                r##"<line x1="{0}" y1="{1}" x2="{0}" y2="{2}" stroke="#ddd" stroke-width="0.5"/><line x1="{0}" y1="{2}" x2="{0}" y2="{3}" stroke="#333"/><text x="{0}" y="{4}" font-size="11" text-anchor="middle">{5}</text>"##,
                px(x),
                px(top),
                px(top + ph),
                px(top + ph + 4.0),
                px(top + ph + 16.0),
                num(v)
            );
        }
        let yt: Vec<f64> = if log {
            let (a, b) = (yr.0.log10().ceil() as i32, yr.1.log10().floor() as i32);
            let stride = ((b - a) / 6 + 1).max(1);
            (a..=b)
                .filter(|e| (e - a) % stride == 0)
                .map(|e| 10f64.powi(e))
                .collect()
        } else {
            nice_ticks(yr.0, yr.1, if self.equal_aspect { 8 } else { 5 })
        };
        for &v in &yt {
            let y = ty(v);
            let _ = writeln!(
                out,
                r##"<line x1="{1}" y1="{0}" x2="{2}" y2="{0}" stroke="#ddd" stroke-width="0.5"/><line x1="{3}" y1="{0}" x2="{1}" y2="{0}" stroke="#333"/><text x="{4}" y="{5}" font-size="11" text-anchor="end">{6}</text>"##,
                px(y),
                px(left),
                px(left + pw),
                px(left - 4.0),
                px(left - 6.0),
                px(y + 4.0),
                num(v)
            );
        }
        // Axis labels.
        let _ = writeln!(
            out,
            r#"<text x="{}" y="{}" font-size="12" text-anchor="middle">{}</text>"#,
            px(left + pw / 2.0),
            px(top + ph + 32.0),
            esc(&self.x_label)
        );
        let (lx, ly) = (ox + 14.0, top + ph / 2.0);
        let _ = writeln!(
            out,
            r#"<text x="{0}" y="{1}" font-size="12" text-anchor="middle" transform="rotate(-90 {0} {1})">{2}</text>"#,
            px(lx),
            px(ly),
            esc(&self.y_label)
        );
        // Clip the data to the frame.
        let clip = format!("clip{}_{}", ox as i64, oy as i64);
        let _ = writeln!(
            out,
            r#"<clipPath id="{clip}"><rect x="{}" y="{}" width="{}" height="{}"/></clipPath><g clip-path="url(#{clip})">"#,
            px(left),
            px(top),
            px(pw),
            px(ph)
        );
        for r in &self.rects {
            // On a log axis a rectangle reaching 0 or below is cut at the axis' bottom.
            let floor = |v: f64| if log { v.max(yr.0) } else { v };
            let (ry0, ry1) = (floor(r.y0), floor(r.y1));
            let _ = writeln!(
                out,
                r##"<rect x="{}" y="{}" width="{}" height="{}" fill="none" stroke="#222" stroke-width="1.5"/><text x="{}" y="{}" font-size="11" fill="#222">{}</text>"##,
                px(tx(r.x0)),
                px(ty(ry1)),
                px(tx(r.x1) - tx(r.x0)),
                px(ty(ry0) - ty(ry1)),
                px(tx(r.x0) + 4.0),
                px(ty(ry1) + 13.0),
                esc(&r.label)
            );
        }
        for s in &self.series {
            let mut d = String::new();
            let mut pen_down = false;
            let mut last = (f64::NAN, f64::NAN);
            let n = s.points.len();
            for (k, &(x, y)) in s.points.iter().enumerate() {
                if !(x.is_finite() && y.is_finite()) || (log && y <= 0.0) {
                    pen_down = false;
                    continue;
                }
                let (sx, sy) = (tx(x), ty(y));
                // Points closer than a third of a pixel to the last drawn one add nothing
                // visible; dropping them keeps long runs' files small.
                let next_breaks = s
                    .points
                    .get(k + 1)
                    .is_none_or(|&(a, b)| !(a.is_finite() && b.is_finite()));
                if pen_down
                    && k + 1 < n
                    && !next_breaks
                    && (sx - last.0).abs() < 0.33
                    && (sy - last.1).abs() < 0.33
                {
                    continue;
                }
                let _ = write!(
                    d,
                    "{}{},{} ",
                    if pen_down { "L" } else { "M" },
                    px(sx),
                    px(sy)
                );
                last = (sx, sy);
                pen_down = true;
            }
            if d.is_empty() {
                continue;
            }
            let dash = if s.dashed {
                r#" stroke-dasharray="6,4""#
            } else {
                ""
            };
            let _ = writeln!(
                out,
                r#"<path d="{}" fill="none" stroke="{}" stroke-width="1.6"{dash}/>"#,
                d.trim_end(),
                s.color
            );
        }
        for m in &self.markers {
            if !(m.x.is_finite() && m.y.is_finite()) {
                continue;
            }
            let (x, y) = (tx(m.x), ty(m.y));
            let _ = match m.shape {
                Shape::Circle => writeln!(
                    out,
                    r#"<circle cx="{}" cy="{}" r="3.5" fill="{}"/>"#,
                    px(x),
                    px(y),
                    m.color
                ),
                Shape::Square => writeln!(
                    out,
                    r#"<rect x="{}" y="{}" width="8" height="8" fill="none" stroke="{}" stroke-width="1.5"/>"#,
                    px(x - 4.0),
                    px(y - 4.0),
                    m.color
                ),
                Shape::Cross => writeln!(
                    out,
                    r#"<path d="M{},{} L{},{} M{},{} L{},{}" stroke="{}" stroke-width="1.8"/>"#,
                    px(x - 5.0),
                    px(y - 5.0),
                    px(x + 5.0),
                    px(y + 5.0),
                    px(x - 5.0),
                    px(y + 5.0),
                    px(x + 5.0),
                    px(y - 5.0),
                    m.color
                ),
            };
        }
        out.push_str("</g>\n");
        // Legend under the axis label, three entries a row, then the notes.
        let base = oy + h - legend_h;
        let col_w = (w - MARGIN_LEFT) / 3.0;
        for (i, s) in self
            .series
            .iter()
            .filter(|s| !s.label.is_empty())
            .enumerate()
        {
            let x = ox + MARGIN_LEFT + (i % 3) as f64 * col_w;
            let y = base + (i / 3) as f64 * LEGEND_ROW + 10.0;
            let dash = if s.dashed {
                r#" stroke-dasharray="6,4""#
            } else {
                ""
            };
            let _ = writeln!(
                out,
                r#"<line x1="{0}" y1="{1}" x2="{2}" y2="{1}" stroke="{3}" stroke-width="2"{dash}/><text x="{4}" y="{5}" font-size="11">{6}</text>"#,
                px(x),
                px(y - 4.0),
                px(x + 22.0),
                s.color,
                px(x + 26.0),
                px(y),
                esc(&s.label)
            );
        }
        let first_note = self
            .series
            .iter()
            .filter(|s| !s.label.is_empty())
            .count()
            .div_ceil(3);
        for (i, n) in self.notes.iter().enumerate() {
            let y = base + (first_note + i) as f64 * LEGEND_ROW + 10.0;
            let _ = writeln!(
                out,
                r##"<text x="{}" y="{}" font-size="11" fill="#333">{}</text>"##,
                px(ox + MARGIN_LEFT),
                px(y),
                esc(n)
            );
        }
    }
}

/// Renders panels on a grid of `cols` columns, each `panel_w x panel_h` pixels, under a
/// figure title.
pub fn render(title: &str, plots: &[Plot], cols: usize, panel_w: f64, panel_h: f64) -> String {
    let cols = cols.max(1);
    let rows = plots.len().div_ceil(cols).max(1);
    let head = 28.0;
    let (w, h) = (cols as f64 * panel_w, head + rows as f64 * panel_h);
    let mut out = String::new();
    let _ = writeln!(
        out,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{0}" height="{1}" viewBox="0 0 {0} {1}" font-family="Helvetica, Arial, sans-serif">"#,
        px(w),
        px(h)
    );
    let _ = writeln!(out, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(
        out,
        r#"<text x="{}" y="20" font-size="16" text-anchor="middle" font-weight="bold">{}</text>"#,
        px(w / 2.0),
        esc(title)
    );
    for (i, p) in plots.iter().enumerate() {
        let (c, r) = (i % cols, i / cols);
        p.render_into(
            &mut out,
            c as f64 * panel_w,
            head + r as f64 * panel_h,
            panel_w,
            panel_h,
        );
    }
    out.push_str("</svg>\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_and_inside() {
        let t = nice_ticks(-0.23, 1.7, 5);
        assert_eq!(t, vec![0.0, 0.5, 1.0, 1.5]);
        let t = nice_ticks(-240.0, 240.0, 6);
        assert_eq!(t, vec![-200.0, -100.0, 0.0, 100.0, 200.0]);
    }

    #[test]
    fn renders_well_formed_svg() {
        let p = Plot {
            title: "a < b".into(),
            series: vec![
                Series::new(
                    "s",
                    vec![(0.0, 1.0), (1.0, f64::NAN), (2.0, 3.0)],
                    PALETTE[0],
                ),
                Series::new("d", vec![(0.0, 1e-3), (2.0, 1.0)], PALETTE[1]).dashed(),
            ],
            rects: vec![Rect {
                x0: 0.0,
                x1: 1.0,
                y0: 0.0,
                y1: 1.0,
                label: "FOV".into(),
            }],
            ..Plot::default()
        };
        let s = render(
            "t",
            &[p.clone(), Plot { log_y: true, ..p }],
            2,
            400.0,
            300.0,
        );
        assert!(s.starts_with("<svg") && s.trim_end().ends_with("</svg>"));
        assert!(s.contains("a &lt; b"));
        assert!(!s.contains("NaN") && !s.contains("inf"), "{s}");
        assert_eq!(s.matches("<path").count(), 4);
    }
}
