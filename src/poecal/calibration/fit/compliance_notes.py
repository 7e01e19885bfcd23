"""What the compliance term of a fit did, in words: which joints got a compliance, which
were skipped and why, and coefficients that came out negative.

A compliance is a deflection per unit of gravity torque: a real joint's is positive.
One that comes out negative is the fit bending the term to absorb something else:

* well below 0 (more than :data:`NEGATIVE_SIGMAS` standard errors): an error the model
  does not have -- most often gear transmission error or backlash of that joint, which
  the compliance can mimic where it moves with the torque -- or loads that vary too
  little over the data to tell the compliance from the geometry;
* within noise of 0: the joint is stiffer than these data can resolve (too little load
  variation for it): read it as 0.

``poecal calibrate`` prints :func:`compliance_lines` under its table (both kinds marked)
and each of :func:`negative_compliance_warnings` (the first kind) as a warning: the JSON
summary's ``warnings``, shown by the report, whose parameter table marks both kinds too.
The skipped joints' reasons are also the identifiability ``hints`` (shown by the report).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from poecal.calibration.identification.nongeometric import (
    TORQUE_SPAN_RTOL,
    Compliance,
    torque_spans,
    with_unit_load,
)
from poecal.numbers import short, short_quantity

__all__ = ["NEGATIVE_SIGMAS", "ComplianceJoint", "compliance_of", "compliance_lines",
           "negative_compliance_warnings"]

#: A compliance this many standard errors below 0 is not noise about a stiff joint.
NEGATIVE_SIGMAS = 2.0


@dataclass(frozen=True)
class ComplianceJoint:
    """One joint of a fit with the compliance term.

    ``value``/``std_error``: rad per N m (m per N for a prismatic joint; per N m of the
    unit load when ``unit_load``), NaN for a joint not estimated; ``torque_span``: how
    much its gravity torque changes over the data (N m; N for a prismatic joint).
    """

    name: str
    prismatic: bool
    estimated: bool
    identifiable: bool
    value: float
    std_error: float
    torque_span: float
    unit_load: bool

    @property
    def negative(self) -> bool:
        return self.estimated and self.identifiable and self.value < 0.0

    @property
    def significant(self) -> bool:
        """Negative by more than :data:`NEGATIVE_SIGMAS` standard errors."""
        return self.negative and self.value < -NEGATIVE_SIGMAS * self.std_error

    @property
    def unit(self) -> str:
        """The unit it is shown in (a :data:`poecal.numbers.SCALE` code)."""
        return "um/N" if self.prismatic else "urad/(N m)"

    def text(self) -> str:
        """``+1.22 ± 0.41 µrad/(N m)`` (µm/N for a prismatic joint)."""
        return (f"{short(self.value, self.unit, sign=True)} ± "
                f"{short_quantity(self.std_error, self.unit, 2)}")


def compliance_of(result) -> tuple[ComplianceJoint, ...]:
    """Every joint of ``result`` (a :class:`~poecal.calibration.fit.results.CalibrationResult`)
    when it was fitted with the compliance term; ``()`` otherwise."""
    if "compliance" not in result.settings.spec().terms:
        return ()
    model = result.model
    je = model.joint_errors
    unit = je is not None and je.load_source == "unit"
    # The joints were chosen on the starting model (with the unit load if it had none).
    spans = torque_spans(with_unit_load(result.start), result.data.measurements.q)
    offset, block = 0, None
    for b in result.blocks:
        if isinstance(b, Compliance):
            block = b
            break
        offset += b.size
    values: dict[int, tuple[float, float, bool]] = {}
    if block is not None:
        se = result.standard_errors[offset:offset + block.size]
        held = np.asarray(result.identifiability.unidentifiable, bool)[offset:offset + block.size]
        for k, (i, v) in enumerate(zip(block.joints, block.values(model))):
            values[i] = (float(v), float(se[k]), not bool(held[k]))
    out = []
    for i, j in enumerate(model.joints):
        v, s, ok = values.get(i, (float("nan"), float("nan"), False))
        out.append(ComplianceJoint(j.name, j.type == "prismatic", i in values, ok, v, s,
                                   float(spans[i]), unit))
    return tuple(out)


def _skipped_reason(joints: tuple[ComplianceJoint, ...]) -> str:
    """Why the joints without a compliance have none."""
    skipped = [j for j in joints if not j.estimated]
    top = max((j.torque_span for j in joints), default=0.0)
    flat = [j for j in skipped if j.torque_span <= TORQUE_SPAN_RTOL * top]
    if len(flat) == len(skipped):
        worst = max(j.torque_span for j in skipped)
        return (f"their gravity torque changes by at most {worst:.3g} N m over these data "
                f"(under {TORQUE_SPAN_RTOL:.1%} of the largest change, {top:.3g} N m): axes "
                "along gravity or through the loads they carry, so a compliance cannot be "
                "told from a zero offset")
    return "not among the joints the compliance was asked for"


def compliance_lines(result) -> list[str]:
    """The compliance of every estimated joint (± its standard error, negative ones
    marked) and the joints skipped, with why; ``[]`` without the compliance term."""
    joints = compliance_of(result)
    if not joints:
        return []
    unit = joints[0].unit_load
    head = ("compliance (per N m of the unit load at the wrist centre: it absorbs the real "
            "masses):" if unit else "compliance:")
    lines = [head]
    for j in joints:
        if not j.estimated:
            continue
        if not j.identifiable:
            lines.append(f"  joint {j.name}: not identifiable from these data (kept at "
                         f"{short(j.value, j.unit)})")
            continue
        mark = ("  NEGATIVE: physically impossible (see the warning)" if j.significant
                else f"  negative but within {NEGATIVE_SIGMAS:g} standard errors of 0: "
                     "stiffer than these data resolve (too little load variation), read as 0"
                if j.negative else "")
        lines.append(f"  joint {j.name}: {j.text()}{mark}")
    skipped = [j.name for j in joints if not j.estimated]
    if skipped:
        lines.append(f"  not estimated for joint{'s' if len(skipped) > 1 else ''} "
                     f"{', '.join(skipped)}: {_skipped_reason(joints)}")
    return lines


def negative_compliance_warnings(result) -> list[str]:
    """One warning per joint whose compliance came out negative by more than
    :data:`NEGATIVE_SIGMAS` standard errors, with its likely cause (one within noise of 0
    is marked in :func:`compliance_lines` and the report, not warned)."""
    return [f"joint {j.name}'s compliance came out negative ({j.text()}, "
            + (f"{-j.value / j.std_error:.3g} standard errors below 0" if j.std_error > 0
               else "with no noise to blame")
            + "), which no joint can be: "
            "the term is absorbing an error the model does not have, most likely gear "
            f"transmission error or backlash of joint {j.name} (fit --terms "
            "compliance,harmonics1, or let --select choose), or the loads vary too little "
            "over these data to tell it from the geometry (vary the arm's posture against "
            "gravity, give the real --payload)"
            for j in compliance_of(result) if j.significant]
