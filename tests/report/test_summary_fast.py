"""The JSON summary is written in bulk (issue 18, section 7): the per-reading arrays go to
orjson whole, not one Python object at a time, and the text still reads back to the old
path's values, floats bit for bit, in the old path's layout."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import poecal
from poecal.report import calibration_summary, json_text, jsontext, to_jsonable


def _reference_jsonable(x):
    """The per-object conversion the summary used before (the old path)."""
    if isinstance(x, dict):
        return {str(k): _reference_jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_reference_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _reference_jsonable(x.tolist())
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    return x


def _reference_text(x) -> str:
    return json.dumps(_reference_jsonable(x), indent=2, allow_nan=False)


def _floats(x) -> list[float]:
    """Every float of a JSON-like value, depth first."""
    if isinstance(x, dict):
        return [f for v in x.values() for f in _floats(v)]
    if isinstance(x, list):
        return [f for v in x for f in _floats(v)]
    return [x] if isinstance(x, float) else []


def _same_as_old_path(x) -> str:
    """Check ``jsontext.dumps(x)`` against the old path; return its text."""
    text = jsontext.dumps(x)
    old = _reference_text(x)
    new_values, old_values = json.loads(text), json.loads(old)
    # the same structure, keys, strings, ints, bools and nulls ...
    assert json.dumps(new_values, indent=2) == old
    # ... and the same floats, to the last bit (and within 1e-15 in any case)
    a, b = np.array(_floats(new_values)), np.array(_floats(old_values))
    np.testing.assert_allclose(a, b, rtol=1e-15, atol=0)
    assert a.view(np.int64).tolist() == b.view(np.int64).tolist()  # a round trip: identity
    return text


@pytest.fixture(scope="module")
def pose_summary():
    nominal = poecal.robots.load("puma560")
    sim = poecal.simulate_calibration(nominal, 60, np.random.default_rng(18), kind="pose",
                                      n_holdout=20)
    result = poecal.calibrate(nominal, sim.measurements, holdout=sim.holdout)
    raw = {**result.as_dict(), "extra": {"q": sim.measurements.q}}
    return result, raw


def test_a_calibration_summary_reads_back_to_the_old_paths_values(pose_summary):
    result, raw = pose_summary
    text = _same_as_old_path(raw)
    s = json.loads(text)
    assert len(s["data"]["calibration"]["q"]) == 60
    assert len(s["data"]["calibration"]["after"]["rotation"]) == 60
    # the numpy array under "extra" is written like the list of lists it holds
    assert s["extra"]["q"] == s["data"]["calibration"]["q"]
    # json_text of the summary: the same text plus a final newline
    summary = calibration_summary(result)
    assert json_text(summary) == jsontext.dumps(summary) + "\n"


def test_floats_round_trip_bit_for_bit():
    rng = np.random.default_rng(7)
    bits = rng.integers(0, 2**63, 20_000, dtype=np.int64)
    bits[::2] |= np.int64(-(2**63))  # negative numbers too
    x = bits.view(np.float64)
    x = x[np.isfinite(x)]
    edge = np.array([0.0, -0.0, 5e-324, -5e-324, 2.2250738585072014e-308, 1.7976931348623157e308,
                     1e-05, 1.5e-07, 1e16, 1e15, 123456789.0, 0.1, 1 / 3, 2.0**53, 2.0**53 + 2])
    x = np.concatenate([edge, x, rng.standard_normal(5000) * 1e-3])
    data = {"flat": x, "rows": x[: x.size // 3 * 3].reshape(-1, 3), "list": x.tolist()}
    back = json.loads(jsontext.dumps(data))
    for key in ("flat", "list"):
        assert np.array(back[key]).view(np.int64).tolist() == x.view(np.int64).tolist(), key
    rows = np.array(back["rows"])
    assert rows.shape == (x.size // 3, 3)
    assert rows.view(np.int64).ravel().tolist() == x[: rows.size].view(np.int64).tolist()


def test_the_cases_that_take_the_per_element_path_match_too():
    x = {
        "nan_in_array": np.array([1.0, np.nan, -np.inf, 2.5]),
        "nan_in_list": [1.0, float("nan"), 3],
        "inf_rows": [[1.0, float("inf")], [2.0, 3.0]],
        "tuples": ((1, 2.5), (3, 4.0)),
        "mixed": [1, "two", None, True, {"k": [0.5]}],
        "empty": [], "empty_rows": [[], []], "empty_dict": {}, "nested_empty": [[[]]],
        "bools": np.array([True, False]), "ints": np.arange(5, dtype=np.int32),
        "float32": np.array([0.1, 0.2], dtype=np.float32),
        "numpy_scalars": [np.float64(0.25), np.int64(3), np.bool_(True)],
        "scalar_nan": np.float64("nan"), "zero_d": np.array(1.5),
        "huge_int": [2**70, 1.5],  # beyond orjson's 64 bits: the per-element path
        "int_keys": {1: "one", 2.5: "two and a half"},
        "non_ascii": {"café ü": "Ångström — µm", "tab\tquote\"": "\u2603"},
        "ragged": [[1.0, 2.0], [3.0]],
        "deep": {"a": {"b": {"c": [[0.1, 0.2], [0.3, 0.4]]}}},
    }
    text = _same_as_old_path(x)
    assert '"nan_in_array": [\n    1.0,\n    null,\n    null,\n    2.5\n  ]' in text
    assert "\\u00c5ngstr\\u00f6m" in text  # strings escaped as json.dumps escapes them
    assert "1180591620717411303424" in text


def test_to_jsonable_keeps_the_old_semantics():
    x = {"a": np.array([[1.0, np.nan], [np.inf, 2.0]]), "t": (1, (2.0, 3.0)),
         "s": np.float32(0.5), "b": np.bool_(False), 3: [np.int16(4)]}
    assert to_jsonable(x) == {"a": [[1.0, None], [None, 2.0]], "t": [1, [2.0, 3.0]], "s": 0.5,
                              "b": False, "3": [4]}
    assert type(to_jsonable(x)["b"]) is bool
    plain = [[1.0, 2.0], [3.0, 4.0]]
    assert to_jsonable(plain) is plain  # plain already: returned as it is, not copied


def test_the_per_reading_arrays_cost_no_per_number_python_call(monkeypatch, pose_summary):
    """The bulk writer's work in Python is per list, not per number: the count of
    per-element calls is the same for 60 readings and for 600."""
    calls = {"n": 0}
    real = jsontext._scalar

    def counting(x):
        calls["n"] += 1
        return real(x)

    monkeypatch.setattr(jsontext, "_scalar", counting)
    counts = []
    for n in (60, 600):
        meas = _errors_block(n)
        calls["n"] = 0
        jsontext.dumps(meas)
        counts.append(calls["n"])
    assert counts[0] == counts[1] and counts[0] < 10


def _errors_block(n: int) -> dict:
    rng = np.random.default_rng(n)
    return {"source": "data.csv", "rows": list(range(2, n + 2)), "q": rng.standard_normal((n, 6)),
            "before": {"position": rng.random(n).tolist(), "rotation": rng.random(n).tolist()},
            "after": {"position": rng.random(n), "rotation": rng.random(n)}}


def test_predicted_accuracy_in_blocks_is_that_of_one_block(monkeypatch, pose_summary):
    """The summary's predicted accuracy is computed in blocks of configurations (speed at
    100,000 poses); the block size changes nothing but the last bits."""
    from poecal.calibration.identifiability import analysis

    result, _ = pose_summary
    q = np.random.default_rng(3).uniform(-2, 2, (50, result.model.n_joints))
    monkeypatch.setattr(analysis, "_STD_CHUNK", 10**9)
    whole = result.predicted_accuracy(q)
    marker_whole = result.predicted_accuracy(q, point=np.array([0.01, 0.02, 0.03]))
    monkeypatch.setattr(analysis, "_STD_CHUNK", 7)  # 8 blocks, the last one short
    np.testing.assert_allclose(result.predicted_accuracy(q), whole, rtol=1e-12, atol=0)
    np.testing.assert_allclose(result.predicted_accuracy(q, point=np.array([0.01, 0.02, 0.03])),
                               marker_whole, rtol=1e-12, atol=0)
    assert whole.shape == (50,) and np.all(whole > 0)
    assert not np.allclose(whole, marker_whole, rtol=1e-6)  # the point matters
