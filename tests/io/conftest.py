"""Fixtures of the io tests."""

from __future__ import annotations

import importlib.metadata
from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def erd_robots() -> Path:
    """The ``robots`` folder of the installed example-robot-data package (its URDFs)."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        pytest.fail("example-robot-data (a test dependency) is not installed")
    for f in dist.files or ():
        if f.as_posix().endswith("ur_description/urdf/ur5_robot.urdf"):
            return Path(dist.locate_file(f)).resolve().parents[2]
    pytest.fail("example-robot-data has no URDF files")
