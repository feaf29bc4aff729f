//! Figures of a sweep ([`crate::sweep`]): the success rate per scheme, histograms of the
//! final errors, and the start of every sample against its outcome; and of a parameter
//! study ([`crate::study`]): the final errors against a key's value, marked the same way.
//!
//! Drawn with the paper figures' plotting code ([`crate::figures`]'s panels, lines, marks
//! and legends on `plotters`), so they look alike and identical sweeps give identical
//! files.

use plotters::style::RGBColor;

use crate::figures::{INK, Key, Line, Mark, PALETTE, Panel, Shape, render};
use crate::scenario::LawKind;
use crate::sweep::{Outcome, ReferenceKind, Scheme, Sweep};
use crate::text;

/// Histogram bins of `log10` of a final error: quarter decades over the whole decades the
/// values span.
const BINS_PER_DECADE: f64 = 4.0;

/// Grey of the tolerance lines.
const TOLERANCE: RGBColor = RGBColor(0x88, 0x88, 0x88);

/// A scheme's colour names the reference; the receding-horizon law is drawn dashed.
fn scheme_color(sch: &Scheme) -> RGBColor {
    match sch.reference {
        ReferenceKind::Constant => PALETTE[0],
        ReferenceKind::Image => PALETTE[1],
        ReferenceKind::Hybrid => PALETTE[2],
    }
}

fn scheme_line(sch: &Scheme, points: Vec<(f64, f64)>) -> Line {
    let l = Line::new(points, scheme_color(sch));
    if sch.law == LawKind::Rhc {
        l.dashed()
    } else {
        l
    }
}

fn scheme_key(sch: &Scheme) -> Key {
    Key::line(sch.label(), scheme_color(sch), sch.law == LawKind::Rhc)
}

/// The figures: `(file name, SVG)`.
pub fn figures(s: &Sweep) -> Vec<(String, String)> {
    vec![
        ("success_rate.svg".into(), success_rate(s)),
        ("final_error.svg".into(), final_error(s)),
        ("start_outcome.svg".into(), start_outcome(s)),
    ]
}

fn title(s: &Sweep, what: &str) -> String {
    format!(
        "{what}: sweep of {}, {}, seed {}",
        s.scenario,
        text::count(s.draws.samples.len(), "sample", "samples"),
        s.seed
    )
}

/// The outline of a bar from `y = 0` to `top` centred on `x`, as a closed line.
fn bar(x: f64, top: f64) -> Vec<(f64, f64)> {
    let (a, b) = (x - 0.35, x + 0.35);
    vec![(a, 0.0), (a, top), (b, top), (b, 0.0), (a, 0.0)]
}

/// A vertical interval from `lo` to `hi` at `x`, with short caps at both ends.
fn whisker(x: f64, lo: f64, hi: f64) -> Vec<(f64, f64)> {
    let (a, b) = (x - 0.12, x + 0.12);
    vec![(a, lo), (b, lo), (x, lo), (x, hi), (a, hi), (b, hi)]
}

/// Bars of the success rate (with its 95 % interval) and of the FOV-violation rate per
/// scheme.
fn success_rate(s: &Sweep) -> String {
    let reports = s.reports();
    let n = reports.len();
    let runs = |k: usize| reports[k].runs.max(1) as f64;
    // `interval`: the success rate's 95 % interval, drawn as a whisker on its bar.
    let panel = |what: &str, rate: &dyn Fn(usize) -> f64, interval: bool| {
        let mut lines: Vec<Line> = s
            .schemes
            .iter()
            .enumerate()
            .map(|(k, sch)| scheme_line(sch, bar(k as f64 + 1.0, rate(k))))
            .collect();
        if interval {
            lines.extend(reports.iter().enumerate().filter_map(|(k, r)| {
                let [lo, hi] = r.success_interval?;
                Some(Line::new(whisker(k as f64 + 1.0, lo, hi), INK))
            }));
        }
        let notes = reports
            .iter()
            .enumerate()
            .map(|(k, r)| {
                let range = match (interval, r.success_interval) {
                    (true, Some([lo, hi])) => {
                        format!(" [{:.1}, {:.1}]", 100.0 * lo, 100.0 * hi)
                    }
                    _ => String::new(),
                };
                Key::Note(format!(
                    "{}: {} {:.1} %{range} ({} of {} {} {}, {} {} the FOV)",
                    k + 1,
                    r.scheme,
                    100.0 * rate(k),
                    r.successes,
                    r.runs,
                    text::noun(r.runs, "run", "runs"),
                    text::noun(r.successes, "succeeds", "succeed"),
                    r.fov_violations,
                    text::noun(r.fov_violations, "leaves", "leave")
                ))
            })
            .collect();
        Panel {
            title: what.into(),
            x_label: "scheme (numbered below)".into(),
            y_label: "fraction of runs".into(),
            lines,
            x_range: Some((0.4, n as f64 + 0.6)),
            y_range: Some((0.0, 1.1)),
            // One labelled tick under each bar, its number in the notes below.
            x_step: Some(1.0),
            legend: vec![notes],
            ..Panel::default()
        }
    };
    let panels = [
        panel(
            "Success rate, 95 % interval (converged, in view, no stall, no failure)",
            &|k| reports[k].successes as f64 / runs(k),
            true,
        ),
        panel(
            "Runs in which a feature left the FOV",
            &|k| reports[k].fov_violations as f64 / runs(k),
            false,
        ),
    ];
    render(&title(s, "Success rate per scheme"), &panels, 2, 640, 560)
}

/// Step line of a histogram of `log10 v` over `[lo, hi]` (decades) of the finite values;
/// zeros and values below count in the first bin, values above in the last.
fn histogram(values: impl Iterator<Item = f64>, lo: f64, hi: f64) -> Vec<(f64, f64)> {
    let bins = (((hi - lo) * BINS_PER_DECADE) as usize).max(1);
    let mut counts = vec![0usize; bins];
    for v in values.filter(|v| v.is_finite()) {
        let l = if v > 0.0 { v.log10() } else { lo };
        let b = ((l - lo) * BINS_PER_DECADE).floor();
        let b = if b.is_nan() {
            0.0
        } else {
            b.clamp(0.0, (bins - 1) as f64)
        };
        counts[b as usize] += 1;
    }
    let mut pts = Vec::with_capacity(2 * bins + 2);
    for (b, &c) in counts.iter().enumerate() {
        let x0 = lo + b as f64 / BINS_PER_DECADE;
        pts.push((x0, c as f64));
        pts.push((x0 + 1.0 / BINS_PER_DECADE, c as f64));
    }
    pts
}

/// Histograms of the final position and rotation errors of the completed runs, per scheme,
/// with the success tolerances.
fn final_error(s: &Sweep) -> String {
    let panel =
        |what: &str, unit: &str, scale: f64, tol: f64, get: &dyn Fn(usize, usize) -> f64| {
            let t = (scale * tol).log10();
            let all = || {
                (0..s.records.len())
                    .flat_map(move |i| (0..s.schemes.len()).map(move |k| scale * get(i, k)))
                    .filter(|v| v.is_finite() && *v > 0.0)
                    .map(f64::log10)
            };
            let lo = all().fold(t, f64::min).floor().max(-16.0);
            let hi = all().fold(t, f64::max).ceil().min(16.0).max(lo + 1.0);
            let mut lines: Vec<Line> = s
                .schemes
                .iter()
                .enumerate()
                .map(|(k, sch)| {
                    let vals = (0..s.records.len()).map(|i| scale * get(i, k));
                    scheme_line(sch, histogram(vals, lo, hi))
                })
                .collect();
            let top = lines
                .iter()
                .flat_map(|l| l.points.iter().map(|p| p.1))
                .fold(1.0, f64::max);
            lines.push(Line::new(vec![(t, 0.0), (t, top)], TOLERANCE).dashed());
            let mut keys: Vec<Key> = s.schemes.iter().map(scheme_key).collect();
            keys.push(Key::line("success tolerance", TOLERANCE, true));
            Panel {
                title: what.into(),
                x_label: format!("log10 final error [{unit}]"),
                y_label: "runs".into(),
                lines,
                x_range: Some((lo, hi)),
                y_range: Some((0.0, 1.05 * top)),
                legend: vec![
                    keys,
                    vec![
                    Key::Note(
                        "completed runs only, quarter-decade bins; dashed: receding-horizon law"
                            .into(),
                    ),
                    Key::Note(
                        "identical errors draw one line over another (with the planner and an \
                         exact estimate both laws follow the plan alike)"
                            .into(),
                    ),
                ],
                ],
                ..Panel::default()
            }
        };
    let tol = &s.config;
    let panels = [
        panel(
            "Final position error |p(g_cd_f^-1 g_co)|",
            "mm",
            1e3,
            tol.position_tolerance,
            &|i, k| s.records[i][k].final_position_error,
        ),
        panel(
            "Final rotation error",
            "deg",
            1.0,
            tol.rotation_tolerance_deg,
            &|i, k| s.records[i][k].final_rotation_error_deg,
        ),
    ];
    render(&title(s, "Final errors"), &panels, 2, 640, 560)
}

/// How an outcome is marked: success green dots, not converged blue squares, stalls
/// orange squares, FOV violations red crosses, run failures black crosses.
fn marker_style(o: Outcome) -> (Shape, RGBColor) {
    match o {
        Outcome::Success => (Shape::Dot, PALETTE[2]),
        Outcome::NotConverged => (Shape::Square, PALETTE[0]),
        Outcome::Stall => (Shape::Square, PALETTE[4]),
        Outcome::FovViolation => (Shape::Cross, PALETTE[1]),
        _ => (Shape::Cross, INK),
    }
}

/// One panel per scheme: each sample's start (angle and distance to the target) marked by
/// its outcome.
fn start_outcome(s: &Sweep) -> String {
    let starts: Vec<(f64, f64)> = s
        .draws
        .samples
        .iter()
        .map(|d| {
            let (dist, angle) = s.start_offset(d);
            (angle, dist)
        })
        .collect();
    let range = |f: &dyn Fn(&(f64, f64)) -> f64| {
        let (lo, hi) = starts
            .iter()
            .map(f)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            });
        if lo.is_finite() && hi > lo {
            let pad = 0.05 * (hi - lo);
            Some((lo - pad, hi + pad))
        } else if lo.is_finite() {
            Some((lo - 1.0, lo + 1.0))
        } else {
            None
        }
    };
    let (xr, yr) = (range(&|p| p.0), range(&|p| p.1));
    let panels: Vec<Panel> = s
        .schemes
        .iter()
        .enumerate()
        .zip(s.reports())
        .map(|((k, sch), report)| {
            let marks = starts
                .iter()
                .zip(&s.records)
                .map(|(&at, r)| {
                    let (shape, color) = marker_style(r[k].outcome);
                    Mark { at, shape, color }
                })
                .collect();
            let count = |o: Outcome| report.outcomes.get(o.name()).copied().unwrap_or(0);
            let key = |text: String, o: Outcome| {
                let (shape, color) = marker_style(o);
                Key::Mark { text, shape, color }
            };
            Panel {
                title: sch.label(),
                x_label: "start angle to g_cd_f [deg]".into(),
                y_label: "start distance to g_cd_f [m]".into(),
                marks,
                x_range: xr,
                y_range: yr,
                legend: vec![vec![
                    key(
                        format!("success {}", count(Outcome::Success)),
                        Outcome::Success,
                    ),
                    key(
                        format!("not converged {}", count(Outcome::NotConverged)),
                        Outcome::NotConverged,
                    ),
                    key(format!("stall {}", count(Outcome::Stall)), Outcome::Stall),
                    key(
                        format!("FOV violation {}", count(Outcome::FovViolation)),
                        Outcome::FovViolation,
                    ),
                    key(
                        format!("run failure {}", report.run_failures),
                        Outcome::SolverFailure,
                    ),
                ]],
                ..Panel::default()
            }
        })
        .collect();
    let cols = if panels.len() > 4 { 3 } else { 2 };
    render(&title(s, "Start against outcome"), &panels, cols, 560, 480)
}

/// The colours of a study figure's series: first those no outcome marker has
/// ([`marker_style`]), then the others.
const SERIES_COLORS: [usize; 8] = [3, 5, 6, 7, 0, 1, 2, 4];

/// The most combinations of the other keys a study figure draws as lines of their own:
/// one per colour of the palette.
const MAX_SERIES: usize = SERIES_COLORS.len();

/// One point of a study's figure ([`against_key`]).
pub(crate) struct StudyPoint<'a> {
    /// The key's value.
    pub(crate) value: f64,
    /// Which combination of the other varied keys' values the point has (an index into
    /// [`against_key`]'s labels).
    pub(crate) series: usize,
    /// The run's outcome (its marker) and its name as the study writes it.
    pub(crate) outcome: (Outcome, &'a str),
    /// Final position error (m).
    pub(crate) position: f64,
    /// Final rotation error (degrees).
    pub(crate) rotation_deg: f64,
}

/// `pvfc study`'s figure for one numeric key: every point's final position and rotation
/// errors against the key's value (log scale; a zero or a failed run's error is not drawn),
/// marked by outcome as in the sweep's start-outcome figure. Points that differ only in the
/// other keys share a column; when other keys vary, a thin line per combination of their
/// values (`labels`, one per series) joins its points in the key's order, so that each
/// column's points can be told apart, up to [`MAX_SERIES`] combinations (more would be
/// colours no one can tell apart: the legend then says how many share each column).
pub(crate) fn against_key(
    title: &str,
    key: &str,
    points: &[StudyPoint<'_>],
    labels: &[String],
) -> String {
    let mut names: Vec<(Outcome, &str, usize)> = Vec::new();
    for p in points {
        match names.iter_mut().find(|(_, n, _)| *n == p.outcome.1) {
            Some(entry) => entry.2 += 1,
            None => names.push((p.outcome.0, p.outcome.1, 1)),
        }
    }
    let legend: Vec<Key> = names
        .iter()
        .map(|&(o, name, n)| {
            let (shape, color) = marker_style(o);
            Key::Mark {
                text: format!("{} {n}", name.replace('_', " ")),
                shape,
                color,
            }
        })
        .collect();
    let joined = labels.len() > 1 && labels.len() <= MAX_SERIES;
    let mut legend = vec![legend];
    if joined {
        legend.push(
            labels
                .iter()
                .enumerate()
                .map(|(i, l)| Key::line(l.clone(), PALETTE[SERIES_COLORS[i]], false))
                .collect(),
        );
    } else if labels.len() > 1 {
        legend.push(vec![Key::Note(format!(
            "{} combinations of the other keys share each column",
            labels.len()
        ))]);
    }
    // A series' line through the points a log axis can show, in the key's order.
    let series_lines = |get: &dyn Fn(&StudyPoint<'_>) -> f64| -> Vec<Line> {
        if !joined {
            return Vec::new();
        }
        (0..labels.len())
            .map(|i| {
                let mut at: Vec<(f64, f64)> = points
                    .iter()
                    .filter(|p| p.series == i)
                    .map(|p| (p.value, get(p)))
                    .filter(|&(_, y)| y > 0.0 && y.is_finite())
                    .collect();
                at.sort_by(|a, b| a.0.total_cmp(&b.0));
                Line {
                    width: 1,
                    ..Line::new(at, PALETTE[SERIES_COLORS[i]])
                }
            })
            .collect()
    };
    let panel = |what: &str, unit: &str, get: &dyn Fn(&StudyPoint<'_>) -> f64| Panel {
        title: what.into(),
        x_label: key.into(),
        y_label: format!("final error [{unit}]"),
        lines: series_lines(get),
        marks: points
            .iter()
            .map(|p| {
                let (shape, color) = marker_style(p.outcome.0);
                Mark {
                    at: (p.value, get(p)),
                    shape,
                    color,
                }
            })
            .collect(),
        log_y: true,
        legend: legend.clone(),
        ..Panel::default()
    };
    let panels = [
        panel("Final position error |p(g_cd_f^-1 g_co)|", "mm", &|p| {
            1e3 * p.position
        }),
        panel("Final rotation error", "deg", &|p| p.rotation_deg),
    ];
    render(title, &panels, 2, 560, 480)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn points(series: usize) -> Vec<StudyPoint<'static>> {
        (0..series)
            .flat_map(|i| {
                (1..=3).map(move |v| StudyPoint {
                    value: f64::from(v),
                    series: i,
                    outcome: (Outcome::Success, "success"),
                    position: 1e-3 * f64::from(v) * (i as f64 + 1.0),
                    rotation_deg: 0.1,
                })
            })
            .collect()
    }

    /// The stroke of series `i`'s line, as the SVG writes it.
    fn stroke(i: usize) -> String {
        let RGBColor(r, g, b) = PALETTE[SERIES_COLORS[i]];
        format!("stroke=\"#{r:02X}{g:02X}{b:02X}\"")
    }

    #[test]
    fn each_combination_of_the_other_keys_is_a_line_with_its_label() {
        let labels = vec!["rhc.n = 5".to_string(), "rhc.n = 10".to_string()];
        let svg = against_key("t", "weights.rho", &points(2), &labels);
        for (i, label) in labels.iter().enumerate() {
            assert!(svg.contains(label.as_str()), "{label} not in the legend");
            assert!(svg.contains(&stroke(i)), "no line of series {i}");
        }
        // One series: no series lines, no labels.
        let svg = against_key("t", "weights.rho", &points(1), &[String::new()]);
        assert!(!svg.contains(&stroke(0)) && !svg.contains(&stroke(1)));
        // More combinations than colours: no lines; the legend says how many share a column.
        let many: Vec<String> = (0..=MAX_SERIES).map(|i| format!("rhc.n = {i}")).collect();
        let svg = against_key("t", "weights.rho", &points(many.len()), &many);
        assert!(svg.contains("9 combinations of the other keys share each column"));
        assert!(!svg.contains("rhc.n = 0"));
    }
}
