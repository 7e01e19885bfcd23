"""The kinds of measurement, one module each, and their registry.

:data:`KINDS` maps a kind's name (the value of :attr:`Measurements.kind`) to its
:class:`~poecal.data.kinds.base.MeasurementKind`: :data:`~poecal.data.kinds.pose.POSE`
(full tool poses), :data:`~poecal.data.kinds.position.POSITION` (marker positions) and
:data:`~poecal.data.kinds.pixel.PIXEL` (image points: pixels of target points).
The solver and the file formats ask these objects; a new kind is a module here and an
entry in :data:`KINDS`.
"""

from __future__ import annotations

from types import MappingProxyType

from poecal.data.kinds.base import MeasurementKind
from poecal.data.kinds.pixel import PIXEL
from poecal.data.kinds.pose import POSE
from poecal.data.kinds.position import POSITION
from poecal.errors import DataError

__all__ = ["KINDS", "kind_of", "MeasurementKind", "POSE", "POSITION", "PIXEL"]

#: Every measurement kind by name (immutable; a file's kind is the first whose
#: ``csv_selects`` columns it has, else the one without such columns).
KINDS: MappingProxyType[str, MeasurementKind] = MappingProxyType(
    {k.name: k for k in (POSE, POSITION, PIXEL)})


def kind_of(name: object, source: str | None = None) -> MeasurementKind:
    """The kind named ``name``, else a DataError (naming the data file ``source``)."""
    kind = KINDS.get(name) if isinstance(name, str) else None
    if kind is None:
        raise DataError(f"unknown measurement kind {name!r}", source=source)
    return kind
