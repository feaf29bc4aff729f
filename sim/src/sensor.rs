//! The camera as a sensor: what the controller can see at each control instant. It adds
//! seeded Gaussian pixel noise, takes frames at a frame rate and holds the last one between
//! frames, delays each frame by a latency, and stops the run when a point reaches the image
//! plane or changes the side it started on.

use serde::{Deserialize, Serialize};

use pvfc::camera::{CameraError, CameraModel, DEFAULT_CAPACITY, Features};
use pvfc::se3::Pose;
use rand_xoshiro::Xoshiro256PlusPlus;
use rand_xoshiro::rand_core::{Rng, SeedableRng};

use crate::text;

/// Frames the latency buffer may hold: far beyond any real camera (a 1 s latency at 1 kHz),
/// small enough that a mistyped latency cannot request an absurd allocation.
pub const MAX_PENDING_FRAMES: f64 = 1e5;

/// Frames in flight at once for a sensor read every `call_period` (s): the latency over the
/// shorter of the frame period and the call period, rounded up (NaN for a NaN input). The
/// latency buffer holds two more; the callers compare it with [`MAX_PENDING_FRAMES`].
pub(crate) fn pending_frames(config: &CameraConfig, call_period: f64) -> f64 {
    let interval = config
        .frame_rate
        .map_or(call_period, |r| (1.0 / r).min(call_period));
    (config.latency / interval).ceil()
}

/// Why the sensor could not be built or could not measure.
#[derive(Clone, Debug, PartialEq)]
pub enum SensorError {
    /// A point's depth reached zero or changed sign (see [`CameraError::Depth`]).
    Camera(CameraError),
    /// More frames are waiting behind the latency than the buffer sized at construction
    /// holds: the camera is being called more often than the period it was built for.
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
        /// What it must satisfy.
        requirement: &'static str,
    },
}

impl core::fmt::Display for SensorError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            SensorError::Camera(e) => write!(f, "{e}"),
            SensorError::LatencyBufferFull { time, capacity } => write!(
                f,
                "camera latency buffer of {} full at t = {time} s",
                text::count(*capacity, "frame", "frames")
            ),
            SensorError::Parameter {
                field,
                value,
                requirement,
            } => write!(f, "camera {field} = {value}: {requirement}"),
        }
    }
}

impl std::error::Error for SensorError {}

impl From<CameraError> for SensorError {
    fn from(e: CameraError) -> Self {
        SensorError::Camera(e)
    }
}

/// Seeded pixel noise: xoshiro256++ (`rand_xoshiro`, seeded through SplitMix64 as its
/// `seed_from_u64` does), Gaussian samples by Box-Muller written here so that the stream,
/// and with it every noisy result, stays fixed across versions of the distribution crates.
/// A seeded simulation replays bit for bit on every platform.
#[derive(Clone, Debug)]
pub struct NoiseGenerator {
    rng: Xoshiro256PlusPlus,
    spare: Option<f64>,
}

impl NoiseGenerator {
    /// A generator for one seed.
    pub fn new(seed: u64) -> Self {
        Self {
            rng: Xoshiro256PlusPlus::seed_from_u64(seed),
            spare: None,
        }
    }

    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.rng.next_u64()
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

/// Sensor options beyond the geometry; also the scenario file's `[sensor]` table, key for
/// key.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    /// Standard deviation of the additive Gaussian pixel noise (0 for none).
    pub noise_std: f64,
    /// Seed of the noise generator.
    pub seed: u64,
    /// Frames per second; `None` (omitted in a file) takes a frame at every call. Between
    /// frames the last features are held, as a real frame grabber does.
    pub frame_rate: Option<f64>,
    /// Delay from exposure to availability of a frame (s).
    pub latency: f64,
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self {
            noise_std: 0.0,
            seed: 0,
            frame_rate: None,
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
    /// The depth sign of each point at the first call (the first `n` entries are used).
    initial_sign: [f64; DEFAULT_CAPACITY],
    started: bool,
    /// Time of the first call, frame 0.
    start: f64,
    /// Index of the last frame taken since `start`.
    last_frame: f64,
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
    ) -> Result<Self, SensorError> {
        let check = |field: &'static str, value: f64, ok: bool, requirement: &'static str| {
            if ok && value.is_finite() {
                Ok(())
            } else {
                Err(SensorError::Parameter {
                    field,
                    value,
                    requirement,
                })
            }
        };
        let positive = "must be a finite number > 0";
        let non_negative = "must be a finite number >= 0";
        check(
            "noise_std",
            config.noise_std,
            config.noise_std >= 0.0,
            non_negative,
        )?;
        check(
            "latency",
            config.latency,
            config.latency >= 0.0,
            non_negative,
        )?;
        check("call_period", call_period, call_period > 0.0, positive)?;
        if let Some(r) = config.frame_rate {
            check("frame_rate", r, r > 0.0, positive)?;
        }
        let pending = pending_frames(&config, call_period);
        if pending.is_nan() || pending > MAX_PENDING_FRAMES {
            return Err(SensorError::Parameter {
                field: "latency",
                value: config.latency,
                requirement: "delays more than 1e5 frames",
            });
        }
        let capacity = pending as usize + 2;
        let none = Features::zeros(model.point_count());
        Ok(Self {
            rng: NoiseGenerator::new(config.seed),
            model,
            config,
            initial_sign: [0.0; DEFAULT_CAPACITY],
            started: false,
            start: 0.0,
            last_frame: 0.0,
            held: none,
            queue: vec![(0.0, none); capacity],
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
    pub fn measure(&mut self, t: f64, g_co: &Pose) -> Result<Features, SensorError> {
        for (point, depth) in self.model.depths(g_co).enumerate() {
            let sign = if self.started {
                self.initial_sign[point]
            } else {
                depth.signum()
            };
            if !(depth != 0.0 && depth.is_finite() && depth.signum() == sign) {
                return Err(SensorError::Camera(CameraError::Depth {
                    point,
                    time: t,
                    depth,
                    initial_sign: if self.started { sign } else { 0.0 },
                }));
            }
        }
        if !self.started {
            self.started = true;
            for (s, depth) in self.initial_sign.iter_mut().zip(self.model.depths(g_co)) {
                *s = depth.signum();
            }
            self.held = self.capture(g_co);
            self.start = t;
            self.last_frame = 0.0;
            return Ok(self.held);
        }
        let take = match self.config.frame_rate {
            None => true,
            Some(rate) => {
                let p = 1.0 / rate;
                // Frame k is due at start + k p, up to rounding of the caller's clock. The
                // index is computed, never counted up to, so any rate costs the same.
                let k = ((t - self.start) / p + 1e-9).floor();
                let due = k > self.last_frame;
                if due {
                    self.last_frame = k;
                }
                due
            }
        };
        if take {
            let f = self.capture(g_co);
            if self.len == self.queue.len() {
                return Err(SensorError::LatencyBufferFull {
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
    use nalgebra::Vector3;
    use pvfc::camera::Fov;

    /// Five points on a circle of radius 5 cm with alternating heights.
    fn test_points() -> [[f64; 3]; 5] {
        core::array::from_fn(|i| {
            let a = core::f64::consts::TAU * (i as f64 + 0.5) / 5.0;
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

    #[test]
    fn depth_sign_change_is_an_error_naming_point_and_time() {
        let mut cam = Camera::new(model(), CameraConfig::default(), 0.01).unwrap();
        let g0 = Pose::from_rotation_vector(Vector3::new(0.0, 0.0, -1.0), Vector3::zeros());
        assert!(cam.measure(0.0, &g0).is_ok());
        // Move the camera so the object passes to positive depth.
        let g1 = Pose::from_rotation_vector(Vector3::new(0.0, 0.0, 0.02), Vector3::zeros());
        let err = cam.measure(0.5, &g1).unwrap_err();
        match &err {
            SensorError::Camera(CameraError::Depth { time, depth, .. }) => {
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
            Err(SensorError::Camera(CameraError::Depth { point: 0, .. }))
        ));
    }

    #[test]
    fn frames_are_held_and_delayed() {
        let cfg = CameraConfig {
            frame_rate: Some(1.0 / 0.03),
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
            assert!((*f - m.project(&at(frame_t))).amax() < 1e-12, "k = {k}");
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
            assert_eq!(f.points(), 5);
            assert!((f - m.project(&at(seen))).amax() < 1e-12, "k = {k}");
        }
        // Called ten times faster than it was sized for: the buffer (latency / period + 2
        // = 4 frames) overflows instead of allocating.
        let mut cam = Camera::new(model(), cfg, 0.01).unwrap();
        let mut result = Ok(Features::zeros(5));
        for k in 0..10 {
            result = cam.measure(k as f64 * 0.001, &at(0.0));
            if result.is_err() {
                break;
            }
        }
        assert!(matches!(
            result,
            Err(SensorError::LatencyBufferFull { capacity: 4, .. })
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
