//! The visual motion observer (paper eqs. (5), (7), (8); docs/notes/observer.md).
//!
//! The observer keeps the estimate `gbar` of the relative pose `g_co`. It is driven by the
//! camera velocity `V_wc` and its own input `u_e`, and it never sees `g_co` itself: the
//! estimation error is recovered from the image by `e_e = J^+(gbar) (f - f(gbar))`.

use core::fmt;

use pvfc_kernels::Num;

use nalgebra::Vector3;

use crate::camera::{CameraError, CameraModel, Features, pseudo_inverse_apply};
use crate::controller::error_state;
use crate::se3::{self, ErrorState, PackedState, Pose, Twist};

/// Failure to turn an image into an estimation error.
#[derive(Clone, Debug, PartialEq)]
pub enum ObserverError {
    /// `J_L(gbar)` is rank deficient (fewer than three usable points, or a degenerate
    /// configuration), so `J^+` does not exist.
    Jacobian(CameraError),
    /// A measured or estimated feature is not a finite number.
    NonFiniteFeature {
        /// Index in the stacked feature vector.
        index: usize,
        /// Its value.
        value: f64,
        /// Whether it was the measured (`true`) or the estimated feature.
        measured: bool,
    },
    /// The measured image does not have two values per point of the camera model.
    FeatureCount {
        /// Values measured.
        got: usize,
        /// `2n`.
        expected: usize,
    },
    /// A motion handed to [`VisualMotionObserver::propagate`] is not finite (a velocity
    /// component) or not a period (`dt` not finite and > 0). The estimate is left as it
    /// was.
    InvalidMotion {
        /// `"V_wc"`, `"u_e"` or `"dt"`.
        what: &'static str,
        /// Index of the component (0 for `dt`).
        index: usize,
        /// Its value.
        value: f64,
    },
}

impl fmt::Display for ObserverError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ObserverError::Jacobian(e) => write!(f, "observer: {e}"),
            ObserverError::NonFiniteFeature {
                index,
                value,
                measured,
            } => write!(
                f,
                "observer: {} feature {index} is not finite ({value})",
                if *measured { "measured" } else { "estimated" }
            ),
            ObserverError::FeatureCount { got, expected } => write!(
                f,
                "observer: {got} measured feature values, {expected} expected (two per point)"
            ),
            ObserverError::InvalidMotion {
                what: "dt", value, ..
            } => write!(
                f,
                "observer: period `dt` = {}: must be finite and > 0",
                Num(*value)
            ),
            ObserverError::InvalidMotion { what, index, value } => write!(
                f,
                "observer: velocity `{what}[{index}]` = {}: must be finite",
                Num(*value)
            ),
        }
    }
}

impl core::error::Error for ObserverError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            ObserverError::Jacobian(e) => Some(e),
            ObserverError::NonFiniteFeature { .. }
            | ObserverError::FeatureCount { .. }
            | ObserverError::InvalidMotion { .. } => None,
        }
    }
}

/// What the observer extracts from one image, everything the controllers need. It does not
/// depend on the number of points: the predicted image is returned beside it
/// ([`VisualMotionObserver::estimate_errors`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    /// `e_e = J^+(gbar) (f - fbar)`, eq. (8).
    pub e_e: Twist,
    /// Estimation error pose `g_ee = gbar^-1 g_co` rebuilt from `e_e`.
    pub g_ee: Pose,
    /// Control error pose `g_ec = g_cd^-1 gbar g_ee`.
    pub g_ec: Pose,
    /// The prediction state `X = [p_ec, q_ec, p_ee, q_ee]` of `(g_ec, g_ee)`, what the
    /// receding-horizon law predicts from.
    pub state: PackedState,
    /// `x = [e(g_ec); e(g_ee)]` of `X`, the output of the passive error system (its
    /// estimation half equals `e_e` whenever `|r_ee| <= 1`, where `g_ee` is rebuilt exactly).
    pub x: ErrorState,
}

/// Rebuilds `g_ee` from `e_e = [p; r]` with `r = sin(theta) xi`; `|r|` is clipped at 1, the
/// largest value `sin` can explain.
pub fn reconstruct_g_ee(e_e: &Twist) -> Pose {
    let p = Vector3::new(e_e[0], e_e[1], e_e[2]);
    let r = Vector3::new(e_e[3], e_e[4], e_e[5]);
    let n = r.norm();
    if n == 0.0 || !n.is_finite() {
        return Pose::new(nalgebra::Matrix3::identity(), p);
    }
    let theta = pvfc_kernels::math::asin(n.min(1.0));
    Pose::from_rotation_vector(p, r * (theta / n))
}

/// `g_ec = g_cd^-1 gbar g_ee`: the control error as the observer sees it.
pub fn reconstruct_g_ec(g_cd: &Pose, g_bar: &Pose, g_ee: &Pose) -> Pose {
    g_cd.inverse_compose(&g_bar.compose(g_ee))
}

/// The observer state `gbar` with its exact zero-order-hold propagation.
#[derive(Clone, Debug, PartialEq)]
pub struct VisualMotionObserver {
    g_bar: Pose,
    steps: u64,
}

/// Re-orthonormalise the estimate this often: each product of two rotations adds ~1e-16 of
/// drift, so even 1e6 steps stay far below any tolerance, but the cost is negligible.
const RENORMALIZE_EVERY: u64 = 1000;

impl VisualMotionObserver {
    /// Starts from the initial estimate `gbar(0)`, as given: the loop that takes the
    /// observer checks it ([`Pose::check`], in
    /// [`VisualFeedbackLoop::new`](crate::controller::VisualFeedbackLoop::new)); used
    /// alone, a non-finite one is refused by the first estimate, as a non-finite estimated
    /// feature ([`ObserverError::NonFiniteFeature`]).
    pub fn new(g_bar0: Pose) -> Self {
        Self {
            g_bar: g_bar0,
            steps: 0,
        }
    }

    /// The current estimate `gbar` of `g_co`.
    pub fn estimate(&self) -> &Pose {
        &self.g_bar
    }

    /// Overwrites the estimate (re-initialisation after a lost target, for instance).
    pub fn set_estimate(&mut self, g_bar: Pose) {
        self.g_bar = g_bar;
    }

    /// Advances `gbar` over a period `dt` with `V_wc` and `u_e` held constant:
    /// `gbar <- exp(-V_wc^ dt) gbar exp(u_e^ dt)`, the exact solution of (5) under ZOH.
    /// A velocity component that is not finite, or a `dt` that is not finite and > 0, is
    /// [`ObserverError::InvalidMotion`] and leaves the estimate as it was (it would have
    /// made every later estimate NaN).
    pub fn propagate(&mut self, v_wc: &Twist, u_e: &Twist, dt: f64) -> Result<(), ObserverError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(ObserverError::InvalidMotion {
                what: "dt",
                index: 0,
                value: dt,
            });
        }
        for (what, v) in [("V_wc", v_wc), ("u_e", u_e)] {
            if let Some((index, &value)) = v.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(ObserverError::InvalidMotion { what, index, value });
            }
        }
        let left = se3::exp(&(-v_wc * dt));
        let right = se3::exp(&(u_e * dt));
        self.g_bar = left.compose(&self.g_bar.compose(&right));
        self.steps += 1;
        if self.steps.is_multiple_of(RENORMALIZE_EVERY) {
            self.g_bar.renormalize();
        }
        Ok(())
    }

    /// Estimation error from an image: `e_e = J^+(gbar) (f - f(gbar))`, eq. (8), and the
    /// predicted image `f(gbar)`. `measured` must have two values per point of `camera`.
    pub fn estimation_error<const P: usize>(
        &self,
        camera: &CameraModel<P>,
        measured: &Features<P>,
    ) -> Result<(Twist, Features<P>), ObserverError> {
        camera
            .check_features(measured)
            .map_err(|_| ObserverError::FeatureCount {
                got: measured.len(),
                expected: camera.feature_count(),
            })?;
        let f_bar = camera.project(&self.g_bar);
        for (index, (&m, &e)) in measured.iter().zip(f_bar.iter()).enumerate() {
            if !m.is_finite() {
                return Err(ObserverError::NonFiniteFeature {
                    index,
                    value: m,
                    measured: true,
                });
            }
            if !e.is_finite() {
                return Err(ObserverError::NonFiniteFeature {
                    index,
                    value: e,
                    measured: false,
                });
            }
        }
        let j = camera.jacobian(&self.g_bar);
        let e_e =
            pseudo_inverse_apply(&j, &(*measured - f_bar)).map_err(ObserverError::Jacobian)?;
        Ok((e_e, f_bar))
    }

    /// Everything derived from one image: `e_e`, `g_ee`, `g_ec` (against the desired pose
    /// `g_cd`), the packed state `X` and the error vector `x`; and the predicted image
    /// `fbar = f(gbar)`.
    pub fn estimate_errors<const P: usize>(
        &self,
        camera: &CameraModel<P>,
        measured: &Features<P>,
        g_cd: &Pose,
    ) -> Result<(Estimate, Features<P>), ObserverError> {
        let (e_e, f_bar) = self.estimation_error(camera, measured)?;
        let g_ee = reconstruct_g_ee(&e_e);
        let g_ec = reconstruct_g_ec(g_cd, &self.g_bar, &g_ee);
        let state = se3::pack_state(&g_ec, &g_ee);
        let estimate = Estimate {
            e_e,
            g_ee,
            g_ec,
            state,
            x: error_state(&state),
        };
        Ok((estimate, f_bar))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reconstruction_inverts_error_vector() {
        let g = Pose::from_rotation_vector(
            Vector3::new(0.01, -0.02, 0.03),
            Vector3::new(0.2, -0.1, 0.4),
        );
        let back = reconstruct_g_ee(&g.error_vector());
        assert!((back.r - g.r).amax() < 1e-14);
        assert!((back.p - g.p).amax() == 0.0);
        // Clipping: |r| > 1 maps to theta = pi/2.
        let e = Twist::new(0.0, 0.0, 0.0, 0.0, 0.0, 2.0);
        assert!(
            (reconstruct_g_ee(&e).rotation_angle() - core::f64::consts::FRAC_PI_2).abs() < 1e-15
        );
    }

    /// A NaN velocity or period made the estimate NaN for good, silently (found by the
    /// Rust-user review); it is refused by name, and the estimate kept.
    #[test]
    fn a_motion_that_is_not_finite_is_refused_and_the_estimate_kept() {
        extern crate std;
        use std::string::ToString;
        let g0 =
            Pose::from_rotation_vector(Vector3::new(0.1, 0.2, -1.3), Vector3::new(0.1, 0.0, 0.3));
        let mut obs = VisualMotionObserver::new(g0);
        let v = Twist::new(0.1, -0.2, 0.05, 0.3, -0.1, 0.2);
        let mut bad = v;
        bad[4] = f64::NAN;
        let e = obs.propagate(&bad, &Twist::zeros(), 0.002).unwrap_err();
        assert_eq!(
            e.to_string(),
            "observer: velocity `V_wc[4]` = NaN: must be finite"
        );
        let e = obs.propagate(&v, &bad, 0.002).unwrap_err();
        assert_eq!(
            e.to_string(),
            "observer: velocity `u_e[4]` = NaN: must be finite"
        );
        for dt in [0.0, -0.002, f64::NAN, f64::INFINITY] {
            let e = obs.propagate(&v, &Twist::zeros(), dt).unwrap_err();
            assert!(
                matches!(e, ObserverError::InvalidMotion { what: "dt", .. }),
                "{e:?}"
            );
        }
        assert_eq!(
            obs.propagate(&v, &Twist::zeros(), f64::NAN)
                .unwrap_err()
                .to_string(),
            "observer: period `dt` = NaN: must be finite and > 0"
        );
        assert_eq!(*obs.estimate(), g0);
        obs.propagate(&v, &Twist::zeros(), 0.002).unwrap();
        assert_ne!(*obs.estimate(), g0);
    }

    #[test]
    fn zoh_propagation_is_the_flow_of_eq5() {
        // With V_wc and u_e constant, Lie-Euler steps of (5) (gbar <- gbar exp(Vbar dt),
        // Vbar = -Ad_{gbar^-1} V_wc + u_e) converge at first order to the one-shot formula:
        // refining the step 10x must cut the gap ~10x.
        let g0 =
            Pose::from_rotation_vector(Vector3::new(0.1, 0.2, -1.3), Vector3::new(0.1, 0.0, 0.3));
        let v = Twist::new(0.1, -0.2, 0.05, 0.3, -0.1, 0.2);
        let u = Twist::new(-0.05, 0.02, 0.1, 0.0, 0.2, -0.1);
        let mut exact = VisualMotionObserver::new(g0);
        exact.propagate(&v, &u, 0.5).unwrap();
        let gap = |n: usize| {
            let h = 0.5 / n as f64;
            let mut g = g0;
            for _ in 0..n {
                let vb = -g.adjoint_inv_apply(&v) + u;
                g = g.compose(&se3::exp(&(vb * h)));
            }
            se3::log(&exact.estimate().inverse_compose(&g)).amax()
        };
        let (coarse, fine) = (gap(100), gap(1000));
        let ratio = coarse / fine;
        assert!((8.0..12.0).contains(&ratio), "{coarse:e} / {fine:e}");
        assert!(fine < 1e-4, "{fine:e}");
    }
}
