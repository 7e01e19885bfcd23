"""What a calibration kept fixed: the frames (and markers) the data cannot determine.

A frame left out of the parameter set, or one the data cannot see, stays where it
started -- and a report that then says "tool moved 0 mm" reads as if the tool had
been checked.  :func:`kept_fixed` says which frames were kept, and why, derived
from the identifiability of the fit rather than from known cases:

* a frame the fit estimated (a :class:`~poecal.calibration.identification.parameters.ToolFrame`
  or :class:`~poecal.calibration.identification.parameters.BaseFrame` block) is kept where its
  parameters were held as unidentifiable;
* a frame the parameter set does not contain is added to the fit's identifiable
  parameters, and the null space of that augmented scaled Jacobian says which
  of its directions the data could not tell apart from the parameters that were
  estimated (e.g. the tool frame against free markers with marker positions:
  all 6; the base against the joint axes of the ``full`` set: all 6); if none,
  the data could determine it, but the parameter set left it out;
* the null spaces are computed on at most :data:`MAX_ROWS` evenly spaced readings
  when those determine every fitted parameter (so a 100,000-pose fit does not pay
  twice its own cost for this analysis), else on all readings;
* measured markers that were not estimated (fixed in the model, or not in the
  set) are kept at their nominal position.

Keys of each entry: :class:`~poecal.calibration.schema.KeptFixedDict`.
"""

from __future__ import annotations

import numpy as np

from poecal.calibration.identification.parameters import BaseFrame, Block, Markers, ToolFrame
from poecal.calibration.identification.residuals import Sigmas
from poecal.calibration.identification.solvers import weighted_gram
from poecal.calibration.identification.svd import DEFAULT_RTOL, svd_from_gram_columns
from poecal.calibration.measurements import Measurements
from poecal.calibration.schema import KeptFixedDict
from poecal.kinematics.model import RobotModel

__all__ = ["kept_fixed"]

#: A frame direction counts as undetermined when the null space of the augmented problem
#: reaches it this much (a singular value of the null basis restricted to the frame's
#: coordinates, in column-scaled variables: exact redundancies give 0.07-0.8, directions
#: the data determine about 1e-8).
_NULL_COSINE = 1e-3

#: Readings the analysis looks at: more cost time and tell nothing new -- a null space is
#: structural, so evenly spaced readings see the same one, which :func:`_sample` checks.
MAX_ROWS = 4096


def _sample(model: RobotModel, meas: Measurements, blocks: tuple[Block, ...],
            free: np.ndarray, sigmas: Sigmas, weights: np.ndarray | None, rtol: float
            ) -> tuple[Measurements, np.ndarray | None]:
    """At most :data:`MAX_ROWS` evenly spaced readings -- if they determine every fitted
    parameter as the whole data did; else the whole data."""
    if len(meas) <= MAX_ROWS:
        return meas, weights
    rows = np.unique(np.linspace(0, len(meas) - 1, MAX_ROWS).round().astype(int))
    part = meas.subset(rows)
    w = None if weights is None else np.asarray(weights)[rows]
    rank = svd_from_gram_columns(weighted_gram(model, part, blocks, sigmas, w), free, rtol).rank
    return (part, w) if rank == int(free.sum()) else (meas, weights)


def _count(null: np.ndarray) -> int:
    """Directions of a coordinate block lying in the null space (rows of ``null``)."""
    if null.size == 0:
        return 0
    s = np.linalg.svd(null, compute_uv=False)
    return int(np.sum(s > _NULL_COSINE))


def _what(rot: int, pos: int, n_rot: int = 3) -> str:
    parts = []
    if n_rot and rot:
        parts.append("orientation" if rot == n_rot else f"{rot} of {n_rot} orientation "
                     "directions")
    if pos:
        parts.append("position" if pos == 3 else f"{pos} of 3 position directions")
    return " and ".join(parts)


def _entry(frame: str, estimated: bool, rot: int, pos: int, kept_at: str,
           matched_by: list[str], text: str) -> KeptFixedDict:
    return {"frame": frame, "estimated": estimated, "rotation_undetermined": rot,
            "position_undetermined": pos, "kept_at": kept_at, "matched_by": matched_by,
            "text": text}


def _augmented(model: RobotModel, meas: Measurements, blocks: tuple[Block, ...],
               free: np.ndarray, extra: Block, sigmas: Sigmas, weights: np.ndarray | None,
               rtol: float) -> tuple[int, int, list[str]]:
    """Undetermined rotation and position directions of ``extra`` added to the free
    parameters of ``blocks``, and the blocks its null directions mix with."""
    aug = blocks + (extra,)
    cols = np.concatenate([free, np.ones(extra.size, dtype=bool)])
    svd = svd_from_gram_columns(weighted_gram(model, meas, aug, sigmas, weights), cols, rtol)
    N = svd.null_basis()  # (free + extra, k), orthonormal
    Nf = N[-extra.size:]
    rot, pos = _count(Nf[:3]), _count(Nf[3:])
    matched: list[str] = []
    if rot or pos:
        U, s, Vt = np.linalg.svd(Nf, full_matrices=False)
        mix = N[:-extra.size] @ Vt[s > _NULL_COSINE].T  # the rest of those null vectors
        names = [b.name for b in blocks for _ in range(b.size)]
        names = [n for n, f in zip(names, free) if f]
        weight: dict[str, float] = {}
        for n, row in zip(names, mix):
            weight[n] = weight.get(n, 0.0) + float(row @ row)
        matched = [n for n, w in weight.items() if w > 0.05]
    return rot, pos, matched


def kept_fixed(model: RobotModel, meas: Measurements, blocks: tuple[Block, ...],
               free: np.ndarray, *, sigmas: Sigmas = Sigmas(),
               weights: np.ndarray | None = None, parameter_set: str = "full",
               registered: bool = False, rtol: float = DEFAULT_RTOL) -> list[KeptFixedDict]:
    """The frames and markers a calibration left where they started (module docstring).

    Parameters
    ----------
    model : RobotModel
        The calibrated model.
    meas : Measurements
        The data it was fitted to.
    blocks : tuple of Block
        The fit's parameter blocks; ``free`` (bool, one per parameter): solved for.
    weights : ndarray, optional
        The fit's final robust weights, one per measurement.
    registered : bool
        The base was registered to the data before the fit (it is kept there).
    """
    out: list[KeptFixedDict] = []
    meas_all = meas
    meas, weights = _sample(model, meas, blocks, free, sigmas, weights, rtol)
    start = {"tool": "nominal", "base": "its registered start" if registered else "nominal"}
    col = 0
    held: dict[type, np.ndarray] = {}
    for b in blocks:
        held[type(b)] = ~free[col:col + b.size]
        col += b.size
    for frame, cls in (("tool", ToolFrame), ("base", BaseFrame)):
        label = f"{frame} frame"
        if cls in held:
            rot, pos = int(held[cls][:3].sum()), int(held[cls][3:].sum())
            if rot or pos:
                out.append(_entry(frame, True, rot, pos, start[frame], [],
                                  f"{label}: {_what(rot, pos)} not determined by these data; "
                                  f"kept at {start[frame]}"))
            continue
        rot, pos, matched = _augmented(model, meas, blocks, free, cls.build(model), sigmas,
                                       weights, rtol)
        by = f" (a change of it is matched by the {', '.join(matched)})" if matched else ""
        if rot == 3 and pos == 3:
            text = (f"{label}: {_what(rot, pos)} not determined by these data{by}; "
                    f"kept at {start[frame]}")
        elif rot or pos:
            text = (f"{label}: not in the '{parameter_set}' parameter set; kept at "
                    f"{start[frame]} ({_what(rot, pos)} of it the data could not determine "
                    f"anyway{by.replace(' (', ': ').rstrip(')')})")
        else:
            text = (f"{label}: not in the '{parameter_set}' parameter set (the data could "
                    f"determine it); kept at {start[frame]}")
        out.append(_entry(frame, False, rot, pos, start[frame], matched, text))
    meas = meas_all
    if meas.kind == "position" and model.markers:
        estimated = next((b for b in blocks if isinstance(b, Markers)), None)
        est = {} if estimated is None else {
            i: held[Markers][3 * k:3 * k + 3] for k, i in enumerate(estimated.markers)}
        for i in np.unique(meas.marker[meas.marker >= 0]).tolist():
            mk = model.markers[i]
            if i in est:
                pos = int(est[i].sum())
                if pos:
                    out.append(_entry(f"marker {mk.name}", True, 0, pos, "nominal", [],
                                      f"marker {mk.name}: {_what(0, pos, 0)} not determined "
                                      "by these data; kept at nominal"))
                continue
            why = "fixed in the model" if mk.fixed else (
                f"not in the '{parameter_set}' parameter set")
            out.append(_entry(f"marker {mk.name}", False, 0, 0, "nominal", [],
                              f"marker {mk.name}: {why}; kept at nominal"))
    return out
