"""Which parameters a calibration estimates: named subsets and custom sets.

The default ``"full"`` set is the identifiable, minimal POE parameterization:
4 per revolute (and helical) axis, 2 per prismatic axis and 6 for the tool frame
-- ``4r + 2p + 6`` parameters, the identifiable count for full-pose data.  Joint
offsets and the base frame are not in it because they are exactly redundant
with it: ``exp(A_k (x + o)) = exp(A_k x) exp(A_k o)`` moves an offset into the
following screws and ``M``; ``base exp(A_i x) = exp(Ad_base A_i x) base`` moves
the base into every screw and ``M``.  With marker (position-only) data, the free
markers take the place of the tool frame.

Non-geometric terms (:mod:`poecal.calibration.identification.nongeometric`) are added on top
of any set with :meth:`ParameterSpec.with_terms`: ``compliance`` (joints whose
gravity torque varies over the data), ``harmonics1`` (first harmonic of every
revolute joint's transmission error) and ``harmonics2`` (first and second).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from poecal.calibration.identification.camera import Intrinsics
from poecal.calibration.identification.nongeometric import (
    TERMS,
    Compliance,
    Harmonics,
    compliance_joints,
    harmonic_joints,
    require_gravity,
    require_loads,
    with_unit_load,
)
from poecal.calibration.identification.parameters import (
    BaseFrame,
    Block,
    JointAxes,
    JointOffsets,
    Markers,
    RawScrews,
    ToolFrame,
)
from poecal.calibration.identification.stations import Stations, estimated_stations
from poecal.calibration.measurements import Measurements
from poecal.errors import PoecalError
from poecal.kinematics.checks import type_error
from poecal.kinematics.model import RobotModel

__all__ = ["ParameterSpec", "SUBSETS"]

#: The named parameter sets (:meth:`ParameterSpec.named`; the default is ``"full"``).
SUBSETS = ("offsets", "offsets+tool", "offsets+base+tool", "full", "full+base", "paper",
           "frames")


@dataclass(frozen=True)
class ParameterSpec:
    """Flags for the blocks to estimate; :meth:`build` makes them for a model.

    Attributes
    ----------
    offsets, axes, raw_screws, tool, base : bool
    markers : bool
        Estimate the non-fixed markers that the data measure.
    compliance : bool
        Joint compliances under gravity (the model must carry loads).
    compliance_joints : tuple of int or None
        The joints given a compliance; None: those whose gravity torque varies
        over the data at the starting model
        (:func:`~poecal.calibration.identification.nongeometric.compliance_joints`).
    harmonics : {0, 1, 2}
        Orders of transmission-error harmonics.
    stations : bool
        Estimate the poses of the data's instrument stations other than the
        reference (:mod:`poecal.calibration.identification.stations`).
    intrinsics : bool
        Refine the model camera's intrinsics (image points;
        :mod:`poecal.calibration.identification.camera`).
    """

    offsets: bool = False
    axes: bool = True
    raw_screws: bool = False
    tool: bool = True
    base: bool = False
    markers: bool = True
    compliance: bool = False
    harmonics: int = 0
    compliance_joints: tuple[int, ...] | None = None
    stations: bool = True
    intrinsics: bool = False

    def with_terms(self, terms: str | tuple[str, ...] | list[str]) -> ParameterSpec:
        """This set plus non-geometric ``terms`` (names of :data:`TERMS`, or a comma list)."""
        if isinstance(terms, str):
            terms = [t for t in terms.split(",") if t.strip()]
        elif not isinstance(terms, (tuple, list)):
            raise PoecalError(f"terms must be a comma list or a tuple of names, got {terms!r}")
        compliance, harmonics = False, 0
        for t in terms:
            if not isinstance(t, str):
                raise PoecalError(f"a term name must be text, got {t!r}")
            key = t.strip().lower()
            if key not in TERMS:
                raise PoecalError(f"unknown term {t!r}; choose from {', '.join(TERMS)}")
            if key == "compliance":
                compliance = True
            else:
                harmonics = max(harmonics, int(key[-1]))
        return dataclasses.replace(self, compliance=compliance, harmonics=harmonics)

    def for_data(self, model: RobotModel, meas: Measurements
                 ) -> tuple[RobotModel, ParameterSpec]:
        """``model`` and this set made ready for ``meas``: with compliance, the model gets
        the unit load if it has no loads and the compliant joints are fixed once (from
        ``meas``' configurations at ``model``), so a fit and its expected rank agree."""
        if not self.compliance:
            return model, self
        model = with_unit_load(model)
        if self.compliance_joints is not None:
            return model, self
        return model, dataclasses.replace(self, compliance_joints=compliance_joints(model,
                                                                                  meas.q))

    @property
    def terms(self) -> tuple[str, ...]:
        """The non-geometric terms of this set, in :data:`TERMS` order."""
        out = ("compliance",) if self.compliance else ()
        return out + ((f"harmonics{self.harmonics}",) if self.harmonics else ())

    @classmethod
    def named(cls, name: str, *, markers: bool = True) -> ParameterSpec:
        """A named subset: ``offsets``, ``offsets+tool``, ``offsets+base+tool``,
        ``full`` (default), ``full+base`` (redundant base kept, for study),
        ``paper`` (the paper's 7n+6: offsets, raw screws, tool) or ``frames`` (the base
        and tool frames alone, the kinematics kept: a hand-eye / robot-world
        calibration)."""
        table = {
            "offsets": cls(offsets=True, axes=False, tool=False, markers=False),
            "offsets+tool": cls(offsets=True, axes=False, tool=True, markers=markers),
            "offsets+base+tool": cls(offsets=True, axes=False, tool=True, base=True,
                                     markers=markers),
            "full": cls(markers=markers),
            "full+base": cls(base=True, markers=markers),
            "paper": cls(offsets=True, axes=False, raw_screws=True, tool=True, markers=markers),
            "frames": cls(axes=False, tool=True, base=True, markers=False),
        }
        if not isinstance(name, str):
            raise type_error(name, "parameters", "a ParameterSpec or the name of a parameter "
                             f"set ({', '.join(SUBSETS)})")
        key = name.strip().lower().replace(" ", "")
        if key not in table:
            raise PoecalError(f"unknown parameter set {name!r}; choose one of {', '.join(SUBSETS)}")
        return table[key]

    def build(self, model: RobotModel, meas: Measurements,
              reference: RobotModel | None = None) -> tuple[Block, ...]:
        """Blocks at ``model``; ``reference`` (the starting model) orients axis generators."""
        blocks: list[Block] = []
        if self.offsets:
            blocks.append(JointOffsets.build(model))
        if self.axes:
            blocks.append(JointAxes.build(model, reference=reference))
        if self.raw_screws:
            blocks.append(RawScrews.build(model))
        free_markers: tuple[int, ...] = ()
        if meas.kind == "position" and self.markers:
            seen = set(np.unique(meas.marker[meas.marker >= 0]).tolist())
            free_markers = tuple(i for i, m in enumerate(model.markers)
                                 if i in seen and not m.fixed)
        # With free markers the tool frame is redundant with them (they are
        # points fixed in it); with fixed or no markers the tool frame is estimated.
        if self.tool and not free_markers:
            blocks.append(ToolFrame.build(model))
        if self.base:
            blocks.append(BaseFrame.build(model))
        if free_markers:
            blocks.append(Markers.build(model, free_markers))
        stations = estimated_stations(meas) if self.stations else ()
        if stations:
            blocks.append(Stations.build(model, stations))
        if self.intrinsics:
            blocks.append(Intrinsics.build(model))
        # Which joints get a compliance is decided on the starting model, so the
        # blocks keep their size while the solver moves the geometry.
        if self.compliance:
            require_gravity(model)
            require_loads(model)
            joints = self.compliance_joints
            if joints is None:
                joints = compliance_joints(model if reference is None else reference, meas.q)
            if joints:
                blocks.append(Compliance.build(model, joints))
        if self.harmonics:
            joints = harmonic_joints(model)
            if joints:
                blocks.append(Harmonics.build(model, joints, self.harmonics))
        return tuple(blocks)
