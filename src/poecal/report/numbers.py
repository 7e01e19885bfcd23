"""The reader's number formats, under the report's name: :mod:`poecal.numbers`.

Defined once, on the bottom floor (every layer's messages format through it); this
name stays for the report's readers and tests that import it here.
"""

from __future__ import annotations

from poecal.numbers import (
    ANGLE_FLOOR_RAD,
    LENGTH_FLOOR_M,
    SCALE,
    VECTOR_PLACES,
    angle,
    decimals,
    in_unit,
    length,
    quantity,
    reading,
    short,
    short_quantity,
    signed,
    significant,
    unit_text,
    vector,
)

__all__ = ["SCALE", "unit_text", "significant", "decimals", "reading", "in_unit", "length",
           "angle", "vector", "quantity", "signed", "short", "short_quantity", "VECTOR_PLACES",
           "LENGTH_FLOOR_M", "ANGLE_FLOOR_RAD"]
