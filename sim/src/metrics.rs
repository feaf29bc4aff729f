//! Accumulated figures of a run: the integral cost (29), the field-of-view statistics and
//! the distribution of the controller's update times. Each is a fixed-size accumulator, so
//! a run's summary needs no history and its memory does not grow with the duration.
//!
//! Cost rule: the input is held over each period, so the input term of `l(x, u)` is the
//! same at both ends and is integrated exactly; the state term is integrated by the
//! trapezoid rule between the true errors at the two ends of the period. `l` itself is the
//! generated stage-cost kernel ([`pvfc::controller::stage_cost`]). Only periods inside
//! `[0, I]` count.

use pvfc::camera::{DEFAULT_CAPACITY, Fov};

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

/// Per-point field-of-view statistics on the true (noise-free) image of `n` points (fixed
/// arrays of the controller's capacity, the first `n` entries used).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FovStats {
    points: usize,
    max_abs_eta: [f64; DEFAULT_CAPACITY],
    seconds_outside: [f64; DEFAULT_CAPACITY],
    /// Time at least one point was outside (s).
    pub seconds_any_outside: f64,
}

impl FovStats {
    /// Statistics of `points` points, none recorded yet.
    ///
    /// # Panics
    /// If `points` exceeds the controller's capacity (the camera model cannot have more).
    pub fn new(points: usize) -> Self {
        assert!(points <= DEFAULT_CAPACITY, "{points} points");
        Self {
            points,
            max_abs_eta: [0.0; DEFAULT_CAPACITY],
            seconds_outside: [0.0; DEFAULT_CAPACITY],
            seconds_any_outside: 0.0,
        }
    }

    /// `max |eta|` per point over both coordinates (1 on the FOV edge).
    pub fn max_abs_eta(&self) -> &[f64] {
        &self.max_abs_eta[..self.points]
    }

    /// Time each point spent on or outside the FOV edge (s).
    pub fn seconds_outside(&self) -> &[f64] {
        &self.seconds_outside[..self.points]
    }

    /// Records the image `f` (two values per point) held for `dt`: the sample at the start
    /// of a period stands for the whole period.
    pub fn add(&mut self, fov: &Fov, f: &[f64], dt: f64) {
        assert_eq!(f.len(), 2 * self.points, "image of another point count");
        // Value j of the image belongs to point j / 2 (x, then y).
        for (j, e) in fov.etas(f).enumerate() {
            let m = &mut self.max_abs_eta[j / 2];
            *m = m.max(e.abs());
        }
        let mut any = false;
        for i in 0..self.points {
            let (fx, fy) = (f[2 * i], f[2 * i + 1]);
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
        self.max_abs_eta().iter().copied().fold(0.0, f64::max)
    }
}

/// Histogram bins per decade of [`UpdateTimes`]: adjacent bin edges differ by a factor
/// 10^(1/64) = 1.0366, so a reported quantile (a bin's geometric centre) is within 1.8 % of
/// the true one.
pub const BINS_PER_DECADE: usize = 64;
/// Lower edge of the first bin (µs); shorter times count in the first bin.
const HISTOGRAM_MIN_US: f64 = 1e-2;
/// Decades covered, up to 1e8 µs (100 s); longer times count in the last bin.
const HISTOGRAM_DECADES: usize = 10;
const BINS: usize = BINS_PER_DECADE * HISTOGRAM_DECADES;

/// Distribution of the controller's wall time per period: a fixed log-spaced histogram
/// (see [`BINS_PER_DECADE`]) for the median and the 99th percentile, the exact mean and
/// maximum. Wall time includes whatever the operating system does meanwhile (preemption by
/// other processes, page faults), which is why the maximum on a loaded machine can be far
/// above the typical update; the median is the robust figure.
#[derive(Clone, Debug, PartialEq)]
pub struct UpdateTimes {
    counts: [u64; BINS],
    n: u64,
    sum: f64,
    max: f64,
}

impl Default for UpdateTimes {
    fn default() -> Self {
        Self {
            counts: [0; BINS],
            n: 0,
            sum: 0.0,
            max: 0.0,
        }
    }
}

impl UpdateTimes {
    /// Records one update time in µs.
    pub fn add(&mut self, us: f64) {
        let us = if us.is_finite() { us.max(0.0) } else { 0.0 };
        let bin = ((us / HISTOGRAM_MIN_US).log10() * BINS_PER_DECADE as f64).floor();
        let bin = if bin.is_nan() || bin < 0.0 {
            0
        } else {
            (bin as usize).min(BINS - 1)
        };
        self.counts[bin] += 1;
        self.n += 1;
        self.sum += us;
        self.max = self.max.max(us);
    }

    /// Mean (µs); 0 without samples.
    pub fn mean(&self) -> f64 {
        if self.n == 0 {
            0.0
        } else {
            self.sum / self.n as f64
        }
    }

    /// Largest time (µs), exact.
    pub fn max(&self) -> f64 {
        self.max
    }

    /// The `q`-quantile (µs): the geometric centre of the bin holding it, never above the
    /// maximum; 0 without samples.
    pub fn quantile(&self, q: f64) -> f64 {
        if self.n == 0 {
            return 0.0;
        }
        let rank = ((q * self.n as f64).ceil() as u64).clamp(1, self.n);
        let mut seen = 0;
        for (i, &c) in self.counts.iter().enumerate() {
            seen += c;
            if seen >= rank {
                let centre =
                    HISTOGRAM_MIN_US * 10f64.powf((i as f64 + 0.5) / BINS_PER_DECADE as f64);
                return centre.min(self.max);
            }
        }
        self.max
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
    fn update_time_quantiles_are_within_the_bin_resolution() {
        let mut u = UpdateTimes::default();
        assert_eq!((u.quantile(0.5), u.mean(), u.max()), (0.0, 0.0, 0.0));
        // 1..=1000 µs: median 500, 99th percentile 990, max 1000.
        for k in 1..=1000 {
            u.add(k as f64);
        }
        let rel = 10f64.powf(0.5 / BINS_PER_DECADE as f64) - 1.0;
        for (q, want) in [(0.5, 500.0), (0.99, 990.0)] {
            let got = u.quantile(q);
            assert!((got / want - 1.0).abs() <= rel + 1e-3, "q {q}: {got}");
        }
        assert_eq!(u.max(), 1000.0);
        assert_eq!(u.mean(), 500.5);
        // Out of range and non-finite times are clamped, never lost or panicking.
        u.add(1e12);
        u.add(f64::NAN);
        u.add(0.0);
        assert_eq!(u.max(), 1e12);
        assert!(u.quantile(1.0) <= 1e12);
    }

    #[test]
    fn fov_counts_points_outside() {
        let fov = Fov {
            x_min: -1.0,
            x_max: 1.0,
            y_min: -2.0,
            y_max: 2.0,
        };
        for n in [3, 8, 16] {
            let mut s = FovStats::new(n);
            let mut f = vec![0.0; 2 * n];
            f[0] = 1.5;
            f[2 * n - 1] = -2.5;
            s.add(&fov, &f, 0.1);
            s.add(&fov, &vec![0.0; 2 * n], 0.1);
            assert_eq!(s.max_abs_eta().len(), n);
            assert_eq!(s.max_abs_eta()[0], 1.5);
            assert_eq!(s.max_abs_eta()[n - 1], 1.25);
            assert_eq!(s.seconds_outside()[0], 0.1);
            assert_eq!(s.seconds_outside()[n - 1], 0.1);
            assert_eq!(s.seconds_outside()[1], 0.0);
            assert_eq!(s.seconds_any_outside, 0.1);
            assert_eq!(s.max(), 1.5);
        }
    }
}
