"""poecal.load_any_model / dump_any_model: one door for built-ins, URDF, poecal and DH files."""

from __future__ import annotations

import numpy as np
import pytest

import poecal
from poecal.models import output_format


def _fk(model, q):
    return poecal.forward_kinematics(model, q, frame="world")


def test_every_source_and_destination_gives_the_same_kinematics(tmp_path):
    m0 = poecal.load_any_model("builtin:ur10")
    q = poecal.random_configurations(m0, 8, np.random.default_rng(0))
    for name in ("m.yaml", "m.json", "m.dh.yaml", "m.mdh.yaml", "m.hayati.json", "m.urdf"):
        written = poecal.dump_any_model(m0, tmp_path / name)
        assert written.position_deviation_m < 1e-9 and written.rotation_deviation_rad < 1e-9
        links = {"base_link": "base_link", "tip_link": "tool0",
                 "marker_links": ("smr1", "smr2", "smr3")} if name.endswith(".urdf") else {}
        m = poecal.load_any_model(tmp_path / name, **links)
        np.testing.assert_allclose(_fk(m, q), _fk(m0, q), atol=1e-9, err_msg=name)
        np.testing.assert_allclose(poecal.marker_positions(m, q, frame="world"),
                                   poecal.marker_positions(m0, q, frame="world"), atol=1e-9)
    assert poecal.io.load_dh(tmp_path / "m.dh.yaml").convention == "standard"
    assert poecal.io.load_dh(tmp_path / "m.mdh.yaml").convention == "modified"
    assert any(r.beta is not None for r in poecal.io.load_dh(tmp_path / "m.hayati.json").rows)
    poecal.dump_any_model(m0, tmp_path / "forced.yaml", to="mdh")
    assert poecal.io.load_dh(tmp_path / "forced.yaml").convention == "modified"


def test_urdf_marker_links_in_the_python_api(tmp_path):
    m0 = poecal.robots.load("ur5")
    poecal.dump_urdf(m0, tmp_path / "r.urdf")
    m = poecal.load_urdf(tmp_path / "r.urdf", "base_link", "tool0", marker_links=["smr2"])
    assert m.marker_names == ("smr2",)
    np.testing.assert_allclose(m.markers[0].position, m0.marker("smr2").position, atol=1e-12)
    with pytest.raises(poecal.ModelError, match="'shoulder_pan_link' is not rigidly attached"):
        poecal.load_urdf(tmp_path / "r.urdf", "base_link", "tool0",
                         marker_links=["shoulder_pan_link"])
    with pytest.raises(poecal.ModelError, match="no link named 'nope'"):
        poecal.load_urdf(tmp_path / "r.urdf", "base_link", "tool0", marker_links=["nope"])


@pytest.mark.parametrize("name, to, fmt", [
    ("a.yaml", "auto", "model"), ("a.JSON", "auto", "model"), ("a.urdf", "auto", "urdf"),
    ("a.dh.yml", "auto", "dh"), ("a.MDH.yaml", "auto", "mdh"), ("a.hayati.json", "auto", "hayati"),
    ("a.offsets.yaml", "auto", "offsets"), ("a.yaml", "dh", "dh"), ("a.urdf", "model", "urdf"),
    ("a.yaml", "ur-kinematics", "ur-kinematics")])
def test_output_format_from_name_and_choice(name, to, fmt):
    assert output_format(name, to) == fmt


@pytest.mark.parametrize("name, to, match", [("a.txt", "auto", "unknown model file type"),
                                             ("a.urdf", "dh", "not a URDF"),
                                             ("a.json", "ur-kinematics", "is YAML"),
                                             ("a.yaml", "xml", "unknown output kind")])
def test_output_format_refusals(name, to, match):
    with pytest.raises(poecal.OutputError, match=match):
        output_format(name, to)


def test_missing_and_unknown_sources(tmp_path):
    with pytest.raises(poecal.ModelError, match="file not found .*builtin:NAME"):
        poecal.load_any_model(tmp_path / "nope.yaml")
    (tmp_path / "m.txt").write_text("x")
    with pytest.raises(poecal.ModelError, match="unknown model file type '.txt'"):
        poecal.load_any_model(tmp_path / "m.txt")
    with pytest.raises(poecal.ModelError, match="unknown built-in robot"):
        poecal.load_any_model("builtin:nosuch")
