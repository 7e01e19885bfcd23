"""The README's tutorial commands run exactly as written."""

from __future__ import annotations

import csv
import json
import re
import runpy
import shlex
import sys

import numpy as np

import poecal
from poecal.calibration.identification.registration import register_base
from poecal.cli.main import main


def _block(root, marker: str) -> list[list[str]]:
    text = (root / "README.md").read_text()
    block = re.search(rf"<!-- {marker}[^>]*-->\s*```sh\n(.*?)```", text, re.S).group(1)
    return [shlex.split(ln) for ln in block.splitlines() if ln.strip() and not
            ln.lstrip().startswith("#")]


def _tutorial_commands(root, marker: str = "tutorial-commands") -> list[list[str]]:
    cmds = _block(root, marker)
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
    with open(tmp_path / "program-compensated.csv", newline="") as f:
        written = list(csv.DictReader(f))
    assert [(r["status"], r["compensated"]) for r in written] == [("reached", "1")] * len(rows)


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


def test_readme_measurement_campaign(tmp_path, monkeypatch, capsys, root):
    """plan -> analyze the plan -> (rehearsed) measuring -> join -> analyze -> calibrate,
    and the stations example, exactly as the README writes them."""
    monkeypatch.chdir(tmp_path)
    for argv in _tutorial_commands(root)[:2]:  # ur10.urdf and the hidden true robot
        assert main(argv + ["-q"]) == 0
    out = {}
    for cmd in _block(root, "campaign-commands"):
        if cmd[0] == "python":  # the rehearsal of step 3, the only other program
            assert cmd[1] == "../examples/rehearse_campaign.py"  # from tutorial/
            script = root / "examples" / "rehearse_campaign.py"
            monkeypatch.setattr(sys, "argv", [str(script), *cmd[2:]])
            runpy.run_path(str(script), run_name="__main__")
            capsys.readouterr()
            continue
        assert cmd[0] == "poecal"
        # the README runs from tutorial/, beside the repository's examples/
        cmd = [str(root / "examples" / c.removeprefix("../examples/"))
               if c.startswith("../examples/") else c for c in cmd]
        assert main(cmd[1:]) == 0, (cmd, capsys.readouterr().err)
        out[(cmd[1], cmd[3] if cmd[1] != "calibrate" else cmd[cmd.index("-o") + 1])] = \
            capsys.readouterr().out
    plan = out[("plan", "-n")]
    assert "random configurations for the same predicted accuracy" in plan
    # planned in the campaign's cell: the plan and its moves are clear of the cabinet
    assert "cell.yaml: capsules of radius 0.05 m (6 links)" in plan and "1 obstacle" in plan
    assert main(["check", "ur10.urdf", "plan.csv", "--base-link", "base_link", "--tip-link",
                 "tool0", "--cell", str(root / "examples" / "cell.yaml")]) == 0
    capsys.readouterr()
    assert "rank 33 (expected 33" in out[("analyze", "plan.csv")]
    assert "rank 33 (expected 33" in out[("analyze", "campaign.csv")]
    assert "joined 45 tracker readings" in out[("join", "tracker-export.csv")]
    with open(tmp_path / "plan.csv") as f:
        assert len(list(csv.reader(f))) == 16
    campaign = json.loads((tmp_path / "campaign.json").read_text())
    assert campaign["after"]["position_rms"] < 1e-4 and campaign["outliers"] == []
    assert campaign["stations"] == []
    # the campaign's calibrated URDF predicts the hidden true robot's reflectors
    true = poecal.load_model(tmp_path / "hidden-true.yaml")
    cal = poecal.load_urdf(tmp_path / "ur10-campaign.urdf", "base_link", "tool0",
                           marker_links=["smr1", "smr2", "smr3"])
    q = poecal.random_configurations(true, 200, np.random.default_rng(0), margin=0.05)
    meas = poecal.simulate_measurements(true, q, np.random.default_rng(1), noise=None,
                                        kind="position")
    # the base frame is a gauge (absorbed by the screws): compare after a rigid fit alone
    err = poecal.validate(register_base(cal, meas), meas).position_rms
    nominal = poecal.load_urdf(tmp_path / "ur10.urdf", "base_link", "tool0",
                               marker_links=["smr1", "smr2", "smr3"])
    before = poecal.validate(register_base(nominal, meas), meas).position_rms
    assert err < 0.1e-3 and 20 * err < before, (err, before)
    # the ROS bag of the same run gives the same measurement file (the export's 0.1 µm
    # rounding apart), whose calibration is the CSV path's
    rehearse, bag = _block(root, "campaign-bag")
    assert rehearse[:2] == ["python", "../examples/rehearse_campaign.py"]
    script = root / "examples" / "rehearse_campaign.py"
    monkeypatch.setattr(sys, "argv", [str(script), *rehearse[2:]])
    runpy.run_path(str(script), run_name="__main__")
    assert "recorded campaign-bag (/joint_states at 100 Hz, 45 points)" in \
        capsys.readouterr().out
    assert bag[:3] == ["poecal", "join", "ur10.urdf"]
    assert main(bag[1:]) == 0, capsys.readouterr().err
    assert "joined 45 readings of 3 topics" in capsys.readouterr().out
    urdf = poecal.load_urdf(tmp_path / "ur10.urdf", "base_link", "tool0",
                            marker_links=["smr1", "smr2", "smr3"])
    a = poecal.io.load_measurements(tmp_path / "campaign.csv", urdf)
    b = poecal.io.load_measurements(tmp_path / "campaign-bag.csv", urdf)
    np.testing.assert_allclose(b.q, a.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.positions, a.positions, rtol=0, atol=0.1e-6)
    np.testing.assert_array_equal(b.marker, a.marker)
    stations = json.loads((tmp_path / "stations.json").read_text())
    assert len(stations["stations"]) == 3
    assert all(st["after"]["position_rms"] < 1e-4 for st in stations["stations"])
    assert poecal.load_model(tmp_path / "ur10-stations.yaml").station_names == tuple(
        st["name"] for st in stations["stations"])
