"""A variant of the visual-servo model with one more cost term, q_dz p_ec,z^2: a weight
on the depth of the control error on top of |p_ec|^2, for tasks where the approach along
the optical axis matters more than the lateral error.

It exists to show (and to test) the model-change path end to end: one new parameter
block here becomes a field of `visual_servo_depth::Params`, a name in `PARAMETER_NAMES`
and a term in every kernel after `cargo xtask regen`, and the same solver and control
loop run it with no hand-written code (runtime/tests/model_change.rs).
"""

from .model import Component
from . import visual_servo

EXTRA = [Component("q_dz", 1, "weight of p_ec,z^2, the depth of the control error (added to q_pc |p_ec|^2)", kind="nonnegative")]


def build(options):
    return visual_servo.build(
        options,
        extra_stage_cost=lambda x, _u, p: p["q_dz"] * x["p_ec"][2] ** 2,
        extra_parameters=EXTRA,
        name="visual_servo_depth",
        doc="The visual-servo model with an extra depth weight q_dz p_ec,z^2 in the stage cost: "
        "the example of a model change that flows through regeneration without glue.",
    )
