"""The report's figures: every label inside the figure, integer iteration ticks, readable
tick labels, and axis units that match the plotted numbers."""

from __future__ import annotations

import io

import numpy as np
import pytest

from poecal.report import plots


@pytest.fixture
def figures(monkeypatch):
    """Figures the plot functions drew, laid out as saved (then closed)."""
    drawn = []

    def keep(plt, fig):
        fig.savefig(io.BytesIO(), format="png")  # runs the layout as the real one does
        drawn.append(fig)
        return ""

    monkeypatch.setattr(plots, "_png", keep)
    yield drawn
    import matplotlib.pyplot as plt

    for fig in drawn:
        plt.close(fig)


def _block(n=60, joints=6, seed=0):
    rng = np.random.default_rng(seed)
    return {"q": rng.uniform(-3, 3, (n, joints)).tolist(),
            "before": {"position": rng.uniform(2e-3, 2e-2, n).tolist()},
            "after": {"position": rng.uniform(5e-6, 1.1e-4, n).tolist()}}


def _history():
    return [{"iteration": i, "cost": c, "step": s}
            for i, (c, s) in enumerate([(1.34e7, 8237), (1708, 65), (271.5, 0.02), (271.5, 0)])]


def _draw_all():
    b = _block()
    plots.error_histograms(b, "calibration set")
    plots.per_pose_errors(b, "calibration set")
    plots.errors_vs_joints(b, [f"j{i}" for i in range(1, 7)], "calibration set",
                           ["revolute"] * 6)
    plots.singular_values(list(np.logspace(0.3, -1.5, 33)), 31)
    plots.convergence(_history())


def _texts(fig):
    out = [t for t in fig.texts if t.get_text()]  # the suptitle
    for ax in fig.axes:
        out += [ax.xaxis.label, ax.yaxis.label, ax.title]
        lo, hi = sorted(ax.get_xlim())
        out += [t for t, x in zip(ax.get_xticklabels(), ax.get_xticks()) if lo <= x <= hi]
        lo, hi = sorted(ax.get_ylim())
        out += [t for t, y in zip(ax.get_yticklabels(), ax.get_yticks()) if lo <= y <= hi]
    return [t for t in out if t.get_text() and t.get_visible()]


def test_every_label_lies_inside_its_figure(figures):
    _draw_all()
    assert len(figures) == 5
    for fig in figures:
        r = fig.canvas.get_renderer()
        w, h = fig.bbox.width, fig.bbox.height
        for t in _texts(fig):
            bb = t.get_window_extent(r)
            assert bb.x0 >= -0.5 and bb.y0 >= -0.5 and bb.x1 <= w + 0.5 and bb.y1 <= h + 0.5, (
                t.get_text(), bb, (w, h))


def test_labels_do_not_overlap_the_neighbouring_axes(figures):
    plots.errors_vs_joints(_block(), [f"j{i}" for i in range(1, 7)], "s", ["revolute"] * 6)
    fig = figures[0]
    r = fig.canvas.get_renderer()
    boxes = [ax.get_tightbbox(r) for ax in fig.axes]
    for i, a in enumerate(boxes):
        for b in boxes[i + 1:]:
            overlap_w = min(a.x1, b.x1) - max(a.x0, b.x0)
            overlap_h = min(a.y1, b.y1) - max(a.y0, b.y0)
            assert overlap_w <= 0 or overlap_h <= 0


def test_iteration_and_index_ticks_are_integers(figures):
    plots.convergence(_history())
    plots.convergence(_history()[:1])  # converged at the start: one point
    plots.singular_values(list(np.logspace(0.3, -1.5, 5)), 5)
    plots.singular_values([2.0], 1)
    assert len(figures) == 4
    for fig in figures:
        ax = fig.axes[0]
        lo, hi = ax.get_xlim()
        ticks = [x for x in ax.get_xticks() if lo <= x <= hi]
        assert ticks and all(float(x).is_integer() for x in ticks), ticks


def test_tick_labels_are_readable(figures):
    _draw_all()
    for fig in figures:
        for t in _texts(fig):
            assert t.get_fontsize() >= 9, (t.get_text(), t.get_fontsize())


def test_axis_units_match_the_plotted_values(figures):
    b = _block()
    plots.error_histograms(b, "s")
    nominal, calibrated = figures[0].axes
    assert nominal.get_xlabel() == "position error (mm)"
    assert calibrated.get_xlabel() == "position error (µm)"  # the values are µm
    edges = [p.get_x() + p.get_width() for p in calibrated.patches]
    assert max(edges) == pytest.approx(max(b["after"]["position"]) * 1e6)
    edges = [p.get_x() + p.get_width() for p in nominal.patches]
    assert max(edges) == pytest.approx(max(b["before"]["position"]) * 1e3)

    plots.per_pose_errors(b, "s")
    top, bottom = figures[1].axes
    assert top.get_ylabel() == "error (mm)" and bottom.get_ylabel() == "error (µm)"
    assert bottom.get_ylim()[1] == pytest.approx(max(b["after"]["position"]) * 1e6, rel=0.1)


def test_prismatic_joints_are_plotted_in_mm(figures):
    b = _block(joints=2)
    b["q"] = [[q1, q2 / 10] for q1, q2 in b["q"]]  # j2 a slide of +-0.3 m
    plots.errors_vs_joints(b, ["turn", "slide"], "s", ["revolute", "prismatic"])
    turn, slide = figures[0].axes
    assert turn.get_xlabel() == "turn (deg)" and slide.get_xlabel() == "slide (mm)"
    x = slide.lines[0].get_xdata()
    assert np.allclose(x, np.asarray(b["q"])[:, 1] * 1e3)
    assert turn.get_ylabel() == "calibrated error (µm)"
    assert np.allclose(turn.lines[0].get_ydata(), np.asarray(b["after"]["position"]) * 1e6)
