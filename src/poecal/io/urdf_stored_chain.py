"""The chain a URDF written by poecal remembers: its ``<poecal_chain>`` element.

A URDF is a tree; which chain of it is the calibrated robot (``--base-link``,
``--tip-link``) and which links are the reflectors (``--marker-links``) is not in
the URDF standard.  So that a file poecal wrote needs none of those options again,
every URDF poecal writes (the drop-in calibrated URDF, and a model's URDF export)
carries one element, a direct child of ``<robot>``::

    <poecal_chain base_link="base_link" tip_link="tool0">
      <marker link="smr1"/>
      <marker link="smr2"/>
    </poecal_chain>

``base_link`` and ``tip_link`` (both required, non-empty) are the chain's ends;
each ``<marker link="..."/>`` child names a marker link, in the model's marker
order (none: ``<poecal_chain base_link="..." tip_link="..."/>``).  Nothing else
is allowed in it (a typo must not be read as another chain), and a URDF has at
most one.  URDF readers ignore elements they do not know (urdfdom, and so ROS,
MoveIt and pinocchio, read only ``<link>``, ``<joint>`` and ``<material>``), so
the file stays a drop-in URDF.

:func:`poecal.io.load_urdf` uses the element when it is given no chain at all (no
base link, tip link or marker links); any one of them given replaces the whole
element.  Its links must be links of the file, or the error names the element's
line.  When poecal rewrites a URDF that has the element, it is replaced by the
chain of the model written.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
import xml.parsers.expat
from collections.abc import Sequence
from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

from poecal.errors import ModelError
from poecal.io.urdf_tree import line_of, tag_end

__all__ = ["TAG", "StoredChain", "stored_chain", "chain_element", "add_chain_element",
           "chain_edit"]

#: The element's name (a direct child of ``<robot>``).
TAG = "poecal_chain"


@dataclass(frozen=True)
class StoredChain:
    """The chain a URDF names: its ends and its marker links (in order)."""

    base_link: str
    tip_link: str
    marker_links: tuple[str, ...] = ()

    def check(self, links: Sequence[str], root: ET.Element, source: str) -> None:
        """Raise ModelError, naming the element's line, for a link the URDF lacks."""
        for link in (self.base_link, self.tip_link, *self.marker_links):
            if link not in links:
                raise ModelError(
                    f"the chain poecal stored names the link {link!r}, which this URDF does "
                    f"not have; correct or delete the <{TAG}> element, or give the chain with "
                    "--base-link, --tip-link and --marker-links (Python: base_link=, "
                    "tip_link=, marker_links=)", source=source,
                    where=line_of(root.find(TAG), f"<{TAG}>"))


def stored_chain(root: ET.Element, source: str) -> StoredChain | None:
    """The chain the ``<robot>`` element ``root`` stores, or None without the element.

    Raises ModelError (naming the line) for two elements, a missing or empty
    ``base_link``/``tip_link``, another attribute or child, or a ``<marker>`` without
    its ``link``.
    """
    found = root.findall(TAG)
    if not found:
        return None
    el = found[0]
    where = line_of(el, f"<{TAG}>")
    if len(found) > 1:
        raise ModelError(f"{len(found)} <{TAG}> elements; a URDF names one chain",
                         source=source, where=line_of(found[1], f"<{TAG}>"))
    extra = sorted(set(el.attrib) - {"base_link", "tip_link"})
    if extra:
        raise ModelError(f"unknown attribute {extra[0]!r} (only base_link, tip_link)",
                         source=source, where=where)
    ends = []
    for key in ("base_link", "tip_link"):
        value = (el.get(key) or "").strip()
        if not value:
            raise ModelError(f"the {key} attribute is missing or empty", source=source,
                             where=where)
        ends.append(value)
    markers = []
    for child in el:
        if child.tag != "marker" or set(child.attrib) != {"link"} or not child.get("link"):
            raise ModelError(f"<{TAG}> holds only <marker link=\"NAME\"/> elements, found "
                             f"<{child.tag} {' '.join(child.attrib)}>".replace(" >", ">"),
                             source=source, where=where)
        markers.append(child.get("link"))
    if len(set(markers)) != len(markers):
        raise ModelError("a marker link is named twice", source=source, where=where)
    return StoredChain(ends[0], ends[1], tuple(markers))


def chain_element(chain: StoredChain, indent: str = "  ") -> str:
    """The element's text, its first line unindented, the rest indented by ``indent``."""
    head = (f"<{TAG} base_link={quoteattr(chain.base_link)} "
            f"tip_link={quoteattr(chain.tip_link)}")
    if not chain.marker_links:
        return head + "/>"
    lines = [head + ">"] + [f"{indent}  <marker link={quoteattr(m)}/>" for m in
                            chain.marker_links] + [f"{indent}</{TAG}>"]
    return "\n".join(lines)


def add_chain_element(robot: ET.Element, chain: StoredChain) -> None:
    """Append the element to an ``<robot>`` element being built (the URDF export)."""
    el = ET.SubElement(robot, TAG, base_link=chain.base_link, tip_link=chain.tip_link)
    for m in chain.marker_links:
        ET.SubElement(el, "marker", link=m)


def chain_edit(data: bytes, chain: StoredChain) -> tuple[int, int, bytes]:
    """``(start, end, replacement)``: the splice of URDF bytes that gives it the element of
    ``chain``, in place of its ``<poecal_chain>`` if it has one, else as the first child
    of ``<robot>`` (indented like the file's first element)."""
    robot_end, span = _spans(data)
    if span is not None:
        line = data.rfind(b"\n", 0, span[0]) + 1
        indent = data[line:span[0]] if not data[line:span[0]].strip() else b"  "
        return span[0], span[1], chain_element(chain, indent.decode()).encode()
    m = re.match(rb"\s*(?:\r?\n)([ \t]*)<", data[robot_end:])
    indent = m.group(1).decode() if m else "  "
    return robot_end, robot_end, ("\n" + indent + chain_element(chain, indent)).encode()


def _spans(data: bytes) -> tuple[int, tuple[int, int] | None]:
    """The offset just past the ``<robot ...>`` start tag, and the byte span of the
    top-level ``<poecal_chain>`` element (None without one)."""
    p = xml.parsers.expat.ParserCreate()
    depth = [0]
    found: dict[str, int] = {}

    def start(name, attrs):
        at = p.CurrentByteIndex
        if depth[0] == 0:
            found["robot"] = tag_end(data, at)
        elif depth[0] == 1 and name == TAG and "chain_start" not in found:
            found["chain_start"] = at
            found["chain_open_end"] = tag_end(data, at)
        depth[0] += 1

    def end(name):
        depth[0] -= 1
        if depth[0] == 1 and name == TAG and "chain_start" in found and "chain_end" not in found:
            at = p.CurrentByteIndex
            # a self-closing tag reports its end at its own start: the span is the start tag
            found["chain_end"] = (found["chain_open_end"] if at < found["chain_open_end"]
                                  else tag_end(data, at))

    p.StartElementHandler = start
    p.EndElementHandler = end
    p.Parse(data, True)
    span = (found["chain_start"], found["chain_end"]) if "chain_end" in found else None
    return found["robot"], span
