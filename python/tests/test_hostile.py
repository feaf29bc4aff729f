"""Hostile arguments to the package, drawn at random (Hypothesis, derandomised so that CI
runs the same cases every time): whatever is passed, a call either succeeds or raises one of
the package's documented errors (`ValueError`, which `pvfc.ScenarioError` is, `TypeError`,
`KeyError` for a missing scenario key, `pvfc.SolverError`) with a one-line message; never
an internal error, a Rust panic or a crash. A refused call leaves the controller as it was:
a twin that never saw it answers a good state with the same input, bit for bit.

`PVFC_HOSTILE_EXAMPLES` runs a longer hunt (the default is 120 cases per test)."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import pvfc  # noqa: E402
from conftest import PAPER  # noqa: E402

C = math.sqrt(0.5)
X0 = [0.51, -0.42, 0.0, C, 0.0, 0.0, -C, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
DT = 0.002
SETTINGS = {"horizon": 0.04}
EXAMPLES = int(os.environ.get("PVFC_HOSTILE_EXAMPLES", "120"))
RUNS = settings(
    max_examples=EXAMPLES,
    derandomize=True,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
DOCUMENTED = (ValueError, TypeError, KeyError, pvfc.SolverError)

# Numbers that break careless code: signs, zeros, subnormals, the ends of the range, NaN.
numbers = st.sampled_from(
    [0.0, -0.0, 1.0, -1.0, 5e-324, -5e-324, 1e-300, 1e300, -1e300, 1.7976931348623157e308,
     math.inf, -math.inf, math.nan, 2**63, -(2**63), 2**64, 10**400, True, False]
) | st.floats(allow_nan=True, allow_infinity=True) | st.integers(-(2**70), 2**70)
scalars = numbers | st.none() | st.text(max_size=8) | st.binary(max_size=4) | st.complex_numbers()
def filled(shape, dtype, fill):
    with np.errstate(invalid="ignore", over="ignore"):  # NaN and 1e300 into integer dtypes
        return np.full(shape, fill).astype(dtype, casting="unsafe")


arrays = st.builds(
    filled,
    st.sampled_from([(), (0,), (1,), (13,), (14,), (15,), (2, 14), (14, 1), (4, 4), (3, 4), (4, 4, 1)]),
    st.sampled_from(["f8", "f4", "i8", "u1", "?", "c16", "O", "U3"]),
    st.sampled_from([0.0, 1.0, -1.0, math.nan, math.inf, 1e300]),
)
# Keys as a caller might mistype them, and keys that would break a message if echoed raw.
keys = st.sampled_from(["q_pc", "rho", "r", "n", "\n", "\x1b[31m", "", "a.b", "[0]"]) | st.text(max_size=6)
junk = st.recursive(
    scalars | arrays,
    lambda inner: st.lists(inner, max_size=15) | st.dictionaries(keys, inner, max_size=4),
    max_leaves=20,
)


def assert_documented(call) -> BaseException | None:
    """Runs `call`; returns the documented error it raised (None on success), failing the
    test on any other exception or on a message of more than one line."""
    try:
        call()
    except DOCUMENTED as e:
        text = str(e)
        assert "\n" not in text, f"{type(e).__name__} of more than one line: {text!r}"
        assert "internal error" not in text, text
        return e
    return None


@pytest.fixture(scope="module")
def weights() -> dict:
    return pvfc.load_scenario(PAPER).weights.to_dict()


def mutated(base: dict, key: str, value):
    changed = dict(base)
    changed[key] = value
    return changed


@RUNS
@given(data=st.data())
def test_construction_from_hostile_arguments(weights, data) -> None:
    which = data.draw(st.sampled_from(["weights", "weight", "settings", "setting", "dt"]))
    w, s, dt = weights, SETTINGS, DT
    if which == "weights":
        w = data.draw(junk)
    elif which == "weight":
        w = mutated(weights, data.draw(st.sampled_from(sorted(weights) + ["bogus"])), data.draw(junk))
    elif which == "settings":
        s = data.draw(junk)
    elif which == "setting":
        key = data.draw(st.sampled_from(["horizon", "n", "kmax", "alpha", "h", "zeta", "shooting",
                                         "products", "gmres_rtol", "init_kmax", "start", "bogus"]))
        s = mutated(SETTINGS, key, data.draw(junk))
    else:
        dt = data.draw(junk)
    made = []
    assert_documented(lambda: made.append(pvfc.Controller(w, s, dt)))
    if made:
        # Whatever was accepted gives a controller that answers or refuses in words.
        assert_documented(lambda: made[0].update(0.0, X0))


@RUNS
@given(data=st.data())
def test_a_running_controller_under_hostile_calls(weights, data) -> None:
    ctl = pvfc.Controller(weights, SETTINGS, DT)
    twin = pvfc.Controller(weights, SETTINGS, DT)
    ctl.update(0.0, X0)
    twin.update(0.0, X0)
    call = data.draw(st.sampled_from(["update", "component", "weights", "weight", "horizon_at"]))
    value = data.draw(junk)
    if call == "update":
        e = assert_documented(lambda: ctl.update(value, X0 if data.draw(st.booleans()) else value))
    elif call == "component":
        state = list(X0)
        state[data.draw(st.integers(0, 13))] = value
        e = assert_documented(lambda: ctl.update(DT, state))
    elif call == "weights":
        e = assert_documented(lambda: setattr(ctl, "weights", value))
    elif call == "weight":
        key = data.draw(st.sampled_from(sorted(weights)))
        e = assert_documented(lambda: setattr(ctl, "weights", {key: value}))
    else:
        e = assert_documented(lambda: ctl.horizon_at(value))
    if e is None:
        return
    if isinstance(e, pvfc.SolverError) and not ctl.initialized:
        # A failed solve: the documented way on is a reset.
        ctl.reset()
        assert_documented(lambda: ctl.update(0.0, X0))
        return
    # Refused: the controller is the twin that never saw the call.
    np.testing.assert_array_equal(ctl.update(DT, X0), twin.update(DT, X0))


@RUNS
@given(g_ec=junk, g_ee=junk)
def test_pack_state_of_hostile_transforms(g_ec, g_ee) -> None:
    out = []
    assert_documented(lambda: out.append(pvfc.pack_state(g_ec, g_ee)))
    if out:
        x = np.asarray(out[0])
        assert x.shape == (14,) and np.isfinite(x).all()


@RUNS
@given(data=st.data())
def test_scenario_values_from_hostile_python(data) -> None:
    sc = pvfc.load_scenario(PAPER)
    table = data.draw(st.sampled_from(["weights", "rhc", "time", "camera", "planner", "sensor",
                                       "initial", "target", "controller", "bogus"]))
    value = data.draw(junk)
    how = data.draw(st.sampled_from(["table", "key"]))
    if how == "table":
        assert_documented(lambda: sc.__setitem__(table, value))
    else:
        key = data.draw(keys | st.sampled_from(["dt", "fov", "points", "k_cd"]))
        assert_documented(lambda: sc.update({table: {key: value}}))
    # Whatever the scenario now holds is a valid scenario or was refused as a whole.
    assert_documented(lambda: pvfc.Controller.from_scenario(sc))
