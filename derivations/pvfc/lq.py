"""A linear-quadratic test problem (double integrator) exported through the same
pipeline, so that the solver can be checked against an exact discrete Riccati solution.

x1' = x2, x2' = u;  l = (q1 x1^2 + q2 x2^2 + r u^2) / 2;  F = (s1 x1^2 + s2 x2^2) / 2.
"""

import casadi as ca

from .model import Component, Model, vector
from .ocp import ocp_kernels

STATES = [Component("position", 1, "position x1"), Component("velocity", 1, "velocity x2")]
INPUTS = [Component("acceleration", 1, "input u = x2'")]
PARAMETERS = [
    Component("q1", 1, "weight of x1^2 / 2 in the stage cost", kind="nonnegative"),
    Component("q2", 1, "weight of x2^2 / 2 in the stage cost", kind="nonnegative"),
    Component("r", 1, "weight of u^2 / 2 in the stage cost", kind="positive"),
    Component("s1", 1, "weight of x1^2 / 2 in the terminal cost", kind="nonnegative"),
    Component("s2", 1, "weight of x2^2 / 2 in the terminal cost", kind="nonnegative"),
]


def build(_options):
    x, _ = vector("x", STATES)
    u, _ = vector("u", INPUTS)
    p, pb = vector("p", PARAMETERS)
    f = ca.vertcat(x[1], u[0])
    stage_cost = (pb["q1"] * x[0] ** 2 + pb["q2"] * x[1] ** 2 + pb["r"] * u[0] ** 2) / 2
    terminal_cost = (pb["s1"] * x[0] ** 2 + pb["s2"] * x[1] ** 2) / 2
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
        states=STATES,
        inputs=INPUTS,
        parameters=PARAMETERS,
    )
