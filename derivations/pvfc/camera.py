"""Camera and planner functions for n feature points: projection, image Jacobian and the
image-space navigation function of the paper (docs/notes/camera.md, docs/notes/planner.md).

projection      f_i = (lx x_i / z_i, ly y_i / z_i), p_ci = R p_oi + p          eq. (4)
image_jacobian  J_L = d/d(eps) f(g exp(eps^)) at eps = 0, eps = [v; w]          eq. (23)
nav_potential   phi = phibar / (1 + phibar), phibar = s^T K_s s / 2             eq. (30)-(34)
nav_gradient    grad phi with respect to the features                          eq. (35)
hybrid_nav      phi' = phibar' / (1 + phibar'), phibar' = phibar(f(g)) + beta E(g_f^-1 g),
                and its gradient with respect to a body-frame twist at g      (planner.md)

J_L is derived here as the first-order term of the body-frame perturbation, not typed
in from eq. (23): the tests compare it with eq. (23) written out by hand. The hybrid
potential's pose gradient is derived the same way: the potential is evaluated at the
perturbed pose g exp(eps^) and differentiated at eps = 0, so the image part's chain rule
through J_L and the pose energy's gradient both come from CasADi.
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

    def image_objective(f, f_final):
        """phibar of eq. (33): the FOV-inflated image error s of eq. (31), weighted by K_s."""
        eta = normalise(f)
        eta_f = normalise(f_final)
        # eq. (31) with eta^(2 kappa) written as (eta^2)^kappa, real for negative eta.
        s = (eta - eta_f) / (1 - (eta**2) ** kappa) ** (1 / (2 * kappa))
        return ca.dot(s, gains * s) / 2

    phibar = image_objective(feat, final)
    phi = phibar / (1 + phibar)
    grad = ca.gradient(phi, feat)

    # Hybrid navigation function (docs/notes/planner.md): the pose energy of the error to
    # the final pose is added to phibar BEFORE the map phibar / (1 + phibar), so the FOV
    # barrier (s -> infinity on the edge, hence phi' -> 1) is untouched.
    final_rotation = ca.SX.sym("final_rotation", 3, 3)
    final_position = ca.SX.sym("final_position", 3)
    pose_weight = ca.SX.sym("pose_weight", 1)

    def pose_energy(rot, pos):
        """E(g_f^-1 g) = |p_err|^2 / 2 + (1 - cos theta), theta the angle of R_f^T R:
        tr(I - R_err) / 2 = (3 - tr(R_f^T R)) / 2 (SPEC section 1's phi)."""
        p_err = ca.mtimes(final_rotation.T, pos - final_position)
        r_err = ca.mtimes(final_rotation.T, rot)
        return ca.dot(p_err, p_err) / 2 + (3 - ca.trace(r_err)) / 2

    def hybrid(rot, pos):
        total = image_objective(project(rot, pos), project(final_rotation, final_position))
        total = total + pose_weight * pose_energy(rot, pos)
        return total / (1 + total)

    # First order in eps is exact for the gradient at eps = 0 (as for J_L above).
    hybrid_phi = hybrid(rotation, position)
    hybrid_perturbed = hybrid(ca.mtimes(rotation, ca.SX.eye(3) + hat(eps[3:6])), position + ca.mtimes(rotation, eps[0:3]))
    hybrid_grad = ca.substitute(ca.gradient(hybrid_perturbed, eps), eps, ca.SX.zeros(6))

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
        Kernel("hybrid_nav",
               "Hybrid navigation function phi' = phibar' / (1 + phibar'), phibar' = s^T K_s s / 2 "
               "+ beta E(g_f^-1 g), and its gradient with respect to a body-frame twist at g.",
               pose_args + [
                   Arg("fov", fov, "field of view [fx_min, fx_max, fy_min, fy_max] in px"),
                   Arg("kappa", kappa, "navigation-function shape parameter kappa > 0"),
                   Arg("gains", gains, "diagonal of K_s"),
                   Arg("final_rotation", final_rotation, "R of the final desired pose g_cd_f, 3x3 column-major"),
                   Arg("final_position", final_position, "p of the final desired pose g_cd_f in m"),
                   Arg("pose_weight", pose_weight, "beta >= 0, weight of the pose energy"),
               ],
               [Arg("phi", hybrid_phi, "hybrid potential in [0, 1)"),
                Arg("gradient", hybrid_grad, "d phi' / d eps at eps = 0 for g exp(eps^), eps = [v; w]")]),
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


def _project(rotation, position, points, intrinsics):
    """The pinhole projection of `build`, in plain Python on column-major lists."""
    out = []
    for i in range(len(points) // 3):
        q = points[3 * i : 3 * i + 3]
        c = [sum(rotation[r + 3 * k] * q[k] for k in range(3)) + position[r] for r in range(3)]
        out += [intrinsics[0] * c[0] / c[2], intrinsics[1] * c[1] / c[2]]
    return out


def sample(rng, n):
    """Poses whose points all lie at depth between 0.5 and 2 m (either sign, as the paper's
    scenarios use negative depth), a final pose on the same side, and a random field of view
    that strictly contains the images of both poses (so the hybrid potential, which projects
    them, is defined) and the independently drawn features of the image-space kernels."""
    depth = rng.choice([-1.0, 1.0]) * rng.uniform(1.0, 1.6)
    final_depth = depth * rng.uniform(0.8, 1.2)
    point = {
        "rotation": _rotation(rng),
        "position": [rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), depth],
        # points within 0.1 m of the origin keep every depth within 0.5 m of p_z.
        "points": [rng.uniform(-0.1, 0.1) for _ in range(3 * n)],
        "intrinsics": [rng.uniform(800, 1200), rng.uniform(800, 1200)],
        "final_rotation": _rotation(rng),
        "final_position": [rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), final_depth],
        "kappa": [rng.uniform(1.0, 3.0)],
        "gains": [rng.uniform(0.05, 0.2) for _ in range(2 * n)],
        "pose_weight": [rng.uniform(0.0, 2.0)],
    }
    images = _project(point["rotation"], point["position"], point["points"], point["intrinsics"])
    images += _project(point["final_rotation"], point["final_position"], point["points"], point["intrinsics"])
    xs, ys = images[0::2], images[1::2]
    # A margin of 5 to 100 px beyond the outermost projected feature on each side.
    fov = [min(xs) - rng.uniform(5, 100), max(xs) + rng.uniform(5, 100),
           min(ys) - rng.uniform(5, 100), max(ys) + rng.uniform(5, 100)]

    def inside():
        out = []
        for _ in range(n):
            out += [rng.uniform(0.05, 0.95) * (fov[1] - fov[0]) + fov[0],
                    rng.uniform(0.05, 0.95) * (fov[3] - fov[2]) + fov[2]]
        return out

    point["fov"] = fov
    point["features"] = inside()
    point["final_features"] = inside()
    return point
