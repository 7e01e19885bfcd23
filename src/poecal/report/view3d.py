"""The report's "3D view" section: the measured points, their errors and the robot's axes.

An interactive plotly.js figure (rotate, zoom, hover), drawn from the summary dict only
(:mod:`poecal.report.html`), in the measurement frame, metres:

* each data block's measured points (``data.*.xyz``, :mod:`poecal.calibration.fit.spatial`)
  as markers: marker positions or measured tool origins, one per reading; for image
  points one per view, the camera's (eye-in-hand; the target's eye-to-hand) origin from
  the view's image by PnP.  A reading measured from a station (``data.*.station``) is
  moved into the measurement frame by that station's calibrated pose (``stations``);
* their errors as arrows: a segment from the measured point along each model's
  ``xyz_error`` (the model's point minus the measured one: the arrow points to where the
  model puts it) times that model's scale factor: :data:`ARROW_SHARE` of the points'
  extent over the model's largest error (over all blocks), rounded down to 1, 2 or 5
  times a power of ten, so the calibrated model's small residuals show their pattern
  too; each scale is stated in the legend and the caption ("nominal arrows ×10,
  calibrated arrows ×2000").  The nominal is the model the fit started from
  (``before``), calibrated ``after``; for a validation the model validated (``errors``);
* the joint axes of the nominal and the calibrated model: each joint's line (direction
  ``axis_*``, through ``point_*`` = omega x v of its screw ``(omega, v)``) placed by the
  base pose (``geometry.base_start``, ``geometry.base_calibrated``), drawn
  :data:`AXIS_SHARE` of the robot's size long (the largest distance from the base origin
  of the axes' centres and the tool point at home), centred on the axis's point nearest
  the previous joint's centre (the first joint's: nearest the base origin).  A prismatic
  joint's screw ``(0, v)`` has no place: its line goes through the previous joint's
  centre (the base origin for the first joint);
* the stations (``stations``: each frame's origin and axes, as long as a joint axis), or
  else the measurement frame's own axes;
* hover: per point the reading's line in its file (``line N`` of ``data.*.rows``; ``row
  i``, the 0-based index, when the block has no ``source``), its marker (``tool pose``
  for poses) and station if any, and each model's error size in mm; for image points the
  view, its first line and each model's RMS reprojection error of the view in px.

At most :data:`VIEW_POINTS` points per data block are drawn (every k-th reading; the
caption says so).  Coordinates are rounded to 0.1 µm.  The figure's data go into a
``<script type="application/json">`` with every ``<``, ``>`` and ``&`` escaped (``\\u003c``
...), so no name in the summary can end the script element; one short inline script hands
them to ``Plotly.newPlot``.  The plotly.js gl3d bundle (:data:`BUNDLE`, MIT, vendored in
``poecal/report/vendor``) is written inline once, so the page needs no network; it adds
1.75 MB to the page (the tracker demo's report: 2.2 MB, 375 KB without the view).
"""

from __future__ import annotations

import functools
import html
import json
import math
import re
from importlib import resources

import numpy as np

from poecal import numbers
from poecal.calibration.fit.spatial import VIEW_POINTS
from poecal.report import plots

__all__ = ["view3d_section", "view_figure", "plotly_bundle", "joint_lines",
           "robot_size", "BUNDLE", "ARROW_SHARE", "AXIS_SHARE"]

#: The vendored plotly.js bundle, in the package's ``report/vendor`` folder.
BUNDLE = "plotly-gl3d.min.js"
#: The largest nominal arrow is at most this share of the points' extent (before rounding).
ARROW_SHARE = 0.15
#: Each joint axis, and each axis of a station's frame, is this share of the robot's size long.
AXIS_SHARE = 0.4

#: The element ids of the figure and of its data.
DIV_ID, DATA_ID = "poecal-view3d", "poecal-view3d-data"
_TITLES = {"calibration": "calibration set", "holdout": "held-out set"}
_SETS = (("before", "nominal", "#ff7f0e"), ("after", "calibrated", "#9467bd"),
         ("errors", "model", "#ff7f0e"))
_POINT_STYLE = {"calibration": ("#1f77b4", "circle"), "holdout": ("#17becf", "diamond")}
_FRAME_COLOURS = ("#d62728", "#2ca02c", "#1f77b4")
_SCRIPT = (f'(function(){{var f=JSON.parse(document.getElementById("{DATA_ID}").textContent);'
           f'Plotly.newPlot("{DIV_ID}",f.data,f.layout,f.config);}})();')


def _esc(x) -> str:
    return html.escape(str(x), quote=True)


@functools.cache
def plotly_bundle() -> str:
    """The vendored plotly.js gl3d bundle's text (read once), safe inside ``<script>``."""
    text = resources.files("poecal.report").joinpath("vendor").joinpath(BUNDLE).read_text("utf-8")
    # A "</script" would end the element early; the bundle has none, and stays so.
    return re.sub(r"</(script)", r"<\\/\1", text, flags=re.I)


def _json_for_script(value) -> str:
    """JSON text that cannot close or comment out the ``<script>`` element it is in."""
    text = json.dumps(value, separators=(",", ":"), allow_nan=False, ensure_ascii=False)
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def _column(a: np.ndarray) -> list:
    """A coordinate column for plotly: rounded to 0.1 µm, NaN (or inf) as null (a gap)."""
    out = np.round(a, 7).astype(object)
    out[~np.isfinite(a)] = None
    return out.tolist()


def _xyz(points: np.ndarray) -> dict:
    """``(k, 3)`` points (NaN rows: gaps) as plotly's x, y, z."""
    return {"x": _column(points[:, 0]), "y": _column(points[:, 1]), "z": _column(points[:, 2])}


def _segments(start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """``(k, 3)`` starts and ends as one polyline ``(3k, 3)``: start, end, gap."""
    out = np.full((len(start), 3, 3), np.nan)
    out[:, 0], out[:, 1] = start, end
    return out.reshape(-1, 3)


def _apply(T: np.ndarray, x: np.ndarray) -> np.ndarray:
    return x @ T[:3, :3].T + T[:3, 3]


def _station_frame(summary: dict, block: dict, xyz: np.ndarray,
                   vectors: list[np.ndarray]) -> tuple[np.ndarray, list[np.ndarray], bool]:
    """Points and vectors of a block with a station column in the measurement frame (by the
    summary's station poses); the flag: a station without a pose left them in its frame."""
    labels = block.get("station")
    if not labels:
        return xyz, vectors, False
    labels = labels[::_step(block)]
    poses = {st["name"]: np.asarray(st["pose"], float) for st in summary.get("stations", [])}
    labels = np.asarray(labels)
    xyz, vectors, missing = xyz.copy(), [v.copy() for v in vectors], False
    for name in np.unique(labels):  # a loop over stations, a handful
        rows = labels == name
        if name not in poses:
            missing = True
            continue
        T = poses[name]
        xyz[rows] = _apply(T, xyz[rows])
        for v in vectors:
            v[rows] = v[rows] @ T[:3, :3].T
    return xyz, vectors, missing


def _blocks(summary: dict) -> list[dict]:
    """Per data block with points: what the view draws of it (measurement frame, m)."""
    out = []
    for key, block in summary.get("data", {}).items():
        if not block.get("xyz"):
            continue
        sets = [(k, label, colour) for k, label, colour in _SETS
                if (block.get(k) or {}).get("xyz_error") is not None]
        xyz = np.asarray(block["xyz"], dtype=float)
        vectors = [np.asarray(block[k]["xyz_error"], dtype=float) for k, _, _ in sets]
        keep = [v.shape == xyz.shape for v in vectors]  # a set of other rows is not drawn
        sets = [s for s, k in zip(sets, keep) if k]
        vectors = [v for v, k in zip(vectors, keep) if k]
        xyz, vectors, missing = _station_frame(summary, block, xyz, vectors)
        step = _step(block)
        title = _TITLES.get(key, key) if "after" in summary else "data"
        out.append({"key": key, "title": title, "block": block, "xyz": xyz, "sets": sets,
                    "vectors": vectors, "step": step, "unplaced": missing})
    return out


def _step(block: dict) -> int:
    """The block's stride: ``xyz[i]`` is row ``i * step`` (1 for image points' views)."""
    return int(block.get("xyz_step", 1))


def _labels(b: dict) -> list[str]:
    """Per point: its line (or row index) and marker, as hover text (names escaped)."""
    block = b["block"]
    if block.get("views") and len(block["views"]) == len(b["xyz"]):  # image points
        sets = [(k, label) for k, label, _ in b["sets"]]
        return [f"{_esc(v['name'])}<br>first line {v['row']}" + "".join(
            f"<br>{label} RMS {numbers.in_unit(v[k]['position_rms'], 'px')}"
            for k, label in sets if k in v) for v in block["views"]]
    where, sl = ("line" if block.get("source") else "row"), slice(None, None, b["step"])
    rows = block["rows"][sl] if block.get("source") else range(0, len(block["q"]), b["step"])
    what = ([f"marker {_esc(m or 'tool origin')}" for m in block["marker"][sl]]
            if block.get("marker") else ["tool pose"] * len(b["xyz"]))
    if block.get("station"):
        what = [f"{w}<br>station {_esc(s)}" for w, s in zip(what, block["station"][sl])]
    return [f"{where} {r}<br>{w}" for r, w in zip(rows, what)]


def _point_traces(b: dict, scales: dict[str, float]) -> list[dict]:
    """The markers of a block's points and one arrow trace per model."""
    title = _esc(b["title"])
    colour, symbol = _POINT_STYLE.get(b["key"], ("#1f77b4", "circle"))
    xyz = b["xyz"]
    sizes = [np.linalg.norm(v, axis=1) for v in b["vectors"]]
    texts = _labels(b)
    for (_, label, _), e in zip(b["sets"], sizes):
        texts = [f"{t}<br>{label} error {numbers.in_unit(None if np.isnan(x) else x, 'mm')}"
                 for t, x in zip(texts, e.tolist())]
    group = f"points-{b['key']}"
    traces = [{"type": "scatter3d", "mode": "markers", "name": f"{title}: measured points",
               "legendgroup": group, **_xyz(xyz), "text": texts,
               "hovertemplate": "%{text}<extra></extra>",
               "marker": {"size": 3, "color": colour, "symbol": symbol}}]
    for (k, label, arrow), v in zip(b["sets"], b["vectors"]):
        scale = scales[k]
        line = _segments(xyz, xyz + scale * v)
        traces.append({"type": "scatter3d", "mode": "lines", "hoverinfo": "skip",
                       "name": f"{title}: {label} errors ×{scale:g}", "legendgroup": group,
                       **_xyz(line), "line": {"color": arrow, "width": 3 if k != "after" else 4}})
    return traces


def _centres(points: np.ndarray, axes: np.ndarray, has_point: np.ndarray) -> np.ndarray:
    """Each axis's point nearest the previous centre (the first: nearest the base origin);
    a prismatic joint (no point) takes the previous centre."""
    out, prev = np.empty_like(points), np.zeros(3)
    for i in range(len(points)):  # a loop over joints
        if has_point[i]:
            p, a = points[i], axes[i]
            prev = p + a * float(a @ (prev - p))
        out[i] = prev
    return out


def _axes(geometry: dict, which: str) -> tuple[np.ndarray, np.ndarray]:
    """The ``which`` model's joint axes in the base frame: ``(centres (n, 3), unit
    directions (n, 3))`` (``geometry.joints``' ``point_*`` and ``axis_*``)."""
    joints = geometry["joints"]
    axes = np.array([j[f"axis_{which}"] for j in joints], dtype=float).reshape(-1, 3)
    has = np.array([f"point_{which}" in j for j in joints], dtype=bool)
    points = np.array([j.get(f"point_{which}", (0.0, 0.0, 0.0)) for j in joints],
                      dtype=float).reshape(-1, 3)
    return _centres(points, axes, has), axes


def joint_lines(geometry: dict, which: str, length: float) -> tuple[np.ndarray, np.ndarray]:
    """The joint axes of the ``which`` ("nominal" or "calibrated") model in the measurement
    frame: ``(starts (n, 3), ends (n, 3))``, ``length`` m long (see the module docstring)."""
    c, axes = _axes(geometry, which)
    T = np.asarray(geometry["base_start" if which == "nominal" else "base_calibrated"], float)
    return _apply(T, c - 0.5 * length * axes), _apply(T, c + 0.5 * length * axes)


def robot_size(geometry: dict) -> float:
    """The largest distance from the base origin of the nominal axes' centres and the tool
    point at home (m)."""
    c = np.vstack([_axes(geometry, "nominal")[0], geometry["tool"]["position_nominal"]])
    return float(np.linalg.norm(c, axis=1).max())


def _axis_traces(geometry: dict, length: float) -> list[dict]:
    names = [_esc(j["name"]) for j in geometry["joints"]]
    traces = []
    for which, colour, dash in (("nominal", "#7f7f7f", "dash"), ("calibrated", "#222222",
                                                                  "solid")):
        start, end = joint_lines(geometry, which, length)
        hover = [t for n in names for t in (f"joint {n}, {which} axis",) * 2 + ("",)]
        trace = {"type": "scatter3d", "mode": "lines", "name": f"joint axes, {which}",
                 **_xyz(_segments(start, end)), "hovertext": hover, "hoverinfo": "text",
                 "line": {"color": colour, "width": 5, "dash": dash}}
        if which == "calibrated":  # labelled at the axis's positive end
            trace.update(mode="lines+text", text=[t for n in names for t in ("", n, "")],
                         textposition="top center")
        traces.append(trace)
    return traces


def _frame_traces(summary: dict, length: float) -> list[dict]:
    """The stations' frames (origin and axes), or else the measurement frame's."""
    stations = summary.get("stations") or []
    if stations:
        frames = [(str(st["name"]) + (" (reference)" if st.get("reference") else ""),
                   np.asarray(st["pose"], float)) for st in stations]
        title = "stations"
    else:
        setup = (summary.get("data", {}).get("calibration") or {}).get("setup")
        what = {"eye-in-hand": " (the target)", "eye-to-hand": " (the camera)"}.get(setup, "")
        frames, title = [(f"measurement frame{what}", np.eye(4))], "measurement frame"
    origins = np.array([T[:3, 3] for _, T in frames])
    traces = []
    for a, colour in enumerate(_FRAME_COLOURS):
        tips = origins + length * np.array([T[:3, a] for _, T in frames])
        traces.append({"type": "scatter3d", "mode": "lines", "legendgroup": "frames",
                       "name": f"{title}: axes (x red, y green, z blue)", "showlegend": a == 0,
                       **_xyz(_segments(origins, tips)), "hoverinfo": "skip",
                       "line": {"color": colour, "width": 4}})
    traces.append({"type": "scatter3d", "mode": "markers+text", "name": title,
                   "legendgroup": "frames", "showlegend": False, **_xyz(origins),
                   "text": [_esc(n) for n, _ in frames], "hovertemplate": "%{text}<extra></extra>",
                   "marker": {"size": 3, "color": "#444444"}})
    return traces


def view_figure(summary: dict) -> dict | None:
    """The figure (plotly's ``data``, ``layout``, ``config``) and what the caption states
    (``scales`` per error set, ``axis_length``, ``step`` per block, ``unplaced``); None
    with nothing to show (no data block with ``xyz``)."""
    blocks = _blocks(summary)
    if not blocks:
        return None
    pts = np.vstack([b["xyz"] for b in blocks])
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    extent = float(np.ptp(pts, axis=0).max()) if len(pts) else 0.0
    geometry = summary.get("geometry") or {}
    axes = bool(geometry.get("joints")) and "base_calibrated" in geometry
    size = robot_size(geometry) if axes else 0.0
    extent = extent or size or 1.0
    length = AXIS_SHARE * (size or extent)
    top: dict[str, float] = {}
    for b in blocks:
        for (k, _, _), v in zip(b["sets"], b["vectors"]):
            e = np.linalg.norm(v, axis=1)
            top[k] = max(top.get(k, 0.0), float(np.max(e[np.isfinite(e)], initial=0.0)))
    scales = {k: plots.nice_number(ARROW_SHARE * extent / t, down=True)
              if t > 0 and math.isfinite(extent / t) else 1.0 for k, t in top.items()}
    data = [t for b in blocks for t in _point_traces(b, scales)]
    if axes:
        data += _axis_traces(geometry, length)
    data += _frame_traces(summary, length)
    layout = {"scene": {"aspectmode": "data", **{f"{a}axis": {"title": {"text": f"{a} (m)"}}
                                                 for a in "xyz"}},
              "margin": {"l": 0, "r": 0, "t": 10, "b": 0},
              "hoverlabel": {"align": "left"}}
    return {"data": data, "layout": layout, "config": {"displaylogo": False, "responsive": True},
            "scales": scales, "axis_length": length if axes else None,
            "step": {b["key"]: b["step"] for b in blocks},
            "unplaced": any(b["unplaced"] for b in blocks),
            "setup": blocks[0]["block"].get("setup")}


def _caption(fig: dict) -> str:
    names = {k: label for k, label, _ in _SETS}
    scale = ", ".join(f'{names[k]} arrows <span data-view3d="scale" data-set="{k}" '
                      f'data-value="{v!r}">×{v:g}</span>' for k, v in fig["scales"].items())
    tool = {"eye-in-hand": "the camera's", "eye-to-hand": "the target's"}.get(fig["setup"])
    what = (f"Each view's tool position ({tool}, from its image by PnP)" if tool else
            "Each measured point")
    text = ("Drag to rotate, scroll to zoom, hover for a reading's line and errors; click a "
            f"legend entry to hide it. Measurement frame, metres. {what} with its errors "
            f"as arrows, {scale}: each from the measured point to where the model puts "
            "it, magnified; the nominal is the model the fit started from.")
    if tool:
        text += (" A view's position from its one image carries that image's noise, so the "
                 "calibrated arrows are mostly PnP's error; the reprojection errors above "
                 "judge the fit.")
    if fig["axis_length"] is not None:
        text += (" The joint axes of the nominal (dashed) and the calibrated model, each "
                 f"{_esc(numbers.in_unit(fig['axis_length'], 'mm'))} long, centred on the "
                 "axis's point nearest the previous joint's (a prismatic joint's through the "
                 "previous joint's).")
    thinned = [f"{_esc(_TITLES.get(k, k))}: every {s}th reading" for k, s in fig["step"].items()
               if s > 1]
    if thinned:
        text += f" Drawn at most {VIEW_POINTS} points per set ({'; '.join(thinned)})."
    if fig["unplaced"]:
        text += " Readings of a station without a pose are drawn in that station's frame."
    return (f"{text} The page carries plotly.js (gl3d bundle, MIT) inline: it works "
            "offline.")


def view3d_section(summary: dict) -> str:
    """The "3D view" section's HTML (heading, caption, the figure's element, its data and
    the plotly.js bundle), or ``""`` when the summary has nothing to show."""
    fig = view_figure(summary)
    if fig is None:
        return ""
    plot = {k: fig[k] for k in ("data", "layout", "config")}
    return (f"<h2>3D view</h2><p class=muted>{_caption(fig)}</p>"
            f'<div id="{DIV_ID}" style="width:100%;height:640px"></div>'
            f'<script type="application/json" id="{DATA_ID}">{_json_for_script(plot)}</script>'
            f"<script>{plotly_bundle()}</script><script>{_SCRIPT}</script>")
