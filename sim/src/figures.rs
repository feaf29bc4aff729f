//! The paper's figures, drawn from recorded runs with `plotters`' SVG backend: 4 (`|x|`),
//! 5 and 10 (image trajectories with the field of view, proposed against ref. \[13\]),
//! 6 (pose error against `g_cd_f`), 8 (pose control and estimation errors) and 9 (estimated
//! against planned pose, with their difference).
//!
//! `plotters` runs without a font backend: text is written as SVG `<text>` elements (family
//! `sans-serif`) and laid out by whatever shows the file, so no font file or font library is
//! needed; `plotters` only estimates text widths from the character count, which here sizes
//! the legend columns. Coordinates are whole drawing units (half a pixel) and tick labels
//! are formatted here with fixed rules, so identical runs give identical files.
//!
//! Image plots use the image coordinates as they are (`f_x` to the right, `f_y` up), with
//! equal scales on both axes so the FOV rectangle keeps its shape. Legends sit below their
//! panel, never over the data. Non-finite samples (and, on a log axis, non-positive ones)
//! break a line instead of being drawn.

use plotters::coord::Shift;
use plotters::coord::combinators::LogCoord;
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, Ranged, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use pvfc::camera::Fov;

use crate::record::Sample;
use crate::simulator::RunResult;

const AXES: [&str; 3] = ["x", "y", "z"];

/// Colours for series, in order (a colour-blind-safe palette).
pub(crate) const PALETTE: [RGBColor; 8] = [
    RGBColor(0x00, 0x72, 0xb2),
    RGBColor(0xd5, 0x5e, 0x00),
    RGBColor(0x00, 0x9e, 0x73),
    RGBColor(0xcc, 0x79, 0xa7),
    RGBColor(0xe6, 0x9f, 0x00),
    RGBColor(0x56, 0xb4, 0xe9),
    RGBColor(0x00, 0x00, 0x00),
    RGBColor(0xf0, 0xe4, 0x42),
];
pub(crate) const INK: RGBColor = RGBColor(0x22, 0x22, 0x22);
const GRID: RGBColor = RGBColor(0xdd, 0xdd, 0xdd);
/// The line where a run that failed stopped: a dark red no series has.
const STOP: RGBColor = RGBColor(0xb2, 0x18, 0x2b);

/// Drawing units per pixel shown. `plotters` places everything on whole units, so the
/// figures are drawn at twice their size and the SVG says the size to show (its `viewBox`
/// stays the drawn one): lines and text then sit on half pixels.
const S: i32 = 2;

// Layout, in drawing units (half pixels).
const FIG_TITLE_H: u32 = 34 * S as u32;
/// The line under the title of a run that failed.
const SUBTITLE_H: u32 = 22 * S as u32;
const CAPTION_H: i32 = 26 * S;
const Y_AREA: u32 = 86 * S as u32;
const X_AREA: u32 = 50 * S as u32;
const X_AREA_BARE: u32 = 26 * S as u32;
const MARGIN_LEFT: i32 = 6 * S;
const MARGIN_RIGHT: i32 = 20 * S;
const MARGIN_TOP: i32 = 8 * S;
const LEGEND_ROW: i32 = 20 * S;
const LEGEND_PAD: i32 = 6 * S;
const SWATCH: i32 = 28 * S;
/// Data lines 1.5 px, the frame 1 px, the grid 0.5 px.
const LINE_WIDTH: u32 = 3;
/// A path drawn under another along the same stretch, 4.5 px: it shows on both sides.
const WIDE_LINE_WIDTH: u32 = 9;
const FRAME_WIDTH: u32 = 2;
const GRID_WIDTH: u32 = 1;
/// The field of view's outline, 2 px.
const FOV_WIDTH: u32 = 4;
/// Dashes of 6 px with gaps of 4 px.
const DASH: (i32, i32) = (6 * S, 4 * S);

/// A text style of `font-size` `px` pixels shown. (`plotters` takes a font size as the
/// line height and writes `size / 1.24` as the SVG `font-size`.)
fn font(px: f64) -> TextStyle<'static> {
    ("sans-serif", px * f64::from(S) * 1.24)
        .into_font()
        .color(&INK)
}

fn bold(px: f64) -> TextStyle<'static> {
    ("sans-serif", px * f64::from(S) * 1.24, FontStyle::Bold)
        .into_font()
        .color(&INK)
}

type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;
type DrawResult<T = ()> = Result<T, DrawingAreaErrorKind<std::io::Error>>;

/// An axis with the ticks given: `bold` are labelled and drawn as grid lines, `light` are
/// grid lines only. (`plotters`' own `with_key_points` leaves a linear `f64` axis without a
/// label formatter, so the mesh could not be drawn on it.)
struct Ticked<R> {
    inner: R,
    bold: Vec<f64>,
    light: Vec<f64>,
}

impl<R: Ranged<ValueType = f64>> Ranged for Ticked<R> {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        self.inner.map(value, limit)
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            self.light.clone()
        } else {
            self.bold.clone()
        }
    }

    fn range(&self) -> core::ops::Range<f64> {
        self.inner.range()
    }
}

/// Marker shapes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Shape {
    /// Filled dot (start).
    Dot,
    /// Open square (end).
    Square,
    /// Cross (goal).
    Cross,
    /// Cross with a number beside it (goal `k` of a run with waypoints), so that goals
    /// drawn in one colour can be told apart on the chart and in the legend.
    NumberedCross(usize),
}

/// One line of a panel.
#[derive(Clone, Debug)]
pub(crate) struct Line {
    pub(crate) points: Vec<(f64, f64)>,
    pub(crate) color: RGBColor,
    pub(crate) dashed: bool,
    pub(crate) width: u32,
}

impl Line {
    pub(crate) fn new(points: Vec<(f64, f64)>, color: RGBColor) -> Self {
        Self {
            points,
            color,
            dashed: false,
            width: LINE_WIDTH,
        }
    }

    pub(crate) fn dashed(mut self) -> Self {
        self.dashed = true;
        self
    }
}

/// A point marker in data coordinates.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Mark {
    pub(crate) at: (f64, f64),
    pub(crate) shape: Shape,
    pub(crate) color: RGBColor,
}

/// A legend entry: a line sample or a marker, and its text.
#[derive(Clone, Debug)]
pub(crate) enum Key {
    Line {
        text: String,
        color: RGBColor,
        dashed: bool,
    },
    Mark {
        text: String,
        shape: Shape,
        color: RGBColor,
    },
    /// A line of text only (a count, a note on the data).
    Note(String),
}

impl Key {
    pub(crate) fn line(text: impl Into<String>, color: RGBColor, dashed: bool) -> Self {
        Key::Line {
            text: text.into(),
            color,
            dashed,
        }
    }

    fn text(&self) -> &str {
        match self {
            Key::Line { text, .. } | Key::Mark { text, .. } | Key::Note(text) => text,
        }
    }
}

/// One panel: a chart with its caption above and its legend below.
#[derive(Clone, Debug, Default)]
pub(crate) struct Panel {
    pub(crate) title: String,
    pub(crate) x_label: String,
    pub(crate) y_label: String,
    pub(crate) lines: Vec<Line>,
    pub(crate) marks: Vec<Mark>,
    /// The field of view, drawn as a labelled rectangle.
    pub(crate) fov: Option<Fov>,
    pub(crate) log_y: bool,
    /// Same data units per pixel on both axes (image plots).
    pub(crate) equal_aspect: bool,
    pub(crate) x_range: Option<(f64, f64)>,
    pub(crate) y_range: Option<(f64, f64)>,
    /// Step of the labelled horizontal ticks, when not the automatic round one (bars of
    /// numbered categories need a tick at every whole number).
    pub(crate) x_step: Option<f64>,
    /// Legend groups; each starts a new row.
    pub(crate) legend: Vec<Vec<Key>>,
    /// Times on the horizontal (time) axis where a run stopped, each drawn as a dashed
    /// vertical line ([`annotate`]).
    pub(crate) stops: Vec<f64>,
    /// A note written across the chart, for data too short to draw a line ([`annotate`]);
    /// the samples there are then drawn as dots.
    pub(crate) note: Option<String>,
}

/// A short number (the end time in the legend).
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

/// A tick label on an axis whose ticks are `step` apart: as many decimals as the step
/// needs, the same for every tick of the axis; powers of ten below `1e-4`.
fn tick_label(v: f64, step: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return "0".into();
    }
    if (1e-4..1e5).contains(&step) && v.abs() < 1e6 {
        let decimals = (-step.log10() - 1e-9).ceil().max(0.0) as usize;
        format!("{v:.decimals$}")
    } else {
        let digits = (v.abs().log10().floor() - step.log10().floor()).max(0.0) as usize;
        format!("{v:.digits$e}")
    }
}

/// Tick labels of a log axis (ticks sit on powers of ten).
fn decade(v: f64) -> String {
    let e = v.log10().round() as i32;
    if e == 0 { "1".into() } else { format!("1e{e}") }
}

/// A round tick step (1, 2 or 5 times a power of ten) giving about `target` ticks.
fn nice_step(lo: f64, hi: f64, target: usize) -> f64 {
    let raw = (hi - lo) / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag)
}

/// The multiples of `step` in `[lo, hi]`.
fn ticks(lo: f64, hi: f64, step: f64) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite() && step.is_finite()) || hi <= lo || step <= 0.0 {
        return vec![lo];
    }
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last)
        .map(|i| {
            let v = i as f64 * step;
            if v.abs() < 1e-12 * step { 0.0 } else { v }
        })
        .collect()
}

/// Decades in `[lo, hi]`, at most about seven labelled; all of them as grid lines.
fn log_ticks(lo: f64, hi: f64) -> (Vec<f64>, Vec<f64>) {
    let (a, b) = (lo.log10().round() as i32, hi.log10().round() as i32);
    let stride = ((b - a) / 7 + 1).max(1);
    let all: Vec<f64> = (a..=b).map(|e| 10f64.powi(e)).collect();
    let labelled = (a..=b)
        .filter(|e| (e - a) % stride == 0)
        .map(|e| 10f64.powi(e))
        .collect();
    (labelled, all)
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

/// Smallest and largest finite value of `values`.
fn extent(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((a, b)) => Some((a.min(v), b.max(v))),
        })
}

fn union(a: Option<(f64, f64)>, b: Option<(f64, f64)>) -> Option<(f64, f64)> {
    match (a, b) {
        (Some(a), Some(b)) => Some((a.0.min(b.0), a.1.max(b.1))),
        (a, None) => a,
        (None, b) => b,
    }
}

/// Cuts the segment `a`-`b` to the box `[x0, x1] x [y0, y1]` (Liang-Barsky); `None` when
/// it misses the box.
fn clip_segment(
    a: (f64, f64),
    b: (f64, f64),
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
) -> Option<((f64, f64), (f64, f64))> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-dx, a.0 - x0),
        (dx, x1 - a.0),
        (-dy, a.1 - y0),
        (dy, y1 - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
            if t0 > t1 {
                return None;
            }
        }
    }
    let at = |t: f64| (a.0 + t * dx, a.1 + t * dy);
    Some((
        if t0 > 0.0 { at(t0) } else { a },
        if t1 < 1.0 { at(t1) } else { b },
    ))
}

/// The drawable pieces of a line: split where a sample is not drawable (non-finite, or not
/// positive on a log axis) and, on a linear axis, clipped to the view.
fn pieces(
    points: &[(f64, f64)],
    log_y: bool,
    xr: (f64, f64),
    yr: (f64, f64),
) -> Vec<Vec<(f64, f64)>> {
    let ok = |&(x, y): &(f64, f64)| x.is_finite() && y.is_finite() && (!log_y || y > 0.0);
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    for run in points.split(|p| !ok(p)) {
        if log_y {
            // Time plots on a log axis: the view holds every drawable sample.
            if !run.is_empty() {
                out.push(run.to_vec());
            }
            continue;
        }
        let mut cur: Vec<(f64, f64)> = Vec::new();
        if let [only] = run
            && only.0 >= xr.0
            && only.0 <= xr.1
            && only.1 >= yr.0
            && only.1 <= yr.1
        {
            cur.push(*only);
        }
        for w in run.windows(2) {
            match clip_segment(w[0], w[1], xr, yr) {
                Some((a, b)) => {
                    if cur.last() != Some(&a) {
                        if cur.len() > 1 {
                            out.push(core::mem::take(&mut cur));
                        }
                        cur.clear();
                        cur.push(a);
                    }
                    cur.push(b);
                }
                None => {
                    if cur.len() > 1 {
                        out.push(core::mem::take(&mut cur));
                    }
                    cur.clear();
                }
            }
        }
        if !cur.is_empty() {
            out.push(cur);
        }
    }
    out
}

/// One legend entry placed: its top-left corner in the legend strip.
struct Placed {
    key: Key,
    x: i32,
    y: i32,
}

/// `text` broken at spaces into lines of at most `width` drawing units (as `plotters`
/// estimates them), so that a long note stays under its own panel instead of running into
/// the next one or off the figure.
fn wrap(area: &Area, text: &str, width: i32, style: &TextStyle<'_>) -> DrawResult<Vec<String>> {
    let mut lines = Vec::new();
    let mut line = String::new();
    for word in text.split(' ') {
        let longer = if line.is_empty() {
            word.to_string()
        } else {
            format!("{line} {word}")
        };
        if !line.is_empty() && area.estimate_text_size(&longer, style)?.0 as i32 > width {
            lines.push(core::mem::replace(&mut line, word.to_string()));
        } else {
            line = longer;
        }
    }
    lines.push(line);
    Ok(lines)
}

/// Lays the legend groups out in rows under the chart, columns as wide as the group's
/// widest entry, notes wrapped to the strip's width; returns the entries and the strip's
/// height.
fn layout_legend(area: &Area, groups: &[Vec<Key>]) -> DrawResult<(Vec<Placed>, i32)> {
    let style = font(12.0);
    let (w, _) = area.dim_in_pixel();
    let left = Y_AREA as i32;
    let avail = (w as i32 - left - MARGIN_RIGHT).max(1);
    let mut placed = Vec::new();
    let mut row = 0;
    for group in groups.iter().filter(|g| !g.is_empty()) {
        let mut keys = Vec::with_capacity(group.len());
        for k in group {
            match k {
                Key::Note(text) => keys.extend(
                    wrap(area, text, avail - LEGEND_PAD, &style)?
                        .into_iter()
                        .map(Key::Note),
                ),
                other => keys.push(other.clone()),
            }
        }
        let group = keys;
        let mut widest = 0;
        for k in &group {
            widest = widest.max(area.estimate_text_size(k.text(), &style)?.0 as i32);
        }
        let col_w = SWATCH + 8 * S + widest + 22 * S;
        let count = group.len() as i32;
        let cols = (avail / col_w).clamp(1, count);
        for (i, key) in group.into_iter().enumerate() {
            let (r, c) = (i as i32 / cols, i as i32 % cols);
            placed.push(Placed {
                key,
                x: left + c * col_w,
                y: LEGEND_PAD + (row + r) * LEGEND_ROW,
            });
        }
        row += (count + cols - 1) / cols;
    }
    let height = if row == 0 {
        0
    } else {
        row * LEGEND_ROW + 2 * LEGEND_PAD
    };
    Ok((placed, height))
}

fn draw_legend(area: &Area, placed: &[Placed]) -> DrawResult {
    let text_style = font(12.0).pos(Pos::new(HPos::Left, VPos::Center));
    for p in placed {
        let y = p.y + LEGEND_ROW / 2;
        let (x0, x1) = (p.x, p.x + SWATCH);
        match &p.key {
            Key::Line { color, dashed, .. } => {
                let style = color.stroke_width(LINE_WIDTH);
                if *dashed {
                    area.draw(&DashedPathElement::new(
                        vec![(x0, y), (x1, y)],
                        DASH.0,
                        DASH.1,
                        style,
                    ))?;
                } else {
                    area.draw(&PathElement::new(vec![(x0, y), (x1, y)], style))?;
                }
            }
            Key::Mark { shape, color, .. } => {
                draw_mark(area, ((x0 + x1) / 2, y), *shape, *color)?;
            }
            Key::Note(text) => {
                area.draw(&Text::new(text.as_str(), (x0, y), &text_style))?;
                continue;
            }
        }
        area.draw(&Text::new(p.key.text(), (x1 + 8 * S, y), &text_style))?;
    }
    Ok(())
}

/// A square of half-width `h` around the origin as a closed path, starting mid-edge so that
/// the path's ends meet on a straight stretch. (The SVG backend writes rectangles without
/// a stroke width, so outlines are drawn as paths.)
fn outline(h: i32) -> Vec<(i32, i32)> {
    vec![(0, -h), (h, -h), (h, h), (-h, h), (-h, -h), (0, -h)]
}

/// Draws one marker centred on `at` in the area's own coordinates.
fn draw_mark<C, CT>(
    area: &DrawingArea<SVGBackend<'_>, CT>,
    at: C,
    shape: Shape,
    color: RGBColor,
) -> DrawResult
where
    CT: plotters::coord::CoordTranslate<From = C>,
    C: Clone,
{
    match shape {
        Shape::Dot => area.draw(&Circle::new(at, 7, color.filled())),
        Shape::Square => area.draw(
            &(EmptyElement::at(at) + PathElement::new(outline(5 * S), color.stroke_width(4))),
        ),
        Shape::Cross => area.draw(&Cross::new(at, 5 * S, color.stroke_width(4))),
        Shape::NumberedCross(k) => {
            area.draw(&Cross::new(at.clone(), 5 * S, color.stroke_width(4)))?;
            // Right of the cross and centred on it, so that in the legend the number stays
            // on its own row.
            let style = bold(11.0)
                .color(&color)
                .pos(Pos::new(HPos::Left, VPos::Center));
            area.draw(&(EmptyElement::at(at) + Text::new(k.to_string(), (7 * S, 0), style)))
        }
    }
}

impl Panel {
    /// The horizontal and vertical data ranges the chart shows.
    fn ranges(&self) -> ((f64, f64), (f64, f64)) {
        let log = self.log_y;
        let drawable = |&(x, y): &(f64, f64)| x.is_finite() && y.is_finite() && (!log || y > 0.0);
        let pts = || {
            self.lines
                .iter()
                .flat_map(|l| l.points.iter().copied())
                .chain(self.marks.iter().map(|m| m.at))
                .filter(drawable)
        };
        let fov_x = self.fov.map(|f| (f.x_min, f.x_max));
        let fov_y = self.fov.map(|f| (f.y_min, f.y_max));
        // A stop, and with too few samples for a line their times too (a value a log axis
        // cannot show, such as |x| = 0 at the start, still has its time on the axis).
        let too_few_times = self
            .lines
            .iter()
            .flat_map(|l| l.points.iter().map(|p| p.0))
            .filter(|_| self.note.is_some());
        let xs = union(
            union(extent(pts().map(|p| p.0)), fov_x),
            extent(self.stops.iter().copied().chain(too_few_times)),
        );
        let ys = union(extent(pts().map(|p| p.1)), fov_y);
        let xr = self
            .x_range
            .unwrap_or_else(|| xs.map_or((0.0, 1.0), |(a, b)| pad_range(a, b, 0.03)));
        let yr = self.y_range.unwrap_or_else(|| {
            if log {
                let (a, b) = ys.unwrap_or((1e-3, 1.0));
                let lo = 10f64.powf(a.log10().floor());
                let hi = 10f64.powf(b.log10().ceil().max(lo.log10() + 1.0));
                (lo, hi)
            } else {
                ys.map_or((0.0, 1.0), |(a, b)| pad_range(a, b, 0.05))
            }
        });
        (xr, yr)
    }

    fn draw(&self, area: &Area) -> DrawResult {
        let (w, h) = area.dim_in_pixel();
        let (placed, legend_h) = layout_legend(area, &self.legend)?;
        let (upper, lower) = area.split_vertically((h as i32 - legend_h).max(1));
        upper.draw(&Text::new(
            self.title.as_str(),
            (w as i32 / 2, 6 * S),
            bold(14.0).pos(Pos::new(HPos::Center, VPos::Top)),
        ))?;
        draw_legend(&lower, &placed)?;

        let body = upper.margin(CAPTION_H, 0, 0, 0);
        let (bw, bh) = body.dim_in_pixel();
        let x_area = if self.x_label.is_empty() {
            X_AREA_BARE
        } else {
            X_AREA
        };
        let (mut xr, mut yr) = self.ranges();
        if xr.1 <= xr.0 {
            xr.1 = xr.0 + 1.0;
        }
        if yr.1 <= yr.0 {
            yr.1 = yr.0 + 1.0;
        }
        let (mut ml, mut mr, mut mt, mut mb) = (MARGIN_LEFT, MARGIN_RIGHT, MARGIN_TOP, 0);
        let pw = (bw as i32 - Y_AREA as i32 - MARGIN_LEFT - MARGIN_RIGHT).max(1);
        let ph = (bh as i32 - x_area as i32 - MARGIN_TOP).max(1);
        if self.equal_aspect {
            // Shrink the plotting box so one data unit has the same size on both axes.
            let s = (f64::from(pw) / (xr.1 - xr.0)).min(f64::from(ph) / (yr.1 - yr.0));
            let nw = (s * (xr.1 - xr.0)).round() as i32;
            let nh = (s * (yr.1 - yr.0)).round() as i32;
            let (ew, eh) = ((pw - nw).max(0), (ph - nh).max(0));
            ml += ew / 2;
            mr += ew - ew / 2;
            mt += eh / 2;
            mb += eh - eh / 2;
        }
        let mut builder = ChartBuilder::on(&body);
        builder
            .margin_left(ml)
            .margin_right(mr)
            .margin_top(mt)
            .margin_bottom(mb)
            .x_label_area_size(x_area)
            .y_label_area_size(Y_AREA);
        let step = |lo: f64, hi: f64, n: usize| nice_step(lo, hi, n);
        let (xstep, ystep) = if self.equal_aspect {
            // One step on both axes, so the grid is square too.
            let s = step(xr.0, xr.1, 8).max(step(yr.0, yr.1, 8));
            (s, s)
        } else {
            (
                self.x_step.unwrap_or_else(|| step(xr.0, xr.1, 6)),
                step(yr.0, yr.1, 5),
            )
        };
        let linear = |(lo, hi): (f64, f64), step: f64| Ticked {
            inner: RangedCoordf64::from(lo..hi),
            bold: ticks(lo, hi, step),
            light: Vec::new(),
        };
        let x_spec = linear(xr, xstep);
        if self.log_y {
            let (bold, light) = log_ticks(yr.0, yr.1);
            let y_spec = Ticked::<LogCoord<f64>> {
                inner: (yr.0..yr.1).log_scale().into(),
                bold,
                light,
            };
            let mut chart = builder.build_cartesian_2d(x_spec, y_spec)?;
            self.draw_chart(&mut chart, (xr, yr), xstep, &|v: &f64| decade(*v))
        } else {
            let mut chart = builder.build_cartesian_2d(x_spec, linear(yr, ystep))?;
            self.draw_chart(&mut chart, (xr, yr), xstep, &|v: &f64| {
                tick_label(*v, ystep)
            })
        }
    }

    fn draw_chart<Y>(
        &self,
        chart: &mut ChartContext<'_, SVGBackend<'_>, Cartesian2d<Ticked<RangedCoordf64>, Y>>,
        (xr, yr): ((f64, f64), (f64, f64)),
        xstep: f64,
        y_fmt: &dyn Fn(&f64) -> String,
    ) -> DrawResult
    where
        Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
    {
        let x_fmt = |v: &f64| tick_label(*v, xstep);
        chart
            .configure_mesh()
            .x_desc(self.x_label.as_str())
            .y_desc(self.y_label.as_str())
            .label_style(font(12.0))
            .axis_desc_style(font(14.0))
            .axis_style(INK.stroke_width(FRAME_WIDTH))
            .set_all_tick_mark_size(4 * S)
            .bold_line_style(GRID.stroke_width(GRID_WIDTH))
            .light_line_style(GRID.mix(0.5).stroke_width(GRID_WIDTH))
            .x_label_formatter(&x_fmt)
            .y_label_formatter(y_fmt)
            .draw()?;
        // The mesh draws the left and bottom axes; close the frame.
        let frame = |(x0, x1): (f64, f64), (y0, y1): (f64, f64)| {
            let xm = 0.5 * (x0 + x1);
            vec![(xm, y1), (x1, y1), (x1, y0), (x0, y0), (x0, y1), (xm, y1)]
        };
        chart.draw_series(std::iter::once(PathElement::new(
            frame(xr, yr),
            INK.stroke_width(FRAME_WIDTH),
        )))?;
        if let Some(f) = self.fov {
            chart.draw_series(std::iter::once(PathElement::new(
                frame((f.x_min, f.x_max), (f.y_min, f.y_max)),
                INK.stroke_width(FOV_WIDTH),
            )))?;
            chart.draw_series(std::iter::once(
                EmptyElement::at((f.x_min, f.y_max))
                    + Text::new("field of view", (6 * S, 5 * S), font(12.0)),
            ))?;
        }
        for line in &self.lines {
            let style = line.color.stroke_width(line.width);
            for piece in pieces(&line.points, self.log_y, xr, yr) {
                // Keep only points that move the line by a pixel: the rest would repeat
                // the same whole-pixel coordinate in the file.
                let mut kept: Vec<(f64, f64)> = Vec::with_capacity(piece.len());
                let mut last_px = None;
                for (k, &p) in piece.iter().enumerate() {
                    let px = chart.backend_coord(&p);
                    if last_px != Some(px) || k + 1 == piece.len() {
                        if last_px == Some(px) {
                            kept.pop();
                        }
                        kept.push(p);
                        last_px = Some(px);
                    }
                }
                if kept.len() == 1 {
                    kept.push(kept[0]);
                }
                if line.dashed {
                    chart.draw_series(DashedLineSeries::new(kept, DASH.0, DASH.1, style))?;
                } else {
                    chart.draw_series(LineSeries::new(kept, style))?;
                }
            }
        }
        let inside = |&(x, y): &(f64, f64)| {
            x.is_finite() && y.is_finite() && x >= xr.0 && x <= xr.1 && y >= yr.0 && y <= yr.1
        };
        for m in self.marks.iter().filter(|m| inside(&m.at)) {
            draw_mark(chart.plotting_area(), m.at, m.shape, m.color)?;
        }
        for &t in self.stops.iter().filter(|&&t| t >= xr.0 && t <= xr.1) {
            chart.draw_series(DashedLineSeries::new(
                [(t, yr.0), (t, yr.1)],
                DASH.0,
                DASH.1,
                STOP.stroke_width(LINE_WIDTH),
            ))?;
        }
        if let Some(note) = &self.note {
            // Too few samples for a line: each one a dot, and the note across the chart.
            for line in &self.lines {
                for p in line.points.iter().filter(|p| inside(p)) {
                    draw_mark(chart.plotting_area(), *p, Shape::Dot, line.color)?;
                }
            }
            // At the top of the chart: a single sample's value sits mid-height on a time
            // axis, and an image's points lie inside the FOV, below its margin.
            let area = chart.plotting_area().strip_coord_spec();
            let (w, _) = area.dim_in_pixel();
            area.draw(&Text::new(
                note.as_str(),
                (w as i32 / 2, 8 * S),
                font(13.0).pos(Pos::new(HPos::Center, VPos::Top)),
            ))?;
        }
        Ok(())
    }
}

/// Where a run that failed stopped: the time of its failing period and its outcome
/// (`solver_failure`, ...); `None` for a run that completed.
fn stop_of(r: &RunResult) -> Option<(f64, &'static str)> {
    let s = &r.summary;
    Some((s.failure_time?, s.outcome.map_or("failure", |o| o.name())))
}

/// `stopped at t = T s: OUTCOME`, what the figures of a run that failed say of it.
fn stop_text((t, outcome): (f64, &str)) -> String {
    format!("stopped at t = {} s: {outcome}", num(t))
}

/// The line under a figure's title for the runs that failed, `stopped at t = T s:
/// OUTCOME` (each distinct stop once): the figure shows only the periods before the failure
/// and must not pass for a whole run. `None` when every run completed.
fn stop_line(runs: &[&RunResult]) -> Option<String> {
    let mut said: Vec<String> = Vec::new();
    for text in runs.iter().filter_map(|r| stop_of(r)).map(stop_text) {
        if !said.contains(&text) {
            said.push(text);
        }
    }
    (!said.is_empty()).then(|| said.join("; "))
}

/// Renders a figure of `runs` ([`render`]), its panels [`annotate`]d and, under the title,
/// the [`stop_line`] of the runs that failed.
fn render_runs(
    title: &str,
    runs: &[&RunResult],
    panels: &mut [Panel],
    time_axis: bool,
    (cols, panel_w, panel_h): (usize, u32, u32),
) -> String {
    annotate(panels, runs, time_axis);
    render_with(
        title,
        stop_line(runs).as_deref(),
        panels,
        cols,
        panel_w,
        panel_h,
    )
}

/// Marks on the panels of a figure of `runs` what their data alone would not show: on a
/// time axis (`time_axis`), a dashed vertical line where a run that failed stopped, with a
/// legend entry in panels that have a legend; and when no run has two samples (a run that
/// failed in its second period), a note instead of an empty chart.
fn annotate(panels: &mut [Panel], runs: &[&RunResult], time_axis: bool) {
    let stops: Vec<(f64, &'static str)> = runs.iter().filter_map(|r| stop_of(r)).collect();
    let most = runs.iter().map(|r| r.samples.len()).max().unwrap_or(0);
    let note = match runs.iter().find_map(|r| r.samples.first()) {
        _ if most >= 2 => None,
        Some(first) => Some(format!(
            "only {}, at t = {} s: too few for a line",
            crate::text::count(most, "sample", "samples"),
            num(first.t)
        )),
        None => Some("no samples: nothing to draw".to_string()),
    };
    for p in panels.iter_mut() {
        p.note.clone_from(&note);
        if !time_axis {
            continue;
        }
        p.stops = stops.iter().map(|s| s.0).collect();
        if !p.legend.is_empty() && !stops.is_empty() {
            p.legend.push(
                stops
                    .iter()
                    .map(|&s| Key::line(format!("run {}", stop_text(s)), STOP, true))
                    .collect(),
            );
        }
    }
}

/// Renders panels on a grid of `cols` columns, each `panel_w x panel_h` pixels, under a
/// figure title.
pub(crate) fn render(
    title: &str,
    panels: &[Panel],
    cols: usize,
    panel_w: u32,
    panel_h: u32,
) -> String {
    render_with(title, None, panels, cols, panel_w, panel_h)
}

/// [`render`] with a second line under the title, in the colour of a stop (what the figure
/// of a run that failed says of it).
fn render_with(
    title: &str,
    subtitle: Option<&str>,
    panels: &[Panel],
    cols: usize,
    panel_w: u32,
    panel_h: u32,
) -> String {
    let cols = cols.max(1);
    let rows = panels.len().div_ceil(cols).max(1);
    let head_h = FIG_TITLE_H + subtitle.map_or(0, |_| SUBTITLE_H);
    let shown = (
        cols as u32 * panel_w,
        head_h / S as u32 + rows as u32 * panel_h,
    );
    let size = (S as u32 * shown.0, S as u32 * shown.1);
    let panel = (S as u32 * panel_w, S as u32 * panel_h);
    let mut out = String::new();
    let drawn = (|| -> DrawResult {
        let root = SVGBackend::with_string(&mut out, size).into_drawing_area();
        root.fill(&WHITE)?;
        let (head, body) = root.split_vertically(head_h);
        head.draw(&Text::new(
            title,
            (size.0 as i32 / 2, 8 * S),
            bold(17.0).pos(Pos::new(HPos::Center, VPos::Top)),
        ))?;
        if let Some(line) = subtitle {
            head.draw(&Text::new(
                line,
                (size.0 as i32 / 2, FIG_TITLE_H as i32),
                bold(14.0)
                    .color(&STOP)
                    .pos(Pos::new(HPos::Center, VPos::Top)),
            ))?;
        }
        for (i, p) in panels.iter().enumerate() {
            let (r, c) = ((i / cols) as u32, (i % cols) as u32);
            let at = ((c * panel.0) as i32, (r * panel.1) as i32);
            p.draw(&body.clone().shrink(at, panel))?;
        }
        root.present()
    })();
    match drawn {
        // Show the drawing at its size in pixels; the viewBox keeps the drawing units.
        Ok(()) => out.replacen(
            &format!("width=\"{}\" height=\"{}\"", size.0, size.1),
            &format!("width=\"{}\" height=\"{}\"", shown.0, shown.1),
            1,
        ),
        // Drawing into a string cannot fail; should it, the file says so rather than
        // stopping the run.
        Err(e) => format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"640\" height=\"40\"><text x=\"8\" y=\"24\">{}</text></svg>\n",
            format!("figure not drawn: {e}")
                .replace('&', "&amp;")
                .replace('<', "&lt;")
                .replace('>', "&gt;")
        ),
    }
}

fn channel(samples: &[Sample], get: impl Fn(&Sample) -> f64) -> Vec<(f64, f64)> {
    samples.iter().map(|s| (s.t, get(s))).collect()
}

/// What the legend says of a run: its law and what its `|x|` is measured against.
fn run_description(label: &str, r: &RunResult) -> String {
    let s = &r.summary;
    let law = match (s.controller.as_str(), s.horizon) {
        ("rhc", Some(h)) => format!("RHC, T = {} s", crate::text::num(h)),
        ("rhc", None) => "RHC".to_string(),
        ("passivity", _) => "passivity-based law".to_string(),
        _ => return label.to_string(),
    };
    let against = if s.planner == "on" {
        "the plan g_cd(t)"
    } else {
        "the final g_cd_f"
    };
    format!("{label}: {law}; |x| against {against}")
}

/// Figure 4: `|x|` over time for each labelled run (log scale: with the planner and an exact
/// start, `|x|` stays at rounding level, which a linear axis would hide). The legend names
/// each run's law and what its `|x|` is measured against: with the planner `x` is the error
/// to the planned pose `g_cd(t)`, without it the error to the final `g_cd_f`.
pub fn fig4(title: &str, runs: &[(&str, &RunResult)]) -> String {
    // The figure's title names the quantity and the laws; the caption says what it is
    // computed from and how it is drawn.
    let mut p = Panel {
        title: "|x| from the true (not estimated) errors, log scale".into(),
        x_label: "time [s]".into(),
        y_label: "|x|  (p in m, r = sin(θ) ξ in [-])".into(),
        log_y: true,
        ..Panel::default()
    };
    let mut keys = Vec::new();
    for (i, (label, r)) in runs.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        let dashed = i > 0;
        let line = Line::new(channel(&r.samples, |s| s.x_norm), color);
        p.lines.push(if dashed { line.dashed() } else { line });
        keys.push(Key::line(run_description(label, r), color, dashed));
    }
    p.legend = vec![keys];
    let all: Vec<&RunResult> = runs.iter().map(|(_, r)| *r).collect();
    render_runs(title, &all, &mut [p], true, (1, 760, 520))
}

/// The marker legend of an image plot; `end` is the last sample's time, `goals` the
/// times the goals took over (one goal: the cross of `f(g_cd_f)`; several: one numbered
/// cross each, with its time), `not_taken` the waypoints the run never took (numbered on
/// after them, named in a note and not marked: the camera never went there).
fn marker_keys(end: Option<f64>, goals: &[f64], not_taken: usize) -> Vec<Key> {
    let end = end.map_or("f at the end".to_string(), |t| {
        format!("f({} s), end", num(t))
    });
    let mut keys = vec![
        Key::Mark {
            text: "f(0), start".into(),
            shape: Shape::Dot,
            color: INK,
        },
        Key::Mark {
            text: end,
            shape: Shape::Square,
            color: INK,
        },
    ];
    let count = goals.len() + not_taken;
    if count <= 1 {
        keys.push(Key::Mark {
            text: "f(g_cd_f), goal".into(),
            shape: Shape::Cross,
            color: INK,
        });
    } else {
        keys.extend(goals.iter().enumerate().map(|(j, &t)| Key::Mark {
            text: format!("goal {} (t = {} s)", j + 1, num(t)),
            shape: goal_shape(j, count),
            color: INK,
        }));
    }
    let first = goals.len() + 1;
    match not_taken {
        0 => {}
        1 => keys.push(Key::Note(format!("goal {first} never taken, not marked"))),
        2 => keys.push(Key::Note(format!(
            "goals {first} and {} never taken, not marked",
            first + 1
        ))),
        n => keys.push(Key::Note(format!(
            "goals {first} to {} never taken, not marked",
            first + n - 1
        ))),
    }
    keys
}

/// The mark of goal `j` of `count`: a plain cross for a run's only goal, a numbered one
/// among several.
fn goal_shape(j: usize, count: usize) -> Shape {
    if count <= 1 {
        Shape::Cross
    } else {
        Shape::NumberedCross(j + 1)
    }
}

/// The view of an image plot: the FOV with a margin, widened to the data, but by no more
/// than 60 % of the FOV's size (a target that is lost does not shrink the FOV to a dot).
fn image_view(fov: &Fov, runs: &[&RunResult]) -> ((f64, f64), (f64, f64)) {
    let size = (fov.x_max - fov.x_min).max(fov.y_max - fov.y_min);
    let (m, cap) = (0.12 * size, 0.6 * size);
    let mut xs = None;
    let mut ys = None;
    for r in runs {
        for s in &r.samples {
            for i in 0..s.f.points() {
                xs = union(xs, extent([s.f[2 * i]]));
                ys = union(ys, extent([s.f[2 * i + 1]]));
            }
        }
    }
    let range = |lo: f64, hi: f64, data: Option<(f64, f64)>| {
        let (a, b) = data.map_or((lo, hi), |(a, b)| (a.min(lo), b.max(hi)));
        (
            (a - 0.03 * size).clamp(lo - cap, lo - m),
            (b + 0.03 * size).clamp(hi + m, hi + cap),
        )
    };
    (
        range(fov.x_min, fov.x_max, xs),
        range(fov.y_min, fov.y_max, ys),
    )
}

/// Fraction of a point's samples that must lie on another point's path for the two paths
/// to count as overlapping.
const OVERLAP_FRACTION: f64 = 0.1;

/// Whether path `b` runs along path `a` for a good part of it (within `cell` in both
/// coordinates, on a grid of that size), so that drawn one over the other, one hides the
/// other (e.g. two points moving along the same image line).
fn overlaps(a: &[(f64, f64)], b: &[(f64, f64)], cell: f64) -> bool {
    let key = |&(x, y): &(f64, f64)| ((x / cell).floor() as i64, (y / cell).floor() as i64);
    let finite = |p: &&(f64, f64)| p.0.is_finite() && p.1.is_finite();
    let visited: std::collections::HashSet<(i64, i64)> = a.iter().filter(finite).map(key).collect();
    let near = b
        .iter()
        .filter(finite)
        .filter(|p| {
            let (x, y) = key(p);
            (-1..=1).any(|dx| (-1..=1).any(|dy| visited.contains(&(x + dx, y + dy))))
        })
        .count();
    near >= 10 && near as f64 >= OVERLAP_FRACTION * b.len() as f64
}

/// One image panel: every point's trajectory in the colour of its index (the palette
/// repeats beyond eight points, and the legend names the points of each colour). A path
/// that a later point's path runs along is drawn wide, so that it shows on both sides of
/// the later one instead of being hidden under it.
fn image_panel(title: &str, fov: &Fov, runs: &[(&RunResult, bool)], goal: &RunResult) -> Panel {
    let n = goal.f_final.points();
    let mut lines = Vec::new();
    let mut marks = Vec::new();
    let cell = 0.004 * (fov.x_max - fov.x_min).max(fov.y_max - fov.y_min);
    let mut widened = false;
    for &(run, dashed) in runs {
        let paths: Vec<Vec<(f64, f64)>> = (0..n)
            .map(|i| {
                run.samples
                    .iter()
                    .map(|s| (s.f[2 * i], s.f[2 * i + 1]))
                    .collect()
            })
            .collect();
        for (i, pts) in paths.iter().enumerate() {
            let color = PALETTE[i % PALETTE.len()];
            if let (Some(&a), Some(&b)) = (pts.first(), pts.last()) {
                marks.push(Mark {
                    at: a,
                    shape: Shape::Dot,
                    color,
                });
                marks.push(Mark {
                    at: b,
                    shape: Shape::Square,
                    color,
                });
            }
            let mut l = Line::new(pts.clone(), color);
            if paths[i + 1..]
                .iter()
                .any(|later| overlaps(pts, later, cell))
            {
                l.width = WIDE_LINE_WIDTH;
                widened = true;
            }
            lines.push(if dashed { l.dashed() } else { l });
        }
    }
    // Only the goals the run took are marked, numbered among all of the tour's.
    let goals = &goal.goal_images;
    let not_taken = goal.summary.waypoints_not_taken;
    for (j, (_, f)) in goals.iter().enumerate() {
        for i in 0..n {
            marks.push(Mark {
                at: (f[2 * i], f[2 * i + 1]),
                shape: goal_shape(j, goals.len() + not_taken),
                color: PALETTE[6],
            });
        }
    }
    let goal_times: Vec<f64> = goals.iter().map(|g| g.0).collect();
    let all: Vec<&RunResult> = runs.iter().map(|(r, _)| *r).collect();
    let (xr, yr) = image_view(fov, &all);
    let points = (0..n.min(PALETTE.len()))
        .map(|i| {
            let same: Vec<String> = (i..n)
                .step_by(PALETTE.len())
                .map(|k| (k + 1).to_string())
                .collect();
            let label = if same.len() == 1 {
                format!("point {}", same[0])
            } else {
                format!("points {}", same.join(", "))
            };
            Key::line(label, PALETTE[i], false)
        })
        .collect();
    let end = runs
        .first()
        .and_then(|(r, _)| r.samples.last())
        .map(|s| s.t);
    Panel {
        title: title.into(),
        x_label: "f_x [px]".into(),
        y_label: "f_y [px]".into(),
        lines,
        marks,
        fov: Some(*fov),
        equal_aspect: true,
        x_range: Some(xr),
        y_range: Some(yr),
        legend: if widened {
            vec![
                points,
                marker_keys(end, &goal_times, not_taken),
                vec![Key::Note(
                    "a wide line runs under a later point's line along the same path".into(),
                )],
            ]
        } else {
            vec![points, marker_keys(end, &goal_times, not_taken)]
        },
        ..Panel::default()
    }
}

/// Figure 5: image trajectories of the proposed scheme (solid) and of ref. \[13\]'s constant
/// target (dashed) in one panel with the FOV rectangle.
pub fn fig5(title: &str, fov: &Fov, proposed: &RunResult, previous: &RunResult) -> String {
    let mut p = image_panel(
        "Image feature trajectories",
        fov,
        &[(proposed, false), (previous, true)],
        proposed,
    );
    p.legend.insert(
        1,
        vec![
            Key::line("proposed (planner)", INK, false),
            Key::line("constant target, ref. [13]", INK, true),
        ],
    );
    render_runs(title, &[proposed, previous], &mut [p], false, (1, 660, 880))
}

/// Image trajectories of one run with the FOV rectangle.
pub fn image(title: &str, fov: &Fov, run: &RunResult) -> String {
    let p = image_panel("Image feature trajectories", fov, &[(run, false)], run);
    render_runs(title, &[run], &mut [p], false, (1, 660, 840))
}

/// Figure 10: image trajectories of ref. \[13\] (top) and of the proposed scheme (bottom).
pub fn fig10(title: &str, fov: &Fov, previous: &RunResult, proposed: &RunResult) -> String {
    let top = image_panel(
        "Constant target, ref. [13]",
        fov,
        &[(previous, false)],
        previous,
    );
    let bottom = image_panel("Proposed (planner)", fov, &[(proposed, false)], proposed);
    let runs = [previous, proposed];
    render_runs(title, &runs, &mut [top, bottom], false, (1, 760, 540))
}

/// The axis label of component `k` (0..6) of a `[p; r]` pose error: position in metres,
/// and the rotation part `r = sk(R)^vee = sin(theta) xi`, which has no unit.
fn error_label(k: usize) -> String {
    if k < 3 {
        format!("p_{} [m]", AXES[k])
    } else {
        format!("r_{} [-]", AXES[k - 3])
    }
}

/// Three components of a 6-vector signal as lines, with their legend.
fn triple(
    samples: &[Sample],
    offset: usize,
    get: impl Fn(&Sample) -> [f64; 6],
    names: impl Fn(&str) -> String,
) -> (Vec<Line>, Vec<Key>) {
    let mut lines = Vec::new();
    let mut keys = Vec::new();
    for (k, axis) in AXES.iter().enumerate() {
        lines.push(Line::new(
            channel(samples, |s| get(s)[offset + k]),
            PALETTE[k],
        ));
        keys.push(Key::line(names(axis), PALETTE[k], false));
    }
    (lines, keys)
}

/// Figure 6: the pose error `e(g_cd_f^-1 g_co) = [p; sin(theta) xi]` against the final
/// desired pose.
pub fn fig6(title: &str, run: &RunResult) -> String {
    let mut panels = [
        (0, "p", "Position error p of g_cd_f^-1 g_co", "p [m]"),
        (
            3,
            "r",
            "Rotation error r = sk(R)^vee = sin(θ) ξ of g_cd_f^-1 g_co",
            "r = sin(θ) ξ [-]",
        ),
    ]
    .map(|(offset, short, what, y_label)| {
        let (lines, keys) = triple(&run.samples, offset, |s| s.e_f, |a| format!("{short}_{a}"));
        Panel {
            title: what.into(),
            x_label: "time [s]".into(),
            y_label: y_label.into(),
            lines,
            legend: vec![keys],
            ..Panel::default()
        }
    });
    render_runs(title, &[run], &mut panels, true, (2, 580, 440))
}

/// Figure 8: pose control error `e_c` (left column) and estimation error `e_e` (right), as
/// the observer sees them, one component a row (`p_z`, noisy through the depth estimate,
/// would hide `p_x` and `p_y` on a shared axis); each row has one vertical scale for both
/// columns, so the two can be compared.
pub fn fig8(title: &str, run: &RunResult) -> String {
    let mut panels = Vec::new();
    for k in 0..6 {
        let ec = channel(&run.samples, |s| s.x_est[k]);
        let ee = channel(&run.samples, |s| s.x_est[6 + k]);
        let y = extent(ec.iter().chain(&ee).map(|p| p.1));
        let y_range = Some(y.map_or((-1.0, 1.0), |(a, b)| pad_range(a, b, 0.06)));
        let x_label = if k == 5 { "time [s]" } else { "" };
        let what = if k < 3 {
            format!("position p_{}", AXES[k])
        } else {
            let a = AXES[k - 3];
            format!("rotation r_{a} = sin(θ) ξ_{a}")
        };
        for (name, data) in [("Pose control error e_c", ec), ("Estimation error e_e", ee)] {
            panels.push(Panel {
                title: format!("{name}: {what}"),
                x_label: x_label.into(),
                y_label: error_label(k),
                lines: vec![Line::new(data, PALETTE[k % 3])],
                y_range,
                ..Panel::default()
            });
        }
    }
    render_runs(title, &[run], &mut panels, true, (2, 580, 230))
}

/// Figure 9: the estimated relative pose `gbar` (solid, in colour) against the planned
/// `g_cd` (dashed, black, drawn over it), as translation and rotation vector `xi theta`. The
/// two nearly coincide, so the lower row shows their difference `gbar - g_cd` in mm and
/// mrad (how closely, and with which lag, the estimate follows the plan).
pub fn fig9(title: &str, run: &RunResult) -> String {
    let s = &run.samples;
    let mut panels = Vec::new();
    for (offset, what, unit) in [(0, "position p", "[m]"), (3, "rotation vector ξθ", "[rad]")] {
        let short = if offset == 0 { "p" } else { "ξθ" };
        let (mut lines, colors) = triple(s, offset, |x| x.g_bar, |a| format!("{short}_{a}"));
        // The plan over the estimates, thin, so that where they coincide both show.
        for k in 0..3 {
            let mut l = Line::new(channel(s, |x| x.g_cd[offset + k]), INK).dashed();
            l.width = FRAME_WIDTH;
            lines.push(l);
        }
        let styles = vec![
            Key::line("estimate gbar (solid, colour)", INK, false),
            Key::line("plan g_cd (dashed, black)", INK, true),
        ];
        panels.push(Panel {
            title: format!("Estimated and planned {what}"),
            x_label: "time [s]".into(),
            y_label: format!("{short} {unit}"),
            lines,
            legend: vec![colors, styles],
            ..Panel::default()
        });
    }
    for (offset, what, unit) in [(0, "p", "[mm]"), (3, "ξθ", "[mrad]")] {
        let (lines, keys) = triple(
            s,
            offset,
            |x| core::array::from_fn(|i| 1e3 * (x.g_bar[i] - x.g_cd[i])),
            |a| format!("{what}_{a}"),
        );
        panels.push(Panel {
            title: format!("Estimate minus plan: {what}(gbar) - {what}(g_cd)"),
            x_label: "time [s]".into(),
            y_label: format!("{what}(gbar) - {what}(g_cd) {unit}"),
            lines,
            legend: vec![keys],
            ..Panel::default()
        });
    }
    render_runs(title, &[run], &mut panels, true, (2, 580, 440))
}

#[cfg(test)]
mod tests {
    use super::*;
    use pvfc::camera::Features;

    fn fake() -> RunResult {
        fake_with(4)
    }

    fn fake_with(points: usize) -> RunResult {
        let samples = (0..20)
            .map(|k| {
                let mut s = Sample {
                    t: k as f64 * 0.1,
                    x_norm: 1.0 / (1.0 + k as f64),
                    f: Features::zeros(points),
                    ..Sample::default()
                };
                for i in 0..s.f.len() {
                    s.f[i] = 10.0 * k as f64 + i as f64;
                }
                for i in 0..6 {
                    s.e_f[i] = (k as f64 * 0.3 + i as f64).sin();
                    s.g_bar[i] = 0.1 * i as f64 + 0.01 * k as f64;
                    s.g_cd[i] = 0.1 * i as f64 + 0.011 * k as f64;
                }
                for i in 0..12 {
                    s.x_est[i] = 1e-3 * (k as f64 + i as f64).cos();
                }
                s
            })
            .collect();
        RunResult {
            summary: crate::simulator::Summary::default(),
            samples,
            f_final: Features::zeros(points),
            goal_images: vec![(0.0, Features::zeros(points))],
        }
    }

    fn fov() -> Fov {
        Fov {
            x_min: -240.0,
            x_max: 240.0,
            y_min: -320.0,
            y_max: 320.0,
        }
    }

    fn all(r: &RunResult) -> Vec<String> {
        let fov = fov();
        vec![
            fig4("4", &[("a", r), ("b", r)]),
            fig5("5", &fov, r, r),
            fig6("6", r),
            fig8("8", r),
            fig9("9", r),
            fig10("10", &fov, r, r),
            image("image", &fov, r),
        ]
    }

    fn valid(svg: &str) {
        assert!(svg.starts_with("<svg"), "{}", &svg[..svg.len().min(200)]);
        assert!(svg.trim_end().ends_with("</svg>"));
        assert!(!svg.contains("NaN") && !svg.contains("inf"));
        assert!(!svg.contains("figure not drawn"));
    }

    #[test]
    fn every_figure_renders() {
        for svg in all(&fake()) {
            valid(&svg);
            assert!(svg.contains("<polyline"), "no line drawn");
        }
    }

    /// `fake()` as a run that failed at t = 2 s, the period after its last sample.
    fn stopped(samples: usize) -> RunResult {
        let mut r = fake();
        r.samples.truncate(samples);
        r.summary.failure_time = Some(2.0);
        r.summary.outcome = Some(crate::sweep::Outcome::SolverFailure);
        r
    }

    /// The SVG colour of the stop line, as plotters writes it.
    const STOP_STROKE: &str = "stroke=\"#B2182B\"";

    #[test]
    fn the_figures_of_a_failed_run_mark_where_it_stopped() {
        let svgs = all(&stopped(20));
        for svg in &svgs {
            valid(svg);
            assert!(
                svg.contains(">\nstopped at t = 2 s: solver_failure\n</text>"),
                "no stop under the title"
            );
        }
        // The time plots (Figures 4, 6, 8, 9) draw the stop as a line at t = 2 s and, where
        // they have a legend, name it there.
        for i in [0, 2, 3, 4] {
            assert!(svgs[i].contains(STOP_STROKE), "no stop line in figure {i}");
        }
        for svg in [&svgs[0], &svgs[2], &svgs[4]] {
            assert!(
                svg.contains("run stopped at t = 2 s: solver_failure"),
                "no key"
            );
        }
        // A run that completed has none of it.
        for svg in all(&fake()) {
            assert!(!svg.contains("stopped at") && !svg.contains(STOP_STROKE));
        }
    }

    #[test]
    fn a_run_of_one_sample_has_a_note_and_its_values_as_dots() {
        let note = "only 1 sample, at t = 0 s: too few for a line";
        for svg in all(&stopped(1)) {
            valid(&svg);
            assert!(svg.contains(note), "no note");
            assert!(svg.contains("<circle"), "no dot");
        }
        for svg in all(&fake()) {
            assert!(!svg.contains("too few for a line"));
        }
        // And one without a sample at all (which no run writes) says so, drawn as ever.
        for svg in all(&stopped(0)) {
            valid(&svg);
            assert!(svg.contains("no samples: nothing to draw"));
        }
    }

    #[test]
    fn figures_are_deterministic() {
        let (a, b) = (all(&fake()), all(&fake()));
        assert_eq!(a, b);
    }

    #[test]
    fn image_plots_show_the_fov_and_the_legend() {
        let r = fake();
        let fov = fov();
        for svg in [
            fig5("5", &fov, &r, &r),
            fig10("10", &fov, &r, &r),
            image("i", &fov, &r),
        ] {
            assert!(svg.contains("\nfield of view\n</text>"), "no FOV label");
            // The FOV outline: the widest black path of the FOV's line width; equal axis
            // scales keep its 480 x 640 shape.
            let needle = format!("stroke=\"#222222\" stroke-width=\"{FOV_WIDTH}\" points=\"");
            let spans: Vec<(i32, i32)> = svg
                .match_indices(&needle)
                .map(|(i, _)| {
                    let pts = &svg[i + needle.len()..];
                    let pts = &pts[..pts.find('"').unwrap_or(0)];
                    let xy: Vec<(i32, i32)> = pts
                        .split_whitespace()
                        .filter_map(|p| {
                            let (x, y) = p.split_once(',')?;
                            Some((x.parse().ok()?, y.parse().ok()?))
                        })
                        .collect();
                    let span = |f: fn(&(i32, i32)) -> i32| {
                        xy.iter().map(f).max().unwrap_or(0) - xy.iter().map(f).min().unwrap_or(0)
                    };
                    (span(|p| p.0), span(|p| p.1))
                })
                .collect();
            let &(w, h) = spans.iter().max().expect("no FOV outline");
            let aspect = f64::from(w) / f64::from(h);
            assert!((aspect - 0.75).abs() < 0.01, "FOV drawn {w} x {h}");
            for text in [
                "point 1",
                "point 4",
                "f(0), start",
                "f(g_cd_f), goal",
                "f(1.9 s), end",
                "f_x [px]",
                "f_y [px]",
            ] {
                assert!(svg.contains(text), "legend or axes lack {text}");
            }
        }
        let svg = fig5("5", &fov, &r, &r);
        for text in ["proposed (planner)", "constant target, ref. [13]"] {
            assert!(svg.contains(text), "legend lacks {text}");
        }
    }

    #[test]
    fn every_goal_of_a_tour_is_marked_and_named() {
        let mut r = fake();
        let image_of = |v: f64| Features::repeat(4, v);
        r.goal_images = vec![
            (0.0, image_of(10.0)),
            (1.5, image_of(50.0)),
            (3.0, image_of(90.0)),
        ];
        let fov = fov();
        for svg in [fig5("5", &fov, &r, &r), image("i", &fov, &r)] {
            valid(&svg);
            for text in ["goal 1 (t = 0 s)", "goal 2 (t = 1.5 s)", "goal 3 (t = 3 s)"] {
                assert!(svg.contains(text), "legend lacks {text}");
            }
            assert!(
                !svg.contains("f(g_cd_f), goal"),
                "a tour has no single goal"
            );
            // Each goal's number beside each of its four crosses, and beside its legend key.
            for k in ["1", "2", "3"] {
                let numbers = svg.matches(&format!(">\n{k}\n</text>")).count();
                assert!(numbers >= 5, "goal {k}: {numbers} numbers");
            }
        }
    }

    #[test]
    fn a_tour_marks_only_the_goals_it_took_and_names_the_others() {
        let fov = fov();
        let image_of = |v: f64| Features::repeat(4, v);
        let mut r = fake();
        r.goal_images = vec![(0.0, image_of(10.0)), (1.2, image_of(50.0))];
        r.summary.waypoints_not_taken = 1;
        let svg = image("i", &fov, &r);
        valid(&svg);
        for text in [
            "goal 1 (t = 0 s)",
            "goal 2 (t = 1.2 s)",
            "goal 3 never taken, not marked",
        ] {
            assert!(svg.contains(text), "legend lacks {text}");
        }
        assert!(!svg.contains(">\n3\n</text>"), "goal 3 is not marked");
        // One goal taken of four: numbered as a tour's first, the rest named together.
        r.goal_images.truncate(1);
        r.summary.waypoints_not_taken = 3;
        let svg = image("i", &fov, &r);
        valid(&svg);
        assert!(svg.contains("goal 1 (t = 0 s)"), "a numbered goal 1");
        assert!(svg.contains("goals 2 to 4 never taken, not marked"));
        assert!(
            !svg.contains("f(g_cd_f), goal"),
            "a tour has no single goal"
        );
    }

    #[test]
    fn image_plots_follow_the_point_count() {
        let fov = fov();
        for (n, keys, absent) in [
            (3, vec!["point 1", "point 3"], "point 4"),
            (8, vec!["point 1", "point 8"], "point 9"),
            (16, vec!["points 1, 9", "points 8, 16"], "point 1<"),
        ] {
            let r = fake_with(n);
            let svg = image("i", &fov, &r);
            valid(&svg);
            for k in keys {
                assert!(svg.contains(k), "{n} points: legend lacks {k}");
            }
            assert!(!svg.contains(absent), "{n} points: legend has {absent}");
            // One trajectory per point, one goal cross per point.
            let goal_crosses = svg.matches("#000000").count();
            assert!(goal_crosses >= n, "{n} points: {goal_crosses} black marks");
        }
    }

    #[test]
    fn fig4_names_each_law_and_what_x_is_measured_against() {
        let mut a = fake();
        a.summary.controller = "rhc".into();
        a.summary.planner = "on".into();
        a.summary.horizon = Some(0.04);
        let mut b = fake();
        b.summary.controller = "passivity".into();
        b.summary.planner = "off".into();
        let svg = fig4(
            "Fig. 4: norm of the state",
            &[("proposed", &a), ("passivity", &b)],
        );
        // The caption says what the title does not.
        assert_eq!(svg.to_lowercase().matches("norm of the state").count(), 1);
        for text in [
            "|x| from the true (not estimated) errors, log scale",
            "proposed: RHC, T = 0.04 s; |x| against the plan g_cd(t)",
            "passivity: passivity-based law; |x| against the final g_cd_f",
            "time [s]",
            "\n1e-",
        ] {
            assert!(svg.contains(text), "fig. 4 lacks {text}");
        }
    }

    /// The texts of an SVG's `<text>` elements, in order.
    fn texts(svg: &str) -> Vec<String> {
        svg.split("<text")
            .skip(1)
            .filter_map(|t| Some(t.split_once('>')?.1.split_once("</text>")?.0.trim().into()))
            .collect()
    }

    #[test]
    fn a_path_another_runs_along_is_drawn_wide_under_it() {
        let fov = fov();
        // Points 1 and 2 apart, points 3 and 4 moving along the same line f_y = 0.
        let mut r = fake_with(4);
        for (k, s) in r.samples.iter_mut().enumerate() {
            let k = k as f64;
            let at = [
                (-100.0, 100.0 + k),
                (100.0, -100.0 - k),
                (-40.0 + 4.0 * k, 0.0),
            ];
            for (i, (x, y)) in at.into_iter().chain([(-60.0 + 4.0 * k, 0.0)]).enumerate() {
                s.f[2 * i] = x;
                s.f[2 * i + 1] = y;
            }
        }
        let svg = image("i", &fov, &r);
        let wide = format!("stroke-width=\"{WIDE_LINE_WIDTH}\" points=");
        assert_eq!(svg.matches(&wide).count(), 1, "point 3 drawn wide");
        let green = format!(
            "stroke=\"#{:02X}{:02X}{:02X}\" stroke-width=\"{WIDE_LINE_WIDTH}\"",
            PALETTE[2].0, PALETTE[2].1, PALETTE[2].2
        );
        assert!(svg.contains(&green), "the wide one is point 3's");
        assert!(svg.contains("a wide line runs under"));
        // Apart: all lines alike, no note.
        for s in &mut r.samples {
            s.f[7] = 50.0;
        }
        let svg = image("i", &fov, &r);
        assert!(!svg.contains(&wide) && !svg.contains("a wide line runs under"));
        assert!(overlaps(&[(0.0, 0.0); 20], &[(0.5, 0.5); 20], 1.0));
        assert!(!overlaps(&[(0.0, 0.0); 20], &[(5.0, 0.0); 20], 1.0));
    }

    #[test]
    fn long_notes_wrap_under_their_own_panel() {
        let note = "completed runs only, quarter-decade bins; dashed: receding-horizon law; \
                    identical errors draw one line over another"
            .to_string();
        let panel = || Panel {
            title: "p".into(),
            lines: vec![Line::new(vec![(0.0, 0.0), (1.0, 1.0)], INK)],
            legend: vec![vec![Key::Note(note.clone())]],
            ..Panel::default()
        };
        let svg = render("t", &[panel(), panel()], 2, 320, 300);
        let pieces: Vec<String> = texts(&svg)
            .into_iter()
            .filter(|t| note.contains(t.as_str()) && t.len() > 2)
            .collect();
        assert!(
            pieces.len() >= 4,
            "two panels, two lines or more each: {pieces:?}"
        );
        assert_eq!(pieces[..pieces.len() / 2].join(" "), note);
        // Each line fits the panel: at 12 px, no more than 320 px of text.
        assert!(pieces.iter().all(|t| t.chars().count() < 48), "{pieces:?}");
    }

    #[test]
    fn a_given_tick_step_labels_every_bar() {
        let p = Panel {
            lines: vec![Line::new(vec![(1.0, 0.0), (6.0, 1.0)], INK)],
            x_range: Some((0.4, 6.6)),
            x_step: Some(1.0),
            ..Panel::default()
        };
        let t = texts(&render("t", &[p], 1, 640, 400));
        for k in 1..=6 {
            assert!(t.contains(&k.to_string()), "no tick {k}: {t:?}");
        }
    }

    #[test]
    fn rotation_errors_are_labelled_as_what_they_are() {
        let r = fake();
        for svg in [fig6("6", &r), fig8("8", &r)] {
            assert!(svg.contains("sin(θ) ξ"));
            assert!(!svg.contains("sk(R_f)^vee"));
        }
        let svg = fig9("9", &r);
        for text in ["Estimate minus plan", "plan g_cd (dashed, black)", "[mrad]"] {
            assert!(svg.contains(text), "fig. 9 lacks {text}");
        }
    }

    #[test]
    fn non_finite_samples_break_the_line() {
        let mut r = fake();
        for (k, s) in r.samples.iter_mut().enumerate() {
            s.phi = f64::NAN;
            if k % 5 == 2 {
                s.x_norm = f64::NAN;
                s.f[0] = f64::INFINITY;
                s.e_f[1] = f64::NAN;
                s.x_est[0] = f64::NAN;
                s.g_bar[2] = f64::NAN;
            }
            if k == 7 {
                s.x_norm = 0.0;
            }
        }
        for svg in all(&r) {
            valid(&svg);
        }
        // |x| is cut at the three NaN samples and the zero: more pieces than runs.
        let svg = fig4("4", &[("a", &r)]);
        assert!(svg.matches("<polyline").count() > 4);
    }

    #[test]
    fn clipping_keeps_lines_in_the_view() {
        let pieces = pieces(
            &[(-2.0, 0.0), (0.0, 0.0), (2.0, 0.0), (2.0, 3.0), (0.0, 0.5)],
            false,
            (-1.0, 1.0),
            (-1.0, 1.0),
        );
        assert_eq!(pieces.len(), 2, "{pieces:?}");
        assert_eq!(pieces[0], vec![(-1.0, 0.0), (0.0, 0.0), (1.0, 0.0)]);
        assert_eq!(pieces[1].last(), Some(&(0.0, 0.5)));
    }

    #[test]
    fn ticks_are_round_and_inside() {
        assert_eq!(
            ticks(-0.23, 1.7, nice_step(-0.23, 1.7, 5)),
            vec![0.0, 0.5, 1.0, 1.5]
        );
        assert_eq!(
            ticks(-240.0, 240.0, nice_step(-240.0, 240.0, 6)),
            vec![-200.0, -100.0, 0.0, 100.0, 200.0]
        );
        assert_eq!(num(1e-5), "1e-5");
        assert_eq!(num(1.9000000000000001), "1.9");
        let labels: Vec<String> = [-0.001, -0.0005, 0.0, 0.0005]
            .iter()
            .map(|&v| tick_label(v, 0.0005))
            .collect();
        assert_eq!(labels, ["-0.0010", "-0.0005", "0", "0.0005"]);
        assert_eq!(tick_label(1.5, 0.5), "1.5");
        assert_eq!(tick_label(200.0, 100.0), "200");
        assert_eq!(tick_label(3e-5, 1e-5), "3e-5");
        assert_eq!(decade(1e-17), "1e-17");
        assert_eq!(decade(1.0), "1");
    }
}
