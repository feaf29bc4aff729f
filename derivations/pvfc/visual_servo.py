"""The receding-horizon problem of SPEC section 3: the visual motion error system (9)
with a static target on the 14-dim quaternion state, stage cost (13), terminal cost (14).

State  X = [p_ec (3), q_ec (4, scalar first), p_ee (3), q_ee (4)]
Input  u = [u_c (6) = (v, w); u_e (6) = (v, w)]
Params p = [q_pc, q_rc, q_pe, q_re, r_1 .. r_12, rho]   (17, all runtime values)
"""

import casadi as ca

from .geometry import quat_mul, quat_phi
from .model import Model
from .ocp import ocp_kernels

NX, NU, NP = 14, 12, 17


def pose_error_rates(p, q, u):
    """dp/dt = -u_v + p x u_w and dq/dt = -1/2 [0; u_w] (x) q: the body velocity
    V^b = -Ad_{g^-1} u of eq. (9) with V_wo = 0, on (p, q)."""
    u_v, u_w = u[0:3], u[3:6]
    dp = -u_v + ca.cross(p, u_w)
    dq = -0.5 * quat_mul(ca.vertcat(0, u_w), q)
    return dp, dq


def build(_options):
    x = ca.SX.sym("x", NX)
    u = ca.SX.sym("u", NU)
    p = ca.SX.sym("p", NP)
    p_ec, q_ec, p_ee, q_ee = x[0:3], x[3:7], x[7:10], x[10:14]
    q_pc, q_rc, q_pe, q_re = p[0], p[1], p[2], p[3]
    r = p[4:16]
    rho = p[16]

    dp_c, dq_c = pose_error_rates(p_ec, q_ec, u[0:6])
    dp_e, dq_e = pose_error_rates(p_ee, q_ee, u[6:12])
    f = ca.vertcat(dp_c, dq_c, dp_e, dq_e)

    stage_cost = (
        q_pc * ca.sumsqr(p_ec)
        + q_rc * quat_phi(q_ec)
        + q_pe * ca.sumsqr(p_ee)
        + q_re * quat_phi(q_ee)
        + ca.dot(r, u * u)
    )
    terminal_cost = rho * (
        ca.sumsqr(p_ec) / 2 + quat_phi(q_ec) + ca.sumsqr(p_ee) / 2 + quat_phi(q_ee)
    )
    kernels = ocp_kernels(
        x, u, p, f, stage_cost, terminal_cost,
        x_doc="state [p_ec, q_ec, p_ee, q_ee] (positions in m, quaternions scalar first)",
        u_doc="input [u_c; u_e], each (v, w) in m/s and rad/s",
        p_doc="parameters [q_pc, q_rc, q_pe, q_re, r_1..r_12, rho]",
    )
    return Model(
        name="visual_servo",
        kind="ocp",
        doc="Visual motion error system (9) with the stage cost (13) and terminal cost (14) "
        "of Murao et al. (2013), on the quaternion state of SPEC section 3.",
        constants={"NX": NX, "NU": NU, "NP": NP},
        kernels=kernels,
        sampler=sample,
    )


def sample(rng):
    """Random states with non-unit quaternions (the kernels are exact for any q != 0),
    inputs and costates of unit scale, and positive weights."""

    def quat():
        q = [rng.gauss(0, 1) for _ in range(4)]
        norm = sum(c * c for c in q) ** 0.5
        scale = rng.uniform(0.7, 1.3) / norm
        return [c * scale for c in q]

    x = [rng.gauss(0, 0.3) for _ in range(3)] + quat() + [rng.gauss(0, 0.3) for _ in range(3)] + quat()
    return {
        "x": x,
        "u": [rng.gauss(0, 1) for _ in range(NU)],
        "lmd": [rng.gauss(0, 1) for _ in range(NX)],
        "p": [rng.uniform(0.01, 2.0) for _ in range(NP)],
    }
