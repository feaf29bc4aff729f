"""The example scripts run and write their figures."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from conftest import REPO


def run_example(name: str, folder: Path, *args: str) -> str:
    """Runs `python/examples/NAME` from `folder` (not the repository's) and returns what it
    printed, after checking that it succeeded."""
    p = subprocess.run(
        [sys.executable, str(REPO / "python" / "examples" / name), *args],
        cwd=str(folder),
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 0, p.stderr
    return p.stdout


def test_figure5_example(tmp_path: Path) -> None:
    """Run from a folder other than the repository's: with no --scenario the example uses
    the built-in copy of the paper's scenario, not a path relative to the working folder."""
    pytest.importorskip("matplotlib")
    out = tmp_path / "figure5.png"
    stdout = run_example("figure5.py", tmp_path, "--out", str(out))
    assert out.stat().st_size > 10_000
    assert "max |eta| 0.834 with the planner, 1.085 with the constant target" in stdout


def test_depth_weight_example(tmp_path: Path) -> None:
    """The study of the depth weight: the larger q_dz, the smaller the depth error, both
    integrated over the run and at its end, while the paper's cost (29), which does not
    weigh depth on its own, grows; with q_dz = 0 the run is the paper model's."""
    pytest.importorskip("matplotlib")
    out = tmp_path / "depth.png"
    stdout = run_example("depth_weight.py", tmp_path, "--q-dz", "0", "100", "1000", "--out", str(out))
    assert out.stat().st_size > 10_000
    rows = [line.split() for line in stdout.splitlines()[1:] if line.split()[0].replace(".", "").isdigit()]
    q_dz, integrated, final, _eta, cost = (list(map(float, col)) for col in zip(*rows))
    assert q_dz == [0.0, 100.0, 1000.0]
    assert integrated[0] > integrated[1] > integrated[2]
    assert final[0] > final[1] > final[2]
    assert cost[0] < cost[1] < cost[2]
    # q_dz = 0 is the paper's model: the same cost (29) as a run of it from the same start.
    import pvfc

    paper = pvfc.builtin_scenario("paper-simulation")
    start = [0.2, 0.2, -1.6]
    paper.update({"controller.planner": False, "initial.g_co.p": start, "initial.g_bar.p": start})
    assert cost[0] == pytest.approx(pvfc.simulate(paper).summary["cost_final"], abs=1e-4)
