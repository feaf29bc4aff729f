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
from pvfc.model import Arg, Component, DerivationError, Kernel, Model, vector  # noqa: E402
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


def tiny_parts(stage=lambda s, _v, w: w * s * s):
    """The blocks and kernels of a one-state model with the stage cost `stage(x, u, p)`."""
    states = [Component("s", 1, "")]
    inputs = [Component("v", 1, "")]
    params = [Component("w", 1, "", kind="nonnegative")]
    x, xb = vector("x", states)
    u, ub = vector("u", inputs)
    p, pb = vector("p", params)
    kernels = ocp_kernels(x, u, p, u, stage(xb["s"], ub["v"], pb["w"]) + u * u, x * x, "x", "u", "p")
    return {"states": states, "inputs": inputs, "parameters": params, "kernels": kernels}


def tiny_ocp(stage=lambda s, _v, w: w * s * s, **changes):
    """A one-state model with the stage cost `stage(x, u, p)`; `changes` replace Model's
    arguments."""
    args = dict(name="tiny", kind="ocp", doc="", constants={"NX": 1, "NU": 1, "NP": 1}, sampler=None)
    args.update(tiny_parts(stage))
    args.update(changes)
    return Model(**args)


def tiny_sampler(rng):
    return {"x": [rng.uniform(0.1, 1.0)], "u": [rng.gauss(0, 1)], "lmd": [rng.gauss(0, 1)], "p": [rng.uniform(0.1, 1.0)]}


class Models(unittest.TestCase):
    """What the generator refuses in an export, refused where the derivation makes the
    model, kernel or argument (before, the generator's error named an export file that was
    never written, and some of these ended in CasADi's or Python's traceback)."""

    def test_a_models_name_kind_and_constants_are_refused_at_its_line(self):
        line = rf"^(?:.*/)?{HERE}:\d+: "
        with self.assertRaisesRegex(DerivationError, line + r"Model 'Tiny': the name is not a snake_case identifier"):
            tiny_ocp(name="Tiny")
        with self.assertRaisesRegex(DerivationError, line + r"model tiny: kind 'OCP', expected one of ocp, camera$"):
            tiny_ocp(kind="OCP")
        with self.assertRaisesRegex(DerivationError, line + r"model tiny: constant 'n_points': the name is not SCREAMING_SNAKE_CASE"):
            tiny_ocp(constants={"NX": 1, "NU": 1, "NP": 1, "n_points": 3})
        with self.assertRaisesRegex(DerivationError, r"model tiny: constant '1N': the name is not SCREAMING_SNAKE_CASE"):
            tiny_ocp(constants={"NX": 1, "NU": 1, "NP": 1, "1N": 3})
        with self.assertRaisesRegex(DerivationError, r"model tiny: constant 'KERNELS': the generator emits a constant of that name"):
            tiny_ocp(constants={"NX": 1, "NU": 1, "NP": 1, "KERNELS": 3})
        with self.assertRaisesRegex(DerivationError, r"model tiny: constant HORIZON = -1, expected an integer >= 0$"):
            tiny_ocp(constants={"NX": 1, "NU": 1, "NP": 1, "HORIZON": -1})
        with self.assertRaisesRegex(DerivationError, r"model tiny: constant HORIZON = 2.5, expected an integer >= 0$"):
            tiny_ocp(constants={"NX": 1, "NU": 1, "NP": 1, "HORIZON": 2.5})
        with self.assertRaisesRegex(DerivationError, r"model tiny: option 'n' = 'three', expected an integer$"):
            tiny_ocp(options={"n": "three"})
        tiny_ocp(constants={"NX": 1, "NU": 1, "NP": 1, "N_POINTS2": 0}, options={"n": 3})

    def test_an_ocp_models_sizes_are_its_blocks(self):
        line = rf"^(?:.*/)?{HERE}:\d+: "
        with self.assertRaisesRegex(DerivationError, line + r"model tiny: constant NX = 2, but its states \(s\) have 1 scalar$"):
            tiny_ocp(constants={"NX": 2, "NU": 1, "NP": 1})
        with self.assertRaisesRegex(DerivationError, line + r"model tiny: kind 'ocp' needs the constant NP \(its parameters have 1 scalar\)$"):
            tiny_ocp(constants={"NX": 1, "NU": 1})
        two = [Component("s", 1, ""), Component("s2", 1, "")]
        with self.assertRaisesRegex(
            DerivationError,
            line + r"model tiny: its states \(s, s2\) have 2 scalars, but kernel f's x has 1: every scalar of x, u and p belongs to one block$",
        ):
            tiny_ocp(states=two, constants={"NX": 2, "NU": 1, "NP": 1})

    def test_a_blocks_kind_and_default_must_fit_its_vector(self):
        # The line named is the Component's, where the derivation wrote the block.
        site = rf"^(?:.*/)?{HERE}:\d+: "
        signed = Component("s", 1, "", kind="positive")
        with self.assertRaisesRegex(
            DerivationError, site + r"Component 's': kind 'positive' is for parameter blocks, and it is one of the states of model tiny$"
        ):
            tiny_ocp(states=[signed])
        defaulted = Component("s", 1, "", default=1.0)
        with self.assertRaisesRegex(DerivationError, r"Component 's': a default is for parameter blocks, and it is one of the states"):
            tiny_ocp(states=[defaulted])
        rotation = Component("w", 4, "", kind="unit_quaternion")
        with self.assertRaisesRegex(DerivationError, r"Component 'w': kind 'unit_quaternion' is for state blocks, and it is one of the parameters"):
            tiny_ocp(parameters=[rotation])
        twice = [Component("s", 1, ""), Component("s", 1, "")]
        with self.assertRaisesRegex(DerivationError, site + r"Component 's': a second block of that name in the states of model tiny$"):
            tiny_ocp(states=twice, constants={"NX": 2, "NU": 1, "NP": 1})

    def test_kernels_and_their_arguments_are_refused_at_their_line(self):
        line = rf"^(?:.*/)?{HERE}:\d+: "
        x = ca.SX.sym("x", 2)
        with self.assertRaisesRegex(DerivationError, line + r"Arg 'y\"': the name is not a snake_case identifier"):
            Arg('y"', x, "")
        with self.assertRaisesRegex(DerivationError, line + r"Arg 't1': names t<N> are the generator's temporaries$"):
            Arg("t1", x, "")
        with self.assertRaisesRegex(DerivationError, line + r"Arg 'y': shape 0x1, an argument needs at least one element$"):
            Arg("y", ca.SX(0, 1), "")
        ax, ay = Arg("x", x, ""), Arg("y", 2 * x, "")
        with self.assertRaisesRegex(DerivationError, line + r"Kernel 'error-vector': the name is not a snake_case identifier"):
            Kernel("error-vector", "", [ax], [ay])
        with self.assertRaisesRegex(DerivationError, line + r"Kernel 'g': no outputs, a kernel needs at least one$"):
            Kernel("g", "", [ax], [])
        with self.assertRaisesRegex(DerivationError, line + r"Kernel 'g': argument 'x' is named twice"):
            Kernel("g", "", [ax], [Arg("x", 2 * x, "")])
        Arg("t", x, "")
        Arg("t1x", x, "")
        parts = tiny_parts()
        with self.assertRaisesRegex(DerivationError, line + r"model tiny: kernel 'f' is there twice"):
            tiny_ocp(kernels=parts["kernels"] + parts["kernels"][:1])
        with self.assertRaisesRegex(DerivationError, line + r"model tiny: no kernels$"):
            tiny_ocp(kernels=[])

    def test_an_ocp_model_without_its_hessian_kernel_is_named(self):
        kernels = [k for k in tiny_parts()["kernels"] if k.name != "hessian"]
        model = tiny_ocp(kernels=kernels, sampler=tiny_sampler)
        with self.assertRaisesRegex(DerivationError, r"^model tiny: kind 'ocp' needs a kernel 'hessian' \(ocp_kernels makes it\)$"):
            export.model_json(model, "derivations/test_model.py")

    def test_the_export_names_its_derivation_file(self):
        # The generator's errors on a fresh export name this file, not the export.
        self.assertEqual(export.derivation_of(lq), "derivations/pvfc/lq.py")
        model = tiny_ocp(sampler=tiny_sampler)
        text = export.model_json(model, "derivations/pvfc/tiny.py")
        self.assertIn('\n  "model": "tiny",\n  "derivation": "derivations/pvfc/tiny.py",\n', text)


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
