"""Property tests with hypothesis: whatever a policy file's header or a checkpoint record holds, reading it either
succeeds or raises the one documented error with a message, fast, never a crash from deeper down (a KeyError, a
TypeError, torch's RuntimeError, a MemoryError) and never an attempt to build what it asks for."""

from __future__ import annotations

import json
import struct
import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.conftest import ROOT

POLICY = ROOT / "pretrained" / "quick" / "ppo-seed0" / "policy.safetensors"
SAC_POLICY = ROOT / "pretrained" / "quick" / "sac-seed0" / "policy.safetensors"

#: JSON values a hostile header might hold where a number, a list or a name is expected
json_values = st.recursive(
    st.none() | st.booleans() | st.integers(min_value=-2**70, max_value=2**70)
    | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=12),
    lambda children: st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=8), children, max_size=4),
    max_leaves=12)


def _raw(path):
    data = path.read_bytes()
    (n,) = struct.unpack("<Q", data[:8])
    return json.loads(data[8:8 + n]), data[8 + n:]


def _pack(header: dict, body: bytes) -> bytes:
    text = json.dumps(header, allow_nan=True).encode()
    return struct.pack("<Q", len(text)) + text + body


def _paths(node, prefix=()):
    """Every key path inside a JSON object (where a fuzzed value may go)."""
    if isinstance(node, dict):
        for k, v in node.items():
            yield (*prefix, k)
            yield from _paths(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node[:3]):
            yield (*prefix, i)
            yield from _paths(v, (*prefix, i))


def _set(node, path, value):
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value


def _expected_errors():
    from vinepaper.agents.savefile import SaveFileError

    return (SaveFileError, ValueError)


@pytest.mark.parametrize("source", [POLICY, SAC_POLICY], ids=["ppo", "sac"])
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_any_value_anywhere_in_a_policy_header_is_read_or_refused_cleanly(tmp_path, source, data):
    from vinepaper.agents import load_policy

    header, body = _raw(source)
    meta = json.loads(header["__metadata__"]["vinepaper"])
    where = data.draw(st.sampled_from(["meta", "tensor"]), label="where")
    if where == "meta":
        path = data.draw(st.sampled_from(sorted(_paths(meta), key=repr)), label="meta path")
        _set(meta, path, data.draw(json_values, label="value"))
        header["__metadata__"]["vinepaper"] = json.dumps(meta, allow_nan=True)
    else:
        name = data.draw(st.sampled_from(sorted(k for k in header if k != "__metadata__")), label="tensor")
        key = data.draw(st.sampled_from(["dtype", "shape", "data_offsets"]), label="field")
        header[name][key] = data.draw(json_values, label="value")
    f = tmp_path / "fuzzed.safetensors"
    f.write_bytes(_pack(header, body))
    algo = "ppo" if source == POLICY else "sac"
    t0 = time.perf_counter()
    try:
        load_policy(algo, f)
    except _expected_errors() as exc:
        assert str(exc), "a refusal says why"
    assert time.perf_counter() - t0 < 20  # nothing huge is built


STATE_KEYS = ("timesteps", "episodes", "next_eval", "next_ckpt", "checkpoint", "best_success", "last_eval")


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(key=st.sampled_from(STATE_KEYS), value=json_values)
def test_any_value_of_a_checkpoint_record_is_read_or_refused_with_checkpoint_error(tmp_path, key, value):
    from vinepaper.config import CheckpointError
    from vinepaper.experiments.rundir import read_state as _read_state

    state = {"timesteps": 1600, "episodes": 12, "next_eval": 3200, "next_ckpt": 3200,
             "checkpoint": "step-000000001600", "best_success": 0.25, "last_eval": 1600}
    state[key] = value
    f = tmp_path / "state.json"
    f.write_text(json.dumps(state, allow_nan=True))
    try:
        out = _read_state(f)
    except CheckpointError as exc:
        assert str(f) in str(exc) and ("restore" in str(exc) or "must" in str(exc))
        return
    # accepted: every field resuming reads is of the kind it needs
    for k in ("timesteps", "episodes", "next_eval", "next_ckpt"):
        assert isinstance(out[k], int) and not isinstance(out[k], bool) and out[k] >= 0
    assert isinstance(out["checkpoint"], str) and out["checkpoint"].startswith("step-")
    assert out["best_success"] is None or 0.0 <= float(out["best_success"]) <= 1.0
