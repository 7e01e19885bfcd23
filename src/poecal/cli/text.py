"""Plain text for the terminal: error tables and the summaries the commands print."""

from __future__ import annotations

import numpy as np

import poecal
from poecal import compliance_lines
from poecal.report import numbers

__all__ = ["mm", "error", "length", "angle", "stats_table", "calibration_table",
           "selection_table", "demo_lines", "station_lines", "registration_line"]


def mm(x: float | None) -> str:
    """A length in metres in mm, 3 significant digits (:mod:`poecal.report.numbers`)."""
    return numbers.in_unit(x, "mm")


def error(x: float | None, quantity: str = "length") -> str:
    """An error size as its ``quantity`` (:attr:`poecal.ErrorStats.quantity`) reads: a length
    in metres in mm, a reprojection error (``"pixel"``) in px."""
    return numbers.in_unit(x, "px" if quantity == "pixel" else "mm")


def length(x: float) -> str:
    """A length in metres for a reader: µm below 1 mm, else mm; ``< 1 nm`` below 1 nm."""
    return numbers.length(x)


def angle(x: float) -> str:
    """An angle in radians for a reader: µrad below 1 mrad, else mrad; ``< 1 nrad``."""
    return numbers.angle(x)


def _mrad(x: float | None) -> str:
    return numbers.in_unit(x, "mrad")


def stats_table(rows: list[tuple[str, poecal.ErrorStats]]) -> str:
    """``label  n  position RMS  max  rotation RMS`` for each ``(label, stats)``; for image
    points (``quantity`` "pixel") ``reprojection RMS  max`` in px."""
    rot = any(s.rotation_rms is not None for _, s in rows)
    what = "reprojection" if any(s.quantity == "pixel" for _, s in rows) else "position"
    head = ["", "n", f"{what} RMS", f"{what} max"] + (["rotation RMS"] if rot else [])
    body = [[lab, str(s.n), error(s.position_rms, s.quantity),
             error(s.position_max, s.quantity)]
            + ([_mrad(s.rotation_rms)] if rot else []) for lab, s in rows]
    widths = [max(len(r[i]) for r in [head] + body) for i in range(len(head))]
    fmt = [f"{{:<{widths[0]}}}"] + [f"{{:>{w}}}" for w in widths[1:]]
    return "\n".join("  ".join(f.format(c) for f, c in zip(fmt, r)) for r in [head] + body)


def calibration_table(result: poecal.CalibrationResult) -> str:
    """Before/after on the calibration (and held-out) data, then rank, convergence, the
    variance factor and outliers, what the fit kept fixed and, with the compliance term,
    each joint's compliance and the joints skipped (and why)."""
    nominal = "nominal (base registered)" if result.registered else "nominal"
    rows = [(nominal, result.before), ("calibrated", result.after)]
    if result.holdout is not None:
        rows += [(f"held-out {nominal}", result.holdout.before_stats),
                 ("held-out calibrated", result.holdout.after_stats)]
    ident = result.identifiability
    threshold = result.settings.outlier_threshold
    kept = [f"  {k['text']}" for k in result.kept_fixed]
    return "\n".join([
        stats_table(rows),
        f"{ident.rank} of {ident.n_parameters} parameters identifiable "
        f"(expected {ident.expected_rank}), {result.iterations} iterations, "
        f"{'converged' if result.converged else 'NOT converged'}; "
        f"variance factor {result.variance_factor:.3g}; {len(result.outliers)} outliers "
        f"(beyond {threshold:g} a posteriori sigmas)"]
        + (["kept fixed (not fitted):"] + kept if kept else [])
        + compliance_lines(result)
        + station_lines(result.station_table()))


def registration_line(reg: dict) -> str:
    """What ``validate --register`` did: the base refit and how far it moved."""
    st = reg["stations"]
    also = f" and the poses of station{'s' if len(st) > 1 else ''} {', '.join(st)}" if st else ""
    return (f"registered: refitted the base frame{also} to the data (nothing else); the base "
            f"moved {length(reg['base_shift_m'])} and turned {angle(reg['base_rotation_rad'])}")


def station_lines(stations: list) -> list[str]:
    """The stations table: where each one stood (± 1 sigma) and its own errors."""
    if not stations:
        return []
    body = []
    for s in stations:
        pos = ", ".join(numbers.decimals(x, 4, strip=False) for x in s["position"])
        if s["reference"]:
            sig = "reference (held)"
        else:
            sig = (f"± {length(max(s['position_std']))}, "
                   f"± {angle(max(s['rotation_std']))}")
        after = s["after"]
        body.append([s["name"], str(s["readings"]), f"({pos}) m", sig,
                     error(after["position_rms"], after.get("quantity", "length"))])
    return ["stations (pose in the measurement frame, largest 1-sigma per axis):",
            _table(["station", "readings", "position", "std error", "RMS after"], body)]


def _table(head: list[str], body: list[list[str]]) -> str:
    widths = [max(len(r[i]) for r in [head] + body) for i in range(len(head))]
    fmt = [f"{{:<{widths[0]}}}"] + [f"{{:>{w}}}" for w in widths[1:]]
    return "\n".join("  ".join(f.format(c) for f, c in zip(fmt, r)).rstrip()
                     for r in [head] + body)


def selection_table(sel: poecal.Selection) -> str:
    """The table ``--select`` decided from: terms, parameters, identifiable, CV errors, chosen."""
    quantity = sel.result.after.quantity  # image points: px, px²
    square, scale, places = ("px²", 1.0, 4) if quantity == "pixel" else ("µm²", 1e12, 1)
    head = ["terms", "parameters", "identifiable", "CV RMS", "CV max",
            f"gain vs geometric ({square})", "chosen"]
    body = []
    for i, c in enumerate(sel.candidates):
        g, se = sel.gain[i] * scale, sel.gain_se[i] * scale
        gain = f"{numbers.signed(g, places, False)} ± {numbers.decimals(se, places, False)}"
        body.append([c.name, str(c.n_parameters), f"{c.rank}/{c.n_parameters}",
                     error(c.cv_position_rms, quantity), error(c.cv_position_max, quantity),
                     "" if i == 0 else gain + (" *" if sel.supported[i] else ""),
                     "yes" if i == sel.chosen else ""])
    return "\n".join([
        f"term selection: {sel.k}-fold cross-validation grouped by configuration "
        f"({len(sel.candidates[0].configuration_mse)} configurations)",
        _table(head, body),
        "gain: how much the held-out mean squared position error drops against the geometric "
        "model; * supported (gain > 2 standard errors). Kept: the supported candidate with the "
        "fewest parameters within one standard error of the best -> "
        + (", ".join(sel.terms) if sel.terms else "geometric only")])


def demo_lines(result: poecal.CalibrationResult, sim: poecal.Simulation) -> list[str]:
    """What ``poecal demo`` found: the four error rows, the headline, the noise floor and
    what the fit kept fixed."""
    hb, ha = result.holdout.before_stats, result.holdout.after_stats  # type: ignore[union-attr]
    noise_rms = float(np.sqrt(3 * np.mean(sim.holdout.sigma_position**2)))  # type: ignore
    truth_rms = float(np.sqrt(np.mean(sim.truth_error(result.model) ** 2)))
    nominal = result.nominal
    return [
        f"{nominal.name}: {len(np.unique(result.data.measurements.q, axis=0))} configurations"
        f" x {len(nominal.markers)} tracker reflectors, calibrated "
        f"{result.identifiability.rank} parameters in {result.iterations} iterations",
        stats_table([("calibration set, nominal" + (" (base registered)" if result.registered
                                                     else ""), result.before),
                     ("calibration set, calibrated", result.after),
                     ("held-out, nominal", hb), ("held-out, calibrated", ha)]),
        f"held-out position error: {mm(hb.position_rms)} RMS -> {mm(ha.position_rms)} RMS",
        f"(the tracker noise alone gives {mm(noise_rms)} RMS on these points; the "
        f"calibrated model is {mm(truth_rms)} RMS from the hidden true robot)"] + (
        ["kept fixed (not fitted):"] + [f"  {k['text']}" for k in result.kept_fixed]
        if result.kept_fixed else [])
