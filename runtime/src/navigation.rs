//! The navigation functions of the planner (docs/notes/planner.md) for any number of points,
//! combined by hand from the generated per-coordinate kernels.
//!
//! The paper's potential couples the `2n` image coordinates only through one scalar: with
//! `s_j` of eq. (31), which depends on the coordinate `f_j` alone,
//! `phibar = s^T K_s s / 2 = sum_j s_j (k_j s_j) / 2` and `phi = phibar / (1 + phibar)`
//! (eqs. (33)-(34)), so `d phi / d f_j = (d phi / d phibar) (k_j s_j) ds_j/df_j`, eq. (35).
//! The kernel `nav_term` gives `s_j`, `k_j s_j` and `ds_j/df_j` of one coordinate, and
//! `nav_map` the map and its derivative; this module sums the terms in coordinate order,
//! `s_0 k_0 s_0 + s_1 k_1 s_1`, then each further term added (the order of CasADi's
//! derivation of the stacked potential, each product fused where the target has FMA).
//!
//! The hybrid potential adds the pose energy before the map, `phibar' = phibar + beta E`:
//! its gradient over body twists is `(d phi' / d phibar') (J_L^T (K_s s * ds/df) +
//! beta grad E)` (`pose_energy` gives `E` and its twist gradient), the chain rule through
//! the body-frame derivative of the image.

use pvfc_kernels::camera as kernels;
use pvfc_kernels::math;

use crate::camera::{
    CameraError, CameraModel, DEFAULT_CAPACITY, Features, Fov, ImageJacobian, flatten,
};
use crate::se3::{Pose, Twist};

/// The image-space navigation function `phi(f)` of eq. (34) towards a final image, for a
/// field of view, the shape parameter `kappa` and the gains `K_s`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NavigationFunction<const P: usize = DEFAULT_CAPACITY> {
    fov: Fov,
    kappa: [f64; 1],
    gains: Features<P>,
    final_features: Features<P>,
}

impl<const P: usize> NavigationFunction<P> {
    /// `phi` towards `final_features` with the diagonal `gains` of `K_s` (two values per
    /// point, as many as `final_features` has).
    pub fn new(
        fov: Fov,
        kappa: f64,
        gains: Features<P>,
        final_features: Features<P>,
    ) -> Result<Self, CameraError> {
        if gains.points() != final_features.points() {
            return Err(CameraError::FeatureCount {
                got: gains.len(),
                expected: Some(final_features.len()),
                capacity: P,
            });
        }
        Ok(Self {
            fov,
            kappa: [kappa],
            gains,
            final_features,
        })
    }

    /// `phi` towards the image `camera` sees at `g_final`, in its field of view.
    pub fn towards(
        camera: &CameraModel<P>,
        g_final: &Pose,
        kappa: f64,
        gains: Features<P>,
    ) -> Result<Self, CameraError> {
        Self::new(*camera.fov(), kappa, gains, camera.project(g_final))
    }

    /// The final image `f(g_cd_f)`.
    pub fn final_features(&self) -> &Features<P> {
        &self.final_features
    }

    /// The gains, the diagonal of `K_s`.
    pub fn gains(&self) -> &Features<P> {
        &self.gains
    }

    /// `(s_j, k_j s_j, ds_j/df_j)` of coordinate `j`.
    fn term(&self, f: &Features<P>, j: usize) -> [f64; 3] {
        let (mut s, mut weighted, mut slope) = ([0.0], [0.0], [0.0]);
        kernels::nav_term(
            &[f[j]],
            &[self.final_features[j]],
            &self.fov.bounds(j),
            &self.kappa,
            &[self.gains[j]],
            &mut s,
            &mut weighted,
            &mut slope,
        );
        [s[0], weighted[0], slope[0]]
    }

    /// `phibar = s^T K_s s / 2` at the image `f`, summed in coordinate order, and the
    /// gradient of `phibar` over the features, `(k_j s_j) ds_j/df_j`.
    ///
    /// # Panics
    /// If `f` does not have the final image's point count.
    pub fn objective(&self, f: &Features<P>) -> (f64, Features<P>) {
        assert_eq!(
            f.points(),
            self.final_features.points(),
            "image of another point count"
        );
        let mut grad = Features::zeros(f.points());
        let (mut w, mut first) = (0.0, (0.0, 0.0));
        for j in 0..f.len() {
            let [s, weighted, slope] = self.term(f, j);
            grad[j] = weighted * slope;
            w = match j {
                0 => {
                    first = (s, weighted);
                    s * weighted
                }
                // CasADi's dot product: the first product fused onto the second.
                1 => math::mul_add(first.0, first.1, s * weighted),
                _ => math::mul_add(s, weighted, w),
            };
        }
        (w / 2.0, grad)
    }

    /// `phi(f)` of eq. (34).
    pub fn potential(&self, f: &Features<P>) -> f64 {
        self.potential_and_gradient(f).0
    }

    /// `phi(f)` and its gradient over the features, eq. (35).
    pub fn potential_and_gradient(&self, f: &Features<P>) -> (f64, Features<P>) {
        let (phibar, mut grad) = self.objective(f);
        let (phi, phi_phibar) = map(phibar);
        grad.iter_mut().for_each(|g| *g *= phi_phibar);
        (phi, grad)
    }
}

/// `(phi, d phi / d phibar)` of `phi = phibar / (1 + phibar)`.
fn map(phibar: f64) -> (f64, f64) {
    let (mut phi, mut phi_phibar) = ([0.0], [0.0]);
    kernels::nav_map(&[phibar], &mut phi, &mut phi_phibar);
    (phi[0], phi_phibar[0])
}

/// The hybrid navigation function `phi' = phibar' / (1 + phibar')`,
/// `phibar' = s^T K_s s / 2 + beta E(g_cd_f^-1 g)` (docs/notes/planner.md): the image
/// potential towards `f(g_cd_f)` plus the pose energy of the error to `g_cd_f`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HybridNavigation<const P: usize = DEFAULT_CAPACITY> {
    image: NavigationFunction<P>,
    final_pose: ([f64; 9], [f64; 3]),
    pose_weight: f64,
}

impl<const P: usize> HybridNavigation<P> {
    /// `phi'` towards `g_final` with the pose weight `beta`; the image part is
    /// `NavigationFunction::towards(camera, g_final, ..)`.
    pub fn towards(
        camera: &CameraModel<P>,
        g_final: &Pose,
        kappa: f64,
        gains: Features<P>,
        pose_weight: f64,
    ) -> Result<Self, CameraError> {
        let image = NavigationFunction::towards(camera, g_final, kappa, gains)?;
        Ok(Self::new(image, g_final, pose_weight))
    }

    /// `phi'` from its image part (towards `f(g_final)`), the final pose and `beta`.
    pub fn new(image: NavigationFunction<P>, g_final: &Pose, pose_weight: f64) -> Self {
        Self {
            image,
            final_pose: flatten(g_final),
            pose_weight,
        }
    }

    /// The image part.
    pub fn image(&self) -> &NavigationFunction<P> {
        &self.image
    }

    /// `phi'` at the pose `g` whose image is `f` and image Jacobian `j`, and its gradient
    /// over body twists at `g`, `d phi'(g exp(eps^)) / d eps` at `eps = 0`.
    pub fn potential_and_gradient(
        &self,
        g: &Pose,
        f: &Features<P>,
        j: &ImageJacobian<P>,
    ) -> (f64, Twist) {
        let (image, image_grad) = self.image.objective(f);
        let (rot, pos) = flatten(g);
        let (mut energy, mut energy_grad) = ([0.0], [0.0; 6]);
        kernels::pose_energy(
            &rot,
            &pos,
            &self.final_pose.0,
            &self.final_pose.1,
            &mut energy,
            &mut energy_grad,
        );
        let beta = self.pose_weight;
        let (phi, phi_phibar) = map(math::mul_add(beta, energy[0], image));
        let image = j.tr_mul(&image_grad);
        let grad =
            Twist::from_fn(|k, _| phi_phibar * math::mul_add(beta, energy_grad[k], image[k]));
        (phi, grad)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::reference;
    use alloc::vec::Vec;
    use nalgebra::Vector3;

    const FOV: Fov = Fov {
        x_min: -240.0,
        x_max: 240.0,
        y_min: -320.0,
        y_max: 320.0,
    };

    fn camera(n: usize) -> CameraModel {
        let points: Vec<[f64; 3]> = (0..n)
            .map(|i| {
                let a = core::f64::consts::TAU * (i as f64 + 0.5) / n as f64;
                [0.05 * a.cos(), 0.05 * a.sin(), 0.02 * (i % 3) as f64]
            })
            .collect();
        CameraModel::new(&points, 1000.0, 900.0, FOV).unwrap()
    }

    #[test]
    fn image_potential_and_gradient_match_the_hand_written_formulas_for_every_count() {
        for n in [3, 4, 5, 8, 16] {
            let cam = camera(n);
            let g = Pose::from_rotation_vector(
                Vector3::new(0.2, -0.1, -1.35),
                Vector3::new(0.3, -0.2, 1.1),
            );
            let g_final = Pose::from_rotation_vector(
                Vector3::new(-0.1, 0.05, -1.2),
                Vector3::new(0.0, 0.1, -0.4),
            );
            let gains = Features::from_slice(
                &(0..2 * n)
                    .map(|j| 0.1 + 0.01 * j as f64)
                    .collect::<Vec<_>>(),
            )
            .unwrap();
            let f = cam.project(&g);
            for kappa in [1.0, 2.0, 2.5] {
                let nav = NavigationFunction::towards(&cam, &g_final, kappa, gains).unwrap();
                let ff = nav.final_features();
                let fov = FOV.as_array();
                let phi = nav.potential(&f);
                let want = reference::nav_potential(&f, ff, &fov, kappa, &gains);
                assert!((phi - want).abs() < 1e-12, "n {n}: {phi} {want}");
                let (phi2, grad) = nav.potential_and_gradient(&f);
                assert_eq!(phi, phi2);
                let mut want = alloc::vec![0.0; 2 * n];
                reference::nav_gradient(&f, ff, &fov, kappa, &gains, &mut want);
                for (a, b) in grad.iter().zip(&want) {
                    assert!((a - b).abs() < 1e-12 * (1.0 + b.abs()), "n {n}: {a} {b}");
                }
                // And against central differences of the potential: h = 1e-2 px keeps the
                // truncation (h^2 |phi'''| / 6 ~ 1e-4 * 1e-9) and the rounding (1e-16 phi / h)
                // near 1e-13, four orders below the gradients' 1e-5..1e-3.
                for j in 0..2 * n {
                    let h = 1e-2;
                    let (mut fp, mut fm) = (f, f);
                    fp[j] += h;
                    fm[j] -= h;
                    let fd = (nav.potential(&fp) - nav.potential(&fm)) / (2.0 * h);
                    assert!(
                        (grad[j] - fd).abs() < 1e-7 * grad[j].abs() + 1e-12,
                        "n {n}, {j}: {} vs {fd}",
                        grad[j]
                    );
                }
                // Zero exactly at the goal, with a zero gradient.
                let (phi0, grad0) = nav.potential_and_gradient(ff);
                assert_eq!(phi0, 0.0);
                assert!(grad0.iter().all(|v| *v == 0.0));
            }
        }
    }

    #[test]
    fn a_navigation_function_needs_one_gain_per_coordinate() {
        let cam = camera(4);
        let e = NavigationFunction::towards(&cam, &Pose::identity(), 2.0, Features::repeat(3, 0.1))
            .unwrap_err();
        assert_eq!(
            e,
            CameraError::FeatureCount {
                got: 6,
                expected: Some(8),
                capacity: 16
            }
        );
    }
}
