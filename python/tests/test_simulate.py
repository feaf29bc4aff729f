"""Simulation from Python against the `pvfc` program, shapes and units, run errors."""

from __future__ import annotations

import _thread
import json
import math
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

import pvfc
from conftest import PAPER, REPO, strip_timing


@pytest.fixture(scope="module")
def paper() -> pvfc.Scenario:
    return pvfc.load_scenario(PAPER)


@pytest.fixture(scope="module")
def run(paper: pvfc.Scenario) -> pvfc.SimulationResult:
    return pvfc.simulate(paper)


def read_csv(path: Path):
    with open(path) as f:
        header = f.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return header, data


@pytest.mark.parametrize(
    "flags",
    [(), ("--planner", "off"), ("--controller", "passivity"), ("--horizon", "0.4", "--planner", "off")],
    ids=["paper", "constant-target", "passivity", "T0.4-constant"],
)
def test_summary_and_time_series_equal_the_cli(cli, tmp_path: Path, paper, flags) -> None:
    """The same numbers as `pvfc simulate`, to the last bit, update times aside."""
    expected = cli.simulate(PAPER, tmp_path, *flags)
    kwargs = {}
    it = iter(flags)
    for flag, value in zip(it, it):
        name = flag.lstrip("-")
        kwargs[name] = float(value) if name == "horizon" else value
    r = pvfc.simulate(paper, **kwargs)
    assert strip_timing(r.summary) == strip_timing(expected)
    header, data = read_csv(tmp_path / "timeseries.csv")
    assert r.column_names == header
    assert r.table.shape == data.shape
    for i, name in enumerate(header):
        if name != "update_us":
            np.testing.assert_array_equal(r.column(name), data[:, i], err_msg=name)


def test_the_readme_command_prints_the_cli_cost(cli, tmp_path: Path) -> None:
    expected = cli.simulate(PAPER, tmp_path)["cost_final"]
    out = subprocess.run(
        [
            sys.executable,
            "-c",
            "import pvfc; print(pvfc.simulate(pvfc.load_scenario("
            "'scenarios/paper-simulation.toml')).summary['cost_final'])",
        ],
        cwd=str(REPO),
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    assert out == repr(expected)


def test_shapes_and_units(paper: pvfc.Scenario, run: pvfc.SimulationResult) -> None:
    k, n = paper.steps, len(paper.camera.points)
    assert k == 750 and n == 4
    assert pvfc.MIN_POINTS == 3 and pvfc.MAX_POINTS == 16
    for name in ("t", "x_norm", "residual", "update_us", "phi"):
        assert getattr(run, name).shape == (k,), name
    for name, width in (("x", 12), ("x_est", 12), ("u", 12), ("v_wc", 6), ("v_applied", 6),
                        ("g_cd", 6), ("g_bar", 6), ("g_co", 6), ("e_f", 6)):
        assert getattr(run, name).shape == (k, width), name
    assert run.f.shape == run.f_meas.shape == (k, n, 2)
    assert run.f_final.shape == (n, 2)
    assert run.table.shape == (k, len(run.column_names))
    assert sum(w for _, w in pvfc._native._sample_blocks(n)) == len(run.column_names)
    assert all(a.dtype == np.float64 for a in run.signals.values())
    # Seconds: one row per 2 ms period, starting at 0.
    np.testing.assert_allclose(run.t, np.arange(k) * paper.time.dt, rtol=0, atol=1e-15)
    assert run.dt == 0.002
    # Metres and radians: the first row is the file's initial pose, the last is near g_cd_f.
    np.testing.assert_allclose(run.g_co[0, :3], paper.initial.g_co.p)
    np.testing.assert_allclose(run.g_co[0, 3:], paper.initial.g_co.xi_theta, atol=1e-15)
    assert np.linalg.norm(run.g_co[-1, :3] - np.array(paper.target.g_cd.p)) < 0.01
    assert abs(run.g_co[-1, 5] - math.pi / 2) < 0.01
    np.testing.assert_allclose(run.x_norm, np.linalg.norm(run.x, axis=1), rtol=1e-12)
    # Pixels: x = lx X / Z of the first point, and the image ends on f(g_cd_f).
    p = np.array(paper.camera.points[0]) + np.array(paper.initial.g_co.p)
    lx, ly = paper.camera.intrinsics
    np.testing.assert_allclose(run.f[0, 0], [lx * p[0] / p[2], ly * p[1] / p[2]], rtol=1e-12)
    assert np.abs(run.f[-1] - run.f_final).max() < 2.0
    # The FOV statistics of the summary are those of the arrays.
    fov = run.fov
    assert fov == paper.camera.fov.to_dict()
    half = np.array([(fov["x_max"] - fov["x_min"]) / 2, (fov["y_max"] - fov["y_min"]) / 2])
    mid = np.array([(fov["x_max"] + fov["x_min"]) / 2, (fov["y_max"] + fov["y_min"]) / 2])
    eta = np.abs((run.f - mid) / half).max()
    assert eta == pytest.approx(run.summary["max_abs_eta"], rel=1e-12)
    # Microseconds: positive and far below a second.
    assert (run.update_us > 0).all() and run.update_us.max() < 1e6
    # Views, not copies.
    assert np.shares_memory(run.u, run.table) and np.shares_memory(run.f, run.table)
    assert run.summary["scenario"] == run.name == "paper-simulation"


def test_overrides_change_a_copy(paper: pvfc.Scenario) -> None:
    r = pvfc.simulate(paper, controller="passivity", planner="off", duration=0.5, seed=7)
    s = r.summary
    assert (s["controller"], s["planner"], s["horizon"], s["seed"]) == ("passivity", "off", None, 7)
    assert s["duration"] == 0.5 and s["cost_interval"] == 0.5 and r.t.shape == (250,)
    r = pvfc.simulate(paper, horizon=0.4, planner=False, duration=0.2)
    assert (r.summary["horizon"], r.summary["planner"]) == (0.4, "off")
    assert paper.rhc.horizon == 0.04 and paper.controller.planner is True
    assert paper.time.duration == 1.5


@pytest.mark.parametrize(
    "duration",
    [np.float64(0.5), np.float32(0.5), np.int64(1), 1, np.array(0.5), np.array(1)],
    ids=["float64", "float32", "int64", "int", "0-d-float-array", "0-d-int-array"],
)
def test_a_shorter_duration_clips_the_cost_interval_whatever_its_number_type(paper, duration) -> None:
    """The clip of `time.cost_interval` to a shorter duration, which `duration=0.5` gets,
    holds for every real number type: not "time.cost_interval = 1.5: exceeds time.duration",
    a key the caller never set."""
    r = pvfc.simulate(paper, duration=duration)
    assert r.summary["duration"] == r.summary["cost_interval"] == float(duration)
    assert paper.time.duration == 1.5 and paper.time.cost_interval == 1.5


def test_a_duration_that_is_no_number_is_refused_by_its_own_key(paper) -> None:
    for duration in (True, np.bool_(True)):
        with pytest.raises(pvfc.ScenarioError, match=r"time\.duration = true: must be a number"):
            pvfc.simulate(paper, duration=duration)


def test_keep_every_thins_the_arrays_not_the_summary(paper, run) -> None:
    r = pvfc.simulate(paper, keep_every=10)
    assert r.t.shape == (76,)  # every 10th period and the last
    np.testing.assert_array_equal(r.t[:-1], run.t[::10])
    assert r.t[-1] == run.t[-1]
    assert strip_timing(r.summary) == strip_timing(run.summary)


def test_bad_overrides_raise_scenario_errors(paper) -> None:
    with pytest.raises(pvfc.ScenarioError, match=r"rhc\.horizon = -1: must be finite and > 0"):
        pvfc.simulate(paper, horizon=-1.0)
    with pytest.raises(pvfc.ScenarioError, match=r'controller\.law = "mpc": unknown variant `mpc`'):
        pvfc.simulate(paper, controller="mpc")
    with pytest.raises(pvfc.ScenarioError, match=r"time\.duration = 0\.0031: is 1\.5\d* control periods"):
        pvfc.simulate(paper, duration=0.0031)
    with pytest.raises(ValueError, match="planner"):
        pvfc.simulate(paper, planner="maybe")


def test_a_diverging_solver_raises_the_cli_message(cli, tmp_path: Path, paper) -> None:
    sc = paper.copy()
    sc.controller.planner = False  # |F| about 6e-4 after the start
    sc.rhc.divergence_bound = 1e-5
    path = tmp_path / "diverging.toml"
    path.write_text(sc.to_toml())
    out = tmp_path / "out"
    expected = cli.error("simulate", str(path), "--out", str(out))
    with pytest.raises(pvfc.SimulationError) as e:
        pvfc.simulate(sc)
    # The program adds where it wrote the period before the failure.
    assert expected == f"{e.value}; the period before it is in {out}"
    assert "diverged" in str(e.value)
    assert e.value.kind == "controller" and e.value.time == 0.002
    # That period is the exception's `partial`, as the program wrote it.
    part = e.value.partial
    assert part.t.tolist() == [0.0]
    s = part.summary
    assert (s["outcome"], s["failure_time"], s["duration"]) == ("solver_failure", 0.002, 0.002)
    assert s["failure"] == str(e.value)[len(sc.name) + 2 :]
    with open(out / "summary.json") as f:
        assert strip_timing(s) == strip_timing(json.load(f))
    _, rows = read_csv(out / "timeseries.csv")
    assert rows.shape[0] == 1


def test_a_point_crossing_the_image_plane_raises_the_cli_message(cli, tmp_path: Path) -> None:
    # A gain of 1500 /s at dt = 2 ms moves the camera three times the error in one period:
    # from 0.6 m in front of the points to 0.3 m behind them.
    sc = pvfc.load_scenario(PAPER)
    sc.update(CROSSING)
    path = tmp_path / "crossing.toml"
    path.write_text(sc.to_toml())
    out = tmp_path / "out"
    expected = cli.error("simulate", str(path), "--out", str(out))
    with pytest.raises(pvfc.SimulationError) as e:
        pvfc.simulate(sc)
    assert expected == f"{e.value}; the period before it is in {out}"
    assert e.value.kind == "camera"
    assert e.value.partial.summary["outcome"] == "camera_failure"


CROSSING = {
    "controller.law": "passivity",
    "controller.planner": False,
    "controller.passivity_gain": [1500.0] * 12,
    "initial.g_co.p": [0.0, 0.0, -0.6],
    "initial.g_bar.p": [0.0, 0.0, -0.6],
    "target.g_cd.p": [0.0, 0.0, -0.3],
    "target.g_cd.xi_theta": [0.0, 0.0, 0.0],
}


def test_ctrl_c_stops_a_run() -> None:
    sc = pvfc.load_scenario(PAPER)
    sc.update({"time.duration": 600.0, "controller.planner": False})
    timer = threading.Timer(0.5, _thread.interrupt_main)
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            pvfc.simulate(sc, keep_every=1000)
    finally:
        timer.cancel()


def _sweep_stopped_by(fire, error, sc: pvfc.Scenario, samples: int, seed: int):
    """The exception `error` of `pvfc.sweep` stopped by `fire` from a timer thread: after
    one second, or two or four if no sample had finished by then (a loaded machine)."""
    for delay in (1.0, 2.0, 4.0):
        timer = threading.Timer(delay, fire)
        timer.start()
        try:
            with pytest.raises(error) as e:
                pvfc.sweep(sc, samples, seed=seed)
        finally:
            timer.cancel()
        if e.value.partial is not None:
            break
    return e.value


def _check_kept_prefix(part, sc: pvfc.Scenario, samples: int, seed: int) -> None:
    """`part` is the sweep of its first K samples (0 < K < samples), flagged as stopped."""
    assert part is not None, "no sample finished in 4 s"
    report = dict(part.report)
    assert report.pop("interrupted") is True
    assert report.pop("samples_requested") == samples
    k = report["samples"]
    assert 1 <= k < samples
    assert len(part.csv.strip().splitlines()) == 1 + 6 * k
    whole = pvfc.sweep(sc, k, seed=seed)
    assert part.csv == whole.csv
    assert whole.report["interrupted"] is False
    assert whole.report["samples_requested"] == k
    assert report == {n: v for n, v in whole.report.items() if n not in ("interrupted", "samples_requested")}
    first, rest = part.table.split("\n\n", 1)
    assert first.startswith(f"interrupted: {k} of {samples} samples finished")
    assert rest == whole.table


def test_ctrl_c_keeps_the_samples_a_sweep_finished() -> None:
    """As `pvfc sweep` on SIGINT: KeyboardInterrupt still, with the finished prefix as its
    `partial`, the same rows as a sweep of that many samples."""
    sc = pvfc.load_scenario(PAPER)
    # Tens of samples a second on two cores: 20000 take minutes, far more than the delay.
    e = _sweep_stopped_by(_thread.interrupt_main, KeyboardInterrupt, sc, 20000, 7)
    _check_kept_prefix(e.partial, sc, 20000, 7)


class _Stop(Exception):
    pass


def test_a_signal_handlers_exception_keeps_them_too() -> None:
    sc = pvfc.load_scenario(PAPER)

    def handler(signum, frame):
        raise _Stop()

    old = signal.signal(signal.SIGUSR1, handler)
    try:
        e = _sweep_stopped_by(lambda: os.kill(os.getpid(), signal.SIGUSR1), _Stop, sc, 20000, 8)
    finally:
        signal.signal(signal.SIGUSR1, old)
    _check_kept_prefix(e.partial, sc, 20000, 8)


def test_ctrl_c_before_any_sample_finished_keeps_none() -> None:
    sc = pvfc.load_scenario(PAPER)
    # Each run 600 s of simulated time: seconds per sample, stopped after 0.3 s.
    sc.update({"time.duration": 600.0})
    timer = threading.Timer(0.3, _thread.interrupt_main)
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt) as e:
            pvfc.sweep(sc, 4, seed=7)
    finally:
        timer.cancel()
    assert e.value.partial is None


def test_sweep_matches_itself_and_counts_every_scheme() -> None:
    sc = pvfc.load_scenario(PAPER)
    sc["time.cost_interval"] = 0.2
    sc["time.duration"] = 0.2
    a = pvfc.sweep(sc, 3, seed=11)
    b = pvfc.sweep(sc, 3, seed=11)
    assert a == b
    schemes = a.report["schemes"]
    assert len(schemes) == 6
    for s in schemes:
        assert s["runs"] == 3
    # One CSV row per sample and scheme, and a header.
    assert len(a.csv.strip().splitlines()) == 1 + 3 * 6
    assert "constant/passivity" in a.table


def test_sweep_equals_the_cli(cli, tmp_path: Path) -> None:
    """The same samples, outcomes and CSV as `pvfc sweep` on the same file and seed."""
    sc = pvfc.load_scenario(PAPER)
    sc["time.cost_interval"] = 0.2
    sc["time.duration"] = 0.2
    path = tmp_path / "short.toml"
    path.write_text(sc.to_toml())
    out = tmp_path / "out"
    p = cli.run("sweep", str(path), "--samples", "3", "--seed", "11", "--out", str(out))
    assert p.returncode == 0, p.stderr
    r = pvfc.sweep(sc, 3, seed=11)
    assert r.csv == (out / "sweep.csv").read_text()
    assert r.table == (out / "sweep.md").read_text()


def test_sweep_without_a_sweep_table_is_a_value_error() -> None:
    sc = pvfc.load_scenario(REPO / "scenarios" / "paper-experiment.toml")
    with pytest.raises(ValueError, match="sweep"):
        pvfc.sweep(sc, 2)


@pytest.mark.parametrize(
    "call, error, message",
    [
        (lambda sc: pvfc.simulate(sc, keep_every=0), ValueError, r"^keep_every = 0: must be at least 1$"),
        (lambda sc: pvfc.simulate(sc, keep_every=-1), ValueError, r"^keep_every = -1: must be at least 1$"),
        (lambda sc: pvfc.simulate(sc, keep_every="2"), TypeError, r"^keep_every = '2': must be an integer at least 1, not str$"),
        (lambda sc: pvfc.simulate(sc, keep_every=2.0), TypeError, r"^keep_every = 2\.0: must be an integer at least 1, not float$"),
        (lambda sc: pvfc.sweep(sc, -1), ValueError, r"^samples = -1: must be 1 to \d+$"),
        (lambda sc: pvfc.sweep(sc, "3"), TypeError, r"^samples = '3': must be an integer 1 to \d+, not str$"),
        (lambda sc: pvfc.sweep(sc, 3, seed=-1), ValueError, r"^seed = -1: must be 0 to 2\*\*64 - 1$"),
        (lambda sc: pvfc.sweep(sc, 3, seed=2**64), ValueError, r"^seed = 18446744073709551616: must be 0 to 2\*\*64 - 1$"),
        # None is no seed: not a fresh random one (as NumPy's default_rng(None) would be),
        # and not the default 0 without a word.
        (lambda sc: pvfc.sweep(sc, 3, seed=None), TypeError, r"^seed = None: must be an integer 0 to 2\*\*64 - 1, not NoneType"),
        (lambda sc: pvfc.simulate(sc, keep_every=None), TypeError, r"^keep_every = None: must be an integer at least 1, not NoneType$"),
    ],
    ids=[
        "keep-zero", "keep-negative", "keep-str", "keep-float", "samples-negative", "samples-str",
        "seed-negative", "seed-too-large", "seed-none", "keep-none",
    ],
)
def test_count_arguments_are_named(paper, call, error, message) -> None:
    with pytest.raises(error, match=message):
        call(paper)


def test_numpy_integers_are_counts(paper) -> None:
    r = pvfc.simulate(paper, keep_every=np.int64(250))
    assert r.t.shape == (4,)


def test_a_tour_marks_each_goal_and_reaches_it() -> None:
    """`[[target.waypoints]]` (scenarios/waypoints-tour.toml): the result lists every goal
    with the time it took over and its image, the last one `f_final`; the summary's legs
    say each was reached, and the image just before each move is that goal's image."""
    sc = pvfc.load_scenario(PAPER.parent / "waypoints-tour.toml")
    run = pvfc.simulate(sc)
    times = [t for t, _ in run.goal_images]
    assert times == [0.0, 1.5, 3.0]
    np.testing.assert_array_equal(run.goal_images[-1][1], run.f_final)
    legs = run.summary["legs"]
    assert [(leg["start"], leg["end"]) for leg in legs] == [(0.0, 1.5), (1.5, 3.0), (3.0, 4.5)]
    for leg, (t, image) in zip(legs, run.goal_images):
        assert leg["position_error"] < 1e-3 and leg["rotation_error_deg"] < 0.1, leg
        last = int(round(leg["end"] / run.dt)) - 1
        assert np.abs(run.f[last] - image).max() < 1.0, (t, np.abs(run.f[last] - image).max())
    # The goals are apart: a run that ignored the moves would end far from the second.
    assert np.abs(run.goal_images[1][1] - run.goal_images[0][1]).max() > 50.0
