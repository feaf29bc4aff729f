//! Accumulated figures of a run: the integral cost (29) and the field-of-view statistics.
//!
//! Cost rule: the input is held over each period, so the input term of `l(x, u)` is the
//! same at both ends and is integrated exactly; the state term is integrated by the
//! trapezoid rule between the true errors at the two ends of the period. `l` itself is the
//! generated stage-cost kernel ([`pvfc::controller::stage_cost`]). Only periods inside
//! `[0, I]` count.

use pvfc::camera::{Fov, N_POINTS};

/// Integral of (29) over `[0, I]`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CostIntegral {
    /// Accumulated cost.
    pub value: f64,
}

impl CostIntegral {
    /// Adds one period `[t, t + dt]` with the held input's stage costs `l0`, `l1` at its
    /// two ends; the part beyond `interval` is dropped (a period straddling `I` counts in
    /// proportion).
    pub fn add(&mut self, t: f64, dt: f64, l0: f64, l1: f64, interval: f64) {
        let inside = (interval - t).clamp(0.0, dt);
        if inside > 0.0 {
            self.value += 0.5 * (l0 + l1) * inside;
        }
    }
}

/// Per-point field-of-view statistics on the true (noise-free) image.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FovStats {
    /// `max |eta|` per point over both coordinates (1 on the FOV edge).
    pub max_abs_eta: [f64; N_POINTS],
    /// Time each point spent on or outside the FOV edge (s).
    pub seconds_outside: [f64; N_POINTS],
    /// Time at least one point was outside (s).
    pub seconds_any_outside: f64,
}

impl Default for FovStats {
    fn default() -> Self {
        Self {
            max_abs_eta: [0.0; N_POINTS],
            seconds_outside: [0.0; N_POINTS],
            seconds_any_outside: 0.0,
        }
    }
}

impl FovStats {
    /// Records the image `f` held for `dt`: the sample at the start of a period stands for the
    /// whole period.
    pub fn add(&mut self, fov: &Fov, f: &[f64], dt: f64) {
        let mut any = false;
        let eta = |v: f64, lo: f64, hi: f64| (2.0 * v / (hi - lo) - (hi + lo) / (hi - lo)).abs();
        for i in 0..N_POINTS {
            let (fx, fy) = (f[2 * i], f[2 * i + 1]);
            let e = eta(fx, fov.x_min, fov.x_max).max(eta(fy, fov.y_min, fov.y_max));
            self.max_abs_eta[i] = self.max_abs_eta[i].max(e);
            let m = fov.point_margin(fx, fy);
            if m.is_nan() || m <= 0.0 {
                self.seconds_outside[i] += dt;
                any = true;
            }
        }
        if any {
            self.seconds_any_outside += dt;
        }
    }

    /// `max |eta|` over all points.
    pub fn max(&self) -> f64 {
        self.max_abs_eta.iter().copied().fold(0.0, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cost_is_clipped_at_the_interval() {
        let mut c = CostIntegral::default();
        c.add(0.0, 1.0, 2.0, 4.0, 1.5);
        c.add(1.0, 1.0, 3.0, 3.0, 1.5);
        c.add(2.0, 1.0, 3.0, 3.0, 1.5);
        assert_eq!(c.value, 3.0 + 1.5);
    }

    #[test]
    fn fov_counts_points_outside() {
        let fov = Fov {
            x_min: -1.0,
            x_max: 1.0,
            y_min: -2.0,
            y_max: 2.0,
        };
        let mut s = FovStats::default();
        let mut f = [0.0; 2 * N_POINTS];
        f[0] = 1.5;
        s.add(&fov, &f, 0.1);
        s.add(&fov, &[0.0; 2 * N_POINTS], 0.1);
        assert_eq!(s.max_abs_eta[0], 1.5);
        assert_eq!(s.seconds_outside[0], 0.1);
        assert_eq!(s.seconds_any_outside, 0.1);
        if N_POINTS > 1 {
            assert_eq!(s.seconds_outside[1], 0.0);
        }
    }
}
