"""The checks at the public boundary: every argument a caller of the Python API passes.

One rule for every public function, so that a mistake is reported where it is made
and in the caller's words, not as an ``AttributeError`` three calls deeper or, worse,
a plausible answer (``sigmas=None`` once planned as if the noise were 1 m):

* an object of the wrong kind (a model's file name where a :class:`RobotModel` goes,
  an ``int`` where a ``numpy.random.Generator`` goes) is a :class:`TypeError`
  ``"ARG: expected WHAT, got TYPE ('VALUE'); HOW TO GET ONE"`` (:func:`type_error`:
  the value of a short string or path, and for a file's name the call that reads it,
  :func:`file_hint`: ``load it with poecal.load_any_model('builtin:ur10')``);
* the right kind with a wrong value (a count below its least value, an array of
  the wrong shape, NaN) is a :class:`~poecal.errors.DataError` (a ``ValueError``)
  whose ``where`` is the argument's name, ``"ARG: PROBLEM"`` -- the command line maps
  ``where`` to the option that set it.

The checks of poecal's own classes live beside them and use :func:`require_type`:
``require_measurements`` (:mod:`poecal.data.measurements`) and
``require_sigmas`` (:mod:`poecal.calibration.identification.residuals`).  Joint tables are
:func:`~poecal.kinematics.fk.check_joints` (shape) and
:func:`~poecal.kinematics.values.first_bad_value` (finite, at most 1e6).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence

import numpy as np

from poecal.errors import DataError
from poecal.kinematics.model import RobotModel
from poecal.kinematics.values import MAX_COORDINATE, first_bad_value

__all__ = ["example", "file_hint", "type_error", "require_type", "require_model", "require_rng",
           "require_count", "require_real", "require_number", "require_choice", "require_names",
           "require_array", "MODEL_HINT"]

#: How to get a model, for any argument that takes one.
MODEL_HINT = "load one with poecal.robots.load(...) or poecal.load_any_model(...)"

_SHOWN = 40  # the longest string value a message repeats


def example(obj: object) -> str:
    """A string or path ``obj`` as it would go into a call (``'cands.csv'``, cut at 40
    characters), else ``"path"``: for the hint that shows how to read the file it names."""
    if isinstance(obj, (str, os.PathLike)):
        text = os.fspath(obj)
        if isinstance(text, str) and len(text) <= _SHOWN and text.isprintable():
            return repr(text)
    return "path"


def file_hint(obj: object, read: str) -> str:
    """For a string or path ``obj`` (a file's name where its contents go): the call that
    reads it, ``read`` with ``{}`` for the file (``"read it with poecal.load_joints({},
    model)"``); else ``""``."""
    return read.format(example(obj)) if isinstance(obj, (str, os.PathLike)) else ""


def type_error(obj: object, arg: str, expected: str, hint: str = "") -> TypeError:
    """The TypeError ``"ARG: expected EXPECTED, got TYPE ('VALUE'); HINT"`` (the value
    for a string or path, when short enough to repeat)."""
    shown = example(obj) if isinstance(obj, (str, os.PathLike)) else "path"
    return TypeError(f"{arg}: expected {expected}, got {type(obj).__name__}"
                     + (f" ({shown})" if shown != "path" else "")
                     + (f"; {hint}" if hint else ""))


def require_type(obj: object, cls: type | tuple[type, ...], arg: str, expected: str,
                 hint: str = "", *, optional: bool = False):
    """``obj`` if it is an instance of ``cls`` (or None, if ``optional``), else a
    TypeError (:func:`type_error`)."""
    if (optional and obj is None) or isinstance(obj, cls):
        return obj
    raise type_error(obj, arg, expected, hint)


def require_path(obj: object, arg: str = "path") -> str | os.PathLike:
    """``obj`` if it is a file name (a non-empty ``str`` or an ``os.PathLike``), else a
    TypeError naming ``arg`` (an output path of None or a number is a slip, never a file)."""
    if isinstance(obj, os.PathLike) or (isinstance(obj, str) and obj):
        return obj
    raise type_error(obj, arg, "a file name (str or os.PathLike, not empty)")


def require_model(obj: object, arg: str = "model") -> RobotModel:
    """``obj`` if it is a :class:`RobotModel`, else a TypeError saying how to get one (for a
    string or path: the ``load_any_model`` call that loads it; a bare name such as
    ``"ur5"`` as the built-in robot ``"builtin:ur5"``)."""
    if isinstance(obj, RobotModel):  # first: the os.PathLike ABC check costs a microsecond
        return obj
    hint = MODEL_HINT
    if isinstance(obj, (str, os.PathLike)):  # a model's name where the model goes
        name = os.fspath(obj)
        bare = isinstance(name, str) and name.isidentifier()
        hint = file_hint("builtin:" + name if bare else obj,
                         "load it with poecal.load_any_model({})")
    return require_type(obj, RobotModel, arg, "a RobotModel", hint)


def require_rng(obj: object, arg: str = "rng", *, default_seed: int | None = None
                ) -> np.random.Generator:
    """``obj`` if it is a ``numpy.random.Generator``; None is
    ``numpy.random.default_rng(default_seed)`` when a default seed is given.  A seed (an
    ``int``) is refused: one kind of argument, and a Generator the caller keeps using
    draws on where the call stopped."""
    if obj is None and default_seed is not None:
        return np.random.default_rng(default_seed)
    optional = " or None" if default_seed is not None else ""
    return require_type(obj, np.random.Generator, arg, f"a numpy.random.Generator{optional}",
                        "make one with numpy.random.default_rng(seed)")


def require_count(n: object, arg: str, minimum: int = 1, maximum: int | None = None) -> int:
    """``n`` if it is an integer (not a bool) from ``minimum`` to ``maximum``: else a
    TypeError (not an integer) or a DataError naming ``arg``."""
    if isinstance(n, (bool, np.bool_)) or not isinstance(n, (int, np.integer)):
        raise TypeError(f"{arg}: expected an integer, got {type(n).__name__} {n!r}")
    if n < minimum:
        raise DataError(f"must be at least {minimum}, got {n}", where=arg)
    if maximum is not None and n > maximum:
        raise DataError(f"must be at most {maximum}, got {n}", where=arg)
    return int(n)


def require_real(x: object, arg: str, expected: str = "a number") -> float:
    """``x`` as a float if it is a real number (not a bool), any value: else a TypeError
    ``"ARG: expected EXPECTED, got TYPE VALUE"``.  The type half of :func:`require_number`,
    for a caller whose range check words its own message."""
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, float, np.integer,
                                                              np.floating)):
        raise TypeError(f"{arg}: expected {expected}, got {type(x).__name__} {x!r}")
    return float(x)


def require_number(x: object, arg: str, minimum: float = -MAX_COORDINATE,
                   maximum: float = MAX_COORDINATE, *, below: bool = False,
                   unit: str = "") -> float:
    """``x`` as a float if it is a finite real number from ``minimum`` to ``maximum``
    (below ``maximum`` if ``below``): else a TypeError (not a number) or a DataError
    naming ``arg`` and the range, in ``unit``."""
    v = require_real(x, arg)
    upper_ok = v < maximum if below else v <= maximum
    if not (math.isfinite(v) and v >= minimum and upper_ok):
        top = f"below {maximum:g}" if below else f"at most {maximum:g}"
        raise DataError(f"must be a finite number of at least {minimum:g} and {top}"
                        f"{' ' + unit if unit else ''}, got {v:g}", where=arg)
    return v


def require_choice(x: object, arg: str, choices: Sequence[str]) -> str:
    """``x`` if it is one of ``choices``, else a DataError naming ``arg`` and the choices."""
    if isinstance(x, str) and x in choices:
        return x
    raise DataError(f"expected one of {', '.join(map(repr, choices))}, got {x!r}", where=arg)


def require_names(names: object, arg: str = "markers") -> list[str] | None:
    """``names`` as a list of strings, or None: one string is a TypeError (``"smr1"``
    would be the names ``'s'``, ``'m'``, ``'r'``, ``'1'``), and so is anything else that
    is not a sequence of strings."""
    if names is None:
        return None
    if isinstance(names, str):
        raise type_error(names, arg, "a list of names", f"write {names.split(',')!r}")
    if not isinstance(names, (list, tuple, np.ndarray)) or not all(isinstance(n, str)
                                                                 for n in names):
        raise type_error(names, arg, "a list of names")
    return [str(n) for n in names]


def require_array(a: object, arg: str, shape: Sequence[int | None], *, what: str = "numbers",
                  hint: str = "", finite: bool = True) -> np.ndarray:
    """``a`` as a float array (a copy) of ``shape`` (None: any length) with every entry
    finite and at most 1e6 in size (unless not ``finite``: for a caller whose own check
    names the entries in its terms, such as :class:`~poecal.Measurements`).

    A string, a path, a mapping or None is a TypeError (the likely mistake: a file name
    where its contents go; ``hint`` says how to read it); entries that are not numbers,
    another shape, or a NaN, infinite or huge entry a DataError naming ``arg`` (and the
    entry)."""
    dims = ", ".join("m" if d is None else str(d) for d in shape)
    expected = f"an ({dims}) array of {what}"
    if a is None or isinstance(a, (str, bytes, os.PathLike, dict)):
        raise type_error(a, arg, expected, hint)
    try:
        x = np.array(a, dtype=float)
    except (TypeError, ValueError):
        raise DataError(f"expected {expected}, got entries that are not numbers",
                        where=arg) from None
    if x.ndim != len(shape) or any(d is not None and d != s for d, s in zip(shape, x.shape)):
        raise DataError(f"expected {expected}, got shape {x.shape}", where=arg)
    bad = first_bad_value(x.reshape(len(x), -1) if x.ndim > 1 else x.reshape(1, -1)) \
        if finite and x.size else None
    if bad is not None:
        i, j, problem = bad
        raise DataError(f"value {j + 1} is {problem}" if x.ndim > 1 else
                        f"entry {j} is {problem}", where=f"{arg} row {i}" if x.ndim > 1 else arg)
    return x
