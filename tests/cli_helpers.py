"""Helpers shared by the CLI and report tests."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from poecal.cli.main import main

ROOT = Path(__file__).resolve().parents[1]


@dataclass
class Run:
    code: int
    out: str
    err: str

    @property
    def err_lines(self) -> list[str]:
        return [ln for ln in self.err.splitlines() if ln.strip()]


def run_cli(capsys, *argv: str) -> Run:
    """``main(argv)`` in-process; exit code and captured stdout/stderr."""
    capsys.readouterr()
    code = main([str(a) for a in argv])
    c = capsys.readouterr()
    return Run(code, c.out, c.err)


def run_subprocess(*argv: str, cwd: Path | None = None, timeout: float = 60) -> Run:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    p = subprocess.run([sys.executable, "-m", "poecal", *map(str, argv)], capture_output=True,
                       text=True, cwd=cwd, env=env, timeout=timeout)
    return Run(p.returncode, p.stdout, p.stderr)


def tree(folder: Path) -> dict[str, str]:
    """``{relative path: sha256}`` of every file below ``folder`` (hidden ones too)."""
    return {os.fspath(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}
