//! The true plant: the relative pose `g_co` under the camera velocity the robot actually
//! executes.
//!
//! With a static target and the velocity held over a period (zero-order hold) the flow
//! `dg_co/dt = -V_wc^ g_co` is solved exactly by `g_co <- exp(-V_wc^ dt) g_co`, so the plant
//! adds no integration error of its own. A robot that cannot execute every component of
//! `V_wc` (the paper's omnidirectional base moves only `v_x, v_z, w_y` of the camera) is
//! modelled by dropping the others, and speed limits by scaling.

use serde::{Deserialize, Serialize};

use pvfc::se3::{self, Pose, Twist};

/// Which camera velocity the observer is propagated with when the plant cannot execute the
/// commanded one.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ObserverVelocity {
    /// The velocity after the plant's projection and limits: the controller knows what it
    /// sent to the robot.
    Applied,
    /// The velocity the law asked for: the loss is unmodelled.
    Commanded,
}

/// Robot model: which components of the camera velocity are executed, and the limits. Also
/// the scenario file's `[plant]` table, key for key.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PlantConfig {
    /// Executed components of `[v_x, v_y, v_z, w_x, w_y, w_z]`; the others are lost.
    pub actuated: [bool; 6],
    /// Linear speed limit (m/s); omitted in a file: unlimited (`INFINITY`).
    #[serde(default = "unlimited")]
    pub max_linear_speed: f64,
    /// Angular speed limit per axis (rad/s); omitted in a file: unlimited (`INFINITY`).
    #[serde(default = "unlimited")]
    pub max_angular_speed: f64,
    /// Velocity fed to the observer.
    pub observer_velocity: ObserverVelocity,
    /// A constant twist `[v_x, v_y, v_z, w_x, w_y, w_z]` (m/s, rad/s) the robot executes on
    /// top of every command, after its projection and limits: a miscalibrated or drifting
    /// base. Nothing in the controller knows it (the observer is fed the velocity without
    /// it), so it is the disturbance that integral action removes and the paper's law
    /// leaves a steady error under. Omitted in a file: zero.
    #[serde(default)]
    pub velocity_offset: [f64; 6],
}

fn unlimited() -> f64 {
    f64::INFINITY
}

/// The relative pose and the robot's kinematic limits.
#[derive(Clone, Debug)]
pub struct Plant {
    config: PlantConfig,
    g_co: Pose,
    steps: u64,
}

/// Re-orthonormalise the pose this often, as the observer does: each product adds ~1e-16 of
/// drift, negligible but free to remove.
const RENORMALIZE_EVERY: u64 = 1000;

impl Plant {
    /// Starts at `g_co(0)`.
    pub fn new(config: PlantConfig, g_co0: Pose) -> Self {
        Self {
            config,
            g_co: g_co0,
            steps: 0,
        }
    }

    /// The true relative pose.
    pub fn pose(&self) -> &Pose {
        &self.g_co
    }

    /// The velocity the robot executes for a command: unactuated components set to zero, the
    /// linear part scaled down (keeping its direction) to the speed limit, each angular
    /// component clipped to its limit.
    pub fn executed(&self, v_wc: &Twist) -> Twist {
        let mut v = *v_wc;
        for (i, &on) in self.config.actuated.iter().enumerate() {
            if !on {
                v[i] = 0.0;
            }
        }
        let speed = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if speed > self.config.max_linear_speed {
            let s = self.config.max_linear_speed / speed;
            for vi in v.iter_mut().take(3) {
                *vi *= s;
            }
        }
        let w = self.config.max_angular_speed;
        for vi in v.iter_mut().skip(3) {
            *vi = vi.clamp(-w, w);
        }
        v
    }

    /// The velocity the camera really moves with for the executed command `v`: `v` plus
    /// the plant's [`velocity_offset`](PlantConfig::velocity_offset). A zero component
    /// leaves the command's bits as they are (`-0.0 + 0.0` would be `+0.0`), so a file
    /// without an offset runs exactly as before the key existed.
    pub fn actual(&self, v: &Twist) -> Twist {
        let mut a = *v;
        for (ai, &o) in a.iter_mut().zip(&self.config.velocity_offset) {
            if o != 0.0 {
                *ai += o;
            }
        }
        a
    }

    /// Moves the pose over `dt` with the actual velocity `v` ([`actual`](Self::actual))
    /// held constant.
    pub fn propagate(&mut self, v: &Twist, dt: f64) {
        self.g_co = se3::exp(&(-v * dt)).compose(&self.g_co);
        self.steps += 1;
        if self.steps.is_multiple_of(RENORMALIZE_EVERY) {
            self.g_co.renormalize();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plant(actuated: [bool; 6], vmax: f64, wmax: f64) -> Plant {
        Plant::new(
            PlantConfig {
                actuated,
                max_linear_speed: vmax,
                max_angular_speed: wmax,
                observer_velocity: ObserverVelocity::Applied,
                velocity_offset: [0.0; 6],
            },
            Pose::identity(),
        )
    }

    #[test]
    fn planar_base_drops_and_limits() {
        let p = plant([true, false, true, false, true, false], 0.5, 1.0);
        let v = p.executed(&Twist::new(0.6, 0.3, 0.8, 2.0, -3.0, 0.7));
        assert_eq!((v[1], v[3], v[5]), (0.0, 0.0, 0.0));
        assert!((v[0] / v[2] - 0.75).abs() < 1e-15, "direction kept");
        assert!(((v[0] * v[0] + v[2] * v[2]).sqrt() - 0.5).abs() < 1e-15);
        assert_eq!(v[4], -1.0);
    }

    #[test]
    fn the_offset_is_added_after_the_limits() {
        let mut p = plant([true, false, true, false, true, false], 0.5, 1.0);
        p.config.velocity_offset = [0.01, 0.02, 0.0, 0.0, 0.0, -0.03];
        let v = p.executed(&Twist::new(0.6, 0.3, 0.8, 2.0, -3.0, 0.7));
        let a = p.actual(&v);
        assert_eq!(
            (a[1], a[5]),
            (0.02, -0.03),
            "offset on unactuated components too"
        );
        assert_eq!(a[0], v[0] + 0.01);
        assert_eq!(a[4], -1.0);
        // No offset: the command's bits, negative zeros included.
        p.config.velocity_offset = [0.0; 6];
        let z = Twist::new(-0.0, 0.0, -0.0, 0.1, -0.0, 0.0);
        let a = p.actual(&z);
        assert!(
            a.iter()
                .zip(z.iter())
                .all(|(x, y)| x.to_bits() == y.to_bits())
        );
    }

    #[test]
    fn unlimited_plant_passes_through() {
        let p = plant([true; 6], f64::INFINITY, f64::INFINITY);
        let c = Twist::new(0.6, 0.3, 0.8, 2.0, -3.0, 0.7);
        assert_eq!(p.executed(&c), c);
    }
}
