"""Every case of ../shared/data/vectors/modern-robotics.json against poecal, to 1e-12."""

from __future__ import annotations

import json

import numpy as np
import pytest

from poecal.kinematics import (
    Joint,
    RobotModel,
    forward_kinematics,
    forward_kinematics_body,
    jacobian_body,
    jacobian_space,
)
from poecal.lie import se3

TOL = 1e-12
KINDS = {"fk_space", "fk_body", "jacobian_space", "jacobian_body", "log6", "exp6", "adjoint"}


@pytest.fixture(scope="module")
def cases(shared_dir):
    data = json.loads((shared_dir / "data" / "vectors" / "modern-robotics.json").read_text())
    return data["cases"]


def _model(screws, home=None) -> RobotModel:
    joints = tuple(Joint.from_screw(f"j{i + 1}", s) for i, s in enumerate(screws))
    return RobotModel(joints, np.eye(4) if home is None else home, name="mr")


def _check(case) -> None:
    kind = case["kind"]
    get = {k: np.asarray(v, dtype=float) for k, v in case.items() if k not in ("name", "kind")}
    if kind == "fk_space":
        m = _model(get["S"], get["M"])
        np.testing.assert_allclose(forward_kinematics(m, get["theta"]), get["T"], rtol=0,
                                   atol=TOL)
        np.testing.assert_allclose(forward_kinematics_body(m, get["theta"]), get["T"], rtol=0,
                                   atol=TOL)
        if "J" in get:
            np.testing.assert_allclose(jacobian_space(m, get["theta"]), get["J"], rtol=0,
                                       atol=TOL)
    elif kind == "fk_body":
        M, B = get["M"], get["B"]
        m = _model(B @ se3.adjoint(M).T, M)  # S_i = Ad_M B_i
        np.testing.assert_allclose(m.body_screws, B, rtol=0, atol=TOL)
        np.testing.assert_allclose(forward_kinematics(m, get["theta"]), get["T"], rtol=0,
                                   atol=TOL)
        np.testing.assert_allclose(forward_kinematics_body(m, get["theta"]), get["T"], rtol=0,
                                   atol=TOL)
    elif kind == "jacobian_space":
        m = _model(get["S"])
        np.testing.assert_allclose(jacobian_space(m, get["theta"]), get["J"], rtol=0, atol=TOL)
    elif kind == "jacobian_body":
        m = _model(get["B"])  # M = I, so S = B
        np.testing.assert_allclose(jacobian_body(m, get["theta"]), get["J"], rtol=0, atol=TOL)
    elif kind == "log6":
        np.testing.assert_allclose(se3.hat(se3.log(get["T"])), get["se3"], rtol=0, atol=TOL)
    elif kind == "exp6":
        np.testing.assert_allclose(se3.exp(se3.vee(get["se3"])), get["T"], rtol=0, atol=TOL)
    elif kind == "adjoint":
        np.testing.assert_allclose(se3.adjoint(get["T"]), get["Ad"], rtol=0, atol=TOL)
    else:  # a new kind in the file must get a check here, not be skipped silently
        raise AssertionError(f"no check for kind {kind!r} ({case['name']})")


def test_file_has_every_kind_we_check(cases):
    assert {c["kind"] for c in cases} == KINDS
    assert len(cases) == 9


@pytest.mark.parametrize("index", range(9))
def test_case(cases, index):
    _check(cases[index])


def test_helical_joint_is_inferred(cases):
    c = next(c for c in cases if c["kind"] == "fk_space")
    m = _model(c["S"], c["M"])
    assert m.joint_types == ("revolute", "prismatic", "helical")
    assert m.joints[2].pitch == pytest.approx(0.1, abs=1e-15)


def test_a_wrong_answer_fails(cases):
    """The checks are not vacuous: a perturbed expectation is rejected."""
    c = json.loads(json.dumps(cases[0]))
    c["T"][0][3] += 1e-9
    with pytest.raises(AssertionError):
        _check(c)
