"""The agents learn for real: an easy navigation task per algorithm, and a memory task that only an agent with
working memory can solve. Budgets are small; thresholds are stated per test and were chosen well below what
the same seed reaches, so a regression that stops learning fails them. Training stops at the first periodic
check that passes (:class:`Until`): a test asserts the agent learns *within* its budget, and a healthy agent
spends only what it needs of it."""

import numpy as np
import pytest
import torch
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

from vinepaper.agents import make_agent
from vinepaper.agents.toy_tasks import CueMemoryEnv, open_field_task
from vinepaper.agents.vecenv import VineyardVecEnv
from vinepaper.experiments.evaluation import evaluate_on_routes
from vinepaper.sim.mdp import MDPParams

pytestmark = pytest.mark.slow


@pytest.fixture(autouse=True)
def one_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


class Until(BaseCallback):
    """Every ``every`` environment steps, ``score(model)``; training stops once it exceeds ``threshold``.
    ``history`` holds ``(timesteps, score)`` of every check (the failure message shows it)."""

    def __init__(self, every: int, score, threshold: float):
        super().__init__()
        self.every, self.score, self.threshold = every, score, threshold
        self.next, self.history = every, []

    def _on_step(self) -> bool:
        if self.num_timesteps < self.next:
            return True
        self.next += self.every
        self.history.append((self.num_timesteps, self.score(self.model)))
        return self.history[-1][1] <= self.threshold

    @property
    def passed(self) -> bool:
        return bool(self.history) and self.history[-1][1] > self.threshold

    @property
    def steps(self) -> int:
        return self.history[-1][0] if self.history else 0


def learn_until(model, budget: int, every: int, score, threshold: float) -> Until:
    """Train ``model`` for at most ``budget`` steps, stopping at the first check above ``threshold``."""
    until = Until(every, score, threshold)
    model.learn(budget, callback=until)
    if not until.history or until.history[-1][0] < until.num_timesteps:  # the budget's end is a check too
        until.history.append((until.num_timesteps, score(model)))
    print(f"(steps, score): {until.history}")  # shown by -rP, and with a failure
    return until


OFF_POLICY = {"batch_size": 32, "buffer_size": 50_000, "learning_starts": 1000, "learning_rate": 1e-3}
OPEN_FIELD = {  # algo: (hyperparameters, environment-step budget, check every, success rate it must exceed)
    "ppo": ({"horizon": 1024, "batch_size": 256, "n_epochs": 5}, 400_000, 40_960, 0.3),  # reaches 0.54 at 400 k
    "sac": (OFF_POLICY, 12_000, 2000, 0.4),  # reaches 0.75 at 12 k
}
# TD3 at the paper's settings does not learn the open field within 20,000 steps (nor with noise 1-2 N m or
# lr 1e-3): once its x20 tanh saturates beyond the +-10 N m clip, exploration noise no longer changes the
# executed torque, the plateau the paper's own TD3 curve shows for its first ~2900 episodes. Its learning test is
# the easy control task below; its memory test is shared with SAC.


@pytest.mark.parametrize("algo", sorted(OPEN_FIELD))
def test_learns_the_open_field(algo):
    """Short routes (2.5 m) on a free segment, random initial heading: turn, drive, stop at the goal."""
    hyper, budget, every, threshold = OPEN_FIELD[algo]
    task, params = open_field_task(), MDPParams(max_steps=150)
    env = VecMonitor(VineyardVecEnv(8, task, params=params, seed=0))
    model = make_agent(algo, env, hyper, seed=0, device="cpu")

    def success(m):
        return evaluate_on_routes(m, task, params, episodes_per_route=3)[0]

    before = success(model)
    until = learn_until(model, budget, every, success, threshold)
    assert before < 0.1 and until.passed, f"{algo}: success {before:.2f}, then (steps, success) {until.history}"


def _final_reward(model, n=200, always_show=False):
    env, rewards = CueMemoryEnv(always_show=always_show), []
    for ep in range(n):
        obs, _ = env.reset(seed=1000 + ep)
        state, start = None, np.ones(1, bool)
        while True:
            act, state = model.predict(obs[None], state, start, deterministic=True)
            start = np.zeros(1, bool)
            obs, r, done, _, _ = env.step(act[0])
            if done:
                rewards.append(r)
                break
    return float(np.mean(rewards))


MEMORY = {  # recurrent algo: (its hyperparameters, the feed-forward counterpart's)
    "sac": ({**OFF_POLICY, "learning_starts": 400, "gradient_steps": 2}, {"batch_size": 64, "learning_starts": 400}),
    "td3": ({**OFF_POLICY, "learning_starts": 400, "gradient_steps": 2, "noise_std": 3.0},
            {"batch_size": 64, "learning_starts": 400}),
}


CUE_BUDGET, CUE_EVERY, CUE_SOLVED = 8000, 1000, 0.8  # [steps], [steps], mean final reward (perfect: 1.0)


def _cue_run(name, hyper, seed, budget=CUE_BUDGET, threshold=CUE_SOLVED) -> Until:
    env = DummyVecEnv([CueMemoryEnv for _ in range(8)])
    model = make_agent(name, env, {**hyper, "buffer_size": 20_000}, seed=seed, device="cpu")
    return learn_until(model, budget, CUE_EVERY, _final_reward, threshold)


@pytest.mark.parametrize("algo", sorted(MEMORY))
def test_memory_recurrent_solves_what_feed_forward_cannot(algo):
    """The cue is visible on the first of four steps only; the last action must match its sign.

    Recurrent TD3 settles on some seeds into answering with one sign whatever the cue (score about 0, as without
    memory): over seeds 0-3 at 8,000 steps and three versions of the update that differ only in rounding, 6 of 11
    runs solved it, and rounding alone moved seeds from one outcome to the other. So the recurrent agent gets up
    to three seeds to solve it once; the feed-forward one is at chance on its seed after the whole budget."""
    rec_hyper, ff_hyper = MEMORY[algo]
    scores = {}
    for seed in range(3):
        run = _cue_run(algo, rec_hyper, seed)
        scores[f"{algo} seed {seed}"] = run.history
        if run.passed:  # remembers the cue
            break
    else:
        pytest.fail(f"no seed remembers the cue: (steps, score) {scores}")
    ff = _cue_run(f"{algo}_ff", ff_hyper, 0, threshold=float("inf"))  # the whole budget: never stops early
    scores[f"{algo}_ff"] = ff.history
    assert abs(ff.history[-1][1]) < 0.4, scores  # chance is 0: without memory it cannot know


def test_td3_learns_an_easy_control_task():
    """The cue task with the cue always visible: no memory needed, the torque's sign must follow the cue."""
    env = DummyVecEnv([lambda: CueMemoryEnv(always_show=True) for _ in range(8)])
    model = make_agent("td3", env, {**OFF_POLICY, "learning_starts": 400, "gradient_steps": 2, "noise_std": 3.0,
                                    "buffer_size": 20_000}, seed=0, device="cpu")
    def score(m):
        return _final_reward(m, always_show=True)

    before = score(model)
    until = learn_until(model, 4000, 500, score, 0.8)  # success rate (score + 1) / 2 > 0.9
    assert abs(before) < 0.5 and until.passed, (before, until.history)
