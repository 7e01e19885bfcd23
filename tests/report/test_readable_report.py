"""The report a person reads: no raw floats, no negative zero, a unit on every quantity,
parameter labels whose units match their values."""

from __future__ import annotations

import copy
import json
import re
from html.parser import HTMLParser

import pytest

from poecal.report import render_html

#: What a raw float looks like: many decimals, an exponent, or a negative zero.
RAW_FLOAT = re.compile(r"\d\.\d{6,}|e-1[0-9]"
                       r"|(?<![0-9a-f])\d(?:\.\d+)?e[-+]?\d+(?![0-9a-f])")  # not in a hash
NEGATIVE_ZERO = re.compile(r"(?<![\w.])-0(?:\.0*)?(?![\d.])")


class _Visible(HTMLParser):
    """The text a browser shows (not the style sheet, not attribute values)."""

    def __init__(self):
        super().__init__()
        self.chunks: list[str] = []
        self._skip = 0

    def handle_starttag(self, tag, attrs):
        self._skip += tag in ("style", "script")
        if tag in ("p", "td", "th", "tr", "li", "h1", "h2", "table", "title"):
            self.chunks.append("\n")

    def handle_endtag(self, tag):
        self._skip -= tag in ("style", "script")

    def handle_data(self, data):
        if not self._skip:
            self.chunks.append(data)


def visible_text(page: str) -> str:
    p = _Visible()
    p.feed(page)
    return "".join(p.chunks)


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    d = tmp_path_factory.mktemp("readable")
    from poecal.cli.main import main

    assert main(["demo", "-o", str(d), "-q", "--poses", "40", "--holdout-poses", "20"]) == 0
    return json.loads((d / "summary.json").read_text()), (d / "report.html").read_text()


def _assert_readable(page: str) -> str:
    text = visible_text(page)
    assert not RAW_FLOAT.findall(text), RAW_FLOAT.findall(text)[:10]
    bad = [text[max(0, m.start() - 30):m.end() + 10] for m in NEGATIVE_ZERO.finditer(text)]
    assert not bad, bad
    assert "None" not in text and "True" not in text and "False" not in text
    return text


def test_demo_report_reads_like_a_report(demo):
    s, page = demo
    text = _assert_readable(page)
    # parameter labels: the value cells state the unit (mm, mrad), the label not SI
    assert "(rad)" not in text and "(m)" not in text and ", m)" not in text
    assert "10 µm" in text  # the position sigma option, not 1e-05
    # a calibrated model tens of µm off shows µm, not 0.0471 mm
    after = s["holdout"]["after"]["position_rms"]
    assert after < 1e-3 and f"{after * 1e6:.3g} µm RMS" in text


def test_round_off_and_float_noise_are_not_shown(demo):
    """Values a real run produces (round-off of a zero, 1e-5 that is 9.99...e-06, -0.0)."""
    s, _ = demo
    s = copy.deepcopy(s)
    s["geometry"]["joints"][4]["point_nominal"][1] = 2.64401e-17     # 2.64401e-14 mm
    s["geometry"]["joints"][1]["axis_nominal"][2] = 6.123233995736766e-17
    s["geometry"]["joints"][1]["point_nominal"][0] = -0.0
    s["geometry"]["tool"]["position_change_m"] = -0.0
    s["geometry"]["base"]["rotation_change_rad"] = 3e-17
    s["options"]["sigma_position_m"] = 9.999999999999999e-06
    s["options"]["rtol"] = 1e-06
    s["parameter_table"][0]["nominal"] = -1.2e-19
    s["parameter_table"][0]["std_error"] = 9.999999999999999e-06
    s["history"][0]["cost"] = 13412345.678901
    s["history"][-1]["step"] = 2.2e-16
    s["after"]["position_max"] = 0.000123456789
    text = _assert_readable(render_html(s))
    assert "(452.1, 0, 431.8) mm" in text     # j5's nominal point, round-off gone
    assert "(0, -1, 0)" in text              # j2's nominal axis
    assert "1.341×10⁷" in text and "123 µm" in text
    # the setting in a user's words (issue 18: no internal key), 9.99...e-06 m as 10 µm
    assert "a priori position sigma (rows without a sigma_position column)\n10 µm" in text
    assert "sigma_position_m" not in text and "1×10⁻⁶" in text
    assert "< 1 nrad" in text                  # the base's rotation change (round-off)


def test_validation_report_reads_like_a_report(cli, tmp_path, demo):
    s, _ = demo
    from poecal.cli.main import main

    d = tmp_path / "demo"
    assert main(["demo", "-o", str(d), "-q", "--poses", "30", "--holdout-poses", "10"]) == 0
    r = cli("validate", d / "calibrated.yaml", d / "holdout.csv", "--report", tmp_path / "v.html")
    assert r.code == 0, r.err
    text = _assert_readable((tmp_path / "v.html").read_text())
    assert "µm" in text


def test_stations_and_selection_report_reads_like_a_report(cli, tmp_path):
    data = tmp_path / "data.csv"
    r = cli("simulate", "builtin:puma560", "-o", data, "--poses", 30, "--stations", 2,
            "--perturb-mm", 1, "--perturb-deg", 0.05, "--seed", 4)
    assert r.code == 0, r.err
    r = cli("calibrate", "builtin:puma560", data, "-o", tmp_path / "c.yaml", "--select",
            "--folds", 3, "--report", tmp_path / "r.html")
    assert r.code == 0, r.err
    text = _assert_readable((tmp_path / "r.html").read_text())
    assert "Stations" in text and "Term selection" in text and "reference (held)" in text
    # the fixed-unit parameter table: 0.1 µm / 0.1 µrad, never 0.007167 mm or 1.91×10⁻⁴ mrad
    rows = [ln for ln in text.splitlines() if ln.endswith(" mm") or ln.endswith(" mrad")]
    assert rows and not any("×10" in ln for ln in rows)
    # the terminal's stations table: fixed decimals, no negative zero
    assert not NEGATIVE_ZERO.findall(r.out) and "(0.0000, 0.0000, 0.0000) m" in r.out
