"""A scenario chooses the model its receding-horizon law runs (`controller.model`), from
Python as from a file: the depth model's extra weight is a key of `[weights]` beside it."""

from __future__ import annotations

import math
import re

import numpy as np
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


def test_a_model_change_needs_its_weights() -> None:
    sc = pvfc.load_scenario(PAPER)
    with pytest.raises(pvfc.ScenarioError) as e:
        sc.controller.model = "visual_servo_depth"
    assert e.value.key == "weights.q_dz" and "controller.model = visual_servo_depth" in str(e.value)
    with pytest.raises(pvfc.ScenarioError) as e:
        sc.controller.model = "lq"
    assert e.value.key == "controller.model"
    assert sc.controller.model == "visual_servo", "a refused change leaves the scenario as it was"


# The paper's simulation start (README): g_ec 0.66 m and a quarter turn away, and 25 cm of
# depth more, so that the depth weight has an error to act on; an exact estimate.
C = math.sqrt(0.5)
X0 = [0.51, -0.42, 0.25, C, 0.0, 0.0, -C, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
DT = 0.002
SETTINGS = {"horizon": 0.04}


def closed_loop(ctl: pvfc.Controller, steps: int = 400) -> tuple[np.ndarray, np.ndarray]:
    """The controller in a loop that integrates the models' state equation (the models share
    it: only their costs differ) by `X <- X + dt f(X, u)`: the states it saw and the inputs
    it gave."""
    x = np.array(X0)
    xs, us = [], []
    for k in range(steps):
        u = ctl.update(k * DT, x)
        xs.append(x.copy())
        us.append(u)
        x = x + DT * _f(x, u)
    return np.array(xs), np.array(us)


def _f(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The visual motion error system (9) of the packed state, written out here from its
    equations (docs/notes/model.md) rather than taken from the kernels: for each block's
    body velocity (v, w), p' = -v + p x w and q' = -1/2 [0; w] * q (quaternion product,
    scalar first)."""
    dx = np.zeros(14)
    for b, (p0, q0, u0) in enumerate([(0, 3, 0), (7, 10, 6)]):
        p, q = x[p0 : p0 + 3], x[q0 : q0 + 4]
        v, w = u[u0 : u0 + 3], u[u0 + 3 : u0 + 6]
        dx[p0 : p0 + 3] = -v + np.cross(p, w)
        s, vec = q[0], q[1:]
        dx[q0] = 0.5 * np.dot(w, vec)
        dx[q0 + 1 : q0 + 4] = -0.5 * (s * w + np.cross(w, vec))
    return dx


def test_a_controller_on_the_depth_model_from_its_name_and_weights() -> None:
    paper = pvfc.load_scenario(PAPER).weights.to_dict()
    off = pvfc.Controller({**paper, "q_dz": 0.0}, SETTINGS, DT, model="visual_servo_depth")
    on = pvfc.Controller({**paper, "q_dz": 100.0}, SETTINGS, DT, model="visual_servo_depth")
    base = pvfc.Controller(paper, SETTINGS, DT)
    assert (off.model, base.model) == ("visual_servo_depth", "visual_servo")
    assert on.weights["q_dz"] == 100.0 and "q_dz" not in base.weights
    assert "model=visual_servo_depth" in repr(on)
    xs_base, us_base = closed_loop(base)
    xs_off, us_off = closed_loop(off)
    xs_on, us_on = closed_loop(on)
    # With the weight off the depth model's cost is the paper's: the same inputs.
    np.testing.assert_allclose(us_off, us_base, rtol=0, atol=1e-12 * np.abs(us_base).max())
    # With it on, the depth error (p_ec's z) is driven down faster.
    assert abs(xs_on[-1, 2]) < 0.9 * abs(xs_off[-1, 2])
    assert np.abs(xs_on[:, 2]).sum() < np.abs(xs_off[:, 2]).sum()
    # Either loop closes the error: a working controller, not a quiet one.
    assert np.linalg.norm(xs_on[-1, :3]) < 0.6 * np.linalg.norm(xs_on[0, :3])
    # Setting the weight back to zero by name keeps the others and gives the paper's
    # inputs again, from the same iterate as a copy that keeps it on.
    kept = on.copy()
    assert kept.model == "visual_servo_depth"
    on.weights = {"q_dz": 0.0}
    assert on.weights == {**paper, "q_dz": 0.0}
    assert kept.weights["q_dz"] == 100.0, "a copy is independent"


def test_a_scenarios_controller_runs_its_model() -> None:
    """The controller of a scenario that chooses the depth model is that model's, with the
    scenario's weights: its inputs on the same states equal those of the controller built by
    name (and differ from the paper model's, whose cost lacks the depth term)."""
    sc = depth(100.0)
    ctl = pvfc.Controller.from_scenario(sc)
    assert ctl.model == "visual_servo_depth" and ctl.weights["q_dz"] == 100.0
    settings = sc.rhc.to_dict()
    by_name = pvfc.Controller(sc.weights.to_dict(), settings, DT, model="visual_servo_depth")
    paper = pvfc.Controller(pvfc.load_scenario(PAPER).weights.to_dict(), settings, DT)
    xs, us = closed_loop(by_name, 50)
    got = np.array([ctl.update(k * DT, x) for k, x in enumerate(xs)])
    np.testing.assert_array_equal(got, us)
    other = np.array([paper.update(k * DT, x) for k, x in enumerate(xs)])
    assert np.abs(other - us).max() > 1e-6 * np.abs(us).max()


@pytest.mark.parametrize(
    "model, weights, error, message",
    [
        ("lq", {}, ValueError, rf"^model = \"lq\": no such model; the models of the loop's state are {re.escape(', '.join(pvfc.MODELS))} \(pvfc.MODELS\)$"),
        (3, {}, TypeError, r"^model: expected a model's name \(a str\), got int$"),
        ("visual_servo_depth", {}, ValueError, r"^weights.q_dz: missing$"),
        ("visual_servo_depth", {"q_dz": -1.0}, ValueError, r"q_dz"),
        ("visual_servo", {"q_dz": 1.0}, ValueError, r"^weights.q_dz: unknown field `q_dz`, expected one of `q_pc`, `q_rc`, `q_pe`, `q_re`, `r`, `rho`$"),
    ],
    ids=["unknown", "not-a-str", "missing-weight", "negative-weight", "weight-of-another-model"],
)
def test_bad_models_and_their_weights_are_refused_by_name(model, weights, error, message) -> None:
    paper = pvfc.load_scenario(PAPER).weights.to_dict()
    with pytest.raises(error, match=message):
        pvfc.Controller({**paper, **weights}, SETTINGS, DT, model=model)


def test_the_models_list() -> None:
    # The shipped models in their order, the paper's first, each once; a model added to
    # the derivations joins without an edit here.
    shipped = ["visual_servo", "visual_servo_depth", "visual_servo_integral"]
    assert pvfc.MODELS[0] == "visual_servo" and len(set(pvfc.MODELS)) == len(pvfc.MODELS)
    assert [m for m in pvfc.MODELS if m in shipped] == shipped


def test_the_integral_model_runs_by_name_on_the_measured_state() -> None:
    """The integral-action model appends the states z = int p_ec dt to the paper's; its
    controller keeps them itself, so it takes the same 14 values. Its weight q_iz has a
    default (0), at which its inputs are the paper's; with it on they differ, and a reset
    starts the integral again (the inputs after it are a new controller's)."""
    paper = pvfc.load_scenario(PAPER).weights.to_dict()
    base = pvfc.Controller(paper, SETTINGS, DT)
    off = pvfc.Controller(paper, SETTINGS, DT, model="visual_servo_integral")
    on = pvfc.Controller({**paper, "q_iz": 1500.0}, SETTINGS, DT, model="visual_servo_integral")
    assert off.model == "visual_servo_integral" and off.weights["q_iz"] == 0.0
    _, us_base = closed_loop(base)
    _, us_off = closed_loop(off)
    _, us_on = closed_loop(on)
    np.testing.assert_allclose(us_off, us_base, rtol=0, atol=1e-12)
    assert np.abs(us_on - us_base).max() > 1e-4
    # The integral it kept is the Euler sum of the position errors it was given (dz/dt =
    # p_ec), up to the last update; the paper's model keeps none.
    kept = pvfc.Controller({**paper, "q_iz": 1500.0}, SETTINGS, DT, model="visual_servo_integral")
    xs, _ = closed_loop(kept, 100)
    np.testing.assert_allclose(kept.extra_state, DT * xs[:-1, :3].sum(axis=0), rtol=0, atol=1e-12)
    assert base.extra_state.shape == (0,)
    on.reset()
    assert (on.extra_state == 0).all()
    fresh = pvfc.Controller({**paper, "q_iz": 1500.0}, SETTINGS, DT, model="visual_servo_integral")
    np.testing.assert_array_equal(closed_loop(on, 50)[1], closed_loop(fresh, 50)[1])
    # Set, and refused: another length or a value that is not finite changes nothing.
    on.extra_state = [0.01, -0.02, 0.0]
    np.testing.assert_array_equal(on.extra_state, [0.01, -0.02, 0.0])
    with pytest.raises(ValueError, match=r"^extra_state: expected the 3 real values"):
        on.extra_state = [1.0, 2.0]
    with pytest.raises(pvfc.SolverError, match=r"extra_state\[1\]"):
        on.extra_state = [0.0, math.nan, 0.0]
    np.testing.assert_array_equal(on.extra_state, [0.01, -0.02, 0.0])


def test_extra_state_takes_any_real_array_of_its_shape_and_a_copy_of_it_is_kept() -> None:
    """A strided view (every other value of a longer array), a Fortran-ordered or a
    big-endian array is as good as a list; the controller keeps its own copy, so a change
    to the array given, or to the one returned, changes nothing in it."""
    paper = pvfc.load_scenario(PAPER).weights.to_dict()
    ctl = pvfc.Controller({**paper, "q_iz": 1500.0}, SETTINGS, DT, model="visual_servo_integral")
    given = np.array([0.01, 9.0, -0.02, 9.0, 0.03, 9.0])[::2]
    assert not given.flags.c_contiguous
    ctl.extra_state = given
    np.testing.assert_array_equal(ctl.extra_state, [0.01, -0.02, 0.03])
    given[:] = 5.0
    ctl.extra_state[:] = 7.0
    np.testing.assert_array_equal(ctl.extra_state, [0.01, -0.02, 0.03])
    ctl.extra_state = np.array([0.04, 0.05, 0.06], dtype=">f8")
    np.testing.assert_array_equal(ctl.extra_state, [0.04, 0.05, 0.06])
    ctl.extra_state = np.arange(3.0)[::-1]
    np.testing.assert_array_equal(ctl.extra_state, [2.0, 1.0, 0.0])


def _depth_controller(q_dz: float = 5.0) -> pvfc.Controller:
    paper = pvfc.load_scenario(PAPER).weights.to_dict()
    return pvfc.Controller({**paper, "q_dz": q_dz}, SETTINGS, DT, model="visual_servo_depth")


def test_a_name_of_no_model_is_refused_as_one_and_shown_cut() -> None:
    paper = pvfc.load_scenario(PAPER).weights.to_dict()
    models = ", ".join(pvfc.MODELS)
    # A str that is no UTF-8 (a lone surrogate) is still a str: a name of no model.
    with pytest.raises(ValueError, match=r"^model = \".*\": no such model; "):
        pvfc.Controller(paper, SETTINGS, DT, model="\udcff")
    with pytest.raises(ValueError) as e:
        pvfc.Controller(paper, SETTINGS, DT, model="x" * 5000)
    assert str(e.value) == (
        f'model = "{"x" * 64}"... (5000 characters): no such model; the models of the '
        f"loop's state are {models} (pvfc.MODELS)"
    )
    with pytest.raises(ValueError) as e:
        pvfc.Controller(paper, SETTINGS, DT, model="visual_servo\n")
    assert str(e.value).startswith('model = "visual_servo\\n": no such model;')


@pytest.mark.parametrize(
    "change, error, message",
    [
        ({"zz": 1.0}, ValueError, r"^weights.zz: unknown field `zz`"),
        ({"q_dz": 1.0, "zz": 1.0}, ValueError, r"^weights.zz: unknown field"),
        # q_dz's index follows the paper's blocks, which a derivation may extend.
        ({"q_dz": -1.0}, ValueError, r"^weights: C/GMRES parameter `q_dz` \(p\[\d+\]\) = -1: must be finite and >= 0$"),
        ({"q_dz": math.nan}, ValueError, r"`q_dz` \(p\[\d+\]\) = NaN"),
        ({"rho": 0.0}, ValueError, r"`rho` \(p\[16\]\) = 0: must be finite and > 0$"),
        ({"r": [1.0] * 11}, ValueError, r"^weights.r: invalid length 11"),
        ({"q_dz": "1"}, ValueError, r"^weights.q_dz: invalid type"),
        ({"q_dz": None}, ValueError, r"^weights.q_dz = None: a controller's weights cannot be omitted"),
        ({"q_dz": 2.0, "rho": None}, ValueError, r"^weights.rho = None"),
        (None, TypeError, r"^weights: expected a mapping"),
    ],
    ids=["unknown", "unknown-beside-good", "negative", "nan", "zero-rho", "short-r", "str", "none", "none-beside-good", "not-a-mapping"],
)
def test_a_refused_weights_change_on_the_depth_model_changes_nothing(change, error, message) -> None:
    """The weights stay, and the controller answers its next update as a copy made before
    the refused change, bit for bit."""
    ctl = _depth_controller()
    ctl.update(0.0, X0)
    twin = ctl.copy()
    before = ctl.weights
    with pytest.raises(error, match=message):
        ctl.weights = change
    assert ctl.weights == before
    np.testing.assert_array_equal(ctl.update(DT, X0), twin.update(DT, X0))


def test_none_for_a_weight_is_refused_on_the_papers_model_too() -> None:
    paper = pvfc.load_scenario(PAPER).weights.to_dict()
    ctl = pvfc.Controller(paper, SETTINGS, DT)
    with pytest.raises(ValueError, match=r"^weights.rho = None: "):
        ctl.weights = {"rho": None}
    assert ctl.weights == paper


def test_copies_keep_the_model_and_a_pickle_is_refused_with_the_way_out() -> None:
    import copy
    import pickle

    ctl = _depth_controller(7.0)
    ctl.update(0.0, X0)
    for other in (ctl.copy(), copy.copy(ctl), copy.deepcopy(ctl)):
        assert other.model == "visual_servo_depth" and other.weights == ctl.weights
        np.testing.assert_array_equal(other.update(DT, X0), ctl.copy().update(DT, X0))
    with pytest.raises(TypeError, match=r"^pvfc.Controller \(model visual_servo_depth\) cannot be pickled: .*from_scenario"):
        pickle.dumps(ctl)


def test_a_scenario_switched_back_to_the_papers_model_gives_its_controller() -> None:
    sc = depth(3.0)
    assert pvfc.Controller.from_scenario(sc).model == "visual_servo_depth"
    sc.update({"controller.model": "visual_servo", "weights.q_dz": None})
    ctl = pvfc.Controller.from_scenario(sc)
    assert ctl.model == "visual_servo" and "q_dz" not in ctl.weights
