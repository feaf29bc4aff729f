//! Time series of one run, one [`Sample`] per control period, and their CSV form.
//!
//! A run streams every sample as one CSV row ([`write_row`]) to a writer as it is produced,
//! so the CSV of a run of any length needs no memory beyond the writer's buffer; the samples
//! a run also keeps in memory (for figures) are a fixed-size record pushed into a vector
//! reserved for the whole run, so recording never allocates inside the loop. The feature
//! columns follow the scenario's point count: `f1_x, f1_y, .., fn_x, fn_y` and the same for
//! `fmeas`.

use core::fmt::Write as _;
use std::io;

use pvfc::camera::Features;

/// Everything observable about one control period, taken at its start `t`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// Time (s).
    pub t: f64,
    /// True error state `x = [e(g_cd^-1 g_co); e(gbar^-1 g_co)]`.
    pub x: [f64; 12],
    /// The observer's `x`, what the law saw.
    pub x_est: [f64; 12],
    /// `|x|` of the true state.
    pub x_norm: f64,
    /// Input `u = [u_c; u_e]` of the error system.
    pub u: [f64; 12],
    /// Camera velocity commanded by (16).
    pub v_wc: [f64; 6],
    /// Camera velocity the plant executed: the command after its projection and limits,
    /// plus the plant's `velocity_offset`.
    pub v_applied: [f64; 6],
    /// True features `f(g_co)` (px), two per point.
    pub f: Features,
    /// Features the controller received (noise, frame hold).
    pub f_meas: Features,
    /// Desired pose `g_cd` as `[p; xi theta]`.
    pub g_cd: [f64; 6],
    /// Estimate `gbar` as `[p; xi theta]`.
    pub g_bar: [f64; 6],
    /// True pose `g_co` as `[p; xi theta]`.
    pub g_co: [f64; 6],
    /// Pose error against the task, `e(g_cd_f^-1 g_co) = [p; sk(R)^vee]` (Fig. 6).
    pub e_f: [f64; 6],
    /// Optimality residual `|F|` of the receding-horizon update (0 for the passivity law).
    pub residual: f64,
    /// Wall time of the controller update (observer, reference, law) in microseconds.
    pub update_us: f64,
    /// Navigation function `phi(f(g_cd))` (NaN without the planner).
    pub phi: f64,
}

impl Default for Sample {
    fn default() -> Self {
        Self {
            t: 0.0,
            x: [0.0; 12],
            x_est: [0.0; 12],
            x_norm: 0.0,
            u: [0.0; 12],
            v_wc: [0.0; 6],
            v_applied: [0.0; 6],
            f: Features::zeros(0),
            f_meas: Features::zeros(0),
            g_cd: [0.0; 6],
            g_bar: [0.0; 6],
            g_co: [0.0; 6],
            e_f: [0.0; 6],
            residual: 0.0,
            update_us: 0.0,
            phi: f64::NAN,
        }
    }
}

/// Column names of a 6-vector `[p; w]` signal.
const POSE6: [&str; 6] = ["px", "py", "pz", "rx", "ry", "rz"];
/// Column names of a twist.
const TWIST6: [&str; 6] = ["vx", "vy", "vz", "wx", "wy", "wz"];

/// The CSV header of a run with `points` feature points, every signal in [`Sample`] order.
pub fn csv_header(points: usize) -> String {
    let mut h = String::from("t");
    for block in ["x", "x_est"] {
        for half in ["c", "e"] {
            for c in POSE6 {
                let _ = write!(h, ",{block}_{half}_{c}");
            }
        }
    }
    h.push_str(",x_norm");
    for half in ["c", "e"] {
        for c in TWIST6 {
            let _ = write!(h, ",u_{half}_{c}");
        }
    }
    for c in TWIST6 {
        let _ = write!(h, ",vwc_{c}");
    }
    for c in TWIST6 {
        let _ = write!(h, ",vapplied_{c}");
    }
    for name in ["f", "fmeas"] {
        for i in 1..=points {
            let _ = write!(h, ",{name}{i}_x,{name}{i}_y");
        }
    }
    for block in ["gcd", "gbar", "gco", "ef"] {
        for c in POSE6 {
            let _ = write!(h, ",{block}_{c}");
        }
    }
    h.push_str(",residual,update_us,phi\n");
    h
}

/// Number of signal blocks of a [`Sample`] ([`Sample::blocks`]).
pub const N_BLOCKS: usize = 16;

impl Sample {
    /// Every signal of the sample in CSV column order, each as `(field name, values)`: the
    /// one place that order is written, shared by [`write_row`] and by readers that want
    /// the signals as arrays (the Python package), so a signal added here reaches both.
    /// The values of block `i` are the columns of [`csv_header`] that follow those of the
    /// blocks before it.
    pub fn blocks(&self) -> [(&'static str, &[f64]); N_BLOCKS] {
        [
            ("t", core::slice::from_ref(&self.t)),
            ("x", &self.x),
            ("x_est", &self.x_est),
            ("x_norm", core::slice::from_ref(&self.x_norm)),
            ("u", &self.u),
            ("v_wc", &self.v_wc),
            ("v_applied", &self.v_applied),
            ("f", &self.f[..]),
            ("f_meas", &self.f_meas[..]),
            ("g_cd", &self.g_cd),
            ("g_bar", &self.g_bar),
            ("g_co", &self.g_co),
            ("e_f", &self.e_f),
            ("residual", core::slice::from_ref(&self.residual)),
            ("update_us", core::slice::from_ref(&self.update_us)),
            ("phi", core::slice::from_ref(&self.phi)),
        ]
    }
}

/// One sample as a CSV row (full precision, `nan` where a signal does not exist); as many
/// feature columns as the sample has points.
pub fn write_row(out: &mut dyn io::Write, s: &Sample) -> io::Result<()> {
    for (i, v) in s.blocks().iter().flat_map(|(_, b)| b.iter()).enumerate() {
        if i > 0 {
            out.write_all(b",")?;
        }
        write!(out, "{v}")?;
    }
    out.write_all(b"\n")
}

/// The samples of a run with `points` feature points as CSV: [`csv_header`] and one
/// [`write_row`] per sample.
pub fn to_csv(samples: &[Sample], points: usize) -> String {
    let mut out = csv_header(points).into_bytes();
    for s in samples {
        // Writing into a vector cannot fail.
        let _ = write_row(&mut out, s);
    }
    String::from_utf8(out).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_and_rows_have_the_same_width_for_every_point_count() {
        for n in [3, 4, 8, 16] {
            let s = Sample {
                f: Features::repeat(n, 1.0),
                f_meas: Features::repeat(n, 2.0),
                ..Sample::default()
            };
            let csv = to_csv(&[s, s], n);
            let widths: Vec<usize> = csv.lines().map(|l| l.split(',').count()).collect();
            assert_eq!(widths.len(), 3);
            assert!(widths.iter().all(|&w| w == widths[0]), "{widths:?}");
            assert_eq!(widths[0], 1 + 24 + 1 + 12 + 12 + 4 * n + 24 + 3);
            let header = csv.lines().next().unwrap();
            assert!(header.contains(&format!(",f{n}_y,fmeas1_x,")), "{header}");
            let blocks: usize = s.blocks().iter().map(|(_, b)| b.len()).sum();
            assert_eq!(blocks, widths[0]);
        }
    }
}
