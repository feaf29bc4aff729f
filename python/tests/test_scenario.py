"""Scenarios: reading and changing values by their TOML key names, and the errors."""

from __future__ import annotations

import copy
import pickle
from pathlib import Path

import numpy as np
import pytest

import pvfc
from conftest import PAPER, SCENARIOS, REPO

LABEL = "scenarios/paper-simulation.toml"


@pytest.fixture
def sc(monkeypatch: pytest.MonkeyPatch) -> pvfc.Scenario:
    monkeypatch.chdir(REPO)
    return pvfc.load_scenario(LABEL)


def flatten(table: dict, prefix: str = ""):
    for k, v in table.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            yield from flatten(v, key + ".")
        else:
            yield key, v


@pytest.mark.parametrize("path", sorted(SCENARIOS.glob("*.toml")), ids=lambda p: p.name)
def test_every_key_of_every_file_reads_by_its_name(path: Path) -> None:
    """The scenario object has exactly the file's keys, by the file's names, with its values:
    nothing is mirrored by hand, so the two cannot drift."""
    tomllib = pytest.importorskip("tomllib")
    with open(path, "rb") as f:
        written = tomllib.load(f)
    sc = pvfc.load_scenario(path)
    for key, value in flatten(written):
        assert sc[key] == value, key
        # The same by attribute, section by section.
        obj = sc
        for part in key.split("."):
            obj = getattr(obj, part)
        assert obj == value, key
    # Beyond the file's keys, only those with a default in the schema (filled in). A weight
    # the file omits loads only when its derivation gives it a default, so a weight added to
    # the model with one is allowed here without naming it.
    extra = set(dict(flatten(sc.to_dict()))) - set(dict(flatten(written)))
    defaults = {
        "planner.pose_weight",
        "plant.max_linear_speed",
        "plant.max_angular_speed",
        "plant.velocity_offset",
        "controller.model",
    }
    assert {k for k in extra if not k.startswith("weights.")} <= defaults


def test_values_by_attribute_and_by_key(sc: pvfc.Scenario) -> None:
    assert sc.name == "paper-simulation"
    assert sc.rhc.horizon == 0.04 == sc["rhc.horizon"]
    assert sc.weights.rho == 1.0
    assert sc.weights.r[2] == 15.0
    assert sc.camera.fov.x_max == 240.0 == sc["camera.fov"]["x_max"]
    assert sc["camera.points[3]"] == [0.05, -0.05, 0.05]
    assert sc["camera.points[3][2]"] == 0.05
    assert sc.sensor.noise_std == 0.0
    # Optional keys that the file omits read as None.
    assert sc.sensor.frame_rate is None
    assert sc.controller.passivity_gain is None
    assert sc.plant.max_linear_speed == float("inf")  # a default of the schema
    assert sc.plant.velocity_offset == [0.0] * 6  # another
    assert "frame_rate" in dir(sc.sensor)
    assert {"rhc", "weights", "camera", "sensor"} <= set(dir(sc))
    assert sc.steps == 750
    assert sc.path == LABEL


def test_changes_are_checked_and_kept(sc: pvfc.Scenario) -> None:
    sc.rhc.horizon = 0.4
    assert sc["rhc.horizon"] == 0.4
    sc["weights.rho"] = 2
    assert sc.weights.rho == 2.0 and isinstance(sc.weights.rho, float)
    sc.sensor.noise_std = np.float64(0.5)
    assert sc.sensor.noise_std == 0.5
    sc.weights.r = np.full(12, 3.0)
    assert sc.weights.r == [3.0] * 12
    sc["camera.points[0]"] = (0.06, 0.05, 0.0)
    assert sc.camera.points[0] == [0.06, 0.05, 0.0]
    sc.sensor.frame_rate = 100
    assert sc.sensor.frame_rate == 100.0
    sc.sensor.frame_rate = None
    assert sc.sensor.frame_rate is None
    sc.controller.law = "passivity"
    assert sc.controller.law == "passivity"
    sc.update({"time.dt": 0.001, "rhc.zeta": 1000.0})
    assert sc.time.dt == 0.001 and sc.steps == 1500


def test_a_rejected_change_is_the_cli_message_and_changes_nothing(sc: pvfc.Scenario) -> None:
    before = sc.to_toml()
    with pytest.raises(pvfc.ScenarioError) as e:
        sc.rhc.horizon = -1
    assert str(e.value) == f"{LABEL}: rhc.horizon = -1: must be finite and > 0"
    assert isinstance(e.value, ValueError)
    assert (e.value.key, e.value.value, e.value.reason) == (
        "rhc.horizon",
        "-1",
        "must be finite and > 0",
    )
    assert e.value.line is None and e.value.path == LABEL
    assert sc.to_toml() == before
    # A problem check (a weight's sign, a planner gain) gives its parts the same way, and
    # its message has the same form.
    with pytest.raises(pvfc.ScenarioError) as e:
        sc.weights.rho = -1
    assert str(e.value) == f"{LABEL}: weights.rho = -1: must be positive"
    assert (e.value.key, e.value.value, e.value.reason) == ("weights.rho", "-1", "must be positive")
    with pytest.raises(pvfc.ScenarioError) as e:
        sc.update({"planner.ks": [1.0, 1.0, -0.1, 1.0, 1.0, 1.0, 1.0, 1.0], "weights.rho": -2})
    assert e.value.key == "weights.rho" and e.value.value == "-2"
    assert len(e.value.errors) == 2 and e.value.reason == "; ".join(e.value.errors)
    assert sc.to_toml() == before

    with pytest.raises(pvfc.ScenarioError, match=r"rhc\.n = 10\.5: must be a whole number$"):
        sc.rhc.n = 10.5
    with pytest.raises(pvfc.ScenarioError, match=r"sensor\.bogus: unknown field `bogus`, expected one of `noise_std`"):
        sc.sensor.bogus = 1
    with pytest.raises(pvfc.ScenarioError, match=r"weights\.r.*invalid length 3"):
        sc.weights.r = [1.0, 2.0, 3.0]
    with pytest.raises(pvfc.ScenarioError, match=r"weights\.r = .*13 elements where 12 are expected"):
        sc.weights.r = [1.0] * 13
    with pytest.raises(pvfc.ScenarioError, match=r'controller\.law = "mpc": unknown variant `mpc`, expected `passivity` or `rhc`'):
        sc.controller.law = "mpc"
    with pytest.raises(pvfc.ScenarioError, match=r"rhc\.horizon: missing"):
        del sc.rhc.horizon
    with pytest.raises(pvfc.ScenarioError, match=r"time\.duration = 1\.5: is 750\.5 control periods|time\.dt = 0\.001998"):
        sc.time.dt = 0.001998
    # A check across keys: the change is valid only with another one, so update() takes both.
    with pytest.raises(pvfc.ScenarioError, match=r"sensor\.frame_rate = 1000: exceeds 1/time\.dt = 500"):
        sc.sensor.frame_rate = 1000
    sc.update({"sensor.frame_rate": 1000, "time.dt": 0.001, "rhc.zeta": 1000.0})
    assert sc.sensor.frame_rate == 1000.0
    with pytest.raises(pvfc.ScenarioError):
        sc.update({"time.dt": 0.002, "rhc.horizon": 0.5})  # frame_rate is now too high
    assert sc.time.dt == 0.001 and sc.rhc.horizon == 0.04


def test_problem_checks_raise_with_every_error(sc: pvfc.Scenario) -> None:
    with pytest.raises(pvfc.ScenarioError) as e:
        sc.camera.points = [[0.05, 0.05, 0.0]]
    assert e.value.errors and "camera.points" in str(e.value)
    assert sc.camera.points[0] == [0.05, 0.05, 0.0] and len(sc.camera.points) == 4


def test_unknown_keys_read_as_errors(sc: pvfc.Scenario) -> None:
    with pytest.raises(AttributeError):
        sc.sensor.bogus
    with pytest.raises(KeyError):
        sc["rhc.nope"]
    with pytest.raises(KeyError):
        sc["camera.points[9]"]
    with pytest.raises(KeyError):
        sc["rhc..horizon"]
    assert sc.get("rhc.nope", 5) == 5
    assert sc.get("sensor.frame_rate", 30) == 30


def test_a_key_of_thousands_of_names_is_a_key_error(sc: pvfc.Scenario) -> None:
    """A key path of 20 000 names nested a table per name, whose writing, reading and
    freeing recursed per level: the interpreter aborted with a stack overflow. It is a
    KeyError naming the count now, for reading, setting and updating alike."""
    key = ".".join(["a"] * 20_000)
    match = "names and indices; a scenario key has at most 32"
    with pytest.raises(KeyError, match=match):
        sc[key]
    with pytest.raises(KeyError, match=match):
        sc[key] = 1
    with pytest.raises(KeyError, match=match):
        sc.update({key: 1})
    with pytest.raises(KeyError, match=match):
        sc["weights"]["q" + "[0]" * 20_000] = 1
    assert sc.get(key, 5) == 5
    assert sc.weights.rho == 1.0


def test_copies_round_trips_and_pickles(sc: pvfc.Scenario) -> None:
    other = sc.copy()
    other.rhc.horizon = 1.0
    assert sc.rhc.horizon == 0.04
    assert copy.deepcopy(sc) == sc
    assert pvfc.Scenario.from_toml(sc.to_toml()) == sc
    assert pvfc.Scenario.from_dict(sc.to_dict()) == sc
    back = pickle.loads(pickle.dumps(other))
    assert back == other and back.rhc.horizon == 1.0 and back.path == LABEL
    assert sc.rhc == sc.rhc.to_dict() and sc.rhc != other.rhc


def test_a_seed_beyond_a_toml_integer_reads_edits_writes_and_runs(cli, tmp_path: Path) -> None:
    """A noise seed above 2^63 - 1 (half of the files `pvfc sweep --sample` writes): shown
    as the file's everywhere, kept through edits, copies, pickles and the TOML text, and run
    with its noise as `pvfc simulate` runs the file."""
    text = (SCENARIOS / "paper-experiment.toml").read_text()
    assert "\nseed = 2013 " in text
    big = 2**64 - 1
    path = tmp_path / "big-seed.toml"
    path.write_text(text.replace("\nseed = 2013 ", f"\nseed = {big} "))
    sc = pvfc.load_scenario(path)
    assert sc.sensor.seed == big and sc["sensor.seed"] == big
    assert sc.to_dict()["sensor"]["seed"] == big
    assert sc.sensor.to_dict()["seed"] == big and dict(sc.sensor.items())["seed"] == big
    sc.rhc.horizon = 0.1  # an edit elsewhere keeps the seed
    assert sc.sensor.seed == big
    assert pvfc.Scenario.from_toml(sc.to_toml()) == sc
    assert pvfc.Scenario.from_dict(sc.to_dict()) == sc
    assert pickle.loads(pickle.dumps(sc)) == sc and sc.copy() == sc
    assert f"seed = {big}" in sc.to_toml()
    sc.sensor.seed = 7  # a seed the document holds replaces it
    assert sc.sensor.seed == 7 and sc.to_dict()["sensor"]["seed"] == 7
    sc.sensor.seed = 2**63 - 1
    assert sc.sensor.seed == 2**63 - 1
    # Run with its noise: the CLI's numbers, and others than another seed's.
    run = pvfc.simulate(pvfc.load_scenario(path), duration=0.2)
    expected = cli.simulate(path, tmp_path / "out", "--duration", "0.2")
    assert run.summary["final_position_error"] == expected["final_position_error"]
    other = pvfc.load_scenario(path)
    other.sensor.seed = 7
    assert pvfc.simulate(other, duration=0.2).summary["final_position_error"] != (
        run.summary["final_position_error"]
    )


def test_a_seed_beyond_a_toml_integer_is_set_from_python_as_the_cli_takes_it(cli, tmp_path: Path) -> None:
    """`simulate(seed=2**64 - 1)` runs as `pvfc simulate --seed 18446744073709551615` (it was
    refused: "sensor.seed: integer ... does not fit a TOML integer"), and the seed is set
    by attribute, key and update, from a Python or a NumPy integer; the last edit of the
    seed wins; a number beyond 2^64 - 1 is still refused and changes nothing."""
    big = 2**64 - 1
    path = SCENARIOS / "paper-experiment.toml"
    run = pvfc.simulate(path, seed=big, duration=0.2)
    expected = cli.simulate(path, tmp_path / "out", "--seed", str(big), "--duration", "0.2")
    assert run.summary["seed"] == big
    assert run.summary["final_position_error"] == expected["final_position_error"]
    assert pvfc.simulate(path, seed=7, duration=0.2).summary["final_position_error"] != (
        run.summary["final_position_error"]
    )
    sc = pvfc.load_scenario(path)
    sc.sensor.seed = big
    assert sc.sensor.seed == big and f"seed = {big}" in sc.to_toml()
    assert pickle.loads(pickle.dumps(sc)) == sc
    sc["sensor.seed"] = np.uint64(2**63)
    assert sc["sensor.seed"] == 2**63
    sc.update({"sensor.seed": big, "sensor": {"seed": 5}})
    assert sc.sensor.seed == 5
    sc.update({"sensor": {"seed": 5}, "sensor.seed": big})
    assert sc.sensor.seed == big
    with pytest.raises(ValueError, match=r"sensor\.seed"):
        sc.sensor.seed = 2**64
    assert sc.sensor.seed == big


def test_builtin_scenarios_equal_the_files() -> None:
    assert sorted(pvfc.BUILTIN_SCENARIOS) == sorted(p.stem for p in SCENARIOS.glob("*.toml"))
    for name in pvfc.BUILTIN_SCENARIOS:
        assert pvfc.builtin_scenario(name) == pvfc.load_scenario(SCENARIOS / f"{name}.toml")
    with pytest.raises(KeyError, match="paper-simulation"):
        pvfc.builtin_scenario("nope")


# Edits of the paper's file, each rejected by the program; the package must say the same.
BAD_FILES = {
    "unknown-key": ("seed = 1\n", "seed = 1\nbogus = 2\n"),
    "negative-horizon": ("horizon = 0.04 ", "horizon = -1 "),
    "float-count": ("n = 10 ", "n = 10.0 "),
    "missing-key": ("rho = 1.0\n", ""),
    "long-array": ("intrinsics = [1000.0, 1000.0]", "intrinsics = [1000.0, 1000.0, 5.0]"),
    "syntax": ("[time]", "[time"),
    "whole-periods": ("duration = 1.5 ", "duration = 1.5003 "),
    "validation": ("[0.05, -0.05, 0.05],", ""),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_bad_files_fail_as_in_the_cli(cli, tmp_path: Path, case: str) -> None:
    old, new = BAD_FILES[case]
    text = PAPER.read_text()
    assert old in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(old, new, 1))
    expected = cli.error("simulate", str(path), "--out", str(tmp_path / "out"))
    with pytest.raises(pvfc.ScenarioError) as e:
        pvfc.load_scenario(path)
    assert str(e.value) == expected
    if e.value.line is not None:
        assert expected.startswith(f"{path}:{e.value.line}:{e.value.column}: ")


def test_unreadable_files(tmp_path: Path) -> None:
    with pytest.raises(pvfc.ScenarioError, match="cannot read"):
        pvfc.load_scenario(tmp_path / "missing.toml")
    with pytest.raises(pvfc.ScenarioError, match="not a regular file"):
        pvfc.load_scenario(tmp_path)


def test_update_merges_a_dict_into_its_table(sc: pvfc.Scenario) -> None:
    """`update(rhc={...})` changes the keys named and keeps the others, as
    `update({"rhc.horizon": ...})` does; assigning a dict to a table replaces it."""
    rhc = sc.rhc.to_dict()
    sc.update(rhc={"horizon": 0.2})
    assert sc.rhc.to_dict() == {**rhc, "horizon": 0.2}
    sc.update({"rhc": {"horizon": 0.3, "zeta": 400.0}, "camera": {"fov": {"x_max": 250.0}}})
    assert sc.rhc.to_dict() == {**rhc, "horizon": 0.3, "zeta": 400.0}
    assert sc.camera.fov.x_max == 250.0 and sc.camera.fov.x_min == -240.0
    # None in the dict omits that key, as anywhere else.
    sc.update(sensor={"frame_rate": 100.0})
    assert sc.sensor.frame_rate == 100.0
    sc.update(sensor={"frame_rate": None})
    assert sc.sensor.frame_rate is None
    # A section of another scenario merges too.
    other = sc.copy()
    other.rhc.horizon = 0.5
    sc.update(rhc=other.rhc)
    assert sc.rhc == other.rhc
    # Assignment replaces the whole table, so a partial dict is missing keys.
    with pytest.raises(pvfc.ScenarioError, match=r"rhc\.\w+: missing"):
        sc.rhc = {"horizon": 0.2}
    assert sc.rhc.horizon == 0.5


@pytest.mark.parametrize(
    "changes, message",
    [
        (5, r"^changes: expected a mapping of dotted keys to values \(a dict\), got int$"),
        ("rhc.horizon", r"^changes: expected a mapping of dotted keys to values \(a dict\), got str$"),
        ([("rhc.horizon", 0.2)], r"^changes: expected a mapping of dotted keys to values \(a dict\), got list$"),
        ({1: 0.2}, r"^changes: keys are dotted names \(str\), got int 1$"),
        ({"rhc.horizon": 0.2, b"rhc.n": 5}, r"^changes: keys are dotted names \(str\), got bytes b'rhc\.n'$"),
    ],
    ids=["int", "str", "pairs", "int-key", "bytes-key"],
)
def test_update_refuses_what_is_no_mapping_of_keys_by_name(sc: pvfc.Scenario, changes, message) -> None:
    before = sc.to_dict()
    with pytest.raises(TypeError, match=message):
        sc.update(changes)
    assert sc.to_dict() == before


def test_a_scenario_iterates_over_its_top_level_keys(sc: pvfc.Scenario) -> None:
    # Without __iter__, `for k in sc` asked sc[0] (the sequence protocol) and failed with
    # "'int' object is not an instance of 'str'".
    keys = sc.keys()
    assert "rhc" in keys and "weights" in keys
    assert list(sc) == keys
    assert len(sc) == len(keys)
    assert {k: sc[k] for k in sc}["rhc"]["horizon"] == sc.rhc.horizon
    del sc["sweep"]
    assert "sweep" not in list(sc) and len(sc) == len(keys) - 1


LONE_SURROGATE = "\ud800"


@pytest.mark.parametrize(
    "call, error, message",
    [
        (lambda sc: sc[LONE_SURROGATE], ValueError, r"^key: '\\ud800': not valid Unicode text \(it holds a lone surrogate\)"),
        (lambda sc: sc.__setitem__(LONE_SURROGATE, 1), ValueError, r"^key: '\\ud800': not valid Unicode"),
        (lambda sc: sc.__delitem__(LONE_SURROGATE), ValueError, r"^key: '\\ud800': not valid Unicode"),
        (lambda sc: LONE_SURROGATE in sc, ValueError, r"^key: '\\ud800': not valid Unicode"),
        (lambda sc: sc.rhc[LONE_SURROGATE], ValueError, r"^key: '\\ud800': not valid Unicode"),
        (lambda sc: LONE_SURROGATE in sc.rhc, ValueError, r"^key: '\\ud800': not valid Unicode"),
        (lambda sc: sc.update({LONE_SURROGATE: 1}), ValueError, r"^changes: a key: '\\ud800': not valid Unicode"),
        (lambda sc: sc.update({"rhc": {LONE_SURROGATE: 1}}), ValueError, r"^rhc: a key: '\\ud800': not valid Unicode"),
        (lambda sc: sc.update({"name": "a" + LONE_SURROGATE}), ValueError, r"^name: 'a\\ud800': not valid Unicode"),
        (lambda sc: sc.__setitem__("sweep.seed", [LONE_SURROGATE]), ValueError, r"^sweep\.seed\[0\]: '\\ud800': not valid Unicode"),
        (lambda sc: sc[5], TypeError, r"^key: expected a dotted name \(a str\), got int 5"),
        (lambda sc: sc.rhc[None], TypeError, r"^key: expected a dotted name \(a str\), got NoneType None"),
    ],
    ids=["get", "set", "del", "in", "section-get", "section-in", "update-key", "nested-key", "value", "list-item", "int-key", "none-key"],
)
def test_a_key_or_text_python_allows_and_no_file_can_hold_is_refused_by_name(sc: pvfc.Scenario, call, error, message) -> None:
    # A lone surrogate is a legal Python str that UTF-8 cannot encode: PyO3's own
    # conversion raised a bare UnicodeEncodeError naming no key, and update() called it
    # "keys are dotted names (str), got str".
    before = sc.to_dict()
    with pytest.raises(error, match=message) as caught:
        call(sc)
    assert not isinstance(caught.value, UnicodeError)
    assert "\n" not in str(caught.value)
    assert sc.to_dict() == before
