"""The ``urdf:`` section of a model file (:mod:`poecal.io.model_file`): a
:class:`~poecal.kinematics.model.UrdfSource` read from and written to its spec."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Any

from poecal.io._schema import Reader
from poecal.kinematics.model import UrdfSource

__all__ = ["urdf_from_spec", "urdf_to_spec", "urdf_text"]


def urdf_from_spec(r: Reader, spec: Any, source: str) -> UrdfSource:
    d = r.mapping(spec, "urdf")
    r.keys(d, "urdf", required=("sha256", "base_link", "tip_link"),
           optional=("file", "text", "marker_links"))
    if ("file" in d) == ("text" in d):
        raise r.error("give file (the URDF's path) or text (the URDF itself), not both"
                      if "file" in d else "missing required key 'file' (or 'text')",
                      "urdf.text" if "file" in d else "urdf.file")
    sha256 = r.string(d["sha256"], "urdf.sha256")
    path, text = None, None
    if "file" in d:
        file = Path(r.string(d["file"], "urdf.file"))
        if not file.is_absolute() and not source.startswith("<"):
            file = Path(source).parent / file
        path = os.fspath(file)
    else:
        text = r.string(d["text"], "urdf.text").encode("utf-8")
        if hashlib.sha256(text).hexdigest() != sha256:
            raise r.error("does not match urdf.sha256: the URDF text was changed since it was "
                          "read; restore it, or remove the urdf section", "urdf.text")
    links = d.get("marker_links", [])
    if not isinstance(links, list) or not all(isinstance(x, str) and x for x in links):
        raise r.error("expected a list of link names", "urdf.marker_links")
    return UrdfSource(path=path, sha256=sha256,
                      base_link=r.string(d["base_link"], "urdf.base_link"),
                      tip_link=r.string(d["tip_link"], "urdf.tip_link"),
                      marker_links=tuple(links), text=text)


def urdf_text(u: UrdfSource) -> str | None:
    """A URDF read from no file (stdin, a pipe, a string, an expanded .xacro), as text
    for the model file; None if it has a file, or is not UTF-8."""
    if u.path is not None or u.text is None:
        return None
    try:
        return u.text.decode("utf-8")
    except UnicodeDecodeError:
        return None


def urdf_to_spec(u: UrdfSource, folder: Path | None) -> dict[str, Any]:
    out: dict[str, Any] = {}
    if u.path is not None:
        file = u.path
        if folder is not None:
            try:
                file = os.path.relpath(u.path, folder.resolve())
            except ValueError:  # another drive (Windows): keep it absolute
                pass
        out["file"] = file
    else:
        out["text"] = urdf_text(u)
    out.update({"sha256": u.sha256, "base_link": u.base_link, "tip_link": u.tip_link})
    if u.marker_links:
        out["marker_links"] = list(u.marker_links)
    return out
