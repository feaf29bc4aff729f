//! The pinhole camera as a geometric model (docs/notes/camera.md): projection (4) and image
//! Jacobian (23) through the generated per-point kernels, the field of view, and the
//! least-squares pseudo-inverse the observer and the planner share. A sensor (noise, frame
//! rate, latency) is the application's: the simulator has one.
//!
//! The number of points `n` is a run-time value, from [`MIN_POINTS`] up to a compile-time
//! capacity `P` (the const parameter of [`CameraModel`], [`Features`] and
//! [`ImageJacobian`], [`DEFAULT_CAPACITY`] unless named). Every buffer holds `P` points and
//! uses the first `n`, so nothing allocates; the kernels are per point, so no kernel depends
//! on `n`, and `J^T J` is 6x6 whatever `n` is.

use core::fmt;
use core::ops::{Deref, DerefMut, Sub};

use nalgebra::{Dyn, Matrix6, MatrixView, MatrixViewMut, SMatrix, U6, Vector3};

use crate::se3::{Pose, Twist};

use pvfc_kernels::Num;
use pvfc_kernels::camera as kernels;

#[cfg(test)]
pub(crate) mod reference;

/// The point capacity of the library's types when none is named: 16 points, 32 features.
/// A control period costs time linear in the points actually used (`n`), but every buffer
/// is sized for the capacity (a [`Features`] is `16 P + 8` bytes, an [`ImageJacobian`]
/// `96 P + 8`), so a larger capacity costs stack space and copies, not arithmetic. Name
/// another one as the const parameter: `CameraModel::<32>::with_capacity(..)`.
pub const DEFAULT_CAPACITY: usize = 16;

/// The fewest points the controller works with. The observer recovers the 6-DOF pose error
/// by the least-squares solve with `J^T J = sum_i J_i^T J_i`, a sum of rank-2 blocks, which
/// can be invertible only from three points on (2n >= 6); three non-collinear points give
/// an invertible `J^T J` away from the degenerate poses (the camera on the cylinder through
/// them), which [`normal_solve`] detects. The pose from three points is only locally unique
/// (P3P has up to four solutions), which the observer and planner, both local, do not need;
/// four or more points (the paper uses four) remove the ambiguity.
pub const MIN_POINTS: usize = 3;

/// Per-feature values of up to `P` points: the stacked image features
/// `[fx1, fy1, fx2, fy2, ...]` in pixels, or anything indexed like them (the planner's gains
/// `K_s`). A fixed-capacity buffer (nalgebra storage, a `2 x P` matrix whose column `i` is
/// point `i`) with a length of `2n`; it dereferences to the slice of its `2n` values, so it
/// indexes and iterates like one.
#[derive(Clone, Copy)]
pub struct Features<const P: usize = DEFAULT_CAPACITY> {
    data: SMatrix<f64, 2, P>,
    points: usize,
}

impl<const P: usize> Features<P> {
    /// The capacity in points.
    pub const CAPACITY: usize = P;

    /// `n` points' worth of zeros.
    ///
    /// # Panics
    /// If `points > P` (the capacity is a type parameter, so this is a programming error;
    /// [`Features::from_slice`] checks values of unknown length instead).
    pub fn zeros(points: usize) -> Self {
        assert!(
            points <= P,
            "{points} points exceed the capacity of {P} points"
        );
        Self {
            data: SMatrix::zeros(),
            points,
        }
    }

    /// `n` points' worth of one value (a uniform gain, for instance).
    ///
    /// # Panics
    /// If `points > P`, as [`Features::zeros`].
    pub fn repeat(points: usize, value: f64) -> Self {
        let mut f = Self::zeros(points);
        f.fill(value);
        f
    }

    /// The values `[fx1, fy1, ...]`: an even number, at most `2 P`.
    pub fn from_slice(values: &[f64]) -> Result<Self, CameraError> {
        if !values.len().is_multiple_of(2) || values.len() > 2 * P {
            return Err(CameraError::FeatureCount {
                got: values.len(),
                expected: None,
                capacity: P,
            });
        }
        let mut f = Self::zeros(values.len() / 2);
        f.copy_from_slice(values);
        Ok(f)
    }

    /// The number of points `n` (half the number of values).
    pub fn points(&self) -> usize {
        self.points
    }

    /// The values as a slice of `2n`.
    pub fn as_slice(&self) -> &[f64] {
        &self.data.as_slice()[..2 * self.points]
    }

    /// The values as a mutable slice of `2n`.
    pub fn as_mut_slice(&mut self) -> &mut [f64] {
        &mut self.data.as_mut_slice()[..2 * self.points]
    }

    /// `(fx, fy)` of point `i`.
    ///
    /// # Panics
    /// If `i >= n`.
    pub fn point(&self, i: usize) -> (f64, f64) {
        assert!(i < self.points, "point {i} of {}", self.points);
        (self.data[(0, i)], self.data[(1, i)])
    }

    /// The values as a nalgebra column vector view (`2n x 1`), for linear algebra.
    pub fn as_vector(&self) -> MatrixView<'_, f64, Dyn, nalgebra::U1> {
        MatrixView::from_slice_generic(self.as_slice(), Dyn(2 * self.points), nalgebra::U1)
    }

    /// `max |value|` (0 for no points).
    pub fn amax(&self) -> f64 {
        self.iter().fold(0.0, |m, v| m.max(v.abs()))
    }

    /// The Euclidean norm.
    pub fn norm(&self) -> f64 {
        self.as_vector().norm()
    }
}

impl<const P: usize> Deref for Features<P> {
    type Target = [f64];
    fn deref(&self) -> &[f64] {
        self.as_slice()
    }
}

impl<const P: usize> DerefMut for Features<P> {
    fn deref_mut(&mut self) -> &mut [f64] {
        self.as_mut_slice()
    }
}

impl<const P: usize> PartialEq for Features<P> {
    fn eq(&self, other: &Self) -> bool {
        self.as_slice() == other.as_slice()
    }
}

impl<const P: usize> fmt::Debug for Features<P> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_list().entries(self.iter()).finish()
    }
}

impl<const P: usize> Sub for Features<P> {
    type Output = Features<P>;

    /// The difference of two images of the same point count.
    ///
    /// # Panics
    /// If the point counts differ.
    fn sub(mut self, rhs: Features<P>) -> Features<P> {
        assert_eq!(
            self.points, rhs.points,
            "feature vectors of different sizes"
        );
        for (o, r) in self.iter_mut().zip(rhs.iter()) {
            *o -= r;
        }
        self
    }
}

impl<const P: usize> Sub for &Features<P> {
    type Output = Features<P>;
    fn sub(self, rhs: &Features<P>) -> Features<P> {
        *self - *rhs
    }
}

#[cfg(feature = "serde")]
impl<const P: usize> serde::Serialize for Features<P> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(self.iter())
    }
}

#[cfg(feature = "serde")]
impl<'de, const P: usize> serde::Deserialize<'de> for Features<P> {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_seq(FeaturesVisitor::<P>)
    }
}

/// Reads an array of at most `2 P` numbers, two per point.
#[cfg(feature = "serde")]
pub(crate) struct FeaturesVisitor<const P: usize>;

#[cfg(feature = "serde")]
impl<'de, const P: usize> serde::de::Visitor<'de> for FeaturesVisitor<P> {
    type Value = Features<P>;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "an array of an even number of values (two per point), at most {} ({P} points, the controller's capacity)",
            2 * P
        )
    }

    fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
        let mut values = [0.0; 2];
        let mut f = Features::<P>::zeros(0);
        let mut len = 0usize;
        while let Some(v) = seq.next_element::<f64>()? {
            if len >= 2 * P {
                return Err(serde::de::Error::invalid_length(len + 1, &self));
            }
            values[len % 2] = v;
            len += 1;
            if len.is_multiple_of(2) {
                f.points += 1;
                f.as_mut_slice()[len - 2..].copy_from_slice(&values);
            }
        }
        if !len.is_multiple_of(2) {
            return Err(serde::de::Error::invalid_length(len, &self));
        }
        Ok(f)
    }
}

/// Image Jacobian `J_L(g)` of eq. (23), `2n x 6`: `d f(g exp(eps^)) / d eps` at `eps = 0`,
/// for up to `P` points. Stored column-major in a fixed-capacity buffer (the first `12 n`
/// values of a nalgebra `12 x P` matrix), viewed as a `2n x 6` nalgebra matrix.
#[derive(Clone, Copy)]
pub struct ImageJacobian<const P: usize = DEFAULT_CAPACITY> {
    data: SMatrix<f64, 12, P>,
    points: usize,
}

impl<const P: usize> ImageJacobian<P> {
    /// A zero Jacobian of `n` points.
    ///
    /// # Panics
    /// If `points > P`.
    pub fn zeros(points: usize) -> Self {
        assert!(
            points <= P,
            "{points} points exceed the capacity of {P} points"
        );
        Self {
            data: SMatrix::zeros(),
            points,
        }
    }

    /// The number of points `n` (half the number of rows).
    pub fn points(&self) -> usize {
        self.points
    }

    /// The `2n x 6` matrix as a nalgebra view.
    pub fn view(&self) -> MatrixView<'_, f64, Dyn, U6> {
        let rows = 2 * self.points;
        MatrixView::from_slice_generic(&self.data.as_slice()[..6 * rows], Dyn(rows), U6)
    }

    /// The `2n x 6` matrix as a mutable nalgebra view.
    pub fn view_mut(&mut self) -> MatrixViewMut<'_, f64, Dyn, U6> {
        let rows = 2 * self.points;
        MatrixViewMut::from_slice_generic(&mut self.data.as_mut_slice()[..6 * rows], Dyn(rows), U6)
    }

    /// `J^T r` for a feature-space vector `r` of the same point count (the columns' dot
    /// products with `r`, in row order).
    ///
    /// # Panics
    /// If the point counts differ.
    pub fn tr_mul(&self, r: &Features<P>) -> Twist {
        assert_eq!(self.points, r.points, "J^T r of different sizes");
        self.view().tr_mul(&r.as_vector())
    }

    /// `J^T J`, 6x6 whatever `n`: the columns' dot products over the `2n` rows, each entry
    /// of the upper triangle computed once and mirrored (`J^T J` is exactly symmetric, as
    /// `a_k b_k = b_k a_k`).
    pub fn gram(&self) -> Matrix6<f64> {
        let v = self.view();
        let mut m = Matrix6::zeros();
        for i in 0..6 {
            for k in i..6 {
                let d = v.column(i).dot(&v.column(k));
                m[(i, k)] = d;
                m[(k, i)] = d;
            }
        }
        m
    }

    /// `J v`: the feature velocity of the body twist `v`.
    pub fn apply(&self, v: &Twist) -> Features<P> {
        let mut out = Features::zeros(self.points);
        let j = self.view();
        for (row, o) in out.iter_mut().enumerate() {
            *o = j.row(row).transpose().dot(v);
        }
        out
    }

    /// Writes point `i`'s 2x6 block (column-major, as the kernel gives it) into rows
    /// `2i, 2i + 1`.
    fn set_block(&mut self, i: usize, block: &[f64; 12]) {
        let rows = 2 * self.points;
        let columns = self.data.as_mut_slice()[..6 * rows].chunks_exact_mut(rows);
        for (column, pair) in columns.zip(block.as_chunks::<2>().0) {
            column[2 * i..2 * i + 2].copy_from_slice(pair);
        }
    }
}

impl<const P: usize> PartialEq for ImageJacobian<P> {
    fn eq(&self, other: &Self) -> bool {
        self.view() == other.view()
    }
}

impl<const P: usize> fmt::Debug for ImageJacobian<P> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(&self.view(), f)
    }
}

/// Field of view: the open rectangle `x_min < fx < x_max`, `y_min < fy < y_max` in pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Deserialize, serde::Serialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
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

    /// `[min, max]` along feature coordinate `j` (even: x, odd: y), as the navigation
    /// kernels take it.
    pub fn bounds(&self, j: usize) -> [f64; 2] {
        if j.is_multiple_of(2) {
            [self.x_min, self.x_max]
        } else {
            [self.y_min, self.y_max]
        }
    }

    /// Signed distance in pixels from one feature to the nearest edge; negative outside,
    /// and `-inf` for a feature with a NaN coordinate, which is nowhere in the image
    /// (`f64::min` would drop the NaN and measure the other coordinate alone).
    pub fn point_margin(&self, fx: f64, fy: f64) -> f64 {
        if fx.is_nan() || fy.is_nan() {
            return f64::NEG_INFINITY;
        }
        let mx = (fx - self.x_min).min(self.x_max - fx);
        let my = (fy - self.y_min).min(self.y_max - fy);
        mx.min(my)
    }

    /// Smallest [`Fov::point_margin`] over all features: positive iff all are visible.
    pub fn margin<const P: usize>(&self, f: &Features<P>) -> f64 {
        (0..f.points())
            .map(|i| self.point_margin(f[2 * i], f[2 * i + 1]))
            .fold(f64::INFINITY, f64::min)
    }

    /// Normalised coordinates `eta` of eq. (30): the FOV maps onto `(-1, 1)` per coordinate.
    pub fn eta<const P: usize>(&self, f: &Features<P>) -> Features<P> {
        let mut eta = *f;
        for (e, v) in eta.iter_mut().zip(self.etas(f)) {
            *e = v;
        }
        eta
    }

    /// The values of [`Fov::eta`], one by one, without a copy of the image.
    pub fn etas<'a>(&'a self, f: &'a [f64]) -> impl Iterator<Item = f64> + 'a {
        f.iter().enumerate().map(|(j, &v)| {
            let [lo, hi] = self.bounds(j);
            normalise(v, lo, hi)
        })
    }

    /// `max |eta|`: 1 on the FOV boundary, 0 at its centre; `inf` when a coordinate is NaN
    /// (as [`Fov::point_margin`], such a feature is outside).
    pub fn max_abs_eta<const P: usize>(&self, f: &Features<P>) -> f64 {
        self.etas(f).fold(0.0, |m, e| {
            if e.is_nan() {
                f64::INFINITY
            } else {
                m.max(e.abs())
            }
        })
    }
}

fn normalise(v: f64, lo: f64, hi: f64) -> f64 {
    2.0 * v / (hi - lo) - (hi + lo) / (hi - lo)
}

/// Why a pose cannot show the whole target ([`CameraModel::depth_sign`]): a camera sees a
/// point only on one side of its image plane, the same for every point of a run
/// (docs/notes/conventions.md, "Depth sign"). Its message completes a sentence whose
/// subject is the pose ("the goal puts point 3 at depth 0.025, ...").
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DepthError {
    /// A point at depth zero or at one that is not finite: it has no image.
    NoImage {
        /// The point, from 0.
        point: usize,
        /// Its depth (camera-frame `z`, m).
        depth: f64,
    },
    /// A point on the other side of the image plane than the sign required.
    OtherSide {
        /// The point, from 0.
        point: usize,
        /// Its depth (m).
        depth: f64,
        /// The sign required, -1 or 1.
        sign: f64,
        /// Where the sign comes from: the pose's own point 0, or the poses given before.
        against: &'static str,
    },
}

impl fmt::Display for DepthError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            DepthError::NoImage { point, depth } => write!(
                f,
                "puts point {point} at depth {}: it has no image",
                Num(depth)
            ),
            DepthError::OtherSide {
                point,
                depth,
                sign,
                against,
            } => write!(
                f,
                "puts point {point} at depth {}, on the other side of the image plane than \
                 {against} (depth sign {}): a camera cannot see the whole target at both; every \
                 pose of a loop has one depth sign for every point (docs/notes/conventions.md, \
                 'Depth sign')",
                Num(depth),
                if sign < 0.0 { "-" } else { "+" }
            ),
        }
    }
}

impl core::error::Error for DepthError {}

/// Errors of the camera model.
#[derive(Clone, Debug, PartialEq)]
pub enum CameraError {
    /// A number of points outside `MIN_POINTS..=P`.
    PointCount {
        /// Points given.
        got: usize,
        /// [`MIN_POINTS`].
        min: usize,
        /// The capacity `P`.
        capacity: usize,
    },
    /// A feature vector of the wrong length: odd, above the capacity, or not two values per
    /// point of the camera model it meets.
    FeatureCount {
        /// Values given.
        got: usize,
        /// `2n` of the camera model, when there is one.
        expected: Option<usize>,
        /// The capacity `P` in points.
        capacity: usize,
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
    /// An object point's coordinate is NaN or infinite.
    NonFinitePoint {
        /// Index of the point (0-based).
        point: usize,
        /// Its coordinate (0, 1, 2 for x, y, z).
        coordinate: usize,
        /// The value.
        value: f64,
    },
    /// An intrinsic `lx` or `ly` is not finite and > 0: the image would be mirrored,
    /// collapsed or undefined, and the controller would servo to the wrong pose.
    Intrinsic {
        /// `"lx"` or `"ly"`.
        name: &'static str,
        /// The value.
        value: f64,
    },
    /// A field-of-view axis whose bounds are not finite with `min < max`.
    Fov {
        /// `"x"` or `"y"`.
        axis: &'static str,
        /// Its lower bound.
        min: f64,
        /// Its upper bound.
        max: f64,
    },
    /// The points are (nearly) collinear, or coincide: their image cannot fix a pose
    /// ([`spread`] at most [`MIN_SPREAD`]).
    CollinearPoints {
        /// Their [`spread`].
        spread: f64,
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
            CameraError::PointCount { got, min, capacity } => write!(
                f,
                "{got} points given; {min} to {capacity} are supported ({min}: the fewest that \
                 fix a pose; {capacity}: the controller's capacity)"
            ),
            CameraError::FeatureCount {
                got,
                expected: Some(expected),
                ..
            } => write!(
                f,
                "{got} feature values given, {expected} expected (two per point)"
            ),
            CameraError::FeatureCount {
                got,
                expected: None,
                capacity,
            } => write!(
                f,
                "{got} feature values given: two per point are needed, at most {} ({capacity} points)",
                2 * capacity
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
            CameraError::NonFinitePoint {
                point,
                coordinate,
                value,
            } => write!(
                f,
                "camera: object point {point} has coordinate {} = {} (not finite)",
                ["x", "y", "z"][*coordinate],
                Num(*value)
            ),
            CameraError::Intrinsic { name, value } => write!(
                f,
                "camera: intrinsic `{name}` = {}: must be finite and > 0",
                Num(*value)
            ),
            CameraError::Fov { axis, min, max } => write!(
                f,
                "camera: field of view along {axis} has minimum {} and maximum {}: both must \
                 be finite with minimum < maximum",
                Num(*min),
                Num(*max)
            ),
            CameraError::CollinearPoints { spread } => write!(
                f,
                "camera: the object points are collinear or coincide (spread {} <= {}): \
                 their image cannot fix a pose",
                Num(*spread),
                Num(MIN_SPREAD)
            ),
            CameraError::SingularJacobian { pivot_ratio } => write!(
                f,
                "image Jacobian is rank deficient (J^T J pivot ratio {pivot_ratio:e})"
            ),
        }
    }
}

impl core::error::Error for CameraError {}

/// Smallest accepted [`spread`] of a target: below it the pose estimate from the image would
/// lose more than half its significant digits.
pub const MIN_SPREAD: f64 = 1e-8;

/// Largest triangle area over all point triples, over the squared largest pairwise
/// distance: scale free, 0 for collinear or coincident points, about 0.5 for a well-spread
/// target. Quadratic in the triples, which is nothing at the supported point counts.
pub fn spread(points: &[[f64; 3]]) -> f64 {
    let mut extent: f64 = 0.0;
    let mut area: f64 = 0.0;
    for (i, a) in points.iter().enumerate() {
        let a = Vector3::from(*a);
        for (j, b) in points.iter().enumerate().skip(i + 1) {
            let ab = Vector3::from(*b) - a;
            extent = extent.max(ab.norm_squared());
            for c in &points[j + 1..] {
                area = area.max(0.5 * ab.cross(&(Vector3::from(*c) - a)).norm());
            }
        }
    }
    if extent > 0.0 { area / extent } else { 0.0 }
}

/// Relative pivot size below which `J^T J` counts as singular: at 1e-12 the solve would lose
/// all but ~4 significant digits, which no downstream use of `J^+` can tolerate.
const PIVOT_RATIO_MIN: f64 = 1e-12;

/// Least-squares twist `J^+ r = (J^T J)^-1 J^T r` by a Cholesky solve of the normal equations
/// (6x6, on the stack); an error if `J^T J` is singular.
pub fn pseudo_inverse_apply<const P: usize>(
    j: &ImageJacobian<P>,
    r: &Features<P>,
) -> Result<Twist, CameraError> {
    normal_solve(j, &j.tr_mul(r))
}

/// `(J^T J)^-1 b` by a Cholesky solve (6x6, on the stack): the metric in which the planner
/// turns a gradient over body twists into a velocity. `pseudo_inverse_apply` is this with
/// `b = J^T r`. An error if `J^T J` is singular or numerically rank deficient.
///
/// The factorisation and the two triangular solves are written out over fixed-size arrays,
/// which the compiler unrolls: nalgebra's generic Cholesky and solves took about a third of
/// the planner's time, which calls this at every stage of its integrator (BENCHMARKS.md).
/// The arithmetic is the textbook order, the divisions by the diagonal products with its
/// reciprocals (six divisions instead of 27); the result agrees with nalgebra's to rounding.
pub fn normal_solve<const P: usize>(j: &ImageJacobian<P>, b: &Twist) -> Result<Twist, CameraError> {
    let jtj = j.gram();
    // L L^T = J^T J, column by column of the lower triangle.
    let mut l = [[0.0f64; 6]; 6];
    let mut inv = [0.0f64; 6];
    for col in 0..6 {
        let mut d = jtj[(col, col)];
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
            let mut a = jtj[(row, col)];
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
    // L y = b, then L^T x = y.
    let mut y = [0.0f64; 6];
    for i in 0..6 {
        let mut a = b[i];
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

/// Geometry of the camera and the target: `n` object points (`MIN_POINTS <= n <= P`), the
/// intrinsics `lx, ly` and the field of view. All evaluations go through the generated
/// per-point kernels, point by point in order.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraModel<const P: usize = DEFAULT_CAPACITY> {
    points: [[f64; 3]; P],
    n: usize,
    intrinsics: [f64; 2],
    fov: Fov,
}

impl CameraModel {
    /// Builds the model at the [`DEFAULT_CAPACITY`]: `points` are `p_oi` in the object
    /// frame, from [`MIN_POINTS`] to [`DEFAULT_CAPACITY`] of them.
    /// [`CameraModel::with_capacity`] builds one of another capacity.
    pub fn new(points: &[[f64; 3]], lx: f64, ly: f64, fov: Fov) -> Result<Self, CameraError> {
        Self::with_capacity(points, lx, ly, fov)
    }
}

impl<const P: usize> CameraModel<P> {
    /// The capacity in points.
    pub const CAPACITY: usize = P;

    /// Builds the model with capacity `P` (`CameraModel::<32>::with_capacity(..)`): from
    /// [`MIN_POINTS`] to `P` finite points that are not collinear ([`MIN_SPREAD`]), finite
    /// intrinsics `lx, ly > 0`, and a field of view with finite bounds, `min < max` on each
    /// axis. The first of [`CameraModel::problems`] is the error, named.
    pub fn with_capacity(
        points: &[[f64; 3]],
        lx: f64,
        ly: f64,
        fov: Fov,
    ) -> Result<Self, CameraError> {
        if let Some(e) = Self::problems(points, lx, ly, fov).next() {
            return Err(e);
        }
        let mut stored = [[0.0; 3]; P];
        stored[..points.len()].copy_from_slice(points);
        Ok(Self {
            points: stored,
            n: points.len(),
            intrinsics: [lx, ly],
            fov,
        })
    }

    /// Every reason [`CameraModel::with_capacity`] would refuse these values, in the order
    /// it checks them: the point count ([`CameraError::PointCount`]), then each non-finite
    /// coordinate of each point ([`CameraError::NonFinitePoint`]), the intrinsics `lx`, `ly`
    /// ([`CameraError::Intrinsic`]), the field of view's `x` and `y` axes
    /// ([`CameraError::Fov`]), and last the points' [`spread`]
    /// ([`CameraError::CollinearPoints`]). The constructor's error is the first of them; a
    /// reader of a configuration file reports them all, so that one pass fixes the file.
    ///
    /// The spread is checked only when every coordinate is finite (otherwise it is not a
    /// number and says nothing the coordinates have not said) and the count is at most `P`
    /// (it is cubic in the points: a file of a hundred thousand would take hours for a
    /// verdict the count has given already); fewer than three points are collinear (spread
    /// 0), which is reported besides the count.
    /// Lazy: nothing after the first problem is computed until asked for, so the
    /// constructor pays for the spread, cubic in the points, only for otherwise valid values.
    pub fn problems(
        points: &[[f64; 3]],
        lx: f64,
        ly: f64,
        fov: Fov,
    ) -> impl Iterator<Item = CameraError> + '_ {
        let count =
            (!(MIN_POINTS..=P).contains(&points.len())).then_some(CameraError::PointCount {
                got: points.len(),
                min: MIN_POINTS,
                capacity: P,
            });
        let coordinates = points.iter().enumerate().flat_map(|(point, p)| {
            p.iter()
                .enumerate()
                .filter(|(_, v)| !v.is_finite())
                .map(move |(coordinate, &value)| CameraError::NonFinitePoint {
                    point,
                    coordinate,
                    value,
                })
        });
        let intrinsics = [("lx", lx), ("ly", ly)]
            .into_iter()
            .filter(|(_, value)| !(value.is_finite() && *value > 0.0))
            .map(|(name, value)| CameraError::Intrinsic { name, value });
        let axes = [("x", fov.x_min, fov.x_max), ("y", fov.y_min, fov.y_max)]
            .into_iter()
            .filter(|(_, min, max)| !(min.is_finite() && max.is_finite() && min < max))
            .map(|(axis, min, max)| CameraError::Fov { axis, min, max });
        let collinear = core::iter::once_with(move || {
            if points.len() > P || !points.iter().flatten().all(|v| v.is_finite()) {
                return None;
            }
            let spread = spread(points);
            (spread.is_nan() || spread <= MIN_SPREAD)
                .then_some(CameraError::CollinearPoints { spread })
        })
        .flatten();
        count
            .into_iter()
            .chain(coordinates)
            .chain(intrinsics)
            .chain(axes)
            .chain(collinear)
    }

    /// The number of points `n`.
    pub fn point_count(&self) -> usize {
        self.n
    }

    /// The number of feature values `2n`.
    pub fn feature_count(&self) -> usize {
        2 * self.n
    }

    /// Object point `p_oi`.
    pub fn point(&self, i: usize) -> Option<Vector3<f64>> {
        self.points().get(i).map(|p| Vector3::from(*p))
    }

    /// The `n` object points.
    pub fn points(&self) -> &[[f64; 3]] {
        &self.points[..self.n]
    }

    /// `[lx, ly]` in pixels.
    pub fn intrinsics(&self) -> [f64; 2] {
        self.intrinsics
    }

    /// The field of view.
    pub fn fov(&self) -> &Fov {
        &self.fov
    }

    /// Depth `z_i` of point `i` in the camera frame for the relative pose `g_co`.
    pub fn depth(&self, g_co: &Pose, i: usize) -> f64 {
        g_co.transform_point(&Vector3::from(self.points()[i]))[2]
    }

    /// Depths `z_i` of the points in the camera frame for the relative pose `g_co`, in
    /// point order.
    pub fn depths<'a>(&'a self, g_co: &'a Pose) -> impl ExactSizeIterator<Item = f64> + 'a {
        (0..self.n).map(move |i| self.depth(g_co, i))
    }

    /// Projection `f(g_co)` of eq. (4). No depth check: a zero depth yields non-finite
    /// features; use [`CameraModel::project_checked`] on user paths.
    pub fn project(&self, g_co: &Pose) -> Features<P> {
        let (rot, pos) = flatten(g_co);
        let mut f = Features::<P>::zeros(self.n);
        let (pairs, _) = f.data.as_mut_slice().as_chunks_mut::<2>();
        for (pair, point) in pairs.iter_mut().zip(self.points()) {
            kernels::point_projection(&rot, &pos, point, &self.intrinsics, pair);
        }
        f
    }

    /// The first point that `g_co` puts at a depth of zero or one that is not finite, with
    /// that depth: such a point has no image (its features would not be finite).
    pub fn point_without_image(&self, g_co: &Pose) -> Option<(usize, f64)> {
        self.depths(g_co)
            .enumerate()
            .find(|(_, depth)| !(*depth != 0.0 && depth.is_finite()))
    }

    /// The depth sign (-1 or 1) of the whole target at `g_co`: every point at a finite,
    /// non-zero depth of one sign, that of `required` when given (`(sign, where it comes
    /// from)`, named in the error), else that of point 0. The first point that breaks it
    /// is the error.
    pub fn depth_sign(
        &self,
        g_co: &Pose,
        required: Option<(f64, &'static str)>,
    ) -> Result<f64, DepthError> {
        let mut fixed = required;
        for (point, depth) in self.depths(g_co).enumerate() {
            if !(depth != 0.0 && depth.is_finite()) {
                return Err(DepthError::NoImage { point, depth });
            }
            let (sign, against) = *fixed.get_or_insert((depth.signum(), "its point 0"));
            if depth.signum() != sign {
                return Err(DepthError::OtherSide {
                    point,
                    depth,
                    sign,
                    against,
                });
            }
        }
        // A camera has at least MIN_POINTS points, so the sign was fixed.
        Ok(fixed.map_or(1.0, |(sign, _)| sign))
    }

    /// Projection with the depths checked to be non-zero and finite features.
    pub fn project_checked(&self, g_co: &Pose, time: f64) -> Result<Features<P>, CameraError> {
        if let Some((point, depth)) = self.point_without_image(g_co) {
            return Err(CameraError::Depth {
                point,
                time,
                depth,
                initial_sign: 0.0,
            });
        }
        Ok(self.project(g_co))
    }

    /// Image Jacobian `J_L(g)` of eq. (23).
    pub fn jacobian(&self, g_co: &Pose) -> ImageJacobian<P> {
        let (rot, pos) = flatten(g_co);
        let mut j = ImageJacobian::zeros(self.n);
        let mut block = [0.0; 12];
        for (i, point) in self.points().iter().enumerate() {
            kernels::point_jacobian(&rot, &pos, point, &self.intrinsics, &mut block);
            j.set_block(i, &block);
        }
        j
    }

    /// True when every feature is strictly inside the field of view.
    pub fn in_fov(&self, f: &Features<P>) -> bool {
        self.fov.margin(f) > 0.0
    }

    /// Checks that `f` has two values per point of this model.
    pub fn check_features(&self, f: &Features<P>) -> Result<(), CameraError> {
        if f.points() == self.n {
            Ok(())
        } else {
            Err(CameraError::FeatureCount {
                got: f.len(),
                expected: Some(2 * self.n),
                capacity: P,
            })
        }
    }
}

/// A pose as the kernels take it: `R` column-major and `p`.
pub(crate) fn flatten(g: &Pose) -> ([f64; 9], [f64; 3]) {
    let mut rot = [0.0; 9];
    rot.copy_from_slice(g.r.as_slice());
    (rot, [g.p[0], g.p[1], g.p[2]])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::se3;

    /// `n` points on a circle of radius 5 cm with alternating heights, a non-degenerate
    /// target for any count.
    pub(crate) fn test_points(n: usize) -> alloc::vec::Vec<[f64; 3]> {
        (0..n)
            .map(|i| {
                let a = core::f64::consts::TAU * (i as f64 + 0.5) / n as f64;
                [0.05 * a.cos(), 0.05 * a.sin(), 0.02 * (i % 3) as f64]
            })
            .collect()
    }

    const FOV: Fov = Fov {
        x_min: -240.0,
        x_max: 240.0,
        y_min: -320.0,
        y_max: 320.0,
    };

    fn model(n: usize) -> CameraModel {
        CameraModel::new(&test_points(n), 1000.0, 900.0, FOV).unwrap()
    }

    fn pose() -> Pose {
        Pose::from_rotation_vector(Vector3::new(0.2, -0.1, -1.35), Vector3::new(0.3, -0.2, 1.1))
    }

    const COUNTS: [usize; 5] = [3, 4, 5, 8, 16];

    /// A feature with a NaN coordinate is nowhere in the image: outside, whatever its other
    /// coordinate (`f64::min` dropped the NaN, so a NaN image counted as in view, with
    /// margin inf and max |eta| 0; found by the Rust-user review).
    #[test]
    fn a_feature_with_a_nan_coordinate_is_outside_the_field_of_view() {
        let camera = model(4);
        let visible = camera.project(&pose());
        assert!(camera.in_fov(&visible));
        for k in [0, 1, 6, 7] {
            let mut f = visible;
            f[k] = f64::NAN;
            assert!(!camera.in_fov(&f), "coordinate {k}");
            assert_eq!(FOV.margin(&f), f64::NEG_INFINITY, "coordinate {k}");
            assert_eq!(FOV.max_abs_eta(&f), f64::INFINITY, "coordinate {k}");
        }
        assert_eq!(FOV.point_margin(0.0, f64::NAN), f64::NEG_INFINITY);
        assert_eq!(FOV.point_margin(0.0, 0.0), 240.0);
    }

    #[test]
    fn a_camera_that_cannot_see_a_pose_is_refused_by_name() {
        extern crate std;
        use std::string::ToString;
        let points = test_points(4);
        let build = |points: &[[f64; 3]], lx, ly, fov| CameraModel::new(points, lx, ly, fov);
        assert!(build(&points, 1000.0, 900.0, FOV).is_ok());
        let mut bad = points.clone();
        bad[2][1] = f64::NAN;
        assert!(matches!(
            build(&bad, 1000.0, 900.0, FOV),
            Err(CameraError::NonFinitePoint {
                point: 2,
                coordinate: 1,
                ..
            })
        ));
        // A mirrored image (lx < 0) once ran a closed loop to a pose 16 m off target.
        for (lx, ly, name) in [
            (-1000.0, 900.0, "lx"),
            (1000.0, 0.0, "ly"),
            (f64::NAN, 1.0, "lx"),
        ] {
            match build(&points, lx, ly, FOV) {
                Err(CameraError::Intrinsic { name: got, .. }) => assert_eq!(got, name),
                other => panic!("{lx} {ly}: {other:?}"),
            }
        }
        let e = build(&points, -1000.0, 900.0, FOV).unwrap_err();
        assert_eq!(
            e.to_string(),
            "camera: intrinsic `lx` = -1000: must be finite and > 0"
        );
        let inverted = Fov {
            x_min: FOV.x_max,
            x_max: FOV.x_min,
            ..FOV
        };
        assert!(matches!(
            build(&points, 1000.0, 900.0, inverted),
            Err(CameraError::Fov { axis: "x", .. })
        ));
        let open = Fov {
            y_max: f64::INFINITY,
            ..FOV
        };
        assert!(matches!(
            build(&points, 1000.0, 900.0, open),
            Err(CameraError::Fov { axis: "y", .. })
        ));
        // Collinear and coincident points fix no pose.
        let line = [
            [0.0, 0.0, 0.0],
            [0.1, 0.0, 0.0],
            [0.2, 0.0, 0.0],
            [0.3, 0.0, 0.0],
        ];
        assert!(matches!(
            build(&line, 1000.0, 900.0, FOV),
            Err(CameraError::CollinearPoints { .. })
        ));
        assert!(matches!(
            build(&[[0.1, 0.2, 0.3]; 3], 1000.0, 900.0, FOV),
            Err(CameraError::CollinearPoints { spread: 0.0 })
        ));
        assert!(spread(&points) > 0.1, "{}", spread(&points));
    }

    #[test]
    fn point_counts_outside_the_supported_range_are_rejected() {
        for n in [0, 1, 2, 17, 40] {
            let e = CameraModel::new(&test_points(n), 1000.0, 900.0, FOV).unwrap_err();
            assert_eq!(
                e,
                CameraError::PointCount {
                    got: n,
                    min: 3,
                    capacity: 16
                }
            );
        }
        assert!(CameraModel::<40>::with_capacity(&test_points(40), 1000.0, 900.0, FOV).is_ok());
        assert_eq!(
            Features::<4>::from_slice(&[0.0; 9]),
            Err(CameraError::FeatureCount {
                got: 9,
                expected: None,
                capacity: 4
            })
        );
        let m = model(4);
        assert!(m.check_features(&Features::zeros(3)).is_err());
        assert!(m.check_features(&Features::zeros(4)).is_ok());
    }

    #[test]
    fn problems_names_every_problem_and_the_constructor_the_first() {
        extern crate std;
        use std::vec::Vec;
        // Two points (one of them not finite), both intrinsics, both FOV axes.
        let mut points = test_points(2);
        points[1][0] = f64::NAN;
        points[1][2] = f64::INFINITY;
        let fov = Fov {
            x_min: 240.0,
            y_max: f64::NEG_INFINITY,
            ..FOV
        };
        let all: Vec<CameraError> =
            CameraModel::<16>::problems(&points, -1000.0, f64::NAN, fov).collect();
        let expected = [
            CameraError::PointCount {
                got: 2,
                min: 3,
                capacity: 16,
            },
            CameraError::NonFinitePoint {
                point: 1,
                coordinate: 0,
                value: f64::NAN,
            },
            CameraError::NonFinitePoint {
                point: 1,
                coordinate: 2,
                value: f64::INFINITY,
            },
            CameraError::Intrinsic {
                name: "lx",
                value: -1000.0,
            },
            CameraError::Intrinsic {
                name: "ly",
                value: f64::NAN,
            },
            CameraError::Fov {
                axis: "x",
                min: 240.0,
                max: 240.0,
            },
            CameraError::Fov {
                axis: "y",
                min: -320.0,
                max: f64::NEG_INFINITY,
            },
        ];
        // NaN != NaN: compare the messages, which show every field.
        let text = |e: &[CameraError]| {
            e.iter()
                .map(|e| alloc::format!("{e:?}"))
                .collect::<Vec<_>>()
        };
        assert_eq!(text(&all), text(&expected));
        // No spread for non-finite points; once they are finite, two points are collinear.
        points[1] = [0.1, 0.0, 0.0];
        let last = CameraModel::<16>::problems(&points, 1000.0, 900.0, FOV).collect::<Vec<_>>();
        assert_eq!(
            last,
            [
                expected[0].clone(),
                CameraError::CollinearPoints { spread: 0.0 }
            ]
        );
        // The constructor's error is the first problem, whichever it is.
        let first = |points: &[[f64; 3]], lx, ly, fov| {
            let e = CameraModel::<16>::with_capacity(points, lx, ly, fov).unwrap_err();
            assert_eq!(
                alloc::format!("{e:?}"),
                alloc::format!(
                    "{:?}",
                    CameraModel::<16>::problems(points, lx, ly, fov)
                        .next()
                        .unwrap()
                )
            );
            e
        };
        assert!(matches!(
            first(&test_points(2), 1000.0, 900.0, FOV),
            CameraError::PointCount { .. }
        ));
        assert!(matches!(
            first(&test_points(4), -1.0, 900.0, fov),
            CameraError::Intrinsic { name: "lx", .. }
        ));
        assert!(matches!(
            first(&test_points(4), 1.0, 900.0, fov),
            CameraError::Fov { axis: "x", .. }
        ));
        let line = [[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.2, 0.0, 0.0]];
        assert!(matches!(
            first(&line, 1.0, 900.0, FOV),
            CameraError::CollinearPoints { .. }
        ));
        assert_eq!(
            CameraModel::<16>::problems(&test_points(4), 1000.0, 900.0, FOV).count(),
            0
        );
        // Above the capacity only the count: the spread (cubic in the points) is not taken,
        // so that a huge point list is refused at once.
        let many: Vec<[f64; 3]> = (0..40).map(|i| [0.01 * i as f64, 0.0, 0.0]).collect();
        let over = CameraModel::<16>::problems(&many, 1000.0, 900.0, FOV).collect::<Vec<_>>();
        assert_eq!(
            over,
            [CameraError::PointCount {
                got: 40,
                min: 3,
                capacity: 16
            }]
        );
    }

    #[test]
    fn projection_matches_pinhole_formula() {
        for n in COUNTS {
            let m = model(n);
            let g = pose();
            let f = m.project(&g);
            assert_eq!(f.len(), 2 * n);
            for i in 0..n {
                let q = g.transform_point(&m.point(i).unwrap());
                assert!((f[2 * i] - 1000.0 * q[0] / q[2]).abs() < 1e-10);
                assert!((f[2 * i + 1] - 900.0 * q[1] / q[2]).abs() < 1e-10);
            }
        }
    }

    #[test]
    fn jacobian_is_derivative_along_body_twists() {
        // J_L = d/d eps f(g exp(eps^)) at 0 (docs/notes/camera.md); central differences with
        // h = 1e-6 have truncation error ~h^2 |f'''| ~ 1e-9 px and rounding ~1e-16*300/h.
        for n in COUNTS {
            let m = model(n);
            let g = pose();
            let j = m.jacobian(&g);
            let h = 1e-6;
            for k in 0..6 {
                let mut e = Twist::zeros();
                e[k] = h;
                let fp = m.project(&(g * se3::exp(&e)));
                let fm = m.project(&(g * se3::exp(&(-e))));
                for (row, (p, q)) in fp.iter().zip(fm.iter()).enumerate() {
                    let fd = (p - q) / (2.0 * h);
                    let err = (fd - j.view()[(row, k)]).abs();
                    assert!(err < 1e-5 * (1.0 + fd.abs()), "n {n} ({row}, {k}): {err}");
                }
            }
        }
    }

    #[test]
    fn combined_kernels_agree_with_hand_written_formulas() {
        for n in COUNTS {
            let m = model(n);
            let g = pose();
            let (rot, pos) = flatten(&g);
            let mut f = alloc::vec![0.0; 2 * n];
            reference::projection(&rot, &pos, m.points(), &m.intrinsics, &mut f);
            for (a, b) in m.project(&g).iter().zip(&f) {
                assert!((a - b).abs() < 1e-10 * (1.0 + b.abs()));
            }
            let mut j = alloc::vec![0.0; 12 * n];
            reference::image_jacobian(&rot, &pos, m.points(), &m.intrinsics, &mut j);
            for (a, b) in m.jacobian(&g).view().iter().zip(&j) {
                assert!((a - b).abs() < 1e-10 * (1.0 + b.abs()));
            }
        }
    }

    #[test]
    fn jacobian_products_are_the_stacked_matrix_products() {
        let m = model(5);
        let j = m.jacobian(&pose());
        let dense = nalgebra::DMatrix::from_iterator(10, 6, j.view().iter().copied());
        let r = Features::<16>::from_slice(&[0.5, -1.0, 2.0, 0.25, -3.0, 1.5, 0.0, 4.0, 1.0, -2.0])
            .unwrap();
        let rd = nalgebra::DVector::from_column_slice(&r);
        assert_eq!(
            j.tr_mul(&r),
            Twist::from_iterator((dense.tr_mul(&rd)).iter().copied())
        );
        assert_eq!(
            j.gram(),
            Matrix6::from_iterator(dense.tr_mul(&dense).iter().copied())
        );
        let v = Twist::new(0.01, -0.02, 0.03, 0.1, -0.05, 0.2);
        let jv = j.apply(&v);
        for (a, b) in jv.iter().zip((&dense * v).iter()) {
            assert!((a - b).abs() <= 1e-12 * b.abs().max(1.0));
        }
    }

    #[test]
    fn pseudo_inverse_recovers_twist_and_rejects_rank_deficiency() {
        for n in COUNTS {
            let m = model(n);
            let j = m.jacobian(&pose());
            let v = Twist::new(0.01, -0.02, 0.03, 0.1, -0.05, 0.2);
            let back = pseudo_inverse_apply(&j, &j.apply(&v)).unwrap();
            assert!((back - v).amax() < 1e-10, "n {n}");
            let mut j0 = j;
            j0.view_mut().column_mut(2).fill(0.0);
            assert!(matches!(
                pseudo_inverse_apply(&j0, &j.apply(&v)),
                Err(CameraError::SingularJacobian { .. })
            ));
        }
    }

    #[test]
    fn features_behave_as_a_slice_of_two_values_per_point() {
        let mut f = Features::<4>::from_slice(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]).unwrap();
        assert_eq!((f.points(), f.len()), (3, 6));
        assert_eq!(f.point(1), (3.0, 4.0));
        f[5] = -7.0;
        assert_eq!(f.amax(), 7.0);
        let d = f - Features::repeat(3, 1.0);
        assert_eq!(&d[..], &[0.0, 1.0, 2.0, 3.0, 4.0, -8.0]);
        assert_eq!(Features::<4>::zeros(0).amax(), 0.0);
        assert_eq!(FOV.margin(&Features::<4>::repeat(2, 10.0)), 230.0);
    }
}
