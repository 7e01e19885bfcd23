"""The opt-in numba backend (poecal.kinematics.accelerated) against the numpy single path.

numba is in the test extra, so CI runs every test here; without numba the tests
that need it are skipped (the install hint and the "default never imports numba"
tests run either way).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import poecal
from poecal import robots
from poecal.errors import DataError, ModelError, PoecalError
from poecal.kinematics import (
    Joint,
    JointErrors,
    NumbaChain,
    RobotModel,
    accelerated,
    compiled_chain,
    forward_kinematics,
    space_jacobian_and_pose,
)
from poecal.lie import se3


def _numba():
    return pytest.importorskip("numba")


def _models() -> dict[str, RobotModel]:
    out = {name: robots.load(name) for name in robots.names()}
    joints = (
        Joint.revolute("r1", [0, 0, 1], [0.1, 0.0, 0.0], offset=0.2),
        Joint.prismatic("p2", [1, 1, 0], normalize=True, offset=-0.05),
        Joint.helical("h3", [1, 0, 0], [0.0, 0.3, 0.2], pitch=0.05),
        Joint.revolute("r4", [0, 1, 0], [0.5, 0.0, 0.1], offset=-0.4),
    )
    out["mixed"] = RobotModel(joints, se3.exp([0.3, -0.2, 0.9, 0.7, 0.1, 0.4]), name="mixed",
                              base=se3.exp([0.1, 0.2, -0.3, 1, 2, 3]))
    # a helical joint whose axis is a hair off unit length: |omega| != 1 exactly
    w = np.array([0.0, 0.6, 0.8]) * (1 + 4e-7)
    out["near_unit"] = RobotModel((Joint("h", "helical", np.r_[w, 0.1, 0.2, 0.3]),),
                                  se3.exp([0.1, 0.2, 0.3, 0.4, 0.5, 0.6]), name="near_unit",
                                  base=se3.exp([0.0, 0.1, 0.0, -0.5, 0.2, 0.1]))
    out["prismatic_only"] = RobotModel(
        (Joint.prismatic("x", [1, 0, 0]), Joint.prismatic("y", [0, 1, 0]),
         Joint.prismatic("z", [0, 0, 1], offset=0.3)),
        se3.exp([0.2, 0.0, 0.1, 0.0, 0.0, 0.5]), name="gantry")
    return out


MODELS = _models()


@pytest.mark.parametrize("model", list(MODELS.values()), ids=list(MODELS))
def test_numba_chain_equals_the_numpy_single_path(model):
    _numba()
    chain = compiled_chain(model, backend="numba")
    numpy_chain = compiled_chain(model)
    assert isinstance(chain, NumbaChain) and numpy_chain is not None
    rng = np.random.default_rng(7)
    # wide angles (several turns), zero and exactly pi: every branch of sin/cos
    qs = np.vstack([rng.uniform(-7.0, 7.0, (40, model.n_joints)),
                    np.zeros(model.n_joints), np.full(model.n_joints, np.pi)])
    for q in qs:
        np.testing.assert_allclose(chain.pose(q), numpy_chain.pose(q), rtol=0, atol=1e-12)
        np.testing.assert_allclose(chain.pose(q, world=True), numpy_chain.pose(q, world=True),
                                   rtol=0, atol=1e-12)
        J, T = chain.jacobian_and_pose(q)
        J0, T0 = space_jacobian_and_pose(model, q)
        np.testing.assert_allclose(J, J0, rtol=0, atol=1e-12)
        np.testing.assert_allclose(T, T0, rtol=0, atol=1e-12)
        np.testing.assert_allclose(chain.jacobian(q), J0, rtol=0, atol=1e-12)
        assert T[3].tolist() == [0.0, 0.0, 0.0, 1.0]
    # and the batched path (the reference every other path is tested against)
    np.testing.assert_allclose(np.array([chain.pose(q, world=True) for q in qs]),
                               forward_kinematics(model, qs, frame="world"), rtol=0, atol=1e-12)


def test_numba_chain_is_built_once_and_returns_the_callers_arrays():
    _numba()
    model = robots.load("ur5")
    chain = compiled_chain(model, "numba")
    assert compiled_chain(model, backend="numba") is chain
    assert accelerated.numba_chain(model) is chain
    assert not chain.constants.flags.writeable
    assert chain.constants.shape == (68 * 6 + 24,)
    q = np.array([0.1, -0.4, 0.7, 0.2, -1.1, 0.3])
    T1, T2 = chain.pose(q), chain.pose(q)
    assert T1 is not T2 and T1.flags.writeable
    T1[0, 0] = 9.0
    assert chain.pose(q)[0, 0] != 9.0
    # out= is written and returned; a list and a read-only array are configurations too
    out = np.zeros((4, 4))
    assert chain.pose(q, out=out) is out
    np.testing.assert_array_equal(out, T2)
    ro = q.copy()
    ro.setflags(write=False)
    np.testing.assert_array_equal(chain.pose(list(q)), T2)
    np.testing.assert_array_equal(chain.pose(ro), T2)
    np.testing.assert_array_equal(chain.pose(np.c_[q, q][:, 0]), T2)  # a strided view
    J, T = np.empty((6, 6)), np.empty((4, 4))
    assert chain.jacobian_and_pose(q, out=(J, T))[0] is J
    np.testing.assert_array_equal(T, T2)


def test_numba_chain_bad_input():
    _numba()
    model = robots.load("ur5")
    chain = compiled_chain(model, backend="numba")
    with pytest.raises(DataError, match="expected 6 joint values"):
        chain.pose([0.0] * 5)
    with pytest.raises(DataError, match="expected 6 joint values"):
        chain.jacobian_and_pose(np.zeros((2, 6)))  # one configuration per call
    with pytest.raises(DataError, match="must be numbers"):
        chain.pose(["a"] * 6)
    with pytest.raises(TypeError, match="out must be a writable float64"):
        chain.pose(np.zeros(6), out=np.zeros((3, 4)))
    with pytest.raises(TypeError, match="out must be a writable float64"):
        chain.jacobian_and_pose(np.zeros(6), out=(np.zeros((6, 6), dtype=np.float32),
                                                  np.zeros((4, 4))))
    q = np.zeros(6)
    q[2] = np.nan
    assert np.isnan(chain.pose(q)).any() and np.isnan(chain.jacobian(q)).any()
    je = JointErrors.zeros(model.n_joints).replace(harmonics=np.full((6, 4), 1e-3))
    with pytest.raises(ModelError, match="geometric models only"):
        compiled_chain(model.replace(joint_errors=je), backend="numba")


def test_backend_choice_is_checked():
    model = robots.load("ur5")
    with pytest.raises(PoecalError, match="unknown backend 'jax'; choose one of numpy, numba"):
        compiled_chain(model, backend="jax")
    with pytest.raises(TypeError, match="expected a RobotModel, got str"):
        compiled_chain("ur5", backend="numba")
    with pytest.raises(TypeError, match="expected a RobotModel, got str"):
        accelerated.numba_chain("ur5")


def test_without_numba_the_error_says_how_to_install_it(monkeypatch):
    monkeypatch.setattr(accelerated, "_compiled", [])  # as in a process that never compiled
    monkeypatch.setitem(sys.modules, "numba", None)  # "import numba" raises ImportError
    model = robots.load("ur5").replace(name="fresh")  # not in the per-model cache
    with pytest.raises(ImportError, match=r'pip install "poecal\[fast\]"'):
        compiled_chain(model, backend="numba")
    # the default backend never needs numba
    assert compiled_chain(model) is not None


def test_a_numba_that_cannot_load_is_named_in_the_error(monkeypatch, tmp_path):
    fake = tmp_path / "numba"
    fake.mkdir()
    (fake / "__init__.py").write_text('raise ImportError("Numba needs NumPy 2.3 or less")\n')
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "numba", raising=False)
    monkeypatch.setattr(accelerated, "_compiled", [])
    model = robots.load("ur5").replace(name="fresh")
    with pytest.raises(ImportError, match=r'poecal\[fast\].*\(Numba needs NumPy 2.3 or less\)'):
        compiled_chain(model, backend="numba")


def _run(code: str, **env) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-W", "error", "-c", textwrap.dedent(code)],
                          capture_output=True, text=True, timeout=300,
                          env={**os.environ, **env})


def test_default_paths_never_import_numba(tmp_path):
    joints = tmp_path / "joints.csv"
    joints.write_text("q1,q2,q3,q4,q5,q6\n0,0.1,0.2,0.3,0.4,0.5\n")
    r = _run(f"""
        import sys
        import numpy as np
        import poecal
        from poecal.kinematics import compiled_chain, jacobian_space, marker_positions
        m = poecal.robots.load("ur5")
        poecal.forward_kinematics(m, np.zeros(6)); jacobian_space(m, np.zeros(6))
        compiled_chain(m)
        from poecal.cli.main import main
        out = {str(tmp_path)!r}
        assert main(["fk", "-q", "builtin:ur5", out + "/joints.csv", "-o", out + "/p.csv"]) == 0
        assert main(["simulate", "-q", "builtin:ur5", "--poses", "30", "-o", out + "/m.csv"]) == 0
        assert main(["calibrate", "-q", "builtin:ur5", out + "/m.csv", "-o", out + "/c.yaml"]) == 0
        assert sys.modules.get("numba") is None, "numba was imported"
        print("ok")
        """)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr
    # and no module but poecal.kinematics.accelerated mentions numba in an import
    src = Path(poecal.__file__).parent
    users = sorted(p.relative_to(src).as_posix() for p in src.rglob("*.py")
                   if re.search(r"^\s*(import|from)\s+numba", p.read_text(), re.M))
    assert users == ["kinematics/accelerated.py"]


_CACHED = """
    import numpy as np
    import poecal
    from poecal.kinematics import compiled_chain
    m = poecal.robots.load("ur5")
    chain = compiled_chain(m, backend="numba")
    q = np.array([0.1, -0.4, 0.7, 0.2, -1.1, 0.3])
    same = np.abs(chain.pose(q) - poecal.forward_kinematics(m, q)).max() < 1e-12
    print(same, sum(chain.kernel.stats.cache_hits.values()))
    """


def test_numba_cache_folder_is_used_and_reused(tmp_path):
    _numba()
    cache = tmp_path / "numba-cache"
    first = _run(_CACHED, NUMBA_CACHE_DIR=str(cache))
    assert first.returncode == 0 and first.stderr == "", first.stderr
    assert list(cache.rglob("*.nbi")), "no cache index written"
    again = _run(_CACHED, NUMBA_CACHE_DIR=str(cache))
    assert again.returncode == 0 and again.stderr == "", again.stderr
    assert first.stdout.split() == ["True", "0"]  # compiled, and written to the cache
    assert again.stdout.split() == ["True", "1"]  # loaded from the cache


def test_no_writable_cache_folder_compiles_in_memory_without_a_warning():
    _numba()
    r = _run(textwrap.dedent("""
        from numba.core import caching
        def refuse(self):
            raise OSError("read-only")  # every cache folder is read-only
        caching._CacheLocator.ensure_cache_path = refuse
        """) + textwrap.dedent(_CACHED))
    assert r.returncode == 0 and r.stderr == "", r.stderr
    assert r.stdout.split() == ["True", "0"]
