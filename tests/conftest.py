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


# -- an independent beam test (issue 20 §3): segment-triangle crossings in numpy ------------
def _as_mesh(shape):
    """A mesh or box as a triangle mesh (a box's 12 triangles, the same pose)."""
    import numpy as np

    from poecal.geometry import Box, Mesh

    if isinstance(shape, Mesh):
        return shape
    assert isinstance(shape, Box), type(shape)
    v = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float) - 0.5
    faces = [[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
             [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]]
    return Mesh(v * np.array(shape.size), np.array(faces), shape.pose)


def _crossings(a, b, mesh, T) -> int:
    """How many triangles of ``mesh`` (posed by ``T @ mesh.pose``) the segment ``a -> b``
    crosses (Moller-Trumbore, numpy): independent of coal."""
    import numpy as np

    mesh = _as_mesh(mesh)
    P = T @ mesh.pose
    v = mesh.vertices @ P[:3, :3].T + P[:3, 3]
    v0, v1, v2 = (v[mesh.faces[:, i]] for i in range(3))
    d = b - a
    e1, e2 = v1 - v0, v2 - v0
    h = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, h)
    ok = np.abs(det) > 1e-15
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = a - v0
    u = inv * np.einsum("ij,ij->i", s, h)
    qv = np.cross(s, e1)
    w = inv * (qv @ d)
    t = inv * np.einsum("ij,ij->i", e2, qv)
    return int(np.sum(ok & (u >= 0) & (w >= 0) & (u + w <= 1) & (t >= 0) & (t <= 1)))


@pytest.fixture(scope="session")
def segment_crossings():
    """``crossings(a, b, shape, T)``: how many triangles of a mesh or box (posed by ``T @
    shape.pose``) the segment ``a -> b`` crosses, computed without coal."""
    return _crossings
