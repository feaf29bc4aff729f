//! Pinhole camera of SPEC section 2: the geometric model ([`CameraModel`], projection (4) and
//! image Jacobian (23) through the generated kernels) and the sensor ([`Camera`]: pixel noise
//! from a seeded generator, a frame rate with features held between frames, a latency, and
//! the depth-sign watchdog).
//!
//! The point count is fixed when the kernels are generated; everything here is sized by
//! [`N_POINTS`] and [`N_FEATURES`], so regenerating with another `n` needs no edit.

use core::fmt;

use nalgebra::{Matrix6, SMatrix, SVector, Vector3};

use crate::se3::{Pose, Twist};

use generated::camera as kernels;

#[cfg(test)]
mod reference;

pub use generated::camera::{N_FEATURES, N_JACOBIAN, N_POINT_COORDS, N_POINTS};

pub(crate) use generated::camera::{nav_gradient, nav_potential};

// The generated kernels' sizes must be consistent with one another; checked at compile time
// so a regenerated crate with a different `n` cannot silently misalign the buffers.
const _: () = assert!(
    N_FEATURES == 2 * N_POINTS && N_POINT_COORDS == 3 * N_POINTS && N_JACOBIAN == 6 * N_FEATURES
);

/// Frames the latency buffer may hold: far beyond any real camera (a 1 s latency at 1 kHz),
/// small enough that a mistyped latency cannot request an absurd allocation.
const MAX_PENDING_FRAMES: f64 = 1e5;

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

    /// `max |eta|`: 1 on the FOV boundary, the figure SPEC section 9 reports.
    pub fn max_abs_eta(&self, f: &Features) -> f64 {
        self.eta(f).amax()
    }
}

fn normalise(v: f64, lo: f64, hi: f64) -> f64 {
    2.0 * v / (hi - lo) - (hi + lo) / (hi - lo)
}

/// Errors of the camera model and sensor.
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
    /// More frames are waiting behind the latency than the buffer sized at construction holds:
    /// the camera is being called more often than the period it was built for.
    LatencyBufferFull {
        /// Time of the call.
        time: f64,
        /// Capacity of the buffer.
        capacity: usize,
    },
    /// A sensor parameter is out of range.
    Parameter {
        /// Name of the parameter.
        field: &'static str,
        /// Its value.
        value: f64,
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
            CameraError::LatencyBufferFull { time, capacity } => write!(
                f,
                "camera latency buffer of {capacity} frames full at t = {time} s"
            ),
            CameraError::Parameter { field, value } => {
                write!(f, "camera parameter {field} = {value} is out of range")
            }
        }
    }
}

impl std::error::Error for CameraError {}

/// Relative pivot size below which `J^T J` counts as singular: at 1e-12 the solve would lose
/// all but ~4 significant digits, which no downstream use of `J^+` can tolerate.
const PIVOT_RATIO_MIN: f64 = 1e-12;

/// Least-squares twist `J^+ r = (J^T J)^-1 J^T r` by a Cholesky solve of the normal equations
/// (6x6, on the stack); an error if `J^T J` is singular.
pub fn pseudo_inverse_apply(j: &ImageJacobian, r: &Features) -> Result<Twist, CameraError> {
    let jtj: Matrix6<f64> = j.tr_mul(j);
    let jtr: Twist = j.tr_mul(r);
    let Some(ch) = jtj.cholesky() else {
        return Err(CameraError::SingularJacobian { pivot_ratio: 0.0 });
    };
    let l = ch.l_dirty();
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for k in 0..6 {
        lo = lo.min(l[(k, k)].abs());
        hi = hi.max(l[(k, k)].abs());
    }
    let ratio = (lo / hi) * (lo / hi);
    if ratio.is_nan() || ratio < PIVOT_RATIO_MIN {
        return Err(CameraError::SingularJacobian { pivot_ratio: ratio });
    }
    Ok(ch.solve(&jtr))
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
    /// features; use [`CameraModel::project_checked`] or the [`Camera`] sensor on user paths.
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

/// Small deterministic pseudo-random generator for pixel noise: xoshiro256++ seeded by
/// splitmix64, Gaussian samples by Box-Muller. Reproducible across platforms by construction,
/// so a seeded simulation replays bit for bit.
#[derive(Clone, Debug)]
pub struct NoiseGenerator {
    s: [u64; 4],
    spare: Option<f64>,
}

impl NoiseGenerator {
    /// Seeds the state by four splitmix64 outputs (never all zero).
    pub fn new(seed: u64) -> Self {
        let mut x = seed;
        let mut next = || {
            x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = x;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        };
        Self {
            s: [next(), next(), next(), next()],
            spare: None,
        }
    }

    /// Next 64 random bits (xoshiro256++).
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform in `[0, 1)` with 53 random bits.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Standard normal sample.
    pub fn gaussian(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        // 1 - uniform is in (0, 1], so the logarithm is finite.
        let u1 = 1.0 - self.uniform();
        let u2 = self.uniform();
        let r = (-2.0 * u1.ln()).sqrt();
        let a = core::f64::consts::TAU * u2;
        self.spare = Some(r * a.sin());
        r * a.cos()
    }
}

/// Sensor options beyond the geometry.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraConfig {
    /// Standard deviation of the additive Gaussian pixel noise (0 for none).
    pub noise_std: f64,
    /// Seed of the noise generator.
    pub seed: u64,
    /// Time between frames; `None` takes a frame at every call. Between frames the last
    /// features are held, as a real frame grabber does.
    pub frame_period: Option<f64>,
    /// Delay from exposure to availability of a frame.
    pub latency: f64,
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self {
            noise_std: 0.0,
            seed: 0,
            frame_period: None,
            latency: 0.0,
        }
    }
}

/// The camera as a sensor: returns, at each control instant, the features the controller can
/// actually see, and checks that no point crosses the image plane.
///
/// The first call defines the depth signs and is assumed to have been visible since before
/// the start (its frame is available immediately, as if the camera had been watching the
/// static scene); after that a frame taken at `t` becomes available at `t + latency`.
#[derive(Clone, Debug)]
pub struct Camera {
    model: CameraModel,
    config: CameraConfig,
    rng: NoiseGenerator,
    initial_sign: [f64; N_POINTS],
    started: bool,
    next_frame: f64,
    held: Features,
    /// Ring buffer of frames waiting behind the latency: (availability time, features).
    queue: Vec<(f64, Features)>,
    head: usize,
    len: usize,
}

impl Camera {
    /// Builds the sensor. `call_period` is the shortest interval between calls to
    /// [`Camera::measure`]; it sizes the latency buffer so that measuring never allocates.
    pub fn new(
        model: CameraModel,
        config: CameraConfig,
        call_period: f64,
    ) -> Result<Self, CameraError> {
        let check = |field: &'static str, value: f64, ok: bool| {
            if ok && value.is_finite() {
                Ok(())
            } else {
                Err(CameraError::Parameter { field, value })
            }
        };
        check("noise_std", config.noise_std, config.noise_std >= 0.0)?;
        check("latency", config.latency, config.latency >= 0.0)?;
        check("call_period", call_period, call_period > 0.0)?;
        if let Some(p) = config.frame_period {
            check("frame_period", p, p > 0.0)?;
        }
        let interval = config
            .frame_period
            .map_or(call_period, |p| p.min(call_period));
        let pending = (config.latency / interval).ceil();
        if pending.is_nan() || pending > MAX_PENDING_FRAMES {
            return Err(CameraError::Parameter {
                field: "latency",
                value: config.latency,
            });
        }
        let capacity = pending as usize + 2;
        Ok(Self {
            rng: NoiseGenerator::new(config.seed),
            model,
            config,
            initial_sign: [0.0; N_POINTS],
            started: false,
            next_frame: 0.0,
            held: Features::zeros(),
            queue: vec![(0.0, Features::zeros()); capacity],
            head: 0,
            len: 0,
        })
    }

    /// The geometric model.
    pub fn model(&self) -> &CameraModel {
        &self.model
    }

    /// The sensor options.
    pub fn config(&self) -> &CameraConfig {
        &self.config
    }

    /// Forgets the depth signs and pending frames, so the next call starts afresh.
    pub fn reset(&mut self) {
        self.started = false;
        self.len = 0;
        self.head = 0;
        self.rng = NoiseGenerator::new(self.config.seed);
    }

    /// Features visible at time `t` when the true relative pose is `g_co`.
    ///
    /// Errors if a point's depth is zero or has changed sign since the first call (checked on
    /// the true pose at every call, frame or not).
    pub fn measure(&mut self, t: f64, g_co: &Pose) -> Result<Features, CameraError> {
        let z = self.model.depths(g_co);
        for (point, &depth) in z.iter().enumerate() {
            let sign = if self.started {
                self.initial_sign[point]
            } else {
                depth.signum()
            };
            if !(depth != 0.0 && depth.is_finite() && depth.signum() == sign) {
                return Err(CameraError::Depth {
                    point,
                    time: t,
                    depth,
                    initial_sign: if self.started { sign } else { 0.0 },
                });
            }
        }
        if !self.started {
            self.started = true;
            for (s, &depth) in self.initial_sign.iter_mut().zip(&z) {
                *s = depth.signum();
            }
            self.held = self.capture(g_co);
            self.next_frame = t + self.config.frame_period.unwrap_or(0.0);
            return Ok(self.held);
        }
        let take = match self.config.frame_period {
            None => true,
            Some(p) => {
                // A frame is due when t reaches its time, up to rounding of the caller's clock.
                if t + 1e-9 * p >= self.next_frame {
                    while self.next_frame <= t + 1e-9 * p {
                        self.next_frame += p;
                    }
                    true
                } else {
                    false
                }
            }
        };
        if take {
            let f = self.capture(g_co);
            if self.len == self.queue.len() {
                return Err(CameraError::LatencyBufferFull {
                    time: t,
                    capacity: self.queue.len(),
                });
            }
            let cap = self.queue.len();
            self.queue[(self.head + self.len) % cap] = (t + self.config.latency, f);
            self.len += 1;
        }
        let tol = 1e-9 * self.config.latency.max(1e-3);
        while self.len > 0 {
            let (avail, f) = self.queue[self.head];
            if avail > t + tol {
                break;
            }
            self.held = f;
            self.head = (self.head + 1) % self.queue.len();
            self.len -= 1;
        }
        Ok(self.held)
    }

    fn capture(&mut self, g_co: &Pose) -> Features {
        let mut f = self.model.project(g_co);
        if self.config.noise_std > 0.0 {
            for v in f.iter_mut() {
                *v += self.config.noise_std * self.rng.gaussian();
            }
        }
        f
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::se3;

    /// `N_POINTS` points on a circle of radius 5 cm with alternating heights, so that any
    /// generated point count gives a non-degenerate target.
    pub(crate) fn test_points() -> Vec<[f64; 3]> {
        (0..N_POINTS)
            .map(|i| {
                let a = core::f64::consts::TAU * (i as f64 + 0.5) / N_POINTS as f64;
                [0.05 * a.cos(), 0.05 * a.sin(), 0.02 * (i % 3) as f64]
            })
            .collect()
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
        // SPEC section 2: J_L = d/d eps f(g exp(eps^)) at 0; central differences with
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

    #[test]
    fn depth_sign_change_is_an_error_naming_point_and_time() {
        let mut cam = Camera::new(model(), CameraConfig::default(), 0.01).unwrap();
        let g0 = Pose::from_rotation_vector(Vector3::new(0.0, 0.0, -1.0), Vector3::zeros());
        assert!(cam.measure(0.0, &g0).is_ok());
        // Move the camera so the object passes to positive depth.
        let g1 = Pose::from_rotation_vector(Vector3::new(0.0, 0.0, 0.02), Vector3::zeros());
        let err = cam.measure(0.5, &g1).unwrap_err();
        match &err {
            CameraError::Depth { time, depth, .. } => {
                assert_eq!(*time, 0.5);
                assert!(*depth > 0.0);
            }
            other => panic!("unexpected {other:?}"),
        }
        assert!(err.to_string().contains("t = 0.5 s"), "{err}");
        let z0 = Pose::from_rotation_vector(Vector3::new(0.0, 0.0, 0.0), Vector3::zeros());
        let mut cam = Camera::new(model(), CameraConfig::default(), 0.01).unwrap();
        assert!(matches!(
            cam.measure(0.0, &z0),
            Err(CameraError::Depth { point: 0, .. })
        ));
    }

    #[test]
    fn frames_are_held_and_delayed() {
        let cfg = CameraConfig {
            frame_period: Some(0.03),
            latency: 0.02,
            ..CameraConfig::default()
        };
        let mut cam = Camera::new(model(), cfg, 0.01).unwrap();
        let at = |t: f64| {
            Pose::from_rotation_vector(Vector3::new(0.1 * t, 0.0, -1.35), Vector3::zeros())
        };
        let mut out = Vec::new();
        for k in 0..10 {
            let t = k as f64 * 0.01;
            out.push(cam.measure(t, &at(t)).unwrap());
        }
        let m = model();
        // Frames at 0, 0.03, 0.06 become visible at 0, 0.05, 0.08.
        for (k, f) in out.iter().enumerate() {
            let t = k as f64 * 0.01;
            let frame_t = if t >= 0.08 - 1e-12 {
                0.06
            } else if t >= 0.05 - 1e-12 {
                0.03
            } else {
                0.0
            };
            assert!((f - m.project(&at(frame_t))).amax() < 1e-12, "k = {k}");
        }
    }

    #[test]
    fn latency_without_frame_rate_and_buffer_overflow() {
        let cfg = CameraConfig {
            latency: 0.02,
            ..CameraConfig::default()
        };
        let at = |t: f64| {
            Pose::from_rotation_vector(Vector3::new(0.1 * t, 0.0, -1.35), Vector3::zeros())
        };
        let mut cam = Camera::new(model(), cfg, 0.01).unwrap();
        let m = model();
        for k in 0..6 {
            let t = k as f64 * 0.01;
            let f = cam.measure(t, &at(t)).unwrap();
            // Each call takes a frame, seen two periods later (the first at once).
            let seen = (t - 0.02).max(0.0);
            assert!((f - m.project(&at(seen))).amax() < 1e-12, "k = {k}");
        }
        // Called ten times faster than it was sized for: the buffer (latency / period + 2
        // = 4 frames) overflows instead of allocating.
        let mut cam = Camera::new(model(), cfg, 0.01).unwrap();
        let mut result = Ok(Features::zeros());
        for k in 0..10 {
            result = cam.measure(k as f64 * 0.001, &at(0.0));
            if result.is_err() {
                break;
            }
        }
        assert!(matches!(
            result,
            Err(CameraError::LatencyBufferFull { capacity: 4, .. })
        ));
        assert!(
            Camera::new(
                model(),
                CameraConfig {
                    latency: 1e9,
                    ..cfg
                },
                0.01
            )
            .is_err()
        );
    }

    #[test]
    fn noise_is_seeded_and_has_the_requested_spread() {
        let mut a = NoiseGenerator::new(7);
        let mut b = NoiseGenerator::new(7);
        let n = 20_000;
        let (mut s1, mut s2) = (0.0, 0.0);
        for _ in 0..n {
            let z = a.gaussian();
            assert_eq!(z.to_bits(), b.gaussian().to_bits());
            s1 += z;
            s2 += z * z;
        }
        let mean = s1 / n as f64;
        let var = s2 / n as f64 - mean * mean;
        // Standard errors: 1/sqrt(n) = 0.007 for the mean, sqrt(2/n) = 0.01 for the variance.
        assert!(mean.abs() < 0.03, "{mean}");
        assert!((var - 1.0).abs() < 0.05, "{var}");
        assert_ne!(
            NoiseGenerator::new(8).next_u64(),
            NoiseGenerator::new(7).next_u64()
        );
    }
}
