"""Checks of the calibration's public functions on a model and measurements.

:class:`Measurements` (and :data:`MIN_SIGMA`, :func:`require_measurements`) live in
:mod:`poecal.data.measurements`, below the file formats; they are importable from
here as before.  The public functions taking a model and measurements check their
argument types (:func:`require_model`, :func:`require_measurements`: a
:class:`TypeError` that says what was expected and how to get it) and that the
data fit the model (joint count, marker indices: a DataError naming the row);
:func:`finite_errors` refuses a model whose predictions are not finite numbers.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Protocol, TypeVar

import numpy as np

from poecal.data.measurements import (
    MIN_SIGMA,
    Kind,
    Measurements,
    require_measurements,
)
from poecal.errors import DataError, IdentifiabilityError, PoecalError
from poecal.kinematics.checks import require_model
from poecal.kinematics.model import RobotModel
from poecal.kinematics.values import MAX_COORDINATE

__all__ = ["Measurements", "Kind", "MIN_SIGMA", "NONFINITE", "require_model",
           "require_measurements", "require_folds", "takes_measurements", "finite_errors",
           "require_options"]

#: The former name of :data:`~poecal.kinematics.values.MAX_COORDINATE` (tests/hostile
#: import it).
MAX_MAGNITUDE = MAX_COORDINATE

#: What a computation that met a NaN or an infinity says (after the row, if known).
NONFINITE = ("the data or the model hold values too large to compute with; check both for "
             "huge or mistyped numbers")


def require_folds(meas: Measurements, k: object) -> int:
    """``k`` if it is an integer from 2 to the number of distinct configurations of
    ``meas`` (folds of a cross-validation grouped by configuration), else an
    IdentifiabilityError."""
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 2:
        raise IdentifiabilityError(f"cross-validation needs an integer k >= 2 folds, got {k!r}")
    n = len(np.unique(meas.q, axis=0)) if len(meas) else 0
    if n < k:
        raise IdentifiabilityError(f"{n} distinct configurations cannot make {k} folds; "
                                   f"choose k from 2 to {n}", source=meas.source)
    return int(k)


def require_options(*, register: object = False, max_iterations: object = 1) -> None:
    """Refuse a ``register`` other than True, False or "auto" and a ``max_iterations``
    that is not a whole number of at least 1 (DataError; TypeError for a wrong type)."""
    if not (isinstance(register, (bool, np.bool_)) or register == "auto"):
        raise DataError(f"register must be True, False or 'auto', got {register!r}")
    if isinstance(max_iterations, bool) or not isinstance(max_iterations, (int, np.integer)):
        raise TypeError(f"max_iterations: expected a whole number, got "
                        f"{type(max_iterations).__name__}")
    if max_iterations < 1:
        raise DataError(f"max_iterations must be at least 1, got {max_iterations}")


F = TypeVar("F", bound=Callable)


def takes_measurements(f: F) -> F:
    """Decorate a public function ``f(model, meas, ...)``: its ``model``, ``meas`` and
    ``holdout`` (if given) are checked (:func:`require_model`,
    :func:`require_measurements`), numpy's floating-point warnings are off inside it
    (a non-finite result is refused where it arises, :func:`finite_errors`), and
    numpy's "did not converge" and scipy's "must not contain infs or NaNs", which NaN or
    infinite values cause, become a DataError (:data:`NONFINITE`)."""

    @functools.wraps(f)
    def checked(*args, **kwargs):
        model = require_model(args[0] if args else kwargs.get("model"))
        meas = require_measurements(args[1] if len(args) > 1 else kwargs.get("meas"),
                                    "meas", model)
        if kwargs.get("holdout") is not None:
            require_measurements(kwargs["holdout"], "holdout", model)
        with np.errstate(all="ignore"):
            try:
                return f(*args, **kwargs)
            except PoecalError:
                raise
            except (np.linalg.LinAlgError, ValueError) as e:
                if not any(s in str(e) for s in ("did not converge", "infs or NaNs")):
                    raise
                raise DataError(f"the model {model.name!r} gives NaN or infinite results on "
                                f"these data: {NONFINITE}",
                                source=meas.source) from None

    return checked  # type: ignore[return-value]


class _Errors(Protocol):
    position: np.ndarray
    rotation: np.ndarray | None


E = TypeVar("E", bound=_Errors)


def finite_errors(errors: E, meas: Measurements, model: RobotModel) -> E:
    """``errors`` (per-row position and rotation errors of ``model`` on ``meas``) if all
    are finite, else a DataError naming the first row that is not (:data:`NONFINITE`)."""
    bad = ~np.isfinite(errors.position)
    if errors.rotation is not None:
        bad |= ~np.isfinite(errors.rotation)
    if not bad.any():
        return errors
    rows = np.flatnonzero(bad)
    raise DataError(f"the model {model.name!r} gives NaN or infinite errors at {rows.size} of "
                    f"the {len(meas)} rows: {NONFINITE}", source=meas.source,
                    where=meas.where(int(rows[0])))
