"""Camera and planner functions for n feature points: projection, image Jacobian and the
image-space navigation function of the paper (docs/notes/camera.md, docs/notes/planner.md).

projection      f_i = (lx x_i / z_i, ly y_i / z_i), p_ci = R p_oi + p          eq. (4)
image_jacobian  J_L = d/d(eps) f(g exp(eps^)) at eps = 0, eps = [v; w]          eq. (23)
nav_potential   phi = phibar / (1 + phibar), phibar = s^T K_s s / 2             eq. (30)-(34)
nav_gradient    grad phi with respect to the features                          eq. (35)

J_L is derived here as the first-order term of the body-frame perturbation, not typed
in from eq. (23): the tests compare it with eq. (23) written out by hand.
"""

import math

import casadi as ca

from .geometry import hat
from .model import Arg, Kernel, Model


def build(options):
    n = options["points"]
    rotation = ca.SX.sym("rotation", 3, 3)
    position = ca.SX.sym("position", 3)
    points = ca.SX.sym("points", 3, n)
    intrinsics = ca.SX.sym("intrinsics", 2)

    def project(rot, pos):
        feats = []
        for i in range(n):
            pc = ca.mtimes(rot, points[:, i]) + pos
            feats += [intrinsics[0] * pc[0] / pc[2], intrinsics[1] * pc[1] / pc[2]]
        return ca.vertcat(*feats)

    features = project(rotation, position)
    # g exp(eps^) = (R (I + hat(w)), p + R v) to first order in eps = [v; w].
    eps = ca.SX.sym("eps", 6)
    perturbed = project(ca.mtimes(rotation, ca.SX.eye(3) + hat(eps[3:6])), position + ca.mtimes(rotation, eps[0:3]))
    jacobian = ca.substitute(ca.jacobian(perturbed, eps), eps, ca.SX.zeros(6))

    feat = ca.SX.sym("features", 2 * n)
    final = ca.SX.sym("final_features", 2 * n)
    fov = ca.SX.sym("fov", 4)
    kappa = ca.SX.sym("kappa", 1)
    gains = ca.SX.sym("gains", 2 * n)

    def normalise(f):
        # eq. (30): x coordinates use the x bounds, y coordinates the y bounds.
        out = []
        for j in range(2 * n):
            lo, hi = (fov[0], fov[1]) if j % 2 == 0 else (fov[2], fov[3])
            out.append(2 * f[j] / (hi - lo) - (hi + lo) / (hi - lo))
        return ca.vertcat(*out)

    eta = normalise(feat)
    eta_f = normalise(final)
    # eq. (31) with eta^(2 kappa) written as (eta^2)^kappa, real for negative eta.
    s = (eta - eta_f) / (1 - (eta**2) ** kappa) ** (1 / (2 * kappa))
    phibar = ca.dot(s, gains * s) / 2
    phi = phibar / (1 + phibar)
    grad = ca.gradient(phi, feat)

    pose_args = [
        Arg("rotation", rotation, "R_co, 3x3 column-major"),
        Arg("position", position, "p_co in m"),
        Arg("points", points, "feature points p_oi in the object frame, 3 x n column-major (m)"),
        Arg("intrinsics", intrinsics, "[lx, ly] = lambda [alpha_x, alpha_y] in px"),
    ]
    nav_args = [
        Arg("features", feat, "image features [fx_1, fy_1, ..] in px"),
        Arg("final_features", final, "final desired features f(g_cd_f) in px"),
        Arg("fov", fov, "field of view [fx_min, fx_max, fy_min, fy_max] in px"),
        Arg("kappa", kappa, "navigation-function shape parameter kappa > 0"),
        Arg("gains", gains, "diagonal of K_s"),
    ]
    kernels = [
        Kernel("projection", "Perspective projection of every point, eq. (4).", pose_args,
               [Arg("features", features, "[fx_1, fy_1, ..] in px")]),
        Kernel("image_jacobian", "Image Jacobian J_L of eq. (23): features per body velocity [v; w].",
               pose_args, [Arg("jacobian", jacobian, "J_L, 2n x 6 column-major")]),
        Kernel("nav_potential", "Image-space navigation function phi of eq. (34).", nav_args,
               [Arg("phi", phi, "potential in [0, 1)")]),
        Kernel("nav_gradient", "Gradient of phi with respect to the features, eq. (35).", nav_args,
               [Arg("gradient", grad, "d phi / d features")]),
    ]
    return Model(
        name="camera",
        kind="camera",
        doc=f"Pinhole camera and image-space navigation function for {n} feature points.",
        constants={"N_POINTS": n, "N_FEATURES": 2 * n, "N_POINT_COORDS": 3 * n, "N_JACOBIAN": 12 * n},
        kernels=kernels,
        sampler=lambda rng: sample(rng, n),
        options={"points": n},
    )


def _rotation(rng):
    """A uniformly random rotation, column-major, from a normalised Gaussian quaternion."""
    w, x, y, z = (rng.gauss(0, 1) for _ in range(4))
    s = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / s, x / s, y / s, z / s
    rows = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]
    return [rows[r][c] for c in range(3) for r in range(3)]


def sample(rng, n):
    """Poses whose points all lie at depth between 0.5 and 2 m (either sign, as the paper's
    scenarios use negative depth), and features strictly inside a random field of view."""
    half_x, half_y = rng.uniform(200, 400), rng.uniform(200, 400)
    cx, cy = rng.uniform(-50, 50), rng.uniform(-50, 50)
    fov = [cx - half_x, cx + half_x, cy - half_y, cy + half_y]

    def inside():
        out = []
        for _ in range(n):
            out += [cx + rng.uniform(-0.9, 0.9) * half_x, cy + rng.uniform(-0.9, 0.9) * half_y]
        return out

    depth = rng.choice([-1.0, 1.0]) * rng.uniform(1.0, 1.6)
    return {
        "rotation": _rotation(rng),
        "position": [rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), depth],
        # points within 0.1 m of the origin keep every depth within 0.5 m of p_z.
        "points": [rng.uniform(-0.1, 0.1) for _ in range(3 * n)],
        "intrinsics": [rng.uniform(800, 1200), rng.uniform(800, 1200)],
        "features": inside(),
        "final_features": inside(),
        "fov": fov,
        "kappa": [rng.uniform(1.0, 3.0)],
        "gains": [rng.uniform(0.05, 0.2) for _ in range(2 * n)],
    }
