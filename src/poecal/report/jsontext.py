"""The summary's JSON text, written in bulk: the layout of ``json.dumps(indent=2)``.

A summary of 100,000 poses holds about 1.2 million per-reading numbers (joint
readings, errors before and after).  Walked one Python object at a time -- first
to turn numpy values into plain ones, then by :mod:`json`'s indenting encoder,
which formats every float with ``repr`` -- they cost several times the whole
calibration.  Here both steps work on whole lists instead:

* :func:`to_jsonable` converts a numeric ``ndarray`` with one ``tolist()`` (NaN and
  infinity become ``None`` through one vectorized mask), and recognises a list (or a
  list of lists) of plain finite numbers with a C-speed type and sum check, so it
  copies it without a per-element Python call;
* :func:`dumps` writes the structure (dicts, strings, short or mixed lists) as
  ``json.dumps(indent=2, allow_nan=False)`` does, character for character, and hands
  every list of numbers (or list of such lists) whole to orjson, whose float writer
  gives the shortest decimal that reads back to the same double.  Only the
  spelling of some numbers differs from Python's ``repr`` (``0.00001`` for
  ``1e-05``, ``1.5e-7`` for ``1.5e-07``); ``json.loads`` of the text gives the same
  values, bit for bit, and ``json.dumps(json.loads(text), indent=2)`` the old text.

A list orjson refuses (an integer beyond 64 bits) takes the per-element path.
"""

from __future__ import annotations

import itertools
import json
import math
from typing import Any

import numpy as np
import orjson

__all__ = ["to_jsonable", "dumps"]

#: Element types of a plain numeric list (before :func:`to_jsonable`: finite ones).
_SCALARS = frozenset({float, int, bool})
#: Element types of a numeric list :func:`dumps` hands to orjson whole.
_NUMERIC = _SCALARS | {type(None)}
_encode_str = json.encoder.encode_basestring_ascii  # type: ignore[attr-defined]


def _finite_numbers(values: Any) -> bool:
    """Whether an iterable of :data:`_SCALARS` holds only finite numbers.

    One C-level ``sum``: a NaN or an infinity makes the sum non-finite, so a finite
    sum proves every term finite (a sum that overflows only sends a finite list to
    the per-element path, which gives the same result)."""
    try:
        total = sum(values)
    except OverflowError:  # an int too large for a float beside floats
        return False
    return not isinstance(total, float) or math.isfinite(total)


def _plain_numbers(x: list | tuple) -> list | None:
    """A flat list of finite plain numbers as a list (itself, not a copy, if it is
    one already), or None if it is not one."""
    if not set(map(type, x)) <= _SCALARS or not _finite_numbers(x):
        return None
    return x if isinstance(x, list) else list(x)


def _plain_rows(x: list | tuple) -> list | None:
    """A list of lists of finite plain numbers as a list of lists (itself, not a
    copy, if it is one already), or None if it is not one."""
    types = set(map(type, x))
    if not types <= {list, tuple}:
        return None
    if not set(map(type, itertools.chain.from_iterable(x))) <= _SCALARS:
        return None
    if not _finite_numbers(itertools.chain.from_iterable(x)):
        return None
    return x if types == {list} else [list(r) for r in x]


def _array(x: np.ndarray) -> Any:
    kind, size = x.dtype.kind, x.dtype.itemsize
    if x.ndim == 0 or kind not in "biuf" or (kind == "f" and size > 8):
        return to_jsonable(x.tolist())  # scalars, strings, objects, long doubles
    if kind == "f":
        bad = ~np.isfinite(x)
        if bad.any():
            x = x.astype(object)
            x[bad] = None
    return x.tolist()


def to_jsonable(x: Any) -> Any:
    """Plain Python types (dicts with ``str`` keys, lists, numbers, strings, None);
    NaN and infinity become ``None``; numpy arrays and scalars become lists and
    Python numbers, tuples lists.  A list that is plain already (a list of finite
    Python numbers, or a list of such lists) is returned as it is, not copied."""
    if isinstance(x, dict):
        return {str(k): to_jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        if x:
            fast = _plain_numbers(x)
            if fast is None:
                fast = _plain_rows(x)
            if fast is not None:
                return fast
        return [to_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _array(x)
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    return x


def _numeric_block(x: list | tuple, level: int) -> str | None:
    """The indented text of a flat list of plain numbers (or of a list of such
    lists) at indentation ``level``, by orjson (NaN and infinity: ``null``, as
    :func:`to_jsonable` has them); None for anything else, or if orjson refuses it
    (an integer beyond 64 bits)."""
    types = set(map(type, x))
    if not types <= _NUMERIC:
        if not types <= {list, tuple}:
            return None
        if not set(map(type, itertools.chain.from_iterable(x))) <= _NUMERIC:
            return None
    try:
        text = orjson.dumps(x, option=orjson.OPT_INDENT_2).decode("ascii")
    except orjson.JSONEncodeError:
        return None
    return text.replace("\n", "\n" + "  " * level) if level else text


def _scalar(x: Any) -> str:
    """The text of a :func:`to_jsonable` scalar, as :mod:`json` writes it."""
    if isinstance(x, str):
        return _encode_str(x)
    if x is None:
        return "null"
    if x is True:
        return "true"
    if x is False:
        return "false"
    if isinstance(x, int):
        return int.__repr__(x)
    if isinstance(x, float):
        return float.__repr__(x)  # finite: to_jsonable made the others None
    raise TypeError(f"Object of type {type(x).__name__} is not JSON serializable")


def _write(x: Any, level: int, out: list[str]) -> None:
    """Append the text of ``to_jsonable(x)`` to ``out``, converting on the way."""
    if isinstance(x, dict):
        if not x:
            out.append("{}")
            return
        pad = "\n" + "  " * (level + 1)
        sep = "{" + pad
        for k, v in x.items():
            out.append(sep + _encode_str(str(k)) + ": ")
            _write(v, level + 1, out)
            sep = "," + pad
        out.append("\n" + "  " * level + "}")
    elif isinstance(x, (list, tuple)):
        if not x:
            out.append("[]")
            return
        block = _numeric_block(x, level)
        if block is not None:
            out.append(block)
            return
        pad = "\n" + "  " * (level + 1)
        sep = "[" + pad
        for v in x:
            out.append(sep)
            _write(v, level + 1, out)
            sep = "," + pad
        out.append("\n" + "  " * level + "]")
    elif isinstance(x, np.ndarray):
        _write(_array(x), level, out)
    else:
        out.append(_scalar(to_jsonable(x)))


def dumps(x: Any) -> str:
    """Strict JSON text of ``to_jsonable(x)``, indented by 2, without a final newline:
    the layout of ``json.dumps(to_jsonable(x), indent=2, allow_nan=False)``, its
    strings and keys character for character, its numbers the same values (see the
    module's docstring for their spelling)."""
    out: list[str] = []
    _write(x, 0, out)
    return "".join(out)
