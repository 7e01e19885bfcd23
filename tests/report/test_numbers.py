"""The one number formatter of the report and the terminal: exact strings a reader sees."""

from __future__ import annotations

import math

import pytest

from poecal.cli import text
from poecal.report import numbers as nb


@pytest.mark.parametrize(("x", "digits", "shown"), [
    (9.999999999999999e-06, 3, "1×10⁻⁵"),   # float noise of 1e-5
    (-0.0, 3, "0"),
    (0.0, 3, "0"),
    (-1e-300, 3, "-1×10⁻³⁰⁰"),
    (0.047068, 3, "0.0471"),
    (0.0470001, 3, "0.047"),                # trailing zeros dropped, as %g does
    (1.0, 3, "1"),
    (271.49, 4, "271.5"),
    (8237.4, 3, "8237"),                    # integer digits kept, not 8.24e+03
    (999.96, 3, "1000"),
    (999999.4, 3, "999999"),
    (13412345.6, 3, "1.34×10⁷"),
    (99960000.0, 3, "1×10⁸"),               # the mantissa rounds up to 10
    (0.001, 3, "0.001"),
    (0.000528, 3, "5.28×10⁻⁴"),             # not 0.000528: no runs of zeros to count
    (5.63e-5, 3, "5.63×10⁻⁵"),
    (float("nan"), 3, "nan"),
    (float("inf"), 3, "inf"),
    (-float("inf"), 3, "-inf"),
])
def test_significant(x, digits, shown):
    assert nb.significant(x, digits) == shown


@pytest.mark.parametrize(("x", "shown"), [
    (1e-05, "10 µm"),                  # a 10 µm sigma, not 1e-05 m
    (9.999999999999999e-06, "10 µm"),
    (0.0104, "10.4 mm"),
    (0.00047068, "471 µm"),
    (2.64401e-14, "< 1 nm"),           # round-off
    (-2.64401e-14, "< 1 nm"),
    (0.0, "0 mm"),
    (-0.0, "0 mm"),
    (-3.5e-7, "-0.35 µm"),
    (1.6, "1600 mm"),
    (1905.3e-3, "1905 mm"),
])
def test_length(x, shown):
    assert nb.length(x) == shown
    assert text.length(x) == shown  # the terminal uses the same helper


@pytest.mark.parametrize(("x", "shown"), [
    (1e-4, "100 µrad"), (0.0123, "12.3 mrad"), (-1e-12, "< 1 nrad"), (0.0, "0 mrad"),
    (-0.0, "0 mrad"),
])
def test_angle(x, shown):
    assert nb.angle(x) == shown
    assert text.angle(x) == shown


def test_stated_units():
    assert nb.in_unit(2.64401e-17, "mm") == "0 mm"   # a table in mm: round-off is 0
    assert nb.in_unit(-2.64401e-17, "mm") == "0 mm"
    assert nb.in_unit(-0.0035594, "mm", 4) == "-3.559 mm"
    assert nb.in_unit(math.radians(28.6479), "deg") == "28.6°"
    assert nb.in_unit(None, "mm") == "-"
    assert nb.in_unit(2.64401e-17, "mm", fixed=False) == "< 1 nm"
    assert nb.reading(1e-05, "length") == ("10", "um")
    assert nb.reading(0.0, "angle") == ("0", "mrad")


def test_decimals_and_vectors():
    assert nb.decimals(-2.64401e-11, 3) == "0"
    assert nb.decimals(-0.0004, 3) == "0"
    assert nb.decimals(431.63, 3) == "431.63"
    assert nb.decimals(-0.00522542, 3) == "-0.005"
    assert nb.decimals(6.12323e-17, 5) == "0"
    assert nb.signed(-0.01, 1) == "+0" and nb.signed(2.25, 1) == "+2.2"
    assert nb.vector([0.4521, 2.64401e-14, -0.0050], "mm") == "(452.1, 0, -5) mm"
    assert nb.vector([0.0, -1.0, 6.123233995736766e-17], "") == "(0, -1, 0)"


def test_terminal_tables_use_the_helper():
    """The terminal's mm/mrad cells: no negative zero, no exponent, round-off shown as 0."""
    assert text.mm(-1e-17) == "0 mm"
    assert text.mm(1.9053) == "1905 mm"          # was 1.91e+03 mm
    assert text.mm(4.7068e-05) == "0.0471 mm"    # as before: 3 significant digits
    assert text.mm(None) == "-"
    assert text.mm(float("nan")) == "nan mm"


def test_terminal_stations_table_has_no_negative_zero():
    st = [{"name": "S1", "readings": 3, "position": [0.0, 0.0, 0.0], "reference": True,
           "after": {"position_rms": 5.03e-05}},
          {"name": "S2", "readings": 4, "position": [-4e-9, 4.5, -0.0], "reference": False,
           "position_std": [1e-05, 2e-05, 9.999999999999999e-06],
           "rotation_std": [1e-05, 2e-05, 3e-05], "after": {"position_rms": -0.0}}]
    lines = text.station_lines(st)[1].splitlines()
    assert lines[1].split() == ["S1", "3", "(0.0000,", "0.0000,", "0.0000)", "m", "reference",
                                "(held)", "0.0503", "mm"]
    assert "(0.0000, 4.5000, 0.0000) m" in lines[2]
    assert "± 20 µm, ± 30 µrad" in lines[2] and lines[2].endswith(" 0 mm")
