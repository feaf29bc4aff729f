"""A variant of the visual-servo model with integral action: three more states
z = integral of p_ec dt (the camera's position error, the position of g_ec = g_cd^-1 g_co)
and the stage cost term q_iz |z|^2.

The paper's law is a proportional one in effect: a constant offset of the camera's
velocity that the model does not know (an actuator bias, a drifting platform) leaves a
steady position error at which the commanded correction cancels the offset. Weighting the
integral of the error makes any steady error cost ever more, so the optimum drives it out.

It exists to show (and to test) the path of a model that adds states: the control loop
measures the paper's 14 states and keeps z itself, advancing it by this model's generated
rate with the applied input (pvfc::loop_model::Augmented), so the same solver, law,
simulator and bindings run it by name with no hand-written code
(runtime/tests/integral_action.rs). With q_iz = 0 (the default) z cannot affect the inputs
and the law is the paper's.

The terminal cost is the paper's unchanged: its Theorem 1 argument bounds the cost-to-go
of the 12 error states, and z, which only the stage cost weights, needs no terminal term
for the continuation to be well posed (H_uu is the paper's R).
"""

import casadi as ca

from .model import Component
from . import visual_servo

EXTRA_STATES = [Component("z", 3, "integral of p_ec over time (m s), kept by the control loop")]
EXTRA = [
    Component(
        "q_iz",
        1,
        "weight of |z|^2, the integral of the position error (integral action; 0 is the paper's law)",
        kind="nonnegative",
        default=0.0,
    )
]


def build(options):
    return visual_servo.build(
        options,
        extra_stage_cost=lambda x, _u, p: p["q_iz"] * ca.sumsqr(x["z"]),
        extra_parameters=EXTRA,
        extra_states=EXTRA_STATES,
        extra_rates=lambda x, _u, _p: x["p_ec"],
        name="visual_servo_integral",
        doc="The visual-servo model with integral action: states z with dz/dt = p_ec after the "
        "paper's, and the stage cost term q_iz |z|^2: the example of a model that adds a state "
        "and still runs in the control loop without glue.",
    )
