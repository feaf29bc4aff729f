"""`pvfc.VisualFeedbackLoop`: a scenario's controller closed around a plant written here.

The plant is the simulator's ideal one, rewritten with NumPy: under a camera velocity
`V_wc` held for `dt` the relative pose moves exactly as `g_co <- exp(-V_wc^ dt) g_co`
(sim/src/plant.rs, docs/notes/conventions.md), and the camera measures `f(g_co)`. Nothing
here comes from the code under test but the loop's own outputs and its `project`.
"""

from __future__ import annotations

import copy
import math
from typing import Callable, List, Optional, Tuple

import numpy as np
import pytest

import pvfc
from conftest import PAPER


def hat(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def se3_exp(twist: np.ndarray) -> np.ndarray:
    """`exp` of the twist `[v; w]` as a 4 x 4 transform: Rodrigues' rotation and the left
    Jacobian of SO(3) on `v`. The coefficients are written without cancellation (a rotation
    of a period is about 1e-3 rad, where `1 - cos` would lose ten digits): `(1 - cos t)/t^2 =
    2 (sin(t/2)/t)^2`, and `(t - sin t)/t^3` by its series below 1e-2 rad."""
    v, w = np.asarray(twist[:3], float), np.asarray(twist[3:], float)
    t = math.sqrt(float(w @ w))
    if t < 1e-2:
        t2 = t * t
        a = 1.0 - t2 / 6.0 + t2 * t2 / 120.0
        b = 0.5 - t2 / 24.0 + t2 * t2 / 720.0
        c = 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0
    else:
        a = math.sin(t) / t
        b = 2.0 * (math.sin(0.5 * t) / t) ** 2
        c = (t - math.sin(t)) / t**3
    k = hat(w)
    g = np.eye(4)
    g[:3, :3] = np.eye(3) + a * k + b * (k @ k)
    g[:3, 3] = (np.eye(3) + b * k + c * (k @ k)) @ v
    return g


def pose(section) -> np.ndarray:
    """A scenario pose (`p`, `xi_theta`) as a 4 x 4 transform."""
    g = se3_exp(np.r_[np.zeros(3), section["xi_theta"]])
    g[:3, 3] = section["p"]
    return g


def rotation_angle(r: np.ndarray) -> float:
    return math.acos(max(-1.0, min(1.0, 0.5 * (np.trace(r) - 1.0))))


Robot = Callable[[np.ndarray], np.ndarray]


def exact_robot(v: np.ndarray) -> np.ndarray:
    return v


def closed_loop(
    sc: pvfc.Scenario, robot: Robot = exact_robot, steps: Optional[int] = None
) -> Tuple[pvfc.VisualFeedbackLoop, List[pvfc.LoopOutput], np.ndarray, List[np.ndarray]]:
    """Runs the scenario's loop around the plant; returns the loop, its output of every
    period, the true final pose and the image of every period."""
    loop = pvfc.VisualFeedbackLoop.from_scenario(sc)
    dt = loop.dt
    g_co = pose(sc["initial.g_co"])
    steps = sc.steps if steps is None else steps
    outputs, images = [], []
    for k in range(steps):
        f = loop.project(g_co)
        images.append(f)
        out = loop.command(k * dt, f)
        executed = robot(out.v_wc)
        loop.commit(executed)
        outputs.append(out)
        g_co = se3_exp(-executed * dt) @ g_co
    return loop, outputs, g_co, images


def commanded(outputs: List[pvfc.LoopOutput]) -> np.ndarray:
    return np.array([o.v_wc for o in outputs])


@pytest.fixture(scope="module")
def paper() -> pvfc.Scenario:
    sc = pvfc.load_scenario(PAPER)
    # What makes the simulator's plant the one above: an ideal camera (no noise, a frame
    # every period, no latency) and a robot that executes every command exactly.
    assert sc["sensor.noise_std"] == 0.0 and sc["sensor.latency"] == 0.0
    assert sc.get("sensor.frame_rate") is None
    assert sc["plant.actuated"] == [True] * 6 and sc["plant.velocity_offset"] == [0.0] * 6
    assert sc["plant.max_linear_speed"] == sc["plant.max_angular_speed"] == math.inf
    return sc


@pytest.fixture(scope="module")
def paper_run(paper):
    return closed_loop(paper)


# The loop and the simulator run the same Rust code on plants that differ only by the
# rounding of the SE(3) exponential (NumPy's here, the library's there), an ulp of the pose
# (~6e-14 px of the image) per period; the loop magnifies a difference of the image by
# about 500 into the next command (the paper's stiff start commands 55 m/s), and carries
# it on. Measured on 2026-12-17, relative to the largest commanded speed: 1.7e-16 over
# the paper's 750 periods with the exact robot, 4.6e-11 with the speed-limited robot
# below (whose commands go on from states 18 clipped periods away from the plan). The
# tolerances leave margins of thousands and twenty, and still fail on any real
# difference: a period of lag, the commanded velocity fed back instead of the executed
# one, a wrong period are all above 1e-4.
EXACT_AGREEMENT = 1e-12
AGREEMENT = 1e-9


def test_the_loop_commands_the_velocities_the_simulator_records(paper, paper_run) -> None:
    _, outputs, _, _ = paper_run
    v = commanded(outputs)
    sim = pvfc.simulate(paper)
    assert v.shape == sim.v_wc.shape == (paper.steps, 6)
    scale = np.abs(sim.v_wc).max()
    assert scale > 0.1  # a run that moves
    diff = np.abs(v - sim.v_wc).max() / scale
    assert diff < EXACT_AGREEMENT, f"largest relative difference {diff:.3e}"
    # What the law saw and the plan it followed, as the simulator records them.
    np.testing.assert_allclose(np.array([o.x for o in outputs]), sim.x_est, rtol=0, atol=1e-12)
    # (With the plan moving the reference, u is rounding: the camera tracks the plan.)
    np.testing.assert_allclose(np.array([o.u for o in outputs]), sim.u, rtol=0, atol=EXACT_AGREEMENT * scale)
    phi = np.array([o.planner["phi"] for o in outputs])
    np.testing.assert_allclose(phi, sim.phi, rtol=1e-9)


def test_a_robot_that_executes_less_is_fed_back_as_the_simulator_does(paper) -> None:
    """`commit` with what the robot executed: a speed-limited robot, as the simulator's
    plant limits it (the linear part scaled to the limit, each angular component
    clipped), with the observer fed the executed velocity."""
    vmax, wmax = 20.0, 10.0
    sc = paper.copy()
    sc.update({"plant.max_linear_speed": vmax, "plant.max_angular_speed": wmax})

    def limited(v: np.ndarray) -> np.ndarray:
        v = v.copy()
        speed = np.linalg.norm(v[:3])
        if speed > vmax:
            v[:3] *= vmax / speed
        v[3:] = np.clip(v[3:], -wmax, wmax)
        return v

    _, outputs, _, _ = closed_loop(sc, limited)
    v = commanded(outputs)
    sim = pvfc.simulate(sc)
    # The limits bind, for the first periods of the stiff start: otherwise this is the
    # exact robot again.
    assert (np.linalg.norm(sim.v_wc[:, :3], axis=1) > vmax).sum() >= 10
    assert sim.summary["max_abs_eta"] < 1.0
    scale = np.abs(sim.v_wc).max()
    diff = np.abs(v - sim.v_wc).max() / scale
    assert diff < AGREEMENT, f"largest relative difference {diff:.3e}"
    np.testing.assert_allclose(
        np.array([limited(x) for x in v]), sim.v_applied, rtol=0, atol=AGREEMENT * scale
    )


def test_the_camera_reaches_the_target_with_every_point_in_view(paper, paper_run) -> None:
    loop, outputs, g_co, images = paper_run
    g_cd_f = pose(paper["target.g_cd"])
    err = np.linalg.inv(g_cd_f) @ g_co
    # The scenario's own success tolerances ([sweep]: 2 mm, 0.5 degree).
    assert np.linalg.norm(err[:3, 3]) < paper["sweep.position_tolerance"]
    assert math.degrees(rotation_angle(err[:3, :3])) < paper["sweep.rotation_tolerance_deg"]
    # The start was 0.66 m and a quarter turn away: the loop did the moving.
    start = np.linalg.inv(g_cd_f) @ pose(paper["initial.g_co"])
    assert np.linalg.norm(start[:3, 3]) > 0.5
    fov = paper["camera.fov"]
    f = np.array(images)
    assert f.shape == (paper.steps, 4, 2)
    assert (fov["x_min"] < f[:, :, 0]).all() and (f[:, :, 0] < fov["x_max"]).all()
    assert (fov["y_min"] < f[:, :, 1]).all() and (f[:, :, 1] < fov["y_max"]).all()
    # The image moved across most of the view: the FOV check is not vacuous.
    assert np.ptp(f[:, :, 0]) > 0.5 * (fov["x_max"] - fov["x_min"])
    # The exact initial estimate and an exact plant: the observer keeps the true pose, and
    # the plan ends on the target.
    np.testing.assert_allclose(loop.estimate, g_co, atol=1e-9)
    np.testing.assert_allclose(loop.g_cd, g_cd_f, atol=1e-3)
    # The navigation function fell by orders of magnitude and the plan did not stall.
    phi = [o.planner["phi"] for o in outputs]
    assert loop.planner is not None and loop.planner["status"] != "stalled"
    assert loop.planner["phi"] < 1e-6 * phi[0]


def test_one_period_reports_what_the_loop_did(paper) -> None:
    loop = pvfc.VisualFeedbackLoop.from_scenario(paper)
    assert loop.dt == paper["time.dt"] and loop.law == "rhc"
    np.testing.assert_array_equal(loop.points, paper["camera.points"])
    assert loop.intrinsics == tuple(paper["camera.intrinsics"])
    fov = paper["camera.fov"]
    assert loop.fov == (fov["x_min"], fov["x_max"], fov["y_min"], fov["y_max"])
    assert loop.status is None and loop.start_report is None
    g0 = pose(paper["initial.g_bar"])
    np.testing.assert_allclose(loop.estimate, g0, atol=1e-15)
    # The plan starts at the estimate: g_cd(0) = gbar(0).
    np.testing.assert_allclose(loop.g_cd, g0, atol=1e-15)
    f = loop.project(pose(paper["initial.g_co"]))
    out = loop.step(0.0, f)
    assert out.t == 0.0
    assert out.v_wc.shape == (6,) and out.u.shape == (12,) and out.v_cd.shape == (6,)
    assert out.g_cd.shape == (4, 4) and out.X.shape == (14,) and out.x.shape == (12,)
    assert out.f_bar.shape == (4, 2)
    np.testing.assert_allclose(out.g_cd, g0, atol=1e-15)
    # Exact estimate: the predicted image is the measured one, g_ee the identity, and X
    # the packed state of (g_ec, g_ee), which pack_state builds independently.
    np.testing.assert_allclose(out.f_bar, f, atol=1e-9)
    np.testing.assert_allclose(out.g_ee, np.eye(4), atol=1e-12)
    np.testing.assert_allclose(out.X, pvfc.pack_state(out.g_ec, out.g_ee), atol=1e-12)
    # Eq. (16): V_wc = Ad_{g_cd}(u_c - V_cd), with Ad written here.
    r, p = out.g_cd[:3, :3], out.g_cd[:3, 3]
    ad = np.block([[r, hat(p) @ r], [np.zeros((3, 3)), r]])
    np.testing.assert_allclose(out.v_wc, ad @ (out.u[:6] - out.v_cd), atol=1e-12)
    assert out.planner is not None
    assert {"phi", "converged", "fov_margin", "status"} <= set(out.planner)
    assert out.planner["fov_margin"] > 0 and not out.planner["converged"]
    assert isinstance(out.status, pvfc.Status) and out.status.t == 0.0
    assert loop.status is not None and loop.status.optimality == out.status.optimality
    assert loop.start_report is not None and loop.start_report["is_minimum"]
    # The reference moved over the period.
    assert np.abs(loop.g_cd - g0).max() > 0


def test_the_passivity_law_and_a_constant_target(paper) -> None:
    sc = paper.copy()
    sc.update({"controller.law": "passivity", "controller.planner": False})
    loop = pvfc.VisualFeedbackLoop.from_scenario(sc)
    assert loop.law == "passivity" and loop.planner is None
    out = loop.step(0.0, loop.project(pose(sc["initial.g_co"])))
    assert out.status is None and loop.status is None and out.planner is None
    np.testing.assert_array_equal(out.v_cd, np.zeros(6))
    np.testing.assert_allclose(out.g_cd, pose(sc["target.g_cd"]), atol=1e-15)
    # u = K x with K = (rho/2) diag(r)^-1, the scenario's weights.
    w = sc["weights"]
    np.testing.assert_allclose(out.u, 0.5 * w["rho"] / np.array(w["r"]) * out.x, rtol=1e-15)
    sim = pvfc.simulate(sc, duration=0.01)
    _, outputs, _, _ = closed_loop(sc, steps=5)
    scale = np.abs(sim.v_wc).max()
    np.testing.assert_allclose(commanded(outputs), sim.v_wc, rtol=0, atol=EXACT_AGREEMENT * scale)


# --- Refusals -------------------------------------------------------------------------


def _twins(sc: pvfc.Scenario, periods: int = 2):
    """Two loops with the same history of `periods` steps, and the next image."""
    a = pvfc.VisualFeedbackLoop.from_scenario(sc)
    g = pose(sc["initial.g_co"])
    for k in range(periods):
        out = a.step(k * a.dt, a.project(g))
        g = se3_exp(-out.v_wc * a.dt) @ g
    b = a.copy()
    return a, b, periods * a.dt, a.project(g)


def _same_next_period(a, b, t: float, f) -> None:
    """The loop that saw a refused call goes on exactly as its twin that did not."""
    np.testing.assert_array_equal(a.estimate, b.estimate)
    np.testing.assert_array_equal(a.g_cd, b.g_cd)
    oa, ob = a.step(t, f), b.step(t, f)
    for name in ("v_wc", "u", "X", "f_bar", "g_cd"):
        np.testing.assert_array_equal(getattr(oa, name), getattr(ob, name), err_msg=name)
    np.testing.assert_array_equal(a.estimate, b.estimate)


def test_a_copy_is_independent(paper) -> None:
    a, b, t, f = _twins(paper)
    for other in (copy.copy(a), copy.deepcopy(a)):
        _same_next_period(other, b.copy(), t, f)
    # Stepping the copies left the original where it was.
    _same_next_period(a, b, t, f)


@pytest.mark.parametrize(
    "call, error, message",
    [
        (lambda lp, t, f: lp.step(0.0, f), ValueError,
         "control loop: time t = 0 s is before the previous period's t = 0.002 s"),
        (lambda lp, t, f: lp.step(math.nan, f), ValueError,
         "control loop: time t = NaN s is not a finite number"),
        (lambda lp, t, f: lp.step(math.inf, f), ValueError,
         "control loop: time t = inf s is not a finite number"),
        (lambda lp, t, f: lp.step("0.1", f), TypeError, "t = '0.1': must be a real number (s), not str"),
        (lambda lp, t, f: lp.step(t, f[:3]), ValueError,
         "features: expected the image of the camera's 4 points in pixels, shape (8,) ordered "
         "[f_x1, f_y1, f_x2, ...] or shape (4, 2), got shape (3, 2)"),
        (lambda lp, t, f: lp.step(t, np.r_[f.ravel(), 0.0]), ValueError, "got shape (9,)"),
        (lambda lp, t, f: lp.step(t, f.T), ValueError, "got shape (2, 4)"),
        (lambda lp, t, f: lp.step(t, np.where(np.arange(8) == 5, np.nan, f.ravel())), ValueError,
         "features: observer: measured feature 5 is not finite (NaN)"),
        (lambda lp, t, f: lp.step(t, "image"), TypeError, "features: expected the image"),
        (lambda lp, t, f: lp.step(t, f.astype(complex)), TypeError, "got an array of dtype complex128 (only real numbers: int or float)"),
        (lambda lp, t, f: lp.commit(np.zeros(6)), RuntimeError,
         "control loop: commit() called where command() was due (command and commit alternate)"),
        (lambda lp, t, f: lp.project(np.eye(4).T * [1, 1, 1, 2]), ValueError,
         "g_co: the bottom row of a homogeneous transform is [0, 0, 0, 1], got [0, 0, 0, 2]"),
        (lambda lp, t, f: lp.project(np.diag([1.0, 1.0, -1.0, 1.0])), ValueError,
         "g_co: the upper-left 3 x 3 block is not a rotation"),
    ],
    ids=["time-back", "time-nan", "time-inf", "time-str", "too-few-rows", "too-many", "transposed",
         "nan-feature", "str-features", "complex-features", "commit-first", "bad-pose", "reflection"],
)
def test_a_refused_call_changes_nothing(paper, call, error, message) -> None:
    a, b, t, f = _twins(paper)
    with pytest.raises(error) as e:
        call(a, t, f)
    text = str(e.value)
    assert message in text and "\n" not in text, text
    _same_next_period(a, b, t, f)


def test_command_twice_and_a_bad_commit_are_refused_and_the_period_goes_on(paper) -> None:
    a, b, t, f = _twins(paper)
    out = a.command(t, f)
    with pytest.raises(RuntimeError, match=r"^control loop: command\(\) called where commit\(\) was due"):
        a.command(t, f)
    bad = out.v_wc.copy()
    bad[4] = np.nan
    with pytest.raises(ValueError, match=r"^control loop: executed velocity V_wc\[4\] = NaN is not finite$"):
        a.commit(bad)
    with pytest.raises(ValueError, match=r"^v_wc: expected the camera velocity .*, got shape \(5,\)$"):
        a.commit(out.v_wc[:5])
    with pytest.raises(TypeError, match=r"^v_wc: expected"):
        a.commit(None)
    # The period is still open, as it was after the command.
    a.commit(out.v_wc)
    ob = b.step(t, f)
    np.testing.assert_array_equal(out.v_wc, ob.v_wc)
    _same_next_period(a, b, t + a.dt, f)


def test_features_as_pairs_or_flat_are_the_same_image(paper) -> None:
    a, b, t, f = _twins(paper)
    oa = a.step(t, f)
    ob = b.step(t, [float(v) for v in f.ravel()])
    np.testing.assert_array_equal(oa.v_wc, ob.v_wc)


def test_a_point_on_the_camera_plane_has_no_image(paper) -> None:
    loop = pvfc.VisualFeedbackLoop.from_scenario(paper)
    g = np.eye(4)  # the object frame at the camera: points 1 to 3 at depth 0
    with pytest.raises(ValueError, match=r"^g_co: point 0 is at depth 0e0 m, on the camera's plane"):
        loop.project(g)


def test_a_scenario_is_required(paper) -> None:
    with pytest.raises(TypeError, match=r"^scenario: expected a pvfc.Scenario .*Scenario.from_dict"):
        pvfc.VisualFeedbackLoop.from_scenario(paper.to_dict())
    with pytest.raises(TypeError):
        pvfc.VisualFeedbackLoop()  # type: ignore[call-arg]


def test_ctrl_c_stops_a_long_initial_solve(paper) -> None:
    """As `Controller.update`: a KeyboardInterrupt during the first period's initial solve
    (2000 stages over a fixed 10 s horizon) within it, the loop unchanged: no period is
    open and the estimate is where it was."""
    import _thread
    import threading

    sc = paper.copy()
    sc.update({"rhc.horizon": 10.0, "rhc.alpha": 0.0, "rhc.n": 2000, "rhc.init_kmax": 300})
    loop = pvfc.VisualFeedbackLoop.from_scenario(sc)
    before = loop.estimate
    f = loop.project(pose(sc["initial.g_co"]))
    timer = threading.Timer(0.2, _thread.interrupt_main)
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            loop.command(0.0, f)
    finally:
        timer.cancel()
    assert loop.status is None and loop.start_report is None
    np.testing.assert_array_equal(loop.estimate, before)
    with pytest.raises(RuntimeError, match="commit\\(\\) called where command\\(\\) was due"):
        loop.commit(np.zeros(6))


def test_the_readme_example_runs(monkeypatch, capsys) -> None:
    """The README's loop, as printed there, from the repository's root: it converges."""
    from conftest import REPO

    text = (REPO / "README.md").read_text()
    start = text.index("**The whole loop for your own camera.**")
    block = text.index("```python\n", start) + len("```python\n")
    code = text[block : text.index("```", block)]
    monkeypatch.chdir(REPO)
    ns: dict = {}
    exec(compile(code, "README.md", "exec"), ns)
    printed = capsys.readouterr().out.split()
    assert printed[0] == "phi" and float(printed[1].rstrip(",")) < 1e-6, printed
    assert float(printed[2]) < 2.0 and printed[3] == "mm", printed


def test_a_period_lets_other_threads_run_and_keeps_its_loop_to_itself(paper) -> None:
    """As `Controller.update`: another thread reading the loop while a period holds it is
    refused ("Already borrowed"), which only a thread running during the period can see:
    with the interpreter held through the period this fails after its periods, never
    hanging. The refused reads change nothing: the loop still equals its twin."""
    import threading

    sc = paper.copy()
    sc.update({"rhc.n": 200})
    loop = pvfc.VisualFeedbackLoop.from_scenario(sc)
    g = pose(sc["initial.g_co"])
    loop.step(0.0, loop.project(g))
    twin = loop.copy()
    seen = threading.Event()
    done = threading.Event()

    def reader() -> None:
        while not done.is_set():
            try:
                loop.dt
            except RuntimeError as e:
                assert "borrowed" in str(e)
                seen.set()
                return

    thread = threading.Thread(target=reader)
    thread.start()
    try:
        k = 0
        while not seen.is_set() and k < 700:
            k += 1
            f = loop.project(g)
            out = loop.step(k * loop.dt, f)
            np.testing.assert_array_equal(out.v_wc, twin.step(k * loop.dt, f).v_wc)
            g = se3_exp(-out.v_wc * loop.dt) @ g
    finally:
        done.set()
        thread.join()
    assert seen.is_set(), f"no other thread ran during {k} periods"
    f = loop.project(g)
    t = (k + 1) * loop.dt
    np.testing.assert_array_equal(loop.step(t, f).v_wc, twin.step(t, f).v_wc)


def test_a_new_estimate_is_checked_and_waits_for_the_commit(paper) -> None:
    """`estimate` set re-initialises the observer: a pose that is none is refused, so is a
    new estimate while a command awaits its commit, and each refusal keeps the old one; set
    at the true pose after a wrong start, the next period's state is the true error."""
    sc = paper.copy()
    sc.update({"controller.planner": False})
    loop = pvfc.VisualFeedbackLoop.from_scenario(sc)
    g_co = pose(sc["initial.g_co"])
    before = loop.estimate
    bad = g_co.copy()
    bad[0, 3] = np.nan
    with pytest.raises(ValueError, match="estimate: not finite"):
        loop.estimate = bad
    np.testing.assert_array_equal(loop.estimate, before)
    out = loop.command(0.0, loop.project(g_co))
    moved = g_co.copy()
    moved[2, 3] -= 0.1
    with pytest.raises(RuntimeError, match="set_estimate\\(\\) called where commit\\(\\) was due"):
        loop.estimate = moved
    np.testing.assert_array_equal(loop.estimate, before)
    loop.commit(out.v_wc)
    # The target on the other side of the image plane: a camera cannot see it there.
    behind = np.diag([-1.0, 1.0, -1.0, 1.0]) @ g_co
    with pytest.raises(ValueError, match="on the other side of the image plane"):
        loop.estimate = behind
    # The observer believes the target 10 cm farther than it is; the estimate set to the
    # truth, it is the truth, and the estimation error it then sees is zero.
    loop.estimate = moved
    np.testing.assert_array_equal(loop.estimate, moved)
    loop.estimate = g_co
    np.testing.assert_array_equal(loop.estimate, g_co)
    out = loop.command(sc["time.dt"], loop.project(g_co))
    np.testing.assert_allclose(out.X[7:10], 0.0, atol=1e-12)


def test_a_lost_frame_is_dead_reckoned(paper) -> None:
    """`skip(v_wc)`: the camera moved for three periods without images and the estimate
    followed it (an exact observer and plant, to rounding), where it would otherwise have
    stayed behind; out of turn it is refused."""
    sc = paper.copy()
    sc.update({"controller.planner": False, "controller.law": "passivity"})
    loop = pvfc.VisualFeedbackLoop.from_scenario(sc)
    g = pose(sc["initial.g_co"])
    out = None
    for k in range(10):
        out = loop.step(k * loop.dt, loop.project(g))
        g = se3_exp(-out.v_wc * loop.dt) @ g
    before = loop.estimate
    for _ in range(3):
        g = se3_exp(-out.v_wc * loop.dt) @ g
        loop.skip(out.v_wc)
    assert np.abs(before - g).max() > 1e-4
    np.testing.assert_allclose(loop.estimate, g, atol=1e-12)
    pending = loop.command(10 * loop.dt, loop.project(g))
    with pytest.raises(RuntimeError, match="skip\\(\\) called where commit\\(\\) was due"):
        loop.skip(pending.v_wc)
    loop.commit(pending.v_wc)
    with pytest.raises(ValueError, match="not finite"):
        loop.skip([0.0, 0.0, float("nan"), 0.0, 0.0, 0.0])


def test_goal_distance_says_when_a_tour_moves_on(paper) -> None:
    """`goal_distance` is the estimate's distance to the goal: at the start, from the exact
    estimate (0.2, 0.2, -1.35) to the goal (-0.22, -0.31, -1.35) turned a quarter about the
    optical axis, |(-0.42, -0.51, 0)| and a quarter turn. A tour that sets the next goal
    once it is within 1 mm and 0.1 degree moves on when the camera is there, sooner than
    the timed tour's 1.5 s, and reaches the second goal."""
    sc = paper.copy()
    loop = pvfc.VisualFeedbackLoop.from_scenario(sc)
    position, rotation = loop.goal_distance
    assert abs(position - math.sqrt(0.42**2 + 0.51**2)) < 1e-15
    assert abs(rotation - math.pi / 2) < 1e-15
    g = pose(sc["initial.g_co"])
    second = pose({"p": [0.12, -0.08, -1.1], "xi_theta": [0.1, -0.05, math.pi / 4]})
    switched = None
    for k in range(1500):
        position, rotation = loop.goal_distance
        if switched is None and position <= 1e-3 and rotation <= math.radians(0.1):
            goal = loop.goal
            # The true camera is as close (an exact image: the estimate is the pose).
            assert np.abs(g[:3, 3] - goal[:3, 3]).max() < 1.01e-3
            assert rotation_angle(goal[:3, :3].T @ g[:3, :3]) < math.radians(0.101)
            loop.goal = second
            switched = k
        out = loop.step(k * loop.dt, loop.project(g))
        g = se3_exp(-out.v_wc * loop.dt) @ g
    assert switched is not None and 100 < switched < 750, switched
    np.testing.assert_allclose(g[:3, 3], second[:3, 3], atol=1e-3)
    position, _ = loop.goal_distance
    assert position < 1e-3


def test_a_tour_of_two_goals_keeps_every_feature_in_view(paper) -> None:
    """`goal` set after the first goal is reached: the new plan starts at the reference the
    old one had reached (no jump), the camera reaches the second goal, and every feature
    stays in view on both legs; a goal outside the view, behind the image plane or set out
    of turn is refused and the goal kept."""
    sc = paper.copy()
    loop = pvfc.VisualFeedbackLoop.from_scenario(sc)
    g = pose(sc["initial.g_co"])
    first = pose(sc["target.g_cd"])
    np.testing.assert_array_equal(loop.goal, first)
    second = pose({"p": [0.12, -0.08, -1.1], "xi_theta": [0.1, -0.05, math.pi / 4]})
    x_max, y_max = 240.0, 320.0
    worst = 0.0
    for leg, goal in enumerate([first, second]):
        if leg == 1:
            # The goal in force set again is no new goal: the plan goes on.
            planned_for = loop.planner["time"]
            loop.goal = loop.goal
            assert loop.planner["time"] == planned_for > 1.0
            g_cd = loop.g_cd
            loop.goal = goal
            np.testing.assert_array_equal(loop.goal, goal)
            np.testing.assert_array_equal(loop.g_cd, g_cd)
            assert np.abs(g[:3, 3] - goal[:3, 3]).max() > 0.1
        for k in range(750):
            f = loop.project(g)
            worst = max(worst, np.abs(f[:, 0]).max() / x_max, np.abs(f[:, 1]).max() / y_max)
            out = loop.step((750 * leg + k) * loop.dt, f)
            g = se3_exp(-out.v_wc * loop.dt) @ g
        np.testing.assert_allclose(g[:3, 3], goal[:3, 3], atol=1e-3)
        assert rotation_angle(goal[:3, :3].T @ g[:3, :3]) < 1e-3
    assert worst < 1.0, worst
    aside = pose({"p": [0.6, 0.0, -1.35], "xi_theta": [0.0, 0.0, 0.0]})
    # Named as the goal just given (point 3, lifted towards the camera: 1000 * 0.65 / 1.30
    # = 500 px, 260 px past the view's edge at 240 px), not as the planner's "final pose".
    with pytest.raises(ValueError) as refused:
        loop.goal = aside
    assert str(refused.value) == (
        "planner: the new goal pose has a feature 260.000 px outside the field of view"
    )
    with pytest.raises(ValueError, match="on the other side of the image plane"):
        loop.goal = np.diag([-1.0, 1.0, -1.0, 1.0]) @ second
    pending = loop.command(1500 * loop.dt, loop.project(g))
    with pytest.raises(RuntimeError, match="set_goal\\(\\) called where commit\\(\\) was due"):
        loop.goal = first
    loop.commit(pending.v_wc)
    np.testing.assert_array_equal(loop.goal, second)


def test_reset_lets_the_law_solve_again_after_a_failure(paper) -> None:
    """A constant goal moved far is a jump of the error that the continuation does not
    follow within a tight divergence bound: the command raises `pvfc.SolverError`, and the
    law refuses every later one until `reset()`, after which the next command solves
    afresh at the new goal and the camera gets there; the estimate is kept throughout."""
    sc = paper.copy()
    sc.update({"controller.planner": False, "rhc.divergence_bound": 1e-3})
    loop = pvfc.VisualFeedbackLoop.from_scenario(sc)
    g = pose(sc["initial.g_co"])
    k = 0
    for k in range(300):
        out = loop.step(k * loop.dt, loop.project(g))
        g = se3_exp(-out.v_wc * loop.dt) @ g
    assert loop.start_report is not None
    goal = pose({"p": [0.12, -0.08, -1.35], "xi_theta": [0.0, 0.0, math.pi / 4]})
    loop.goal = goal
    t = 300 * loop.dt
    with pytest.raises(pvfc.SolverError, match="diverged"):
        loop.command(t, loop.project(g))
    with pytest.raises(pvfc.SolverError, match="reset"):
        loop.command(t, loop.project(g))
    estimate = loop.estimate
    loop.reset()
    assert loop.start_report is None
    np.testing.assert_array_equal(loop.estimate, estimate)
    before = np.abs(goal[:3, 3] - g[:3, 3]).max()
    for k in range(300, 1500):
        out = loop.step(k * loop.dt, loop.project(g))
        g = se3_exp(-out.v_wc * loop.dt) @ g
    assert loop.start_report is not None
    after = np.abs(goal[:3, 3] - g[:3, 3]).max()
    assert before > 0.1 and after < 0.01 * before, (before, after)
