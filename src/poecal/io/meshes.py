"""Mesh files (STL, OBJ, DAE...) read with trimesh into :class:`~poecal.geometry.shapes.Mesh`.

trimesh is an optional dependency (the ``cell`` extra; DAE files also need pycollada):
without it, reading a mesh is a one-line error saying what to install.  A file is read as
one mesh, the parts of a scene (a DAE's nodes) placed by its scene graph and joined;
vertices are scaled per axis by ``scale`` (a URDF's ``<mesh scale>``, a cell's ``scale``),
in the file's own unit (URDF meshes are in metres by convention).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from poecal.errors import PoecalError
from poecal.geometry.shapes import Mesh

__all__ = ["MESH_HINT", "read_mesh"]

MESH_HINT = "pip install 'poecal[cell]' (trimesh; DAE files also need pycollada)"


def read_mesh(path: str | os.PathLike, scale: ArrayLike = 1.0, *, error: type[PoecalError],
              source: str | None, where: str | None, pose: ArrayLike | None = None,
              label: str | None = None) -> Mesh:
    """The mesh in the file ``path``, vertices times ``scale`` (a number or 3), posed by
    ``pose``; a file that is missing, unreadable or holds no triangles is ``error`` naming
    ``source`` and ``where`` (and ``label``, the name the document gave it)."""
    label = label or os.fspath(path)
    p = Path(path)
    if not p.is_file():
        what = ("is a folder, not a mesh file" if p.is_dir() else
                "is not a regular file (a pipe or device?)" if p.exists() else "not found")
        raise error(f"mesh file {label} {what}" + (f" (looked for {p})" if label != str(p)
                                                   else ""), source=source, where=where)
    try:
        import trimesh
    except ImportError:
        raise error(f"reading the mesh file {label} needs trimesh: {MESH_HINT}",
                    source=source, where=where) from None
    try:
        loaded = trimesh.load(str(p), force="mesh", process=False)
    except ImportError as e:  # a format's own reader (pycollada for DAE)
        raise error(f"reading the mesh file {label} needs {e.name or 'another package'}: "
                    f"{MESH_HINT}", source=source, where=where) from None
    except Exception as e:  # trimesh's readers raise anything on a broken file
        first = (str(e).strip().splitlines() or [type(e).__name__])[0]
        raise error(f"cannot read the mesh file {label}: {first}", source=source,
                    where=where) from None
    vertices = np.asarray(getattr(loaded, "vertices", ()), float).reshape(-1, 3)
    faces = np.asarray(getattr(loaded, "faces", ()), np.int64).reshape(-1, 3)
    if not len(vertices) or not len(faces):
        raise error(f"the mesh file {label} holds no triangles", source=source, where=where)
    s = np.broadcast_to(np.asarray(scale, float), (3,))
    try:
        return Mesh(vertices * s, faces, pose if pose is not None else np.eye(4), source=label)
    except PoecalError as e:
        raise error(e.message, source=source, where=where) from None
