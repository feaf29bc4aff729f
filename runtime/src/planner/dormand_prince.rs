//! The Dormand-Prince 5(4) pair the planner's Runge-Kutta-Munthe-Kaas steps are built on, and
//! its continuous extension.
//!
//! The planner integrates `Theta' = dexp^-1_{-Theta}(V(g0 exp(Theta^)))` from `Theta(0) = 0`
//! over each step, an ordinary differential equation in the Lie algebra, so the pair's dense
//! output applies to `Theta` as it would to any state: a period end inside an accepted step
//! is served as `g0 exp(Theta(s h)^)` from the step's own stages, with no further evaluation
//! of the field, instead of shortening the step to land on it.
//!
//! The dense output is the fourth-order interpolant of Dormand and Prince (1986) in the
//! nested form Hairer, Norsett and Wanner give for their DOPRI5 code (Solving Ordinary
//! Differential Equations I, Section II.6): exact at both ends of the step, and its error
//! inside the step is of the order of the step's local error (`h^5`), which the error control
//! already bounds.

use crate::se3::Twist;

/// Stage coefficients (the flow is autonomous, so the nodes `c` are not needed). Row 6 holds
/// the fifth-order weights: stage 7 is evaluated at the new solution (first same as last).
pub(super) const A: [[f64; 6]; 7] = [
    [0.0; 6],
    [0.2, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
    [
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
        0.0,
        0.0,
    ],
    [
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
        0.0,
    ],
    [
        35.0 / 384.0,
        0.0,
        500.0 / 1113.0,
        125.0 / 192.0,
        -2187.0 / 6784.0,
        11.0 / 84.0,
    ],
];

/// Fifth-order weights minus the embedded fourth-order ones: the local error estimate.
pub(super) const E: [f64; 7] = [
    35.0 / 384.0 - 5179.0 / 57600.0,
    0.0,
    500.0 / 1113.0 - 7571.0 / 16695.0,
    125.0 / 192.0 - 393.0 / 640.0,
    -2187.0 / 6784.0 + 92097.0 / 339200.0,
    11.0 / 84.0 - 187.0 / 2100.0,
    -1.0 / 40.0,
];

/// Weights of the stages in the interpolant's last coefficient (stage 2 has none).
const D: [f64; 7] = [
    -12715105075.0 / 11282082432.0,
    0.0,
    87487479700.0 / 32700410799.0,
    -10690763975.0 / 1880347072.0,
    701980252875.0 / 199316789632.0,
    -1453857185.0 / 822651844.0,
    69997945.0 / 29380423.0,
];

/// The continuous extension of one accepted step from `Theta(0) = 0`:
/// `Theta(s h) = s (c1 + (1 - s) (c2 + s (c3 + (1 - s) c4)))` for `s` in `[0, 1]`.
#[derive(Clone, Copy, Debug)]
pub(super) struct DenseStep {
    c: [Twist; 4],
}

impl DenseStep {
    /// From the step's seven stage derivatives `k` (the last at the new solution), its size
    /// `h` and its increment `theta = Theta(h)`.
    pub(super) fn new(k: &[Twist; 7], h: f64, theta: &Twist) -> Self {
        let slope_start = k[0] * h;
        let c2 = slope_start - theta;
        let c3 = theta - k[6] * h - c2;
        let mut c4 = Twist::zeros();
        for (ki, di) in k.iter().zip(D.iter()) {
            c4 += ki * (di * h);
        }
        Self {
            c: [*theta, c2, c3, c4],
        }
    }

    /// `Theta(s h)`, `s` the fraction of the step.
    pub(super) fn at(&self, s: f64) -> Twist {
        let r = 1.0 - s;
        let [c1, c2, c3, c4] = &self.c;
        (c1 + (c2 + (c3 + c4 * r) * s) * r) * s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rates of a linear test equation `y' = -c .* y` with one rate per component.
    const RATES: [f64; 6] = [1.0, 2.0, 0.5, 3.0, 1.5, 0.25];

    fn field(y: &Twist) -> Twist {
        Twist::from_fn(|i, _| -RATES[i] * y[i])
    }

    /// One Dormand-Prince step of size `h` from `y0` (the tableau above, in a flat space):
    /// the dense output of that step and the new solution.
    fn step(y0: &Twist, h: f64) -> (DenseStep, Twist) {
        let mut k = [Twist::zeros(); 7];
        k[0] = field(y0);
        let mut increment = Twist::zeros();
        for i in 1..7 {
            increment = Twist::zeros();
            for (kj, aij) in k.iter().zip(A[i].iter()).take(i) {
                increment += kj * (aij * h);
            }
            k[i] = field(&(y0 + increment));
        }
        (DenseStep::new(&k, h, &increment), y0 + increment)
    }

    fn exact(y0: &Twist, t: f64) -> Twist {
        Twist::from_fn(|i, _| y0[i] * (-RATES[i] * t).exp())
    }

    #[test]
    fn the_interpolant_meets_the_step_at_both_ends() {
        let y0 = Twist::new(1.0, -0.5, 0.25, 2.0, -1.0, 0.75);
        let (dense, y1) = step(&y0, 0.1);
        assert_eq!(dense.at(0.0), Twist::zeros());
        assert!((y0 + dense.at(1.0) - y1).amax() < 1e-15);
    }

    #[test]
    fn the_interpolant_is_fourth_order_inside_the_step() {
        // The error inside the step of a fourth-order interpolant falls as h^5: halving the
        // step divides it by about 32 (measured 31 to 35 here). Without the last coefficient
        // (the cubic on the end values and slopes) the ratio is 16 and the error 50 times
        // larger; a wrong stage weight drops the order likewise.
        let y0 = Twist::new(1.0, -0.5, 0.25, 2.0, -1.0, 0.75);
        for s in [0.3, 0.5, 0.8] {
            let error = |h: f64| (y0 + step(&y0, h).0.at(s) - exact(&y0, s * h)).amax();
            let (coarse, fine) = (error(0.04), error(0.02));
            let ratio = coarse / fine;
            assert!(
                (26.0..40.0).contains(&ratio),
                "s = {s}: errors {coarse:.3e} -> {fine:.3e}, ratio {ratio:.1}"
            );
        }
    }
}
