"""Unit tests of the mistakes a model change makes: each is one line naming the derivation's
file and line (or the model and kernel), the bad name or value and the reason.

    .venv/bin/python -m unittest discover -s derivations -p 'test_*.py'
"""

import os
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import casadi as ca  # noqa: E402

import export  # noqa: E402
from pvfc import lq, visual_servo  # noqa: E402
from pvfc.model import Component, DerivationError, Model, vector  # noqa: E402
from pvfc.ocp import ocp_kernels  # noqa: E402

HERE = os.path.basename(__file__)


class Blocks(unittest.TestCase):
    def test_a_bad_block_name_names_the_line_the_name_and_the_rule(self):
        with self.assertRaisesRegex(DerivationError, rf"{HERE}:\d+: Component 'Q_dz': the name is not a snake_case identifier"):
            Component("Q_dz", 1, "a weight")
        with self.assertRaisesRegex(DerivationError, r"Component 'q-dz': the name is not a snake_case"):
            Component("q-dz", 1, "a weight")
        with self.assertRaisesRegex(DerivationError, r"Component 'type': the name is a Rust keyword"):
            Component("type", 1, "a weight")
        with self.assertRaisesRegex(DerivationError, r"Component 'q_dz': kind 'nonnegativ', expected one of real, "):
            Component("q_dz", 1, "a weight", kind="nonnegativ")
        with self.assertRaisesRegex(DerivationError, r"Component 'q_dz': size 0, expected an integer >= 1"):
            Component("q_dz", 0, "a weight")
        with self.assertRaisesRegex(DerivationError, r"Component 'rho2': the default 0.0 is outside its kind 'positive'"):
            Component("rho2", 1, "a weight", kind="positive", default=0.0)
        with self.assertRaisesRegex(DerivationError, r"Component 'q': a unit quaternion has size 4, not 3"):
            Component("q", 3, "a rotation", kind="unit_quaternion")
        Component("q_dz", 1, "a weight", kind="nonnegative", default=0.0)  # the README's example

    def test_a_block_named_twice_is_named(self):
        params = visual_servo.PARAMETERS + [Component("r", 1, "a second r")]
        with self.assertRaisesRegex(DerivationError, rf"{HERE}:\d+: p: block 'r' is named twice"):
            vector("p", params)

    def test_a_typo_in_a_block_name_lists_the_blocks(self):
        _, blocks = vector("p", lq.PARAMETERS)
        with self.assertRaises(KeyError) as caught:
            blocks["q_dzz"]
        self.assertIsInstance(caught.exception, DerivationError)
        self.assertRegex(
            str(caught.exception), rf"^(?:.*/)?{HERE}:\d+: p has no block 'q_dzz'; its blocks are q1, q2, r, s1, s2$"
        )
        self.assertIs(blocks.get("q_dzz"), None)  # lookups that ask whether a block exists still can


def tiny_ocp(stage):
    """A one-state model with the stage cost `stage(x, u, p)`."""
    states = [Component("s", 1, "")]
    inputs = [Component("v", 1, "")]
    params = [Component("w", 1, "", kind="nonnegative")]
    x, xb = vector("x", states)
    u, ub = vector("u", inputs)
    p, pb = vector("p", params)
    kernels = ocp_kernels(x, u, p, u, stage(xb["s"], ub["v"], pb["w"]) + u * u, x * x, "x", "u", "p")
    return Model("tiny", "ocp", "", {"NX": 1, "NU": 1, "NP": 1}, kernels, None, states=states, inputs=inputs, parameters=params)


class Export(unittest.TestCase):
    def test_a_non_finite_fixture_names_the_model_the_kernel_and_the_point(self):
        model = tiny_ocp(lambda s, _v, w: w * ca.sqrt(s))
        kernel = next(k for k in model.kernels if k.name == "l")
        point = {"x": [-0.5], "u": [0.1], "p": [1.0]}
        with self.assertRaisesRegex(
            DerivationError, r"^model tiny, kernel l: output l\[0\] is nan at fixture point 3 \(a sqrt or log of a negative"
        ):
            export.fixture_json(kernel.function(), kernel, point, "", "model tiny, ", 3)
        point["x"] = [0.5]
        self.assertIn('"outputs"', export.fixture_json(kernel.function(), kernel, point, ""))

    def test_non_smooth_operations_are_listed(self):
        self.assertEqual(export.non_smooth_operations(tiny_ocp(lambda s, _v, w: w * ca.fabs(s))), ["fabs", "sign"])
        self.assertEqual(export.non_smooth_operations(tiny_ocp(lambda s, _v, w: w * ca.fmax(s, 0))), ["fmax", "le"])
        self.assertEqual(export.non_smooth_operations(tiny_ocp(lambda s, _v, w: w * s * s)), [])
        for module in (visual_servo, lq):
            self.assertEqual(export.non_smooth_operations(module.build({})), [], module.__name__)


if __name__ == "__main__":
    unittest.main()
