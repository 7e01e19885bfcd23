"""What a newcomer reads in the report (issue 18, section 8): the settings once each in a
user's words, the headline in the table's digits, rotation figures for pose data, one
condition number explained, and ``calibrate`` listing every file it wrote."""

from __future__ import annotations

import json
import re
from html.parser import HTMLParser

import pytest

from poecal.report import render_html
from poecal.report.settings import settings_rows

#: The summary's own keys that must never reach a reader as a setting's name.
INTERNAL = ("sigma_position_m", "sigma_position_um", "sigma_rotation_rad", "sigma_rotation_urad",
            "argv_command", "f_scale", "sigma_joint_urad", "max_iterations", "estimate_markers",
            "outlier_threshold", "rtol", "base_link", "tip_link")


class _Page(HTMLParser):
    """Tables (rows of cell texts), image alt texts, headline texts, tagged spans."""

    def __init__(self):
        super().__init__()
        self.tables: list[list[list[str]]] = []
        self.alts: list[str] = []
        self.headlines: list[str] = []
        self.spans: list[tuple[str, str, bool]] = []  # (key, text, inside a headline)
        self._cell: list[str] | None = None
        self._head: list[str] | None = None
        self._span: list | None = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "table":
            self.tables.append([])
        elif tag == "tr" and self.tables:
            self.tables[-1].append([])
        elif tag in ("td", "th"):
            self._cell = []
        elif tag == "img":
            self.alts.append(a.get("alt", ""))
        elif tag == "p" and a.get("class") == "headline":
            self._head = []
        elif tag == "span" and "data-key" in a:
            self._span = [a["data-key"], ""]

    def handle_data(self, data):
        for buf in (self._cell, self._head):
            if buf is not None:
                buf.append(data)
        if self._span is not None:
            self._span[1] += data

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self.tables[-1][-1].append("".join(self._cell).strip())
            self._cell = None
        elif tag == "p" and self._head is not None:
            self.headlines.append("".join(self._head))
            self._head = None
        elif tag == "span" and self._span is not None:
            self.spans.append((self._span[0], self._span[1], self._head is not None))
            self._span = None


def _page(text: str) -> _Page:
    p = _Page()
    p.feed(text)
    return p


def _settings(page: _Page) -> dict[str, str]:
    table = next(t for t in page.tables if t and t[0] and t[0][0] == "command")
    labels = [row[0] for row in table]
    assert len(labels) == len(set(labels)), labels  # one row per setting
    return dict(table)


@pytest.fixture(scope="module")
def pose_run(tmp_path_factory):
    from poecal.cli.main import main

    d = tmp_path_factory.mktemp("pose")
    assert main(["simulate", "builtin:puma560", "-o", str(d / "data.csv"), "--poses", "30",
                 "--kind", "pose", "--seed", "8", "-q"]) == 0
    assert main(["calibrate", "builtin:puma560", str(d / "data.csv"), "-o", str(d / "c.yaml"),
                 "--json", str(d / "s.json"), "--report", str(d / "r.html"), "--loss", "huber",
                 "--sigma-position-um", "25", "-q"]) == 0
    return json.loads((d / "s.json").read_text()), (d / "r.html").read_text()


@pytest.fixture(scope="module")
def position_run(tmp_path_factory):
    from poecal.cli.main import main

    d = tmp_path_factory.mktemp("demo")
    assert main(["demo", "-o", str(d), "-q", "--poses", "30", "--holdout-poses", "10"]) == 0
    return json.loads((d / "summary.json").read_text()), (d / "report.html").read_text()


def test_the_settings_table_has_no_internal_keys_and_each_setting_once(pose_run):
    summary, html_text = pose_run
    settings = _settings(_page(html_text))
    for key in INTERNAL:
        assert key not in settings and key not in html_text.split("<h2>Settings</h2>")[1], key
    assert not [k for k in settings if "_" in k and "sigma_" not in k], settings
    # both records in the summary, shown once, in the unit the command line takes
    assert summary["options"]["sigma_position_m"] == pytest.approx(25e-6, rel=1e-12)
    assert summary["cli_options"]["sigma_position_um"] == 25
    sigma = [v for k, v in settings.items() if k.startswith("a priori position sigma")]
    assert sigma == ["25 µm"]
    rotation = [v for k, v in settings.items() if k.startswith("a priori rotation sigma")]
    assert rotation == ["100 µrad"]
    assert settings["command"] == "calibrate"
    assert settings["robust loss"] == "huber, beyond 3 a priori sigmas"  # f_scale folded in
    assert settings["solver"] == "iterated least squares"
    assert settings["register the base frame first"] == "when it halves the error"
    assert settings["iteration limit"] == "50"
    assert "marker positions fitted" not in settings  # pose data have no markers


def test_position_data_settings_name_the_markers_not_the_rotation(position_run):
    summary, html_text = position_run
    rows = dict(settings_rows(summary))
    assert rows["marker positions fitted"] == "yes"
    assert not [k for k in rows if k.startswith("a priori rotation sigma")]
    assert rows["random seed"] == str(summary["cli_options"]["seed"])
    assert rows["command"] == "demo"


def test_an_unknown_setting_keeps_its_name_in_words():
    rows = settings_rows({"kind": "pose", "cli_options": {"argv_command": "x", "new_knob": 2.5,
                                                          "flag_on": True}})
    assert rows == [("command", "x"), ("new knob", "2.5"), ("flag on", "yes")]


def test_the_headline_shows_the_tables_digits(pose_run):
    summary, _ = pose_run
    s = json.loads(json.dumps(summary))
    s["before"]["position_rms"] = 0.0062949  # 6.29 mm: three digits, not "6 mm"
    s["after"]["position_rms"] = 6.0e-3  # a round figure shows its digits the same way
    page = _page(render_html(s))
    head = {k: t for k, t, inside in page.spans if inside}
    table = {k: t for k, t, inside in page.spans if not inside}
    assert head["before.position_rms"] == table["before.position_rms"] == "6.29 mm"
    assert head["after.position_rms"] == table["after.position_rms"]
    assert "6.29 mm RMS" in page.headlines[0]


def test_pose_data_get_rotation_figures_and_position_data_do_not(pose_run, position_run):
    alts = _page(pose_run[1]).alts
    assert "calibration set rotation error histograms" in alts
    assert "calibration set per-measurement rotation errors" in alts
    assert not [a for a in _page(position_run[1]).alts if "rotation" in a]


def test_one_condition_number_with_the_reason_another_figure_differs(pose_run):
    summary, html_text = pose_run
    page = _page(html_text)
    rows = [r for t in page.tables for r in t if r and r[0].startswith("condition number")]
    assert [r[0] for r in rows] == ["condition number (scaled)"]
    cond = summary["identifiability"]["condition_number"]
    assert rows[0][1] == f"{cond:.4g}"
    o2 = [r for t in page.tables for r in t if r and r[0].startswith("observability index O2")]
    assert o2[0][0] == "observability index O2 (1 / the condition number)"
    assert summary["identifiability"]["observability"]["O2"] == pytest.approx(1 / cond,
                                                                              rel=1e-9)
    assert re.search(r"poecal analyze</code> prints it at the model it is given", html_text)


def test_calibrate_lists_every_file_it_wrote(cli, tmp_path):
    data = tmp_path / "data.csv"
    assert cli("simulate", "builtin:puma560", "-o", data, "--poses", 20, "--seed", 3).code == 0
    out, js, rep = tmp_path / "c.yaml", tmp_path / "s.json", tmp_path / "r.html"
    r = cli("calibrate", "builtin:puma560", data, "-o", out, "--json", js, "--report", rep)
    assert r.code == 0, r.err
    assert r.out.splitlines()[-1] == (f"wrote {out} (calibrated model), {js} (JSON summary), "
                                      f"{rep} (HTML report)")
    assert out.is_file() and js.is_file() and rep.is_file()
    r = cli("calibrate", "builtin:puma560", data, "-o", out)
    assert r.code == 0, r.err
    assert r.out.splitlines()[-1] == f"wrote {out} (calibrated model)"
