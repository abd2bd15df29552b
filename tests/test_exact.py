"""Exact evaluation: the same committed weights give the same rollouts on every CPU, thread count and batch
(float64 inference, torques rounded to the protocol's quantum; vinepaper.agents.exact)."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from tests.conftest import ROOT
from vinepaper.sim import mdp

# one short rollout per family on the seeded synthetic vineyard (no map needed); prints a digest of its states
_PROBE = r"""
import hashlib, json, sys, torch
torch.set_num_threads(int(sys.argv[1]))
import vinepaper
from vinepaper.experiments.evaluation import rollout
from vinepaper.sim.world import World
w = World("synthetic")
sc = w.tests[0]
out = {}
for algo, seed in (("sac", 0), ("ppo", 0), ("td3_bc", 0)):
    pol = vinepaper.load_pretrained(algo, seed=seed, dtype=sys.argv[2])
    tr = rollout(pol, sc.map.grid, sc.waypoints_m[:3], max_steps=150)
    out[algo] = hashlib.sha256(tr.states.tobytes()).hexdigest()
print(json.dumps(out))
"""

# what another CPU would choose: oneDNN and ATen's kernels limited to SSE4.1, numpy's SIMD loops to SSE
_OTHER_CPU = {"ATEN_CPU_CAPABILITY": "default", "ONEDNN_MAX_CPU_ISA": "SSE41",
              "NPY_DISABLE_CPU_FEATURES": "AVX2 FMA3 F16C AVX"}


def _probe(threads: int, dtype: str, extra: dict | None = None) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in _OTHER_CPU}
    env.update(extra or {}, OMP_NUM_THREADS=str(threads), PYTHONHASHSEED="0")
    out = subprocess.run([sys.executable, "-c", _PROBE, str(threads), dtype], cwd=ROOT, env=env, check=True,
                         capture_output=True, text=True, timeout=600)
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_float64_rollouts_are_the_same_on_another_instruction_set_and_thread_count():
    here = _probe(1, "float64")
    assert _probe(2, "float64", _OTHER_CPU) == here


def test_protocol_action_clips_and_rounds_to_the_quantum():
    q = mdp.TORQUE_QUANTUM
    p = mdp.MDPParams()
    a = mdp.protocol_action([[0.1, -0.1, 11.0, -12.0]], 1, p)
    assert a.dtype == np.float64 and a.shape == (1, 4)
    np.testing.assert_array_equal(a[0, 2:], [p.action_limit, -p.action_limit])
    assert np.all(np.abs(a / q - np.round(a / q)) == 0)  # exact multiples
    assert abs(a[0, 0] - 0.1) <= q / 2
    # two torques a float64 rounding apart become the same torque
    x = 0.123456789
    assert mdp.protocol_action([[x, 0, 0, 0]], 1, p)[0, 0] == mdp.protocol_action([[x + 1e-15, 0, 0, 0]], 1, p)[0, 0]


@pytest.mark.parametrize("algo", ["ppo", "sac", "td3_bc"])
def test_float64_policy_acts_like_the_float32_one(algo):
    import vinepaper

    obs = np.random.default_rng(0).uniform(0, 1, (6, mdp.OBS_DIM)).astype(np.float32)
    starts = np.ones(6, bool)
    a64, s64 = vinepaper.load_pretrained(algo, 0).predict(obs, None, starts, deterministic=True)
    a32, s32 = vinepaper.load_pretrained(algo, 0, dtype="float32").predict(obs, None, starts, deterministic=True)
    assert a64.dtype == np.float64
    np.testing.assert_allclose(a64, a32, atol=1e-4)
    # the recurrent state carries on in float64 and a second step still agrees
    b64, _ = vinepaper.load_pretrained(algo, 0).predict(obs, s64, ~starts, deterministic=True)
    np.testing.assert_allclose(b64, vinepaper.load_pretrained(algo, 0, dtype="float32").predict(
        obs, s32, ~starts, deterministic=True)[0], atol=1e-4)


def test_recurrent_ppo_float64_policy_carries_its_lstm_state(tmp_path):
    """sb3-contrib's RecurrentPPO builds its LSTM state in float32; the float64 wrapper keeps it in float64 and
    resets it where an episode starts."""
    from sb3_contrib import RecurrentPPO

    from vinepaper.agents import load_policy, save_policy
    from vinepaper.sim.env import VineyardNavEnv

    model = RecurrentPPO("MlpLstmPolicy", VineyardNavEnv(map_source="synthetic"), n_steps=8, seed=0,
                         policy_kwargs={"lstm_hidden_size": 16, "net_arch": [8]})
    save_policy(model, tmp_path / "p.safetensors")
    pol = load_policy("recurrent_ppo", tmp_path / "p.safetensors", device="cpu")
    obs = np.random.default_rng(1).uniform(0, 1, (3, mdp.OBS_DIM)).astype(np.float32)
    a, st = pol.predict(obs, None, np.ones(3, bool), deterministic=True)
    ref, ref_st = model.predict(obs, None, np.ones(3, bool), deterministic=True)
    np.testing.assert_allclose(a, ref, atol=1e-5)
    assert st[0].dtype == np.float64 and st[0].shape == ref_st[0].shape
    b, _ = pol.predict(obs, st, np.zeros(3, bool), deterministic=True)
    np.testing.assert_allclose(b, model.predict(obs, ref_st, np.zeros(3, bool), deterministic=True)[0], atol=1e-5)
    c, _ = pol.predict(obs, st, np.ones(3, bool), deterministic=True)  # a start forgets the state
    np.testing.assert_array_equal(c, a)


def test_unknown_dtype_is_named():
    import vinepaper

    with pytest.raises(ValueError, match="float64"):
        vinepaper.load_pretrained("ppo", 0, dtype="half")


def test_a_leg_driven_alone_equals_the_same_leg_inside_the_batch():
    import vinepaper
    from vinepaper.experiments import benchmark as eb
    from vinepaper.sim import benchmark as bm

    scen = bm.load_benchmark(kinds=("synthetic",))[:3]
    pol = vinepaper.load_pretrained("sac", 0)
    batch = eb.run_legs(pol, scen, "raw", max_steps=200)
    alone = eb.run_legs(pol, scen[1:2], "raw", max_steps=200)
    inside = [r for r in batch if r.scenario == scen[1].name]
    assert len(alone) == len(inside) > 1
    for a, b in zip(alone, inside, strict=True):
        np.testing.assert_array_equal(a.points, b.points)
        assert a.end_reason == b.end_reason
    digest = hashlib.sha256(np.concatenate([r.points for r in batch]).tobytes()).hexdigest()
    assert digest == hashlib.sha256(np.concatenate(
        [r.points for r in eb.run_legs(pol, scen, "raw", max_steps=200)]).tobytes()).hexdigest()
