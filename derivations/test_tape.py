"""Unit tests of the export side: exact number text and a deterministic tape.

    .venv/bin/python -m unittest discover -s derivations -p 'test_*.py'
"""

import json
import math
import os
import random
import struct
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import casadi as ca  # noqa: E402

from pvfc import visual_servo  # noqa: E402
from pvfc.model import Arg, Component, Kernel  # noqa: E402
from pvfc.ocp import sample_point  # noqa: E402
from pvfc.tape import evaluate, instructions, number  # noqa: E402


class NumberText(unittest.TestCase):
    def test_finite_values_round_trip_bit_for_bit(self):
        rng = random.Random(1)
        values = [0.0, -0.0, 1.0, 0.1, 5e-324, 1.7976931348623157e308, 2.0**-1022]
        values += [struct.unpack("<d", struct.pack("<Q", rng.getrandbits(64)))[0] for _ in range(20000)]
        for v in values:
            if math.isfinite(v):
                back = json.loads(number(v))
                self.assertEqual(struct.pack("<d", back), struct.pack("<d", v), number(v))

    def test_non_finite_values_are_strings(self):
        self.assertEqual(number(float("inf")), '"inf"')
        self.assertEqual(number(float("-inf")), '"-inf"')
        self.assertEqual(number(float("nan")), '"nan"')


class Tape(unittest.TestCase):
    def test_instruction_records_follow_the_casadi_api(self):
        x = ca.SX.sym("x", 2)
        fn = ca.Function("g", [x], [ca.densify(ca.vertcat(x[0] * x[1], 0, 2.5))])
        tape = instructions(fn)
        ops = [r["op"] for r in tape]
        self.assertEqual(ops.count("OUTPUT"), 3, "densified outputs: one OUTPUT per element")
        self.assertIn("MUL", ops)
        consts = sorted(r["value"] for r in tape if r["op"] == "CONST")
        self.assertEqual(consts, [0.0, 2.5])
        first = tape[0]
        self.assertEqual(first["op"], "INPUT")
        self.assertEqual(len(first["in"]), 2)  # [argument, element]


class Sampler(unittest.TestCase):
    def test_points_follow_the_blocks(self):
        # A state block added to the model is sampled at its size with no other edit, and
        # every quaternion block has a norm in the sampler's range.
        states = visual_servo.STATES + [Component("z_ec", 3, "an added integrator state")]
        point = sample_point(random.Random(3), states, visual_servo.INPUTS, 5)
        self.assertEqual([len(point[k]) for k in ("x", "u", "lmd", "p")], [17, 12, 17, 5])
        for at in (3, 10):
            norm = math.sqrt(sum(v * v for v in point["x"][at : at + 4]))
            self.assertTrue(0.7 <= norm <= 1.3, norm)
        self.assertTrue(all(0.01 <= v <= 2.0 for v in point["p"]))

    def test_a_wrong_length_names_the_kernel_and_the_argument(self):
        x = ca.SX.sym("x", 3)
        kernel = Kernel("g", "", [Arg("x", x, "")], [Arg("y", x * 2, "")])
        fn = kernel.function()
        with self.assertRaisesRegex(ValueError, r"kernel g: argument 'x' has 3 values \(3x1\), the sampler gave 2"):
            evaluate(fn, kernel, {"x": [1.0, 2.0]})
        with self.assertRaisesRegex(ValueError, "kernel g: the sampler gave no value for argument 'x'"):
            evaluate(fn, kernel, {})


if __name__ == "__main__":
    unittest.main()
