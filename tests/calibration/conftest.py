"""Shared checks of the calibration tests."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np
import pytest

from poecal.calibration import residuals


def _block_fd_columns(model, meas, blocks, h: float) -> Iterator[tuple[str, np.ndarray]]:
    """``(label, central difference of the residuals)`` per parameter of ``blocks``, each
    perturbed through its own block's retraction."""
    for b in blocks:
        for k in range(b.size):
            d = np.zeros(b.size)
            d[k] = h
            rp = residuals(b.apply(model, d), meas, (), jacobian=False).r
            rm = residuals(b.apply(model, -d), meas, (), jacobian=False).r
            yield f"{b.name}: {b.labels[k]}", (rp - rm) / (2 * h)


@pytest.fixture
def block_fd() -> Callable:
    """``block_fd(model, meas, blocks, h)``: the residual Jacobian's columns by central
    differences through each block's retraction, as ``[(label, column), ...]``."""
    return lambda model, meas, blocks, h: list(_block_fd_columns(model, meas, blocks, h))
