//! The pinhole camera as a geometric model (docs/notes/camera.md): projection (4) and image
//! Jacobian (23) through the generated kernels, the field of view, and the least-squares
//! pseudo-inverse the observer and the planner share. A sensor (noise, frame rate, latency)
//! is the application's: the simulator has one.
//!
//! The point count is fixed when the kernels are generated; everything here is sized by
//! [`N_POINTS`] and [`N_FEATURES`], so regenerating with another `n` needs no edit.

use core::fmt;

use nalgebra::{SMatrix, SVector, Vector3};

use crate::se3::{Pose, Twist};

use pvfc_kernels::camera as kernels;

#[cfg(test)]
mod reference;

pub use pvfc_kernels::camera::{N_FEATURES, N_JACOBIAN, N_POINT_COORDS, N_POINTS};

pub(crate) use pvfc_kernels::camera::{nav_gradient, nav_potential};

// The generated kernels' sizes must be consistent with one another; checked at compile time
// so a regenerated crate with a different `n` cannot silently misalign the buffers.
const _: () = assert!(
    N_FEATURES == 2 * N_POINTS && N_POINT_COORDS == 3 * N_POINTS && N_JACOBIAN == 6 * N_FEATURES
);

/// Stacked image features `[fx1, fy1, fx2, fy2, ...]` in pixels.
pub type Features = SVector<f64, N_FEATURES>;

/// Image Jacobian `J_L(g)` of eq. (23), `2n x 6`: `d f(g exp(eps^)) / d eps` at `eps = 0`.
pub type ImageJacobian = SMatrix<f64, N_FEATURES, 6>;

/// Field of view: the open rectangle `x_min < fx < x_max`, `y_min < fy < y_max` in pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fov {
    /// Smallest visible `fx`.
    pub x_min: f64,
    /// Largest visible `fx`.
    pub x_max: f64,
    /// Smallest visible `fy`.
    pub y_min: f64,
    /// Largest visible `fy`.
    pub y_max: f64,
}

impl Fov {
    /// The rectangle in the kernels' order `[fx_min, fx_max, fy_min, fy_max]`.
    pub fn as_array(&self) -> [f64; 4] {
        [self.x_min, self.x_max, self.y_min, self.y_max]
    }

    /// Signed distance in pixels from one feature to the nearest edge; negative outside.
    pub fn point_margin(&self, fx: f64, fy: f64) -> f64 {
        let mx = (fx - self.x_min).min(self.x_max - fx);
        let my = (fy - self.y_min).min(self.y_max - fy);
        mx.min(my)
    }

    /// Smallest [`Fov::point_margin`] over all features: positive iff all are visible.
    pub fn margin(&self, f: &Features) -> f64 {
        (0..N_POINTS)
            .map(|i| self.point_margin(f[2 * i], f[2 * i + 1]))
            .fold(f64::INFINITY, f64::min)
    }

    /// Normalised coordinates `eta` of eq. (30): the FOV maps onto `(-1, 1)` per coordinate.
    pub fn eta(&self, f: &Features) -> Features {
        let mut eta = Features::zeros();
        for i in 0..N_POINTS {
            eta[2 * i] = normalise(f[2 * i], self.x_min, self.x_max);
            eta[2 * i + 1] = normalise(f[2 * i + 1], self.y_min, self.y_max);
        }
        eta
    }

    /// `max |eta|`: 1 on the FOV boundary, 0 at its centre.
    pub fn max_abs_eta(&self, f: &Features) -> f64 {
        self.eta(f).amax()
    }
}

fn normalise(v: f64, lo: f64, hi: f64) -> f64 {
    2.0 * v / (hi - lo) - (hi + lo) / (hi - lo)
}

/// Errors of the camera model.
#[derive(Clone, Debug, PartialEq)]
pub enum CameraError {
    /// The configuration gives a number of points the kernels were not generated for.
    PointCount {
        /// Points in the configuration.
        got: usize,
        /// [`N_POINTS`].
        expected: usize,
    },
    /// A point's depth reached zero or changed sign relative to the first measurement,
    /// after which the projection is meaningless.
    Depth {
        /// Index of the point (0-based).
        point: usize,
        /// Time of the measurement that found it.
        time: f64,
        /// Its depth `z` in the camera frame.
        depth: f64,
        /// The sign its depth had at the first measurement.
        initial_sign: f64,
    },
    /// The image Jacobian `J^T J` is singular or numerically rank-deficient, so the
    /// least-squares twist `J^+ r` does not exist.
    SingularJacobian {
        /// Ratio of the smallest to the largest Cholesky pivot of `J^T J` (0 when it failed).
        pivot_ratio: f64,
    },
}

impl fmt::Display for CameraError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CameraError::PointCount { got, expected } => write!(
                f,
                "points: {got} given, but the kernels were generated for {expected}"
            ),
            CameraError::Depth {
                point,
                time,
                depth,
                initial_sign,
            } => write!(
                f,
                "point {point}: depth {depth:e} at t = {time} s has left the side of the image \
                 plane it started on (initial sign {initial_sign:+})"
            ),
            CameraError::SingularJacobian { pivot_ratio } => write!(
                f,
                "image Jacobian is rank deficient (J^T J pivot ratio {pivot_ratio:e})"
            ),
        }
    }
}

impl core::error::Error for CameraError {}

/// Relative pivot size below which `J^T J` counts as singular: at 1e-12 the solve would lose
/// all but ~4 significant digits, which no downstream use of `J^+` can tolerate.
const PIVOT_RATIO_MIN: f64 = 1e-12;

/// Least-squares twist `J^+ r = (J^T J)^-1 J^T r` by a Cholesky solve of the normal equations
/// (6x6, on the stack); an error if `J^T J` is singular.
///
/// Written out over fixed-size arrays (the lower triangle of `J^T J`, `L L^T`, the two
/// triangular solves), which the compiler unrolls: nalgebra's generic product, factorisation
/// and solves took about a third of the planner's time, which calls this at every stage of
/// its integrator (BENCHMARKS.md). The arithmetic is the textbook order; the result agrees
/// with nalgebra's to rounding.
pub fn pseudo_inverse_apply(j: &ImageJacobian, r: &Features) -> Result<Twist, CameraError> {
    // Columns of J as arrays (nalgebra stores column-major).
    let c: [[f64; N_FEATURES]; 6] = core::array::from_fn(|k| core::array::from_fn(|i| j[(i, k)]));
    let dot = |a: &[f64; N_FEATURES], b: &[f64; N_FEATURES]| {
        a.iter().zip(b).fold(0.0, |s, (x, y)| s + x * y)
    };
    let r: [f64; N_FEATURES] = (*r).into();
    // L L^T = J^T J, column by column of the lower triangle; the divisions by the
    // diagonal are products with its reciprocals (six divisions instead of 27).
    let mut l = [[0.0f64; 6]; 6];
    let mut inv = [0.0f64; 6];
    for col in 0..6 {
        let mut d = dot(&c[col], &c[col]);
        for lk in &l[col][..col] {
            d -= lk * lk;
        }
        // Not positive, or NaN: singular.
        if d.is_nan() || d <= 0.0 {
            return Err(CameraError::SingularJacobian { pivot_ratio: 0.0 });
        }
        l[col][col] = pvfc_kernels::math::sqrt(d);
        inv[col] = 1.0 / l[col][col];
        for row in col + 1..6 {
            let mut a = dot(&c[row], &c[col]);
            for (lr, lc) in l[row][..col].iter().zip(&l[col][..col]) {
                a -= lr * lc;
            }
            l[row][col] = a * inv[col];
        }
    }
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for (k, lk) in l.iter().enumerate() {
        lo = lo.min(lk[k].abs());
        hi = hi.max(lk[k].abs());
    }
    let ratio = (lo / hi) * (lo / hi);
    if ratio.is_nan() || ratio < PIVOT_RATIO_MIN {
        return Err(CameraError::SingularJacobian { pivot_ratio: ratio });
    }
    // L y = J^T r, then L^T x = y.
    let mut y = [0.0f64; 6];
    for i in 0..6 {
        let mut a = dot(&c[i], &r);
        for k in 0..i {
            a -= l[i][k] * y[k];
        }
        y[i] = a * inv[i];
    }
    let mut x = [0.0f64; 6];
    for i in (0..6).rev() {
        let mut a = y[i];
        for k in i + 1..6 {
            a -= l[k][i] * x[k];
        }
        x[i] = a * inv[i];
    }
    Ok(Twist::from(x))
}

/// Geometry of the camera and the target: `n` object points, the intrinsics `lx, ly` and the
/// field of view. All evaluations go through the generated kernels.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraModel {
    points: [f64; N_POINT_COORDS],
    intrinsics: [f64; 2],
    fov: Fov,
}

impl CameraModel {
    /// Builds the model; `points` are `p_oi` in the object frame and must number [`N_POINTS`].
    pub fn new(points: &[[f64; 3]], lx: f64, ly: f64, fov: Fov) -> Result<Self, CameraError> {
        if points.len() != N_POINTS {
            return Err(CameraError::PointCount {
                got: points.len(),
                expected: N_POINTS,
            });
        }
        let mut flat = [0.0; N_POINT_COORDS];
        for (dst, src) in flat.chunks_exact_mut(3).zip(points) {
            dst.copy_from_slice(src);
        }
        Ok(Self {
            points: flat,
            intrinsics: [lx, ly],
            fov,
        })
    }

    /// Object point `p_oi`.
    pub fn point(&self, i: usize) -> Option<Vector3<f64>> {
        self.points
            .get(3 * i..3 * i + 3)
            .map(|s| Vector3::new(s[0], s[1], s[2]))
    }

    /// The object points flattened as the kernels take them.
    pub fn points_flat(&self) -> &[f64; N_POINT_COORDS] {
        &self.points
    }

    /// `[lx, ly]` in pixels.
    pub fn intrinsics(&self) -> [f64; 2] {
        self.intrinsics
    }

    /// The field of view.
    pub fn fov(&self) -> &Fov {
        &self.fov
    }

    /// Depths `z_i` of the points in the camera frame for the relative pose `g_co`.
    pub fn depths(&self, g_co: &Pose) -> [f64; N_POINTS] {
        let mut z = [0.0; N_POINTS];
        for (i, zi) in z.iter_mut().enumerate() {
            let q = Vector3::new(
                self.points[3 * i],
                self.points[3 * i + 1],
                self.points[3 * i + 2],
            );
            *zi = g_co.transform_point(&q)[2];
        }
        z
    }

    /// Projection `f(g_co)` of eq. (4). No depth check: a zero depth yields non-finite
    /// features; use [`CameraModel::project_checked`] on user paths.
    pub fn project(&self, g_co: &Pose) -> Features {
        let (rot, pos) = flatten(g_co);
        let mut f = [0.0; N_FEATURES];
        kernels::projection(&rot, &pos, &self.points, &self.intrinsics, &mut f);
        Features::from(f)
    }

    /// Projection with the depths checked to be non-zero and finite features.
    pub fn project_checked(&self, g_co: &Pose, time: f64) -> Result<Features, CameraError> {
        for (point, &depth) in self.depths(g_co).iter().enumerate() {
            if !(depth != 0.0 && depth.is_finite()) {
                return Err(CameraError::Depth {
                    point,
                    time,
                    depth,
                    initial_sign: 0.0,
                });
            }
        }
        Ok(self.project(g_co))
    }

    /// Image Jacobian `J_L(g)` of eq. (23).
    pub fn jacobian(&self, g_co: &Pose) -> ImageJacobian {
        let (rot, pos) = flatten(g_co);
        let mut j = [0.0; N_JACOBIAN];
        kernels::image_jacobian(&rot, &pos, &self.points, &self.intrinsics, &mut j);
        ImageJacobian::from_column_slice(&j)
    }

    /// True when every feature is strictly inside the field of view.
    pub fn in_fov(&self, f: &Features) -> bool {
        self.fov.margin(f) > 0.0
    }
}

fn flatten(g: &Pose) -> ([f64; 9], [f64; 3]) {
    let mut rot = [0.0; 9];
    rot.copy_from_slice(g.r.as_slice());
    (rot, [g.p[0], g.p[1], g.p[2]])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::se3;

    /// `N_POINTS` points on a circle of radius 5 cm with alternating heights, so that any
    /// generated point count gives a non-degenerate target.
    pub(crate) fn test_points() -> [[f64; 3]; N_POINTS] {
        core::array::from_fn(|i| {
            let a = core::f64::consts::TAU * (i as f64 + 0.5) / N_POINTS as f64;
            [0.05 * a.cos(), 0.05 * a.sin(), 0.02 * (i % 3) as f64]
        })
    }

    fn model() -> CameraModel {
        CameraModel::new(
            &test_points(),
            1000.0,
            900.0,
            Fov {
                x_min: -240.0,
                x_max: 240.0,
                y_min: -320.0,
                y_max: 320.0,
            },
        )
        .unwrap()
    }

    fn pose() -> Pose {
        Pose::from_rotation_vector(Vector3::new(0.2, -0.1, -1.35), Vector3::new(0.3, -0.2, 1.1))
    }

    #[test]
    fn projection_matches_pinhole_formula() {
        let m = model();
        let g = pose();
        let f = m.project(&g);
        for i in 0..N_POINTS {
            let q = g.transform_point(&m.point(i).unwrap());
            assert!((f[2 * i] - 1000.0 * q[0] / q[2]).abs() < 1e-10);
            assert!((f[2 * i + 1] - 900.0 * q[1] / q[2]).abs() < 1e-10);
        }
    }

    #[test]
    fn jacobian_is_derivative_along_body_twists() {
        // J_L = d/d eps f(g exp(eps^)) at 0 (docs/notes/camera.md); central differences with
        // h = 1e-6 have truncation error ~h^2 |f'''| ~ 1e-9 px and rounding ~1e-16*300/h.
        let m = model();
        let g = pose();
        let j = m.jacobian(&g);
        let h = 1e-6;
        for k in 0..6 {
            let mut e = Twist::zeros();
            e[k] = h;
            let fp = m.project(&(g * se3::exp(&e)));
            let fm = m.project(&(g * se3::exp(&(-e))));
            let col = (fp - fm) / (2.0 * h);
            let err = (col - j.column(k)).amax();
            assert!(err < 1e-5 * (1.0 + col.amax()), "column {k}: {err}");
        }
    }

    #[test]
    fn generated_kernels_agree_with_hand_written_formulas() {
        let m = model();
        let (rot, pos) = flatten(&pose());
        let (mut f1, mut f2) = ([0.0; N_FEATURES], [0.0; N_FEATURES]);
        kernels::projection(&rot, &pos, m.points_flat(), &m.intrinsics, &mut f1);
        reference::projection(&rot, &pos, m.points_flat(), &m.intrinsics, &mut f2);
        for (a, b) in f1.iter().zip(&f2) {
            assert!((a - b).abs() < 1e-10 * (1.0 + b.abs()));
        }
        let (mut j1, mut j2) = ([0.0; N_JACOBIAN], [0.0; N_JACOBIAN]);
        kernels::image_jacobian(&rot, &pos, m.points_flat(), &m.intrinsics, &mut j1);
        reference::image_jacobian(&rot, &pos, m.points_flat(), &m.intrinsics, &mut j2);
        for (a, b) in j1.iter().zip(&j2) {
            assert!((a - b).abs() < 1e-10 * (1.0 + b.abs()));
        }
        let ff = m.project(&Pose::from_rotation_vector(
            Vector3::new(-0.1, 0.05, -1.2),
            Vector3::new(0.0, 0.1, -0.4),
        ));
        let fov = m.fov.as_array();
        let gains: [f64; N_FEATURES] = core::array::from_fn(|j| 0.1 + 0.01 * j as f64);
        for kappa in [1.0, 2.0, 2.5] {
            let (mut p1, mut p2) = ([0.0], [0.0]);
            kernels::nav_potential(&f1, ff.as_ref(), &fov, &[kappa], &gains, &mut p1);
            reference::nav_potential(&f1, ff.as_ref(), &fov, &[kappa], &gains, &mut p2);
            assert!((p1[0] - p2[0]).abs() < 1e-12, "{p1:?} {p2:?}");
            let (mut g1, mut g2) = ([0.0; N_FEATURES], [0.0; N_FEATURES]);
            kernels::nav_gradient(&f1, ff.as_ref(), &fov, &[kappa], &gains, &mut g1);
            reference::nav_gradient(&f1, ff.as_ref(), &fov, &[kappa], &gains, &mut g2);
            // And both against central differences of the potential (h = 1e-4 px; the
            // potential's third derivative is O(1e-9 / px^3) here, so truncation ~1e-17).
            for j in 0..N_FEATURES {
                let h = 1e-4;
                let (mut fp, mut fm) = (f1, f1);
                fp[j] += h;
                fm[j] -= h;
                let (mut pp, mut pm) = ([0.0], [0.0]);
                kernels::nav_potential(&fp, ff.as_ref(), &fov, &[kappa], &gains, &mut pp);
                kernels::nav_potential(&fm, ff.as_ref(), &fov, &[kappa], &gains, &mut pm);
                let fd = (pp[0] - pm[0]) / (2.0 * h);
                assert!((g1[j] - g2[j]).abs() < 1e-12 * (1.0 + g2[j].abs()));
                assert!(
                    (g1[j] - fd).abs() < 1e-8 * g1[j].abs().max(1e-6),
                    "{j}: {} vs {fd}",
                    g1[j]
                );
            }
        }
    }

    #[test]
    fn pseudo_inverse_recovers_twist_and_rejects_rank_deficiency() {
        let m = model();
        let j = m.jacobian(&pose());
        let v = Twist::new(0.01, -0.02, 0.03, 0.1, -0.05, 0.2);
        let back = pseudo_inverse_apply(&j, &(j * v)).unwrap();
        assert!((back - v).amax() < 1e-10);
        let mut j0 = j;
        j0.column_mut(2).fill(0.0);
        assert!(matches!(
            pseudo_inverse_apply(&j0, &(j * v)),
            Err(CameraError::SingularJacobian { .. })
        ));
    }
}
