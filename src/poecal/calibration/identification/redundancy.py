"""How many equations a registration leaves over to check a model with.

``validate --register`` refits the base frame (6 parameters) and the pose of every
station but the reference (6 each) before it computes the errors.  Those parameters
absorb as many of the data's equations (6 per pose reading, 3 per position) as they
number: with no equations left over -- one pose, two positions -- the registered
errors are 0 whatever the model.  Each station counts on its own: a station's pose
can absorb its readings entirely, whatever the other stations hold (the base frame is
fixed by the reference station's readings alone).

After a least-squares fit of ``p`` parameters to ``m`` equations the residuals' RMS
is that of the errors times about ``sqrt((m - p) / m)``: with fewer redundant
equations than parameters (``m < 2 p``) the registered errors understate the
model's by more than 30 %, which :attr:`Redundancy.understated` says.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from poecal.calibration.identification.stations import reference_station
from poecal.calibration.measurements import Measurements
from poecal.errors import IdentifiabilityError

__all__ = ["Redundancy", "registration_redundancy", "require_redundancy"]

#: Parameters of one frame the registration fits (the base, or a station's pose).
FRAME_PARAMETERS = 6


@dataclass(frozen=True)
class Redundancy:
    """The registration's equations and parameters, per station.

    Attributes
    ----------
    stations : tuple of str
        The stations (``("",)`` for data without a station column), the reference
        first; the reference's frame parameters are the base frame's.
    readings, equations : tuple of int
        Per station: readings and scalar equations (6 per pose, 3 per position).
    per_reading : int
        Equations per reading.
    """

    stations: tuple[str, ...]
    readings: tuple[int, ...]
    equations: tuple[int, ...]
    per_reading: int

    @property
    def parameters(self) -> int:
        """Parameters the registration fits: 6 per station (the base for the reference)."""
        return FRAME_PARAMETERS * len(self.stations)

    @property
    def redundant(self) -> int:
        """Equations left over once the registration has fitted its parameters."""
        return sum(self.equations) - self.parameters

    @property
    def understated(self) -> float:
        """The factor ``sqrt(redundant / equations)`` by which the registration shrinks
        the RMS error (1 without registration; 0 with nothing left over)."""
        total = sum(self.equations)
        return float(np.sqrt(max(self.redundant, 0) / total)) if total else 0.0


def registration_redundancy(meas: Measurements) -> Redundancy:
    """The :class:`Redundancy` of registering a model to ``meas``."""
    per = meas.measurement_kind.rows  # equations per reading: 6 for a pose, 3 for a point
    if meas.station is None:
        return Redundancy(("",), (len(meas),), (per * len(meas),), per)
    counts = np.bincount(meas.station, minlength=len(meas.station_names))
    ref = meas.station_names.index(reference_station(meas))
    order = [ref] + [i for i in np.flatnonzero(counts) if i != ref]
    return Redundancy(tuple(meas.station_names[i] for i in order),
                      tuple(int(counts[i]) for i in order),
                      tuple(per * int(counts[i]) for i in order), per)


def require_redundancy(meas: Measurements, option: str = "--register") -> Redundancy:
    """:func:`registration_redundancy`, refusing (IdentifiabilityError naming the data
    file, ``option`` and the station) data where the registration's parameters would
    absorb every equation of a station: its registered errors would be 0 whatever the
    model."""
    red = registration_redundancy(meas)
    need = FRAME_PARAMETERS // red.per_reading + 1
    kind = {6: "pose", 2: "image point"}.get(red.per_reading, "position")
    for k, (name, n, m) in enumerate(zip(red.stations, red.readings, red.equations)):
        if m > FRAME_PARAMETERS:
            continue
        frame = "the base frame" if k == 0 else f"the pose of station {name!r}"
        whose = f"station {name!r} has" if name else "the data have"
        raise IdentifiabilityError(
            f"{whose} {n} {kind} reading{'s' if n != 1 else ''}, {m} equations, no more than "
            f"the {FRAME_PARAMETERS} parameters of {frame} the registration fits: its "
            f"registered errors would be 0 whatever the model; registration needs redundancy "
            f"(at least {need} {kind} readings{' per station' if len(red.stations) > 1 else ''}"
            f"), or validate without {option}",
            source=meas.source, where=option)
    return red
