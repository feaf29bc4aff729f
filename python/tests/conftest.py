"""Shared fixtures: the repository's paths and the `pvfc` program to compare against.

The comparisons run the program built from the same checkout: `$PVFC_CLI` if set, else
`cargo build -p pvfc-sim --bin pvfc` (a no-op when it is up to date) and the binary in the
target folder. Without either, those tests are skipped with the reason.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path
from typing import Any, Dict, List, Optional

import pytest

REPO = Path(__file__).resolve().parents[2]
SCENARIOS = REPO / "scenarios"
PAPER = SCENARIOS / "paper-simulation.toml"

# Summary fields measured in wall time: they differ between any two runs.
TIMING_FIELDS = ("mean_update_us", "median_update_us", "p99_update_us", "max_update_us")


class Cli:
    """The `pvfc` program."""

    def __init__(self, exe: Path) -> None:
        self.exe = exe

    def run(self, *args: str, cwd: Optional[Path] = None) -> subprocess.CompletedProcess:
        return subprocess.run(
            [str(self.exe), *args],
            cwd=str(cwd or REPO),
            capture_output=True,
            text=True,
            timeout=600,
        )

    def error(self, *args: str) -> str:
        """The one-line error of a failing command, without the `pvfc: error: ` prefix."""
        p = self.run(*args)
        assert p.returncode != 0, p.stdout
        line = p.stderr.strip().splitlines()[-1]
        assert line.startswith("pvfc: error: "), p.stderr
        return line[len("pvfc: error: ") :]

    def simulate(self, scenario: Path, out: Path, *flags: str) -> Dict[str, Any]:
        p = self.run("simulate", str(scenario), "--out", str(out), *flags)
        assert p.returncode == 0, p.stderr
        with open(out / "summary.json") as f:
            return json.load(f)


def _find_cli() -> Optional[Path]:
    given = os.environ.get("PVFC_CLI")
    if given:
        return Path(given)
    cargo = shutil.which("cargo")
    if cargo is None:
        return None
    subprocess.run(
        [cargo, "build", "--quiet", "-p", "pvfc-sim", "--bin", "pvfc"],
        cwd=str(REPO),
        check=True,
        timeout=1800,
    )
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    if not target.is_absolute():
        target = REPO / target
    exe = target / "debug" / "pvfc"
    return exe if exe.exists() else None


@pytest.fixture(scope="session")
def cli() -> Cli:
    exe = _find_cli()
    if exe is None:
        pytest.skip("no pvfc program: set PVFC_CLI or install cargo")
    return Cli(exe)


def strip_timing(summary: Dict[str, Any]) -> Dict[str, Any]:
    return {k: v for k, v in summary.items() if k not in TIMING_FIELDS}


def strip_timing_all(summaries: List[Dict[str, Any]]) -> List[Dict[str, Any]]:
    return [strip_timing(s) for s in summaries]
