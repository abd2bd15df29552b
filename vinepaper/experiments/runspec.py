"""One training run, resolved once: the run's arguments (:class:`TrainArgs`, every field also a flag of
``vinepaper train`` and a papermill parameter of notebook 04), and what they mean under their profile
(:class:`RunSpec`: budgets, hyperparameters with the run's ``--hyper`` over the profile's, the MDP's settings, the
run directory), and the command that gives the same arguments back (:func:`resume_command`)."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

from vinepaper import paths
from vinepaper.agents.hyper import check_hyper
from vinepaper.agents.registry import check_algo


@dataclass(frozen=True)
class TrainArgs:
    """Arguments of one training run (every field is also a papermill parameter of notebook 04)."""

    algo: str = "ppo"  # an agent of vinepaper.agents.registry.ALGOS (ppo, sac, td3: the paper's; variants, ablations)
    seed: int = 0  # fixes the whole run: networks, exploration, episode draws
    profile: str = "quick"  # a profile of data/profiles.json; notebook 04 defaults to smoke (seconds)
    map_source: str = "auto"  # auto, aerial or synthetic (vinepaper.sim.aerial.MAP_CHOICES)
    n_envs: int | None = None  # parallel robots (None: the profile's)
    device: str = "auto"  # auto (CUDA when present), cpu or cuda
    runs_dir: str | None = None  # where run directories go (None: runs/)
    total_timesteps: int | None = None  # override the profile's budget
    resume: bool = True  # continue from the last checkpoint if there is one
    progress_bar: bool = True  # a tqdm bar with rate and ETA
    threads: int | None = None  # CPU threads of this run (torch, numba); None: $OMP_NUM_THREADS, else every core
    # Two runs sharing 2 cores with 2 threads each run ~9x slower than with 1 each: give each its share.
    hyper: dict | None = None  # hyperparameter overrides over the profile's, checked (e.g. {"learning_rate": 1e-4})

    def __post_init__(self) -> None:
        """Every value checked before anything is written: one clear message naming the field and the fix."""
        from vinepaper.config import ConfigError, check_fields
        from vinepaper.profiles import profile_names
        from vinepaper.sim.aerial import MAP_CHOICES

        check_fields(self)
        check_algo(self.algo)
        from vinepaper import limits

        if self.seed < 0:
            raise ConfigError(f"TrainArgs.seed: must be >= 0, got {self.seed}")
        for name in ("n_envs", "total_timesteps", "threads"):
            v = getattr(self, name)
            if v is not None and v < 1:
                raise ConfigError(f"TrainArgs.{name}: must be >= 1 (or None for the default), got {v}")
        try:
            limits.check_at_most("TrainArgs.seed", self.seed, limits.MAX_SEED, "the largest seed numpy and torch take")
            limits.check_at_most("TrainArgs.n_envs", self.n_envs, limits.MAX_N_ENVS, "256x the profiles' 16 robots")
            limits.check_at_most("TrainArgs.threads", self.threads, limits.max_threads(),
                                 "the cores this process may use")
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
        if self.map_source not in MAP_CHOICES:
            raise ConfigError(f"TrainArgs.map_source: {self.map_source!r} is not one of {', '.join(MAP_CHOICES)}")
        if not (self.device in ("auto", "cpu", "cuda") or (self.device.startswith("cuda:")
                                                            and self.device[5:].isdigit())):
            raise ConfigError(f"TrainArgs.device: {self.device!r} is not auto, cpu, cuda or cuda:N")
        if self.device.startswith("cuda"):
            import torch

            n = torch.cuda.device_count() if torch.cuda.is_available() else 0
            index = int(self.device[5:]) if self.device.startswith("cuda:") else 0
            if index >= n:
                raise ConfigError(f"TrainArgs.device: {self.device!r}, but this machine has "
                                  + (f"{n} CUDA device(s) (0..{n - 1})" if n else "no CUDA device")
                                  + ": use --device cpu or auto")
        if self.runs_dir is not None and Path(self.runs_dir).exists() and not Path(self.runs_dir).is_dir():
            raise ConfigError(f"TrainArgs.runs_dir: {self.runs_dir!r} is a file, not a directory")
        if self.hyper is not None:
            check_hyper(self.algo, self.hyper)
        names = profile_names()
        if self.profile not in names:
            from vinepaper.config import did_you_mean

            raise ConfigError(f"TrainArgs.profile: unknown profile {self.profile!r}.{did_you_mean(self.profile, names)}"
                              f" Use one of {', '.join(names)} (data/profiles.json)")


def field_help(cls) -> dict[str, str]:
    """Each field's comment in the source of dataclass ``cls`` (``name: type = default  # comment``): the help
    text of the command line generated from it."""
    import inspect
    import re

    out = {}
    for line in inspect.getsource(cls).splitlines():
        m = re.match(r"\s+(\w+): [^=]+=.*?#\s*(.+)$", line)
        if m:
            out[m.group(1)] = m.group(2).strip()
    return out


def resume_command(args: TrainArgs) -> str:
    """The ``vinepaper train`` command that continues the run of ``args``: the run's name
    (:attr:`vinepaper.paths.RunId.flags`), the map, and every other field that is not at its default (``resume``
    aside: the command resumes), ``--hyper`` as JSON."""
    import dataclasses
    import json
    import shlex

    parts = ["vinepaper", "train", *shlex.split(paths.RunId(args.profile, args.algo, args.seed).flags),
             "--map", args.map_source]
    for f in dataclasses.fields(TrainArgs):
        value = getattr(args, f.name)
        if f.name in ("algo", "seed", "profile", "map_source", "resume", "hyper") or value == f.default:
            continue
        flag = f.name.replace("_", "-")
        if isinstance(f.default, bool):
            parts.append(f"--{flag}" if value else f"--no-{flag}")
        else:
            parts += [f"--{flag}", str(value)]
    for key, value in sorted((args.hyper or {}).items()):  # each as JSON, which --hyper reads back as the same value
        parts += ["--hyper", f"{key}={json.dumps(value)}"]
    return " ".join(shlex.quote(p) for p in parts)


def run_dir(args: TrainArgs) -> Path:
    """``runs/<profile>/<algo>-seed<seed>/`` (under ``args.runs_dir`` when given)."""
    return paths.RunId(args.profile, args.algo, args.seed).dir(args.runs_dir)


@dataclass(frozen=True)
class RunSpec:
    """What a :class:`TrainArgs` means under its profile, resolved once (:func:`resolve`); the training loop reads
    nothing else."""

    args: TrainArgs
    profile: object  # vinepaper.profiles.Profile
    budget: object  # the profile's vinepaper.profiles.Budget for this algorithm
    hyper: dict  # the profile's hyperparameters, then the run's own --hyper overrides, checked
    n_envs: int  # parallel robots
    total_timesteps: int | None  # [steps] the budget (None: the episode budget alone)
    total_episodes: int | None  # [episodes] the episode budget (None: the step budget alone)
    params: object  # vinepaper.sim.mdp.MDPParams of training (the profile's step limit and reward)
    run: Path  # the run directory

    @property
    def eval_every(self) -> int:
        """[steps] the periodic evaluation's interval: this algorithm's, else the profile's."""
        return self.budget.eval_every or self.profile.eval_every

    def config(self, task_name: str, threads: int) -> dict:
        """The run's ``config.json``."""
        return {"args": asdict(self.args), "profile": self.args.profile, "profile_spec": self.profile.to_json(),
                "n_envs": self.n_envs, "total_timesteps": self.total_timesteps,
                "total_episodes": self.total_episodes, "hyper": self.hyper, "mdp": asdict(self.params),
                "task": task_name, "threads": threads}


def resolve(args: TrainArgs) -> RunSpec:
    """``args`` under its profile; an unknown algorithm, a bad reward setting or hyperparameter is refused here,
    before anything is written."""
    from vinepaper.profiles import load_profile
    from vinepaper.sim.mdp import MDPParams

    check_algo(args.algo)
    prof = load_profile(args.profile)
    budget = prof.budget(args.algo)
    reward = prof.reward_params()
    hyper = {**budget.hyper, **(args.hyper or {})}
    if args.hyper:
        check_hyper(args.algo, hyper)
    return RunSpec(args=args, profile=prof, budget=budget, hyper=hyper,
                   n_envs=args.n_envs if args.n_envs is not None else prof.n_envs,
                   total_timesteps=args.total_timesteps if args.total_timesteps is not None
                   else budget.total_timesteps, total_episodes=budget.total_episodes,
                   params=MDPParams(max_steps=prof.max_steps, reward=reward), run=run_dir(args))
