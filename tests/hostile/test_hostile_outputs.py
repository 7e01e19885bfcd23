"""Hostile output and input plumbing: special files, signals, concurrent runs, pipes, '-'.

Never damage a special file, never hang on a pipe, never leave half an output, and
never remove another run's file (issue 12, section 1).  No test here writes to the
machine's /dev/null unless the code under test has first said it streams there.
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import socket
import stat
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

import poecal
from poecal.cli.context import Outputs
from poecal.cli.demo import demo_robot
from poecal.errors import DataError, ModelError, OutputError
from poecal.io import atomic

ROBOT = demo_robot("ur5")
ROOT = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONPATH": str(ROOT / "src")}


@pytest.fixture(scope="module")
def good(tmp_path_factory) -> Path:
    """model.yaml, data.csv (tracker readings) and joints.csv (joints only)."""
    d = tmp_path_factory.mktemp("good")
    poecal.io.dump_model(ROBOT, d / "model.yaml")
    rng = np.random.default_rng(0)
    q = poecal.random_configurations(ROBOT, 30, rng)
    poecal.io.dump_measurements(poecal.simulate_measurements(ROBOT, q, rng, kind="position"),
                                ROBOT, d / "data.csv")
    names = ",".join(ROBOT.joint_names)
    rows = "\n".join(",".join(repr(float(x)) for x in row) for row in q)
    (d / "joints.csv").write_text(f"{names}\n{rows}\n")
    return d


def _listing(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def _reader(path: Path, got: list[bytes]) -> threading.Thread:
    def read():
        with open(path, "rb") as f:
            got.append(f.read())

    t = threading.Thread(target=read, daemon=True)
    t.start()
    return t


def _writer(path: Path, data: bytes) -> threading.Thread:
    def write():
        with open(path, "wb") as f:
            f.write(data)

    t = threading.Thread(target=write, daemon=True)
    t.start()
    return t


# -- 1. special output files ---------------------------------------------------------
def test_fifo_output_is_written_as_a_stream_and_stays_a_fifo(cli, tmp_path, good):
    fifo = tmp_path / "summary.fifo"
    os.mkfifo(fifo)
    got: list[bytes] = []
    reader = _reader(fifo, got)
    r = cli("validate", good / "model.yaml", good / "data.csv", "--json", fifo)
    reader.join(30)
    assert r.code == 0, r.err
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)  # not replaced by a regular file
    assert json.loads(got[0])["command"] == "validate"
    assert _listing(tmp_path) == ["summary.fifo"]  # no temp file beside it


def test_fifo_output_of_a_failed_run_is_not_unlinked(tmp_path):
    fifo = tmp_path / "out.fifo"
    os.mkfifo(fifo)
    got: list[bytes] = []
    reader = _reader(fifo, got)
    with pytest.raises(DataError), Outputs([]) as out:
        out.add(fifo)
        out.write_text(fifo, "partial\n")
        raise DataError("the work failed after the first output")
    reader.join(10)
    assert got == [b"partial\n"] and stat.S_ISFIFO(os.lstat(fifo).st_mode)


def test_character_device_is_streamed_not_replaced():
    # is_stream first: if it ever said no, the write below would replace /dev/null.
    assert atomic.is_stream(os.devnull)
    before = os.stat(os.devnull)
    assert atomic.atomic_write_text(os.devnull, "discarded\n") == Path(os.devnull)
    after = os.stat(os.devnull)
    assert stat.S_ISCHR(after.st_mode) and after.st_ino == before.st_ino
    assert after.st_rdev == before.st_rdev


def test_descriptor_paths_are_streams_not_resolved(tmp_path):
    # /dev/stdout points (through /proc/self/fd/1) at a pipe or a file: never resolved.
    assert atomic.is_stream("/dev/stdout") and atomic.is_stream("/proc/self/fd/2")
    assert atomic.check_output_path("/dev/stdout") == Path("/dev/stdout")
    assert not atomic.is_stream(tmp_path / "plain.json")


def test_socket_output_is_refused_in_one_line():
    folder = tempfile.mkdtemp(dir="/tmp")  # short: a socket path has at most 107 bytes
    path = os.path.join(folder, "s.sock")
    s = socket.socket(socket.AF_UNIX)
    try:
        s.bind(path)
        with pytest.raises(OutputError, match="is a socket") as e:
            Outputs([]).add(path)
        assert "\n" not in str(e.value) and path in str(e.value)
        with pytest.raises(OutputError, match="is a socket"):
            atomic.atomic_write_text(path, "x")
        assert stat.S_ISSOCK(os.lstat(path).st_mode)  # still there, untouched
    finally:
        s.close()
        os.unlink(path)
        os.rmdir(folder)


# -- 2./3. SIGTERM, Ctrl-C right after the rename, Ctrl-C during start-up -------------
def test_sigterm_mid_run_exits_143_and_leaves_nothing(tmp_path):
    """SIGTERM after the model and the JSON are in place, while the report waits for the
    reader of its FIFO: the run's own files go again, the FIFO stays a FIFO."""
    work = tmp_path / "w"
    work.mkdir()
    rng = np.random.default_rng(1)
    q = poecal.random_configurations(ROBOT, 200, rng)
    poecal.io.dump_measurements(poecal.simulate_measurements(ROBOT, q, rng, kind="position"),
                                ROBOT, work / "data.csv")
    poecal.io.dump_model(ROBOT, work / "model.yaml")
    os.mkfifo(work / "r.html")  # nobody reads it: the run blocks writing its report
    before = _listing(work)
    p = subprocess.Popen([sys.executable, "-m", "poecal", "calibrate", "model.yaml", "data.csv",
                          "-o", "out.yaml", "--json", "s.json", "--report", "r.html"],
                         cwd=work, env=ENV, stderr=subprocess.PIPE, stdout=subprocess.PIPE,
                         text=True)
    deadline = time.monotonic() + 60
    while not (work / "s.json").exists():  # the model and the JSON are written
        assert p.poll() is None and time.monotonic() < deadline, p.communicate()
        time.sleep(0.02)
    assert (work / "out.yaml").exists()
    time.sleep(0.2)
    assert p.poll() is None, p.communicate()
    p.send_signal(signal.SIGTERM)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 143, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("poecal: error: terminated (SIGTERM); ")
    assert _listing(work) == before, err  # no model, no JSON, no .out.yaml.XXXX.tmp
    assert stat.S_ISFIFO(os.stat(work / "r.html").st_mode)


@pytest.mark.parametrize("entry", ["-m", "console"])
def test_ctrl_c_during_start_up_imports_is_one_line(entry):
    """SIGINT while numpy is being imported: the start-up handler, not a traceback."""
    cmd = ([sys.executable, "-X", "importtime", "-m", "poecal", "--version"] if entry == "-m"
           else [sys.executable, "-X", "importtime", "-c",
                 "import sys, poecal_cli; sys.exit(poecal_cli.main())", "--version"])
    p = subprocess.Popen(cmd, env=ENV, stderr=subprocess.PIPE, stdout=subprocess.PIPE,
                         text=True)
    for line in p.stderr:  # import times arrive as each import completes
        if "numpy" in line:
            p.send_signal(signal.SIGINT)
            break
    rest = p.stderr.read()
    p.wait(30)
    lines = [ln for ln in rest.splitlines() if not ln.startswith("import time:")]
    assert p.returncode == 130, rest
    assert lines == ["poecal: error: interrupted; no output was written"]


def test_ctrl_c_just_after_the_rename_removes_the_new_model(cli, tmp_path, good, monkeypatch):
    """The rename completed, the interrupt came before the writer returned."""
    real = os.replace

    def replace_then_interrupt(src, dst):
        real(src, dst)
        if str(dst).endswith("out.yaml"):
            raise KeyboardInterrupt

    monkeypatch.setattr(atomic.os, "replace", replace_then_interrupt)
    r = cli("calibrate", good / "model.yaml", good / "data.csv", "-o", tmp_path / "out.yaml")
    assert r.code == 130
    assert r.err_lines == [f"poecal: error: interrupted; removed {tmp_path / 'out.yaml'}"]
    assert _listing(tmp_path) == []


def test_interrupt_after_replacing_an_existing_file_says_it_was_kept(cli, tmp_path, good,
                                                                     monkeypatch):
    (tmp_path / "out.yaml").write_text("old model\n")
    real = os.replace

    def replace_then_interrupt(src, dst):
        real(src, dst)
        raise KeyboardInterrupt

    monkeypatch.setattr(atomic.os, "replace", replace_then_interrupt)
    r = cli("calibrate", good / "model.yaml", good / "data.csv", "-o", tmp_path / "out.yaml")
    assert r.code == 130
    assert r.err_lines == ["poecal: error: interrupted; already replaced (kept): "
                           f"{tmp_path / 'out.yaml'}"]
    assert poecal.load_model(tmp_path / "out.yaml").n_joints == 6


# -- 4. concurrent runs --------------------------------------------------------------
def test_cleanup_never_removes_a_file_another_run_wrote(tmp_path):
    """Run A writes out.yaml, run B replaces it, A fails: B's file stays."""
    target = tmp_path / "out.yaml"
    with pytest.raises(DataError), Outputs([]) as a:
        a.add(target)
        a.write_text(target, "run A\n")
        with Outputs([]) as b:  # the other run, finishing inside A's lifetime
            b.add(target)
        atomic.atomic_write_text(target, "run B\n")  # B's write, outside A's journal
        raise DataError("run A fails")
    assert target.read_text() == "run B\n"
    assert _listing(tmp_path) == ["out.yaml"]


def test_a_run_warns_when_its_output_was_replaced_by_another_process(tmp_path, capsys):
    target = tmp_path / "s.json"
    with Outputs([]) as out:
        out.add(target)
        out.write_text(target, "{}\n")
        atomic.atomic_write_text(target, "[]\n")  # someone else, without the lock
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"poecal: warning: {target}: replaced by another process after this run "
                   "wrote it; these are not this run's outputs"]


def test_two_processes_write_their_output_sets_one_after_the_other(tmp_path):
    """The folder lock: a second writer waits until the first has finished its set."""
    code = ("import sys, time; from poecal.io.atomic import lock_folders\n"
            "with lock_folders([sys.argv[1]]):\n    print('locked', flush=True)\n")
    with atomic.lock_folders([tmp_path]):
        p = subprocess.Popen([sys.executable, "-c", code, str(tmp_path)], env=ENV,
                             stdout=subprocess.PIPE, text=True)
        time.sleep(2.0)
        assert p.poll() is None  # still waiting for the lock
    out, _ = p.communicate(timeout=60)
    assert out == "locked\n" and p.returncode == 0


def test_two_concurrent_calibrations_leave_one_runs_set(tmp_path, good):
    """-o, --json and --report of two concurrent runs: all three from the same run."""
    rng = np.random.default_rng(7)
    q = poecal.random_configurations(ROBOT, 30, rng)
    other = poecal.perturb_model(ROBOT, rng, poecal.Perturbation(position_m=1e-3))
    poecal.io.dump_measurements(poecal.simulate_measurements(other, q, rng, kind="position"),
                                ROBOT, tmp_path / "b.csv")
    (tmp_path / "a.csv").write_bytes((good / "data.csv").read_bytes())
    poecal.io.dump_model(ROBOT, tmp_path / "model.yaml")

    def start(data: str, out: str, *extra: str) -> subprocess.Popen:
        return subprocess.Popen([sys.executable, "-m", "poecal", "calibrate", "model.yaml",
                                 data, "-o", out, "-q", *extra], cwd=tmp_path, env=ENV,
                                stderr=subprocess.PIPE, text=True)

    alone = [start(d, f"{d}.yaml") for d in ("a.csv", "b.csv")]  # each run's own model
    assert [p.wait(120) for p in alone] == [0, 0]
    runs = [start(d, "out.yaml", "--json", "s.json", "--report", "r.html")
            for d in ("a.csv", "b.csv")]
    assert [p.wait(120) for p in runs] == [0, 0], [p.stderr.read() for p in runs]
    data = [i["path"] for i in json.loads((tmp_path / "s.json").read_text())["inputs"]
            if i["role"] == "data"][0]
    name = Path(data).name
    assert (tmp_path / "out.yaml").read_text() == (tmp_path / f"{name}.yaml").read_text()
    html = (tmp_path / "r.html").read_text()
    assert name in html and ({"a.csv", "b.csv"} - {name}).pop() not in html
    assert sorted(_listing(tmp_path)) == sorted(["a.csv", "b.csv", "a.csv.yaml", "b.csv.yaml",
                                                 "model.yaml", "out.yaml", "s.json", "r.html"])


# -- 5. inputs read once -------------------------------------------------------------
def test_fifo_input_with_json_does_not_hang_and_hashes_what_was_read(tmp_path, good):
    fifo = tmp_path / "data.fifo"
    os.mkfifo(fifo)
    data = (good / "data.csv").read_bytes()
    writer = _writer(fifo, data)
    r = subprocess.run([sys.executable, "-m", "poecal", "validate", str(good / "model.yaml"),
                        str(fifo), "--json", str(tmp_path / "s.json")], env=ENV,
                       capture_output=True, text=True, timeout=120)
    writer.join(10)
    assert r.returncode == 0, r.stderr
    rec = [i for i in json.loads((tmp_path / "s.json").read_text())["inputs"]
           if i["role"] == "data"]
    assert rec == [{"role": "data", "path": str(fifo), "sha256": hashlib.sha256(data).hexdigest()}]


def test_a_joints_or_data_fifo_is_read_once_for_both_tries(tmp_path, good):
    """analyze reads DATA as measurements, else as joints: from a pipe, one read."""
    fifo = tmp_path / "plan.fifo"
    os.mkfifo(fifo)
    writer = _writer(fifo, (good / "joints.csv").read_bytes())
    r = subprocess.run([sys.executable, "-m", "poecal", "analyze", str(good / "model.yaml"),
                        str(fifo)], env=ENV, capture_output=True, text=True, timeout=120)
    writer.join(10)
    assert r.returncode == 0, r.stderr
    assert "joints only, read as a plan of 30 configurations" in r.stdout


def test_stdin_input(tmp_path, good):
    data = (good / "data.csv").read_bytes()
    r = subprocess.run([sys.executable, "-m", "poecal", "validate", str(good / "model.yaml"),
                        "-", "--json", str(tmp_path / "s.json")], env=ENV, input=data,
                       capture_output=True, timeout=120)
    assert r.returncode == 0, r.stderr
    rec = json.loads((tmp_path / "s.json").read_text())["inputs"]
    assert rec[1] == {"role": "data", "path": "<stdin>",
                      "sha256": hashlib.sha256(data).hexdigest()}
    model = (good / "model.yaml").read_bytes()  # a model from stdin, YAML by content
    r = subprocess.run([sys.executable, "-m", "poecal", "validate", "-", str(good / "data.csv")],
                       env=ENV, input=model, capture_output=True, timeout=120)
    assert r.returncode == 0, r.stderr


def test_only_one_input_can_be_stdin(cli, good):
    r = cli("validate", "-", "-")
    assert r.code == 2
    assert r.err_lines == ["poecal: error: -: '-' (standard input) is given for model and "
                           "data; only one input can be read from standard input"]


# -- 6. outputs checked before any work ----------------------------------------------
BAD_OUTPUTS = {
    "simulate": ["simulate", "{model}", "-o", "{nope}/d.csv"],
    "simulate --truth": ["simulate", "{model}", "-o", "{tmp}/d.csv", "--truth", "{tmp}/t.txt"],
    "calibrate -o": ["calibrate", "{model}", "{data}", "-o", "{tmp}/out.txt"],
    "calibrate --json": ["calibrate", "{model}", "{data}", "-o", "{tmp}/o.yaml", "--json",
                         "{nope}/s.json"],
    "calibrate --report": ["calibrate", "{model}", "{data}", "-o", "{tmp}/o.yaml", "--report",
                           "{nope}/r.html"],
    "validate": ["validate", "{model}", "{data}", "--json", "{nope}/s.json"],
    "analyze": ["analyze", "{model}", "{data}", "--json", "{nope}/s.json"],
    "plan": ["plan", "{model}", "-n", "8", "-o", "{nope}/p.csv"],
    "plan --json": ["plan", "{model}", "-n", "8", "-o", "{tmp}/p.csv", "--json", "{nope}/s"],
    "compensate": ["compensate", "{model}", "{joints}", "--nominal", "{model}", "-o",
                   "{nope}/c.csv"],
    "convert": ["convert", "{model}", "{tmp}/out.txt"],
    "fk": ["fk", "{model}", "{joints}", "-o", "{nope}/p.csv"],
    "join": ["join", "{model}", "{data}", "{joints}", "--by", "order", "-o", "{nope}/d.csv"],
    "two stdouts": ["calibrate", "{model}", "{data}", "-o", "-", "--json", "-"],
}


@pytest.mark.parametrize("case", sorted(BAD_OUTPUTS))
def test_bad_output_fails_before_any_input_is_read(cli, tmp_path, good, monkeypatch, case):
    def must_not_run(*a, **kw):
        raise AssertionError("an input was read before the outputs were checked")

    monkeypatch.setattr(poecal.cli.options.ModelSource, "load", must_not_run)
    monkeypatch.setattr(poecal.cli.context, "read_input", must_not_run)
    fill = {"model": good / "model.yaml", "data": good / "data.csv",
            "joints": good / "joints.csv", "tmp": tmp_path, "nope": tmp_path / "nope"}
    r = cli(*[a.format(**fill) for a in BAD_OUTPUTS[case]])
    assert r.code == 2, r.err
    assert len(r.err_lines) == 1 and r.err_lines[0].startswith("poecal: error: ")
    assert _listing(tmp_path) == []


def test_demo_output_folder_checked_before_the_simulation(cli, tmp_path, monkeypatch):
    monkeypatch.setattr(poecal, "simulate_calibration", lambda *a, **kw: 1 / 0)
    (tmp_path / "file").write_text("x")
    r = cli("demo", "-o", tmp_path / "file")
    assert r.code == 2 and r.err_lines == [f"poecal: error: {tmp_path / 'file'}: exists and "
                                           "is not a folder"]


# -- 7. '-' is standard output -------------------------------------------------------
def test_dash_model_output_is_yaml_on_stdout_and_lines_go_to_stderr(cli, tmp_path, good):
    r = cli("calibrate", good / "model.yaml", good / "data.csv", "-o", "-", "--json",
            tmp_path / "s.json")
    assert r.code == 0, r.err
    doc = yaml.safe_load(r.out)
    assert doc["poecal"] == 1 and len(doc["joints"]) == 6
    assert "calibrated" in r.err and "wrote standard output" in r.err
    assert _listing(tmp_path) == ["s.json"]  # no file named '-'


def test_dash_json_is_stdout_in_every_command(cli, tmp_path, good):
    r = cli("validate", good / "model.yaml", good / "data.csv", "--json", "-")
    assert r.code == 0, r.err
    assert json.loads(r.out)["command"] == "validate"
    r = cli("convert", good / "model.yaml", "-")
    assert r.code == 0, r.err
    assert yaml.safe_load(r.out)["name"] == ROBOT.name
    assert not Path("-").exists()


# -- 8. closed stdout, broken pipe ---------------------------------------------------
def test_closed_stdout_is_one_line_and_status_2(good):
    r = subprocess.run([sys.executable, "-m", "poecal", "fk", str(good / "model.yaml"),
                        str(good / "joints.csv")], env=ENV, stderr=subprocess.PIPE,
                       text=True, timeout=120, preexec_fn=lambda: os.close(1))
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [
        "poecal: error: standard output is closed; redirect it instead (e.g. >/dev/null)"]


def test_broken_pipe_exits_quietly_with_141(tmp_path):
    rng = np.random.default_rng(3)
    q = poecal.random_configurations(ROBOT, 200, rng)
    names = ",".join(ROBOT.joint_names)
    rows = "\n".join(",".join(f"{x:.6f}" for x in row) for row in q)
    (tmp_path / "j.csv").write_text(f"{names}\n{rows}\n")
    poecal.io.dump_model(ROBOT, tmp_path / "m.yaml")
    p = subprocess.Popen([sys.executable, "-m", "poecal", "fk", "m.yaml", "j.csv"],
                         cwd=tmp_path, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.close()  # the reader is gone before the output comes (`| head -0`)
    err = p.stderr.read()
    assert p.wait(60) == 141, err
    assert err == b""


# -- 9./10. one line, symbolic link loops, invalid UTF-8 -----------------------------
def test_file_name_with_a_newline_is_escaped(cli, tmp_path, good):
    r = cli("validate", good / "model.yaml", tmp_path / "bad\nname.csv")
    assert r.code == 2
    assert r.err_lines == [f"poecal: error: {tmp_path}/bad\\nname.csv: file not found"]


def test_symlink_loop_is_named(cli, tmp_path, good):
    os.symlink(tmp_path / "b.csv", tmp_path / "a.csv")
    os.symlink(tmp_path / "a.csv", tmp_path / "b.csv")
    with pytest.raises(DataError, match="symbolic link loop"):
        poecal.load_measurements(tmp_path / "a.csv", ROBOT)
    r = cli("validate", good / "model.yaml", tmp_path / "a.csv")
    assert r.code == 2 and "symbolic link loop" in r.err and "not found" not in r.err
    os.symlink(tmp_path / "n.yaml", tmp_path / "m.yaml")
    os.symlink(tmp_path / "m.yaml", tmp_path / "n.yaml")
    with pytest.raises(ModelError, match="symbolic link loop"):
        poecal.load_any_model(tmp_path / "m.yaml")
    r = cli("validate", tmp_path / "m.yaml", good / "data.csv")
    assert r.code == 2 and "symbolic link loop" in r.err


def test_invalid_utf8_gives_the_line_and_column(tmp_path, good):
    lines = (good / "data.csv").read_bytes().split(b"\n")
    lines[4] = b"0.1,\xff" + lines[4][5:]
    (tmp_path / "d.csv").write_bytes(b"\n".join(lines))
    with pytest.raises(DataError) as e:
        poecal.load_measurements(tmp_path / "d.csv", ROBOT)
    msg = str(e.value)
    assert msg.startswith(f"{tmp_path / 'd.csv'}: line 5: not valid UTF-8 text: byte 0xff")
    assert "(column 5," in msg and "\n" not in msg


# -- 11. a failed demo leaves no empty folder ----------------------------------------
def test_failed_demo_removes_the_folder_it_created(cli, tmp_path, monkeypatch):
    def boom(*a, **kw):
        raise KeyboardInterrupt

    monkeypatch.setattr(poecal, "simulate_calibration", boom)
    r = cli("demo", "-o", tmp_path / "new" / "out")
    assert r.code == 130
    assert _listing(tmp_path) == []
    (tmp_path / "kept").mkdir()
    r = cli("demo", "-o", tmp_path / "kept")
    assert r.code == 130 and _listing(tmp_path) == ["kept"]
