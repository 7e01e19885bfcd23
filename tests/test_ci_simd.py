"""The CI's second SIMD path: `.ci/simd_features.py` names features numpy really dispatches to
on this CPU, and numpy started with them in NPY_DISABLE_CPU_FEATURES really runs without them."""

from __future__ import annotations

import os
import subprocess
import sys

_PROBE = ("from numpy._core import _multiarray_umath as u; "
          "print(' '.join(k for k in u.__cpu_dispatch__ if u.__cpu_features__.get(k)))")


def _run(args: list[str], env: dict[str, str] | None = None) -> list[str]:
    return subprocess.run([sys.executable, *args], capture_output=True, text=True,
                          check=True, env={**os.environ, **(env or {})}).stdout.split()


def test_simd_features_are_the_dispatched_ones_and_can_be_disabled(root):
    listed = _run([str(root / ".ci" / "simd_features.py")])
    assert listed == _run(["-c", _PROBE])  # the same list as numpy's own tables
    if listed:  # on a baseline-only CPU there is no second path to switch to
        assert _run(["-c", _PROBE], {"NPY_DISABLE_CPU_FEATURES": " ".join(listed)}) == []
