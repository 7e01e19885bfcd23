"""Fixtures shared by every test folder: paths, and running the command line.

Reference data are read from ``../shared`` (never copied into the project).
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"


@dataclass
class Run:
    """Exit status and output of one ``poecal`` run."""

    code: int
    out: str
    err: str

    @property
    def err_lines(self) -> list[str]:
        return [ln for ln in self.err.splitlines() if ln.strip()]


@pytest.fixture(scope="session")
def root() -> Path:
    """The project's root folder."""
    return ROOT


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    if not SHARED.is_dir():
        pytest.fail(f"../shared not found at {SHARED}; the tests read reference data from it")
    return SHARED


@pytest.fixture
def cli(capsys) -> Callable[..., Run]:
    """``cli(*argv)``: ``poecal`` run in-process; exit code and captured stdout/stderr."""
    from poecal.cli.main import main

    def run(*argv) -> Run:
        capsys.readouterr()
        code = main([str(a) for a in argv])
        c = capsys.readouterr()
        return Run(code, c.out, c.err)

    return run


@pytest.fixture(scope="session")
def cli_process() -> Callable[..., Run]:
    """``cli_process(*argv, cwd=None, timeout=60)``: ``python -m poecal`` as a child process."""

    def run(*argv, cwd: Path | None = None, timeout: float = 60) -> Run:
        env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
        p = subprocess.run([sys.executable, "-m", "poecal", *map(str, argv)],
                           capture_output=True, text=True, cwd=cwd, env=env, timeout=timeout)
        return Run(p.returncode, p.stdout, p.stderr)

    return run
