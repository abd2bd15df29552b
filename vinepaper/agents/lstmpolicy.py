"""RecurrentPPO's LSTM run over whole sequences in training.

sb3-contrib's :class:`~sb3_contrib.common.recurrent.policies.RecurrentActorCriticPolicy` runs its LSTM one time
step at a time, in Python, whenever an episode starts anywhere in a mini-batch, so that it can reset the state
there. In training every mini-batch has such starts: the rollout buffer cuts the rollout into sequences at each
episode start, at each robot's boundary and at the mini-batch's first step, so an episode start only ever falls on
a sequence's first step (a sequence that does not begin an episode carries its stored state in). The loop then
costs one LSTM call, its state resets and its backward pass per step of the longest sequence (hundreds, with
vinepaper's 3,000-step horizon over 16 robots), and it is where RecurrentPPO's training spends its time.

:func:`process_sequence` computes the same thing in one LSTM call per mini-batch: where no start lies after a
sequence's first step it resets the state that first step asks for and runs the LSTM over the whole sequence;
any other batch (a start in the middle of a sequence) goes through sb3-contrib's loop unchanged.
:func:`use_sequence_pass` makes a built agent's policy use it; the policy stays sb3-contrib's class, with its
parameters, so a saved agent, a policy file or an exported zip is sb3-contrib's and loads without vinepaper. A
single step (acting: one step per robot) does the very same operations as the loop, so its actions are bit for
bit the same. Over a sequence the two differ by rounding (the LSTM's kernel over many steps groups its sums
differently; about 1e-6 on float32 outputs and gradients, ``tests/test_lstmpolicy.py``), so a run trained with it
is not bit for bit one trained with the loop. ``benchmarks/bench_recurrent_ppo.py`` measures both.
"""

from __future__ import annotations

import torch as th
from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy


def process_sequence(features: th.Tensor, lstm_states: tuple[th.Tensor, th.Tensor], episode_starts: th.Tensor,
                     lstm: th.nn.LSTM) -> tuple[th.Tensor, tuple[th.Tensor, th.Tensor]]:
    """sb3-contrib's ``_process_sequence``, in one LSTM call where every sequence starts only at its first step.

    :param features: ``(n_seq * length, input_size)``, sequence after sequence (sb3-contrib's layout).
    :param lstm_states: ``(h, c)``, each ``(1, n_seq, hidden)``: the states before each sequence's first step.
    :param episode_starts: ``(n_seq * length,)``, 1.0 where an episode starts (the state is reset before it).
    :return: the LSTM's outputs ``(n_seq * length, hidden)`` and its last states.
    """
    n_seq = lstm_states[0].shape[1]
    starts = episode_starts.reshape((n_seq, -1)).swapaxes(0, 1)  # (length, n_seq)
    if not th.all(starts[1:] == 0.0):  # a start inside a sequence: the state is reset there, step by step
        return RecurrentActorCriticPolicy._process_sequence(features, lstm_states, episode_starts, lstm)
    sequence = features.reshape((n_seq, -1, lstm.input_size)).swapaxes(0, 1)  # (length, n_seq, input_size)
    keep = (1.0 - starts[0]).view(1, n_seq, 1)
    output, states = lstm(sequence, (keep * lstm_states[0], keep * lstm_states[1]))
    return th.flatten(output.transpose(0, 1), start_dim=0, end_dim=1), states


def use_sequence_pass(model):
    """``model`` (an sb3-contrib RecurrentPPO) with its policy's LSTM pass :func:`process_sequence`; its policy's
    class and parameters are unchanged. Returns ``model``."""
    model.policy._process_sequence = process_sequence  # an instance attribute: called unbound, as the static one
    return model
