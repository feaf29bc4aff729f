"""The type stubs match the extension, and the example type-checks against them."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent


def _mypy(cwd: Path, *args: str) -> subprocess.CompletedProcess:
    pytest.importorskip("mypy")
    return subprocess.run(
        [sys.executable, "-m", *args], capture_output=True, text=True, timeout=600, cwd=str(cwd)
    )


def test_stubs_match_the_extension(tmp_path: Path) -> None:
    # Run elsewhere: stubtest keeps its cache in the working folder. The installed package
    # is the one checked.
    p = _mypy(tmp_path, "mypy.stubtest", "pvfc._native", "--allowlist", str(HERE / "stubtest-allowlist.txt"))
    assert p.returncode == 0, p.stdout + p.stderr


def test_the_example_and_the_package_type_check() -> None:
    p = _mypy(HERE.parent, "mypy", "--no-incremental", "--cache-dir=/dev/null", "--ignore-missing-imports", "pvfc", "examples/figure5.py")
    assert p.returncode == 0, p.stdout + p.stderr
