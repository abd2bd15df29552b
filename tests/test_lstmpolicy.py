"""RecurrentPPO's sequence-at-once LSTM pass is sb3-contrib's step-by-step pass: the same outputs and gradients to
rounding over sequences that start at their first step, the very same where a start lies inside one, and bit for
bit the same actions when acting."""

import numpy as np
import pytest
import torch as th
from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy

from vinepaper.agents.lstmpolicy import SequenceLstmPolicy, process_sequence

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


def test_recurrent_ppo_learns_with_it_and_has_sb3_contribs_parameters():
    from gymnasium import spaces

    from vinepaper.agents import make_agent
    from vinepaper.agents.registry import agent_spec
    from vinepaper.agents.vecenv import VineyardVecEnv

    model = make_agent("recurrent_ppo", VineyardVecEnv(2, "synthetic", seed=0), seed=0, device="cpu")
    assert type(model.policy) is SequenceLstmPolicy
    spec = agent_spec("recurrent_ppo")
    stock = model.policy_aliases[spec.policy](spaces.Box(-np.inf, np.inf, (407,), np.float32), model.action_space,
                                              lambda _: 3e-4, **model.policy_kwargs)
    assert type(stock) is not SequenceLstmPolicy
    assert {k: v.shape for k, v in stock.state_dict().items()} == {
        k: v.shape for k, v in model.policy.state_dict().items()}


def _trained(policy_class, steps=96):
    from sb3_contrib import RecurrentPPO

    from vinepaper.agents.vecenv import VineyardVecEnv

    model = RecurrentPPO(policy_class, VineyardVecEnv(2, "synthetic", seed=0), n_steps=48, batch_size=32, n_epochs=2,
                         seed=0, device="cpu", policy_kwargs={"lstm_hidden_size": 16, "net_arch": [16]})
    if steps:
        model.learn(steps)
    return th.nn.utils.parameters_to_vector(model.policy.parameters()).detach()


def test_training_with_it_is_deterministic_and_moves_the_weights_as_the_loop_does():
    fast = _trained(SequenceLstmPolicy)
    assert th.equal(fast, _trained(SequenceLstmPolicy))  # one seed fixes the run
    loop = _trained(RecurrentActorCriticPolicy)
    moved = (fast - _trained(SequenceLstmPolicy, steps=0)).abs().max().item()
    assert moved > 1e-3  # the updates moved the weights, so that agreeing with the loop says something
    np.testing.assert_allclose(fast.numpy(), loop.numpy(), rtol=0, atol=1e-3 * moved)
