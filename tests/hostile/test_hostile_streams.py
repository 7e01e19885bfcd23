"""Hostile outputs, second round: models to FIFOs and devices, standard output through a pipe,
signals after the outputs are in place, names as given, long names, URDFs from pipes.

Issue 12, red-team findings on section 1.  No test writes under /dev: FIFOs and
character devices are made under ``tmp_path``.
"""

from __future__ import annotations

import dataclasses
import json
import os
import stat
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
import yaml

import poecal
import poecal.report
from poecal.cli.context import Outputs, cleanup_note
from poecal.cli.demo import demo_robot
from poecal.errors import DataError, OutputError, Terminated
from poecal.io import atomic
from poecal.kinematics.joint_errors import JointErrors

ROBOT = demo_robot("ur5")
ROOT = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
LINKS = ("--base-link", "base_link", "--tip-link", "tool0", "--marker-links", "smr1,smr2,smr3")


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> Path:
    """model.yaml and data.csv (30 poses of tracker readings) of the demo UR5."""
    d = tmp_path_factory.mktemp("streams")
    poecal.io.dump_model(ROBOT, d / "model.yaml")
    rng = np.random.default_rng(0)
    q = poecal.random_configurations(ROBOT, 30, rng)
    poecal.io.dump_measurements(poecal.simulate_measurements(ROBOT, q, rng, kind="position"),
                                ROBOT, d / "data.csv")
    return d


def _reader(path: Path, got: list[bytes]) -> threading.Thread:
    def read():
        with open(path, "rb") as f:
            got.append(f.read())

    t = threading.Thread(target=read, daemon=True)
    t.start()
    return t


def _poecal(*args, cwd: Path, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "poecal", *map(str, args)], cwd=cwd, env=ENV,
                          capture_output=True, timeout=120, **kw)


# -- 1. a model output that is a FIFO or a character device --------------------------
MODEL_TO_FIFO = {
    "convert-yaml": ("convert", "builtin:ur10", "F.yaml"),
    "convert-urdf": ("convert", "builtin:ur10", "F.urdf"),
    "calibrate": ("calibrate", "{d}/model.yaml", "{d}/data.csv", "-o", "F.yaml"),
    "simulate-truth": ("simulate", "builtin:ur10", "-o", "s.csv", "--truth", "F.yaml",
                       "--poses", "20"),
}


@pytest.mark.parametrize("case", sorted(MODEL_TO_FIFO))
def test_model_output_to_a_fifo_is_written_once_not_read_back(tmp_path, files, case):
    args = [a.format(d=files) for a in MODEL_TO_FIFO[case]]
    fifo = tmp_path / next(a for a in args if a.startswith("F."))
    os.mkfifo(fifo)
    got: list[bytes] = []
    reader = _reader(fifo, got)
    r = _poecal(*args, "-q", cwd=tmp_path)  # reopening the FIFO to check it would hang here
    reader.join(30)
    assert r.returncode == 0, r.stderr
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    text = got[0]
    if fifo.suffix == ".urdf":
        back = poecal.load_urdf(text, "base_link", "tool0")
        assert back.n_joints == 6
    else:
        assert yaml.safe_load(text)["poecal"] == 1
    if case == "simulate-truth":
        assert (tmp_path / "s.csv").stat().st_size > 0


def test_model_output_to_a_character_device_is_streamed(tmp_path):
    dev = tmp_path / "null.yaml"
    try:
        os.mknod(dev, 0o666 | stat.S_IFCHR, os.makedev(1, 3))
    except (PermissionError, AttributeError):
        pytest.skip("cannot make a character device here (not root)")
    r = _poecal("simulate", "builtin:ur10", "-o", "s.csv", "--truth", dev.name, "--poses",
                "20", "-q", cwd=tmp_path)
    assert r.returncode == 0, r.stderr  # was "null.yaml: file is empty", status 2
    assert r.stderr == b""
    assert stat.S_ISCHR(os.lstat(dev).st_mode) and os.lstat(dev).st_rdev == os.makedev(1, 3)
    assert (tmp_path / "s.csv").stat().st_size > 0  # kept, not removed by a cleanup


# -- 2. a model that would not read back is never written ----------------------------
def _absurd_model() -> poecal.RobotModel:
    c = np.zeros(ROBOT.n_joints)
    c[1] = -2.2e24  # what a fit with --gravity 1e-30,0,0 gives
    return ROBOT.replace(joint_errors=JointErrors(c, np.zeros((ROBOT.n_joints, 4))))


def test_a_model_that_would_not_read_back_leaves_the_old_file(tmp_path):
    x = tmp_path / "x.yaml"
    poecal.io.dump_model(ROBOT, x)
    before = x.read_bytes()
    with pytest.raises(OutputError) as e:
        poecal.dump_any_model(_absurd_model(), x)
    msg = str(e.value)
    assert msg.startswith(f"{x}: cannot write this model, it would not read back: "
                          f"joint_errors.joints.{ROBOT.joint_names[1]}.compliance: -2.2e+24 is "
                          "too large to be a physical value")
    assert msg.endswith("nothing was written (a file already there is unchanged)")
    assert x.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.yaml"]  # no temp file


def test_cli_failed_model_write_keeps_the_existing_output(cli, tmp_path, files, monkeypatch):
    x = tmp_path / "x.yaml"
    poecal.io.dump_model(ROBOT, x)
    before = x.read_bytes()
    real = poecal.calibrate

    def absurd_fit(*a, **kw):  # a fit that ends at a value no model file takes
        return dataclasses.replace(real(*a, **kw), model=_absurd_model())

    monkeypatch.setattr(poecal, "calibrate", absurd_fit)
    r = cli("calibrate", files / "model.yaml", files / "data.csv", "-o", x, "--json",
            tmp_path / "s.json", "-q")
    assert r.code == 2
    assert r.err_lines == [f"poecal: error: {x}: cannot write this model, it would not read "
                           f"back: joint_errors.joints.{ROBOT.joint_names[1]}.compliance: "
                           "-2.2e+24 is too large to be a physical value (a model takes numbers "
                           "up to 1e+09 in magnitude); nothing was written (a file already "
                           "there is unchanged)"]  # was "...; already replaced (kept): x.yaml"
    assert x.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.yaml"]


# -- 3. standard output through a pipe -----------------------------------------------
def test_stdout_to_a_pipe_is_written_in_full(tmp_path):
    r = _poecal("simulate", "builtin:ur10", "-o", "-", "--poses", "3000", cwd=tmp_path)
    f = _poecal("simulate", "builtin:ur10", "-o", "f.csv", "--poses", "3000", "-q",
                cwd=tmp_path)
    assert r.returncode == 0 and f.returncode == 0, r.stderr
    assert len(r.stdout) > 65536 and r.stdout == (tmp_path / "f.csv").read_bytes()
    assert b"to standard output; nominal error" in r.stderr  # not "to -"


STOPPED_READER = {
    "simulate -o -": ("simulate", "builtin:ur10", "-o", "-", "--poses", "3000"),
    "fk": ("fk", "builtin:ur10", "{d}/j.csv"),  # its default output is standard output
    "fk -o -": ("fk", "builtin:ur10", "{d}/j.csv", "-o", "-"),
}


@pytest.mark.parametrize("case", sorted(STOPPED_READER))
def test_stdout_reader_that_stops_early_ends_the_run_with_141(tmp_path_factory, case):
    d = tmp_path_factory.mktemp("joints")
    ur10 = poecal.robots.load("ur10")
    q = poecal.random_configurations(ur10, 20000, np.random.default_rng(0))
    rows = "\n".join(",".join(f"{x:.6f}" for x in row) for row in q)
    (d / "j.csv").write_text(",".join(ur10.joint_names) + "\n" + rows + "\n")
    run = tmp_path_factory.mktemp("run")
    p = subprocess.Popen([sys.executable, "-m", "poecal",
                          *(a.format(d=d) for a in STOPPED_READER[case])], cwd=run, env=ENV,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert len(p.stdout.read(10)) == 10  # the first bytes, then the reader goes away
    p.stdout.close()
    err = p.stderr.read()
    assert p.wait(60) == 141, err  # was 0, "wrote ... to -", the output cut at 64 KiB
    assert err == b""
    assert os.listdir(run) == []


def test_short_writes_are_continued():
    r, w = os.pipe()
    data = bytes(range(256)) * 2000  # 512 KB: several pipe buffers
    got = bytearray()

    def read():
        while chunk := os.read(r, 7000):
            got.extend(chunk)

    t = threading.Thread(target=read, daemon=True)
    t.start()
    started = []
    atomic.write_all(w, data, lambda: started.append(True))
    os.close(w)
    t.join(10)
    os.close(r)
    assert bytes(got) == data and started == [True]


# -- 4. a signal once the outputs are in place, or after another process replaced one -
def test_sigterm_after_the_outputs_are_written_says_so(cli, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "o").mkdir()

    def late(*a, **kw):  # the session has closed: the outputs are in place
        raise Terminated()

    monkeypatch.setattr(poecal, "validate", late)
    r = cli("simulate", "builtin:ur10", "-o", "o/s.csv", "--truth", "o/t.yaml", "--poses", "30")
    assert r.code == 143
    assert r.err_lines == ["poecal: error: terminated (SIGTERM) after the outputs were "
                           "written: o/s.csv, o/t.yaml"]  # was "no output was written"
    assert sorted(os.listdir(tmp_path / "o")) == ["s.csv", "t.yaml"]
    assert yaml.safe_load((tmp_path / "o" / "t.yaml").read_text())["poecal"] == 1


def test_sigterm_after_another_process_replaced_an_output(cli, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    real = poecal.dump_any_model

    def replaced_then_terminated(model, path, **kw):
        other = tmp_path / ".other"
        other.write_text("another run's file\n")
        os.replace(other, tmp_path / "s.csv")  # another process, between the two outputs
        real(model, path, **kw)
        raise Terminated()

    monkeypatch.setattr(poecal, "dump_any_model", replaced_then_terminated)
    r = cli("simulate", "builtin:ur10", "-o", "s.csv", "--truth", "t.yaml", "--poses", "30")
    assert r.code == 143
    assert r.err_lines == ["poecal: error: terminated (SIGTERM); removed t.yaml; replaced by "
                           "another process since this run wrote it (left alone): s.csv"]
    assert (tmp_path / "s.csv").read_text() == "another run's file\n"
    assert sorted(os.listdir(tmp_path)) == ["s.csv"]


def _cut_after_the_first_bytes(stop: type[BaseException]):
    def write_all(fd, data, started=None):
        os.write(fd, data[:100])
        if started is not None:
            started()
        raise stop()

    return write_all


def test_interrupted_fifo_output_says_it_was_cut_short(cli, tmp_path, files, monkeypatch):
    fifo = tmp_path / "s.json"
    os.mkfifo(fifo)
    got: list[bytes] = []
    reader = _reader(fifo, got)
    monkeypatch.setattr(atomic, "write_all", _cut_after_the_first_bytes(Terminated))
    r = cli("validate", files / "model.yaml", files / "data.csv", "--json", fifo)
    reader.join(30)
    assert r.code == 143
    assert r.err_lines == [f"poecal: error: terminated (SIGTERM); the output to the FIFO {fifo} "
                           "was cut short"]
    assert len(got[0]) == 100


def test_interrupted_stdout_says_it_was_cut_short(tmp_path, monkeypatch):
    monkeypatch.setattr(atomic, "write_all", _cut_after_the_first_bytes(KeyboardInterrupt))
    with open(tmp_path / "stdout", "w") as f:
        monkeypatch.setattr(sys, "stdout", f)
        with pytest.raises(KeyboardInterrupt) as e, Outputs([]) as out:
            out.add("-")
            out.write_text("-", "x" * 1000)
    assert cleanup_note(e.value) == "the output to standard output was cut short"
    assert (tmp_path / "stdout").read_text() == "x" * 100


def test_interrupt_before_a_stream_sent_anything_says_nothing_was_written(tmp_path,
                                                                          monkeypatch):
    def nothing_sent(fd, data, started=None):
        raise KeyboardInterrupt()

    monkeypatch.setattr(atomic, "write_all", nothing_sent)
    fifo = tmp_path / "f.txt"
    os.mkfifo(fifo)
    reader = _reader(fifo, [])
    with pytest.raises(KeyboardInterrupt) as e, Outputs([]) as out:
        out.add(fifo)
        out.write_text(fifo, "x" * 1000)
    reader.join(10)
    assert cleanup_note(e.value) is None  # main() then says "no output was written"


# -- 5. paths as the user gave them ---------------------------------------------------
def test_cleanup_names_outputs_as_the_user_gave_them(cli, tmp_path, files, monkeypatch):
    monkeypatch.chdir(tmp_path)

    def broken(summary):
        raise DataError("the summary failed", source="s.json")

    monkeypatch.setattr(poecal.report, "json_text", broken)
    r = cli("calibrate", files / "model.yaml", files / "data.csv", "-o", "c.yaml", "--json",
            "s.json", "-q")
    assert r.code == 2
    assert r.err_lines == ["poecal: error: s.json: the summary failed; removed c.yaml"]  # was
    assert os.listdir(tmp_path) == []  # "removed /tmp/.../c.yaml"


def test_replaced_output_warning_names_the_output_as_given(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    with Outputs([]) as out:
        out.add("a.txt")
        out.write_text("a.txt", "mine\n")
        (tmp_path / "b").write_text("theirs\n")
        os.replace(tmp_path / "b", tmp_path / "a.txt")
    assert capsys.readouterr().err == ("poecal: warning: a.txt: replaced by another process "
                                       "after this run wrote it; these are not this run's "
                                       "outputs\n")


# -- 7. any name the file system accepts ---------------------------------------------
@pytest.mark.parametrize("length", [250, 255])
def test_a_long_legal_name_can_be_written(cli, tmp_path, length):
    name = "a" * (length - 5) + ".yaml"
    r = cli("convert", "builtin:ur10", tmp_path / name, "-q")
    assert r.code == 0, r.err  # was "cannot write in folder: File name too long"
    assert os.listdir(tmp_path) == [name]
    assert poecal.load_any_model(tmp_path / name).n_joints == 6


def test_temp_files_keep_a_short_prefix_of_the_name(tmp_path, monkeypatch):
    seen = []
    real = atomic.tempfile.mkstemp

    def spy(**kw):
        seen.append(kw["prefix"])
        return real(**kw)

    monkeypatch.setattr(atomic.tempfile, "mkstemp", spy)
    atomic.atomic_write_text(tmp_path / ("é" * 120 + ".txt"), "x")  # 244 bytes in UTF-8
    assert seen == ["." + "é" * 32 + "."]


# -- 6. a model whose URDF came from standard input or a pipe ------------------------
@pytest.fixture(scope="module")
def ur10(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("ur10")
    from poecal.cli.main import main

    assert main(["convert", "builtin:ur10", str(d / "ur10.urdf"), "-q"]) == 0
    assert main(["simulate", "builtin:ur10", "-o", str(d / "d.csv"), "--poses", "40", "--seed",
                 "2", "-q"]) == 0
    return d


def _fk_equal(a: Path, b: Path) -> None:
    m1 = poecal.load_urdf(a, "base_link", "tool0")
    m2 = poecal.load_urdf(b, "base_link", "tool0")
    q = poecal.random_configurations(m1, 10, np.random.default_rng(0))
    np.testing.assert_allclose(poecal.forward_kinematics(m1, q), poecal.forward_kinematics(m2, q),
                               atol=1e-12)


def test_urdf_from_stdin_is_kept_in_the_model_and_converts_to_the_dropin(cli, tmp_path, ur10):
    urdf = (ur10 / "ur10.urdf").read_bytes()
    r = _poecal("calibrate", "-", ur10 / "d.csv", "-o", "cal.yaml", *LINKS, "-q", cwd=tmp_path,
                input=urdf)
    assert r.returncode == 0, r.stderr
    doc = yaml.safe_load((tmp_path / "cal.yaml").read_text())
    assert "file" not in doc["urdf"] and doc["urdf"]["text"].encode() == urdf
    r = cli("convert", tmp_path / "cal.yaml", tmp_path / "again.urdf", "-q")
    assert r.code == 0, r.err  # was "<urdf string>: the model came from this URDF, which ..."
    assert cli("calibrate", ur10 / "ur10.urdf", ur10 / "d.csv", "-o", tmp_path / "cal.urdf",
               *LINKS, "-q").code == 0
    _fk_equal(tmp_path / "cal.urdf", tmp_path / "again.urdf")
    body = (tmp_path / "again.urdf").read_bytes().split(b"-->\n", 1)[1]
    assert body == (tmp_path / "cal.urdf").read_bytes().split(b"-->\n", 1)[1]


def test_urdf_from_a_fifo_records_no_path(tmp_path, ur10):
    fifo = tmp_path / "robot.urdf"
    os.mkfifo(fifo)

    def feed():
        with open(fifo, "wb") as f:
            f.write((ur10 / "ur10.urdf").read_bytes())

    t = threading.Thread(target=feed, daemon=True)
    t.start()
    r = _poecal("convert", fifo.name, "m.yaml", *LINKS, "-q", cwd=tmp_path)
    t.join(10)
    assert r.returncode == 0, r.stderr
    u = yaml.safe_load((tmp_path / "m.yaml").read_text())["urdf"]
    assert "file" not in u and u["text"].startswith("<?xml")  # was file: robot.urdf (a FIFO)
    r = _poecal("convert", "m.yaml", "m.urdf", "-q", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    _fk_equal(ur10 / "ur10.urdf", tmp_path / "m.urdf")


def test_urdf_text_round_trips_and_an_edited_text_is_refused(tmp_path, ur10):
    m = poecal.load_urdf((ur10 / "ur10.urdf").read_bytes(), "base_link", "tool0",
                         marker_links=["smr1"])
    poecal.io.dump_model(m, tmp_path / "m.json")
    back = poecal.io.load_model(tmp_path / "m.json")
    assert back.urdf.path is None and back.urdf.text == (ur10 / "ur10.urdf").read_bytes()
    assert back.urdf.marker_links == ("smr1",)
    text = tmp_path / "m.yaml"
    doc = json.loads((tmp_path / "m.json").read_text())
    doc["urdf"]["text"] = doc["urdf"]["text"].replace("tool0", "tool9", 1)
    text.write_text(yaml.safe_dump(doc))
    with pytest.raises(poecal.ModelError, match=r"m\.yaml: urdf\.text: does not match "
                                                r"urdf\.sha256"):
        poecal.io.load_model(text)
    doc["urdf"]["file"] = "x.urdf"
    text.write_text(yaml.safe_dump(doc))
    with pytest.raises(poecal.ModelError, match="give file .* or text .*, not both"):
        poecal.io.load_model(text)


def test_folder_messages_name_the_folder_as_given(cli, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = cli("convert", "builtin:ur10", "nope/m.yaml")
    assert r.err_lines == ["poecal: error: nope/m.yaml: output folder 'nope' does not exist"]

    def deny(*a, **k):
        raise PermissionError(13, "Permission denied")

    (tmp_path / "out").mkdir()
    monkeypatch.setattr(atomic.tempfile, "mkstemp", deny)
    r = cli("convert", "builtin:ur10", "out/m.yaml")
    assert r.err_lines == ["poecal: error: out/m.yaml: cannot write in folder 'out': "
                           "Permission denied"]  # was the absolute path of 'out'
