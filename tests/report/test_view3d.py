"""The report's 3D view: the figure's data are the summary's points and error vectors, and
those are the simulator's measurements and the models' own predictions; the joint axes are
the models' screws; the page stays offline, safe against hostile names and a few MB.

The oracles: the simulated measurements (what was measured), ``marker_positions`` /
``forward_kinematics`` of each model (what it predicts), the screws ``(omega, v)`` of each
model's joints (the axis through ``omega x v`` along ``omega``), and the vendored bundle's
file as it lies in the source tree.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import re
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

import poecal
from poecal.report import calibration_summary, json_text, render_html
from poecal.report.view3d import ARROW_SHARE, view3d_section

BUNDLE_FILE = Path(poecal.report.__file__).parent / "vendor" / "plotly-gl3d.min.js"
HOSTILE = "</script><script>alert(1)</script><!--"


class _Page(HTMLParser):
    """Tags with their attributes, and the text of each ``<script>``."""

    def __init__(self):
        super().__init__()
        self.tags: list[tuple[str, dict]] = []
        self.scripts: list[tuple[dict, str]] = []
        self._script: dict | None = None

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))
        if tag == "script":
            self._script = {"attrs": dict(attrs), "text": ""}

    def handle_data(self, data):
        if self._script is not None:
            self._script["text"] += data

    def handle_endtag(self, tag):
        if tag == "script" and self._script is not None:
            self.scripts.append((self._script["attrs"], self._script["text"]))
            self._script = None


def parse(page: str) -> _Page:
    p = _Page()
    p.feed(page)
    return p


def figure(page: str) -> dict:
    """The figure the page hands to Plotly.newPlot, from its JSON script element."""
    data = [text for a, text in parse(page).scripts if a.get("type") == "application/json"]
    assert len(data) == 1
    return json.loads(data[0])


def trace(fig: dict, name: str, exact: bool = False) -> dict:
    found = [t for t in fig["data"] if t["name"] == name or not exact and
             t["name"].startswith(name)]
    assert len(found) == 1, (name, [t["name"] for t in fig["data"]])
    return found[0]


def points(t: dict) -> np.ndarray:
    """A trace's vertices ``(k, 3)``; a gap (null) as NaN."""
    return np.array([[np.nan if c is None else c for c in (x, y, z)]
                     for x, y, z in zip(t["x"], t["y"], t["z"])], dtype=float)


def segments(t: dict) -> tuple[np.ndarray, np.ndarray]:
    """The starts and ends ``(k, 3)`` of a polyline of segments (start, end, gap)."""
    v = points(t).reshape(-1, 3, 3)
    assert np.isnan(v[:, 2]).all()
    return v[:, 0], v[:, 1]


def stated_scale(page: str, key: str) -> float:
    """The arrow scale the caption states for the error set ``key`` (before, after...)."""
    m = re.findall(rf'<span data-view3d="scale" data-set="{key}" data-value="([^"]+)">'
                   rf"×([^<]+)</span>", page)
    assert len(m) == 1, f"no arrow scale of {key} in the caption"
    assert float(m[0][0]) == float(m[0][1])
    return float(m[0][0])


def _base(angle: float, t) -> np.ndarray:
    return poecal.se3.from_rotation_translation(poecal.so3.exp(np.array([0.0, 0.0, angle])),
                                                np.array(t, dtype=float))


def _calibrated(nominal, kind: str, seed: int, **kw):
    sim = poecal.simulate_calibration(nominal, 30, np.random.default_rng(seed), kind=kind,
                                      n_holdout=10, **kw)
    meas = dataclasses.replace(sim.measurements, source="measurements.csv")
    result = poecal.calibrate(nominal, meas, holdout=sim.holdout)
    summary = json.loads(json_text(calibration_summary(result)))  # as the file reads back
    return sim, meas, result, summary, render_html(summary)


@pytest.fixture(scope="module")
def tracker():
    """A PUMA 560, turned and moved in the tracker's frame, three reflectors."""
    nominal = poecal.robots.load("puma560").replace(base=_base(0.5, [1.2, 0.7, -0.3]))
    return _calibrated(nominal, "position", 23)


@pytest.fixture
def no_figures(monkeypatch):
    """The page without its PNG figures (matplotlib): what these tests look at is faster."""
    from poecal.report import plots

    helpers = ("length_unit", "angle_unit", "nice_number")  # numbers, not figures
    for name in plots.__all__:
        if callable(getattr(plots, name)) and name not in helpers:
            monkeypatch.setattr(plots, name, lambda *a, **k: "")


def _predicted(model, meas) -> np.ndarray:
    """Each row's marker as ``model`` predicts it, measurement frame ``(m, 3)``."""
    x = poecal.marker_positions(model, meas.q, frame="world")
    return x[np.arange(len(meas)), meas.marker]


def test_points_and_error_vectors_are_the_measurements_and_the_models(tracker):
    sim, meas, result, s, page = tracker
    block = s["data"]["calibration"]
    np.testing.assert_array_equal(block["xyz"], sim.measurements.positions)
    for key, model in (("before", result.start), ("after", result.model)):
        e = np.array(block[key]["xyz_error"])
        np.testing.assert_allclose(e, _predicted(model, meas) - meas.positions,
                                   rtol=0, atol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(e, axis=1), block[key]["position"],
                                   rtol=1e-9, atol=1e-15)  # the error sizes' vectors
    held = s["data"]["holdout"]
    np.testing.assert_array_equal(held["xyz"], sim.holdout.positions)
    np.testing.assert_allclose(np.array(held["after"]["xyz_error"]),
                               _predicted(result.model, sim.holdout) - sim.holdout.positions,
                               rtol=0, atol=1e-12)
    # the figure draws them: the points, and every arrow scale x the error from the point
    fig = figure(page)
    for key, title in (("calibration", "calibration set"), ("holdout", "held-out set")):
        xyz = np.array(s["data"][key]["xyz"])
        np.testing.assert_allclose(points(trace(fig, f"{title}: measured points")), xyz,
                                   rtol=0, atol=1e-7)  # drawn to 0.1 µm
        for k, label in (("before", "nominal"), ("after", "calibrated")):
            scale = stated_scale(page, k)
            t = trace(fig, f"{title}: {label} errors")
            assert t["name"].endswith(f"×{scale:g}")  # the legend states the scale
            start, end = segments(t)
            np.testing.assert_allclose(start, xyz, rtol=0, atol=1e-7)
            np.testing.assert_allclose(end - start,
                                       scale * np.array(s["data"][key][k]["xyz_error"]),
                                       rtol=0, atol=2e-7)


def test_each_models_scale_makes_its_largest_arrow_a_share_of_the_workspace(tracker):
    _, _, _, s, page = tracker
    xyz = np.vstack([s["data"][k]["xyz"] for k in ("calibration", "holdout")])
    extent = np.ptp(xyz, axis=0).max()
    for key in ("before", "after"):
        scale = stated_scale(page, key)
        top = max(np.linalg.norm(s["data"][k][key]["xyz_error"], axis=1).max()
                  for k in ("calibration", "holdout"))
        # rounded down to 1, 2 or 5 x 10^k: at most the share, more than 1/2.5 of it
        assert ARROW_SHARE * extent / 2.5 < scale * top <= ARROW_SHARE * extent
        assert re.fullmatch(r"[125]0*", f"{scale:g}") or \
            re.fullmatch(r"0\.0*[125]", f"{scale:g}")
    # the calibrated residuals are far smaller: magnified far more, both stated
    assert stated_scale(page, "after") >= 100 * stated_scale(page, "before")


def _axis_check(fig: dict, which: str, model: poecal.RobotModel) -> float:
    """Each drawn axis of ``model`` is the line through ``omega x v`` along ``omega``
    (prismatic: along ``v``), in the measurement frame by the model's base; the length."""
    start, end = segments(trace(fig, f"joint axes, {which}"))
    R, t = model.base[:3, :3], model.base[:3, 3]
    lengths = np.linalg.norm(end - start, axis=1)
    for i, joint in enumerate(model.joints):
        w, v = joint.screw[:3], joint.screw[3:]
        direction = R @ (v if joint.type == "prismatic" else w)
        d = (end[i] - start[i]) / lengths[i]
        np.testing.assert_allclose(d, direction, rtol=0, atol=1e-6)  # positive end last
        if joint.type != "prismatic":
            through = R @ np.cross(w, v) + t
            assert np.linalg.norm(np.cross(start[i] - through, d)) < 1e-6
    np.testing.assert_allclose(lengths, lengths[0], rtol=1e-6)
    return float(lengths[0])


def test_joint_axes_are_the_models_screws(tracker):
    _, _, result, _, page = tracker
    fig = figure(page)
    length = _axis_check(fig, "nominal", result.start)  # where the fit started
    assert _axis_check(fig, "calibrated", result.model) == pytest.approx(length, rel=1e-6)
    m = re.search(r"each ([0-9.]+) mm long", page)
    assert m and float(m.group(1)) == pytest.approx(length * 1e3, rel=5e-3)
    labels = [x for x in trace(fig, "joint axes, calibrated")["text"] if x]
    assert labels == [j.name for j in result.model.joints]


def test_a_prismatic_joints_axis_is_along_its_screw():
    nominal = poecal.robots.load("scara").replace(base=_base(-0.3, [0.8, -0.4, 0.1]))
    _, _, result, _, page = _calibrated(nominal, "position", 5)
    assert any(j.type == "prismatic" for j in result.model.joints)
    fig = figure(page)
    _axis_check(fig, "nominal", result.start)
    _axis_check(fig, "calibrated", result.model)


def test_hover_text_has_the_line_marker_and_errors_in_mm(tracker):
    _, meas, _, s, page = tracker
    block = s["data"]["calibration"]
    text = trace(figure(page), "calibration set: measured points")["text"]
    assert len(text) == len(meas)
    for i, t in enumerate(text):
        assert t.startswith(f"line {meas.rows[i]}<br>") and block["rows"][i] == meas.rows[i]
        assert f"marker {block['marker'][i]}<br>" in t
        for label, key in (("nominal", "before"), ("calibrated", "after")):
            m = re.search(label + r" error ([0-9.]+) mm", t)
            assert m, t
            assert float(m.group(1)) == pytest.approx(block[key]["position"][i] * 1e3,
                                                      rel=5e-3, abs=5e-7)


def test_no_url_is_loaded_and_the_bundle_is_inline_once(tracker):
    *_, page = tracker
    p = parse(page)
    linked = [v for _, a in p.tags for k, v in a.items()
              if k in ("src", "href") and re.match(r"\s*(https?:)?//", v or "")]
    assert linked == []
    assert not any(tag in ("link", "iframe", "object", "embed") for tag, _ in p.tags)
    assert not any("src" in a for a, _ in p.scripts)
    bundle = BUNDLE_FILE.read_text(encoding="utf-8")
    assert "</script" not in bundle.lower() and "<!--" not in bundle  # safe inside <script>
    assert page.count(bundle) == 1
    assert page.count("plotly.js (gl3d - minified) v4.1.1") == 1
    assert [a.get("type") for a, _ in p.scripts] == ["application/json", None, None]
    assert sum(t == "div" and a.get("id") == "poecal-view3d" for t, a in p.tags) == 1
    config = figure(page)["config"]
    assert config == {"displaylogo": False, "responsive": True}
    assert figure(page)["layout"]["scene"]["aspectmode"] == "data"


def test_a_hostile_marker_name_cannot_close_the_script(tracker, no_figures):
    *_, s, _ = tracker
    s = copy.deepcopy(s)
    s["data"]["calibration"]["marker"][0] = HOSTILE
    s["geometry"]["joints"][0]["name"] = HOSTILE
    s["model_name"] = HOSTILE
    page = render_html(s)
    p = parse(page)
    assert len(p.scripts) == 3  # its data, the bundle, the call: no script of the name
    data = p.scripts[0][1]
    assert "</" not in data and "<!--" not in data and "<" not in data
    assert "alert" not in p.scripts[1][1] and "alert" not in p.scripts[2][1]
    assert p.scripts[2][1].startswith("(function(){") and "Plotly.newPlot" in p.scripts[2][1]
    fig = figure(page)  # the JSON still reads back: the name is there, as text
    escaped = "&lt;/script&gt;&lt;script&gt;alert(1)&lt;/script&gt;&lt;!--"
    assert escaped in trace(fig, "calibration set: measured points")["text"][0]
    assert escaped in trace(fig, "joint axes, calibrated")["text"]


def test_without_3d_content_no_section_and_no_bundle(tracker, no_figures):
    *_, s, _ = tracker
    s = copy.deepcopy(s)
    for block in s["data"].values():
        block.pop("xyz")
        for k in ("before", "after"):
            block[k].pop("xyz_error")
    assert view3d_section(s) == ""
    page = render_html(s)
    assert "<script" not in page and "Plotly" not in page and "3D view" not in page
    # an older summary with points but without the base poses: points, no axes
    s = copy.deepcopy(tracker[3])
    for k in ("base_start", "base_calibrated"):
        s["geometry"].pop(k)
    names = [t["name"] for t in figure(render_html(s))["data"]]
    assert not any(n.startswith("joint axes") for n in names) and names


def test_pose_data_draw_the_measured_tool_origins():
    nominal = poecal.robots.load("ur5").replace(base=_base(1.0, [0.3, -0.5, 0.2]))
    sim, meas, result, s, page = _calibrated(nominal, "pose", 7)
    block = s["data"]["calibration"]
    np.testing.assert_array_equal(block["xyz"], sim.measurements.poses[:, :3, 3])
    T = poecal.forward_kinematics(result.model, meas.q, frame="world")
    np.testing.assert_allclose(block["after"]["xyz_error"],
                               T[:, :3, 3] - meas.poses[:, :3, 3], rtol=0, atol=1e-12)
    text = trace(figure(page), "calibration set: measured points")["text"]
    assert all(t.startswith(f"line {r}<br>tool pose<br>") for r, t in zip(meas.rows, text))


def test_stations_move_their_readings_into_the_measurement_frame():
    nominal = poecal.robots.load("puma560")
    sim, meas, result, s, page = _calibrated(nominal, "position", 11, stations=3)
    assert len(s["stations"]) == 3
    fig = figure(page)
    drawn = points(trace(fig, "calibration set: measured points"))
    names = [result.model.station_pose(n) for n in meas.station_names]
    poses = np.array(names)[meas.station]
    expected = np.einsum("nij,nj->ni", poses[:, :3, :3], meas.positions) + poses[:, :3, 3]
    np.testing.assert_allclose(drawn, expected, rtol=0, atol=2e-7)
    # the errors too turn with their station; arrows still scale x error from the point
    start, end = segments(trace(fig, "calibration set: calibrated errors"))
    e = np.einsum("nij,nj->ni", poses[:, :3, :3],
                  np.array(s["data"]["calibration"]["after"]["xyz_error"]))
    np.testing.assert_allclose(end - start, stated_scale(page, "after") * e, rtol=0,
                               atol=2e-7)
    origins = points(trace(fig, "stations", exact=True))
    station_origins = np.array([st["pose"] for st in s["stations"]])[:, :3, 3]
    np.testing.assert_allclose(origins, station_origins, rtol=0, atol=1e-7)


def test_image_points_draw_each_views_camera():
    from poecal.geometry.target import checkerboard
    from poecal.kinematics.camera import Camera

    camera = Camera(1000.0, 1000.0, 640.0, 512.0, "plumb_bob", (-0.1, 0.05, 0.0, 0.0, 0.0),
                    1280, 1024)
    sim = poecal.simulate_camera_calibration(poecal.robots.load("ur10"), camera,
                                             checkerboard(5, 4, 0.04), 12,
                                             np.random.default_rng(3), noise_px=0.3)
    result = poecal.calibrate(sim.nominal, sim.measurements, sigmas=poecal.Sigmas(pixel=0.3))
    s = json.loads(json_text(calibration_summary(result)))
    block = s["data"]["calibration"]
    views = list(dict.fromkeys(sim.measurements.view))  # first appearance
    first = [int(np.flatnonzero(sim.measurements.view == v)[0]) for v in views]
    assert [v["name"] for v in block["views"]] == [str(v) for v in views]
    q = sim.measurements.q[first]
    true = poecal.forward_kinematics(sim.true, q, frame="world")[:, :3, 3]
    xyz = np.array(block["xyz"])
    assert xyz.shape == (len(views), 3)
    assert np.abs(xyz - true).max() < 5e-3  # PnP of one image: the true camera to mm
    for key, model in (("before", result.start), ("after", result.model)):
        predicted = poecal.forward_kinematics(model, q, frame="world")[:, :3, 3]
        np.testing.assert_allclose(block[key]["xyz_error"], predicted - xyz, rtol=0,
                                   atol=1e-12)
    page = render_html(s)
    text = trace(figure(page), "calibration set: measured points")["text"]
    assert text[0].startswith(f"{views[0]}<br>first line {block['views'][0]['row']}")
    assert "nominal RMS" in text[0] and " px" in text[0] and "calibrated error" in text[0]
    assert "the camera's, from its image by PnP" in page


def test_the_demo_report_stays_a_few_mb(cli, tmp_path):
    """The tracker demo's report: 375 KB before the 3D view, 2.2 MB with it (the bundle
    is 1.75 MB of that)."""
    r = cli("demo", "-o", tmp_path / "demo", "-q")
    assert r.code == 0, r.err
    size = (tmp_path / "demo" / "report.html").stat().st_size
    assert BUNDLE_FILE.stat().st_size < size < 3_000_000


def test_a_large_data_set_carries_every_kth_reading_and_the_view_names_their_lines(
        tracker, monkeypatch):
    from poecal.calibration.fit import spatial

    sim, meas, result, _, _ = tracker
    monkeypatch.setattr(spatial, "VIEW_POINTS", 20)  # 90 readings: every 5th, 18 points
    s = json.loads(json_text(calibration_summary(result)))
    block = s["data"]["calibration"]
    assert block["xyz_step"] == 5 and len(block["rows"]) == len(meas) == 90
    np.testing.assert_array_equal(block["xyz"], meas.positions[::5])
    np.testing.assert_allclose(np.array(block["after"]["xyz_error"]),
                               (_predicted(result.model, meas) - meas.positions)[::5],
                               rtol=0, atol=1e-12)
    assert len(block["after"]["position"]) == 90  # the error sizes keep every reading
    page = render_html(s)
    pts = trace(figure(page), "calibration set: measured points")
    assert [t.split("<br>")[0] for t in pts["text"]] == [f"line {r}" for r in block["rows"][::5]]
    assert [t.split("<br>")[1] for t in pts["text"]] == [
        f"marker {meas_marker}" for meas_marker in block["marker"][::5]]
    assert "calibration set: every 5th reading" in page
