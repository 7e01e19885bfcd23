"""Where a URDF's mesh URI points: ``package://NAME/...`` resolved as ROS does, files, paths.

:func:`resolve_uri` takes the environment as an argument (the command line passes
``os.environ``), so it reads no global state.  ``package://NAME/REST`` is ``DIR/REST``
for the first ``DIR`` of NAME found, in this order:

1. an explicit mapping ``NAME=DIR`` (``package_dirs``; the command line's
   ``--package-dir``);
2. ``ROS_PACKAGE_PATH`` (ROS 1: folders separated by ``os.pathsep``, each searched
   downwards for a ``package.xml`` whose ``<name>`` is NAME; that file's folder is the
   package; as rospack does, a folder holding a ``package.xml`` is not searched further,
   nor are hidden folders);
3. ``AMENT_PREFIX_PATH`` (ROS 2: prefixes separated by ``os.pathsep``, the package is
   ``PREFIX/share/NAME`` where that folder exists).

``file:///abs/path`` is that path; any other ``SCHEME://`` is refused; a plain path is
relative to the URDF's folder (``base``).  Percent escapes (``%20``) in URIs are decoded.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from pathlib import Path
from urllib.parse import unquote

__all__ = ["UnresolvedURI", "resolve_uri", "package_dir", "parse_package_dirs"]

#: How deep ROS_PACKAGE_PATH is searched below each of its folders.
MAX_SEARCH_DEPTH = 8


class UnresolvedURI(LookupError):
    """A URI that names no file (the message says why); the readers turn it into their
    one-line error naming the URI."""


def parse_package_dirs(items: Mapping[str, str] | list[str] | tuple[str, ...]
                       ) -> dict[str, Path]:
    """``NAME=DIR`` words (or a mapping) as ``{NAME: Path(DIR)}``; a word without ``=``
    or with an empty side is a ValueError saying so."""
    if isinstance(items, Mapping):
        return {str(k): Path(v) for k, v in items.items()}
    out = {}
    for word in items:
        name, eq, folder = str(word).partition("=")
        if not eq or not name.strip() or not folder.strip():
            raise ValueError(f"a package directory is NAME=DIR, got {word!r}")
        out[name.strip()] = Path(folder.strip())
    return out


def _package_name(xml_file: Path) -> str | None:
    try:
        name = ET.parse(xml_file).getroot().findtext("name")
    except (ET.ParseError, OSError):
        return None
    return name.strip() if name else None


def _ros_package_path(name: str, folders: str) -> Path | None:
    for top in (f for f in folders.split(os.pathsep) if f):
        stack = [(Path(top), 0)]
        while stack:
            folder, depth = stack.pop(0)
            manifest = folder / "package.xml"
            if manifest.is_file():
                if _package_name(manifest) == name:
                    return folder
                continue  # a package holds no packages (rospack)
            if depth >= MAX_SEARCH_DEPTH:
                continue
            try:
                subs = sorted(p for p in folder.iterdir()
                              if p.is_dir() and not p.name.startswith("."))
            except OSError:
                continue
            stack += [(p, depth + 1) for p in subs]
    return None


def package_dir(name: str, package_dirs: Mapping[str, str | os.PathLike] | None = None,
                environ: Mapping[str, str] | None = None) -> Path | None:
    """The folder of the ROS package ``name`` (module docstring), or None."""
    for key, folder in (package_dirs or {}).items():
        if key == name:
            return Path(folder)
    environ = environ or {}
    found = _ros_package_path(name, environ.get("ROS_PACKAGE_PATH", ""))
    if found is not None:
        return found
    for prefix in (p for p in environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p):
        share = Path(prefix) / "share" / name
        if share.is_dir():
            return share
    return None


def resolve_uri(uri: str, base: str | os.PathLike | None, *,
                package_dirs: Mapping[str, str | os.PathLike] | None = None,
                environ: Mapping[str, str] | None = None) -> Path:
    """The file a URDF's ``filename`` URI names (module docstring); an
    :class:`UnresolvedURI` saying why not (its caller names the URI)."""
    if uri.startswith("package://"):
        rest = unquote(uri[len("package://"):])
        name, _, inner = rest.partition("/")
        if not name or not inner:
            raise UnresolvedURI("a package URI is package://NAME/PATH")
        folder = package_dir(name, package_dirs, environ)
        if folder is None:
            raise UnresolvedURI(f"package {name!r} not found (give --package-dir "
                                f"{name}=DIR, or set ROS_PACKAGE_PATH or AMENT_PREFIX_PATH)")
        return folder / inner
    if uri.startswith("file://"):
        path = unquote(uri[len("file://"):])
        if path.startswith("localhost/"):
            path = path[len("localhost"):]
    elif "://" in uri:
        raise UnresolvedURI(f"the scheme {uri.split('://')[0]!r} is not read (only "
                            "package://, file:// and plain paths)")
    else:
        path = unquote(uri)
    if os.path.isabs(path):
        return Path(path)
    if base is None:
        raise UnresolvedURI("a relative path in URDF text that has no folder")
    return Path(base) / path
