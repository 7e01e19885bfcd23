"""The HTML report shows the JSON summary's numbers, and only those; it is self-contained."""

from __future__ import annotations

import json
import re
from html.parser import HTMLParser

import pytest

from poecal.report import lookup
from poecal.report.html import UNIT_SCALE


class _Numbers(HTMLParser):
    """Collect ``(data-key, data-value, data-unit, text)`` of every tagged number."""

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


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    d = tmp_path_factory.mktemp("demo")
    from poecal.cli.main import main

    assert main(["demo", "-o", str(d), "-q", "--poses", "40", "--holdout-poses", "20"]) == 0
    return d


def _check_numbers(html_text: str, summary: dict) -> int:
    p = _Numbers()
    p.feed(html_text)
    assert p.items
    for it in p.items:
        v = lookup(summary, it["data-key"])
        if it["data-value"] == "null":
            assert v is None
            continue
        if isinstance(v, bool):
            assert it["data-value"] == str(v).lower()
            assert it["text"] == ("yes" if v else "no")
            continue
        assert float(it["data-value"]) == v, it  # the exact value of the JSON
        scale = UNIT_SCALE[it.get("data-unit", "")]
        check_shown(it["text"], v * scale)
    return len(p.items)


_SUPERSCRIPT = str.maketrans("⁻⁰¹²³⁴⁵⁶⁷⁸⁹", "-0123456789")


def check_shown(text: str, value: float) -> None:
    """``text`` (as the page shows it) is ``value`` rounded to the digits it shows."""
    m = re.match(r"\s*(< 1|-?[0-9]+(?:\.([0-9]+))?)(?:×10([⁻⁰¹²³⁴⁵⁶⁷⁸⁹]+))?", text)
    assert m, text
    if m.group(1) == "< 1":  # below the round-off floor, in nm / nrad
        assert 0 < abs(value) < 1, (text, value)
        return
    exp = int(m.group(3).translate(_SUPERSCRIPT)) if m.group(3) else 0
    places = len(m.group(2) or "")
    shown = float(m.group(1)) * 10.0**exp
    half_digit = 0.5 * 10.0 ** (exp - places)
    assert abs(shown - value) <= half_digit * (1 + 1e-9) + 1e-300, (text, value)


def test_demo_report_numbers_match_json(demo):
    s = json.loads((demo / "summary.json").read_text())
    html_text = (demo / "report.html").read_text()
    n = _check_numbers(html_text, s)
    assert n > 100
    keys = {it["data-key"] for it in _parse(html_text).items}
    for k in ("before.position_rms", "after.position_rms", "holdout.before.position_rms",
              "holdout.after.position_rms", "identifiability.rank",
              "identifiability.expected_rank", "identifiability.condition_number",
              "identifiability.observability.O1", "identifiability.observability.O5",
              "parameter_table.0.std_error", "parameter_table.0.change",
              "geometry.joints.0.axis_calibrated.2", "geometry.tool.position_change_m",
              "geometry.markers.2.change_m", "predicted_accuracy.holdout.position_std_rms",
              "iterations", "history.0.cost"):
        assert k in keys, k
    # every parameter row and every joint is in the page
    assert all(f"parameter_table.{i}.calibrated" in keys for i in range(len(s["parameter_table"])))
    assert all(f"geometry.joints.{i}.point_change_m" in keys
               for i in range(len(s["geometry"]["joints"])))


def _parse(text: str) -> _Numbers:
    p = _Numbers()
    p.feed(text)
    return p


def test_report_is_self_contained(demo):
    text = (demo / "report.html").read_text()
    p = _parse(text)
    scripts = [a for t, a in p.tags if t == "script"]  # the 3D view's data, plotly.js, call
    assert len(scripts) == 3 and not any("src" in a for a in scripts)
    imgs = [a for t, a in p.tags if t == "img"]
    assert len(imgs) >= 8  # 3 per data set x 2 sets, singular values, convergence
    assert all(a["src"].startswith("data:image/png;base64,") for a in imgs)
    assert not [v for _, a in p.tags for k, v in a.items()  # (plotly.js's code has URLs)
                if k in ("src", "href") and re.match(r"\s*https?:", v or "")]
    for section in ("Errors", "Identifiability", "Parameters", "Geometry", "Convergence",
                    "Outliers", "Inputs"):
        assert f"<h2>{section}</h2>" in text


def test_summary_contents(demo):
    s = json.loads((demo / "summary.json").read_text())
    for k in ("poses", "parameters", "identifiable", "iterations", "converged", "before",
              "after", "identifiability", "parameter_table", "history", "outliers", "inputs",
              "poecal_version", "created", "geometry", "holdout", "data"):
        assert k in s, k
    assert s["identifiability"]["singular_values"]
    row = s["parameter_table"][0]
    assert set(row) >= {"parameter", "unit", "nominal", "calibrated", "change", "std_error",
                        "identifiable"}
    assert row["calibrated"] == pytest.approx(row["nominal"] + row["change"])
    assert len(s["data"]["holdout"]["after"]["position"]) == s["holdout"]["poses"]


def test_calibrate_and_validate_reports(cli, demo, tmp_path):
    r = cli("calibrate", demo / "nominal.yaml", demo / "measurements.csv", "-o",
                tmp_path / "c.yaml", "--json", tmp_path / "c.json", "--report",
                tmp_path / "c.html", "--holdout", demo / "holdout.csv")
    assert r.code == 0, r.err
    s = json.loads((tmp_path / "c.json").read_text())
    _check_numbers((tmp_path / "c.html").read_text(), s)
    roles = {i["role"]: i for i in s["inputs"]}
    assert set(roles) == {"model", "data", "holdout"}
    import hashlib

    assert roles["data"]["sha256"] == hashlib.sha256(
        (demo / "measurements.csv").read_bytes()).hexdigest()
    r = cli("validate", tmp_path / "c.yaml", demo / "holdout.csv", "--json",
                tmp_path / "v.json", "--report", tmp_path / "v.html")
    assert r.code == 0, r.err
    v = json.loads((tmp_path / "v.json").read_text())
    _check_numbers((tmp_path / "v.html").read_text(), v)
    assert v["errors"]["position_rms"] == pytest.approx(s["holdout"]["after"]["position_rms"])
