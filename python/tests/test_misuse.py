"""Arguments of the wrong kind, as users pass them: each is refused with a one-line error
that names the argument and what it needed, never a message of Python's or PyO3's own
that names neither (`expected str, bytes or os.PathLike object, not NoneType`)."""

from __future__ import annotations

import pytest

import pvfc
from conftest import PAPER


@pytest.fixture(scope="module")
def paper() -> pvfc.Scenario:
    return pvfc.load_scenario(PAPER)


def _one_line(e: pytest.ExceptionInfo) -> str:
    text = str(e.value)
    assert "\n" not in text, text
    return text


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda sc: pvfc.load_scenario(None), r"^path = None: expected a scenario file's path \(a str or os\.PathLike\), not NoneType$"),
        (lambda sc: pvfc.load_scenario(5), r"^path = 5: expected a scenario file's path"),
        (lambda sc: pvfc.simulate(None), r"^scenario: expected a pvfc\.Scenario or a scenario file's path, got NoneType$"),
        (lambda sc: pvfc.simulate(sc.to_dict()), r"^scenario: expected a pvfc\.Scenario or a scenario file's path, got dict \(pvfc\.Scenario\.from_dict builds one\)$"),
        (lambda sc: pvfc.sweep(str(PAPER), 2), r"^scenario: expected a pvfc\.Scenario \(pvfc\.load_scenario reads a file\), got str$"),
        (lambda sc: pvfc.Controller.from_scenario(None), r"^scenario: expected a pvfc\.Scenario \(pvfc\.load_scenario reads a file\), got NoneType$"),
        (lambda sc: pvfc.Controller.from_scenario(str(PAPER)), r"^scenario: expected a pvfc\.Scenario .*, got str$"),
        (lambda sc: pvfc.sweep(sc.to_dict(), 2), r"^scenario: expected a pvfc\.Scenario \(pvfc\.load_scenario reads a file\), got dict \(pvfc\.Scenario\.from_dict builds one\)$"),
        (lambda sc: pvfc._native.run(None), r"^scenario: expected a pvfc\.Scenario \(pvfc\.load_scenario reads a file\), got NoneType$"),
        (lambda sc: pvfc.reproduce(None), r"^out = None: expected the output folder's path \(a str or os\.PathLike\), not NoneType$"),
        (lambda sc: pvfc.reproduce("out", scenarios=5), r"^scenarios = 5: expected a folder's path"),
    ],
    ids=["load-none", "load-int", "simulate-none", "simulate-dict", "sweep-path", "from-scenario-none", "from-scenario-path", "sweep-dict", "native-run-none", "reproduce-none", "reproduce-scenarios-int"],
)
def test_a_scenario_or_path_argument_of_another_type_is_named(paper, call, message) -> None:
    with pytest.raises(TypeError, match=message) as e:
        call(paper)
    _one_line(e)


@pytest.mark.parametrize(
    "call, error, message",
    [
        (lambda sc: sc.get(5), TypeError, r"^key: expected a dotted name \(a str\), got int 5"),
        (lambda sc: sc.get("\ud800"), ValueError, r"^key: '\\ud800': not valid Unicode text"),
        (lambda sc: sc.rhc.get(None), TypeError, r"^key: expected a dotted name \(a str\), got NoneType None"),
        (lambda sc: sc.rhc.get("\ud800"), ValueError, r"^key: '\\ud800': not valid Unicode text"),
        (lambda sc: pvfc.builtin_scenario(None), TypeError, r"^name: expected a built-in scenario's name \(pvfc\.BUILTIN_SCENARIOS\) \(a str\), got NoneType None"),
        (lambda sc: pvfc.builtin_scenario("\ud800"), ValueError, r"^name: '\\ud800': not valid Unicode text"),
        (lambda sc: pvfc.Scenario.from_toml(None), TypeError, r"^text: expected a scenario file's TOML text \(a str\), got NoneType None"),
        (lambda sc: pvfc.Scenario.from_toml(b"name = 'x'"), TypeError, r"^text: expected .*, got bytes b"),
        (lambda sc: pvfc.Scenario.from_toml(sc.to_toml(), label=5), TypeError, r"^label: expected .*, got int 5"),
        (lambda sc: pvfc.Scenario.from_dict(None), TypeError, r"^data: expected a dict of the scenario file's tables \(as to_dict\(\) returns\), got NoneType$"),
        (lambda sc: pvfc.Scenario.from_dict([1]), TypeError, r"^data: expected a dict .*, got list$"),
    ],
    ids=["get-int", "get-surrogate", "section-get-none", "section-get-surrogate", "builtin-none", "builtin-surrogate", "from-toml-none", "from-toml-bytes", "from-toml-label", "from-dict-none", "from-dict-list"],
)
def test_a_text_argument_of_another_type_is_named(paper, call, error, message) -> None:
    with pytest.raises(error, match=message) as e:
        call(paper)
    _one_line(e)


def test_the_text_arguments_still_take_text(paper) -> None:
    assert paper.get("rhc.horizon") == paper.rhc.get("horizon") == 0.04
    assert paper.get("no.such.key", 7) == 7
    assert pvfc.Scenario.from_toml(paper.to_toml(), label="x.toml").path == "x.toml"
    assert pvfc.Scenario.from_toml(paper.to_toml()).path == "<string>"
    assert pvfc.Scenario.from_dict(paper.to_dict()).path == "<dict>"
    assert pvfc.builtin_scenario("paper-simulation") == paper


@pytest.mark.parametrize(
    "key, value, shown",
    [
        ("weights.rho", {"a": 1}, r"weights\.rho = \{ a = 1 \}: must be a number"),
        ("rhc.horizon", {"x": 0.5, "y": "z"}, r'rhc\.horizon = \{ x = 0\.5, y = "z" \}: must be a number'),
        ("weights.rho", [{"a": 1}], r"weights\.rho = \[\{ a = 1 \}\]: must be a number"),
    ],
    ids=["table", "table-of-two", "array-of-tables"],
)
def test_a_table_given_for_a_value_is_shown_as_given(paper, key, value, shown) -> None:
    """The message shows the table as a file would hold it inline, not the header
    `[weights.rho]` of the text the scenario is checked as."""
    sc = paper.copy()
    with pytest.raises(pvfc.ScenarioError, match=shown) as e:
        sc[key] = value
    assert "[weights.rho]" not in _one_line(e) and sc == paper


@pytest.mark.parametrize(
    "delete, error",
    [
        (lambda sc: delattr(sc.sensor, "frame_rat"), AttributeError),
        (lambda sc: delattr(sc, "bogus"), AttributeError),
        (lambda sc: sc.__delitem__("rhc.bogus"), KeyError),
        (lambda sc: sc.rhc.__delitem__("bogus"), KeyError),
    ],
    ids=["section-attribute", "scenario-attribute", "scenario-item", "section-item"],
)
def test_deleting_a_key_the_schema_does_not_have_is_refused(paper, delete, error) -> None:
    """`del sc.sensor.frame_rat` (a typo) did nothing without a word."""
    sc = paper.copy()
    with pytest.raises(error, match=r"is not a key of the scenario schema"):
        delete(sc)
    assert sc == paper


def test_deleting_an_optional_key_omits_it_once_and_again(paper) -> None:
    sc = paper.copy()
    sc.sensor.frame_rate = 30.0
    del sc.sensor.frame_rate
    assert sc.sensor.frame_rate is None and "frame_rate" not in sc.sensor
    del sc["sensor.frame_rate"]  # already omitted: stays so
    assert sc == paper
    with pytest.raises(pvfc.ScenarioError, match=r"index 9 is past the end"):
        del sc["camera.points[9]"]


@pytest.mark.parametrize(
    "call, error, message",
    [
        (lambda: pvfc.Scenario.load(None), TypeError, r"^path = None: expected a scenario file's path \(a str or os\.PathLike\), not NoneType$"),
        (lambda: pvfc.Scenario.load(5), TypeError, r"^path = 5: expected a scenario file's path"),
        (lambda: pvfc.Scenario.load("\ud800"), ValueError, r"^path = '\\ud800': not a file name \(it holds a lone surrogate\)$"),
        (lambda: pvfc.load_scenario("\ud800"), ValueError, r"^path = '\\ud800': not a file name \(it holds a lone surrogate\)$"),
        (lambda: pvfc.simulate("\ud800"), ValueError, r"^path = '\\ud800': not a file name"),
        (lambda: pvfc.reproduce("\ud800"), ValueError, r"^out = '\\ud800': not a file name \(it holds a lone surrogate\)$"),
    ],
    ids=["load-none", "load-int", "load-surrogate", "load-scenario-surrogate", "simulate-surrogate", "reproduce-surrogate"],
)
def test_a_path_argument_that_is_no_file_name_is_named(call, error, message) -> None:
    with pytest.raises(error, match=message) as e:
        call()
    assert type(e.value) is error  # not UnicodeEncodeError, which names no argument
    _one_line(e)


def test_a_0d_array_is_the_number_it_holds(paper) -> None:
    """`np.array(0.002)` as `dt`, `t` or a count: the number it holds, as a scenario key
    and a controller setting take it, not "must be a real number (s), not ndarray"."""
    import numpy as np

    weights = paper.weights.to_dict()
    a = pvfc.Controller(weights, {"horizon": 0.04}, np.array(0.002))
    b = pvfc.Controller(weights, {"horizon": 0.04}, 0.002)
    assert a.dt == b.dt == 0.002
    x = pvfc.pack_state(np.eye(4), np.eye(4))
    x[:3] = [0.1, -0.05, 0.2]
    np.testing.assert_array_equal(a.update(np.array(0.0), x), b.update(0.0, x))
    np.testing.assert_array_equal(a.update(np.array(0.002), x), b.update(0.002, x))
    assert a.horizon_at(np.array(1)) == b.horizon_at(1)
    r = pvfc.simulate(paper, duration=0.02, keep_every=np.array(5))
    assert r.t.shape == pvfc.simulate(paper, duration=0.02, keep_every=5).t.shape
    # Still refused: a 0-d bool or str array, a 0-d float array for a count, NaN.
    with pytest.raises(TypeError, match=r"^dt = array\(True\): must be a real number \(s\), not ndarray$"):
        pvfc.Controller(weights, {"horizon": 0.04}, np.array(True))
    with pytest.raises(TypeError, match=r"^keep_every = array\(2\.\): must be an integer at least 1, not ndarray$"):
        pvfc.simulate(paper, keep_every=np.array(2.0))
    with pytest.raises(ValueError, match=r"^dt = NaN: must be finite and > 0$"):
        pvfc.Controller(weights, {"horizon": 0.04}, np.array(np.nan))


def test_the_papers_costs_are_refused_as_nan_and_the_scenario_kept(paper) -> None:
    """`reproduce.paper_passivity_cost` and `paper_rhc_costs` took NaN, the only keys that
    did, and such a scenario compared unequal to itself; the loader now refuses a paper's
    cost that is not a finite number >= 0, and the scenario is as it was."""
    import math

    sc = paper.copy()
    for key in ("reproduce.paper_passivity_cost", "reproduce.paper_rhc_costs[1]"):
        with pytest.raises(ValueError, match=r"must be a finite number >= 0$"):
            sc[key] = math.nan
    assert sc == paper and sc == sc
