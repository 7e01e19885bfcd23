"""The link pairs an SRDF (MoveIt's semantic robot description) says never to check.

Only ``<disable_collisions link1="A" link2="B" reason="..."/>`` elements (children of
``<robot>``) are read; groups, states and everything else are MoveIt's business.  Each
gives the pair ``(A, B)``; the ``reason`` (``Adjacent``, ``Never``, ``Default``...) does
not matter.  Every malformed file or element is a one-line
:class:`~poecal.errors.ModelError` naming the file and the line.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections.abc import Sequence

from poecal.errors import ModelError
from poecal.io.source import read_bytes

__all__ = ["srdf_disabled_pairs"]


def _lines(data: bytes) -> list[int]:
    """The line of each ``<disable_collisions`` tag, in order (``ET`` keeps no lines)."""
    out, line = [], 1
    for chunk in data.split(b"<disable_collisions")[:-1]:
        line += chunk.count(b"\n")
        out.append(line)
    return out


def srdf_disabled_pairs(path: str | os.PathLike, links: Sequence[str] | None = None
                        ) -> tuple[tuple[str, str], ...]:
    """The ``(link1, link2)`` of every ``<disable_collisions>`` of the SRDF ``path``, in
    file order; with ``links`` (the URDF's), a pair naming another link is an error."""
    source = os.fspath(path)
    data = read_bytes(path, ModelError, what="an SRDF file")
    try:
        root = ET.fromstring(data)
    except ET.ParseError as e:
        line = e.position[0] if getattr(e, "position", None) else None
        raise ModelError(f"invalid XML: {e}", source=source,
                         where=f"line {line}" if line else None) from None
    if root.tag != "robot":
        raise ModelError(f"not an SRDF: the root element is <{root.tag}>, expected <robot>",
                         source=source)
    known = None if links is None else set(links)
    elements = root.findall("disable_collisions")
    lines = _lines(data)
    out = []
    for k, el in enumerate(elements):
        where = f"line {lines[k]}" if len(lines) == len(elements) else None
        a, b = el.get("link1"), el.get("link2")
        if not a or not b:
            raise ModelError("<disable_collisions> needs link1=\"...\" and link2=\"...\"",
                             source=source, where=where)
        for name in (a, b):
            if known is not None and name not in known:
                raise ModelError(f"the link {name!r} is not a link of the URDF",
                                 source=source, where=where)
        out.append((a, b))
    return tuple(out)
