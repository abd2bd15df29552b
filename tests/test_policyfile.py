"""Policy and agent files are data only: loading never runs code from a file, and damage is named."""

from __future__ import annotations

import os
import pickle
import zipfile

import numpy as np
import pytest

from vinepaper.agents import load_policy, make_agent, save_policy
from vinepaper.agents.savefile import SaveFileError
from vinepaper.agents.vecenv import VineyardVecEnv


class _Exploit:
    """Unpickling this runs a shell command (what a crafted SB3 zip can do)."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def _crafted_zip(path, marker):
    import base64
    import json

    blob = base64.b64encode(pickle.dumps(_Exploit(marker))).decode()
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("data", json.dumps({"policy_data": {":type:": "x", ":serialized:": blob}}))
    return path


@pytest.mark.parametrize("algo", ["ppo", "sac", "td3"])
def test_a_crafted_zip_is_refused_before_it_is_read(tmp_path, algo):
    marker = tmp_path / "pwned"
    path = _crafted_zip(tmp_path / "policy.zip", marker)
    with pytest.raises(SaveFileError, match="zip archive.*unpickles.*convert-policy"):
        load_policy(algo, path)
    from vinepaper.agents import load_agent

    if algo != "ppo":  # vinepaper's own agents' full saves follow the same rule
        with pytest.raises(SaveFileError, match="zip archive"):
            load_agent(algo, path)
    assert not marker.exists()


@pytest.fixture(scope="module")
def vec():
    return VineyardVecEnv(2, "synthetic", seed=0)


@pytest.mark.parametrize("algo", ["ppo", "sac", "td3", "sac_ff", "td3_ff", "recurrent_ppo"])
def test_every_agent_round_trips_through_its_policy_file(tmp_path, vec, algo):
    hyper = {"buffer_size": 100} if algo in ("sac", "td3", "sac_ff", "td3_ff") else {}
    model = make_agent(algo, vec, hyper, seed=0, device="cpu")
    path = tmp_path / "policy.safetensors"
    save_policy(model, path)
    pol = load_policy(algo, path, device="cpu", dtype="float32")
    exact = load_policy(algo, path, device="cpu")  # float64, as evaluation loads it
    obs = np.random.default_rng(1).uniform(0, 1, (3, 407)).astype(np.float32)
    starts = np.ones(3, bool)
    a, s = model.predict(obs, None, starts, deterministic=True)
    b, t = pol.predict(obs, None, starts, deterministic=True)
    c, u = exact.predict(obs, None, starts, deterministic=True)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_allclose(c, a, atol=1e-4)
    if s is not None:  # recurrent: the next step carries the state the same way
        np.testing.assert_array_equal(model.predict(obs, s, ~starts, deterministic=True)[0],
                                      pol.predict(obs, t, ~starts, deterministic=True)[0])
        np.testing.assert_allclose(exact.predict(obs, u, ~starts, deterministic=True)[0],
                                   pol.predict(obs, t, ~starts, deterministic=True)[0], atol=1e-4)
    with pytest.raises(SaveFileError, match=f"holds a '{algo}' policy, not"):
        load_policy("td3" if algo != "td3" else "sac", path)


def test_damage_is_named(tmp_path, vec):
    path = tmp_path / "policy.safetensors"
    save_policy(make_agent("td3", vec, {"buffer_size": 100}, seed=0, device="cpu"), path)
    raw = path.read_bytes()
    flipped = bytearray(raw)
    flipped[-5] ^= 0xFF
    (tmp_path / "flip.safetensors").write_bytes(bytes(flipped))
    with pytest.raises(SaveFileError, match="sha256"):
        load_policy("td3", tmp_path / "flip.safetensors")
    (tmp_path / "cut.safetensors").write_bytes(raw[: len(raw) // 2])
    with pytest.raises(SaveFileError, match="truncated"):
        load_policy("td3", tmp_path / "cut.safetensors")
    (tmp_path / "tiny.safetensors").write_bytes(b"abc")
    with pytest.raises(SaveFileError, match="too short"):
        load_policy("td3", tmp_path / "tiny.safetensors")
    import torch
    from safetensors.torch import save_file

    save_file({"w": torch.zeros(2)}, str(tmp_path / "foreign.safetensors"))
    with pytest.raises(SaveFileError, match="no 'vinepaper' header"):
        load_policy("td3", tmp_path / "foreign.safetensors")
    with pytest.raises(FileNotFoundError, match="no such file"):
        load_policy("td3", tmp_path / "missing.safetensors")


def test_trees_keep_their_types_and_odd_values_are_refused(tmp_path):
    import torch

    from vinepaper.agents import savefile

    tree = {"opt": {"state": {0: {"step": torch.tensor(3.0)}}, "param_groups": [{"betas": (0.9, 0.999),
                                                                               "params": [0], "lr": 1e-3}]},
            "w": torch.arange(4, dtype=torch.int64), "none": None, "flag": True}
    savefile.save(tmp_path / "t.safetensors", tree, {"kind": "x"})
    back, meta = savefile.load(tmp_path / "t.safetensors")
    assert meta == {"kind": "x"} and back["opt"]["param_groups"][0]["betas"] == (0.9, 0.999)
    assert list(back["opt"]["state"]) == [0] and torch.equal(back["w"], tree["w"]) and back["none"] is None
    with pytest.raises(TypeError, match="cannot store a set"):
        savefile.save(tmp_path / "u.safetensors", {"s": {1, 2}}, {})
    assert not (tmp_path / "u.safetensors").exists()


def test_sb3_export_and_trusted_import(tmp_path, vec):
    from stable_baselines3 import PPO

    from vinepaper.agents.policyfile import export_sb3_zip, import_sb3_zip

    model = make_agent("ppo", vec, {}, seed=0, device="cpu")
    save_policy(model, tmp_path / "policy.safetensors")
    zip_path = export_sb3_zip("ppo", tmp_path / "policy.safetensors", tmp_path / "ppo.zip")
    sb3 = PPO.load(zip_path, device="cpu")
    obs = np.random.default_rng(2).uniform(0, 1, (4, 407)).astype(np.float32)
    np.testing.assert_array_equal(sb3.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])
    with pytest.raises(ValueError, match="trusted=True"):
        import_sb3_zip("sac", tmp_path / "x.zip", tmp_path / "y.safetensors")


def test_every_committed_policy_is_a_policy_file():
    from vinepaper.experiments.pretrained import PRETRAINED

    files = sorted(PRETRAINED.glob("*/*-seed*/*"))
    policies = [f for f in files if f.name.startswith("policy.")]
    assert policies and all(f.suffix == ".safetensors" for f in policies), [str(f) for f in policies
                                                                           if f.suffix != ".safetensors"]
    for f in policies[:3] + policies[-3:]:
        load_policy(f.parent.name.rsplit("-seed", 1)[0], f, device="cpu")


def test_load_pretrained_is_one_line_and_names_what_is_committed():
    import gymnasium

    import vinepaper

    policy = vinepaper.load_pretrained("ppo", seed=0)
    env = gymnasium.make(vinepaper.ENV_ID, map_source="synthetic")
    obs, _ = env.reset(seed=0)
    action, state = policy.predict(obs, None, episode_start=True, deterministic=True)
    assert action.shape == (4,) and np.isfinite(action).all()
    sac = vinepaper.load_pretrained("sac", seed=0)
    _, state = sac.predict(obs, None, episode_start=True, deterministic=True)
    assert state is not None  # the recurrent agent hands back its LSTM state
    with pytest.raises(FileNotFoundError, match=r"no committed ppo policy for seed 99 .*seeds \[0, 1"):
        vinepaper.load_pretrained("ppo", seed=99)
    with pytest.raises(ValueError, match="unknown algorithm"):
        vinepaper.load_pretrained("ddpg")
