"""Camera and planner kernels, one feature point (or one image coordinate) at a time: the
projection, the image Jacobian, the terms of the image-space navigation function of the
paper (docs/notes/camera.md, docs/notes/planner.md), the pose energy of the hybrid one,
and the scalar map that combines them. The controller library sums the per-point terms for
any number of points n, so no kernel depends on n.

point_projection   f_i = (lx x_i / z_i, ly y_i / z_i), p_ci = R p_oi + p        eq. (4)
point_jacobian     J_i = d/d(eps) f_i(g exp(eps^)) at eps = 0, eps = [v; w]      eq. (23)
nav_term           s_j of eq. (31) for one image coordinate, k_j s_j, ds_j/df_j
nav_map            phi = phibar / (1 + phibar) and d phi / d phibar              eq. (34)
pose_energy        E(g_f^-1 g) and its gradient over a body-frame twist at g     (planner.md)

s_j depends on the coordinate f_j alone, so with phibar = sum_j k_j s_j^2 / 2 (eq. (33))
the paper's gradient (35) is grad_j = (d phi / d phibar) (k_j s_j) ds_j/df_j, and the
hybrid potential's phibar' = phibar + beta E has the twist gradient
(d phi' / d phibar') (J_L^T (K_s s * ds/df) + beta grad E).

J_i is derived as the first-order term of the body-frame perturbation, not typed in from
eq. (23): the tests compare it with eq. (23) written out by hand, and `reference` below
exports CasADi's derivation of the whole stacked potential, gradient and Jacobian for
several n (fixtures only) against which the library's combination is checked.
"""

import math

import casadi as ca

from .geometry import hat
from .model import Arg, Kernel, Model

# The point counts for which `reference` exports the stacked derivation's fixtures.
REFERENCE_POINTS = (3, 4, 5, 8, 16)
# Fixtures per reference file: each holds every output of the stacked derivation for n
# points, so a few suffice (the per-point kernels have 24 each in camera.json).
REFERENCE_FIXTURES = 8


def _perturbed(rotation, position, eps):
    """g exp(eps^) = (R (I + hat(w)), p + R v) to first order in eps = [v; w]: exact for
    a derivative at eps = 0."""
    return ca.mtimes(rotation, ca.SX.eye(3) + hat(eps[3:6])), position + ca.mtimes(rotation, eps[0:3])


def _project_point(rot, pos, point, intrinsics):
    pc = ca.mtimes(rot, point) + pos
    return ca.vertcat(intrinsics[0] * pc[0] / pc[2], intrinsics[1] * pc[1] / pc[2])


def _normalise(f, lo, hi):
    """eq. (30): the field of view's [lo, hi] onto (-1, 1)."""
    return 2 * f / (hi - lo) - (hi + lo) / (hi - lo)


def _term(f, f_final, lo, hi, kappa):
    """s of eq. (31) for one coordinate, eta^(2 kappa) written as (eta^2)^kappa (real for
    negative eta). The denominator (1 - eta^(2 kappa))^(1/(2 kappa)) is written as
    exp(log(1 - eta^(2 kappa)) / (2 kappa)), the same value, so that its derivative reuses it
    (d exp(y) = exp(y) dy, d log(x) = dx / x): one exp and one log per coordinate where the
    power and its derivative's power (pow(x, 1/(2 kappa) - 1)) took two calls of pow, the
    planner's costliest operation."""
    eta = _normalise(f, lo, hi)
    eta_f = _normalise(f_final, lo, hi)
    return (eta - eta_f) / ca.exp(ca.log(1 - (eta**2) ** kappa) / (2 * kappa))


def _pose_energy(rot, pos, final_rotation, final_position):
    """E(g_f^-1 g) = |p_err|^2 / 2 + (1 - cos theta), theta the angle of R_f^T R:
    tr(I - R_err) / 2 = (3 - tr(R_f^T R)) / 2."""
    p_err = ca.mtimes(final_rotation.T, pos - final_position)
    r_err = ca.mtimes(final_rotation.T, rot)
    return ca.dot(p_err, p_err) / 2 + (3 - ca.trace(r_err)) / 2


def build(_options):
    rotation = ca.SX.sym("rotation", 3, 3)
    position = ca.SX.sym("position", 3)
    point = ca.SX.sym("point", 3)
    intrinsics = ca.SX.sym("intrinsics", 2)
    eps = ca.SX.sym("eps", 6)

    feature = _project_point(rotation, position, point, intrinsics)
    rot_eps, pos_eps = _perturbed(rotation, position, eps)
    # Forward mode, one body-velocity direction per column: the order of operations of the
    # stacked J_L that the per-point kernel replaced (CasADi's jacobian would pick the
    # reverse mode for two rows, which rounds differently).
    perturbed = _project_point(rot_eps, pos_eps, point, intrinsics)
    columns = [ca.jtimes(perturbed, eps, ca.DM.eye(6)[:, k]) for k in range(6)]
    jacobian = ca.substitute(ca.horzcat(*columns), eps, ca.SX.zeros(6))

    f = ca.SX.sym("feature", 1)
    f_final = ca.SX.sym("final_feature", 1)
    bounds = ca.SX.sym("bounds", 2)
    kappa = ca.SX.sym("kappa", 1)
    gain = ca.SX.sym("gain", 1)
    s = _term(f, f_final, bounds[0], bounds[1], kappa)
    # One tape for the term and its slope, so the powers they share are computed once.
    slope = ca.gradient(s, f)

    phibar = ca.SX.sym("phibar", 1)
    phi = phibar / (1 + phibar)
    phi_phibar = ca.gradient(phi, phibar)

    final_rotation = ca.SX.sym("final_rotation", 3, 3)
    final_position = ca.SX.sym("final_position", 3)
    energy = _pose_energy(rotation, position, final_rotation, final_position)
    energy_grad = ca.substitute(ca.gradient(_pose_energy(rot_eps, pos_eps, final_rotation, final_position), eps), eps, ca.SX.zeros(6))

    pose_args = [
        Arg("rotation", rotation, "R_co, 3x3 column-major"),
        Arg("position", position, "p_co in m"),
        Arg("point", point, "one feature point p_oi in the object frame (m)"),
        Arg("intrinsics", intrinsics, "[lx, ly] = lambda [alpha_x, alpha_y] in px"),
    ]
    term_args = [
        Arg("feature", f, "one image coordinate f_j in px"),
        Arg("final_feature", f_final, "the same coordinate of the final desired image f(g_cd_f) in px"),
        Arg("bounds", bounds, "the field of view along this coordinate, [f_min, f_max] in px"),
        Arg("kappa", kappa, "navigation-function shape parameter kappa > 0"),
        Arg("gain", gain, "k_j, this coordinate's entry of the diagonal of K_s"),
    ]
    final_args = [
        Arg("final_rotation", final_rotation, "R of the final desired pose g_cd_f, 3x3 column-major"),
        Arg("final_position", final_position, "p of the final desired pose g_cd_f in m"),
    ]
    kernels = [
        Kernel("point_projection", "Perspective projection of one point, eq. (4).", pose_args,
               [Arg("feature", feature, "[fx_i, fy_i] in px")]),
        Kernel("point_jacobian", "One point's rows of the image Jacobian J_L of eq. (23): its features per body velocity [v; w].",
               pose_args, [Arg("jacobian", jacobian, "J_i, 2 x 6 column-major")]),
        Kernel("nav_term",
               "One coordinate's term of the navigation function: s_j of eq. (31), k_j s_j, and the slope ds_j/df_j "
               "of eq. (35), so that d phibar / d f_j = (k_j s_j) ds_j/df_j.",
               term_args,
               [Arg("s", s, "s_j, the FOV-inflated image error"), Arg("weighted", gain * s, "k_j s_j"),
                Arg("slope", slope, "ds_j / df_j in 1/px")]),
        Kernel("nav_map", "The navigation function phi = phibar / (1 + phibar) of eq. (34) and its derivative.",
               [Arg("phibar", phibar, "phibar >= 0: s^T K_s s / 2 (eq. (33)), plus beta E in the hybrid mode")],
               [Arg("phi", phi, "potential in [0, 1)"), Arg("phi_phibar", phi_phibar, "d phi / d phibar = 1 / (1 + phibar)^2")]),
        Kernel("pose_energy",
               "Pose energy E(g_f^-1 g) = |p_err|^2 / 2 + (3 - tr R_err) / 2 of the hybrid navigation function, "
               "and its gradient with respect to a body-frame twist at g.",
               pose_args[:2] + final_args,
               [Arg("energy", energy, "E >= 0"),
                Arg("gradient", energy_grad, "d E(g_f^-1 g exp(eps^)) / d eps at eps = 0, eps = [v; w]")]),
    ]
    return Model(
        name="camera",
        kind="camera",
        doc="Pinhole camera and navigation-function kernels per feature point or image coordinate; "
            "the controller library combines them for any number of points.",
        constants={},
        kernels=kernels,
        sampler=sample,
    )


def reference(n):
    """CasADi's derivation of the stacked camera and navigation functions for n points, as
    the per-point kernels replaced them: one function whose outputs are the features, J_L
    (2n x 6), the final features, phi and its gradient over the features (eqs. (30)-(35)
    at the projected image), and the hybrid potential with its twist gradient. Exported as
    fixtures only (no Rust is generated from it): the library's combination of the
    per-point kernels must reproduce it for every n."""
    rotation = ca.SX.sym("rotation", 3, 3)
    position = ca.SX.sym("position", 3)
    points = ca.SX.sym("points", 3, n)
    intrinsics = ca.SX.sym("intrinsics", 2)
    fov = ca.SX.sym("fov", 4)
    kappa = ca.SX.sym("kappa", 1)
    gains = ca.SX.sym("gains", 2 * n)
    final_rotation = ca.SX.sym("final_rotation", 3, 3)
    final_position = ca.SX.sym("final_position", 3)
    beta = ca.SX.sym("pose_weight", 1)
    eps = ca.SX.sym("eps", 6)

    def project(rot, pos):
        return ca.vertcat(*[_project_point(rot, pos, points[:, i], intrinsics) for i in range(n)])

    def phibar(f, f_final):
        s = ca.vertcat(*[
            _term(f[j], f_final[j], *((fov[0], fov[1]) if j % 2 == 0 else (fov[2], fov[3])), kappa)
            for j in range(2 * n)
        ])
        return ca.dot(s, gains * s) / 2

    features = project(rotation, position)
    final_features = project(final_rotation, final_position)
    rot_eps, pos_eps = _perturbed(rotation, position, eps)
    jacobian = ca.substitute(ca.jacobian(project(rot_eps, pos_eps), eps), eps, ca.SX.zeros(6))

    feat = ca.SX.sym("features", 2 * n)
    image = phibar(feat, final_features)
    image_phi = image / (1 + image)
    image_grad = ca.gradient(image_phi, feat)
    image_phi = ca.substitute(image_phi, feat, features)
    image_grad = ca.substitute(image_grad, feat, features)

    def hybrid(rot, pos):
        total = phibar(project(rot, pos), final_features) + beta * _pose_energy(rot, pos, final_rotation, final_position)
        return total / (1 + total)

    hybrid_phi = hybrid(rotation, position)
    hybrid_grad = ca.substitute(ca.gradient(hybrid(rot_eps, pos_eps), eps), eps, ca.SX.zeros(6))

    inputs = [
        Arg("rotation", rotation, "R_co, 3x3 column-major"),
        Arg("position", position, "p_co in m"),
        Arg("points", points, "feature points p_oi in the object frame, 3 x n column-major (m)"),
        Arg("intrinsics", intrinsics, "[lx, ly] in px"),
        Arg("fov", fov, "field of view [fx_min, fx_max, fy_min, fy_max] in px"),
        Arg("kappa", kappa, "navigation-function shape parameter kappa > 0"),
        Arg("gains", gains, "diagonal of K_s"),
        Arg("final_rotation", final_rotation, "R of g_cd_f, 3x3 column-major"),
        Arg("final_position", final_position, "p of g_cd_f in m"),
        Arg("pose_weight", beta, "beta >= 0"),
    ]
    outputs = [
        Arg("features", features, "f(g), [fx_1, fy_1, ..] in px"),
        Arg("jacobian", jacobian, "J_L(g), 2n x 6 column-major"),
        Arg("final_features", final_features, "f(g_cd_f) in px"),
        Arg("phi", image_phi, "phi(f(g)) of eq. (34) against f(g_cd_f)"),
        Arg("gradient", image_grad, "d phi / d f at f(g), eq. (35)"),
        Arg("hybrid_phi", hybrid_phi, "phi' at g"),
        Arg("hybrid_gradient", hybrid_grad, "d phi'(g exp(eps^)) / d eps at eps = 0"),
    ]
    doc = (f"CasADi's stacked camera and navigation functions for {n} points (reference fixtures "
           "for the library's combination of the per-point kernels).")
    return Kernel(f"camera_n{n}", doc, inputs, outputs), (lambda rng: sample_stacked(rng, n))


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
    """The pinhole projection, in plain Python on column-major lists."""
    out = []
    for i in range(len(points) // 3):
        q = points[3 * i : 3 * i + 3]
        c = [sum(rotation[r + 3 * k] * q[k] for k in range(3)) + position[r] for r in range(3)]
        out += [intrinsics[0] * c[0] / c[2], intrinsics[1] * c[1] / c[2]]
    return out


def _poses(rng, n):
    """A pose whose n points all lie at depth between 0.5 and 2 m (either sign, as the
    paper's scenarios use negative depth), a final pose on the same side, and a field of
    view 5 to 100 px beyond the outermost feature of either image on each side."""
    depth = rng.choice([-1.0, 1.0]) * rng.uniform(1.0, 1.6)
    final_depth = depth * rng.uniform(0.8, 1.2)
    out = {
        "rotation": _rotation(rng),
        "position": [rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), depth],
        # points within 0.1 m of the origin keep every depth within 0.5 m of p_z.
        "points": [rng.uniform(-0.1, 0.1) for _ in range(3 * n)],
        "intrinsics": [rng.uniform(800, 1200), rng.uniform(800, 1200)],
        "final_rotation": _rotation(rng),
        "final_position": [rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), final_depth],
        "kappa": [rng.uniform(1.0, 3.0)],
        "pose_weight": [rng.uniform(0.0, 2.0)],
    }
    images = _project(out["rotation"], out["position"], out["points"], out["intrinsics"])
    images += _project(out["final_rotation"], out["final_position"], out["points"], out["intrinsics"])
    xs, ys = images[0::2], images[1::2]
    out["fov"] = [min(xs) - rng.uniform(5, 100), max(xs) + rng.uniform(5, 100),
                  min(ys) - rng.uniform(5, 100), max(ys) + rng.uniform(5, 100)]
    return out


def sample(rng):
    """Inputs valid for every per-point kernel: a pose with its point at depth 0.5 to 2 m,
    one image coordinate and its final value strictly inside random bounds, phibar >= 0."""
    point = _poses(rng, 1)
    point["point"] = point.pop("points")
    lo = rng.uniform(-400, 0)
    hi = lo + rng.uniform(100, 800)
    point["bounds"] = [lo, hi]
    point["feature"] = [lo + rng.uniform(0.02, 0.98) * (hi - lo)]
    point["final_feature"] = [lo + rng.uniform(0.02, 0.98) * (hi - lo)]
    point["gain"] = [rng.uniform(0.05, 0.2)]
    point["phibar"] = [rng.uniform(0.0, 2.0)]
    return point


def sample_stacked(rng, n):
    """Inputs of `reference(n)`: `_poses` with random gains."""
    point = _poses(rng, n)
    point["gains"] = [rng.uniform(0.05, 0.2) for _ in range(2 * n)]
    return point
