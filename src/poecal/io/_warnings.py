"""Warnings of the io layer (not errors: the input is read, but looks suspicious)."""

from __future__ import annotations

__all__ = ["UnitsWarning", "ExportWarning"]


class UnitsWarning(UserWarning):
    """A column's values look like the wrong unit (degrees in a radians column, ...)."""


class ExportWarning(UserWarning):
    """An export is exact but unwieldy or lossy (DH parameters beyond the reach, ...)."""
