"""A linear-quadratic test problem (double integrator) exported through the same
pipeline, so that the solver can be checked against an exact discrete Riccati solution.

x1' = x2, x2' = u;  l = (p0 x1^2 + p1 x2^2 + p2 u^2) / 2;  F = (p3 x1^2 + p4 x2^2) / 2.
"""

import casadi as ca

from .model import Model
from .ocp import ocp_kernels


def build(_options):
    x = ca.SX.sym("x", 2)
    u = ca.SX.sym("u", 1)
    p = ca.SX.sym("p", 5)
    f = ca.vertcat(x[1], u[0])
    stage_cost = (p[0] * x[0] ** 2 + p[1] * x[1] ** 2 + p[2] * u[0] ** 2) / 2
    terminal_cost = (p[3] * x[0] ** 2 + p[4] * x[1] ** 2) / 2
    kernels = ocp_kernels(
        x, u, p, f, stage_cost, terminal_cost,
        x_doc="state [position, velocity]",
        u_doc="input [acceleration]",
        p_doc="weights [q1, q2, r, s1, s2]",
    )
    return Model(
        name="lq",
        kind="ocp",
        doc="Double integrator with quadratic cost: the linear-quadratic reference problem.",
        constants={"NX": 2, "NU": 1, "NP": 5},
        kernels=kernels,
        sampler=lambda rng: {
            "x": [rng.gauss(0, 1) for _ in range(2)],
            "u": [rng.gauss(0, 1)],
            "lmd": [rng.gauss(0, 1) for _ in range(2)],
            "p": [rng.uniform(0.1, 2.0) for _ in range(5)],
        },
    )
