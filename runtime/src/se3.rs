//! Rigid-body geometry on SE(3) with the conventions of docs/notes/conventions.md.
//!
//! A pose is the plain pair [`Pose`] `{ r, p }` (rotation matrix and translation), the data
//! of nalgebra's `IsometryMatrix3` with the fields named as the paper names them: the
//! paper's formulas (adjoints, `sk(R)`, `phi(R)`, the Jacobian of eq. (23)) are all written
//! on the matrix `R`, so keeping the matrix avoids a quaternion round trip on every
//! evaluation and keeps the code one-to-one with the equations. Conversions to and from
//! `IsometryMatrix3` are provided; nalgebra computes the skew matrices and the
//! matrix-quaternion conversion. The exponential and logarithm of SE(3) (which nalgebra does
//! not provide) and of SO(3) are written here: nalgebra's `Rotation3::scaled_axis` takes the
//! angle from `acos` of the trace and loses most digits below about 1e-7 rad (a test below
//! shows it), where the closed forms here switch to their Taylor series.
//!
//! Twists are `[v; w]` (linear part first) and body velocities satisfy `dg/dt = g V^`.
//! Every function here is allocation free and total: none of them panics on any input, and
//! the closed forms switch to Taylor series where the textbook expressions lose precision
//! (near `theta = 0`) or become ill-conditioned (near `theta = pi` for the logarithm).

use core::fmt;
use core::ops::Mul;

use nalgebra::{
    IsometryMatrix3, Matrix3, Matrix6, Rotation3, SVector, Translation3, UnitQuaternion, Vector3,
    Vector4, Vector6,
};
use pvfc_kernels::{Num, math};

/// The largest [`Pose::orthonormality_defect`] [`Pose::check`] accepts: a rotation
/// computed in double precision is within about `1e-15`, one written to 10 digits within
/// about `1e-10`, and a reflection (`det R = -1`) is 2 away.
pub const ROTATION_DEFECT_MAX: f64 = 1e-9;

/// Why [`Pose::check`] refuses a pose; the caller's message names the pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PoseError {
    /// An entry of `r` or `p` is NaN or infinite.
    NotFinite,
    /// `r` is not a rotation matrix: its [`Pose::orthonormality_defect`], above
    /// [`ROTATION_DEFECT_MAX`].
    NotARotation {
        /// `max |R^T R - I| + |det R - 1|`.
        defect: f64,
    },
}

impl fmt::Display for PoseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PoseError::NotFinite => f.write_str("has an entry that is not finite"),
            PoseError::NotARotation { defect } => write!(
                f,
                "has a rotation part that is not a rotation matrix (|R^T R - I| + |det R - 1| \
                 = {}, above {})",
                Num(*defect),
                Num(ROTATION_DEFECT_MAX)
            ),
        }
    }
}

impl core::error::Error for PoseError {}

/// A twist or body velocity `[v; w]`, linear part first.
pub type Twist = Vector6<f64>;

/// The 12-dim error vector `x = [e_c; e_e]` of the visual motion error system (9).
pub type ErrorState = SVector<f64, 12>;

/// The 14-dim prediction state `X = [p_ec, q_ec, p_ee, q_ee]` (docs/notes/model.md).
pub type PackedState = [f64; 14];

/// A unit quaternion stored Hamilton, scalar first: `[w, x, y, z]`.
pub type Quaternion = Vector4<f64>;

/// Below this angle the trigonometric ratios are replaced by their Taylor series, where the
/// closed forms would divide tiny differences of nearly equal numbers.
const SMALL_ANGLE: f64 = 0.1;

/// Rigid transformation `g = (R, p)` acting as `g q = R q + p`, `p` in metres.
///
/// `r` is expected to be a rotation matrix. [`Pose::identity`], [`Pose::from_rotation_vector`],
/// [`exp`] and the compositions produce one; [`Pose::new`] and the public fields take what
/// they are given. [`Pose::check`] tells whether a pose is one (finite, and `r` a rotation
/// within [`ROTATION_DEFECT_MAX`]); the planner's constructor (start and goal) and the
/// loop's ([`VisualFeedbackLoop::new`](crate::controller::VisualFeedbackLoop::new): the
/// observer's estimate, a constant reference) refuse a pose it refuses, by name, and so do
/// the simulator's scenario files. A pose handed over later ([`VisualMotionObserver::set_estimate`](crate::observer::VisualMotionObserver::set_estimate))
/// is the application's to check, or to repair with [`Pose::renormalize`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Rotation part `R` (orthonormal, det +1).
    pub r: Matrix3<f64>,
    /// Translation part `p`.
    pub p: Vector3<f64>,
}

impl Default for Pose {
    fn default() -> Self {
        Self::identity()
    }
}

impl Pose {
    /// The identity pose, the equilibrium of every error pose.
    pub fn identity() -> Self {
        Self {
            r: Matrix3::identity(),
            p: Vector3::zeros(),
        }
    }

    /// Builds a pose from its two parts, as given: neither `r`'s orthonormality nor the
    /// finiteness of either part is checked (see the type's documentation).
    pub fn new(r: Matrix3<f64>, p: Vector3<f64>) -> Self {
        Self { r, p }
    }

    /// Builds `(exp(hat(xi_theta)), p)` from the translation `p` (m), given **first**, and
    /// the rotation vector `xi_theta` (unit axis `xi` times the angle `theta` in rad), as the
    /// paper gives orientations: `Pose::from_rotation_vector(Vector3::new(0.2, 0.2, -1.35),
    /// Vector3::new(0.0, 0.0, FRAC_PI_2))` is the translation `(0.2, 0.2, -1.35)` m with a
    /// quarter turn about `z`.
    pub fn from_rotation_vector(p: Vector3<f64>, xi_theta: Vector3<f64>) -> Self {
        Self {
            r: exp_so3(&xi_theta),
            p,
        }
    }

    /// Composition `self * other` (apply `other` first).
    pub fn compose(&self, other: &Pose) -> Pose {
        Pose {
            r: self.r * other.r,
            p: self.r * other.p + self.p,
        }
    }

    /// Inverse `(R^T, -R^T p)`.
    pub fn inverse(&self) -> Pose {
        let rt = self.r.transpose();
        Pose {
            r: rt,
            p: -(rt * self.p),
        }
    }

    /// `self^-1 * other` without forming the inverse explicitly.
    pub fn inverse_compose(&self, other: &Pose) -> Pose {
        let rt = self.r.transpose();
        Pose {
            r: rt * other.r,
            p: rt * (other.p - self.p),
        }
    }

    /// `g q = R q + p` for a point `q`.
    pub fn transform_point(&self, q: &Vector3<f64>) -> Vector3<f64> {
        self.r * q + self.p
    }

    /// `Ad_g = [[R, hat(p) R], [0, R]]`, which maps body twists of the child frame to the
    /// parent frame: `hat(Ad_g V) = g hat(V) g^-1`.
    pub fn adjoint(&self) -> Matrix6<f64> {
        let mut a = Matrix6::zeros();
        let phr = hat(&self.p) * self.r;
        a.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.r);
        a.fixed_view_mut::<3, 3>(0, 3).copy_from(&phr);
        a.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.r);
        a
    }

    /// `Ad_{g^-1} = [[R^T, -R^T hat(p)], [0, R^T]]`, computed without inverting `Ad_g`.
    pub fn adjoint_inv(&self) -> Matrix6<f64> {
        let mut a = Matrix6::zeros();
        let rt = self.r.transpose();
        let m = -(rt * hat(&self.p));
        a.fixed_view_mut::<3, 3>(0, 0).copy_from(&rt);
        a.fixed_view_mut::<3, 3>(0, 3).copy_from(&m);
        a.fixed_view_mut::<3, 3>(3, 3).copy_from(&rt);
        a
    }

    /// `Ad_g V` without building the 6x6 matrix (the per-period path uses this).
    pub fn adjoint_apply(&self, v: &Twist) -> Twist {
        let lin = Vector3::new(v[0], v[1], v[2]);
        let ang = Vector3::new(v[3], v[4], v[5]);
        let rw = self.r * ang;
        let top = self.r * lin + self.p.cross(&rw);
        Twist::new(top[0], top[1], top[2], rw[0], rw[1], rw[2])
    }

    /// `Ad_{g^-1} V` without building the 6x6 matrix.
    pub fn adjoint_inv_apply(&self, v: &Twist) -> Twist {
        let lin = Vector3::new(v[0], v[1], v[2]);
        let ang = Vector3::new(v[3], v[4], v[5]);
        let rt = self.r.transpose();
        let top = rt * (lin - self.p.cross(&ang));
        let bot = rt * ang;
        Twist::new(top[0], top[1], top[2], bot[0], bot[1], bot[2])
    }

    /// Error vector `e(g) = [p; sk(R)^vee]` used as the output of the passive error system.
    pub fn error_vector(&self) -> Twist {
        let r = vee(&sk(&self.r));
        Twist::new(self.p[0], self.p[1], self.p[2], r[0], r[1], r[2])
    }

    /// Rotation error function `phi(R) = tr(I - R)/2 = 1 - cos(theta)`.
    pub fn phi(&self) -> f64 {
        phi(&self.r)
    }

    /// Rotation angle `theta` in `[0, pi]`, the quantity bounded by Theorem 1.
    pub fn rotation_angle(&self) -> f64 {
        rotation_angle(&self.r)
    }

    /// Quaternion `[w, x, y, z]` of the rotation part, with `w >= 0`.
    pub fn quaternion(&self) -> Quaternion {
        rotation_to_quaternion(&self.r)
    }

    /// Largest entry of `|R^T R - I|`, plus `|det R - 1|`: how far `r` is from a rotation.
    pub fn orthonormality_defect(&self) -> f64 {
        let d = self.r.transpose() * self.r - Matrix3::identity();
        d.amax() + (self.r.determinant() - 1.0).abs()
    }

    /// True when every entry of `r` and `p` is a finite number.
    pub fn is_finite(&self) -> bool {
        self.r.iter().chain(self.p.iter()).all(|x| x.is_finite())
    }

    /// Checks that the pose can be used as one: every entry finite, and `r` a rotation
    /// within [`ROTATION_DEFECT_MAX`]. The library's constructors that take a pose from
    /// their caller (the planner's start and goal, the loop's constant reference) and the
    /// simulator's scenario files refuse a pose by this test.
    pub fn check(&self) -> Result<(), PoseError> {
        if !self.is_finite() {
            return Err(PoseError::NotFinite);
        }
        let defect = self.orthonormality_defect();
        if defect > ROTATION_DEFECT_MAX {
            return Err(PoseError::NotARotation { defect });
        }
        Ok(())
    }

    /// Re-orthonormalises `r` (polar projection by a few Newton steps on `R (3I - R^T R)/2`),
    /// to remove the drift that long products of rotations accumulate.
    pub fn renormalize(&mut self) {
        for _ in 0..2 {
            let rtr = self.r.transpose() * self.r;
            self.r = self.r * (Matrix3::identity() * 3.0 - rtr) * 0.5;
        }
    }
}

impl From<IsometryMatrix3<f64>> for Pose {
    fn from(g: IsometryMatrix3<f64>) -> Self {
        Self::new(*g.rotation.matrix(), g.translation.vector)
    }
}

impl From<Pose> for IsometryMatrix3<f64> {
    /// The pose as nalgebra's isometry; `r` is taken as a rotation unchecked (the
    /// constructors here produce rotations, and the simulator validates user poses).
    fn from(g: Pose) -> Self {
        IsometryMatrix3::from_parts(
            Translation3::from(g.p),
            Rotation3::from_matrix_unchecked(g.r),
        )
    }
}

impl Mul for Pose {
    type Output = Pose;
    fn mul(self, rhs: Pose) -> Pose {
        self.compose(&rhs)
    }
}

impl Mul<&Pose> for &Pose {
    type Output = Pose;
    fn mul(self, rhs: &Pose) -> Pose {
        self.compose(rhs)
    }
}

/// `hat(w)`: the skew matrix with `hat(w) q = w x q` (nalgebra's cross matrix).
pub fn hat(w: &Vector3<f64>) -> Matrix3<f64> {
    w.cross_matrix()
}

/// `vee(M)`: inverse of [`hat`]; reads the skew part only, so `vee(hat(w)) = w` exactly and
/// a non-skew input is first projected onto the skew matrices.
pub fn vee(m: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(
        0.5 * (m[(2, 1)] - m[(1, 2)]),
        0.5 * (m[(0, 2)] - m[(2, 0)]),
        0.5 * (m[(1, 0)] - m[(0, 1)]),
    )
}

/// `sk(R) = (R - R^T)/2`; `sk(R)^vee = sin(theta) xi`.
pub fn sk(r: &Matrix3<f64>) -> Matrix3<f64> {
    (r - r.transpose()) * 0.5
}

/// `phi(R) = tr(I - R)/2`.
pub fn phi(r: &Matrix3<f64>) -> f64 {
    0.5 * (3.0 - r.trace())
}

/// How far one pose is from another, in the two figures a tolerance is stated in: the
/// translation norm and the rotation angle of `a^-1 b`, as the simulator states a final
/// error. It is what a tour asks before it moves on
/// ([`VisualFeedbackLoop::goal_distance`](crate::controller::VisualFeedbackLoop::goal_distance)).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct PoseDistance {
    /// `|p|` of `a^-1 b` (m).
    pub position: f64,
    /// Rotation angle of `a^-1 b` (rad, in `[0, pi]`).
    pub rotation: f64,
}

impl PoseDistance {
    /// The distance from `a` to `b`.
    pub fn between(a: &Pose, b: &Pose) -> Self {
        let e = a.inverse_compose(b);
        Self {
            position: e.p.norm(),
            rotation: e.rotation_angle(),
        }
    }

    /// Whether both figures are at most `tolerance`'s (a NaN figure is not within any).
    pub fn within(&self, tolerance: &PoseDistance) -> bool {
        self.position <= tolerance.position && self.rotation <= tolerance.rotation
    }
}

/// Rotation angle in `[0, pi]`, from `atan2(|sk(R)^vee|, (tr R - 1)/2)`, which stays accurate
/// at both ends where `acos` of the trace alone would not.
pub fn rotation_angle(r: &Matrix3<f64>) -> f64 {
    let s = vee(&sk(r)).norm();
    let c = 0.5 * (r.trace() - 1.0);
    math::atan2(s, c)
}

/// The matrix `ad_V = [[hat(w), hat(v)], [0, hat(w)]]` of the Lie bracket on se(3):
/// `hat(ad_V U) = [hat(V), hat(U)]`.
pub fn ad(v: &Twist) -> Matrix6<f64> {
    let hv = hat(&Vector3::new(v[0], v[1], v[2]));
    let hw = hat(&Vector3::new(v[3], v[4], v[5]));
    let mut a = Matrix6::zeros();
    a.fixed_view_mut::<3, 3>(0, 0).copy_from(&hw);
    a.fixed_view_mut::<3, 3>(0, 3).copy_from(&hv);
    a.fixed_view_mut::<3, 3>(3, 3).copy_from(&hw);
    a
}

/// `sin(x)/x`, by series near 0.
fn sinc(x: f64) -> f64 {
    if x.abs() < SMALL_ANGLE {
        let x2 = x * x;
        1.0 - x2 / 6.0 * (1.0 - x2 / 20.0 * (1.0 - x2 / 42.0))
    } else {
        math::sin(x) / x
    }
}

/// The coefficients `A = sin(t)/t`, `B = (1 - cos t)/t^2`, `C = (t - sin t)/t^3` of the
/// Rodrigues formula and of the left Jacobian of SO(3).
fn rodrigues_coefficients(theta: f64) -> (f64, f64, f64) {
    let a = sinc(theta);
    let h = sinc(0.5 * theta);
    // 1 - cos t = 2 sin^2(t/2): no cancellation at small t.
    let b = 0.5 * h * h;
    let c = if theta < SMALL_ANGLE {
        let t2 = theta * theta;
        1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0 - t2 * t2 * t2 / 362_880.0
    } else {
        (theta - math::sin(theta)) / (theta * theta * theta)
    };
    (a, b, c)
}

/// `exp(hat(w))` by the Rodrigues formula, with the same coefficients as the translation
/// part of [`exp`] (nalgebra's `Rotation3::from_scaled_axis` agrees to about 3e-15; it is
/// not used so that the rotation and the translation of an SE(3) exponential come from one
/// evaluation of the coefficients, and the reproduction keeps its digits).
pub fn exp_so3(w: &Vector3<f64>) -> Matrix3<f64> {
    let theta = w.norm();
    let (a, b, _) = rodrigues_coefficients(theta);
    let k = hat(w);
    Matrix3::identity() + k * a + k * k * b
}

/// Rotation vector `xi theta` of `R` with `theta` in `[0, pi]`.
///
/// For `theta > pi/2` the axis is taken from the symmetric part `(R + R^T)/2 - cos(theta) I =
/// (1 - cos theta) xi xi^T`, whose largest column is well conditioned, and only its sign from
/// `sk(R)`; this keeps full precision up to and at `theta = pi` (where either sign is valid).
pub fn log_so3(r: &Matrix3<f64>) -> Vector3<f64> {
    let s = vee(&sk(r));
    let sin_t = s.norm();
    let cos_t = 0.5 * (r.trace() - 1.0);
    let theta = math::atan2(sin_t, cos_t);
    if cos_t >= 0.0 {
        // theta <= pi/2: theta / sin(theta) is bounded and smooth.
        s / sinc(theta)
    } else {
        let b = (r + r.transpose()) * 0.5 - Matrix3::identity() * cos_t;
        let one_minus_cos = 1.0 - cos_t;
        let k = if b[(0, 0)] >= b[(1, 1)] && b[(0, 0)] >= b[(2, 2)] {
            0
        } else if b[(1, 1)] >= b[(2, 2)] {
            1
        } else {
            2
        };
        let col: Vector3<f64> = b.column(k).into_owned();
        let denom = math::sqrt(b[(k, k)].max(0.0) * one_minus_cos);
        if denom <= 0.0 {
            return s / sinc(theta);
        }
        let mut axis = col / denom;
        if axis.dot(&s) < 0.0 {
            axis = -axis;
        }
        axis * theta
    }
}

/// Left Jacobian of SO(3), `I + B hat(w) + C hat(w)^2`: the map from `v` to the translation of
/// `exp([v; w]^)`.
fn left_jacobian_so3(w: &Vector3<f64>) -> Matrix3<f64> {
    let theta = w.norm();
    let (_, b, c) = rodrigues_coefficients(theta);
    let k = hat(w);
    Matrix3::identity() + k * b + k * k * c
}

/// Inverse of the left Jacobian, `I - hat(w)/2 + D hat(w)^2` with
/// `D = (1 - (t/2) cot(t/2)) / t^2`, finite on `[0, pi]`.
fn left_jacobian_so3_inv(w: &Vector3<f64>) -> Matrix3<f64> {
    let theta = w.norm();
    let d = if theta < SMALL_ANGLE {
        let t2 = theta * theta;
        1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30_240.0
    } else {
        let h = 0.5 * theta;
        (1.0 - h * math::cos(h) / math::sin(h)) / (theta * theta)
    };
    let k = hat(w);
    Matrix3::identity() - k * 0.5 + k * k * d
}

/// `exp(hat(V))` for a twist `V = [v; w]` (exact closed form).
pub fn exp(v: &Twist) -> Pose {
    let lin = Vector3::new(v[0], v[1], v[2]);
    let ang = Vector3::new(v[3], v[4], v[5]);
    Pose {
        r: exp_so3(&ang),
        p: left_jacobian_so3(&ang) * lin,
    }
}

/// Principal logarithm: the twist `V` with `|w| <= pi` and `exp(hat(V)) = g`.
pub fn log(g: &Pose) -> Twist {
    let w = log_so3(&g.r);
    let v = left_jacobian_so3_inv(&w) * g.p;
    Twist::new(v[0], v[1], v[2], w[0], w[1], w[2])
}

/// Unit quaternion `[w, x, y, z]` (scalar first) with `w >= 0` of a rotation matrix, by
/// nalgebra's conversion (which extracts the largest component first, so no division by a
/// small number occurs).
pub fn rotation_to_quaternion(r: &Matrix3<f64>) -> Quaternion {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r));
    let q = Quaternion::new(q.w, q.i, q.j, q.k);
    if q[0] < 0.0 { -q } else { q }
}

/// Packs `(g_ec, g_ee)` into the prediction state `X = [p_ec, q_ec, p_ee, q_ee]`.
pub fn pack_state(g_ec: &Pose, g_ee: &Pose) -> PackedState {
    let mut x = [0.0; 14];
    for (offset, g) in [(0usize, g_ec), (7, g_ee)] {
        let q = g.quaternion();
        x[offset..offset + 3].copy_from_slice(g.p.as_slice());
        x[offset + 3..offset + 7].copy_from_slice(q.as_slice());
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use core::f64::consts::PI;
    use nalgebra::Matrix4;
    use proptest::prelude::*;

    #[test]
    fn a_pose_distance_is_the_translation_in_the_first_frame_and_the_relative_angle() {
        // a turned a quarter about z at the origin, b at (0.3, 0.4, 0.12) turned a third of
        // a turn about z: a^-1 b's translation is a's transpose of (0.3, 0.4, 0.12), norm
        // 0.5142; the relative rotation is pi/3 - pi/2 about z, angle pi/6.
        let a = Pose::from_rotation_vector(Vector3::zeros(), Vector3::new(0.0, 0.0, PI / 2.0));
        let b = Pose::from_rotation_vector(
            Vector3::new(0.3, 0.4, 0.12),
            Vector3::new(0.0, 0.0, PI / 3.0),
        );
        let d = PoseDistance::between(&a, &b);
        assert_relative_eq!(d.position, (0.25f64 + 0.0144).sqrt(), epsilon = 1e-15);
        assert_relative_eq!(d.rotation, PI / 6.0, epsilon = 1e-15);
        let tight = PoseDistance {
            position: 0.52,
            rotation: 0.53,
        };
        assert!(d.within(&tight));
        assert!(!d.within(&PoseDistance {
            position: 0.5,
            ..tight
        }));
        assert!(
            !d.within(&PoseDistance {
                rotation: 0.52,
                ..tight
            }),
            "pi/6 = 0.5236"
        );
        let nan = PoseDistance {
            position: f64::NAN,
            rotation: 0.0,
        };
        assert!(!nan.within(&tight), "a NaN distance is within no tolerance");
    }

    fn vec3(range: f64) -> impl Strategy<Value = Vector3<f64>> {
        prop::array::uniform3(-range..range).prop_map(Vector3::from)
    }

    /// A rotation vector with angle in `[0, max_angle]` and a random axis.
    fn rotvec(max_angle: f64) -> impl Strategy<Value = Vector3<f64>> {
        (vec3(1.0), 0.0..max_angle).prop_filter_map("axis too short", |(a, t)| {
            let n = a.norm();
            (n > 1e-3).then(|| a / n * t)
        })
    }

    fn pose() -> impl Strategy<Value = Pose> {
        (vec3(2.0), rotvec(PI)).prop_map(|(p, w)| Pose::from_rotation_vector(p, w))
    }

    fn twist(max_angle: f64) -> impl Strategy<Value = Twist> {
        (vec3(2.0), rotvec(max_angle))
            .prop_map(|(v, w)| Twist::new(v[0], v[1], v[2], w[0], w[1], w[2]))
    }

    /// `[[hat(w), v], [0, 0]]`, the 4x4 element of se(3) of a twist.
    fn hat_twist(v: &Twist) -> Matrix4<f64> {
        let mut m = Matrix4::zeros();
        m.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&hat(&Vector3::new(v[3], v[4], v[5])));
        m[(0, 3)] = v[0];
        m[(1, 3)] = v[1];
        m[(2, 3)] = v[2];
        m
    }

    /// The 4x4 homogeneous matrix of a pose, through nalgebra's isometry.
    fn homogeneous(g: &Pose) -> Matrix4<f64> {
        IsometryMatrix3::from(*g).to_homogeneous()
    }

    /// exp by the matrix power series, an implementation independent of the closed form.
    fn exp_series(v: &Twist) -> Matrix4<f64> {
        let x = hat_twist(v);
        let mut term = Matrix4::identity();
        let mut sum = Matrix4::identity();
        for k in 1..60 {
            term = term * x / k as f64;
            sum += term;
        }
        sum
    }

    proptest! {
        #[test]
        fn exp_matches_power_series(v in twist(3.0)) {
            let g = homogeneous(&exp(&v));
            let s = exp_series(&v);
            prop_assert!((g - s).amax() < 1e-12, "{}", (g - s).amax());
        }

        #[test]
        fn log_exp_round_trip(v in twist(PI - 1e-6)) {
            let back = log(&exp(&v));
            // The conditioning of log worsens like 1/(pi - theta) only through the axis sign,
            // which is resolved exactly away from pi; 1e-9 absolute covers |v| <= 3.5.
            prop_assert!((back - v).amax() < 1e-9, "{} vs {}", back, v);
        }

        #[test]
        fn exp_log_round_trip(g in pose()) {
            let h = exp(&log(&g));
            prop_assert!((h.r - g.r).amax() < 1e-12);
            prop_assert!((h.p - g.p).amax() < 1e-11);
        }

        #[test]
        fn exp_log_round_trip_near_pi(p in vec3(2.0), axis in rotvec(1.0), d in 0.0..1e-6f64) {
            let w = axis.normalize() * (PI - d);
            let g = Pose::from_rotation_vector(p, w);
            let h = exp(&log(&g));
            prop_assert!((h.r - g.r).amax() < 1e-12);
            prop_assert!((h.p - g.p).amax() < 1e-10);
        }

        #[test]
        fn log_small_angles(p in vec3(1.0), axis in rotvec(1.0), e in -14.0..-1.0f64) {
            let w = axis.normalize() * 10f64.powf(e);
            let v = Twist::new(p[0], p[1], p[2], w[0], w[1], w[2]);
            let back = log(&exp(&v));
            prop_assert!((back - v).amax() < 1e-14 * (1.0 + v.amax()));
        }

        #[test]
        fn adjoint_of_product_is_product_of_adjoints(a in pose(), b in pose()) {
            let lhs = (a * b).adjoint();
            let rhs = a.adjoint() * b.adjoint();
            prop_assert!((lhs - rhs).amax() < 1e-12);
        }

        #[test]
        fn adjoint_conjugates_twists(g in pose(), v in twist(3.0)) {
            let lhs = hat_twist(&(g.adjoint() * v));
            let gm = homogeneous(&g);
            let rhs = gm * hat_twist(&v) * homogeneous(&g.inverse());
            prop_assert!((lhs - rhs).amax() < 1e-12);
            prop_assert!((g.adjoint_apply(&v) - g.adjoint() * v).amax() < 1e-12);
        }

        #[test]
        fn adjoint_inverse_forms_agree(g in pose(), v in twist(3.0)) {
            let a = g.adjoint_inv();
            prop_assert!((a - g.inverse().adjoint()).amax() < 1e-12);
            prop_assert!((a * g.adjoint() - Matrix6::identity()).amax() < 1e-12);
            prop_assert!((g.adjoint_inv_apply(&v) - a * v).amax() < 1e-12);
        }

        #[test]
        fn quaternion_and_matrix_agree(w in rotvec(PI)) {
            let r = exp_so3(&w);
            let q = rotation_to_quaternion(&r);
            prop_assert!(q[0] >= 0.0);
            prop_assert!((q.norm() - 1.0).abs() < 1e-15);
            // Independent reference: q = (cos(t/2), sin(t/2) xi).
            let t = w.norm();
            let mut qref = Quaternion::new(
                (0.5 * t).cos(), 0.0, 0.0, 0.0,
            );
            let s = (0.5 * t).sin() / t;
            qref[1] = w[0] * s; qref[2] = w[1] * s; qref[3] = w[2] * s;
            // Near w = 0 the two signs coincide; near pi either sign is valid.
            let d = (q - qref).amax().min((q + qref).amax());
            prop_assert!(d < 1e-12, "{} vs {}", q, qref);
            let back = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]))
                .to_rotation_matrix();
            prop_assert!((back.matrix() - r).amax() < 1e-12);
        }

        #[test]
        fn packed_state_holds_the_positions_and_the_rotations(a in pose(), b in pose()) {
            let x = pack_state(&a, &b);
            for (g, at) in [(&a, 0), (&b, 7)] {
                prop_assert!(x[at..at + 3] == *g.p.as_slice());
                let q = nalgebra::Quaternion::new(x[at + 3], x[at + 4], x[at + 5], x[at + 6]);
                let r = UnitQuaternion::from_quaternion(q).to_rotation_matrix();
                prop_assert!((r.matrix() - g.r).amax() < 1e-12);
                prop_assert!(x[at + 3] >= 0.0);
            }
            // The generated error vector of the packed state is e(g) = [p; sk(R)^vee] of each.
            let e = crate::controller::error_state(&x);
            let direct = [a.error_vector(), b.error_vector()];
            for k in 0..12 {
                prop_assert!((e[k] - direct[k / 6][k % 6]).abs() < 1e-12);
            }
        }
    }

    /// Why `log_so3` is not nalgebra's `scaled_axis`: for small angles the latter takes the
    /// angle from `acos((tr R - 1) / 2)`, which has lost most digits below ~1e-7 rad, while
    /// the closed form here keeps full relative precision.
    #[test]
    fn log_keeps_small_angles_that_nalgebra_loses() {
        let w = Vector3::new(3.0, -2.0, 1.0).normalize() * 1e-8;
        let r = exp_so3(&w);
        let own = (log_so3(&r) - w).norm() / w.norm();
        let theirs = (Rotation3::from_matrix_unchecked(r).scaled_axis() - w).norm() / w.norm();
        assert!(own < 1e-14, "{own:e}");
        assert!(
            theirs > 1e-3,
            "nalgebra now keeps small angles ({theirs:e}): use it"
        );
    }

    #[test]
    fn log_at_exactly_pi() {
        for axis in [
            Vector3::x(),
            Vector3::y(),
            Vector3::z(),
            Vector3::new(1.0, -2.0, 0.5),
        ] {
            let w = axis.normalize() * PI;
            let g = Pose::from_rotation_vector(Vector3::new(0.3, -0.1, 2.0), w);
            let v = log(&g);
            let back = Vector3::new(v[3], v[4], v[5]);
            assert_relative_eq!(back.norm(), PI, epsilon = 1e-12);
            assert!((back - w).amax().min((back + w).amax()) < 1e-12);
            let h = exp(&v);
            assert!((h.r - g.r).amax() < 1e-12 && (h.p - g.p).amax() < 1e-12);
        }
    }

    #[test]
    fn error_vector_and_phi() {
        let w = Vector3::new(0.1, -0.4, 0.3);
        let g = Pose::from_rotation_vector(Vector3::new(1.0, 2.0, 3.0), w);
        let e = g.error_vector();
        let t = w.norm();
        let expect = w / t * t.sin();
        assert_relative_eq!(Vector3::new(e[3], e[4], e[5]), expect, epsilon = 1e-15);
        assert_relative_eq!(g.phi(), 1.0 - t.cos(), epsilon = 1e-15);
        assert_relative_eq!(g.rotation_angle(), t, epsilon = 1e-15);
    }

    #[test]
    fn isometry_conversions_round_trip_and_compose_alike() {
        let a =
            Pose::from_rotation_vector(Vector3::new(0.1, -0.2, 1.3), Vector3::new(0.3, 0.2, -0.9));
        let b =
            Pose::from_rotation_vector(Vector3::new(-0.4, 0.5, 0.2), Vector3::new(-1.2, 0.4, 2.0));
        assert_eq!(Pose::from(IsometryMatrix3::from(a)), a);
        let ab = Pose::from(IsometryMatrix3::from(a) * IsometryMatrix3::from(b));
        assert!((ab.r - a.compose(&b).r).amax() < 1e-15 && (ab.p - a.compose(&b).p).amax() < 1e-15);
        let inv = Pose::from(IsometryMatrix3::from(a).inverse());
        assert!((inv.r - a.inverse().r).amax() < 1e-15 && (inv.p - a.inverse().p).amax() < 1e-15);
    }
}
