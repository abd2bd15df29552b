"""Training and pipeline profiles (``data/profiles.json``): one schema, frozen, with typos rejected.

A profile names the seeds, the robots per run, the evaluation and checkpoint cadence, the episode step limit,
each algorithm's budget and hyperparameter overrides, the bootstrap resamples of the statistics, and the
papermill parameters the pipeline passes to each notebook. Reading one imports neither torch nor SB3 (the
Snakefile and notebook 06 read profiles). Keys starting with ``_`` are comments.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vinepaper import paths, vocabulary
from vinepaper.config import ConfigError, from_dict

PROFILES_FILE = paths.DATA / "profiles.json"


@dataclass(frozen=True)
class Budget:
    """One algorithm's budget under a profile: environment steps (all robots together) and/or episodes, and
    hyperparameters that override its defaults (:data:`vinepaper.agents.registry.AGENTS`)."""

    total_timesteps: int | None = None  # [steps] all robots together
    total_episodes: int | None = None  # [episodes] the paper's budgets are in episodes
    hyper: dict = field(default_factory=dict)
    eval_every: int | None = None  # [steps] this algorithm's evaluation interval (None: the profile's)
    seeds: list | None = None  # this algorithm's seeds (None: the profile's), e.g. the paper-faithful TD3's three

    def __post_init__(self) -> None:
        if self.seeds is not None and (not isinstance(self.seeds, list | tuple) or not self.seeds or not all(
                isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in self.seeds)):
            raise ConfigError(f"seeds must be a non-empty list of integers >= 0 (or left out), got {self.seeds!r}")
        if self.eval_every is not None and (isinstance(self.eval_every, bool) or not isinstance(self.eval_every, int)
                                            or self.eval_every <= 0):
            raise ConfigError(f"eval_every must be a positive integer, got {self.eval_every!r}")
        if self.total_timesteps is None and self.total_episodes is None:
            raise ConfigError("a budget needs total_timesteps or total_episodes")
        for name in ("total_timesteps", "total_episodes"):
            v = getattr(self, name)
            if v is not None and (not isinstance(v, int) or isinstance(v, bool) or v <= 0):
                raise ConfigError(f"{name} must be a positive integer, got {v!r}")
        if not isinstance(self.hyper, dict):
            raise ConfigError(f"hyper must be a mapping of hyperparameters, got {type(self.hyper).__name__}")


@dataclass(frozen=True)
class Profile:
    """One profile of ``data/profiles.json``."""

    name: str
    seeds: tuple[int, ...]  # the seeds the pipeline trains and evaluates
    eval_every: int  # [steps] periodic deterministic evaluation on the training routes
    checkpoint_every: int  # [steps]
    algos: dict[str, Budget]
    n_envs: int = 16  # robots per training run
    eval_episodes_per_route: int = 1  # per route and direction
    max_steps: int = 1000  # [steps] the episode step limit in training (docs/model.md#episode-end)
    bootstrap_reps: int = 2000  # resamples of notebook 06's bootstrap intervals
    notebooks: dict = field(default_factory=dict)  # notebook -> {papermill parameter: value}
    task: str = "paper"  # paper: the paper's five routes; general: routes across the training region
    reward: dict = field(default_factory=dict)  # RewardParams overrides in training (e.g. the look-ahead term)
    perturbed_rollouts: int = 32  # K of the perturbed-rollout protocol per seed and scenario (smoke: a few)
    validation_vineyards: int = 16  # synthetic vineyards among the validation scenarios (smoke: a few)
    k_sweep: tuple[float, ...] | None = None  # [m] the hybrid's waypoint spacings on the benchmark and validation
    # legs (None: the protocol's, vinepaper.experiments.benchmark.K_SWEEP; smoke: one, for speed)
    comment: str = ""

    def __post_init__(self) -> None:
        from vinepaper.agents.registry import ALGOS

        for name in ("eval_every", "checkpoint_every", "n_envs", "eval_episodes_per_route", "max_steps",
                     "bootstrap_reps", "perturbed_rollouts", "validation_vineyards"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v <= 0:
                raise ConfigError(f"profile {self.name!r}: {name} must be a positive integer, got {v!r}")
        if self.task not in ("paper", "general"):
            raise ConfigError(f"profile {self.name!r}: task must be 'paper' or 'general', got {self.task!r}")
        if not self.seeds or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in self.seeds):
            raise ConfigError(f"profile {self.name!r}: seeds must be a non-empty list of integers >= 0")
        if not isinstance(self.reward, dict):  # its settings are checked by reward_params (importing the MDP costs
            # seconds, and the pipeline reads profiles often): training asks for them before it starts
            raise ConfigError(f"profile {self.name!r}: reward must map RewardParams fields to values")
        if self.k_sweep is not None:
            ks = self.k_sweep
            if not (isinstance(ks, list | tuple) and ks and all(isinstance(k, int | float) and not isinstance(k, bool)
                                                               and 0 < k <= 50 for k in ks)):
                raise ConfigError(f"profile {self.name!r}: k_sweep must be a list of waypoint spacings in m "
                                  f"(0 < k <= 50), got {ks!r}")
            object.__setattr__(self, "k_sweep", tuple(float(k) for k in sorted(set(ks))))
        for algo in self.algos:
            if algo not in ALGOS:
                raise ConfigError(f"profile {self.name!r}: unknown algorithm {algo!r}; use one of {', '.join(ALGOS)}")

    def budget(self, algo: str) -> Budget:
        """The budget of ``algo``; an algorithm the profile does not train is an error naming those it does."""
        try:
            return self.algos[algo]
        except KeyError:
            raise ConfigError(f"profile {self.name!r} gives {algo!r} no budget; it trains "
                              f"{', '.join(self.algos)} (data/profiles.json)") from None

    def reward_params(self):
        """The :class:`~vinepaper.sim.mdp.RewardParams` this profile trains with: the paper's, with its ``reward``."""
        from vinepaper.config import from_dict
        from vinepaper.sim.mdp import RewardParams

        try:
            return from_dict(RewardParams, self.reward, where=f"profile {self.name!r}: reward")
        except ConfigError:
            raise
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"profile {self.name!r}: reward: {exc}") from None

    @property
    def pipeline_algos(self) -> list[str]:
        """The agents the pipeline runs by default: those of :data:`vinepaper.vocabulary.PIPELINE_ALGOS` this profile
        has budgets for."""
        return [a for a in vocabulary.PIPELINE_ALGOS if a in self.algos]

    def seeds_for(self, algo: str) -> list[int]:
        """The seeds the pipeline trains and evaluates for ``algo``: its budget's own, else the profile's."""
        own = self.algos[algo].seeds if algo in self.algos else None
        return [int(s) for s in (own if own is not None else self.seeds)]

    def to_json(self) -> dict[str, Any]:
        """The profile as plain data (for a run's ``config.json``)."""
        return {"seeds": list(self.seeds), "n_envs": self.n_envs, "eval_every": self.eval_every,
                "eval_episodes_per_route": self.eval_episodes_per_route, "checkpoint_every": self.checkpoint_every,
                "max_steps": self.max_steps, "bootstrap_reps": self.bootstrap_reps,
                **({"task": self.task} if self.task != "paper" else {}),
                **({"reward": dict(self.reward)} if self.reward else {}),
                "algos": {a: {k: v for k, v in vars(b).items() if v is not None and v != {}}
                          for a, b in self.algos.items()}}


def _read(path: str | Path) -> dict:
    """``data/profiles.json`` parsed, or one :class:`~vinepaper.config.ConfigError` naming what is wrong and the fix."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError, RecursionError) as exc:
        why = "nested too deeply" if isinstance(exc, RecursionError) else str(exc).splitlines()[0]
        raise ConfigError(f"{path} cannot be read ({why}): fix it, or restore the committed one with "
                          f"`git checkout -- data/profiles.json`") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path} must map profile names to settings")
    return data


#: profile -> {algo: budget} added for agents of one's own (:func:`add_budgets`), checked when added
_ADDED: dict[str, dict[str, dict]] = {}


def check_budgets(algo: str, budgets, path: str | Path = PROFILES_FILE) -> dict[str, dict]:
    """``budgets`` (``{profile: {"total_timesteps": ..., "hyper": {...}}}``) checked as :class:`Budget` s of real
    profiles, for :func:`add_budgets`; a :class:`~vinepaper.config.ConfigError` names the problem."""
    if not isinstance(budgets, dict) or not all(isinstance(b, dict) for b in budgets.values()):
        raise ConfigError(f"{algo}: budgets maps profile names to budgets, e.g. {{'quick': {{'total_timesteps': "
                          f"800000}}}}, got {budgets!r}")
    names = profile_names(path)
    for profile, b in budgets.items():
        if profile not in names:
            from vinepaper.config import did_you_mean

            raise ConfigError(f"{algo}: unknown profile {profile!r}.{did_you_mean(str(profile), names)} Use one of "
                              f"{', '.join(names)}")
        from_dict(Budget, b, where=f"{algo}'s budget under {profile!r}")
    return {p: dict(b) for p, b in budgets.items()}


def add_budgets(algo: str, budgets) -> None:
    """Give ``algo`` (an agent of one's own) a budget under each profile of ``budgets`` (:func:`check_budgets`):
    :func:`load_profile` then lists it after the profile's own, unless the profile gives it one in the file."""
    for profile, b in check_budgets(algo, budgets).items():
        _ADDED.setdefault(profile, {})[algo] = b


def remove_budgets(algo: str) -> None:
    """Take back every budget :func:`add_budgets` gave ``algo``."""
    for added in _ADDED.values():
        added.pop(algo, None)


def profile_names(path: str | Path = PROFILES_FILE) -> list[str]:
    return [k for k in _read(path) if not k.startswith("_")]


def load_profile(name: str, path: str | Path = PROFILES_FILE) -> Profile:
    """Profile ``name`` of ``path``, checked: an unknown profile, key (a typo, with a suggestion) or algorithm
    is a :class:`~vinepaper.config.ConfigError`."""
    data = _read(path)
    profiles = {k: v for k, v in data.items() if not k.startswith("_")}
    if name not in profiles:
        from vinepaper.config import did_you_mean

        raise ConfigError(f"unknown profile {name!r}.{did_you_mean(name, profiles)} Use one of {', '.join(profiles)} "
                          f"({path})")
    raw = dict(profiles[name])
    if not isinstance(raw, dict):
        raise ConfigError(f"profile {name!r} in {path} must be a mapping of settings")
    raw["comment"] = raw.pop("_comment", "")
    where = f"profile {name!r}"
    algos = raw.pop("algos", None)
    if not isinstance(algos, dict):
        raise ConfigError(f"{where}: 'algos' must map algorithm names to budgets")
    algos = {**algos, **{a: b for a, b in _ADDED.get(name, {}).items() if a not in algos}}  # the file's own first
    raw["algos"] = {a: from_dict(Budget, b, where=f"{where}.algos.{a}") for a, b in algos.items()}
    if "seeds" in raw and isinstance(raw["seeds"], list):
        raw["seeds"] = tuple(raw["seeds"])
    return from_dict(Profile, {"name": name, **raw}, where=where)
