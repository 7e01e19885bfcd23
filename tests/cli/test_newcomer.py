"""What a newcomer trips over (issue 18, section 8): each fixed for good, and kept so.

The calibrated URDF and YAML remember their chain; the examples run from any folder
and print warnings in poecal's one-line form; the README's tutorial works in a fresh
shell as written; the figures the docs quote are those a run prints.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import yaml

import poecal
from poecal.io import JointLimitWarning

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
    # the calibrated .yaml is the chain itself, and names its links in the URDF
    spec = yaml.safe_load((tmp_path / "cal.yaml").read_text())["urdf"]
    assert (spec["base_link"], spec["tip_link"], spec["marker_links"]) == \
        ("base_link", "tool0", ["smr1", "smr2", "smr3"])
    assert sorted(yaml.safe_load((tmp_path / "cal.yaml").read_text())["markers"]) == \
        ["smr1", "smr2", "smr3"]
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
    again_urdf = (tmp_path / "again.urdf").read_text()
    assert re.search(r'<poecal_chain base_link="base_link" tip_link="tool0">\s*'
                     r'<marker link="smr1"/>\s*<marker link="smr2"/>\s*<marker link="smr3"/>',
                     again_urdf)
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


# -- 1. the tutorial as written, in a fresh shell ---------------------------------------
def _sh_block(root: Path, marker: str) -> str:
    text = (root / "README.md").read_text()
    return re.search(rf"<!-- {marker}[^>]*-->\s*```sh\n(.*?)```", text, re.S).group(1)


def _text_block(root: Path, first: str) -> list[str]:
    """The README's ```text block whose first line starts with ``first``."""
    text = (root / "README.md").read_text()
    blocks = [b.splitlines() for b in re.findall(r"```text\n(.*?)```", text, re.S)]
    (block,) = [b for b in blocks if b[0].startswith(first)]
    return block


def _missing(block: list[str], out: str) -> list[str]:
    """The lines of ``block`` that are not lines of ``out`` (``...``: any text)."""
    lines = [ln.rstrip() for ln in out.splitlines()]
    pats = [re.compile(".*".join(map(re.escape, ln.rstrip().split("...")))) for ln in block]
    return [ln for ln, pat in zip(block, pats) if not any(pat.fullmatch(x) for x in lines)]


def _fresh_env(home: Path) -> dict[str, str]:
    """A login-like environment: no virtual environment, no poecal on the PATH."""
    venv_bin = Path(sys.prefix) / "bin"
    path = [d for d in os.environ.get("PATH", "/usr/bin:/bin").split(os.pathsep)
            if d and Path(d).resolve() != venv_bin.resolve()
            and not (Path(d) / "poecal").exists()]
    return {"PATH": os.pathsep.join(path), "HOME": str(home), "LANG": "C.UTF-8"}


def test_the_tutorial_runs_as_written_in_a_fresh_shell(root, tmp_path):
    """make demo leaves poecal in .venv; the README's activation step, then the tutorial
    and the campaign, run as one shell script; the figures the README quotes are the
    run's."""
    activate = Path(sys.prefix) / "bin" / "activate"
    bash = shutil.which("bash")
    if not activate.is_file() or bash is None:
        pytest.skip("needs bash and a virtual environment with bin/activate")
    repo = tmp_path / "repo"  # the repository as the README sees it: .venv and examples/
    repo.mkdir()
    (repo / ".venv").symlink_to(sys.prefix)
    (repo / "examples").symlink_to(root / "examples")
    env = _fresh_env(tmp_path)
    # the newcomer's trap: right after make demo, poecal is not a command of the shell
    r = subprocess.run([bash, "-c", "poecal --version"], cwd=repo, env=env,
                       capture_output=True, text=True)
    assert r.returncode == 127 and "poecal: command not found" in r.stderr
    setup = _sh_block(root, "shell-setup")
    assert ". .venv/bin/activate" in setup and "cd tutorial" in setup
    script = "set -e\n" + "\n".join(_sh_block(root, m) for m in
                                    ("shell-setup", "tutorial-commands", "campaign-commands"))
    r = subprocess.run([bash, "-c", script], cwd=repo, env=env, capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    work = repo / "tutorial"
    for name in ("ur10-calibrated.urdf", "summary.json", "report.html", "tracker-export.csv",
                 "joint-log.csv", "ur10-campaign.urdf", "ur10-stations.yaml"):
        assert (work / name).stat().st_size > 0, name
    assert "wrote tracker-export.csv (45 points)" in r.stdout  # the venv's python ran it
    # the figures the README quotes are those this run printed
    for first in ("                       n  position RMS", "planned 15 configurations",
                  "stations (pose in the measurement frame"):
        block = _text_block(root, first)
        assert not _missing(block, r.stdout), (_missing(block, r.stdout), r.stdout)
    assert "predicted accuracy at these configurations: 11.1 µm RMS" in r.stdout
    assert "(`11.1 µm RMS`)" in (root / "README.md").read_text()


def test_the_campaign_predicts_with_the_calibrations_sigma(root):
    """plan, analyze (of the plan and of the campaign) and calibrate of one campaign all
    take the tracker's noise that the calibration weighs the data with."""
    cmds = [shlex.split(ln) for ln in _sh_block(root, "campaign-commands").splitlines()
            if ln.strip() and not ln.lstrip().startswith("#")]
    sigma = {}
    for c in cmds:
        if c[:2] in (["poecal", "plan"], ["poecal", "analyze"], ["poecal", "calibrate"]) \
                and "stations.csv" not in c:
            sigma[(c[1], c[3])] = c[c.index("--sigma-position-um") + 1] \
                if "--sigma-position-um" in c else None
    assert sorted(sigma) == [("analyze", "campaign.csv"), ("analyze", "plan.csv"),
                             ("calibrate", "campaign.csv"), ("plan", "-n")]
    assert set(sigma.values()) == {"35"}


# -- 2. the examples run from any folder, with poecal's one-line warnings ---------------
def test_the_franka_example_runs_from_another_folder_with_one_line_warnings(
        root, shared_dir, tmp_path):
    r = subprocess.run([sys.executable, str(root / "examples" / "franka_camera.py")],
                       cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    data = shared_dir / "data" / "franka-camera" / "camera_in_board.csv"
    assert r.stdout.splitlines()[0] == f"114 configurations from {data.resolve()}"
    (line,) = r.stderr.splitlines()  # not Python's "file:line: JointLimitWarning" + source
    assert line == (f"poecal: warning: {data.resolve()}: 2 of 114 rows have joint values "
                    "outside the model's limits; worst: line 78, joint 'joint6' (column 'q6') "
                    "= 3.8 rad, 0.0464 rad beyond its upper limit 3.75 rad")
    # the README shows this run's output
    for first in ("poecal: warning: ", "term selection"):
        block = _text_block(root, first)
        assert not _missing(block, r.stdout + r.stderr), _missing(block, r.stdout + r.stderr)


def test_the_campaign_rehearsal_runs_from_another_folder(root, cli, tmp_path):
    true = poecal.robots.load("ur10")
    q = poecal.random_configurations(true, 4, np.random.default_rng(0), margin=0.1)
    q[2, 1] = true.joints[1].limits[1] + 0.2  # beyond a limit: a warning
    (tmp_path / "plan.csv").write_text(
        "q1,q2,q3,q4,q5,q6\n" + "".join(",".join(repr(float(v)) for v in row) + "\n"
                                        for row in q))
    assert cli("convert", "builtin:ur10", tmp_path / "true.yaml", "-q").code == 0
    (tmp_path / "out").mkdir()
    r = subprocess.run([sys.executable, str(root / "examples" / "rehearse_campaign.py"),
                        "true.yaml", "plan.csv", "--out-dir", "out"], cwd=tmp_path,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == (f"wrote {Path('out', 'tracker-export.csv')} (12 points) and "
                                f"{Path('out', 'joint-log.csv')} (64 rows at 2 Hz)")
    (line,) = r.stderr.splitlines()
    assert line.startswith("poecal: warning: plan.csv: 1 of 4 rows have joint values outside")
    assert cli("join", "builtin:ur10", tmp_path / "out" / "tracker-export.csv",
               tmp_path / "out" / "joint-log.csv", "-o", tmp_path / "c.csv", "--by", "time",
               "-q").code == 0
    assert len((tmp_path / "c.csv").read_text().splitlines()) == 13


def test_one_line_warnings_prints_poecals_form_and_restores_pythons(capsys):
    def emit():
        warnings.warn(JointLimitWarning("d.csv: 1 of 3 rows have joint values outside\n"
                                        "the model's limits"), stacklevel=1)

    shown = warnings.showwarning
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        with poecal.one_line_warnings():
            emit()
        assert warnings.showwarning is shown  # Python's own form again after the block
    assert capsys.readouterr().err == ("poecal: warning: d.csv: 1 of 3 rows have joint values "
                                       "outside\\nthe model's limits\n")


def test_make_demo_says_how_poecal_gets_on_the_path(root):
    make = shutil.which("make")
    if make is None:
        pytest.skip("needs make")
    # a sub-make of `make test` would print its "Entering directory" lines: not inherited
    env = {k: v for k, v in os.environ.items() if k not in ("MAKEFLAGS", "MFLAGS", "MAKELEVEL")}
    r = subprocess.run([make, "-n", "--no-print-directory", "demo"], cwd=root,
                       capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr
    hint = r.stdout.splitlines()[-1]
    assert "'. .venv/bin/activate' puts it there" in hint
    assert ". .venv/bin/activate" in _sh_block(root, "shell-setup")


def test_a_urdf_export_remembers_the_models_base_frame(cli, tmp_path):
    """A model whose base is not the identity is written with a world link above the base
    link; its stored chain starts there, so the file read back without chain options is
    the model in the measurement frame (not the robot base frame: that missed the data
    by metres)."""
    from poecal.lie import se3, so3

    m = poecal.robots.load("ur10")
    m = m.replace(base=se3.from_rotation_translation(so3.exp([0.0, 0.0, 0.3]), [1.0, 2.0, 0.5]))
    poecal.dump_model(m, tmp_path / "b.yaml")
    q = poecal.random_configurations(m, 10, np.random.default_rng(0))
    meas = poecal.simulate_measurements(m, q, np.random.default_rng(1), noise=None,
                                        kind="position")
    poecal.dump_measurements(meas, m, tmp_path / "d.csv")
    assert cli("convert", tmp_path / "b.yaml", tmp_path / "b.urdf", "-q").code == 0
    assert '<poecal_chain base_link="world" tip_link="tool0">' in \
        (tmp_path / "b.urdf").read_text()
    back = poecal.load_urdf(tmp_path / "b.urdf")
    assert poecal.validate(back, meas).position_max < 1e-9
    r = cli("validate", tmp_path / "b.urdf", tmp_path / "d.csv")
    assert r.code == 0 and r.out.splitlines()[-1].split()[-4:] == ["0", "mm", "0", "mm"], r.out


def test_the_demo_figures_in_the_readme_are_a_runs(cli, root, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # make demo writes demo-output/ in the current folder
    r = cli("demo", "-o", "demo-output")
    assert r.code == 0, r.err
    block = _text_block(root, "held-out position error: ")
    assert len(block) == 3 and not _missing(block, r.out), (_missing(block, r.out), r.out)
    text = (root / "README.md").read_text()
    hidden = re.search(r"calibrated model is (\S+) mm RMS from the hidden", r.out).group(1)
    assert f"(only a simulation can tell) {float(hidden):.2g} mm RMS" in text
