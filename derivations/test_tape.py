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

from pvfc.tape import instructions, number  # noqa: E402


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


if __name__ == "__main__":
    unittest.main()
