"""The receding-horizon problem: the visual motion error system (9) of the paper with a
static target, on a 14-dim state whose rotations are quaternions, with the stage cost (13)
and the terminal cost (14). docs/notes/model.md explains the model.

State  X = [p_ec (3), q_ec (4, scalar first), p_ee (3), q_ee (4)]
Input  u = [u_c (6) = (v, w); u_e (6) = (v, w)]
Params p = [q_pc, q_rc, q_pe, q_re, r (12), rho]   (all runtime values)

The blocks below are the single source of these layouts: the generator turns them into
the names, the parameter struct (`visual_servo::Params`, the scenario files' `[weights]`
table) and the state check, so a block added here reaches every user without glue.
"""

import casadi as ca

from .geometry import quat_mul, quat_phi
from .model import Arg, Component, Kernel, Model, vector
from .ocp import layout_doc, ocp_kernels, sample_point

STATES = [
    Component("p_ec", 3, "position of the control error g_ec = g_cd^-1 g_co (m)"),
    Component("q_ec", 4, "rotation of g_ec, unit quaternion scalar first", kind="unit_quaternion"),
    Component("p_ee", 3, "position of the estimation error g_ee = gbar^-1 g_co (m)"),
    Component("q_ee", 4, "rotation of g_ee, unit quaternion scalar first", kind="unit_quaternion"),
]
INPUTS = [
    Component("u_c", 6, "control input of the g_ec block, (v, w) in m/s and rad/s"),
    Component("u_e", 6, "observer input of the g_ee block, (v, w) in m/s and rad/s"),
]
PARAMETERS = [
    Component("q_pc", 1, "weight of |p_ec|^2 in the stage cost (13)", kind="nonnegative"),
    Component("q_rc", 1, "weight of phi(R_ec) in the stage cost (13)", kind="nonnegative"),
    Component("q_pe", 1, "weight of |p_ee|^2 in the stage cost (13)", kind="nonnegative"),
    Component("q_re", 1, "weight of phi(R_ee) in the stage cost (13)", kind="nonnegative"),
    Component("r", 12, "diagonal of the input weight R, ordered as u = [u_c; u_e]", kind="positive"),
    Component("rho", 1, "weight of the terminal cost (14), rho V(x)", kind="positive"),
]


def pose_error_rates(p, q, u):
    """dp/dt = -u_v + p x u_w and dq/dt = -1/2 [0; u_w] (x) q: the body velocity
    V^b = -Ad_{g^-1} u of eq. (9) with V_wo = 0, on (p, q)."""
    u_v, u_w = u[0:3], u[3:6]
    dp = -u_v + ca.cross(p, u_w)
    dq = -0.5 * quat_mul(ca.vertcat(0, u_w), q)
    return dp, dq


def error_vector(p, q):
    """e(g) = [p; sk(R)^vee] with sk(R)^vee = 2 w q_v / |q|^2 for the rotation of any q != 0."""
    return ca.vertcat(p, 2 * q[0] * q[1:4] / ca.sumsqr(q))


def build(
    _options,
    extra_stage_cost=None,
    extra_parameters=(),
    extra_states=(),
    extra_rates=None,
    name="visual_servo",
    doc=None,
):
    """The model; `extra_stage_cost(x_blocks, u_blocks, p_blocks)` and `extra_parameters`
    let a variant add a cost term without copying this file (see visual_servo_depth.py).

    `extra_states` are state blocks after the paper's four, with the rates
    `extra_rates(x_blocks, u_blocks, p_blocks)` (one vector of their total size): states
    the control loop does not measure but keeps itself by integrating this generated
    rate, so a model that only appends states runs in the loop with no code
    (visual_servo_integral.py). Blocks before the paper's, or other inputs, would change
    what the loop measures and applies."""
    states = STATES + list(extra_states)
    params = PARAMETERS + list(extra_parameters)
    x, xb = vector("x", states)
    u, ub = vector("u", INPUTS)
    p, pb = vector("p", params)

    dp_c, dq_c = pose_error_rates(xb["p_ec"], xb["q_ec"], ub["u_c"])
    dp_e, dq_e = pose_error_rates(xb["p_ee"], xb["q_ee"], ub["u_e"])
    f = ca.vertcat(dp_c, dq_c, dp_e, dq_e)
    if extra_states:
        f = ca.vertcat(f, extra_rates(xb, ub, pb))

    stage_cost = (
        pb["q_pc"] * ca.sumsqr(xb["p_ec"])
        + pb["q_rc"] * quat_phi(xb["q_ec"])
        + pb["q_pe"] * ca.sumsqr(xb["p_ee"])
        + pb["q_re"] * quat_phi(xb["q_ee"])
        + ca.dot(pb["r"], u * u)
    )
    if extra_stage_cost is not None:
        stage_cost = stage_cost + extra_stage_cost(xb, ub, pb)
    terminal_cost = pb["rho"] * (
        ca.sumsqr(xb["p_ec"]) / 2 + quat_phi(xb["q_ec"]) + ca.sumsqr(xb["p_ee"]) / 2 + quat_phi(xb["q_ee"])
    )
    x_doc = layout_doc("state", states) + " (positions in m, quaternions scalar first)"
    u_doc = layout_doc("input", INPUTS) + ", each (v, w) in m/s and rad/s"
    p_doc = layout_doc("parameters", params)
    kernels = ocp_kernels(
        x, u, p, f, stage_cost, terminal_cost,
        x_doc=x_doc,
        u_doc=u_doc,
        p_doc=p_doc,
    )
    e = ca.vertcat(error_vector(xb["p_ec"], xb["q_ec"]), error_vector(xb["p_ee"], xb["q_ee"]))
    kernels.append(
        Kernel(
            "error_vector",
            "The error vector x = [e(g_ec); e(g_ee)] of the passive error system, e(g) = [p; sk(R)^vee].",
            [Arg("x", x, x_doc)],
            [Arg("e", e, "[p_ec; r_ec; p_ee; r_ee], r = sk(R)^vee = sin(theta) xi")],
        )
    )
    return Model(
        name=name,
        kind="ocp",
        doc=doc
        or "Visual motion error system (9) with the stage cost (13) and terminal cost (14) "
        "of Murao et al. (2013), on a state whose rotations are unit quaternions.",
        constants={"NX": x.shape[0], "NU": u.shape[0], "NP": p.shape[0]},
        kernels=kernels,
        sampler=lambda rng: sample_point(rng, states, INPUTS, p.shape[0]),
        states=states,
        inputs=INPUTS,
        parameters=params,
    )
