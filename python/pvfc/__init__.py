"""Stabilizing predictive visual feedback control from Python.

The reference implementation of Murao, Kawai and Fujita (2013), "Stabilizing Predictive
Visual Feedback Control via Image Space Navigation Function": a camera servos to a target
pose with every image feature kept in view, by a receding-horizon controller (C/GMRES) on
symbolically derived kernels. This package runs the Rust library and simulator in-process:

* :func:`load_scenario` reads a scenario file into a :class:`Scenario` whose values are
  changed by their TOML key names (``sc.rhc.horizon = 0.4``, ``sc["weights.rho"] = 2``) and
  checked at once with the ``pvfc`` program's checks and messages;
* :func:`simulate` runs one closed-loop simulation and returns a :class:`SimulationResult`:
  the summary as a dict (the program's ``summary.json``) and every time series as a NumPy
  array;
* :func:`reproduce` writes the paper's tables and figures, as ``pvfc reproduce`` does;
* :class:`Controller` is the C/GMRES controller of the paper's model for a loop of one's
  own: ``u = ctl.update(t, X)``;
* :class:`VisualFeedbackLoop` is a scenario's whole controller (observer, planner, law,
  camera velocity) for a camera of one's own: ``v_wc = loop.step(t, features).v_wc``.

Errors: :class:`ScenarioError` (a ``ValueError``) for a rejected scenario or value,
:class:`SimulationError` for a run that stopped (a point crossing the image plane, the
solver diverging), :class:`SolverError` for a failed controller update; each carries the
Rust message. Symbols, units and every output field: ``docs/notes/glossary.md``.
"""

from __future__ import annotations

import numbers
import os
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Tuple, Union

import numpy as np
import numpy.typing as npt

from . import _native
from ._native import (
    BUILTIN_SCENARIOS,
    INPUT_NAMES,
    MAX_POINTS,
    MODELS,
    MIN_POINTS,
    NP,
    NU,
    NX,
    PARAMETER_NAMES,
    STATE_NAMES,
    Controller,
    LoopOutput,
    Scenario,
    ScenarioError,
    Section,
    SimulationError,
    SolverError,
    Status,
    VisualFeedbackLoop,
    __version__,
    _scenario_from_toml,
    builtin_scenario,
    pack_state,
)

__all__ = [
    "BUILTIN_SCENARIOS",
    "INPUT_NAMES",
    "MAX_POINTS",
    "MODELS",
    "MIN_POINTS",
    "NP",
    "NU",
    "NX",
    "PARAMETER_NAMES",
    "STATE_NAMES",
    "Controller",
    "LoopOutput",
    "Reproduction",
    "SweepResult",
    "Scenario",
    "ScenarioError",
    "Section",
    "SimulationError",
    "SimulationResult",
    "SolverError",
    "Status",
    "VisualFeedbackLoop",
    "__version__",
    "builtin_scenario",
    "load_scenario",
    "pack_state",
    "reproduce",
    "sweep",
    "simulate",
]

PathLike = Union[str, "os.PathLike[str]"]
Array = npt.NDArray[np.float64]

# Signals that are one number per period: 1-D arrays; the image signals are (K, points, 2).
_IMAGE_SIGNALS = ("f", "f_meas")


def load_scenario(path: PathLike) -> Scenario:
    """Reads and checks a scenario file, as ``pvfc simulate FILE`` does.

    Raises :class:`ScenarioError` (a ``ValueError``) with the program's one-line message,
    ``file:line:column: key = value: reason``, and the parts as attributes.
    """
    return Scenario.load(path)


@dataclass(frozen=True)
class SimulationResult:
    """One run: its summary and every time series, one row per control period.

    The arrays are views into :attr:`table`, the run's CSV as a ``(K, columns)`` array
    (``K`` periods kept, every period unless ``keep_every`` > 1), column names in
    :attr:`column_names` (those of ``timeseries.csv``). Units (``docs/notes/glossary.md``):
    time in s, positions in m, rotation vectors in rad, velocities in m/s and rad/s, image
    coordinates in px, update times in µs; error vectors ``e = [p; sk(R)^vee]`` in m and
    dimensionless.
    """

    #: The figures of the run: the dict of the program's ``summary.json``.
    summary: Dict[str, Any]
    #: Time at the start of each period (s), shape (K,).
    t: Array
    #: True error state ``x = [e(g_cd^-1 g_co); e(gbar^-1 g_co)]``, shape (K, 12).
    x: Array
    #: The observer's ``x``, what the law saw, shape (K, 12).
    x_est: Array
    #: ``|x|`` of the true state (Fig. 4), shape (K,).
    x_norm: Array
    #: Input ``u = [u_c; u_e]`` of the error system (m/s, rad/s), shape (K, 12).
    u: Array
    #: Camera velocity ``V_wc`` commanded by eq. (16) (m/s, rad/s), shape (K, 6).
    v_wc: Array
    #: Camera velocity the plant executed (m/s, rad/s), shape (K, 6).
    v_applied: Array
    #: True image features ``f(g_co)`` (px), shape (K, points, 2): ``f[:, i, 0]`` is f_x of
    #: point i+1, ``f[:, i, 1]`` its f_y.
    f: Array
    #: Features the controller received (noise, frame hold, latency) (px), (K, points, 2).
    f_meas: Array
    #: Desired pose ``g_cd(t)`` as ``[p; xi theta]`` (m, rad), shape (K, 6).
    g_cd: Array
    #: Estimate ``gbar`` as ``[p; xi theta]`` (m, rad), shape (K, 6).
    g_bar: Array
    #: True pose ``g_co`` as ``[p; xi theta]`` (m, rad), shape (K, 6).
    g_co: Array
    #: Pose error against the task, ``e(g_cd_f^-1 g_co)`` (Fig. 6), shape (K, 6).
    e_f: Array
    #: Optimality residual ``|F|`` of the update (0 for the passivity law), shape (K,).
    residual: Array
    #: Wall time of the controller update (µs), shape (K,).
    update_us: Array
    #: Navigation function ``phi(f(g_cd))`` (NaN without the planner), shape (K,).
    phi: Array
    #: The final desired image ``f(g_cd_f)`` (px), shape (points, 2): the last goal's,
    #: with ``[[target.waypoints]]``.
    f_final: Array
    #: Every goal of the run in order, as ``(t, image)``: the time it took over (s; 0 for
    #: ``target.g_cd``) and its image ``f(g)`` (px), shape (points, 2). One entry without
    #: waypoints.
    goal_images: List[Tuple[float, Array]]
    #: The field of view (px): ``x_min``, ``x_max``, ``y_min``, ``y_max``.
    fov: Dict[str, float]
    #: Control period (s).
    dt: float
    #: Scenario name.
    name: str
    #: Warnings of the scenario's problem checks.
    warnings: List[str]
    #: The whole time series, (K, columns), in CSV column order.
    table: Array = field(repr=False)
    #: Column names of :attr:`table` (the CSV header).
    column_names: List[str] = field(repr=False)
    #: Every signal by its field name (the attributes above, and any signal added later).
    signals: Dict[str, Array] = field(repr=False)

    @property
    def columns(self) -> Dict[str, Array]:
        """Every CSV column by its name (``u_c_vx``, ``f2_y``, ...) as a 1-D view."""
        return {name: self.table[:, i] for i, name in enumerate(self.column_names)}

    def column(self, name: str) -> Array:
        """One CSV column by its name, as a 1-D view."""
        try:
            i = self.column_names.index(name)
        except ValueError:
            raise KeyError(f"no column {name!r}; see column_names") from None
        return self.table[:, i]


def _result(raw: Dict[str, Any]) -> SimulationResult:
    table: Array = raw["table"]
    k = table.shape[0]
    signals: Dict[str, Array] = {}
    for name, start, width in raw["blocks"]:
        block = table[:, start : start + width]
        if name in _IMAGE_SIGNALS:
            block = block.reshape(k, width // 2, 2)
        elif width == 1:
            block = block[:, 0]
        signals[name] = block
    x_min, x_max, y_min, y_max = raw["fov"]
    f_final = np.asarray(raw["f_final"], dtype=np.float64)
    return SimulationResult(
        summary=raw["summary"],
        f_final=f_final.reshape(-1, 2),
        goal_images=[
            (float(t), np.asarray(f, dtype=np.float64).reshape(-1, 2))
            for t, f in raw["goal_images"]
        ],
        fov={"x_min": x_min, "x_max": x_max, "y_min": y_min, "y_max": y_max},
        dt=raw["dt"],
        name=raw["name"],
        warnings=list(raw["warnings"]),
        table=table,
        column_names=list(raw["columns"]),
        signals=signals,
        **{name: signals[name] for name in _SIGNAL_FIELDS},
    )


_SIGNAL_FIELDS = (
    "t",
    "x",
    "x_est",
    "x_norm",
    "u",
    "v_wc",
    "v_applied",
    "f",
    "f_meas",
    "g_cd",
    "g_bar",
    "g_co",
    "e_f",
    "residual",
    "update_us",
    "phi",
)


def _real_value(value: Any) -> Optional[float]:
    """The number a real value stands for: a real number (NumPy's too) or a 0-d array of
    an integer or float dtype, which a scenario key takes alike; None for anything else
    (a bool, a string, an array of more values), which the key's own check refuses."""
    if isinstance(value, np.ndarray) and value.shape == () and value.dtype.kind in "iuf":
        return float(value)
    if isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_)):
        return float(value)
    return None


def _planner_value(planner: Union[bool, str]) -> bool:
    if isinstance(planner, (bool, np.bool_)):
        return bool(planner)
    if planner in ("on", "off"):
        return planner == "on"
    raise ValueError(f"planner = {planner!r}: expected True/False or 'on'/'off'")


def simulate(
    scenario: Union[Scenario, PathLike],
    *,
    controller: Optional[str] = None,
    planner: Optional[Union[bool, str]] = None,
    horizon: Optional[float] = None,
    duration: Optional[float] = None,
    seed: Optional[int] = None,
    keep_every: int = 1,
) -> SimulationResult:
    """Runs one closed-loop simulation, as ``pvfc simulate`` does, in-process.

    The keyword arguments are the program's flags and change a copy of the scenario (the
    scenario given is not modified): ``controller`` (``"rhc"`` or ``"passivity"``) sets
    ``controller.law``, ``planner`` (True/False or ``"on"``/``"off"``) sets
    ``controller.planner``, ``horizon`` sets ``rhc.horizon`` (s), ``duration`` sets
    ``time.duration`` (s; the cost interval is clipped to it) and ``seed`` sets
    ``sensor.seed``; they are checked like any other change (:class:`ScenarioError`).
    ``keep_every`` keeps every k-th period (and the last) in the arrays, for long runs;
    the summary always covers every period.

    Raises :class:`SimulationError` when the run stops early (a point crossing the image
    plane, a solver failure), with the program's message; its ``partial`` is the
    :class:`SimulationResult` of the periods before the failing one (``None`` when the
    first period failed), whose summary names the failure (``failure``, ``failure_time``,
    ``outcome``), as ``pvfc simulate`` writes them. ``KeyboardInterrupt`` stops it.
    """
    if isinstance(scenario, Scenario):
        sc = scenario
    elif isinstance(scenario, (str, bytes, os.PathLike)):
        sc = load_scenario(scenario)
    else:
        hint = " (pvfc.Scenario.from_dict builds one)" if isinstance(scenario, dict) else ""
        raise TypeError(
            "scenario: expected a pvfc.Scenario or a scenario file's path, "
            f"got {type(scenario).__name__}{hint}"
        )
    changes: Dict[str, Any] = {}
    if controller is not None:
        changes["controller.law"] = controller
    if planner is not None:
        changes["controller.planner"] = _planner_value(planner)
    if horizon is not None:
        changes["rhc.horizon"] = horizon
    if duration is not None:
        changes["time.duration"] = duration
        interval = sc["time.cost_interval"]
        # Any real number (NumPy's too, a 0-d array as well), not a bool: a duration that
        # is none is refused by its own key, not by a cost interval set to it.
        value = _real_value(duration)
        if value is not None and value < interval:
            changes["time.cost_interval"] = duration
    if seed is not None:
        changes["sensor.seed"] = seed
    if keep_every is None:
        # The extension's own default, which would take None as 1 without a word.
        raise TypeError("keep_every = None: must be an integer at least 1, not NoneType")
    if changes:
        sc = sc.copy()
        sc.update(changes)
    try:
        return _result(_native.run(sc, keep_every))
    except SimulationError as e:
        raw = getattr(e, "_partial", None)
        e.partial = None if raw is None else _result(raw)
        raise


@dataclass(frozen=True)
class Reproduction:
    """What :func:`reproduce` wrote: the tables' text, every run's summary, the files."""

    #: ``table1.md``: the simulation's costs beside the paper's.
    table1: str
    #: ``table2.md``: the experiment emulation's.
    table2: str
    #: Every run's summary, in run order (``summary.json``).
    summaries: List[Dict[str, Any]]
    #: Names of the files written into :attr:`out`.
    files: List[str]
    #: The output folder.
    out: str
    #: Warnings of the scenarios' problem checks.
    warnings: List[str]


def reproduce(out: PathLike = "out", *, scenarios: Optional[PathLike] = None) -> Reproduction:
    """Runs every comparison of the paper and writes its tables, figures, CSVs and
    ``summary.json`` into ``out``, as ``pvfc reproduce --out OUT`` does.

    The scenario files come from ``scenarios`` if given, else from ``./scenarios`` if it
    holds them, else the copies compiled into the package. The folder is replaced in one
    step: it holds either its old contents or the complete new set (files of other names
    are kept).
    """
    raw = _native.reproduce(out, scenarios)
    return Reproduction(
        table1=raw["table1"],
        table2=raw["table2"],
        summaries=raw["summaries"],
        files=list(raw["files"]),
        out=os.fspath(raw["out"]),
        warnings=list(raw["warnings"]),
    )


@dataclass(frozen=True)
class SweepResult:
    """What :func:`sweep` found: ``sweep.json`` of ``pvfc sweep`` as a dict, and its table
    and CSV as text (the CSV has one row per sample and scheme)."""

    #: ``sweep.json``: per scheme the success rate, outcomes, failures and distributions.
    report: Dict[str, Any]
    #: ``sweep.md``: the results table.
    table: str
    #: ``sweep.csv``.
    csv: str


def sweep(scenario: Scenario, samples: int, *, seed: int = 0) -> SweepResult:
    """Runs a Monte Carlo field-of-view study as ``pvfc sweep`` does: ``samples`` random
    starts from the ranges of the scenario's ``[sweep]`` table, every scheme of it (constant
    target, the paper's planner, the hybrid planner, under the passivity law and RHC) on
    each, on all cores. Sample ``i`` draws from its own stream seeded by ``(seed, i)``, so
    the result does not depend on the number of threads.

    Raises ``ValueError`` if the scenario has no ``[sweep]`` table or its ranges give no
    valid start.

    Ctrl-C stops it as it stops ``pvfc sweep``: no new run starts, the runs under way end,
    and ``KeyboardInterrupt`` is raised with the samples that had finished as its
    ``partial``: the :class:`SweepResult` of the first ``k`` samples whose runs all
    finished, the same rows as ``sweep(scenario, k, seed=seed)`` gives, with
    ``report["interrupted"]`` true and ``report["samples_requested"]`` the ``samples``
    asked for (``partial`` is ``None`` when no sample had finished, and the whole sweep,
    not flagged, when the last run ended as the signal came). An exception raised
    by a signal handler of one's own (say for SIGTERM) stops it in the same way and carries
    the same ``partial``.
    """
    if seed is None:
        # The extension would take None as its default 0: a caller who passes None for "a
        # fresh random seed" (NumPy's default_rng(None)) would get seed 0 without a word.
        raise TypeError(
            "seed = None: must be an integer 0 to 2**64 - 1, not NoneType (a sweep's samples "
            "come from a fixed seed; pass one, e.g. secrets.randbits(64), for a new draw)"
        )
    try:
        raw = _native.sweep(scenario, samples, seed)
    except BaseException as e:
        part = getattr(e, "_partial", None)
        if part is not None or isinstance(e, KeyboardInterrupt):
            setattr(e, "partial", None if part is None else _sweep_result(part))
        raise
    return _sweep_result(raw)


def _sweep_result(raw: Dict[str, Any]) -> SweepResult:
    return SweepResult(report=raw["report"], table=raw["table"], csv=raw["csv"])
