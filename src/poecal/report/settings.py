"""The report's settings table: one row per setting, in a user's words.

A summary records its settings twice: ``options``, what the fit used (SI units:
``sigma_position_m``, with solver internals such as ``f_scale``), and ``cli_options``,
the command's options as given (``sigma_position_um``, ``argv_command``).  The table
shows each setting once, under a name a user knows, in the unit the command line
takes it; a key this module does not know is shown under its own name, spaces for
underscores.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from poecal import numbers

__all__ = ["settings_rows"]

_METHODS = {"ils": "iterated least squares", "lm": "Levenberg–Marquardt"}
_REGISTER = {"auto": "when it halves the error", True: "yes", False: "no"}


def _yes(v: Any) -> str:
    return "yes" if v else "no"


def _list(v: Any, unit: Callable[[float], str] = numbers.significant) -> str:
    if v is None or (isinstance(v, list | tuple) and not v):
        return "none"
    if isinstance(v, list | tuple):
        return ", ".join(_list(x, unit) for x in v)
    return unit(v) if isinstance(v, int | float) and not isinstance(v, bool) else str(v)


def _sigma(s: dict, si: str, given: str, show: Callable[[float | None], str]) -> str | None:
    """The fit's SI value if the summary has it, else the option as given (µ units)."""
    if si in s:
        return show(s[si])
    if given in s:
        return show(None if s[given] is None else s[given] * 1e-6)
    return None


def _pixels(v: float | None) -> str | None:
    return None if v is None else f"{numbers.significant(v)} px"


def _joint_sigma(s: dict) -> str | None:
    if "sigma_joint_urad" in s or "sigma_joint" in s:
        v = s.get("sigma_joint_urad")
        if v is None and s.get("sigma_joint") is not None:
            v = [x * 1e6 for x in s["sigma_joint"]]
        if v is None:
            return "none (joint readings exact)"
        return f"{_list(v)} µrad (µm for a prismatic joint)"
    return None


def _loss(s: dict) -> str | None:
    if "loss" not in s:
        return None
    if s["loss"] == "linear":
        return "none (plain least squares)"
    scale = s.get("f_scale")
    return s["loss"] + ("" if scale is None else
                        f", beyond {numbers.significant(scale)} a priori sigmas")


def _selection(s: dict) -> str | None:
    if "select" not in s:
        return None
    if not s["select"]:
        return "no (the terms as given)"
    return f"yes, by {s.get('folds', 5)}-fold cross-validation grouped by configuration"


def _chain(s: dict) -> str | None:
    base, tip = s.get("base_link"), s.get("tip_link")
    if base is None and tip is None:
        return None
    return f"{base or 'the root link'} → {tip or 'the only leaf link'}"


def _gravity(s: dict) -> str | None:
    if "gravity" not in s or (s["gravity"] is None and "compliance" not in s.get("terms", [])):
        return None
    if s["gravity"] is None:
        return "0, 0, -9.80665 m/s² (default)"
    return f"{_list(s['gravity'])} m/s²"


def _payloads(s: dict) -> str | None:
    if not s.get("payloads"):
        return None if "compliance" not in s.get("terms", []) else (
            "none given (the URDF's inertials, else a unit load at the wrist centre)")
    return "; ".join(f"{numbers.significant(m)} kg at ({_list(p)}) m" for m, p in s["payloads"])


def _get(key: str, show: Callable[[Any], str] = str) -> Callable[[dict], str | None]:
    return lambda s: show(s[key]) if key in s else None


#: (label, value from the merged settings, keys it accounts for) in the table's order.
_ROWS: tuple[tuple[str, Callable[[dict], str | None], tuple[str, ...]], ...] = (
    ("command", _get("argv_command"), ("argv_command",)),
    ("parameter set", _get("parameters"), ("parameters",)),
    ("solver", _get("method", lambda v: _METHODS.get(v, str(v))), ("method",)),
    ("robust loss", _loss, ("loss", "f_scale")),
    ("a priori position sigma (rows without a sigma_position column)",
     lambda s: _sigma(s, "sigma_position_m", "sigma_position_um", numbers.length),
     ("sigma_position_m", "sigma_position_um")),
    ("a priori rotation sigma (rows without a sigma_rotation column)",
     lambda s: _sigma(s, "sigma_rotation_rad", "sigma_rotation_urad", numbers.angle),
     ("sigma_rotation_rad", "sigma_rotation_urad")),
    ("a priori pixel sigma (image points without a sigma_pixel column)",
     lambda s: _pixels(s.get("sigma_pixel_px", s.get("sigma_pixel"))),
     ("sigma_pixel_px", "sigma_pixel")),
    ("camera intrinsics refined", _get("refine_intrinsics", _yes), ("refine_intrinsics",)),
    ("camera setup", _get("setup"), ("setup",)),
    ("joint reading sigma (errors in variables)", _joint_sigma,
     ("sigma_joint", "sigma_joint_urad")),
    ("register the base frame first", _get("register", lambda v: _REGISTER.get(v, str(v))),
     ("register",)),
    ("iteration limit", _get("max_iterations"), ("max_iterations",)),
    ("rank threshold (singular value relative to the largest)",
     _get("rtol", numbers.significant), ("rtol",)),
    ("outlier threshold", _get("outlier_threshold",
                               lambda v: f"{numbers.significant(v)} a posteriori sigmas"),
     ("outlier_threshold",)),
    ("marker positions fitted", _get("estimate_markers", _yes), ("estimate_markers",)),
    ("terms beyond geometry", _get("terms", _list), ("terms",)),
    ("term selection", _selection, ("select", "folds")),
    ("payloads (compliance)", _payloads, ("payloads",)),
    ("gravity (compliance)", _gravity, ("gravity",)),
    ("URDF chain", _chain, ("base_link", "tip_link")),
    ("random seed", _get("seed"), ("seed",)),
    ("simulated configurations", _get("poses"), ("poses",)),
    ("held-out configurations", _get("holdout_poses"), ("holdout_poses",)),
)


def settings_rows(summary: dict) -> list[tuple[str, str]]:
    """``(setting, value)`` rows of a summary's ``options`` and ``cli_options``, each
    setting once (the fit's record first, the command's options for the rest)."""
    merged = {**summary.get("cli_options", {}), **summary.get("options", {})}
    if summary.get("kind") != "position":  # markers: position data only
        merged.pop("estimate_markers", None)
    if summary.get("kind") == "position":  # rotations: pose data only
        for key in ("sigma_rotation_rad", "sigma_rotation_urad"):
            merged.pop(key, None)
    pixel = summary.get("kind") == "pixel"
    for key in (("sigma_position_m", "sigma_position_um", "sigma_rotation_rad",
                 "sigma_rotation_urad") if pixel else
                ("sigma_pixel_px", "sigma_pixel", "refine_intrinsics", "setup", "camera",
                 "target")):  # the sigmas and options of the other kinds
        merged.pop(key, None)
    rows, seen = [], {"estimate_markers", "sigma_rotation_rad", "sigma_rotation_urad"}
    for label, value, keys in _ROWS:
        seen.update(keys)
        text = value(merged)
        if text is not None:
            rows.append((label, text))
    for key, v in merged.items():
        if key not in seen:
            rows.append((key.replace("_", " "), _list(v) if isinstance(v, list | tuple)
                         else _yes(v) if isinstance(v, bool) else
                         "–" if v is None else _list(v)))
    return rows
