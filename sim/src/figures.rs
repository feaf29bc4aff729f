//! The paper's figures, drawn from recorded runs: 4 (`|x|`), 5 and 10 (image trajectories
//! with the field of view, proposed against ref. \[13\]), 6 (pose error against `g_cd_f`),
//! 8 (pose control and estimation errors) and 9 (estimated against planned pose).
//!
//! Image plots use the image coordinates as they are (`f_x` to the right, `f_y` up), with
//! equal scales on both axes so the FOV rectangle keeps its shape.

use pvfc::camera::{Fov, N_POINTS};

use crate::record::Sample;
use crate::simulator::RunResult;
use crate::svg::{Marker, PALETTE, Plot, Rect, Series, Shape, render};

const AXES: [&str; 3] = ["x", "y", "z"];

fn channel(samples: &[Sample], get: impl Fn(&Sample) -> f64) -> Vec<(f64, f64)> {
    samples.iter().map(|s| (s.t, get(s))).collect()
}

/// Figure 4: `|x|` over time for each labelled run (log scale: with the planner and an exact
/// start, `|x|` stays at rounding level, which a linear axis would hide).
pub fn fig4(title: &str, runs: &[(&str, &RunResult)]) -> String {
    let series = runs
        .iter()
        .enumerate()
        .map(|(i, (label, r))| {
            let s = Series::new(*label, channel(&r.samples, |s| s.x_norm), PALETTE[i]);
            if i == 0 { s } else { s.dashed() }
        })
        .collect();
    let plot = Plot {
        title: "Norm of the state |x| (true errors)".into(),
        x_label: "time [s]".into(),
        y_label: "|x|".into(),
        series,
        log_y: true,
        ..Plot::default()
    };
    render(title, &[plot], 1, 720.0, 420.0)
}

fn image_plot(title: &str, fov: &Fov, runs: &[(&RunResult, bool)], goal: &RunResult) -> Plot {
    let mut series = Vec::new();
    let mut markers = Vec::new();
    for &(run, dashed) in runs {
        for i in 0..N_POINTS {
            let pts: Vec<(f64, f64)> = run
                .samples
                .iter()
                .map(|s| (s.f[2 * i], s.f[2 * i + 1]))
                .collect();
            let color = PALETTE[i % PALETTE.len()];
            if let (Some(&a), Some(&b)) = (pts.first(), pts.last()) {
                markers.push(Marker {
                    x: a.0,
                    y: a.1,
                    shape: Shape::Circle,
                    color: color.into(),
                });
                markers.push(Marker {
                    x: b.0,
                    y: b.1,
                    shape: Shape::Square,
                    color: color.into(),
                });
            }
            let label = if dashed {
                String::new()
            } else {
                format!("point {}", i + 1)
            };
            let s = Series::new(label, pts, color);
            series.push(if dashed { s.dashed() } else { s });
        }
    }
    for i in 0..N_POINTS {
        markers.push(Marker {
            x: goal.f_final[2 * i],
            y: goal.f_final[2 * i + 1],
            shape: Shape::Cross,
            color: "#000".into(),
        });
    }
    let (w, h) = (fov.x_max - fov.x_min, fov.y_max - fov.y_min);
    let m = 0.12 * w.max(h);
    Plot {
        title: title.into(),
        x_label: "f_x [px]".into(),
        y_label: "f_y [px]".into(),
        series,
        rects: vec![Rect {
            x0: fov.x_min,
            x1: fov.x_max,
            y0: fov.y_min,
            y1: fov.y_max,
            label: "field of view".into(),
        }],
        markers,
        equal_aspect: true,
        x_range: Some((fov.x_min - m, fov.x_max + m)),
        y_range: Some((fov.y_min - m, fov.y_max + m)),
        ..Plot::default()
    }
}

/// Figure 5: image trajectories of the proposed scheme (solid) and of ref. \[13\]'s constant
/// target (dashed) in one panel with the FOV rectangle.
pub fn fig5(title: &str, fov: &Fov, proposed: &RunResult, previous: &RunResult) -> String {
    let mut p = image_plot(
        "Image feature trajectories",
        fov,
        &[(proposed, false), (previous, true)],
        proposed,
    );
    p.notes = vec![
        "solid: proposed (planner); dashed: constant target, ref. [13]".into(),
        "dot: f(0); square: f at the end; cross: f(g_cd_f)".into(),
    ];
    render(title, &[p], 1, 640.0, 820.0)
}

/// Image trajectories of one run with the FOV rectangle.
pub fn image(title: &str, fov: &Fov, run: &RunResult) -> String {
    let mut p = image_plot("Image feature trajectories", fov, &[(run, false)], run);
    p.notes = vec!["dot: f(0); square: f at the end; cross: f(g_cd_f)".into()];
    render(title, &[p], 1, 640.0, 760.0)
}

/// Figure 10: image trajectories of ref. \[13\] (top) and of the proposed scheme (bottom).
pub fn fig10(title: &str, fov: &Fov, previous: &RunResult, proposed: &RunResult) -> String {
    let mut top = image_plot(
        "Constant target, ref. [13]",
        fov,
        &[(previous, false)],
        previous,
    );
    top.notes = vec!["dot: f(0); square: f at the end; cross: f(g_cd_f)".into()];
    let mut bottom = image_plot("Proposed (planner)", fov, &[(proposed, false)], proposed);
    bottom.notes = top.notes.clone();
    render(title, &[top, bottom], 1, 720.0, 470.0)
}

/// Reads one 6-vector signal of a sample.
type Accessor = fn(&Sample) -> &[f64; 6];

fn six_panels(
    samples: &[Sample],
    pairs: &[(&str, &str, usize, Accessor)],
    y_units: [&str; 2],
    dashed_second: Option<Accessor>,
) -> Vec<Plot> {
    let mut plots = Vec::new();
    for &(title, what, offset, get) in pairs {
        let mut series = Vec::new();
        for (k, axis) in AXES.iter().enumerate() {
            let i = offset + k;
            series.push(Series::new(
                format!("{what} {axis}"),
                channel(samples, |s| get(s)[i]),
                PALETTE[k],
            ));
            if let Some(other) = dashed_second {
                series.push(
                    Series::new(
                        format!("desired {axis}"),
                        channel(samples, |s| other(s)[i]),
                        PALETTE[k],
                    )
                    .dashed(),
                );
            }
        }
        plots.push(Plot {
            title: title.into(),
            x_label: "time [s]".into(),
            y_label: y_units[offset / 3].into(),
            series,
            ..Plot::default()
        });
    }
    plots
}

/// Figure 6: the pose error `e(g_cd_f^-1 g_co)` against the final desired pose.
pub fn fig6(title: &str, run: &RunResult) -> String {
    fn ef(s: &Sample) -> &[f64; 6] {
        &s.e_f
    }
    let plots = six_panels(
        &run.samples,
        &[
            ("Position error p_f", "p", 0, ef),
            ("Rotation error sk(R_f)^vee", "r", 3, ef),
        ],
        ["[m]", "[-]"],
        None,
    );
    render(title, &plots, 2, 560.0, 400.0)
}

/// Figure 8: pose control error `e_c` (left) and estimation error `e_e` (right), as the
/// observer sees them.
pub fn fig8(title: &str, run: &RunResult) -> String {
    let mut ec: Vec<[f64; 6]> = Vec::with_capacity(run.samples.len());
    let mut ee: Vec<[f64; 6]> = Vec::with_capacity(run.samples.len());
    for s in &run.samples {
        let mut a = [0.0; 6];
        let mut b = [0.0; 6];
        a.copy_from_slice(&s.x_est[..6]);
        b.copy_from_slice(&s.x_est[6..]);
        ec.push(a);
        ee.push(b);
    }
    let series = |data: &[[f64; 6]], offset: usize, name: &str| -> Vec<Series> {
        AXES.iter()
            .enumerate()
            .map(|(k, axis)| {
                Series::new(
                    format!("{name} {axis}"),
                    run.samples
                        .iter()
                        .zip(data)
                        .map(|(s, d)| (s.t, d[offset + k]))
                        .collect(),
                    PALETTE[k],
                )
            })
            .collect()
    };
    let panel = |t: &str, y: &str, s: Vec<Series>| Plot {
        title: t.into(),
        x_label: "time [s]".into(),
        y_label: y.into(),
        series: s,
        ..Plot::default()
    };
    let plots = vec![
        panel(
            "Pose control error: position p_ec",
            "[m]",
            series(&ec, 0, "p"),
        ),
        panel(
            "Estimation error: position p_ee",
            "[m]",
            series(&ee, 0, "p"),
        ),
        panel(
            "Pose control error: rotation r_ec",
            "[-]",
            series(&ec, 3, "r"),
        ),
        panel(
            "Estimation error: rotation r_ee",
            "[-]",
            series(&ee, 3, "r"),
        ),
    ];
    render(title, &plots, 2, 560.0, 380.0)
}

/// Figure 9: the estimated relative pose `gbar` (solid) against the planned `g_cd` (dashed),
/// as translation and rotation vector.
pub fn fig9(title: &str, run: &RunResult) -> String {
    fn bar(s: &Sample) -> &[f64; 6] {
        &s.g_bar
    }
    fn cd(s: &Sample) -> &[f64; 6] {
        &s.g_cd
    }
    let plots = six_panels(
        &run.samples,
        &[
            (
                "Estimated position (solid) and desired (dashed)",
                "p",
                0,
                bar,
            ),
            (
                "Estimated rotation vector (solid) and desired (dashed)",
                "xi theta",
                3,
                bar,
            ),
        ],
        ["[m]", "[rad]"],
        Some(cd),
    );
    render(title, &plots, 2, 560.0, 420.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use pvfc::camera::Features;

    fn fake() -> RunResult {
        let samples = (0..20)
            .map(|k| {
                let mut s = Sample {
                    t: k as f64 * 0.1,
                    x_norm: 1.0 / (1.0 + k as f64),
                    ..Sample::default()
                };
                for i in 0..s.f.len() {
                    s.f[i] = 10.0 * k as f64 + i as f64;
                }
                s
            })
            .collect();
        RunResult {
            summary: crate::simulator::Summary::default(),
            samples,
            f_final: Features::zeros(),
        }
    }

    #[test]
    fn every_figure_renders() {
        let r = fake();
        let fov = Fov {
            x_min: -240.0,
            x_max: 240.0,
            y_min: -320.0,
            y_max: 320.0,
        };
        for svg in [
            fig4("4", &[("a", &r), ("b", &r)]),
            fig5("5", &fov, &r, &r),
            fig6("6", &r),
            fig8("8", &r),
            fig9("9", &r),
            fig10("10", &fov, &r, &r),
        ] {
            assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
            assert!(!svg.contains("NaN"));
        }
    }
}
