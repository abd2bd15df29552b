"""RecurrentPPO's sequence-at-once LSTM pass is sb3-contrib's step-by-step pass: the same outputs and gradients to
rounding over sequences that start at their first step, the very same where a start lies inside one, and bit for
bit the same actions when acting."""

import numpy as np
import pytest
import torch as th
from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy

from vinepaper.agents.lstmpolicy import process_sequence, use_sequence_pass

LOOP = RecurrentActorCriticPolicy._process_sequence


def _batch(n_seq, length, starts_at, seed=0):
    g = th.Generator().manual_seed(seed)
    lstm = th.nn.LSTM(12, 8)
    features = th.randn(n_seq * length, 12, generator=g, requires_grad=True)
    starts = th.zeros(n_seq * length)
    for i, t in starts_at:
        starts[i * length + t] = 1.0
    states = (th.randn(1, n_seq, 8, generator=g), th.randn(1, n_seq, 8, generator=g))
    return features, states, starts, lstm


def _pass(fn, features, states, starts, lstm):
    out, (h, c) = fn(features, states, starts, lstm)
    grad, = th.autograd.grad((out * th.arange(out.numel()).reshape(out.shape).sin()).sum(), features)
    return out.detach(), h.detach(), c.detach(), grad


def test_sequences_that_start_at_their_first_step_give_the_loops_outputs_and_gradients():
    batch = _batch(3, 40, [(0, 0), (2, 0)])  # the second sequence carries its state in; the others start episodes
    for a, b in zip(_pass(LOOP, *batch), _pass(process_sequence, *batch), strict=True):
        np.testing.assert_allclose(b.numpy(), a.numpy(), rtol=0, atol=1e-5)
    reset = _batch(1, 40, [(0, 0)])
    fresh = (th.zeros(1, 1, 8), th.zeros(1, 1, 8))  # a start resets the state it is given
    np.testing.assert_array_equal(_pass(process_sequence, *reset)[0].numpy(),
                                  _pass(process_sequence, reset[0], fresh, *reset[2:])[0].numpy())


def test_a_start_inside_a_sequence_goes_through_the_loop():
    batch = _batch(2, 30, [(0, 0), (1, 17)])
    for a, b in zip(_pass(LOOP, *batch), _pass(process_sequence, *batch), strict=True):
        assert th.equal(a, b)


@pytest.mark.parametrize("starts_at", [[], [(0, 0)], [(0, 0), (1, 0), (2, 0), (3, 0)]])
def test_one_step_as_when_acting_is_bit_for_bit_the_loops(starts_at):
    batch = _batch(4, 1, starts_at)
    for a, b in zip(_pass(LOOP, *batch), _pass(process_sequence, *batch), strict=True):
        assert th.equal(a, b)


def test_recurrent_ppo_learns_with_it_and_stays_sb3_contribs_policy(tmp_path):
    """vinepaper's recurrent_ppo uses the sequence pass in an sb3-contrib policy of sb3-contrib's class, so what it
    saves (an exported zip among them) names only sb3-contrib's classes and loads without vinepaper."""
    import json
    import zipfile

    from vinepaper.agents import make_agent, save_policy
    from vinepaper.agents.policyfile import export_sb3_zip
    from vinepaper.agents.vecenv import VineyardVecEnv

    model = make_agent("recurrent_ppo", VineyardVecEnv(2, "synthetic", seed=0), seed=0, device="cpu")
    assert type(model.policy).__module__.startswith("sb3_contrib.")
    assert model.policy._process_sequence is process_sequence
    save_policy(model, tmp_path / "p.safetensors")
    export_sb3_zip("recurrent_ppo", tmp_path / "p.safetensors", tmp_path / "p.zip")
    with zipfile.ZipFile(tmp_path / "p.zip") as z:
        data = json.loads(z.read("data"))
    assert data["policy_class"]["__module__"].startswith("sb3_contrib."), data["policy_class"]


def _trained(sequence_pass: bool, steps=96):
    from sb3_contrib import RecurrentPPO

    from vinepaper.agents.vecenv import VineyardVecEnv

    model = RecurrentPPO("MlpLstmPolicy", VineyardVecEnv(2, "synthetic", seed=0), n_steps=48, batch_size=32,
                         n_epochs=2, seed=0, device="cpu", policy_kwargs={"lstm_hidden_size": 16, "net_arch": [16]})
    if sequence_pass:
        use_sequence_pass(model)
    if steps:
        model.learn(steps)
    return th.nn.utils.parameters_to_vector(model.policy.parameters()).detach()


def test_training_with_it_is_deterministic_and_moves_the_weights_as_the_loop_does():
    fast = _trained(True)
    assert th.equal(fast, _trained(True))  # one seed fixes the run
    loop = _trained(False)
    moved = (fast - _trained(True, steps=0)).abs().max().item()
    assert moved > 1e-3  # the updates moved the weights, so that agreeing with the loop says something
    np.testing.assert_allclose(fast.numpy(), loop.numpy(), rtol=0, atol=1e-3 * moved)
