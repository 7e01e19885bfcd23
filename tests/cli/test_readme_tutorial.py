"""The README's tutorial commands run exactly as written."""

from __future__ import annotations

import json
import re
import shlex

import numpy as np

import poecal
from poecal.cli.main import main


def _tutorial_commands(root, marker: str = "tutorial-commands") -> list[list[str]]:
    text = (root / "README.md").read_text()
    block = re.search(rf"<!-- {marker}[^>]*-->\s*```sh\n(.*?)```", text, re.S).group(1)
    cmds = [shlex.split(ln) for ln in block.splitlines() if ln.strip() and not
            ln.lstrip().startswith("#")]
    assert all(c[0] == "poecal" for c in cmds)
    return [c[1:] for c in cmds]


def test_readme_tutorial(tmp_path, monkeypatch, capsys, root):
    monkeypatch.chdir(tmp_path)
    cmds = _tutorial_commands(root)
    assert len(cmds) == 6
    outputs = {}
    for argv in cmds:
        assert main(argv) == 0, (argv, capsys.readouterr().err)
        outputs[argv[0]] = capsys.readouterr().out
    assert "rank 33 (expected 33" in outputs["analyze"]
    assert "held-out calibrated" in outputs["calibrate"]
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["holdout"]["before"]["position_rms"] > 2e-3
    assert s["holdout"]["after"]["position_rms"] < 1e-4
    assert (tmp_path / "ur10-calibrated.urdf").read_text().startswith("<")
    assert (tmp_path / "report.html").stat().st_size > 10000
    # the README's Python API block runs as written after the tutorial
    text = (root / "README.md").read_text()
    code = re.search(r"<!-- python-api[^>]*-->\s*```python\n(.*?)```", text, re.S).group(1)
    scope: dict = {}
    exec(compile(code, "README.md (Python API)", "exec"), scope)
    res = scope["result"]
    assert res.after.position_rms < 1e-4 < res.before.position_rms
    assert res.holdout.after_stats.position_rms < 1e-4
    assert scope["cv"].after.position_rms < 1e-4
    assert poecal.load_any_model(tmp_path / "calibrated.urdf", base_link="base_link",
                                 tip_link="tool0").n_joints == 6


def test_readme_using_the_calibration_on_the_robot(tmp_path, monkeypatch, capsys, root):
    monkeypatch.chdir(tmp_path)
    for argv in _tutorial_commands(root):
        assert main(argv + ["-q"]) == 0
    nominal = poecal.load_urdf("ur10.urdf", "base_link", "tool0")
    q = poecal.random_configurations(nominal, 60, np.random.default_rng(3), margin=0.1)
    s = np.linalg.svd(poecal.jacobian_space(nominal, q), compute_uv=False)[:, -1]
    rows = np.rad2deg(q[s > 0.05][:10])
    (tmp_path / "program.csv").write_text(
        ",".join(f"q{i + 1}_deg" for i in range(6)) + "\n"
        + "".join(",".join(repr(float(x)) for x in r) + "\n" for r in rows))
    cmds = _tutorial_commands(root, "robot-commands")
    assert len(cmds) == 5
    out = {}
    for argv in cmds:
        assert main(argv) == 0, (argv, capsys.readouterr().err)
        out[argv[2]] = capsys.readouterr().out
    assert "keep" in out["offsets.yaml"] and "TCP" in out["my_robot_calibration.yaml"]
    assert (tmp_path / "ur10-for-ros.urdf").read_bytes().split(b"<robot")[1] == \
        (tmp_path / "ur10-calibrated.urdf").read_bytes().split(b"<robot")[1]
    status = [ln.rsplit(",", 1)[1] for ln in
              (tmp_path / "program-compensated.csv").read_text().splitlines()[1:]]
    assert status == ["reached"] * len(rows)


def test_readme_beyond_geometry_commands(tmp_path, monkeypatch, capsys, root):
    monkeypatch.chdir(tmp_path)
    for argv in _tutorial_commands(root):
        assert main(argv + ["-q"]) == 0
    cmds = _tutorial_commands(root, "beyond-commands")
    assert len(cmds) == 3
    out = []
    for argv in cmds:
        assert main(argv) == 0, (argv, capsys.readouterr().err)
        out.append(capsys.readouterr().out)
    # the tutorial's robot is purely geometric: the selection keeps the geometry
    assert "term selection: 5-fold cross-validation grouped by configuration" in out[0]
    assert "-> geometric only" in out[0]
    assert "Term selection" in (tmp_path / "selected.html").read_text()
    bent = poecal.load_model(tmp_path / "bent.yaml")
    assert bent.joint_errors.load_source == "user"
    assert bent.joint_errors.loads[0].mass_kg == 2.5
    eiv = poecal.load_model(tmp_path / "eiv.yaml")
    assert eiv.is_geometric
