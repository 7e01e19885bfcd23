"""What a newcomer trips over (issue 18, section 8): each fixed for good, and kept so.

The calibrated URDF and YAML remember their chain; the examples run from any folder
and print warnings in poecal's one-line form; the README's tutorial works in a fresh
shell as written; the figures the docs quote are those a run prints.
"""

from __future__ import annotations

import re

import pytest

import poecal

CHAIN = ["--base-link", "base_link", "--tip-link", "tool0", "--marker-links",
         "smr1,smr2,smr3"]


def _user_urdf(cli, folder):
    """A URDF like a user's own (no chain stored in it), and tracker data for it."""
    assert cli("convert", "builtin:ur10", folder / "poecal.urdf", "-q").code == 0
    text = (folder / "poecal.urdf").read_text()
    user = re.sub(r"\s*<poecal_chain .*?</poecal_chain>", "", text, flags=re.S)
    assert "poecal_chain" not in user and user != text
    (folder / "ur10.urdf").write_text(user)
    assert cli("simulate", "builtin:ur10", "-o", folder / "data.csv", "--poses", "20",
               "--seed", "1", "-q").code == 0
    return folder / "ur10.urdf", folder / "data.csv"


# -- 4. calibrated files remember their chain -----------------------------------------
def test_calibrated_urdf_and_yaml_need_no_chain_options(cli, tmp_path):
    urdf, data = _user_urdf(cli, tmp_path)
    # the user's URDF (a tree with three reflector leaves) needs the chain options
    r = cli("validate", urdf, data)
    assert r.code == 2 and "--tip-link" in r.err
    with_flags = cli("validate", urdf, data, *CHAIN)
    assert with_flags.code == 0
    for out in ("cal.urdf", "cal.yaml"):
        assert cli("calibrate", urdf, data, *CHAIN, "-o", tmp_path / out, "-q").code == 0
    text = (tmp_path / "cal.urdf").read_text()
    assert text.count("<poecal_chain") == 1
    # commands on the outputs, without any chain option
    rows = {}
    for name in ("cal.urdf", "cal.yaml"):
        r = cli("validate", tmp_path / name, data)
        assert r.code == 0, r.err
        rows[name] = r.out.splitlines()[-1].split()[-4:]
    assert rows["cal.urdf"] == rows["cal.yaml"]  # same model, same printed figures
    assert float(rows["cal.urdf"][0]) < 0.1 * float(with_flags.out.splitlines()[-1].split()[-4])
    r = cli("convert", tmp_path / "cal.yaml", tmp_path / "again.urdf")
    assert r.code == 0, r.err
    r = cli("convert", tmp_path / "cal.urdf", tmp_path / "again.yaml", "-q")
    assert r.code == 0, r.err
    again = poecal.load_model(tmp_path / "again.yaml")
    assert again.urdf.marker_links == ("smr1", "smr2", "smr3")
    for name in ("again.urdf", "again.yaml"):
        r = cli("validate", tmp_path / name, data)
        assert r.code == 0, r.err
        assert r.out.splitlines()[-1].split()[-4:] == rows["cal.urdf"]
    # a calibrated URDF calibrates again without options (its markers included)
    r = cli("calibrate", tmp_path / "cal.urdf", data, "-o", tmp_path / "cal2.urdf", "-q")
    assert r.code == 0, r.err
    assert (tmp_path / "cal2.urdf").read_text().count("<poecal_chain") == 1


def test_the_stored_chain_yields_to_options_and_is_checked(cli, tmp_path):
    urdf, data = _user_urdf(cli, tmp_path)
    assert cli("calibrate", urdf, data, *CHAIN, "-o", tmp_path / "cal.urdf", "-q").code == 0
    stored = poecal.load_urdf(tmp_path / "cal.urdf")
    assert [m.name for m in stored.markers] == ["smr1", "smr2", "smr3"]
    assert stored.urdf.tip_link == "tool0"
    # any chain option replaces the whole stored chain
    assert poecal.load_urdf(tmp_path / "cal.urdf", tip_link="tool0").markers == ()
    # a stored chain naming a link the file lacks (a hand edit) is named with its line
    text = (tmp_path / "cal.urdf").read_text().replace('<marker link="smr2"/>',
                                                       '<marker link="smr9"/>')
    (tmp_path / "edited.urdf").write_text(text)
    line = next(i for i, ln in enumerate(text.splitlines(), 1) if "<poecal_chain" in ln)
    r = cli("validate", tmp_path / "edited.urdf", data)
    assert r.code == 2 and len(r.err_lines) == 1
    assert f"edited.urdf: line {line}: <poecal_chain>: " in r.err and "'smr9'" in r.err
    assert "--marker-links" in r.err
    # with the options it reads as any URDF
    assert cli("validate", tmp_path / "edited.urdf", data, *CHAIN, "-q").code == 0


@pytest.mark.parametrize("bad, problem", [
    ('<poecal_chain tip_link="tool0"/>', "base_link attribute is missing"),
    ('<poecal_chain base_link="base_link" tip_link="tool0" tip="x"/>', "unknown attribute 'tip'"),
    ('<poecal_chain base_link="base_link" tip_link="tool0"><link name="smr1"/></poecal_chain>',
     "only <marker"),
])
def test_a_malformed_stored_chain_is_refused_with_its_line(cli, tmp_path, bad, problem):
    assert cli("convert", "builtin:ur10", tmp_path / "u.urdf", "-q").code == 0
    text = re.sub(r"<poecal_chain .*?</poecal_chain>", bad, (tmp_path / "u.urdf").read_text(),
                  flags=re.S)
    (tmp_path / "u.urdf").write_text(text)
    (tmp_path / "j.csv").write_text("q1,q2,q3,q4,q5,q6\n0,0,0,0,0,0\n")
    r = cli("fk", tmp_path / "u.urdf", tmp_path / "j.csv")
    assert r.code == 2 and len(r.err_lines) == 1, r.err
    assert re.search(r"u\.urdf: line \d+: <poecal_chain>: ", r.err) and problem in r.err
