"""A hostile summary (names with markup, extreme and degenerate numbers, one reading)
still gives a readable, self-contained, safe report page."""

from __future__ import annotations

import copy
import json
import re
from html.parser import HTMLParser

import pytest

from poecal.report import render_html

RAW_FLOAT = re.compile(r"\d\.\d{6,}|e-1[0-9]|(?<![0-9a-f])\d(?:\.\d+)?e[-+]?\d+(?![0-9a-f])")
NEGATIVE_ZERO = re.compile(r"(?<![\w.])-0(?:\.0*)?(?![\d.])")
EVIL = '<script>alert("x")</script>&"\''


class _Page(HTMLParser):
    def __init__(self):
        super().__init__()
        self.tags: list[str] = []
        self.text: list[str] = []
        self._skip = 0

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        self._skip += tag in ("style", "script")  # the 3D view's data and plotly.js: no text
        if tag in ("p", "td", "th", "tr", "li", "h1", "h2", "title"):
            self.text.append("\n")

    def handle_endtag(self, tag):
        self._skip -= tag in ("style", "script")

    def handle_data(self, data):
        if not self._skip:
            self.text.append(data)


def _parse(page: str) -> tuple[list[str], str]:
    p = _Page()
    p.feed(page)
    return p.tags, "".join(p.text)


@pytest.fixture(scope="module")
def summary(tmp_path_factory):
    d = tmp_path_factory.mktemp("hostile_report")
    from poecal.cli.main import main

    assert main(["demo", "-o", str(d), "-q", "--poses", "20", "--holdout-poses", "10"]) == 0
    return json.loads((d / "summary.json").read_text())


@pytest.fixture
def no_figures(monkeypatch):
    """The numbers and text only: the figures are drawn in the last test."""
    from poecal.report import plots

    for name in plots.__all__:
        # the unit and scale helpers are numbers, not figures
        if callable(getattr(plots, name)) and name not in ("length_unit", "nice_number"):
            monkeypatch.setattr(plots, name, lambda *a, **k: "")


def test_markup_in_names_is_shown_not_run(summary, no_figures):
    s = copy.deepcopy(summary)
    s["model_name"] = EVIL
    s["geometry"]["joints"][0]["name"] = EVIL
    s["geometry"]["markers"][0]["name"] = EVIL
    s["parameter_table"][0]["parameter"] = EVIL + " (rad)"
    s["inputs"][0]["path"] = EVIL
    s["message"] = EVIL
    s["options"]["loss"] = EVIL
    tags, text = _parse(render_html(s))
    assert tags.count("script") == 3  # the 3D view's three, none made of a name
    assert text.count('<script>alert("x")</script>') >= 6  # shown as text, literally


def test_extreme_numbers_read_as_numbers(summary, no_figures):
    s = copy.deepcopy(summary)
    s["after"]["position_rms"] = 1e308            # a runaway value
    s["after"]["position_max"] = 5e-324            # the smallest float
    s["after"]["position_mean"] = -0.0
    s["identifiability"]["condition_number"] = 1.7976931348623157e308
    s["identifiability"]["observability"]["O4"] = 5e-324
    s["variance_factor"] = 123456789.123
    s["history"][0]["cost"] = 1e300
    s["parameter_table"][1]["change"] = -1e-300
    s["geometry"]["joints"][0]["axis_calibrated"] = [-1e-20, -0.0, 1.0]
    s["options"]["sigma_position_m"] = 1e-300
    _, text = _parse(render_html(s))
    assert not RAW_FLOAT.findall(text), RAW_FLOAT.findall(text)
    assert not NEGATIVE_ZERO.findall(text)
    assert "1×10³¹¹ mm" in text                   # 1e308 m, in mm
    assert "< 1 nm" in text                        # 5e-324 m
    assert "1.798×10³⁰⁸" in text and "1.23×10⁸" in text and "(0, 0, 1)" in text


def test_missing_and_non_finite_values_do_not_break_the_page(summary, no_figures):
    s = copy.deepcopy(summary)
    s["variance_factor"] = None
    s["after"]["position_max"] = float("nan")     # the Python API can pass one
    s["history"][-1]["cost"] = None
    s["identifiability"]["singular_values"][-1] = None
    _, text = _parse(render_html(s))
    assert "variance factor –" in text and "nan mm" in text


def test_one_reading_one_joint_and_perfect_errors(summary):
    s = copy.deepcopy(summary)
    block = s["data"]["calibration"]
    for k in ("q", "marker"):
        block[k] = block[k][:1]
    block["q"] = [row[:1] for row in block["q"]]
    for k in ("before", "after"):
        block[k] = {key: v[:1] for key, v in block[k].items()}
    block["after"]["position"] = [0.0]            # a perfect model
    s["geometry"]["joints"] = s["geometry"]["joints"][:1]
    s["geometry"]["joints"][0]["type"] = "prismatic"
    s["history"] = s["history"][:1]
    tags, text = _parse(render_html(s))
    assert tags.count("img") >= 8
    assert not RAW_FLOAT.findall(text)
