"""The controller object against the Rust solver, its status, reset and errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

import pvfc
from conftest import PAPER

C = math.sqrt(0.5)
# The paper's simulation start (README): g_ec 0.66 m and a quarter turn away, exact estimate.
X0 = [0.51, -0.42, 0.0, C, 0.0, 0.0, -C, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]


@pytest.fixture(scope="module")
def paper() -> pvfc.Scenario:
    return pvfc.load_scenario(PAPER)


@pytest.fixture(scope="module")
def weights(paper) -> dict:
    return paper.weights.to_dict()


def test_model_layout() -> None:
    assert (pvfc.NX, pvfc.NU) == (14, 12)
    assert len(pvfc.STATE_NAMES) == 14 and len(pvfc.INPUT_NAMES) == 12
    assert len(pvfc.PARAMETER_NAMES) == pvfc.NP


@pytest.mark.parametrize(
    "settings",
    [
        {"horizon": 0.04},
        {"horizon": 1.0, "shooting": "multiple", "n": 5},
        {"horizon": 0.4, "alpha": 0.0},
        {"horizon": 0.4, "products": "exact"},
        {"horizon": 0.04, "gmres_rtol": 1e-10},
    ],
    ids=["paper", "multiple-shooting", "fixed-horizon", "exact-products", "gmres-rtol"],
)
def test_inputs_equal_the_rust_solver_on_the_same_states(weights, settings) -> None:
    """A Rust-only loop (the README's example) records the states it fed the solver and the
    inputs it got; the Python object, fed the same states, returns the same inputs bit for
    bit."""
    dt = 0.002
    ts, xs, us = pvfc._native._reference_loop(weights, settings, dt, X0, 300)
    ctl = pvfc.Controller(weights, settings, dt)
    got = np.array([ctl.update(t, x) for t, x in zip(ts, xs)])
    assert got.shape == (300, 12) and got.dtype == np.float64
    np.testing.assert_array_equal(got, us)
    # The loop closes the error, so the comparison is of a working controller.
    assert np.linalg.norm(xs[-1, :3]) < 0.6 * np.linalg.norm(xs[0, :3])


@pytest.mark.parametrize("shooting", ["single", "multiple"])
def test_exact_products_reach_the_solver(weights, shooting) -> None:
    """`products = "exact"` is taken, not ignored: on the states of a forward-difference
    loop the exact controller's inputs differ from the forward-difference ones by the
    differences' own error (step h = 1e-6; 7.7e-7 of the inputs' size at the first update,
    where the horizon grows fastest, 2e-9 after 0.4 s), far above rounding and far below
    a wrong product, and the settings report the mode."""
    dt = 0.002
    base = {"horizon": 0.4, "shooting": shooting}
    ts, xs, us = pvfc._native._reference_loop(weights, base, dt, X0, 200)
    ctl = pvfc.Controller(weights, {**base, "products": "exact"}, dt)
    assert ctl.settings["products"] == "exact"
    assert pvfc.Controller(weights, base, dt).settings["products"] == "forward-difference"
    got = np.array([ctl.update(t, x) for t, x in zip(ts, xs)])
    scale = np.abs(us).max()
    assert np.abs(got - us).max() <= 2e-6 * scale
    assert np.abs(got - us).max() > 1e-8 * scale


def test_from_scenario_is_the_scenarios_controller(paper, weights) -> None:
    a = pvfc.Controller.from_scenario(paper)
    b = pvfc.Controller(weights, paper.rhc.to_dict(), paper.time.dt)
    assert a.settings == b.settings == paper.rhc.to_dict()
    assert a.weights == weights and a.dt == 0.002
    for k in range(50):
        np.testing.assert_array_equal(a.update(k * 0.002, X0), b.update(k * 0.002, X0))


def test_status_reset_and_solution(weights) -> None:
    ctl = pvfc.Controller(weights, {"horizon": 0.04}, 0.002)
    assert ctl.status is None and ctl.start_report is None and not ctl.initialized
    np.testing.assert_array_equal(ctl.u0, np.zeros(12))
    u_first = ctl.update(0.0, np.array(X0))
    s = ctl.status
    assert s is not None and s.t == 0.0 and s.optimality < 1e-6 and s.gmres_iterations >= 0
    r = ctl.start_report
    assert r["method"] == "minimize" and r["is_minimum"] and r["residual"] <= 1e-10
    assert ctl.solution.shape == (10, 12)
    np.testing.assert_array_equal(ctl.solution[0], u_first)
    np.testing.assert_array_equal(ctl.u0, u_first)
    ctl.update(0.002, X0)
    assert ctl.status.t == 0.002 and ctl.status.horizon == pytest.approx(ctl.horizon_at(0.002))
    ctl.reset()
    assert ctl.status is None and not ctl.initialized
    np.testing.assert_array_equal(ctl.update(0.0, X0), u_first)
    # A copy continues independently.
    twin = ctl.copy()
    np.testing.assert_array_equal(twin.update(0.002, X0), ctl.update(0.002, X0))


def test_bad_states_and_times(weights) -> None:
    ctl = pvfc.Controller(weights, {"horizon": 0.04}, 0.002)
    with pytest.raises(ValueError, match=r"^state: expected the 14 real values .*, got shape \(12,\)$"):
        ctl.update(0.0, np.zeros(12))
    zero_q = list(X0)
    zero_q[3:7] = [0.0, 0.0, 0.0, 0.0]
    with pytest.raises(pvfc.SolverError) as e:
        ctl.update(0.0, zero_q)
    assert e.value.kind == "InvalidState" and "quaternion" in str(e.value)
    nan = list(X0)
    nan[0] = float("nan")
    with pytest.raises(pvfc.SolverError):
        ctl.update(0.0, nan)
    ctl.update(1.0, X0)
    with pytest.raises(pvfc.SolverError, match="before the previous one") as e:
        ctl.update(0.5, X0)
    assert e.value.kind == "TimeWentBackwards"
    assert isinstance(e.value, RuntimeError)


def test_divergence_needs_a_reset(weights) -> None:
    # |F| is 4e-16 after the start and 3e-2 at the next update (the same state held).
    ctl = pvfc.Controller(weights, {"horizon": 0.04, "divergence_bound": 1e-3}, 0.002)
    ctl.update(0.0, X0)
    first = ctl.status
    assert first is not None and first.t == 0.0
    with pytest.raises(pvfc.SolverError, match="diverged at t = 0.002") as e:
        ctl.update(0.002, X0)
    assert e.value.kind == "Diverged"
    # The status stays the last successful update's, as pvfc_controller_status gives it.
    after = ctl.status
    assert after is not None and (after.t, after.optimality) == (first.t, first.optimality)
    with pytest.raises(pvfc.SolverError, match="reset") as e:
        ctl.update(0.004, X0)
    assert e.value.kind == "NeedsReset"
    assert ctl.status is not None and ctl.status.t == 0.0
    ctl.reset()
    assert ctl.status is None
    ctl.update(0.0, X0)
    assert ctl.status.optimality < 1e-10


def test_gmres_rtol_reaches_the_solver(weights) -> None:
    """`gmres_rtol` is taken, not ignored: on the states of the paper's closed loop it ends
    GMRES after about half of the ten directions (docs/notes/cgmres.md), with inputs equal to
    those of all ten to far below their size."""
    dt = 0.002
    ts, xs, _ = pvfc._native._reference_loop(weights, {"horizon": 0.04}, dt, X0, 300)
    used, inputs = {}, {}
    for rtol in (0.0, 1e-10):
        ctl = pvfc.Controller(weights, {"horizon": 0.04, "gmres_rtol": rtol}, dt)
        assert ctl.settings["gmres_rtol"] == rtol
        inputs[rtol], used[rtol] = [], []
        for t, x in zip(ts, xs):
            inputs[rtol].append(ctl.update(t, x))
            used[rtol].append(ctl.status.gmres_iterations)
    assert np.mean(used[0.0]) > 9.9
    assert np.mean(used[1e-10]) < 6.0
    np.testing.assert_allclose(inputs[1e-10], inputs[0.0], rtol=0, atol=1e-9)


def test_bad_weights_and_settings(weights) -> None:
    with pytest.raises(ValueError, match=r"settings\.gmres_rtol = 1: must be >= 0 and < 1"):
        pvfc.Controller(weights, {"horizon": 0.04, "gmres_rtol": 1.0}, 0.002)
    with pytest.raises(ValueError, match=r"settings\.kmax = 0: must be at least 1"):
        pvfc.Controller(weights, {"horizon": 0.04, "kmax": 0}, 0.002)
    with pytest.raises(ValueError, match=r"settings\.horizon: missing"):
        pvfc.Controller(weights, {}, 0.002)
    with pytest.raises(ValueError, match=r"settings\.horizon = -1: must be finite and > 0"):
        pvfc.Controller(weights, {"horizon": -1}, 0.002)
    with pytest.raises(ValueError, match=r"dt = 0: must be finite and > 0"):
        pvfc.Controller(weights, {"horizon": 0.04}, 0.0)
    with pytest.raises(ValueError, match=r"settings\.bogus: unknown field `bogus`"):
        pvfc.Controller(weights, {"horizon": 0.04, "bogus": 1}, 0.002)
    with pytest.raises(ValueError, match=r"settings\.shooting: unknown variant `triple`"):
        pvfc.Controller(weights, {"horizon": 0.04, "shooting": "triple"}, 0.002)
    with pytest.raises(ValueError, match=r"settings\.products: unknown variant `central`"):
        pvfc.Controller(weights, {"horizon": 0.04, "products": "central"}, 0.002)
    partial = dict(weights)
    del partial["rho"]
    with pytest.raises(ValueError, match=r"weights\.rho: missing"):
        pvfc.Controller(partial, {"horizon": 0.04}, 0.002)
    with pytest.raises(ValueError, match=r"weights\.r: invalid length 2"):
        pvfc.Controller({**weights, "r": [1.0, 2.0]}, {"horizon": 0.04}, 0.002)
    with pytest.raises(ValueError, match=r"weights: C/GMRES parameter `rho` \(p\[16\]\) = inf: must be finite and > 0"):
        pvfc.Controller({**weights, "rho": float("inf")}, {"horizon": 0.04}, 0.002)


def test_weights_change_between_updates(weights) -> None:
    ctl = pvfc.Controller(weights, {"horizon": 0.04}, 0.002)
    ctl.update(0.0, X0)
    ctl.weights = {**weights, "rho": 2.0}
    assert ctl.weights["rho"] == 2.0
    ctl.update(0.002, X0)
    # A mapping naming some weights changes only those.
    ctl.weights = {"rho": 3.0}
    assert ctl.weights == {**weights, "rho": 3.0}
    ctl.weights = {"q_pc": 0.004, "r": [2.0] * 12}
    assert ctl.weights == {**weights, "rho": 3.0, "q_pc": 0.004, "r": [2.0] * 12}
    before = ctl.weights
    with pytest.raises(ValueError, match=r"^weights\.bogus: unknown field `bogus`"):
        ctl.weights = {"bogus": 1.0}
    with pytest.raises(ValueError, match=r"^weights: C/GMRES parameter `rho` \(p\[16\]\) = NaN: must be finite and > 0$"):
        ctl.weights = {"rho": float("nan")}
    with pytest.raises(TypeError, match=r"^weights: expected a mapping of names to values \(a dict\), got list$"):
        ctl.weights = [1.0]
    assert ctl.weights == before


def test_pack_state() -> None:
    x = pvfc.pack_state(np.eye(4), np.eye(4))
    np.testing.assert_array_equal(x, [0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0])
    g = np.eye(4)
    g[:3, :3] = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]  # a quarter turn about z
    g[:3, 3] = [0.51, -0.42, 0.0]
    np.testing.assert_allclose(pvfc.pack_state(g, np.eye(4))[:7], [0.51, -0.42, 0.0, C, 0.0, 0.0, C], atol=1e-15)
    scaled = np.eye(4)
    scaled[:3, :3] *= 2.0
    with pytest.raises(ValueError, match="not a rotation"):
        pvfc.pack_state(scaled, np.eye(4))
    with pytest.raises(ValueError, match=r"^g_ec: expected a 4 x 4 homogeneous transform .*, got shape \(3, 3\)$"):
        pvfc.pack_state(np.eye(3), np.eye(4))
    # Integer arrays and nested lists of numbers are real too.
    np.testing.assert_array_equal(pvfc.pack_state(np.eye(4, dtype=int), np.eye(4).tolist()), x)


def test_pack_state_refuses_a_bottom_row_that_is_not_0001() -> None:
    """A transposed transform has its translation in the bottom row; taking the top three
    rows alone would drop it without a word."""
    g = np.eye(4)
    g[:3, 3] = [0.51, -0.42, 0.0]
    with pytest.raises(ValueError, match=r"^g_ec: the bottom row of a homogeneous transform is \[0, 0, 0, 1\], got \[0\.51, -0\.42, 0, 1\] \(a transposed matrix\?\)$"):
        pvfc.pack_state(g.T, np.eye(4))
    h = np.eye(4)
    h[3, 3] = 2.0
    with pytest.raises(ValueError, match=r"^g_ee: the bottom row .* got \[0, 0, 0, 2\]"):
        pvfc.pack_state(np.eye(4), h)
    # Rounding in the bottom row is accepted.
    h[3] = [1e-13, 0.0, 0.0, 1.0 - 1e-13]
    pvfc.pack_state(g, h)


def _exp_so3(w: np.ndarray) -> np.ndarray:
    theta = np.linalg.norm(w)
    k = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    if theta < 1e-12:
        return np.eye(3) + k
    return np.eye(3) + math.sin(theta) / theta * k + (1 - math.cos(theta)) / theta**2 * (k @ k)


def _pose(v: np.ndarray) -> np.ndarray:
    g = np.eye(4)
    g[:3, :3] = _exp_so3(v[3:])
    g[:3, 3] = v[:3]
    return g


def _g_ee(e: np.ndarray) -> np.ndarray:
    """The observer's g_ee from e = [p; sin(theta) xi] (observer::reconstruct_g_ee)."""
    r = e[3:]
    n = np.linalg.norm(r)
    w = r * (math.asin(min(n, 1.0)) / n) if n > 0 else np.zeros(3)
    return _pose(np.concatenate([e[:3], w]))


@pytest.mark.parametrize("horizon", [0.04, 0.4])
def test_inputs_equal_the_simulators_law(paper, horizon) -> None:
    """The state the simulator's law saw each period, rebuilt from the recorded g_cd, gbar
    and x_est as the observer builds it (g_ee from e_e, g_ec = g_cd^-1 gbar g_ee), fed to a
    Controller from the same scenario, gives the recorded u up to the rounding of the
    rebuild (the recorded poses are rotation vectors, not the matrices the loop used). The
    constant target: with the planner the camera follows the plan and u stays ~1e-15."""
    sc = paper.copy()
    sc.update({"controller.planner": False, "rhc.horizon": horizon})
    r = pvfc.simulate(sc)
    ctl = pvfc.Controller.from_scenario(sc)
    got = []
    for k in range(len(r.t)):
        g_ee = _g_ee(r.x_est[k, 6:])
        g_ec = np.linalg.inv(_pose(r.g_cd[k])) @ _pose(r.g_bar[k]) @ g_ee
        got.append(ctl.update(r.t[k], pvfc.pack_state(g_ec, g_ee)))
    got = np.array(got)
    scale = np.abs(r.u).max()
    assert scale > 1.0
    assert np.abs(got - r.u).max() <= 1e-9 * scale


@pytest.mark.parametrize(
    "state, error, message",
    [
        (np.array(X0)[None, :], ValueError, r"^state: expected the 14 real values .*, got shape \(1, 14\)$"),
        (None, TypeError, r"^state: expected the 14 real values .*, got NoneType None$"),
        ("0" * 14, TypeError, r"^state: expected .*, got str '0000"),
        ([str(v) for v in X0], TypeError, r"^state: expected .*, got an array of dtype <U\d+ \(only real numbers: int or float\)$"),
        (np.ones(14, dtype=bool), TypeError, r"^state: expected .*, got an array of dtype bool "),
        (np.array(X0, dtype=complex), TypeError, r"^state: expected .*, got an array of dtype complex128 "),
        ([None] * 14, TypeError, r"^state: expected .*, got an array of dtype object "),
        ([[1.0], [1.0, 2.0]], TypeError, r"^state: expected .*, got a list NumPy cannot read as an array \("),
    ],
    ids=["2-d", "none", "str", "numeric-strings", "bool", "complex", "objects", "ragged"],
)
def test_states_that_are_not_14_reals_are_refused_by_name(weights, state, error, message) -> None:
    ctl = pvfc.Controller(weights, {"horizon": 0.04}, 0.002)
    with pytest.raises(error, match=message) as e:
        ctl.update(0.0, state)
    assert "\n" not in str(e.value)
    assert not ctl.initialized
    # The same state as a tuple of numbers is taken.
    u = ctl.update(0.0, tuple(X0))
    np.testing.assert_array_equal(pvfc.Controller(weights, {"horizon": 0.04}, 0.002).update(0, np.array(X0)), u)


def test_pack_state_arguments_are_named() -> None:
    with pytest.raises(TypeError, match=r"^g_ec: expected a 4 x 4 homogeneous transform .*, got NoneType None$"):
        pvfc.pack_state(None, np.eye(4))
    with pytest.raises(TypeError, match=r"^g_ee: expected .*, got an array of dtype complex128"):
        pvfc.pack_state(np.eye(4), np.eye(4, dtype=complex))


def test_scalar_arguments_are_named(weights) -> None:
    with pytest.raises(TypeError, match=r"^dt = '0.002': must be a real number \(s\), not str$"):
        pvfc.Controller(weights, {"horizon": 0.04}, "0.002")
    ctl = pvfc.Controller(weights, {"horizon": 0.04}, np.float64(0.002))
    with pytest.raises(TypeError, match=r"^t = '0': must be a real number \(s\), not str$"):
        ctl.update("0", X0)
    with pytest.raises(TypeError, match=r"^t = True: must be a real number \(s\), not bool$"):
        ctl.update(True, X0)
    with pytest.raises(TypeError, match=r"^weights: expected a mapping of names to values \(a dict\), got NoneType$"):
        pvfc.Controller(None, {"horizon": 0.04}, 0.002)
    ctl.update(np.int64(0), X0)
    ctl.update(np.float32(0.002), X0)


@pytest.mark.parametrize("given", [{1.0}, b"rho", object(), range(3), (x for x in ())], ids=["set", "bytes", "object", "range", "generator"])
def test_weights_and_settings_that_are_no_mapping_are_refused_as_such(weights, given) -> None:
    """Not "cannot store ... in a scenario": a controller's arguments are no scenario."""
    kind = type(given).__name__
    with pytest.raises(TypeError, match=rf"^weights: expected a mapping of names to values \(a dict\), got {kind}$"):
        pvfc.Controller(given, {"horizon": 0.04}, 0.002)
    with pytest.raises(TypeError, match=rf"^settings: expected a mapping of names to values \(a dict\), got {kind}$"):
        pvfc.Controller(weights, given, 0.002)
    ctl = pvfc.Controller(weights, {"horizon": 0.04}, 0.002)
    with pytest.raises(TypeError, match=rf"^weights: expected a mapping of names to values \(a dict\), got {kind}$"):
        ctl.weights = given
    assert ctl.weights == weights
    with pytest.raises(TypeError, match=rf"^weights\.rho: a {kind} is not a value \(bool, int, float, str, list, dict or a NumPy array\)$"):
        pvfc.Controller({**weights, "rho": given}, {"horizon": 0.04}, 0.002)


def test_horizon_at_refuses_a_time_that_is_not_finite(weights) -> None:
    ctl = pvfc.Controller(weights, {"horizon": 0.04}, 0.002)
    ctl.update(0.0, X0)
    for t in (float("nan"), float("inf")):
        with pytest.raises(ValueError, match=r"^t = (NaN|inf): must be finite$"):
            ctl.horizon_at(t)
    assert ctl.horizon_at(2.0) == pytest.approx(0.04)


def test_a_nan_time_is_a_solver_error_that_changes_nothing(weights) -> None:
    ctl = pvfc.Controller(weights, {"horizon": 0.04}, 0.002)
    with pytest.raises(pvfc.SolverError) as e:
        ctl.update(float("nan"), X0)
    assert e.value.kind == "NonFiniteInput" and "\n" not in str(e.value)
    ctl.update(0.0, X0)


def test_settings_errors_are_value_errors_naming_the_key(weights) -> None:
    """`validate` refuses n = 0 and the size limit n = 2**62 (shown to the unit): both are a
    bad setting, so both are the same ValueError."""
    with pytest.raises(ValueError, match=r"^settings\.n = 0: must be at least 1$"):
        pvfc.Controller(weights, {"horizon": 0.04, "n": 0}, 0.002)
    with pytest.raises(ValueError, match=r"^settings\.n = 4611686018427387904: sizes a solver workspace or loop; at most 10000$") as e:
        pvfc.Controller(weights, {"horizon": 0.04, "n": 2**62}, 0.002)
    assert not isinstance(e.value, pvfc.SolverError)
    with pytest.raises(ValueError, match=r"^settings\.h = -1e300: must be finite and > 0$"):
        pvfc.Controller(weights, {"horizon": 0.04, "h": -1e300}, 0.002)


def test_a_dt_whose_default_zeta_is_infinite_is_named(weights) -> None:
    """dt = 5e-324 is finite and > 0, but its default zeta = 1/dt is not: the message names
    the argument given, not a setting the caller never set; a zeta given is taken."""
    with pytest.raises(ValueError, match=r"^dt = 5e-324: its default settings\.zeta = 1/dt = inf: must be finite and > 0 \(give settings\.zeta\)$"):
        pvfc.Controller(weights, {"horizon": 0.04}, 5e-324)
    with pytest.raises(ValueError, match=r"^settings\.zeta = inf: must be finite and > 0$"):
        pvfc.Controller(weights, {"horizon": 0.04, "zeta": math.inf}, 0.002)
    assert pvfc.Controller(weights, {"horizon": 0.04, "zeta": 500.0}, 5e-324).settings["zeta"] == 500.0


def test_a_solver_too_large_to_build_is_refused_as_in_a_scenario_file(weights) -> None:
    """The size limits of a scenario's [rhc] hold for a controller's settings: one size above
    10000, or two within it whose workspace would be gigabytes, are refused by key before
    anything is reserved."""
    with pytest.raises(ValueError, match=r"^settings\.n = 1000000: sizes a solver workspace or loop; at most 10000$"):
        pvfc.Controller(weights, {"horizon": 0.04, "n": 10**6}, 0.002)
    with pytest.raises(ValueError, match=r"^settings\.kmax = 10000: with settings\.n = 10000 the solver's workspace is 10\.5 GB; at most 200 MB: lower settings\.kmax or settings\.n$"):
        pvfc.Controller(weights, {"horizon": 0.04, "n": 10000, "kmax": 10000}, 0.002)
    assert pvfc.Controller(weights, {"horizon": 0.04, "n": 10000, "kmax": 10}, 0.002).settings["n"] == 10000


def test_reprs_print_large_and_small_times_compactly(weights) -> None:
    ctl = pvfc.Controller(weights, {"horizon": 1e300, "alpha": 0.0}, 1e-300)
    assert repr(ctl) == "<pvfc.Controller model=visual_servo, horizon=1e300 s, n=10, dt=1e-300 s, not started>"
    ctl = pvfc.Controller(weights, {"horizon": 0.04}, 0.002)
    ctl.update(1e300, X0)
    r = repr(ctl.status)
    assert r.startswith("Status(t=1e300, horizon=0, optimality=") and len(r) < 120, r


def test_an_update_lets_other_threads_run_and_keeps_its_controller_to_itself(weights) -> None:
    # Another thread reads `initialized` in a loop. While an update holds the controller
    # it is borrowed, and only a thread that runs during the update can see that
    # ("Already borrowed"): with the interpreter held through the update no other thread
    # ever runs then, and this test fails after its updates, never hanging.
    import threading

    ctl = pvfc.Controller(weights, {"horizon": 0.04, "n": 200}, 0.002)
    ctl.update(0.0, X0)
    twin = ctl.copy()
    seen = threading.Event()
    done = threading.Event()

    def reader() -> None:
        while not done.is_set():
            try:
                ctl.initialized
            except RuntimeError as e:
                assert "borrowed" in str(e)
                seen.set()
                return

    thread = threading.Thread(target=reader)
    thread.start()
    try:
        k = 0
        while not seen.is_set() and k < 3000:
            k += 1
            u = ctl.update(0.002 * k, X0)
            np.testing.assert_array_equal(u, twin.update(0.002 * k, X0))
    finally:
        done.set()
        thread.join()
    assert seen.is_set(), f"no other thread ran during {k} updates"
    # The reader's refused calls changed nothing: the controller still equals its twin.
    np.testing.assert_array_equal(ctl.update(0.002 * (k + 1), X0), twin.update(0.002 * (k + 1), X0))


def test_ctrl_c_stops_a_long_initial_solve(weights) -> None:
    """Ctrl-C during the first update's initial solve (here about 3 s: 2000 stages over a
    fixed 10 s horizon, 300-direction Krylov spaces) raises KeyboardInterrupt within it, and
    the controller is as reset() leaves it. Before the solver asked for a stop between its
    iterations, the update finished the solve and the KeyboardInterrupt came after it, on a
    started controller."""
    import _thread
    import threading

    ctl = pvfc.Controller(weights, {"horizon": 10.0, "alpha": 0.0, "n": 2000, "init_kmax": 300}, 0.002)
    timer = threading.Timer(0.2, _thread.interrupt_main)
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            ctl.update(0.0, X0)
    finally:
        timer.cancel()
    assert not ctl.initialized
    assert ctl.status is None
    assert ctl.start_report is None


def test_a_status_copies_and_pickles() -> None:
    """A status is a record of numbers: `copy.copy` and pickle (a log sent between
    processes) keep every field; they raised "cannot pickle 'pvfc.Status' object"."""
    import copy
    import pickle

    sc = pvfc.builtin_scenario("paper-simulation")
    ctl = pvfc.Controller.from_scenario(sc)
    x = pvfc.pack_state(np.eye(4), np.eye(4))
    x[:3] = [0.1, -0.05, 0.2]
    ctl.update(0.0, x)
    s = ctl.status
    fields = ("t", "horizon", "optimality", "defect", "residual", "gmres_residual", "gmres_iterations")
    for other in (copy.copy(s), copy.deepcopy(s), pickle.loads(pickle.dumps(s))):
        assert isinstance(other, pvfc.Status)
        assert [getattr(other, f) for f in fields] == [getattr(s, f) for f in fields]
        assert repr(other) == repr(s)


def test_an_initial_guess_from_a_previous_solution_shortens_the_start(weights) -> None:
    """A fixed 1 s horizon, a start of some iterations from zero; from the previous run's
    solution it takes fewer and reaches the same input. The guess is kept through resets,
    one input fills every stage, and a bad one changes nothing."""
    settings = {"horizon": 1.0, "alpha": 0.0}
    first = pvfc.Controller(weights, settings, 0.002)
    np.testing.assert_array_equal(first.initial_guess, np.zeros((10, 12)))
    u_first = first.update(0.0, X0)
    previous = first.solution

    ctl = pvfc.Controller(weights, settings, 0.002)
    ctl.initial_guess = previous
    np.testing.assert_array_equal(ctl.solution, previous)
    u = ctl.update(0.0, X0)
    assert ctl.start_report["iterations"] < first.start_report["iterations"]
    np.testing.assert_allclose(u, u_first, atol=1e-6)
    ctl.reset()
    np.testing.assert_array_equal(ctl.solution, previous)

    one = np.linspace(0.0, 0.11, 12)
    ctl.initial_guess = one
    np.testing.assert_array_equal(ctl.initial_guess, np.tile(one, (10, 1)))
    with pytest.raises(ValueError, match=r"^initial_guess: expected one input of 12 real values "
                       r"for every stage, shape \(12,\), or one per stage, shape \(10, 12\), got "
                       r"shape \(9, 12\)$"):
        ctl.initial_guess = previous[:9]
    with pytest.raises(ValueError, match=r"^initial_guess: expected .*, got shape \(11,\)$"):
        ctl.initial_guess = one[:11]
    bad = previous.copy()
    bad[2, 5] = np.nan
    with pytest.raises(pvfc.SolverError, match=r"`initial_guess\[29\]` = NaN is not finite"):
        ctl.initial_guess = bad
    with pytest.raises(TypeError, match=r"^initial_guess: expected .*, got NoneType None$"):
        ctl.initial_guess = None
    np.testing.assert_array_equal(ctl.initial_guess, np.tile(one, (10, 1)))


def test_the_predicted_states_roll_the_plan_out_through_the_model(weights) -> None:
    """The prediction starts at the state given; with no plan yet (zero inputs: neither the
    camera nor the target moves) it stays there; after the start it takes the camera
    towards the target. (The Rust tests check it against a rollout of the model.)"""
    settings = {"horizon": 1.0, "alpha": 0.0}
    ctl = pvfc.Controller(weights, settings, 0.002)
    still = ctl.predicted_states(0.0, X0)
    np.testing.assert_array_equal(still, np.tile(X0, (11, 1)))
    ctl.update(0.0, X0)
    xs = ctl.predicted_states(0.002, X0)
    assert xs.shape == (11, 14) and xs.dtype == np.float64
    np.testing.assert_array_equal(xs[0], X0)
    assert np.linalg.norm(xs[-1, :3]) < 0.7 * np.linalg.norm(xs[0, :3])
    with pytest.raises(pvfc.SolverError, match=r"`t` = NaN is not finite"):
        ctl.predicted_states(math.nan, X0)
    with pytest.raises(ValueError, match=r"^state: expected the 14 real values"):
        ctl.predicted_states(0.0, X0[:5])
