"""The README's tutorial commands run exactly as written."""

from __future__ import annotations

import json
import re
import shlex

import poecal
from poecal.cli.main import main


def _tutorial_commands(root) -> list[list[str]]:
    text = (root / "README.md").read_text()
    block = re.search(r"<!-- tutorial-commands[^>]*-->\s*```sh\n(.*?)```", text, re.S).group(1)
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
