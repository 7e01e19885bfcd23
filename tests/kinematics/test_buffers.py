"""The working arrays of repeated evaluations belong to a Buffers object the caller owns."""

import numpy as np

from poecal import robots
from poecal.kinematics.data import Buffers, chain_state


def test_buffers_give_the_same_array_per_name_and_shape():
    b = Buffers()
    a = b.array("x", (3, 4))
    assert b.array("x", (3, 4)) is a and b.holds("x", (3, 4))
    assert b.array("x", (3, 5)) is not a and b.array("y", (3, 4)) is not a
    assert not Buffers().holds("x", (3, 4))


def test_a_chain_state_on_buffers_equals_a_fresh_one_and_reuses_its_arrays():
    model = robots.load("puma560")
    rng = np.random.default_rng(1)
    work = Buffers()
    q1, q2 = rng.uniform(-1, 1, (2, 9, model.n_joints))
    first = chain_state(model, q1, work=work)
    kept = first.prefix[1]
    second = chain_state(model, q2, work=work)
    np.testing.assert_array_equal(second.T, chain_state(model, q2).T)
    assert np.shares_memory(second.prefix[1], kept)  # valid until the next evaluation


def test_no_working_dict_is_passed_down_the_calls():
    from pathlib import Path

    src = Path(__file__).resolve().parents[2] / "src" / "poecal"
    bad = [str(p) for p in src.rglob("*.py") if "work: dict" in p.read_text()]
    assert not bad, bad
