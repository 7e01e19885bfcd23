"""Where a model's chain came from: :class:`UrdfSource`, kept by :class:`RobotModel` so
that a calibrated model can be written back as its URDF (:mod:`poecal.io.urdf_writer`)."""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["UrdfSource"]


@dataclass(frozen=True)
class UrdfSource:
    """The URDF a model's chain was read from, so that a URDF written from the model can be
    that file with only the calibrated joints changed (:mod:`poecal.io.urdf`).

    Attributes
    ----------
    path : str or None
        The file (absolute), or None for URDF text given directly.
    sha256 : str
        Of the URDF's bytes: a later write checks the file is still the one read.
    base_link, tip_link : str
        The chain.
    marker_links : tuple of str
        Links fixed to the tip that are the model's markers.
    text : bytes or None
        The URDF itself, when it was read in this process (not stored in model files).
    """

    path: str | None
    sha256: str
    base_link: str
    tip_link: str
    marker_links: tuple[str, ...] = ()
    text: bytes | None = field(default=None, repr=False, compare=False)
