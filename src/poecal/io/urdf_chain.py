"""Which chain of a URDF tree to read: its ends from the links given, and the marker links.

Part of :func:`poecal.io.load_urdf` (the rules are in :mod:`poecal.io.urdf`).  The
messages name what to give in the command line's words (``--tip-link NAME``) and the
Python keywords after them.
"""

from __future__ import annotations

import difflib
from collections.abc import Sequence

from poecal.errors import ModelError
from poecal.io.urdf_tree import UrdfJoint

__all__ = ["chain_ends", "marker_link_names", "unknown_link"]


def _descendant_leaves(base: str, links: list[str], by_child: dict[str, UrdfJoint]) -> list[str]:
    parents = {j.parent for j in by_child.values()}
    out = []
    for lk in links:
        if lk in parents:
            continue
        a = lk
        while a in by_child and a != base:
            a = by_child[a].parent
        if a == base and lk != base:
            out.append(lk)
    return out


_ASK = ("say which link is the tip with --tip-link NAME (and the base, if it is not the "
        "root, with --base-link NAME), or name the marker links with --marker-links "
        "(Python: tip_link=, base_link=, marker_links=)")


def _pick_ends(links: list[str], by_child: dict[str, UrdfJoint], source: str) -> tuple[str, str]:
    parents = {j.parent for j in by_child.values()}
    roots = [lk for lk in links if lk not in by_child]
    leaves = [lk for lk in links if lk not in parents]
    if len(roots) == 1 and len(leaves) == 1:
        return roots[0], leaves[0]
    raise ModelError(f"the URDF is not a single chain (roots: {', '.join(roots) or 'none'}; "
                     f"leaves: {', '.join(leaves) or 'none'}): {_ASK}", source=source)


def unknown_link(name: str, links: list[str], what: str) -> str:
    close = set(difflib.get_close_matches(name, links, n=3, cutoff=0.5))
    close = [lk for lk in links if lk in close]  # in file order
    if close:
        return f"no {what} named {name!r}; close names: {', '.join(close)}"
    return f"no {what} named {name!r}; available links: {', '.join(links)}"


def marker_link_names(marker_links: str | Sequence[str] | None) -> tuple[str, ...]:
    """The marker links as a tuple of names: a sequence of names, or one string of
    comma-separated names as ``--marker-links`` takes them (``"smr1,smr2"``).

    Raises TypeError for anything else, ModelError for an empty or repeated name.
    """
    if marker_links is None:
        return ()
    if isinstance(marker_links, str):
        names = tuple(n.strip() for n in marker_links.split(",") if n.strip())
    elif isinstance(marker_links, Sequence) and all(isinstance(n, str) for n in marker_links):
        names = tuple(marker_links)
    else:
        raise TypeError("marker_links must be a sequence of link names (str) or one string "
                        f"of comma-separated names, got {type(marker_links).__name__}")
    for i, n in enumerate(names):
        if not n.strip():
            raise ModelError("a marker link name is empty", where="marker links")
        if names.index(n) != i:
            raise ModelError(f"link {n!r} is given twice", where="marker links")
    return names


def _markers_tip(links: list[str], by_child: dict[str, UrdfJoint], markers: Sequence[str],
                 source: str) -> str:
    """The tip the marker links hang from: the deepest link above all of them."""
    for mk in markers:
        if mk not in links:
            raise ModelError(unknown_link(mk, links, "link"), source=source,
                             where="marker links")
        if mk not in by_child:
            raise ModelError(f"marker link {mk!r} is a root of the URDF, not attached to the "
                             "robot", source=source, where="marker links")

    def above(link: str) -> list[str]:  # the link's parent, its parent's parent, ..., root
        out = []
        while link in by_child:
            link = by_child[link].parent
            out.append(link)
        return out

    common = above(markers[0])
    for mk in markers[1:]:
        up = set(above(mk))
        common = [lk for lk in common if lk in up]
    if not common:
        raise ModelError(f"the marker links {', '.join(markers)} are in different trees of the "
                         "URDF", source=source, where="marker links")
    return common[0]


def chain_ends(links: list[str], by_child: dict[str, UrdfJoint], base_link: str | None,
                tip_link: str | None, markers: Sequence[str], source: str) -> tuple[str, str]:
    for lk, what in ((base_link, "base link"), (tip_link, "tip link")):
        if lk is not None and lk not in links:
            raise ModelError(unknown_link(lk, links, what), source=source)
    if tip_link is None and markers:
        tip_link = _markers_tip(links, by_child, markers, source)
    if tip_link is not None and base_link is None:
        # Only the tip given: the chain runs down from the root of its ancestry.
        base_link = tip_link
        while base_link in by_child:
            base_link = by_child[base_link].parent
    elif base_link is not None and tip_link is None:
        below = _descendant_leaves(base_link, links, by_child)
        if len(below) != 1:
            raise ModelError(f"several leaf links below {base_link!r} ({', '.join(below)}): "
                             "say which is the tip with --tip-link NAME or name the marker "
                             "links with --marker-links (Python: tip_link=, marker_links=)",
                             source=source)
        tip_link = below[0]
    elif base_link is None or tip_link is None:
        base_link, tip_link = _pick_ends(links, by_child, source)
    return base_link, tip_link
