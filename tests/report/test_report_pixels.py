"""Image points in the summary, the report and the terminal: reprojection errors in px.

A small simulated eye-in-hand calibration (a UR10, 12 views of a 5 x 4 checkerboard) is
fitted; the summary's per-row residual vectors, per-view statistics and outlier views are
checked against a projection written here (the body-form FK of eq 11 and OpenCV's
pinhole model with plumb_bob distortion, as its documentation states it; cv2 itself where
installed), the page's numbers against the summary, and the terminal table's units.
"""

from __future__ import annotations

import base64
import json
import re
from html.parser import HTMLParser

import numpy as np
import pytest

import poecal
from poecal.geometry.target import checkerboard
from poecal.kinematics.camera import Camera
from poecal.report import calibration_summary, lookup, render_html, validation_summary
from poecal.report.html import UNIT_SCALE

CAMERA = Camera(1000.0, 1000.0, 640.0, 512.0, "plumb_bob", (-0.1, 0.05, 0.001, -0.0005, 0.0),
                1280, 1024)
TARGET = checkerboard(5, 4, 0.04)
VIEWS = 12
SIGMA_PX = 0.3


# -- the oracle: a projection written from OpenCV's documentation ------------------------
def pinhole(cam: Camera, p: np.ndarray) -> np.ndarray:
    """``cv::projectPoints``' pinhole model with k1 k2 p1 p2 k3: the pixels ``(m, 2)`` of the
    points ``p`` ``(m, 3)`` in the camera frame."""
    a, b = p[:, 0] / p[:, 2], p[:, 1] / p[:, 2]
    k1, k2, p1, p2, k3 = cam.distortion
    r2 = a * a + b * b
    radial = 1 + k1 * r2 + k2 * r2**2 + k3 * r2**3
    xd = a * radial + 2 * p1 * a * b + p2 * (r2 + 2 * a * a)
    yd = b * radial + p1 * (r2 + 2 * b * b) + 2 * p2 * a * b
    return np.stack([cam.fx * xd + cam.cx, cam.fy * yd + cam.cy], axis=1)


def project(model: poecal.RobotModel, meas: poecal.Measurements) -> np.ndarray:
    """The pixels ``(m, 2)`` ``model`` predicts for ``meas`` (eye-in-hand): the camera pose
    in the target frame is ``base @ f(q)`` (body form, eq 11), the point in the camera
    ``R^T (x - t)``."""
    T = model.base @ poecal.forward_kinematics_body(model, meas.q)
    p = np.einsum("nji,nj->ni", T[:, :3, :3], meas.target_points - T[:, :3, 3])
    return pinhole(model.camera, p)


def per_view(view: np.ndarray, err: np.ndarray) -> dict[str, tuple[int, float, float]]:
    """``{view: (points, RMS, max)}`` of the per-row errors ``err``, one view at a time."""
    out = {}
    for name in dict.fromkeys(view):  # in order of first appearance
        e = err[view == name]
        out[str(name)] = (e.size, float(np.sqrt(np.mean(e**2))), float(e.max()))
    return out


# -- the page's numbers ----------------------------------------------------------------
class _Numbers(HTMLParser):
    """``(data-key, data-value, data-unit, text)`` of every tagged number, and the tags."""

    def __init__(self):
        super().__init__()
        self.items: list[dict] = []
        self.tags: list[tuple[str, dict]] = []
        self._open: dict | None = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.tags.append((tag, a))
        if "data-key" in a:
            self._open = {**a, "text": ""}

    def handle_data(self, data):
        if self._open is not None:
            self._open["text"] += data

    def handle_endtag(self, tag):
        if tag == "span" and self._open is not None:
            self.items.append(self._open)
            self._open = None


_SUPERSCRIPT = str.maketrans("⁻⁰¹²³⁴⁵⁶⁷⁸⁹", "-0123456789")


def shown_close(text: str, value: float) -> bool:
    """``text`` (as the page shows it, unit stripped) is ``value`` to the digits it shows."""
    m = re.match(r"\s*(-?[0-9]+(?:\.([0-9]+))?)(?:×10([⁻⁰¹²³⁴⁵⁶⁷⁸⁹]+))?", text)
    assert m, text
    exp = int(m.group(3).translate(_SUPERSCRIPT)) if m.group(3) else 0
    half = 0.5 * 10.0 ** (exp - len(m.group(2) or ""))
    return abs(float(m.group(1)) * 10.0**exp - value) <= half * (1 + 1e-9)


def page_numbers(html_text: str, summary: dict) -> dict[str, dict]:
    """Every tagged number of the page, checked against the summary; by key."""
    p = _Numbers()
    p.feed(html_text)
    for it in p.items:
        v = lookup(summary, it["data-key"])
        if it["data-value"] == "null":
            assert v is None, it
        elif isinstance(v, bool):
            assert it["text"] == ("yes" if v else "no"), it
        else:
            assert float(it["data-value"]) == v, it  # the exact value of the JSON
            assert shown_close(it["text"], v * UNIT_SCALE[it.get("data-unit", "")]), it
    return {it["data-key"]: it for it in p.items}


def images(html_text: str) -> dict[str, bytes]:
    return {alt: base64.b64decode(b) for alt, b in
            re.findall(r'alt="([^"]*)" src="data:image/png;base64,([^"]*)"', html_text)}


# -- the fit ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def sim():
    nominal = poecal.robots.load("ur10")
    return poecal.simulate_camera_calibration(nominal, CAMERA, TARGET, VIEWS,
                                              np.random.default_rng(1), noise_px=SIGMA_PX,
                                              n_holdout=4)


@pytest.fixture(scope="module")
def fit(sim):
    result = poecal.calibrate(sim.nominal, sim.measurements,
                              sigmas=poecal.Sigmas(pixel=SIGMA_PX))
    summary = json.loads(poecal.report.json_text(calibration_summary(result)))
    return result, summary, render_html(summary)


def test_the_summary_rows_are_an_independent_projection(sim, fit):
    result, s, _ = fit
    meas = sim.measurements
    block = s["data"]["calibration"]
    assert s["kind"] == block["kind"] == "pixel" and block["quantity"] == "pixel"
    assert block["setup"] == "eye-in-hand"
    np.testing.assert_array_equal(np.array(block["uv"]), meas.pixels)
    assert block["view"] == [str(v) for v in meas.view]
    assert block["point_ids"] == [str(i) for i in meas.point_ids]
    for key, model in (("after", result.model), ("before", result.start)):
        d = project(model, meas) - meas.pixels
        np.testing.assert_allclose(np.array(block[key]["uv_error"]), d, rtol=0, atol=1e-6)
        # the error sizes every kind has are the lengths of these vectors, in px
        np.testing.assert_allclose(block[key]["position"], np.hypot(d[:, 0], d[:, 1]),
                                   rtol=1e-9, atol=1e-9)
        rms = float(np.sqrt(np.mean(np.sum(d**2, axis=1))))
        assert s[key]["quantity"] == "pixel"
        assert s[key]["position_rms"] == pytest.approx(rms, rel=1e-9)
    # the calibrated model sees the points to the simulated noise (0.3 px per axis)
    assert 0.5 * SIGMA_PX * np.sqrt(2) < s["after"]["position_rms"] < 2 * SIGMA_PX * np.sqrt(2)
    assert s["before"]["position_rms"] > 10 * s["after"]["position_rms"]


def test_the_oracle_is_opencvs_projection():
    cv2 = pytest.importorskip("cv2")
    rng = np.random.default_rng(3)
    p = np.column_stack([rng.uniform(-0.2, 0.2, (50, 2)), rng.uniform(0.4, 0.8, 50)])
    uv, _ = cv2.projectPoints(p, np.zeros(3), np.zeros(3), np.asarray(CAMERA.matrix),
                              np.asarray(CAMERA.distortion))
    np.testing.assert_allclose(pinhole(CAMERA, p), uv[:, 0], rtol=0, atol=1e-9)


def test_one_row_per_view_with_its_statistics(sim, fit):
    result, s, _ = fit
    meas = sim.measurements
    block = s["data"]["calibration"]
    views = block["views"]
    assert [v["name"] for v in views] == [f"view {k + 1}" for k in range(VIEWS)]
    for key, model in (("after", result.model), ("before", result.start)):
        d = project(model, meas) - meas.pixels
        own = per_view(meas.view, np.hypot(d[:, 0], d[:, 1]))
        for v in views:
            n, rms, top = own[v["name"]]
            assert v["points"] == v[key]["n"] == n
            assert v[key]["position_rms"] == pytest.approx(rms, rel=1e-9)
            assert v[key]["position_max"] == pytest.approx(top, rel=1e-9)
            assert v[key]["quantity"] == "pixel"
    first = {str(name): int(meas.rows[np.flatnonzero(meas.view == name)[0]])
             for name in dict.fromkeys(meas.view)}
    assert [v["row"] for v in views] == [first[v["name"]] for v in views]
    rms = np.array([v["after"]["position_rms"] for v in views])
    assert block["view_median_rms"] == pytest.approx(np.median(rms), rel=1e-12)
    assert block["view_outlier_factor"] == 3.0
    assert not any(v["outlier"] for v in views)  # noise alone: no view stands out


def test_the_camera_is_in_the_summary(fit):
    _, s, _ = fit
    cam = s["camera"]
    assert (cam["fx"], cam["fy"], cam["cx"], cam["cy"]) == (1000.0, 1000.0, 640.0, 512.0)
    assert cam["distortion_model"] == "plumb_bob"
    assert cam["distortion"] == [-0.1, 0.05, 0.001, -0.0005, 0.0]
    assert cam["distortion_labels"] == ["k1", "k2", "p1", "p2", "k3"]
    assert (cam["width"], cam["height"]) == (1280, 1024)
    assert cam["refined"] is False and cam["nominal"] is None


def test_the_report_shows_pixels(sim, fit):
    result, s, text = fit
    nums = page_numbers(text, s)
    # the headline and the error table in px, at the values of the independent projection
    for key, model in (("after", result.model), ("before", result.start)):
        d = project(model, sim.measurements) - sim.measurements.pixels
        rms = float(np.sqrt(np.mean(np.sum(d**2, axis=1))))
        for stat in ("position_rms", "position_max", "position_mean"):
            it = nums[f"{key}.{stat}"]
            assert it["data-unit"] == "px" and it["text"].endswith(" px"), it
        assert shown_close(nums[f"{key}.position_rms"]["text"], rms)
    assert re.search(r"calibration-set reprojection error: <span[^>]*>[0-9.]+ px</span> RMS",
                     text)
    assert "<h2>Reprojection errors</h2>" in text
    # one table row per view, each RMS in px
    rows = [k for k in nums if re.fullmatch(r"data\.calibration\.views\.\d+\.after\.position_rms",
                                            k)]
    assert len(rows) == VIEWS
    assert all(nums[k]["data-unit"] == "px" for k in rows)
    assert len(re.findall(r"<tr(?: class=bad)?><td class=l>view \d+</td>", text)) == VIEWS
    for key in ("camera.fx", "camera.cy", "camera.distortion.0", "camera.width",
                "data.calibration.view_median_rms", "data.calibration.view_outlier_factor"):
        assert key in nums, key
    figures = images(text)
    assert figures["calibration set reprojection vectors"].startswith(b"\x89PNG")
    assert figures["calibration set reprojection error per view"].startswith(b"\x89PNG")
    # no error of these data is shown as a length
    errors = re.compile(r"(.*\.)?position_(rms|max|mean)|data\..*\.position\.\d+")
    assert [k for k in nums if errors.fullmatch(k)]
    assert not [k for k, it in nums.items() if errors.fullmatch(k) and it["data-unit"] != "px"]


def _with_bad_view(meas: poecal.Measurements) -> tuple[poecal.Measurements, int]:
    """``meas`` with 3 px more noise on every corner of view 5 (a blurred image) and one
    corner of view 9 moved by 5 px (detected wrong)."""
    uv = np.array(meas.pixels)
    blurred = meas.view == "view 5"
    uv[blurred] += np.random.default_rng(5).normal(scale=3.0, size=(int(blurred.sum()), 2))
    corner = int(np.flatnonzero(meas.view == "view 9")[7])
    uv[corner] += [5.0, 0.0]
    return poecal.Measurements.from_image_points(
        meas.q, uv, meas.target_points, meas.point_ids, meas.view, setup=meas.setup,
        sigma_pixel=meas.sigma_pixel), corner


def test_an_outlier_view_and_an_outlier_corner(sim):
    meas, corner = _with_bad_view(sim.measurements)
    result = poecal.calibrate(sim.nominal, meas, sigmas=poecal.Sigmas(pixel=SIGMA_PX))
    s = json.loads(poecal.report.json_text(calibration_summary(result)))
    block = s["data"]["calibration"]
    d = project(result.model, meas) - meas.pixels
    rms = {k: v[1] for k, v in per_view(meas.view, np.hypot(d[:, 0], d[:, 1])).items()}
    median = float(np.median(list(rms.values())))
    flagged = [v["name"] for v in block["views"] if v["outlier"]]
    assert flagged == [k for k, r in rms.items() if r > 3.0 * median] == ["view 5"]
    assert corner in [o["index"] for o in s["outliers"]]
    text = render_html(s)
    page_numbers(text, s)
    assert re.search(r"<tr class=bad><td class=l>view 5</td>", text)
    assert re.search(r"Outlier views \(RMS calibrated beyond .*?\): [^<]*view 5", text)
    i = [o["index"] for o in s["outliers"]].index(corner)
    row = re.search(rf'<tr><td><span data-key="outliers\.{i}\.row"[^<]*</span></td>'
                    r"<td class=l>([^<]*)</td><td class=l>([^<]*)</td>", text)
    assert row and row.groups() == ("view 9", str(meas.point_ids[corner]))


def test_a_validation_of_held_out_images(sim, fit):
    result, _, _ = fit
    s = json.loads(poecal.report.json_text(validation_summary(result.model, sim.holdout)))
    block = s["data"]["calibration"]
    d = project(result.model, sim.holdout) - sim.holdout.pixels
    np.testing.assert_allclose(np.array(block["errors"]["uv_error"]), d, rtol=0, atol=1e-6)
    assert s["errors"]["quantity"] == "pixel"
    assert len(block["views"]) == len(set(sim.holdout.view)) == 4
    assert all("errors" in v and "after" not in v for v in block["views"])
    text = render_html(s)
    nums = page_numbers(text, s)
    assert nums["errors.position_rms"]["data-unit"] == "px"
    assert shown_close(nums["errors.position_rms"]["text"],
                       float(np.sqrt(np.mean(np.sum(d**2, axis=1)))))
    assert "<h2>Reprojection errors</h2>" in text and "data reprojection vectors" in images(text)


def test_refined_intrinsics_show_given_and_calibrated(sim):
    given = CAMERA.with_intrinsics(CAMERA.intrinsics * [1.01, 1.01, 1, 1, 1, 1, 1, 1, 1])
    nominal = sim.nominal.replace(camera=given)
    result = poecal.calibrate(nominal, sim.measurements, settings=poecal.FitSettings(
        sigmas=poecal.Sigmas(pixel=SIGMA_PX), intrinsics=True))
    s = json.loads(poecal.report.json_text(calibration_summary(result)))
    cam = s["camera"]
    assert cam["refined"] is True
    assert cam["nominal"]["fx"] == pytest.approx(1010.0)
    assert cam["fx"] == result.model.camera.fx != cam["nominal"]["fx"]
    assert abs(cam["fx"] - 1000.0) < abs(cam["nominal"]["fx"] - 1000.0)
    text = render_html(s)
    nums = page_numbers(text, s)
    assert {"camera.nominal.fx", "camera.fx", "camera.nominal.distortion.4"} <= set(nums)
    assert "<th>given</th><th>calibrated</th>" in text


def test_the_terminal_table_says_px(cli, sim, tmp_path):
    poecal.dump_measurements(sim.measurements, sim.nominal, tmp_path / "pixels.csv")
    poecal.dump_camera(CAMERA, tmp_path / "cam.yaml")
    (tmp_path / "target.yaml").write_text("checkerboard: {cols: 5, rows: 4, square: 0.04}\n")
    r = cli("calibrate", "builtin:ur10", tmp_path / "pixels.csv", "--camera",
            tmp_path / "cam.yaml", "--target", tmp_path / "target.yaml", "-o",
            tmp_path / "cal.yaml", "--json", tmp_path / "s.json", "--sigma-pixel", SIGMA_PX)
    assert r.code == 0, r.err
    s = json.loads((tmp_path / "s.json").read_text())
    table = r.out.splitlines()
    assert table[0].split() == ["n", "reprojection", "RMS", "reprojection", "max"]
    for line, key in zip(table[1:3], ("before", "after")):
        cells = line.split()
        assert cells[-1] == "px" and cells[-3] == "px" and "mm" not in line, line
        assert int(cells[-5]) == s[key]["n"]
        assert shown_close(cells[-4], s[key]["position_rms"]), (line, s[key])
        assert shown_close(cells[-2], s[key]["position_max"]), (line, s[key])
    assert table[2].startswith("calibrated")


def test_stats_table_units():
    from poecal.cli.text import stats_table

    px = poecal.ErrorStats(12, 0.4381, 1.3212, 0.4, quantity="pixel")
    m = poecal.ErrorStats(12, 0.4381e-3, 1.3212e-3, 0.4e-3)
    assert stats_table([("a", px)]).splitlines() == [
        "    n  reprojection RMS  reprojection max",
        "a  12          0.438 px           1.32 px"]
    assert stats_table([("a", m)]).splitlines()[1].split()[2:] == ["0.438", "mm", "1.32", "mm"]


def test_held_out_images_in_a_calibration(sim):
    result = poecal.calibrate(sim.nominal, sim.measurements, holdout=sim.holdout,
                              sigmas=poecal.Sigmas(pixel=SIGMA_PX))
    s = json.loads(poecal.report.json_text(calibration_summary(result)))
    block = s["data"]["holdout"]
    for key, model in (("after", result.model), ("before", result.start)):
        d = project(model, sim.holdout) - sim.holdout.pixels
        np.testing.assert_allclose(np.array(block[key]["uv_error"]), d, rtol=0, atol=1e-6)
        assert s["holdout"][key]["position_rms"] == pytest.approx(
            float(np.sqrt(np.mean(np.sum(d**2, axis=1)))), rel=1e-9)
    text = render_html(s)
    nums = page_numbers(text, s)
    assert nums["holdout.after.position_rms"]["data-unit"] == "px"
    assert re.search(r"held-out reprojection error: <span[^>]*>[0-9.]+ px</span> RMS", text)
    assert len([k for k in nums if re.fullmatch(r"data\.holdout\.views\.\d+\.after\."
                                                r"position_rms", k)]) == 4
    assert "held-out set reprojection vectors" in images(text)
