"""A scenario chooses the model its receding-horizon law runs (`controller.model`), from
Python as from a file: the depth model's extra weight is a key of `[weights]` beside it."""

from __future__ import annotations

import pytest

import pvfc
from conftest import PAPER


def depth(q_dz: float) -> pvfc.Scenario:
    sc = pvfc.load_scenario(PAPER)
    # A start 25 cm further from the target plane, so the control error has a depth, and
    # the constant target (the planner would leave no error to weigh).
    sc.update(
        {
            "controller.model": "visual_servo_depth",
            "weights.q_dz": q_dz,
            "controller.planner": False,
            "initial.g_co.p": [0.2, 0.2, -1.6],
            "initial.g_bar.p": [0.2, 0.2, -1.6],
        }
    )
    return sc


def test_the_depth_model_runs_from_python_and_its_weight_acts() -> None:
    paper = pvfc.load_scenario(PAPER)
    paper.update(
        {"controller.planner": False, "initial.g_co.p": [0.2, 0.2, -1.6], "initial.g_bar.p": [0.2, 0.2, -1.6]}
    )
    base = pvfc.simulate(paper)
    off, on = pvfc.simulate(depth(0.0)), pvfc.simulate(depth(100.0))
    assert off.summary["cost_final"] == pytest.approx(base.summary["cost_final"], rel=1e-12)
    # The depth of the control error, integrated: smaller with its weight on.
    dt = 0.002
    assert abs(on.x[:, 2]).sum() * dt < 0.9 * abs(off.x[:, 2]).sum() * dt
    assert any("Theorem 1" in w for w in depth(1.0).warnings)


def test_a_model_change_needs_its_weights_and_the_controller_refuses_it() -> None:
    sc = pvfc.load_scenario(PAPER)
    with pytest.raises(pvfc.ScenarioError) as e:
        sc.controller.model = "visual_servo_depth"
    assert e.value.key == "weights.q_dz" and "controller.model = visual_servo_depth" in str(e.value)
    with pytest.raises(pvfc.ScenarioError) as e:
        sc.controller.model = "lq"
    assert e.value.key == "controller.model"
    assert sc.controller.model == "visual_servo", "a refused change leaves the scenario as it was"
    # pvfc.Controller runs the paper's model: a scenario with another is refused, not run on it.
    with pytest.raises(ValueError, match="controller.model = visual_servo_depth"):
        pvfc.Controller.from_scenario(depth(1.0))
