"""Figures of the report, drawn from the summary dict with matplotlib's Agg backend.

Each function returns a base64 PNG (``data:`` URI payload), so the HTML file is
self-contained and needs no network to view.
"""

from __future__ import annotations

import base64
import io

import numpy as np

__all__ = ["error_histograms", "per_pose_errors", "errors_vs_joints", "singular_values",
           "convergence"]

_BEFORE, _AFTER = "#c0504d", "#4f81bd"


def _figure(w: float, h: float):
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt, plt.figure(figsize=(w, h), dpi=80)


def _png(plt, fig, **adjust) -> str:
    # Fixed margins: tight_layout would cost more time than all the numerics.
    fig.subplots_adjust(**{"left": 0.08, "right": 0.98, "bottom": 0.17, "top": 0.88,
                           "wspace": 0.3, "hspace": 0.6, **adjust})
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return base64.b64encode(buf.getvalue()).decode("ascii")


def _pairs(block: dict) -> list[tuple[str, str, np.ndarray]]:
    """``(label, colour, errors in mm)`` for the error sets of a data block."""
    out = []
    for key, label, colour in (("before", "nominal", _BEFORE), ("after", "calibrated", _AFTER),
                               ("errors", "model", _AFTER)):
        if key in block:
            out.append((label, colour, np.asarray(block[key]["position"], float) * 1e3))
    return out


def error_histograms(block: dict, title: str) -> str:
    sets = _pairs(block)
    plt, fig = _figure(4.2 * len(sets), 2.8)
    for k, (label, colour, e) in enumerate(sets):
        ax = fig.add_subplot(1, len(sets), k + 1)
        ax.hist(e, bins=min(30, max(5, len(e) // 4)), color=colour)
        ax.set_xlabel("position error (mm)")
        ax.set_ylabel("measurements")
        ax.set_title(f"{title}: {label}")
    return _png(plt, fig)


def per_pose_errors(block: dict, title: str) -> str:
    sets = _pairs(block)
    plt, fig = _figure(9, 1.9 * len(sets) + 0.4)
    for k, (label, colour, e) in enumerate(sets):
        ax = fig.add_subplot(len(sets), 1, k + 1)
        ax.fill_between(np.arange(len(e) + 1) - 0.5, np.append(e, e[-1:]), step="post",
                        color=colour, linewidth=0)
        ax.set_ylabel("error (mm)")
        ax.set_title(f"{title}: {label}, per measurement", fontsize=10)
        ax.set_xlim(-0.5, len(e) - 0.5)
    fig.axes[-1].set_xlabel("measurement (file order)")
    return _png(plt, fig, bottom=0.35 / (0.5 * len(sets) + 0.1), top=0.9)


def errors_vs_joints(block: dict, joint_names: list[str], title: str) -> str:
    q = np.asarray(block["q"], float)
    sets = _pairs(block)
    n = q.shape[1]
    cols = min(n, 4)
    rows = int(np.ceil(n / cols))
    plt, fig = _figure(2.6 * cols, 2.2 * rows + 0.3)
    label, colour, e = sets[-1]
    for i in range(n):
        ax = fig.add_subplot(rows, cols, i + 1)
        ax.plot(np.degrees(q[:, i]), e, ".", color=colour, ms=3)
        ax.set_xlabel(f"{joint_names[i] if i < len(joint_names) else i + 1} (deg)", fontsize=8)
        if i % cols == 0:
            ax.set_ylabel(f"{label} error (mm)", fontsize=8)
        ax.tick_params(labelsize=7)
    fig.suptitle(f"{title}: error against each joint reading", fontsize=10)
    return _png(plt, fig, bottom=0.25 / rows, top=1 - 0.3 / (2.2 * rows + 0.3), hspace=0.8)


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
    ax.set_title("singular values of the scaled identification Jacobian", fontsize=10)
    ax.legend(fontsize=8)
    return _png(plt, fig)


def convergence(history: list[dict]) -> str:
    plt, fig = _figure(6, 2.6)
    ax = fig.add_subplot(1, 1, 1)
    it = [h["iteration"] for h in history]
    cost = [max(h["cost"] or 0.0, 1e-300) for h in history]
    ax.semilogy(it, cost, "o-", color=_AFTER)
    ax.set_xlabel("iteration")
    ax.set_ylabel("cost  ½|r|²")
    ax.set_title("convergence", fontsize=10)
    return _png(plt, fig)
