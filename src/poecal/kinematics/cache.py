"""One caching scheme for quantities derived from an immutable model.

A :class:`~poecal.kinematics.model.RobotModel` never changes, so constants derived
from it (the exponential coefficients of every joint, the labels of its axis
parameters, the rank generic data reach) can be computed once per model object.
The cache holds the model weakly: an entry disappears with its model, so caching
never keeps models (or their data) alive.
"""

from __future__ import annotations

import functools
import weakref
from collections.abc import Callable
from typing import TypeVar

__all__ = ["per_model"]

R = TypeVar("R")


def per_model(fn: Callable[..., R]) -> Callable[..., R]:
    """Cache ``fn(model, *args)`` per model object (weakly) and per hashable ``args``.

    ``fn`` must be a pure function of the model and its arguments; models compare
    by identity (``eq=False``), so a changed copy is a different model.
    """
    cache: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()

    @functools.wraps(fn)
    def cached(model, *args):
        entries = cache.get(model)
        if entries is None:
            entries = cache.setdefault(model, {})
        try:
            return entries[args]
        except KeyError:
            value = entries[args] = fn(model, *args)
            return value

    return cached
