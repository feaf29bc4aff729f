"""`pvfc.reproduce` against `pvfc reproduce`."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest

import pvfc
from conftest import REPO, SCENARIOS, strip_timing_all


def test_reproduce_writes_what_the_cli_writes(cli, tmp_path: Path, monkeypatch) -> None:
    p = cli.run("reproduce", "--out", str(tmp_path / "cli"))
    assert p.returncode == 0, p.stderr
    monkeypatch.chdir(tmp_path)  # no ./scenarios here: the compiled-in copies are used
    rep = pvfc.reproduce(tmp_path / "py")
    assert Path(rep.out) == tmp_path / "py"
    def listing(d: Path) -> list:
        return sorted(str(f.relative_to(d)) for f in d.rglob("*") if f.is_file())

    cli_files = listing(tmp_path / "cli")
    assert sorted(rep.files) == cli_files
    assert listing(tmp_path / "py") == cli_files
    # The same provenance but for how the call was made and where the scenarios came
    # from: here the copies compiled into the package, byte for byte the shipped files.
    with open(tmp_path / "py" / "provenance.json") as f:
        prov = json.load(f)
    assert prov["command_line"][0] == "pvfc.reproduce"
    assert prov["scenarios_folder"]["chosen"] == "compiled in"
    assert [s["copy"] for s in prov["scenarios"]] == [
        "scenarios/" + n
        for n in ("paper-simulation.toml", "paper-experiment.toml", "coplanar-square.toml", "coplanar-square-hybrid.toml")
    ]
    for s in prov["scenarios"]:
        assert (tmp_path / "py" / s["copy"]).read_bytes() == (SCENARIOS / Path(s["copy"]).name).read_bytes()
        assert s["resolved"] == "(compiled into the program)"
    for name in ("table1.md", "table2.md"):
        assert (tmp_path / "py" / name).read_text() == (tmp_path / "cli" / name).read_text()
    assert rep.table1 == (tmp_path / "cli" / "table1.md").read_text()
    with open(tmp_path / "cli" / "summary.json") as f:
        expected = json.load(f)
    assert len(rep.summaries) == len(expected) == 20
    assert strip_timing_all(rep.summaries) == strip_timing_all(expected)


def test_reproduce_refuses_a_file_as_out(tmp_path: Path) -> None:
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(ValueError, match="exists and is not a folder"):
        pvfc.reproduce(f)
    assert f.read_text() == "x"


def test_reproduce_reports_a_bad_scenario_folder(tmp_path: Path) -> None:
    with pytest.raises(pvfc.ScenarioError, match="paper-simulation.toml: cannot read"):
        pvfc.reproduce(tmp_path / "out", scenarios=tmp_path)
    assert not (tmp_path / "out").exists()


def scenarios_with(tmp_path: Path, file: str, pattern: str, replacement: str) -> Path:
    """A copy of the shipped scenarios under `tmp_path` with the first match of `pattern`
    in `file` replaced (the edit must change the file)."""
    folder = tmp_path / "scenarios"
    shutil.copytree(SCENARIOS, folder)
    edited = folder / file
    text = edited.read_text()
    changed = re.sub(pattern, replacement, text, count=1)
    assert changed != text
    edited.write_text(changed)
    return folder


def test_reproduce_refuses_two_scenarios_of_one_name(tmp_path: Path) -> None:
    # The runs and their CSVs are named by the scenario's name: a second one of the same
    # name would overwrite the first's files.
    folder = scenarios_with(tmp_path, "coplanar-square-hybrid.toml", r'(?m)^name = ".*"$', 'name = "coplanar-square"')
    with pytest.raises(
        ValueError,
        match=r'^scenarios: coplanar-square\.toml and coplanar-square-hybrid\.toml both have name = "coplanar-square"',
    ):
        pvfc.reproduce(tmp_path / "out", scenarios=folder)
    assert not (tmp_path / "out").exists()


def test_reproduce_refuses_runs_it_cannot_keep_in_memory(tmp_path: Path) -> None:
    # reproduce keeps every period of its runs for their CSVs and figures: a simulation of
    # 2000 s (a million periods in each of its runs) is refused before any run, as by the CLI.
    folder = scenarios_with(tmp_path, "paper-simulation.toml", r"(?m)^duration = 1\.5 ", "duration = 2000.0 ")
    with pytest.raises(ValueError, match=r"^scenarios: reproduce keeps every period of its runs in memory.*paper-simulation's .*time\.duration = 2000 s"):
        pvfc.reproduce(tmp_path / "out", scenarios=folder)
    assert not (tmp_path / "out").exists()
