"""Unit tests of the mistakes a model change makes: each is one line naming the derivation's
file and line, the bad name or value and the reason.

    .venv/bin/python -m unittest discover -s derivations -p 'test_*.py'
"""

import os
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from pvfc import lq, visual_servo  # noqa: E402
from pvfc.model import Component, DerivationError, vector  # noqa: E402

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
            str(caught.exception), rf"^{HERE}:\d+: p has no block 'q_dzz'; its blocks are q1, q2, r, s1, s2$"
        )
        self.assertIs(blocks.get("q_dzz"), None)  # lookups that ask whether a block exists still can


if __name__ == "__main__":
    unittest.main()
