"""Hostile inputs of a run: outputs over files read through a model, another run's files,
file names that are not UTF-8, URDFs the drop-in writer cannot edit (issue 18, sections 2, 4).

* An output that is any input of the run -- read directly, or through a model's
  reference (the URDF a calibrated model file was made from, ``urdf.file``) -- is
  refused before any work, naming the output's option and the input.
* A run's cleanup removes only a file that is still the very one it wrote (device,
  inode, size and modification time), never one another process wrote there since.
* A data file whose name is not UTF-8 (Latin-1 bytes) is named ``\\xNN`` in the files
  a run writes (URDF comment, JSON summary, HTML report), never an internal error.
* What the drop-in URDF writer cannot edit (a UTF-16 source, an ``<origin>`` from an
  XML entity, two ``<origin>`` elements) is refused when the model is read, before the
  fit, in one line naming the source URDF; a robot name with ``--`` is written.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

import poecal
from poecal.cli.context import Outputs
from poecal.errors import DataError
from poecal.io import atomic
from poecal.io.source import printable

CHAIN = ("--base-link", "base_link", "--tip-link", "tool0")
REFUSED = "refusing to overwrite the input file"


@pytest.fixture(scope="module")
def cell(tmp_path_factory) -> Path:
    """ur10.urdf (a nominal URDF), poses.csv (pose data of a perturbed UR10), cal.yaml
    (calibrated from ur10.urdf: its ``urdf.file`` is ur10.urdf), targets.csv."""
    from poecal.cli.main import main

    d = tmp_path_factory.mktemp("cell")
    assert main(["convert", "builtin:ur10", str(d / "ur10.urdf"), "-q"]) == 0
    assert main(["simulate", "builtin:ur10", "-o", str(d / "poses.csv"), "--kind", "pose",
                 "--poses", "40", "--seed", "3", "-q"]) == 0
    assert main(["calibrate", str(d / "ur10.urdf"), str(d / "poses.csv"), "-o",
                 str(d / "cal.yaml"), *CHAIN, "-q"]) == 0
    assert "urdf:" in (d / "cal.yaml").read_text()
    names = ",".join(poecal.load_model(d / "cal.yaml").joint_names)
    (d / "targets.csv").write_text(f"{names}\n0.1,0.2,0.3,0.4,0.5,0.6\n")
    return d


def _no_fit(monkeypatch) -> None:
    def fit(*a, **kw):
        raise AssertionError("the fit ran")

    monkeypatch.setattr(poecal, "calibrate", fit)
    monkeypatch.setattr(poecal, "select_terms", fit)


# -- 2. an output is never an input, read directly or through a model --------------------
def test_convert_refuses_to_replace_the_urdf_the_model_file_refers_to(cli, cell):
    before = (cell / "ur10.urdf").read_bytes()
    r = cli("convert", cell / "cal.yaml", cell / "ur10.urdf")
    assert r.code == 2
    assert r.err_lines == [
        f"poecal: error: {cell / 'ur10.urdf'}: OUT: {REFUSED} {str(cell / 'ur10.urdf')!r}, "
        f"the URDF the model {str(cell / 'cal.yaml')!r} refers to (urdf.file); choose a "
        "different output path"]
    assert (cell / "ur10.urdf").read_bytes() == before


def test_calibrate_refuses_the_source_urdf_as_output_before_the_fit(cli, cell, monkeypatch):
    before = (cell / "ur10.urdf").read_bytes()
    _no_fit(monkeypatch)
    r = cli("calibrate", cell / "cal.yaml", cell / "poses.csv", "-o", cell / "ur10.urdf")
    assert r.code == 2 and len(r.err_lines) == 1, r.err
    assert r.err_lines[0].startswith(f"poecal: error: {cell / 'ur10.urdf'}: -o/--output: "
                                     f"{REFUSED} {str(cell / 'ur10.urdf')!r}, the URDF the "
                                     "model")
    assert (cell / "ur10.urdf").read_bytes() == before


def _commands(cell: Path, out: Path) -> dict[str, tuple[str, list]]:
    """Every command that writes, with ``out`` as one output: (option, argv)."""
    m, data, t = cell / "cal.yaml", cell / "poses.csv", cell / "targets.csv"
    return {
        "calibrate -o": ("-o/--output", ["calibrate", m, data, "-o", out]),
        "calibrate --json": ("--json", ["calibrate", m, data, "-o", cell / "x.yaml", "--json",
                                        out]),
        "calibrate --report": ("--report", ["calibrate", m, data, "-o", cell / "x.yaml",
                                            "--report", out]),
        "validate --report": ("--report", ["validate", m, data, "--report", out]),
        "validate --json": ("--json", ["validate", m, data, "--json", out]),
        "compensate -o": ("-o/--output", ["compensate", m, t, "-o", out]),
        "compensate --nominal": ("-o/--output", ["compensate", "builtin:ur10", t, "--nominal",
                                                 m, "-o", out]),
        "plan -o": ("-o/--output", ["plan", m, "-n", "20", "-o", out]),
        "plan --json": ("--json", ["plan", m, "-n", "20", "-o", cell / "p.csv", "--json",
                                   out]),
        "join -o": ("-o/--output", ["join", m, cell / "tracker.csv", cell / "joints.csv",
                                    "-o", out, "--by", "order"]),
        "simulate -o": ("-o/--output", ["simulate", m, "-o", out]),
        "simulate --truth": ("--truth", ["simulate", m, "-o", cell / "s.csv", "--truth",
                                         out]),
        "convert": ("OUT", ["convert", m, out]),
        "convert --to dh": ("OUT", ["convert", m, out, "--to", "dh"]),
        "convert --to offsets": ("OUT", ["convert", "builtin:ur10", out, "--to", "offsets",
                                         "--nominal", m]),
        "analyze --json": ("--json", ["analyze", m, data, "--json", out]),
        "fk -o": ("-o/--output", ["fk", m, t, "-o", out]),
    }


@pytest.mark.parametrize("link", ["hard link", "symlink"])
@pytest.mark.parametrize("command", sorted(_commands(Path("."), Path("o"))))
def test_every_output_over_the_referenced_urdf_is_refused(cli, cell, tmp_path, monkeypatch,
                                                          command, link):
    """The output, by another name (a hard link: same device and inode; a symlink), is the
    URDF that cal.yaml (or the --nominal model) refers to: refused, nothing run."""
    ext = {"calibrate --json": ".json", "validate --json": ".json", "plan --json": ".json",
           "analyze --json": ".json", "calibrate --report": ".html",
           "validate --report": ".html", "convert --to dh": ".dh.yaml",
           "convert --to offsets": ".offsets.yaml", "convert": ".urdf",
           "calibrate -o": ".urdf", "simulate --truth": ".urdf"}.get(command, ".csv")
    out = tmp_path / f"other{ext}"
    if link == "hard link":
        os.link(cell / "ur10.urdf", out)
    else:
        out.symlink_to(cell / "ur10.urdf")
    before = (cell / "ur10.urdf").read_bytes()
    _no_fit(monkeypatch)
    monkeypatch.setattr(poecal, "simulate_calibration", lambda *a, **kw: 1 / 0)
    option, argv = _commands(cell, out)[command]
    r = cli(*argv)
    assert r.code == 2 and len(r.err_lines) == 1, r.err
    assert r.err_lines[0].startswith(
        f"poecal: error: {out}: {option}: {REFUSED} {str(cell / 'ur10.urdf')!r}, the URDF the "
        f"model {str(cell / 'cal.yaml')!r} refers to (urdf.file)"), r.err
    assert (cell / "ur10.urdf").read_bytes() == before
    assert not (cell / "x.yaml").exists() and not (cell / "s.csv").exists()


def test_a_model_read_from_the_urdf_itself_still_refuses_it_as_output(cli, cell):
    r = cli("calibrate", cell / "ur10.urdf", cell / "poses.csv", "-o", cell / "ur10.urdf",
            *CHAIN)
    assert r.code == 2 and REFUSED in r.err and "urdf.file" not in r.err, r.err


def test_the_python_writer_refuses_the_urdf_the_model_came_from(cell):
    model = poecal.load_model(cell / "cal.yaml")
    before = (cell / "ur10.urdf").read_bytes()
    with pytest.raises(poecal.errors.OutputError, match=REFUSED):
        poecal.dump_any_model(model, cell / "ur10.urdf")
    assert (cell / "ur10.urdf").read_bytes() == before


# -- 2. concurrent runs: the cleanup removes only its own file ---------------------------
def _rewrite_in_place(path: Path, text: str, mtime_ns: int | None = None) -> None:
    """Another process writing the path in place (``> out.yaml``): same inode."""
    ino = os.stat(path).st_ino
    with open(path, "r+") as f:
        f.truncate(0)
        f.write(text)
    if mtime_ns is not None:
        os.utime(path, ns=(mtime_ns, mtime_ns))
    assert os.stat(path).st_ino == ino


@pytest.mark.parametrize("how", ["another size", "same size, later mtime"])
def test_cleanup_leaves_a_file_another_run_rewrote_in_place(tmp_path, how):
    """Run A writes out.yaml; another run rewrites it in place (the inode stays); A fails:
    the file is not A's any more and stays, and A says so."""
    target = tmp_path / "out.yaml"
    with pytest.raises(DataError) as e, Outputs([]) as a:
        a.add(target)
        a.write_text(target, "run A\n")
        st = os.stat(target)
        if how == "another size":
            _rewrite_in_place(target, "run B, longer\n")
        else:
            _rewrite_in_place(target, "run B\n", st.st_mtime_ns + 2_000_000_000)
        raise DataError("run A fails")
    assert target.read_text() in ("run B, longer\n", "run B\n")
    assert poecal.cli.context.cleanup_note(e.value) == (
        f"replaced by another process since this run wrote it (left alone): {target}")


def test_cleanup_still_removes_its_own_file(tmp_path):
    target = tmp_path / "out.yaml"
    with pytest.raises(DataError) as e, Outputs([]) as a:
        a.add(target)
        a.write_text(target, "run A\n")
        raise DataError("run A fails")
    assert not target.exists()
    assert poecal.cli.context.cleanup_note(e.value) == f"removed {target}"


def test_file_id_is_device_inode_size_and_mtime(tmp_path):
    p = tmp_path / "f"
    p.write_text("abc")
    st = os.lstat(p)
    assert atomic.file_id(p) == (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns)
    os.utime(p, ns=(st.st_atime_ns, st.st_mtime_ns + 2_000_000_000))  # any granularity
    assert atomic.file_id(p) != (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns)


# -- 4. a data file name that is not UTF-8 -----------------------------------------------
@pytest.fixture
def latin1(cell, tmp_path) -> str:
    """poses.csv copied to ``donn\\xe9es.csv`` (a Latin-1 name), as the str a shell gives."""
    raw = os.path.join(os.fsencode(tmp_path), b"donn\xe9es.csv")
    try:
        with open(raw, "wb") as f:
            f.write((cell / "poses.csv").read_bytes())
    except OSError:  # pragma: no cover - a file system that wants UTF-8 names
        pytest.skip("this file system refuses a name that is not UTF-8")
    return os.fsdecode(raw)


def test_calibrate_to_urdf_with_a_latin1_data_name(cli, cell, tmp_path, latin1):
    r = cli("calibrate", cell / "ur10.urdf", latin1, "-o", tmp_path / "cal.urdf", *CHAIN,
            "--json", tmp_path / "s.json", "--report", tmp_path / "r.html", "-q")
    assert r.code == 0, r.err
    text = (tmp_path / "cal.urdf").read_bytes().decode("utf-8")
    shown = str(tmp_path / "donn\\xe9es.csv")
    assert f"calibrated on {shown} -->" in text.split("<robot")[0]
    poecal.load_urdf(tmp_path / "cal.urdf", "base_link", "tool0")  # reads back
    s = json.loads((tmp_path / "s.json").read_bytes().decode("utf-8"))
    assert [i["path"] for i in s["inputs"] if i["role"] == "data"] == [shown]
    assert s["data"]["calibration"]["source"] == shown
    assert shown in (tmp_path / "r.html").read_bytes().decode("utf-8")


def test_validate_register_report_with_a_latin1_data_name(cli, cell, tmp_path, latin1):
    r = cli("validate", cell / "cal.yaml", latin1, "--register", "--report",
            tmp_path / "r.html", "--json", tmp_path / "s.json", "-q")
    assert r.code == 0, r.err
    shown = str(tmp_path / "donn\\xe9es.csv")
    assert shown in (tmp_path / "r.html").read_bytes().decode("utf-8")
    s = json.loads((tmp_path / "s.json").read_text(encoding="utf-8"))
    assert [i["path"] for i in s["inputs"] if i["role"] == "data"] == [shown]


def test_printed_lines_name_a_latin1_file_on_a_strict_utf8_terminal(cell, tmp_path, latin1):
    """stdout and stderr that refuse surrogates (PYTHONIOENCODING=utf-8, as under an
    en_US.UTF-8 locale): the lines name the byte ``\\xe9``, no internal error."""
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2] / "src"),
           "PYTHONIOENCODING": "utf-8"}
    out = os.path.join(os.fsencode(tmp_path), b"r\xe9sultat.yaml")
    run = [sys.executable, "-m", "poecal", "calibrate", os.fsencode(cell / "ur10.urdf"),
           os.fsencode(latin1), "-o", out, *map(os.fsencode, CHAIN)]
    p = subprocess.run(run, capture_output=True, env=env, timeout=120)
    assert p.returncode == 0, p.stderr
    assert p.stdout.decode("utf-8").splitlines()[-1] == \
        f"wrote {tmp_path}/r\\xe9sultat.yaml (calibrated model)"
    assert os.path.exists(out)
    run[5] = os.path.join(os.fsencode(tmp_path), b"absent\xe9.csv")
    p = subprocess.run(run, capture_output=True, env=env, timeout=120)
    assert p.returncode == 2
    assert p.stderr.decode("utf-8").splitlines() == [
        f"poecal: error: {tmp_path}/absent\\xe9.csv: file not found"]


def test_printable_names_each_undecodable_byte():
    assert printable(os.fsdecode(b"donn\xe9es.csv")) == "donn\\xe9es.csv"
    assert printable("a\ud800b") == "a\\ud800b"
    assert printable("données é 日本") == "données é 日本"


def test_a_text_output_never_fails_on_a_surrogate(tmp_path):
    atomic.atomic_write_text(tmp_path / "t.txt", "from " + os.fsdecode(b"\xe9t\xe9.csv"))
    assert (tmp_path / "t.txt").read_bytes() == b"from \\xe9t\\xe9.csv"


# -- 4. the drop-in URDF writer decides at load time --------------------------------------
def _origin_of(text: str, joint: str) -> re.Match:
    block = re.search(rf'<joint name="{joint}".*?</joint>', text, re.S)
    m = re.compile(r"<origin [^>]*/>").search(text, block.start(), block.end())
    assert m is not None
    return m


def _variant(cell: Path, tmp_path: Path, kind: str) -> Path:
    text = (cell / "ur10.urdf").read_text()
    m = _origin_of(text, "shoulder_lift")
    decl = '<?xml version="1.0"?>'
    assert text.startswith(decl)
    if kind == "UTF-16":
        data = text.replace(decl, '<?xml version="1.0" encoding="UTF-16"?>').encode("utf-16")
    elif kind == "entity":
        text = text[:m.start()] + "&lift;" + text[m.end():]
        data = text.replace(decl, f"{decl}\n<!DOCTYPE robot [<!ENTITY lift '{m.group()}'>]>"
                            ).encode()
    elif kind == "joint entity":  # the whole <joint> element
        j = re.search(r'<joint name="shoulder_lift".*?</joint>', text, re.S)
        text = text[:j.start()] + "&lift;" + text[j.end():]
        data = text.replace(decl, f"{decl}\n<!DOCTYPE robot [<!ENTITY lift '{j.group()}'>]>"
                            ).encode()
    else:  # two origins
        data = (text[:m.end()] + '\n    <origin xyz="0 0 0.5" rpy="0 0 0" />'
                + text[m.end():]).encode()
    path = tmp_path / f"{kind.replace(' ', '-')}.urdf"
    path.write_bytes(data)
    return path


REASONS = {"UTF-16": "is UTF-16 or UTF-32 encoded, and a drop-in URDF is the source with its "
                     "bytes edited; convert it to UTF-8 first",
           "entity": "joint 'shoulder_lift' of the source URDF {src!r} (or its <origin>) comes "
                     "from an XML entity, which a drop-in URDF cannot edit in place",
           "joint entity": "joint 'shoulder_lift' of the source URDF {src!r} (or its <origin>) "
                           "comes from an XML entity, which a drop-in URDF cannot edit in place",
           "two origins": "joint 'shoulder_lift' of the source URDF {src!r} has 2 <origin> "
                          "elements (a URDF joint has one; poecal reads the first)"}


@pytest.mark.parametrize("kind", sorted(REASONS))
def test_a_urdf_the_writer_cannot_edit_is_refused_before_the_fit(cli, cell, tmp_path,
                                                                 monkeypatch, kind):
    src = _variant(cell, tmp_path, kind)
    poecal.load_urdf(src, "base_link", "tool0")  # a URDF poecal reads
    _no_fit(monkeypatch)
    r = cli("calibrate", src, cell / "poses.csv", "-o", tmp_path / "out.urdf", *CHAIN)
    assert r.code == 2 and len(r.err_lines) == 1, r.err
    head = f"poecal: error: {tmp_path / 'out.urdf'}: -o/--output: "
    reason = REASONS[kind].format(src=str(src))
    if kind == "UTF-16":
        reason = f"the source URDF {str(src)!r} " + reason
    assert r.err_lines[0].startswith(head + reason), r.err
    assert "internal" not in r.err and not (tmp_path / "out.urdf").exists()
    monkeypatch.undo()  # a .yaml output is fine: the writer's problem only
    r = cli("calibrate", src, cell / "poses.csv", "-o", tmp_path / "out.yaml", *CHAIN, "-q")
    assert r.code == 0, r.err


@pytest.mark.parametrize("kind", sorted(REASONS))
def test_convert_and_the_api_refuse_the_same_urdf_in_one_line(cli, cell, tmp_path, kind):
    src = _variant(cell, tmp_path, kind)
    r = cli("convert", src, tmp_path / "out.urdf", *CHAIN)
    assert r.code == 2 and len(r.err_lines) == 1 and "internal" not in r.err, r.err
    assert r.err_lines[0].startswith(f"poecal: error: {tmp_path / 'out.urdf'}: OUT: ")
    model = poecal.load_urdf(src, "base_link", "tool0")
    with pytest.raises(poecal.errors.OutputError) as e:
        poecal.dump_urdf(model, tmp_path / "api.urdf")
    assert "please report" not in str(e.value) and e.value.source == str(src)
    assert not (tmp_path / "api.urdf").exists()


def _calibrated_from(cli, src: Path, cell: Path, out: Path, data: Path | None = None) -> None:
    r = cli("calibrate", src, data or cell / "poses.csv", "-o", out, *CHAIN, "-q")
    assert r.code == 0, r.err
    back = poecal.load_urdf(out, "base_link", "tool0")
    q = poecal.random_configurations(back, 8, np.random.default_rng(1))
    nominal = poecal.load_urdf(src, "base_link", "tool0")
    moved = np.abs(poecal.forward_kinematics(back, q)[:, :3, 3]
                   - poecal.forward_kinematics(nominal, q)[:, :3, 3]).max()
    assert moved > 1e-5  # the calibration is in the file


def test_a_robot_name_and_a_data_name_with_dashes_are_written(cli, cell, tmp_path):
    text = (cell / "ur10.urdf").read_text()
    name = re.search(r'<robot name="([^"]*)"', text).group(1)
    src = tmp_path / "dashes.urdf"
    src.write_text(text.replace(f'<robot name="{name}"', '<robot name="ur---10-"'))
    data = tmp_path / "run--2-.csv"
    data.write_bytes((cell / "poses.csv").read_bytes())
    out = tmp_path / "out.urdf"
    _calibrated_from(cli, src, cell, out, data)
    written = out.read_text()
    comment = re.search(r"<!--(.*?)-->", written, re.S).group(1)
    assert "--" not in comment and "ur- - -10-" in comment and "run- -2-.csv" in comment
    assert ET.fromstring(out.read_bytes()).get("name") == "ur---10-"


def test_an_entity_in_an_origin_attribute_is_edited(cli, cell, tmp_path):
    """``xyz="&z;"``: the attribute's text is in the file, so the value is rewritten."""
    text = (cell / "ur10.urdf").read_text()
    m = _origin_of(text, "shoulder_lift")
    xyz = re.search(r'xyz="([^"]*)"', m.group()).group(1)
    tag = m.group().replace(f'xyz="{xyz}"', 'xyz="&lift;"')
    text = text[:m.start()] + tag + text[m.end():]
    decl = '<?xml version="1.0"?>'
    src = tmp_path / "attr.urdf"
    src.write_text(text.replace(decl, f"{decl}\n<!DOCTYPE robot [<!ENTITY lift '{xyz}'>]>"))
    _calibrated_from(cli, src, cell, tmp_path / "out.urdf")
    assert "&lift;" not in _origin_of((tmp_path / "out.urdf").read_text(), "shoulder_lift"
                                      ).group()


def test_a_latin1_declared_urdf_keeps_its_encoding(cli, cell, tmp_path):
    text = (cell / "ur10.urdf").read_text()
    name = re.search(r'<robot name="([^"]*)"', text).group(1)
    text = text.replace('<?xml version="1.0"?>', '<?xml version="1.0" encoding="ISO-8859-1"?>'
                        ).replace(f'<robot name="{name}"', '<robot name="Müller Ø"')
    src = tmp_path / "latin1.urdf"
    src.write_bytes(text.encode("latin-1"))
    out = tmp_path / "out.urdf"
    _calibrated_from(cli, src, cell, out)
    data = out.read_bytes()
    assert "'Müller Ø'".encode("latin-1") in data.split(b"<robot")[0]
    assert ET.fromstring(data).get("name") == "Müller Ø"


@pytest.mark.parametrize("write", ["dump_any_model", "dump_model"])
def test_an_export_over_the_models_source_urdf_is_refused_by_the_api(cell, tmp_path, write):
    model = poecal.load_model(cell / "cal.yaml")
    out = tmp_path / "x.dh.yaml"
    os.link(cell / "ur10.urdf", out)
    before = (cell / "ur10.urdf").read_bytes()
    with pytest.raises(poecal.errors.OutputError, match=REFUSED):
        (poecal.dump_any_model if write == "dump_any_model" else poecal.io.dump_model)(model,
                                                                                      out)
    assert (cell / "ur10.urdf").read_bytes() == before


def test_an_output_over_a_mesh_the_urdf_names_is_refused(cli, cell, tmp_path, monkeypatch):
    """Meshes by a relative path or a file:// URL (a package:// one needs ROS): a
    drop-in URDF points at them, so no output may replace one."""
    (tmp_path / "meshes").mkdir()
    base, tool = tmp_path / "meshes" / "base.stl", tmp_path / "tool mesh.dae"
    base.write_bytes(b"solid base\n")
    tool.write_bytes(b"<COLLADA/>\n")
    text = (cell / "ur10.urdf").read_text()
    text = text.replace('<link name="base_link" />', '<link name="base_link"><visual><geometry>'
                        '<mesh filename="meshes/base.stl"/></geometry></visual></link>')
    text = text.replace('<link name="tool0" />', '<link name="tool0"><visual><geometry><mesh '
                        'filename="file://' + str(tool).replace(" ", "%20") + '"/></geometry>'
                        '</visual></link>')
    assert text.count("<mesh ") == 2
    src = tmp_path / "robot.urdf"
    src.write_text(text)
    _no_fit(monkeypatch)
    r = cli("calibrate", src, cell / "poses.csv", "-o", tmp_path / "x.yaml", *CHAIN,
            "--report", base)
    assert r.err_lines == [f"poecal: error: {base}: --report: {REFUSED} {str(base)!r}, a mesh "
                           f"the URDF {str(src)!r} refers to; choose a different output path"]
    monkeypatch.undo()
    r = cli("calibrate", src, cell / "poses.csv", "-o", tmp_path / "cal.yaml", *CHAIN, "-q")
    assert r.code == 0, r.err
    r = cli("validate", tmp_path / "cal.yaml", cell / "poses.csv", "--json", tool)
    assert r.err_lines == [f"poecal: error: {tool}: --json: {REFUSED} {str(tool)!r}, a mesh "
                           f"the URDF {str(src)!r} refers to; choose a different output path"]
    assert base.read_bytes() == b"solid base\n" and tool.read_bytes() == b"<COLLADA/>\n"


def test_a_source_urdf_changed_since_is_refused_before_the_fit(cli, cell, tmp_path,
                                                               monkeypatch):
    for name in ("cal.yaml", "ur10.urdf"):
        (tmp_path / name).write_bytes((cell / name).read_bytes())
    with open(tmp_path / "ur10.urdf", "a") as f:
        f.write("<!-- edited -->\n")
    _no_fit(monkeypatch)
    r = cli("calibrate", tmp_path / "cal.yaml", cell / "poses.csv", "-o", tmp_path / "o.urdf")
    assert r.code == 2 and len(r.err_lines) == 1, r.err
    assert r.err_lines[0].startswith(f"poecal: error: {tmp_path / 'ur10.urdf'}: the model came "
                                     "from this URDF, which has changed since"), r.err
    assert not (tmp_path / "o.urdf").exists()
