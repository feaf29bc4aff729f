"""The README's example script runs and writes its figure."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from conftest import REPO


def test_figure5_example(tmp_path: Path) -> None:
    """Run from a folder other than the repository's: with no --scenario the example uses
    the built-in copy of the paper's scenario, not a path relative to the working folder."""
    pytest.importorskip("matplotlib")
    out = tmp_path / "figure5.png"
    p = subprocess.run(
        [sys.executable, str(REPO / "python" / "examples" / "figure5.py"), "--out", str(out)],
        cwd=str(tmp_path),
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 0, p.stderr
    assert out.stat().st_size > 10_000
    assert "max |eta| 0.834 with the planner, 1.085 with the constant target" in p.stdout
