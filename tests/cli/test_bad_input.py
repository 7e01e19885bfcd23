"""Bad input never costs data and never gets a traceback: one test per row of the
bad-input table (docs/bad-input.md).

Each case runs a command on a folder of inputs and checks: the exit status (2, or
130 on interrupt), exactly one ``poecal: error: ...`` line on stderr naming the
file, the inputs byte for byte unchanged, and no output or temp file left.
"""

from __future__ import annotations

import csv
import hashlib
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml

import poecal
from poecal.cli.demo import demo_robot

ROBOT = demo_robot("ur5")


@pytest.fixture(scope="module")
def good(tmp_path_factory) -> Path:
    """A folder with a good model (model.yaml) and tracker data (data.csv)."""
    d = tmp_path_factory.mktemp("good")
    poecal.io.dump_model(ROBOT, d / "model.yaml")
    rng = np.random.default_rng(0)
    q = poecal.random_configurations(ROBOT, 30, rng)
    meas = poecal.simulate_measurements(ROBOT, q, rng, kind="position")
    poecal.io.dump_measurements(meas, ROBOT, d / "data.csv")
    qp = poecal.random_configurations(ROBOT, 30, rng)
    poecal.io.dump_measurements(poecal.simulate_measurements(ROBOT, qp, rng, kind="pose"),
                                ROBOT, d / "poses.csv")
    return d


def _rows(path: Path) -> list[list[str]]:
    return list(csv.reader(path.read_text().splitlines()))


def _write_rows(path: Path, rows) -> None:
    path.write_text("\n".join(",".join(r) for r in rows) + "\n")


def tree(folder: Path) -> dict[str, str]:
    """``{relative path: sha256}`` of every file below ``folder`` (hidden ones too)."""
    return {os.fspath(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def _case(tmp_path: Path, good: Path, data_rows=None, model_doc=None) -> Path:
    """A work folder with (possibly broken) copies of the good inputs."""
    w = tmp_path / "w"
    w.mkdir()
    (w / "model.yaml").write_bytes((good / "model.yaml").read_bytes())
    (w / "data.csv").write_bytes((good / "data.csv").read_bytes())
    (w / "poses.csv").write_bytes((good / "poses.csv").read_bytes())
    if data_rows is not None:
        _write_rows(w / "data.csv", data_rows)
    if model_doc is not None:
        (w / "model.yaml").write_text(yaml.safe_dump(model_doc, sort_keys=False))
    return w


def _check_fails(cli, w: Path, *argv, expect: str, code: int = 2, file: str | None = None):
    """Run ``calibrate`` (or ``argv``) in ``w``; check status, one error line, nothing changed."""
    before = tree(w)
    argv = argv or ("calibrate", w / "model.yaml", w / "data.csv", "-o", w / "out.yaml",
                    "--json", w / "out.json", "--report", w / "out.html")
    r = cli(*argv)
    assert r.code == code, (r.code, r.err)
    errors = [ln for ln in r.err_lines if not ln.startswith("poecal: warning:")]
    assert len(errors) == 1, r.err
    assert errors[0].startswith("poecal: error: "), r.err
    assert "Traceback" not in r.err
    assert expect.lower() in errors[0].lower(), errors[0]
    if file is not None:
        assert file in errors[0]
    assert tree(w) == before  # inputs unchanged, no output, no temp file
    if os.environ.get("POECAL_SHOW_ERRORS"):
        print("\nSHOW", errors[0].replace(str(w) + "/", ""))
    return errors[0]


# -- files -----------------------------------------------------------------------------
def test_missing_data_file(cli, tmp_path, good):
    w = _case(tmp_path, good)
    (w / "data.csv").unlink()
    _check_fails(cli, w, expect="not found", file="data.csv")


def test_missing_model_file(cli, tmp_path, good):
    w = _case(tmp_path, good)
    (w / "model.yaml").unlink()
    _check_fails(cli, w, expect="not found", file="model.yaml")


def test_empty_data_file(cli, tmp_path, good):
    w = _case(tmp_path, good)
    (w / "data.csv").write_text("")
    _check_fails(cli, w, expect="empty", file="data.csv")


def test_empty_model_file(cli, tmp_path, good):
    w = _case(tmp_path, good)
    (w / "model.yaml").write_text("")
    _check_fails(cli, w, expect="empty", file="model.yaml")


# -- CSV -------------------------------------------------------------------------------
def test_csv_without_header(cli, tmp_path, good):
    rows = _rows(good / "data.csv")
    w = _case(tmp_path, good, data_rows=rows[1:])
    _check_fails(cli, w, expect="header", file="data.csv")


def test_csv_duplicated_column(cli, tmp_path, good):
    rows = _rows(good / "data.csv")
    rows[0][1] = rows[0][0]
    w = _case(tmp_path, good, data_rows=rows)
    _check_fails(cli, w, expect="duplicate", file="data.csv")


def test_csv_unknown_column(cli, tmp_path, good):
    rows = _rows(good / "data.csv")
    rows = [r + (["temperature"] if i == 0 else ["21.5"]) for i, r in enumerate(rows)]
    w = _case(tmp_path, good, data_rows=rows)
    _check_fails(cli, w, expect="temperature", file="data.csv")


def test_csv_wrong_joint_count(cli, tmp_path, good):
    rows = [r[1:] for r in _rows(good / "data.csv")]  # first joint column dropped
    w = _case(tmp_path, good, data_rows=rows)
    _check_fails(cli, w, expect="shoulder_pan", file="data.csv")


def test_csv_non_numeric_cell(cli, tmp_path, good):
    rows = _rows(good / "data.csv")
    rows[5][2] = "12,5".replace(",", ";")
    w = _case(tmp_path, good, data_rows=rows)
    _check_fails(cli, w, expect="line 6", file="data.csv")


@pytest.mark.parametrize("bad", ["nan", "inf", "-inf"])
def test_csv_nan_or_inf(cli, tmp_path, good, bad):
    rows = _rows(good / "data.csv")
    rows[3][7] = bad
    w = _case(tmp_path, good, data_rows=rows)
    _check_fails(cli, w, expect="line 4", file="data.csv")


def test_csv_quaternion_not_unit(cli, tmp_path, good):
    rows = _rows(good / "poses.csv")
    i = rows[0].index("qw")
    rows[2][i] = "1.7"
    w = _case(tmp_path, good)
    _write_rows(w / "poses.csv", rows)
    _check_fails(cli, w, "calibrate", w / "model.yaml", w / "poses.csv", "-o",
                 w / "out.yaml", expect="quaternion", file="poses.csv")


def test_degrees_in_radians_column_warns(cli, tmp_path, good):
    rows = _rows(good / "data.csv")
    for r in rows[1:]:
        r[0] = repr(float(np.degrees(float(r[0]))) * 10)  # up to ~1800: clearly degrees
    w = _case(tmp_path, good, data_rows=rows)
    before = tree(w)
    r = cli("validate", w / "model.yaml", w / "data.csv")
    assert r.code == 0
    assert any(ln.startswith("poecal: warning: ") and "degrees" in ln for ln in r.err_lines)
    assert tree(w) == before


def test_marker_not_in_model(cli, tmp_path, good):
    rows = _rows(good / "data.csv")
    i = rows[0].index("marker")
    rows[4][i] = "smr9"
    w = _case(tmp_path, good, data_rows=rows)
    _check_fails(cli, w, expect="smr9", file="data.csv")


# -- models ----------------------------------------------------------------------------
def _model_doc(good: Path) -> dict:
    return yaml.safe_load((good / "model.yaml").read_text())


def test_model_non_unit_axis(cli, tmp_path, good):
    doc = _model_doc(good)
    doc["joints"][1]["axis"] = [0.0, 2.0, 0.0]
    w = _case(tmp_path, good, model_doc=doc)
    _check_fails(cli, w, expect="unit", file="model.yaml")


def test_model_unknown_joint_type(cli, tmp_path, good):
    doc = _model_doc(good)
    doc["joints"][2]["type"] = "spherical"
    w = _case(tmp_path, good, model_doc=doc)
    _check_fails(cli, w, expect="spherical", file="model.yaml")


def test_model_rotation_not_orthonormal(cli, tmp_path, good):
    doc = _model_doc(good)
    doc["tool"] = {"position": [0.8, 0.2, 0.0],
                   "matrix": [[1.0, 0.1, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]}
    w = _case(tmp_path, good, model_doc=doc)
    _check_fails(cli, w, expect="orthonormal", file="model.yaml")


def test_model_unknown_extension(cli, tmp_path, good):
    w = _case(tmp_path, good)
    (w / "model.txt").write_text("hello")
    _check_fails(cli, w, "validate", w / "model.txt", w / "data.csv",
                 expect="unknown model file type", file="model.txt")


_URDF = """<robot name="r">
  <link name="base"/><link name="l1"/><link name="l2"/><link name="other"/>
  <joint name="j1" type="{t1}"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>{limit}</joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.3 0 0"/><axis xyz="0 1 0"/>{limit}{mimic}</joint>
  <joint name="j3" type="fixed"><parent link="base"/><child link="other"/></joint>
</robot>"""
_LIMIT = '<limit lower="-3" upper="3" effort="1" velocity="1"/>'


@pytest.mark.parametrize("case, tip, expect", [
    ("no path", "other", "l2"),  # base -> other has no joints to calibrate / no path
    ("floating", "l2", "floating"),
    ("mimic", "l2", "mimic"),
])
def test_urdf_refused(cli, tmp_path, good, case, tip, expect):
    w = _case(tmp_path, good)
    text = _URDF.format(t1="floating" if case == "floating" else "revolute", limit=_LIMIT,
                        mimic='<mimic joint="j1"/>' if case == "mimic" else "")
    if case == "no path":
        # links l2 and other are on different branches: no chain between them
        (w / "r.urdf").write_text(text)
        _check_fails(cli, w, "convert", w / "r.urdf", w / "out.yaml", "--base-link", "l2",
                     "--tip-link", "other", expect="other", file="r.urdf")
        return
    (w / "r.urdf").write_text(text)
    _check_fails(cli, w, "convert", w / "r.urdf", w / "out.yaml", "--base-link", "base",
                 "--tip-link", tip, expect=expect, file="r.urdf")


# -- identifiability -------------------------------------------------------------------
def test_fewer_measurements_than_parameters(cli, tmp_path, good):
    rows = _rows(good / "data.csv")[:10]  # 9 marker readings: 27 equations < 33
    w = _case(tmp_path, good, data_rows=rows)
    _check_fails(cli, w, expect="fewer than the", file="data.csv")


def test_unidentifiable_data(cli, tmp_path, good):
    rows = _rows(good / "data.csv")
    for r in rows[1:]:
        r[1:6] = ["0.1", "-0.4", "0.9", "0.3", "-1.2"]  # only the first joint moves
    w = _case(tmp_path, good, data_rows=rows)
    _check_fails(cli, w, expect="determine only", file="data.csv")


# -- outputs ---------------------------------------------------------------------------
def test_output_equal_to_input(cli, tmp_path, good):
    w = _case(tmp_path, good)
    _check_fails(cli, w, "calibrate", w / "model.yaml", w / "data.csv", "-o",
                 w / "model.yaml", expect="input", file="model.yaml")


def test_output_equal_to_input_via_other_spelling(cli, tmp_path, good):
    w = _case(tmp_path, good)
    _check_fails(cli, w, "calibrate", w / "model.yaml", w / "data.csv", "-o",
                 w / "." / "out.yaml", "--json", w / ".." / "w" / "data.csv",
                 expect="input", file="data.csv")


def test_read_only_output_folder(cli, tmp_path, good):
    w = _case(tmp_path, good)
    ro = w / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    target = ro
    if os.geteuid() == 0:  # root writes anywhere a mode allows nothing: use a read-only fs
        target = Path("/sys/kernel")
    try:
        _check_fails(cli, w, "calibrate", w / "model.yaml", w / "data.csv", "-o",
                     target / "out.yaml", expect="cannot write", file="out.yaml")
    finally:
        ro.chmod(0o755)


def test_missing_output_folder(cli, tmp_path, good):
    w = _case(tmp_path, good)
    _check_fails(cli, w, "calibrate", w / "model.yaml", w / "data.csv", "-o",
                 w / "nope" / "out.yaml", expect="does not exist")


# -- interrupts ------------------------------------------------------------------------
def test_interrupt_in_callback(cli, tmp_path, good, monkeypatch):
    """Ctrl-C during the solve (a callback raising KeyboardInterrupt): 130, nothing left."""
    real = poecal.calibrate

    def interrupted(*a, callback=None, **kw):
        def cb(it):
            raise KeyboardInterrupt
        return real(*a, callback=cb, **kw)

    monkeypatch.setattr(poecal, "calibrate", interrupted)
    w = _case(tmp_path, good)
    _check_fails(cli, w, expect="interrupted", code=130)


def test_interrupt_while_writing(cli, tmp_path, good, monkeypatch):
    """Ctrl-C after the model was written but before the report: the model is removed."""
    import poecal.report as report

    def boom(*a, **kw):
        raise KeyboardInterrupt

    monkeypatch.setattr(report, "render_html", boom)
    w = _case(tmp_path, good)
    _check_fails(cli, w, expect="interrupted", code=130)


def test_sigint_subprocess(tmp_path, good, root):
    """A real SIGINT delivered to the process mid-solve."""
    w = _case(tmp_path, good)
    before = tree(w)
    code = textwrap.dedent(f"""
        import os, signal, sys
        import poecal
        real = poecal.calibrate
        def calibrate(*a, callback=None, **kw):
            def cb(it):
                os.kill(os.getpid(), signal.SIGINT)
            return real(*a, callback=cb, **kw)
        poecal.calibrate = calibrate
        from poecal.cli.main import main
        sys.exit(main(["calibrate", {str(w / 'model.yaml')!r}, {str(w / 'data.csv')!r},
                       "-o", {str(w / 'out.yaml')!r}, "--report", {str(w / 'r.html')!r}]))
    """)
    env = {**os.environ, "PYTHONPATH": str(root / "src")}
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                       timeout=60)
    assert p.returncode == 130, p.stderr
    assert p.stderr.strip().splitlines() == ["poecal: error: interrupted; no output was written"]
    assert tree(w) == before
    assert signal.SIGINT  # the signal module is what the child used
