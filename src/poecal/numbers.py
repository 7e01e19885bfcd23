"""Numbers for a person: the one formatter of the report, the terminal and the messages.

On the bottom floor (beside :mod:`poecal.errors`), so that every layer formats
through it.  The JSON summary keeps every number at full precision; the HTML report
and the terminal tables read theirs from here, so that no page or table shows
``9.999999999999999e-06``, ``2.64401e-14 mm`` or ``-0 mm``.  The rules:

- a fixed number of significant digits (trailing zeros dropped, as ``%g`` does),
  but never fewer than the integer digits: ``8237``, not ``8.24e+03``;
- outside ``1e-3 <= |x| < 1e6`` a power of ten a reader can read: ``1.34×10⁷``;
- no negative zero;
- lengths and angles in a unit that suits them (``µm`` below 1 mm, ``µrad`` below
  1 mrad), or in the unit a table states; below the round-off floor (1 nm, 1 nrad)
  a length or angle is ``< 1 nm`` / ``< 1 nrad``, and exactly 0 is ``0``.

Units are named by plain codes (``"mm"``, ``"um"``, ``"urad"``...; ``"px"`` for image
points' reprojection errors, which are in pixels already); :data:`SCALE` gives the factor
from the SI value and :func:`unit_text` the printed symbol: ``in_unit(0.438, "px")`` is
``0.438 px``.

Messages (errors, warnings, one-line summaries) write their numbers as they always
have, ``%g`` style (``1.23e+03``): :func:`short` and :func:`short_quantity`, the SI
value scaled by the same :data:`SCALE`.

>>> significant(9.999999999999999e-06)
'1×10⁻⁵'
>>> significant(-0.0), significant(13412345.6), significant(8237.4), significant(0.047068)
('0', '1.34×10⁷', '8237', '0.0471')
>>> length(1e-05), length(0.0104), length(2.64401e-14), length(0.0), length(-3.5e-7)
('10 µm', '10.4 mm', '< 1 nm', '0 mm', '-0.35 µm')
>>> angle(0.0001), angle(0.0123), angle(-1e-12)
('100 µrad', '12.3 mrad', '< 1 nrad')
>>> in_unit(2.64401e-17, "mm"), in_unit(-0.0035594, "mm", 4), in_unit(0.5, "deg")
('0 mm', '-3.559 mm', '28.6°')
>>> decimals(-2.64401e-14 * 1e3, 3), decimals(431.63, 3), decimals(-0.00522542, 3)
('0', '431.63', '-0.005')
>>> vector([0.4521, 2.64401e-14, -0.0050], "mm")
'(452.1, 0, -5) mm'
"""

from __future__ import annotations

import math
from decimal import Decimal

__all__ = ["SCALE", "unit_text", "significant", "decimals", "reading", "in_unit", "length",
           "angle", "vector", "quantity", "signed", "short", "short_quantity", "VECTOR_PLACES",
           "LENGTH_FLOOR_M", "ANGLE_FLOOR_RAD"]

#: Display unit code -> factor from the SI value.
SCALE = {"": 1.0, "1": 1.0, "m": 1.0, "mm": 1e3, "um": 1e6, "nm": 1e9, "rad": 1.0,
         "mrad": 1e3, "urad": 1e6, "nrad": 1e9, "deg": 180.0 / math.pi,
         "urad/(N m)": 1e6, "um/N": 1e6, "s": 1.0, "ms": 1e3, "px": 1.0}
_TEXT = {"um": "µm", "urad": "µrad", "deg": "°", "1": "", "urad/(N m)": "µrad/(N m)",
         "um/N": "µm/N"}
_SUPER = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")

#: Below these a length or an angle is round-off: shown as ``< 1 nm`` / ``< 1 nrad``.
LENGTH_FLOOR_M = 1e-9
ANGLE_FLOOR_RAD = 1e-9  #: rad, as ``LENGTH_FLOOR_M`` (m) for lengths


def unit_text(unit: str) -> str:
    """The printed symbol of a unit code (``"um"`` -> ``"µm"``)."""
    return _TEXT.get(unit, unit)


def _finite_or_text(x: float) -> str | None:
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return None


def significant(x: float, digits: int = 3) -> str:
    """``x`` with ``digits`` significant digits (all integer digits kept), for a reader.

    >>> significant(1.0), significant(271.49), significant(1e-3), significant(5.63e-4)
    ('1', '271', '0.001', '5.63×10⁻⁴')
    >>> significant(float("nan")), significant(1e6), significant(-2.5e-300)
    ('nan', '1×10⁶', '-2.5×10⁻³⁰⁰')
    >>> significant(1.7976931348623157e308), significant(5e-324)
    ('1.8×10³⁰⁸', '4.94×10⁻³²⁴')
    """
    x = float(x)
    bad = _finite_or_text(x)
    if bad is not None:
        return bad
    if x == 0:
        return "0"
    if 10.0 ** (digits - 1) <= abs(x) < 999999.5:  # all integer digits, no decimals
        return decimals(x, 0)
    mant, e = f"{x:.{digits - 1}e}".split("e")  # rounded to the digits shown
    e = int(e)
    if -3 <= e < 6:
        return decimals(float(f"{mant}e{e}"), max(0, digits - 1 - e))
    return f"{decimals(float(mant), digits - 1)}×10{str(e).translate(_SUPER)}"


def decimals(x: float, places: int, strip: bool = True) -> str:
    """``x`` with at most ``places`` decimals, trailing zeros dropped, never ``-0``;
    ``strip=False`` keeps exactly ``places`` decimals (a column of coordinates).

    >>> decimals(1.23456, 2), decimals(-0.0004, 3), decimals(2.0, 3), decimals(-1.5, 0)
    ('1.23', '0', '2', '-2')
    >>> decimals(-0.00004, 4, strip=False), decimals(4.5, 4, strip=False)
    ('0.0000', '4.5000')
    """
    x = float(x)
    bad = _finite_or_text(x)
    if bad is not None:
        return bad
    s = f"{x:.{max(0, places)}f}"
    if s.startswith("-") and not s.strip("-0."):
        s = s[1:]  # a negative number rounded to zero
    if strip and "." in s:
        s = s.rstrip("0").rstrip(".")
    return s


def signed(x: float, places: int, strip: bool = True) -> str:
    """:func:`decimals` with a sign always shown, never ``-0``.

    >>> signed(-0.01, 1), signed(2.25, 1), signed(-3.0, 1), signed(-0.01, 1, strip=False)
    ('+0', '+2.2', '-3', '+0.0')
    """
    s = decimals(x, places, strip)
    return s if s.startswith(("-", "n", "i")) else "+" + s


def _auto(x: float, unit: str) -> str:
    if unit == "length":
        return "um" if abs(x) < 1e-3 else "mm"
    if unit == "angle":
        return "urad" if abs(x) < 1e-3 else "mrad"
    return unit


def _floor(unit: str) -> tuple[float, str] | None:
    if unit in ("m", "mm", "um", "nm", "length"):
        return LENGTH_FLOOR_M, "nm"
    if unit in ("rad", "mrad", "urad", "nrad", "angle"):
        return ANGLE_FLOOR_RAD, "nrad"
    return None


def reading(x: float, unit: str = "", digits: int = 3,
            fixed: bool = False) -> tuple[str, str]:
    """``(number text, unit code)`` of the SI value ``x`` shown in ``unit``.

    ``unit`` is a code of :data:`SCALE`, or ``"length"`` / ``"angle"`` for µm or mm /
    µrad or mrad by size.  A length or angle below the round-off floor is
    ``("< 1", "nm")`` -- or ``("0", unit)`` with ``fixed`` (a table whose unit is
    stated, where a reader compares digits); exactly 0 is ``"0"``.

    >>> reading(1e-05, "length"), reading(1e-12, "mm"), reading(1e-12, "mm", fixed=True)
    (('10', 'um'), ('< 1', 'nm'), ('0', 'mm'))
    """
    x = float(x)
    floor = _floor(unit)
    shown = {"length": "mm", "angle": "mrad"}.get(unit, unit) if x == 0 else _auto(x, unit)
    if floor is not None and 0 < abs(x) < floor[0]:
        if fixed:
            return "0", {"length": "mm", "angle": "mrad"}.get(unit, unit)
        return "< 1", floor[1]
    scaled = x * SCALE[shown]
    if math.isinf(scaled) and math.isfinite(x):  # 1e308 m in mm: exact, not "inf"
        mant, e = f"{Decimal(x) * Decimal(SCALE[shown]):.{digits - 1}e}".split("e")
        return f"{decimals(float(mant), digits - 1)}×10{str(int(e)).translate(_SUPER)}", shown
    return significant(scaled, digits), shown


def quantity(number: str, unit: str) -> str:
    """``"10"`` and ``"um"`` -> ``"10 µm"``; degrees without a space (``"28.6°"``)."""
    u = unit_text(unit)
    if not u:
        return number
    return f"{number}{u}" if u == "°" else f"{number} {u}"


def in_unit(x: float | None, unit: str, digits: int = 3, fixed: bool = True) -> str:
    """``x`` (SI) in the stated ``unit`` with its symbol; ``-`` for None."""
    if x is None:
        return "-"
    return quantity(*reading(x, unit, digits, fixed=fixed))


def length(x: float | None, digits: int = 3) -> str:
    """A length in metres for a reader: µm below 1 mm, else mm; ``< 1 nm`` below 1 nm."""
    return "-" if x is None else quantity(*reading(x, "length", digits))


def angle(x: float | None, digits: int = 3) -> str:
    """An angle in radians for a reader: µrad below 1 mrad, else mrad; ``< 1 nrad``."""
    return "-" if x is None else quantity(*reading(x, "angle", digits))


#: Decimals of a coordinate vector per unit: 1 µm / 1 µrad, and 5 for unit vectors.
VECTOR_PLACES = {"mm": 3, "um": 0, "mrad": 3, "urad": 0, "": 5}


def vector(values, unit: str, places: int | None = None) -> str:
    """A coordinate vector (SI) in one stated unit, fixed decimals: ``(452.1, 0, -5) mm``."""
    p = VECTOR_PLACES.get(unit, 5) if places is None else places
    body = ", ".join(decimals(float(v) * SCALE[unit], p) for v in values)
    u = unit_text(unit)
    return f"({body}) {u}" if u else f"({body})"


def short(x: float, unit: str = "", digits: int = 3, *, sign: bool = False) -> str:
    """The SI value ``x`` in ``unit`` (a code of :data:`SCALE`) as a message writes it:
    ``%g`` with ``digits`` significant digits, a ``+`` on positive numbers with
    ``sign``.  Not :func:`significant`'s reader rules: ``1.23e+03``, ``-0``, ``nan``.

    >>> short(0.0123456, "mm"), short(2.5e-5, "urad", sign=True), short(1234.5)
    ('12.3', '+25', '1.23e+03')
    """
    return f"{x * SCALE[unit]:{'+' if sign else ''}.{digits}g}"


def short_quantity(x: float, unit: str = "", digits: int = 3, *, sign: bool = False) -> str:
    """:func:`short` with the unit's symbol (:func:`quantity`): ``12.3 mm``, ``57.3°``.

    >>> short_quantity(0.0123456, "mm"), short_quantity(1.0, "deg"), short_quantity(3e-3, "ms")
    ('12.3 mm', '57.3°', '3 ms')
    """
    return quantity(short(x, unit, digits, sign=sign), unit)
