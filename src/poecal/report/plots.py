"""Figures of the report, drawn from the summary dict with matplotlib's Agg backend.

Each function returns a base64 PNG (``data:`` URI payload), so the HTML file is
self-contained and needs no network to view.
"""

from __future__ import annotations

import base64
import io

import numpy as np

__all__ = ["error_histograms", "per_pose_errors", "errors_vs_joints", "singular_values",
           "convergence", "length_unit", "angle_unit", "has_rotation", "FONT", "DPI"]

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


def _pairs(block: dict, quantity: str = "position") -> list[tuple[str, str, np.ndarray]]:
    """``(label, colour, errors in mm or mrad)`` for the error sets of a data block;
    ``quantity`` ``"position"`` or ``"rotation"`` (pose data)."""
    out = []
    for key, label, colour in (("before", "nominal", _BEFORE), ("after", "calibrated", _AFTER),
                               ("errors", "model", _AFTER)):
        if key in block and block[key].get(quantity) is not None:
            e = np.asarray([np.nan if v is None else v for v in block[key][quantity]], float)
            out.append((label, colour, e * 1e3))
    return out


def _unit(quantity: str, e: np.ndarray) -> tuple[str, float]:
    return length_unit(e) if quantity == "position" else angle_unit(e)


def error_histograms(block: dict, title: str, quantity: str = "position") -> str:
    """Histograms of the position (or, for pose data, rotation) errors of each set."""
    sets = _pairs(block, quantity)
    plt, fig = _figure(4.2 * len(sets), 2.8)
    for k, (label, colour, e) in enumerate(sets):
        ax = fig.add_subplot(1, len(sets), k + 1)
        unit, f = _unit(quantity, e)
        ax.hist(e * f, bins=min(30, max(5, len(e) // 4)), color=colour)
        ax.set_xlabel(f"{quantity} error ({unit})")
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
        unit, f = _unit(quantity, e)
        ax.fill_between(np.arange(len(e) + 1) - 0.5, np.append(e, e[-1:]) * f, step="post",
                        color=colour, linewidth=0)
        ax.set_ylabel(f"error ({unit})")
        ax.set_title(f"{title}: {label}, {quantity} error per measurement")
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
    unit, f = length_unit(e)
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
