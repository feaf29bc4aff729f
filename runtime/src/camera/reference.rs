//! Hand-written reference for the stacked camera and navigation functions of `n` points
//! (the library combines the generated per-point kernels into them), computing the same
//! quantities directly from the paper's eqs. (4), (23), (30)-(35) on slices of any length.
//! Test-only: it is the independent opinion the combination is checked against.

/// Camera-frame coordinates `R p_oi + p` of point `i`.
fn camera_point(
    rotation: &[f64; 9],
    position: &[f64; 3],
    points: &[[f64; 3]],
    i: usize,
) -> [f64; 3] {
    let q = &points[i];
    let mut out = *position;
    for (row, o) in out.iter_mut().enumerate() {
        for (col, qc) in q.iter().enumerate() {
            *o += rotation[3 * col + row] * qc;
        }
    }
    out
}

/// Projection (4): `f_i = (lx x_i / z_i, ly y_i / z_i)`.
pub fn projection(
    rotation: &[f64; 9],
    position: &[f64; 3],
    points: &[[f64; 3]],
    intrinsics: &[f64; 2],
    features: &mut [f64],
) {
    for i in 0..points.len() {
        let [x, y, z] = camera_point(rotation, position, points, i);
        features[2 * i] = intrinsics[0] * x / z;
        features[2 * i + 1] = intrinsics[1] * y / z;
    }
}

/// Image Jacobian (23), `J_Li = P_i R [I, -hat(p_oi)]`, column-major `2n x 6`.
pub fn image_jacobian(
    rotation: &[f64; 9],
    position: &[f64; 3],
    points: &[[f64; 3]],
    intrinsics: &[f64; 2],
    jacobian: &mut [f64],
) {
    let r = |row: usize, col: usize| rotation[3 * col + row];
    let rows = 2 * points.len();
    for i in 0..points.len() {
        let [x, y, z] = camera_point(rotation, position, points, i);
        let (lx, ly) = (intrinsics[0], intrinsics[1]);
        // P_i, the 2x3 derivative of the projection w.r.t. the camera-frame point.
        let p = [
            [lx / z, 0.0, -lx * x / (z * z)],
            [0.0, ly / z, -ly * y / (z * z)],
        ];
        // P_i R (2x3).
        let mut pr = [[0.0; 3]; 2];
        for (a, pra) in pr.iter_mut().enumerate() {
            for (b, v) in pra.iter_mut().enumerate() {
                *v = (0..3).map(|k| p[a][k] * r(k, b)).sum();
            }
        }
        // [I, -hat(q)] with hat(q) = [[0, -q3, q2], [q3, 0, -q1], [-q2, q1, 0]].
        let q = &points[i];
        let mhat = [[0.0, q[2], -q[1]], [-q[2], 0.0, q[0]], [q[1], -q[0], 0.0]];
        for (a, pra) in pr.iter().enumerate() {
            let row = 2 * i + a;
            for b in 0..3 {
                jacobian[b * rows + row] = pra[b];
                jacobian[(3 + b) * rows + row] = (0..3).map(|k| pra[k] * mhat[k][b]).sum();
            }
        }
    }
}

/// `eta` of eq. (30) for coordinate `j` (even: x, odd: y).
fn eta(v: f64, j: usize, fov: &[f64; 4]) -> (f64, f64) {
    let (lo, hi) = if j.is_multiple_of(2) {
        (fov[0], fov[1])
    } else {
        (fov[2], fov[3])
    };
    (2.0 * v / (hi - lo) - (hi + lo) / (hi - lo), 2.0 / (hi - lo))
}

/// `(s_j, ds_j/deta_j)` of eq. (31) with `eta^(2 kappa)` written `(eta^2)^kappa`.
fn s_and_derivative(e: f64, ef: f64, kappa: f64) -> (f64, f64) {
    let e2k = (e * e).powf(kappa);
    let base = 1.0 - e2k;
    let s = (e - ef) / base.powf(1.0 / (2.0 * kappa));
    // eta^(2 kappa - 1) = eta (eta^2)^(kappa - 1).
    let e2k1 = e * (e * e).powf(kappa - 1.0);
    let ds = (1.0 - e2k1 * ef) / base.powf((2.0 * kappa + 1.0) / (2.0 * kappa));
    (s, ds)
}

fn phibar(
    features: &[f64],
    final_features: &[f64],
    fov: &[f64; 4],
    kappa: f64,
    gains: &[f64],
) -> f64 {
    (0..features.len())
        .map(|j| {
            let (e, _) = eta(features[j], j, fov);
            let (ef, _) = eta(final_features[j], j, fov);
            let (s, _) = s_and_derivative(e, ef, kappa);
            0.5 * gains[j] * s * s
        })
        .sum()
}

/// Navigation function (32)-(34), `phi = phibar / (1 + phibar)`.
pub fn nav_potential(
    features: &[f64],
    final_features: &[f64],
    fov: &[f64; 4],
    kappa: f64,
    gains: &[f64],
) -> f64 {
    let pb = phibar(features, final_features, fov, kappa, gains);
    pb / (1.0 + pb)
}

/// Gradient (35) of the navigation function with respect to the features.
pub fn nav_gradient(
    features: &[f64],
    final_features: &[f64],
    fov: &[f64; 4],
    kappa: f64,
    gains: &[f64],
    gradient: &mut [f64],
) {
    let pb = phibar(features, final_features, fov, kappa, gains);
    let outer = 1.0 / ((1.0 + pb) * (1.0 + pb));
    for j in 0..features.len() {
        let (e, de) = eta(features[j], j, fov);
        let (ef, _) = eta(final_features[j], j, fov);
        let (s, ds) = s_and_derivative(e, ef, kappa);
        gradient[j] = outer * de * ds * gains[j] * s;
    }
}
