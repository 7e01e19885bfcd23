"""Figures of the report, drawn from the summary dict with matplotlib's Agg backend.

Each function returns a base64 PNG (``data:`` URI payload), so the HTML file is
self-contained and needs no network to view.
"""

from __future__ import annotations

import base64
import io
import math

import numpy as np

__all__ = ["error_histograms", "per_pose_errors", "errors_vs_joints", "singular_values",
           "convergence", "view_errors", "reprojection_vectors", "length_unit", "angle_unit",
           "has_rotation", "is_pixel", "nice_number", "FONT", "DPI"]

_BEFORE, _AFTER = "#c0504d", "#4f81bd"


#: Font sizes (points) of every figure: readable at the page's width.
FONT = {"font.size": 10, "axes.titlesize": 10, "axes.labelsize": 10, "xtick.labelsize": 9,
        "ytick.labelsize": 9, "legend.fontsize": 9, "figure.titlesize": 11}
DPI = 90


def _figure(w: float, h: float):
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    matplotlib.rcParams.update(FONT)
    # Constrained layout: every label inside the figure, whatever its length.
    return plt, plt.figure(figsize=(w, h), dpi=DPI, layout="constrained")


def _png(plt, fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return base64.b64encode(buf.getvalue()).decode("ascii")


def _integer_ticks(axis) -> None:
    from matplotlib.ticker import MaxNLocator

    axis.set_major_locator(MaxNLocator(integer=True, min_n_ticks=1))


def length_unit(e_mm: np.ndarray) -> tuple[str, float]:
    """``("µm", 1e3)`` for errors (mm) all below 1 mm, else ``("mm", 1.0)``: the unit of
    an axis and the factor from mm, so that its label says what its numbers are."""
    big = float(np.nanmax(np.abs(e_mm))) if np.size(e_mm) else 0.0
    return ("µm", 1e3) if big < 1.0 else ("mm", 1.0)


def angle_unit(e_mrad: np.ndarray) -> tuple[str, float]:
    """``("µrad", 1e3)`` for errors (mrad) all below 1 mrad, else ``("mrad", 1.0)``."""
    unit, f = length_unit(e_mrad)
    return ("µrad" if unit == "µm" else "mrad"), f


def has_rotation(block: dict) -> bool:
    """Whether a data block has rotation errors (pose data)."""
    return any(block.get(k, {}).get("rotation") is not None for k in ("before", "after", "errors"))


def is_pixel(block: dict) -> bool:
    """Whether a data block is of image points: its errors are reprojection errors in px."""
    return block.get("quantity") == "pixel" or block.get("kind") == "pixel"


#: The error sets of a data block: key, label, colour.
_SETS = (("before", "nominal", _BEFORE), ("after", "calibrated", _AFTER),
         ("errors", "model", _AFTER))


def _pairs(block: dict, quantity: str = "position") -> list[tuple[str, str, np.ndarray]]:
    """``(label, colour, errors in mm or mrad)`` for the error sets of a data block;
    ``quantity`` ``"position"`` or ``"rotation"`` (pose data); px for image points."""
    out = []
    f = 1.0 if is_pixel(block) else 1e3
    for key, label, colour in _SETS:
        if key in block and block[key].get(quantity) is not None:
            e = np.asarray([np.nan if v is None else v for v in block[key][quantity]], float)
            out.append((label, colour, e * f))
    return out


def _unit(block: dict, quantity: str, e: np.ndarray) -> tuple[str, float]:
    if is_pixel(block):
        return "px", 1.0
    return length_unit(e) if quantity == "position" else angle_unit(e)


def _what(block: dict, quantity: str) -> str:
    return "reprojection" if is_pixel(block) else quantity


def error_histograms(block: dict, title: str, quantity: str = "position") -> str:
    """Histograms of the position (or, for pose data, rotation) errors of each set."""
    sets = _pairs(block, quantity)
    plt, fig = _figure(4.2 * len(sets), 2.8)
    for k, (label, colour, e) in enumerate(sets):
        ax = fig.add_subplot(1, len(sets), k + 1)
        unit, f = _unit(block, quantity, e)
        ax.hist(e * f, bins=min(30, max(5, len(e) // 4)), color=colour)
        ax.set_xlabel(f"{_what(block, quantity)} error ({unit})")
        ax.set_ylabel("measurements")
        _integer_ticks(ax.yaxis)
        ax.set_title(f"{title}: {label}")
    return _png(plt, fig)


def per_pose_errors(block: dict, title: str, quantity: str = "position") -> str:
    """The position (or rotation) error of each measurement, in file order."""
    sets = _pairs(block, quantity)
    plt, fig = _figure(9, 1.7 * len(sets) + 0.5)
    for k, (label, colour, e) in enumerate(sets):
        ax = fig.add_subplot(len(sets), 1, k + 1)
        unit, f = _unit(block, quantity, e)
        ax.fill_between(np.arange(len(e) + 1) - 0.5, np.append(e, e[-1:]) * f, step="post",
                        color=colour, linewidth=0)
        ax.set_ylabel(f"error ({unit})")
        ax.set_title(f"{title}: {label}, {_what(block, quantity)} error per measurement")
        ax.set_xlim(-0.5, len(e) - 0.5)
        _integer_ticks(ax.xaxis)
    fig.axes[-1].set_xlabel("measurement (file order)")
    return _png(plt, fig)


def errors_vs_joints(block: dict, joint_names: list[str], title: str,
                     joint_types: list[str] | None = None) -> str:
    """The calibrated error against each joint reading: revolute joints in degrees,
    prismatic ones in mm (``joint_types``: ``"revolute"``/``"prismatic"`` per joint)."""
    q = np.asarray(block["q"], float)
    sets = _pairs(block)
    n = q.shape[1]
    cols = min(n, 3)
    rows = int(np.ceil(n / cols))
    plt, fig = _figure(3.0 * cols, 2.3 * rows + 0.4)
    label, colour, e = sets[-1]
    unit, f = _unit(block, "position", e)
    types = list(joint_types or [])
    for i in range(n):
        ax = fig.add_subplot(rows, cols, i + 1)
        prismatic = i < len(types) and types[i] == "prismatic"
        x, xu = (q[:, i] * 1e3, "mm") if prismatic else (np.degrees(q[:, i]), "deg")
        ax.plot(x, e * f, ".", color=colour, ms=4)
        ax.set_xlabel(f"{joint_names[i] if i < len(joint_names) else i + 1} ({xu})")
        if i % cols == 0:
            ax.set_ylabel(f"{label} error ({unit})")
    fig.suptitle(f"{title}: error against each joint reading")
    return _png(plt, fig)


def singular_values(s: list[float], rank: int) -> str:
    s = np.asarray([v if v is not None else np.nan for v in s], float)
    plt, fig = _figure(6, 2.8)
    ax = fig.add_subplot(1, 1, 1)
    idx = np.arange(1, len(s) + 1)
    ok = idx <= rank
    ax.semilogy(idx[ok], np.maximum(s[ok], 1e-300), "o", color=_AFTER, label="identifiable")
    if np.any(~ok):
        ax.semilogy(idx[~ok], np.maximum(s[~ok], 1e-16 * np.nanmax(s)), "x", color=_BEFORE,
                    label="below the rank threshold")
    ax.set_xlabel("index")
    ax.set_ylabel("singular value (scaled)")
    _integer_ticks(ax.xaxis)
    ax.set_title("singular values of the scaled identification Jacobian")
    ax.legend()
    return _png(plt, fig)


def convergence(history: list[dict]) -> str:
    plt, fig = _figure(6, 2.6)
    ax = fig.add_subplot(1, 1, 1)
    it = [h["iteration"] for h in history]
    cost = [max(h["cost"] or 0.0, 1e-300) for h in history]
    ax.semilogy(it, cost, "o-", color=_AFTER)
    ax.set_xlabel("iteration")
    _integer_ticks(ax.xaxis)
    ax.set_ylabel("cost ½‖r‖² (scaled)")
    ax.set_title("convergence")
    return _png(plt, fig)


def nice_number(x: float, *, down: bool = False) -> float:
    """The number of the series 1, 2, 5, 10, 20, ... nearest ``x`` > 0 (on a log scale);
    with ``down`` the largest not above ``x`` (an arrow scale that keeps a bound).

    >>> nice_number(437.0), nice_number(437.0, down=True), nice_number(0.3, down=True)
    (500.0, 200.0, 0.2)
    """
    if down:
        e = math.floor(math.log10(x))
        # 0.5: x a hair below a power of ten, whose log10 rounded up
        m = next(m for m in (5.0, 2.0, 1.0, 0.5) if m * 10.0**e <= x * (1 + 1e-12))
        return float(f"{m * 10.0**e:.12g}")
    e = np.floor(np.log10(x))
    steps = np.array([1.0, 2.0, 5.0, 10.0])
    return float(steps[np.argmin(np.abs(np.log10(steps * 10.0**e) - np.log10(x)))] * 10.0**e)


def _rows(values: list) -> np.ndarray:
    """A (m, 2) list with nulls as a float array with NaN."""
    return np.array([[np.nan if x is None else x for x in r] for r in values], float)


def view_errors(block: dict, title: str) -> str:
    """The RMS reprojection error of each view (image) of image points, of each model,
    with the views' outlier threshold; a log scale when the sets differ much."""
    views = block["views"]
    sets = [(k, label, c) for k, label, c in _SETS if k in views[0]]
    rms = np.array([[v[k]["position_rms"] for v in views] for k, _, _ in sets], float)
    n = len(views)
    plt, fig = _figure(min(max(6.0, 0.25 * n + 2.0), 11.0), 3.0)
    ax = fig.add_subplot(1, 1, 1)
    w = 0.8 / len(sets)
    for i, (_, label, colour) in enumerate(sets):
        ax.bar(np.arange(n) + (i - (len(sets) - 1) / 2) * w, rms[i], w, color=colour,
               label=label)
    limit = block["view_outlier_factor"] * block["view_median_rms"]
    ax.axhline(limit, color="#333", ls="--", lw=1,
               label=f"outlier above {block['view_outlier_factor']:g}x the median")
    if np.nanmax(rms) > 20 * max(np.nanmin(rms), 1e-300):
        ax.set_yscale("log")
    ax.set_xticks(np.arange(n), [v["name"] for v in views], rotation=90 if n > 8 else 0)
    ax.set_ylabel("RMS reprojection error (px)")
    ax.set_title(f"{title}: reprojection error per view (image)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return _png(plt, fig)


def reprojection_vectors(block: dict, title: str, size: tuple[int, int] | None = None
                         ) -> str:
    """The residual vector of every image point (projected minus measured pixel), drawn from
    its measured pixel over the image area (``size``, width x height px; else the points'
    extent), enlarged by a stated factor; views flagged as outliers in red.  Of the
    calibrated model (``after``), else of the model validated (``errors``)."""
    uv = _rows(block["uv"])
    d = _rows(block["after" if "after" in block else "errors"]["uv_error"])
    w, h = size if size is not None else (np.nanmax(uv[:, 0]) + 1.0, np.nanmax(uv[:, 1]) + 1.0)
    length = np.hypot(d[:, 0], d[:, 1])
    typical = float(np.nanpercentile(length, 95)) if np.any(length > 0) else 1.0
    scale = nice_number(0.06 * max(w, h) / typical)  # the 95th percentile ~ 6 % of the image
    bad = {v["name"] for v in block["views"] if v["outlier"]}
    out = np.array([x in bad for x in block["view"]], bool)
    plt, fig = _figure(7.0, 7.0 * h / w + 0.6)
    from matplotlib.patches import Rectangle

    ax = fig.add_subplot(1, 1, 1)
    ax.add_patch(Rectangle((-0.5, -0.5), w, h, fill=False, color="#999", lw=1))
    q = None
    for mask, colour in ((~out, _AFTER), (out, _BEFORE)):
        if mask.any():
            q = ax.quiver(uv[mask, 0], uv[mask, 1], d[mask, 0], d[mask, 1], color=colour,
                          angles="xy", scale_units="xy", scale=1.0 / scale, width=0.0025)
    key = nice_number(typical)
    ax.quiverkey(q, 0.9, 0.96, key, f"{key:g} px error", labelpos="W", coordinates="axes")
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(h - 0.5, -0.5)  # v down, as in the image
    ax.set_aspect("equal")
    ax.set_xlabel("u (px)")
    ax.set_ylabel("v (px)")
    ax.set_title(f"{title}: reprojection errors, drawn {scale:g}x their size"
                 + (" (red: outlier views)" if out.any() else ""), loc="left")
    return _png(plt, fig)
