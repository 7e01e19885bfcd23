"""Built-in robot models, loadable by name: ``poecal.robots.load("puma560")``.

=========  ==============================================================  ======
name       model                                                           source
=========  ==============================================================  ======
elbow3r    3R elbow of Okamura & Park, Example 1                           Python
ur5        UR5 of Modern Robotics Example 4.5                              Python
puma560    PUMA 560, standard DH as in Corke's toolbox                     DH file
ur10       UR10, pybotics' modified-DH table (converted to metres)         DH file
panda      Franka Panda / FR3, Franka's modified DH + 0.107 m flange       DH file
           (alias ``fr3``)
irb120     ABB IRB 120, datasheet geometry                                 POE file
scara      RRPR SCARA with Epson LS3-like numbers                          POE file
=========  ==============================================================  ======

The file-based models live in ``poecal/robots/data`` in the formats of
:mod:`poecal.io.dh` and :mod:`poecal.io.model_file`; they double as examples.
Every built-in has joint limits where known and three laser-tracker markers
``smr1..smr3`` (tool frame, 50 mm along the tool z axis on a 60 mm circle) so that
position-only calibration works out of the box.
"""

from __future__ import annotations

from collections.abc import Callable
from importlib import resources
from typing import Literal

import numpy as np

from poecal.errors import ModelError
from poecal.io import DHTable, load_dh, load_model
from poecal.kinematics.model import Joint, Marker, RobotModel

__all__ = ["load", "names", "dh_table", "DEFAULT_MARKERS"]

#: Default tool-frame marker positions (m): a triangle of radius 60 mm, 50 mm out.
DEFAULT_MARKERS: tuple[Marker, ...] = (
    Marker("smr1", np.array([0.06, 0.0, 0.05])),
    Marker("smr2", np.array([-0.03, 0.052, 0.05])),
    Marker("smr3", np.array([-0.03, -0.052, 0.05])),
)


def elbow3r(L1: float = 1.0, L2: float = 1.0) -> RobotModel:
    """The paper's 3R elbow of Example 1 (Figure 1), link lengths in metres."""
    joints = (
        Joint.revolute("j1", [0, 0, 1], [0, 0, 0]),
        Joint.revolute("j2", [0, -1, 0], [0, 0, 0]),
        Joint.revolute("j3", [0, -1, 0], [L1, 0, 0]),
    )
    home = np.eye(4)
    home[0, 3] = L1 + L2
    return RobotModel(joints, home, name="3R elbow (Okamura & Park, Example 1)",
                      markers=DEFAULT_MARKERS)


def ur5() -> RobotModel:
    """UR5 of Modern Robotics Example 4.5 (metres), joint limits +-2 pi."""
    W1, W2, L1, L2, H1, H2 = 0.109, 0.082, 0.425, 0.392, 0.089, 0.095
    lim = (-2 * np.pi, 2 * np.pi)
    joints = (
        Joint.revolute("shoulder_pan", [0, 0, 1], [0, 0, 0], limits=lim),
        Joint.revolute("shoulder_lift", [0, 1, 0], [0, 0, H1], limits=lim),
        Joint.revolute("elbow", [0, 1, 0], [L1, 0, H1], limits=lim),
        Joint.revolute("wrist_1", [0, 1, 0], [L1 + L2, 0, H1], limits=lim),
        Joint.revolute("wrist_2", [0, 0, -1], [L1 + L2, W1, 0], limits=lim),
        Joint.revolute("wrist_3", [0, 1, 0], [L1 + L2, 0, H1 - H2], limits=lim),
    )
    home = np.array([[-1, 0, 0, L1 + L2], [0, 0, 1, W1 + W2], [0, 1, 0, H1 - H2], [0, 0, 0, 1]],
                    dtype=float)
    return RobotModel(joints, home, name="UR5 (Modern Robotics Example 4.5)",
                      markers=DEFAULT_MARKERS)


def _data_file(filename: str, read: Callable):
    ref = resources.files(__name__).joinpath("data", filename)
    with resources.as_file(ref) as path:
        return read(path)


def _from_data(filename: str, fmt: Literal["dh", "poecal"]) -> Callable[[], RobotModel]:
    """A loader of ``data/filename``, a DH table file or a poecal model file."""

    def make() -> RobotModel:
        if fmt == "dh":
            return _data_file(filename, load_dh).to_model()
        return _data_file(filename, load_model)

    make.__doc__ = f"The built-in model in ``poecal/robots/data/{filename}``."
    return make


_BUILTINS: dict[str, Callable[[], RobotModel]] = {
    "elbow3r": elbow3r,
    "ur5": ur5,
    "puma560": _from_data("puma560.yaml", "dh"),
    "ur10": _from_data("ur10.yaml", "dh"),
    "panda": _from_data("panda.yaml", "dh"),
    "irb120": _from_data("irb120.yaml", "poecal"),
    "scara": _from_data("scara.yaml", "poecal"),
}
_ALIASES = {"fr3": "panda", "franka": "panda", "puma": "puma560"}
_DH_FILES = {"puma560": "puma560.yaml", "ur10": "ur10.yaml", "panda": "panda.yaml"}


def names() -> list[str]:
    """Names accepted by :func:`load` (aliases not included)."""
    return sorted(_BUILTINS)


def _key(name: str) -> str:
    return name.lower().replace("-", "").replace("_", "").replace(" ", "")


def _resolve(name: str) -> str:
    if not isinstance(name, str):
        raise TypeError(f"a built-in robot's name must be a str (one of {', '.join(names())}), "
                        f"got {type(name).__name__}")
    key = _key(name)
    key = _ALIASES.get(key, key)
    for k in _BUILTINS:
        if _key(k) == key:
            return k
    raise ModelError(f"unknown built-in robot {name!r}; available: {', '.join(names())} "
                     f"(aliases: {', '.join(sorted(_ALIASES))})")


def load(name: str) -> RobotModel:
    """A built-in robot by name (case-insensitive, ``-``/``_`` ignored), e.g. ``load("ur5")``.

    Raises ModelError for an unknown name (listing the names), TypeError for a name
    that is not a str.
    """
    return _BUILTINS[_resolve(name)]()


def dh_table(name: str) -> DHTable:
    """The DH table a built-in robot is defined by (``puma560``, ``ur10``, ``panda``).

    ``dh_table(name).to_model()`` is ``load(name)``; the table is what DH-based
    tools (and studies of DH parameterizations) start from.
    """
    key = _resolve(name)
    if key not in _DH_FILES:
        raise ModelError(f"the built-in {key!r} is not defined by a DH table; those that are: "
                         f"{', '.join(sorted(_DH_FILES))}")
    return _data_file(_DH_FILES[key], load_dh)
