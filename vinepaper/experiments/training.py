"""Training one agent for one seed under a profile: the single function behind ``vinepaper train`` and
notebook 04.

A run directory ``runs/<profile>/<algo>-seed<seed>/`` holds:

* ``config.json`` — the resolved configuration (profile, budgets, hyperparameters, map, robots, device);
* ``versions.json`` — Python, torch, SB3, numpy, vinepaper and its git commit;
* ``episodes.csv`` — one row per finished episode (return, length, success, end reason, timesteps);
* ``eval.csv`` — the periodic deterministic evaluation on the training routes;
* ``tb/`` — TensorBoard scalars; ``checkpoints/`` — the latest checkpoint (:mod:`.checkpoint`: agent, runtime
  state, replay buffer; ``state.json`` names it); ``model.safetensors`` (last) and ``best_model.safetensors``
  (best evaluation), all data only;
* ``policy.safetensors`` — the weights acting needs (:mod:`vinepaper.agents.policyfile`), what evaluation reads.

An interrupted run resumes from its last checkpoint exactly: the episode log is cut back to the episodes the
checkpoint had seen and the run goes on as if it had never stopped, so nothing is lost, written twice or
changed.
"""

from __future__ import annotations

import csv
import json
import os
import platform
import subprocess
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from vinepaper import paths
from vinepaper.agents.registry import check_algo, check_hyper, make_agent
from vinepaper.config import CheckpointError
from vinepaper.io import atomic_write, write_json
from vinepaper.profiles import load_profile

EPISODE_FIELDS = ("episode", "timesteps", "robot", "return", "length", "success", "end_reason")


@dataclass(frozen=True)
class TrainArgs:
    """Arguments of one training run (every field is also a papermill parameter of notebook 04)."""

    algo: str = "ppo"  # an agent of vinepaper.agents.registry.ALGOS (ppo, sac, td3: the paper's; variants, ablations)
    seed: int = 0  # fixes the whole run: networks, exploration, episode draws
    profile: str = "quick"  # a profile of data/profiles.json; notebook 04 defaults to smoke (seconds)
    map_source: str = "auto"  # auto, aerial or synthetic (vinepaper.sim.terrain.MAP_CHOICES)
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
        from vinepaper.sim.terrain import MAP_CHOICES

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
            from vinepaper.agents.registry import check_hyper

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


def available_cores() -> int:
    """The CPU cores this process may run on (its affinity mask, else the machine's count)."""
    from vinepaper.limits import cores

    return cores()


def set_threads(n: int | None) -> int:
    """Use ``n`` CPU threads in this process: torch's intra-op pool and numba's (the BLAS and OpenMP pools of child
    processes follow ``OMP_NUM_THREADS``/``MKL_NUM_THREADS``, set here too). Default: ``$OMP_NUM_THREADS`` when
    set, else :func:`available_cores`. Returns the number used."""
    import torch

    from vinepaper import limits

    if n is None:  # the environment's setting, at most every core (more only oversubscribes them)
        env = os.environ.get("OMP_NUM_THREADS", "")
        n = min(int(env), limits.max_threads()) if env.isdigit() and int(env) > 0 else available_cores()
    n = int(n)
    if n < 1:
        raise ValueError(f"threads must be >= 1, got {n}")
    limits.check_at_most("threads", n, limits.max_threads(), "the cores this process may use")
    try:  # numba first: starting its threading layer may reset the OpenMP pool torch uses
        import numba

        numba.set_num_threads(min(n, numba.config.NUMBA_NUM_THREADS))
    except (ImportError, ValueError):
        pass
    torch.set_num_threads(n)
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
        os.environ[var] = str(n)
    return n


def general_eval_task(task, n_segments: int = 20):
    """The periodic evaluation of a ``general`` run: the first route of ``n_segments`` of its pool's segments,
    spread evenly over the pool (half aerial crops, half synthetic vineyards in the default pool), so an
    evaluation costs about what the paper profile's does rather than the whole pool's 768 routes."""
    from dataclasses import replace as _replace

    from vinepaper.sim.mdp import Task

    segs = task.segments
    pick = np.unique(np.linspace(0, len(segs) - 1, min(n_segments, len(segs))).round().astype(int))
    return Task(f"{task.name}[eval {len(pick)} routes]", tuple(_replace(segs[i], routes=segs[i].routes[:1])
                                                              for i in pick))


def run_dir(args: TrainArgs) -> Path:
    return paths.RunId(args.profile, args.algo, args.seed).dir(args.runs_dir)


def versions() -> dict:
    import gymnasium
    import stable_baselines3
    import torch

    from vinepaper import __version__

    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=paths.ROOT, capture_output=True, text=True,
                                timeout=5).stdout.strip() or "unknown"
        dirty = bool(subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=paths.ROOT,
                                    capture_output=True, text=True, timeout=5).stdout.strip())
    except (OSError, subprocess.SubprocessError):
        commit, dirty = "unknown", False
    return {"python": platform.python_version(), "torch": torch.__version__, "stable_baselines3":
            stable_baselines3.__version__, "gymnasium": gymnasium.__version__, "numpy": np.__version__,
            "vinepaper": __version__, "git_commit": commit, "git_dirty": dirty, "machine": platform.machine()}


def _save_atomic(model, path: Path, hyper: dict) -> None:
    from vinepaper.experiments.checkpoint import save_agent

    save_agent(model, path, hyper)  # atomic itself (vinepaper.agents.savefile.save)


def _after_checkpoint(run: Path, state: dict) -> None:
    """Called after every checkpoint (a seam for tests that simulate a crash there)."""


# ------------------------------------------------------------------------------------------- callbacks
def _callbacks():
    from stable_baselines3.common.callbacks import BaseCallback

    class EpisodeLog(BaseCallback):
        """Append each finished episode to ``episodes.csv``; stop at an episode budget."""

        def __init__(self, path: Path, start_episode: int, max_episodes: int | None) -> None:
            super().__init__()
            self.path, self.n_episodes, self.max_episodes = path, start_episode, max_episodes
            self.fh = None
            self.ret = self.len = None  # each robot's running episode return and length (restored on resume)

        def _on_training_start(self) -> None:
            new = not self.path.exists() or self.path.stat().st_size == 0
            self.fh = open(self.path, "a", newline="")
            self.writer = csv.writer(self.fh)
            if new:
                self.writer.writerow(EPISODE_FIELDS)
            n = self.training_env.num_envs
            if self.ret is None:
                self.ret, self.len = np.zeros(n), np.zeros(n, dtype=np.int64)

        def _on_step(self) -> bool:
            rewards, dones, infos = self.locals["rewards"], self.locals["dones"], self.locals["infos"]
            self.ret += rewards
            self.len += 1
            for i in np.flatnonzero(dones):
                info = infos[i]
                self.writer.writerow([self.n_episodes, self.num_timesteps, i, f"{self.ret[i]:.6g}", int(self.len[i]),
                                      int(bool(info.get("is_success", False))), info.get("end_reason", "")])
                self.n_episodes += 1
                self.ret[i], self.len[i] = 0.0, 0
                if self.max_episodes is not None and self.n_episodes >= self.max_episodes:
                    self.fh.flush()
                    return False
            if dones.any():
                self.fh.flush()
            return True

        def _on_training_end(self) -> None:
            if self.fh:
                self.fh.close()

    class Periodic(BaseCallback):
        """Every ``every`` timesteps: evaluate (keep the best model) and checkpoint (with the episode count).

        An on-policy agent (PPO) checkpoints at the start of its next rollout, where nothing of a half-collected
        rollout is lost; the others at once. After a first Ctrl-C (:attr:`interrupted`) the run checkpoints at the
        next such point and stops.
        """

        def __init__(self, every_eval, every_ckpt, run: Path, evaluate, episodes: EpisodeLog, state: dict,
                     env, hyper: dict):
            super().__init__()
            self.every_eval, self.every_ckpt, self.run, self.evaluate = every_eval, every_ckpt, run, evaluate
            self.episodes, self.state, self.env, self.hyper = episodes, state, env, hyper
            self.next_eval = state.get("next_eval", every_eval)
            self.next_ckpt = state.get("next_ckpt", every_ckpt)
            self.pending = False  # an on-policy checkpoint waits for the next rollout's start
            self.interrupted = False
            self.stop = False

        def _on_policy(self) -> bool:
            return hasattr(self.model, "rollout_buffer")

        def _on_rollout_start(self) -> None:
            if self.pending:
                self.pending = False
                self.checkpoint()
                self.stop = self.interrupted

        def _on_step(self) -> bool:
            if self.stop:
                return False
            if self.num_timesteps >= self.next_eval:
                self.next_eval += self.every_eval
                self._eval()
            if self.num_timesteps >= self.next_ckpt or self.interrupted:
                if self.num_timesteps >= self.next_ckpt:
                    self.next_ckpt += self.every_ckpt
                if self._on_policy():
                    self.pending = True
                else:
                    self.checkpoint()
                    if self.interrupted:
                        return False
            return True

        def _eval(self):
            rate, mean_ret = self.evaluate(self.model)
            self.state["last_eval"] = self.num_timesteps
            self.logger.record("eval/success_rate", rate)
            self.logger.record("eval/mean_return", mean_ret)
            self.logger.dump(self.num_timesteps)
            path = self.run / "eval.csv"
            new = not path.exists()
            with open(path, "a", newline="") as fh:
                w = csv.writer(fh)
                if new:
                    w.writerow(["timesteps", "episodes", "success_rate", "mean_return"])
                w.writerow([self.num_timesteps, self.episodes.n_episodes, rate, f"{mean_ret:.6g}"])
            if rate >= self.state.get("best_success", -1.0):
                self.state["best_success"] = rate
                _save_atomic(self.model, self.run / model_file(self.model, "best_model"), self.hyper)

        def checkpoint(self):
            from vinepaper.agents import savefile
            from vinepaper.experiments import checkpoint as ckpt

            ck = self.run / "checkpoints"
            ck.mkdir(exist_ok=True)
            if self.episodes.fh and not self.episodes.fh.closed:
                self.episodes.fh.flush()
            name = ckpt.write(ck, self.model, self.env, self.hyper)
            extra = {"episode_ret": self.episodes.ret, "episode_len": self.episodes.len}
            savefile.save(ck / name / "callbacks.safetensors", extra, {"kind": "callbacks"})
            self.state.update({"checkpoint": name, "timesteps": self.num_timesteps,
                               "episodes": self.episodes.n_episodes, "next_eval": self.next_eval,
                               "next_ckpt": self.next_ckpt})
            write_json(ck / "state.json", self.state)  # last: from now on this checkpoint is the one
            ckpt.prune(ck, name)
            _after_checkpoint(self.run, self.state)

    return EpisodeLog, Periodic


class TrainingInterrupted(KeyboardInterrupt):
    """Ctrl-C stopped a training run after it saved a checkpoint; :attr:`command` resumes it."""

    def __init__(self, run: Path, timesteps: int, command: str) -> None:
        super().__init__(f"interrupted at {timesteps:,} timesteps; checkpoint saved in {run / 'checkpoints'}. "
                         f"Resume with: {command}")
        self.run, self.timesteps, self.command = run, timesteps, command


def resume_command(args: TrainArgs) -> str:
    """The ``vinepaper train`` command that continues the run of ``args``."""
    import shlex

    parts = ["vinepaper", "train", "--algo", args.algo, "--seed", str(args.seed), "--profile", args.profile,
             "--map", args.map_source]
    for name in ("n_envs", "total_timesteps", "threads", "runs_dir"):
        v = getattr(args, name)
        if v is not None:
            parts += ["--" + name.replace("_", "-"), str(v)]
    if args.device != "auto":
        parts += ["--device", args.device]
    for key, value in sorted((args.hyper or {}).items()):  # each as JSON, which --hyper reads back as the same value
        import json

        parts += ["--hyper", f"{key}={json.dumps(value)}"]
    return " ".join(shlex.quote(p) for p in parts)


# ------------------------------------------------------------------------------------------------- train
def train(args: TrainArgs | None = None, **overrides) -> Path:
    """Train ``args.algo`` with ``args.seed`` under ``args.profile``; return the run directory.

    Resumes from the last checkpoint when ``args.resume`` and one exists, exactly: the resumed run writes the
    same episode log and reaches the same weights as one never interrupted (:mod:`.checkpoint`). A finished run
    is left as it is (its ``policy.safetensors`` written if it is missing). The first Ctrl-C saves a checkpoint
    at the next safe point and raises :class:`TrainingInterrupted`, whose message says how to resume.
    """
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.utils import set_random_seed

    from vinepaper.agents import savefile
    from vinepaper.agents.registry import agent_spec
    from vinepaper.agents.vecenv import VineyardVecEnv
    from vinepaper.experiments import checkpoint as ckpt
    from vinepaper.experiments.evaluation import evaluate_on_routes
    from vinepaper.sim.env import make_task
    from vinepaper.sim.mdp import MDPParams

    args = args or TrainArgs()
    if not isinstance(args, TrainArgs):
        raise TypeError(f"train() takes a TrainArgs (or keyword overrides), got {type(args).__name__}: "
                        "train(TrainArgs(profile='smoke')) or train(profile='smoke')")
    if overrides:
        from vinepaper.config import from_dict

        args = from_dict(TrainArgs, {**asdict(args), **overrides})
    check_algo(args.algo)
    prof = load_profile(args.profile)
    spec = prof.budget(args.algo)
    reward = prof.reward_params()  # an unknown or out-of-range reward setting, before anything is written
    hyper = {**spec.hyper, **(args.hyper or {})}  # the profile's, then the run's own overrides
    if args.hyper:
        check_hyper(args.algo, hyper)
    n_envs = args.n_envs if args.n_envs is not None else prof.n_envs
    total = args.total_timesteps if args.total_timesteps is not None else spec.total_timesteps
    max_episodes = spec.total_episodes
    run = run_dir(args)
    ck, state_file = run / "checkpoints", run / "checkpoints" / "state.json"
    if not args.resume and run.exists() and any(run.iterdir()):  # start over, keeping what was there
        kept = run.with_name(f"{run.name}.previous-{time.strftime('%Y%m%d-%H%M%S')}")
        run.rename(kept)
        print(f"--no-resume: the previous run in {run} was moved to {kept}")
    state = _read_state(state_file) if args.resume and state_file.exists() else {}
    aspec = agent_spec(args.algo)
    needs_buffer = aspec.networks is not None or "buffer_size" in aspec.defaults
    if state and (run / "config.json").exists():  # a resume continues the run it was, or says so
        was = json.loads((run / "config.json").read_text()).get("hyper")
        if was is not None and was != json.loads(json.dumps(hyper)):
            from vinepaper.config import ConfigError

            raise ConfigError(f"{run} was started with hyperparameters {was}, not {hyper}: resume it with the same "
                              "--hyper, or start it over with --no-resume")
    if state:  # refuse an incomplete checkpoint before anything is changed
        if "checkpoint" in state:
            ck_dir = ckpt.check(ck, state, needs_buffer)
            _check_logs(run, state, total)
        else:
            raise CheckpointError(f"{state_file} is from an older vinepaper (no 'checkpoint' entry), whose checkpoints "
                               "cannot resume exactly: finish the run with that version, or delete "
                               f"{ck} and the run's episodes.csv and eval.csv to start it over")
    finished = (run / "summary.json").exists() and (run / model_file(args.algo, "model")).exists()
    threads = set_threads(args.threads)
    params = MDPParams(max_steps=prof.max_steps, reward=reward)
    task = make_task(args.map_source, kind=prof.task)  # a missing map is named before the run directory exists
    run.mkdir(parents=True, exist_ok=True)
    eval_task = task if prof.task == "paper" else general_eval_task(task)
    config = {"args": asdict(args), "profile": args.profile, "profile_spec": prof.to_json(), "n_envs": n_envs,
              "total_timesteps": total, "total_episodes": max_episodes, "hyper": hyper,
              "mdp": asdict(params), "task": task.name, "threads": threads}
    if finished and args.resume and (run / "config.json").exists():
        old = json.loads((run / "config.json").read_text())
        same = {k: old.get(k) for k in ("total_timesteps", "total_episodes", "hyper", "n_envs", "task")} == \
            {k: config[k] for k in ("total_timesteps", "total_episodes", "hyper", "n_envs", "task")}
        if same:  # a finished run: nothing to do but what a kill after the final save left undone
            if not (run / POLICY_FILE).exists():
                export_policy(run)
            return run

    set_random_seed(args.seed)
    from stable_baselines3.common.vec_env import VecMonitor

    env = VecMonitor(VineyardVecEnv(n_envs, task, params=params, seed=args.seed))
    if state:  # everything a resume needs is read and checked in memory first: a refused resume writes nothing
        try:
            model = ckpt.load_agent(args.algo, ck_dir / ckpt.MODEL, env=env, device=args.device)
            if needs_buffer:
                ckpt.load_buffer(model, ck_dir / ckpt.BUFFER)
            extra, _ = savefile.load(ck_dir / "callbacks.safetensors")
            resumed_ret, resumed_len = _episode_counters(extra, n_envs, ck_dir)
        except (ValueError, KeyError, TypeError, OSError) as exc:
            env.close()
            raise CheckpointError(f"the checkpoint {ck_dir} cannot be resumed ({exc}); nothing was changed: restore "
                                  f"it, or delete {ck} and the run's episodes.csv and eval.csv to start over") from None
    write_json(run / "config.json", config)
    write_json(run / "versions.json", versions())
    if state:
        _truncate_episode_log(run / "episodes.csv", state["episodes"])
        _truncate_eval_log(run / "eval.csv", state["timesteps"])
    else:
        for stale in ("episodes.csv", "eval.csv"):
            (run / stale).unlink(missing_ok=True)
        model = make_agent(args.algo, env, hyper, seed=args.seed, device=args.device)
    if getattr(model, "warmup_policy", "n/a") is None and model.config.warmup == "tracker":
        from vinepaper.experiments.demos import TrackerWarmup

        model.warmup_policy = TrackerWarmup()
    model.set_logger(configure(str(run / "tb"), ["tensorboard", "csv"]))

    EpisodeLog, Periodic = _callbacks()
    episodes = EpisodeLog(run / "episodes.csv", state.get("episodes", 0), max_episodes)

    def evaluate(m):
        return evaluate_on_routes(m, eval_task, params, episodes_per_route=prof.eval_episodes_per_route)

    periodic = Periodic(spec.eval_every or prof.eval_every, prof.checkpoint_every, run, evaluate, episodes, state,
                        env, hyper)
    if state:
        episodes.ret, episodes.len = resumed_ret, resumed_len
        ckpt.restore(model, env, savefile.load(ck_dir / ckpt.RUNTIME)[0])
    budget = (total - model.num_timesteps) if total else 10**12
    t0 = time.perf_counter()
    trained = budget > 0 and (max_episodes is None or episodes.n_episodes < max_episodes)
    if trained:
        with _first_ctrl_c(periodic):
            from vinepaper.agents.progress import ProgressBar

            bar = [ProgressBar(f"{args.algo} seed {args.seed}")] if args.progress_bar else []
            model.learn(budget, callback=[episodes, periodic, *bar], reset_num_timesteps=False)
        if periodic.interrupted:
            env.close()
            raise TrainingInterrupted(run, model.num_timesteps, resume_command(args))
        periodic.checkpoint()
    else:
        periodic.init_callback(model)
        episodes.init_callback(model)
    if state.get("last_eval") != model.num_timesteps:  # the last periodic evaluation may already be this one
        periodic._eval()
    _save_atomic(model, run / model_file(model, "model"), hyper)
    env.close()
    export_policy(run)
    from vinepaper import provenance
    from vinepaper.sim.world import World

    world = World(args.map_source)
    write_json(run / "summary.json", {"timesteps": model.num_timesteps, "episodes": episodes.n_episodes,
                                        "wall_s_this_session": time.perf_counter() - t0,
                                        "best_success": state.get("best_success"),
                                        "provenance": provenance.stamp(profile=args.profile,
                                                                       map_name=world.map_name,
                                                                       map_sha256=world.map_sha256,
                                                                       policy=run / POLICY_FILE)})
    return run


def _episode_counters(extra, n_envs: int, where) -> tuple[np.ndarray, np.ndarray]:
    """Each robot's running episode return and length from a checkpoint's callbacks file, checked."""
    ret, length = np.array(extra["episode_ret"], dtype=np.float64), np.array(extra["episode_len"])
    if ret.shape != (n_envs,) or length.shape != (n_envs,) or length.dtype.kind not in "iu":
        raise ValueError(f"{where}: episode counters of shape {ret.shape}/{length.shape}, expected ({n_envs},)")
    if not np.isfinite(ret).all() or (length < 0).any():
        raise ValueError(f"{where}: episode counters out of range")
    return ret, length.astype(np.int64)


def _read_state(path: Path) -> dict:
    """``checkpoints/state.json``, checked: what resuming needs, of the right kinds."""
    try:
        state = json.loads(path.read_text())
    except (ValueError, OSError) as exc:
        raise CheckpointError(f"{path} is unreadable ({exc}): restore it, or delete {path.parent} and the run's "
                           "episodes.csv and eval.csv to start the run over") from None
    if not isinstance(state, dict):
        raise CheckpointError(f"{path} is not a checkpoint record (a JSON object); restore it or start over")
    for key in ("timesteps", "episodes", "next_eval", "next_ckpt"):
        v = state.get(key)
        if "checkpoint" in state and (isinstance(v, bool) or not isinstance(v, int) or v < 0):
            raise CheckpointError(f"{path}: {key!r} must be a count >= 0, got {v!r}; restore the file or start over")
    if "checkpoint" in state:
        import re

        name = state["checkpoint"]
        if not isinstance(name, str) or not re.fullmatch(r"step-\d{12}", name):
            raise CheckpointError(f"{path}: 'checkpoint' must name a checkpoint of this run (step-<12 digits>), got "
                               f"{name!r}; restore the file or start over")
        best = state.get("best_success")
        if best is not None and (isinstance(best, bool) or not isinstance(best, int | float)
                                 or not 0.0 <= float(best) <= 1.0):
            raise CheckpointError(f"{path}: 'best_success' must be a success rate in [0, 1] or null, got {best!r}; "
                               "restore the file or start over")
        last = state.get("last_eval")
        if last is not None and (isinstance(last, bool) or not isinstance(last, int) or last < 0):
            raise CheckpointError(f"{path}: 'last_eval' must be a timestep count or null, got {last!r}")
    return state


def _check_logs(run: Path, state: dict, total: int | None) -> None:
    """The logs a checkpoint continues: an episode log at least as long as the checkpoint saw, and a budget
    not below what the run already did."""
    n = state["episodes"]
    log = run / "episodes.csv"
    have = max(len(_read_rows(log)) - 1, 0) if log.exists() else 0
    if have < n:
        raise CheckpointError(f"{log} has {have} episodes but the checkpoint {state['checkpoint']!r} saw {n}: restore "
                           "the log (resuming would leave a gap), or delete the run directory to start over")
    if total is not None and state["timesteps"] > total:
        raise CheckpointError(f"the run in {run} is at {state['timesteps']:,} timesteps, beyond the budget of "
                           f"{total:,} asked for: ask for at least that many, or train into another --runs-dir")


def _read_rows(path: Path) -> list[list[str]]:
    with open(path, newline="") as fh:
        return list(csv.reader(fh))


class _first_ctrl_c:
    """While training: the first SIGINT asks ``periodic`` to checkpoint and stop at the next safe point; a second
    one interrupts at once (the default). Outside the main thread (no signals there) it does nothing."""

    def __init__(self, periodic) -> None:
        self.periodic, self.old = periodic, None

    def _handler(self, signum, frame):
        import signal

        self.periodic.interrupted = True
        print("\nCtrl-C: saving a checkpoint at the next safe point, then stopping (Ctrl-C again to stop now)",
              flush=True)
        signal.signal(signal.SIGINT, self.old or signal.default_int_handler)

    def __enter__(self):
        import signal
        import threading

        if threading.current_thread() is threading.main_thread():
            self.old = signal.signal(signal.SIGINT, self._handler)
        return self

    def __exit__(self, *exc) -> None:
        import signal
        import threading

        if self.old is not None and threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGINT, self.old)


POLICY_FILE = paths.POLICY_FILE


def model_file(model_or_algo, stem: str) -> str:
    """The file name of a run's full model ``stem`` (``model``, ``best_model``): a data-only ``.safetensors``
    (:func:`vinepaper.experiments.checkpoint.save_agent`) for every algorithm."""
    return stem + ".safetensors"


def train_or_install(args: TrainArgs, *, use_pretrained: bool = False, pretrained_root=None) -> Path:
    """The run directory of ``args``: installed from ``pretrained/`` when ``use_pretrained`` and a pretrained
    policy of this (profile, algo, seed) exists, else trained (resuming an interrupted run)."""
    from vinepaper.experiments import pretrained

    if not isinstance(use_pretrained, bool):
        raise TypeError(f"use_pretrained must be True or False, got {use_pretrained!r}")
    if use_pretrained and pretrained.available(args.profile, args.algo, args.seed, pretrained_root):
        return pretrained.install(pretrained.pretrained_dir(args.profile, args.algo, args.seed, pretrained_root),
                                  run_dir(args))
    return train(args)


def export_policy(run: Path, which: str = "best") -> Path:
    """Write ``policy.safetensors`` in ``run``: the weights acting needs of its best model (by the periodic evaluation
    on the training routes, never on the test scenarios) or, with ``which="last"``, of its final model.

    This small file is what evaluation reads and what ``pretrained/`` keeps.
    """
    from vinepaper.agents import save_policy

    run = Path(run)
    config = json.loads((run / "config.json").read_text())
    algo = config["args"]["algo"]
    src = run / model_file(algo, "best_model" if which == "best" else "model")
    if which == "best" and not src.exists():
        src = run / model_file(algo, "model")
    if not src.exists():
        raise FileNotFoundError(f"{run} has no {src.name}: has the run finished? (vinepaper train resumes it)")
    from vinepaper.experiments.checkpoint import load_agent

    model = load_agent(algo, src, device="cpu")
    dst = run / POLICY_FILE
    atomic_write(dst, lambda tmp: save_policy(model, tmp))
    return dst


def _keep_rows(path: Path, keep) -> None:
    """Rewrite a CSV log atomically with its header and the data rows for which ``keep(index, row)`` holds."""
    if not path.exists():
        return
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    def write(tmp):
        with open(tmp, "w", newline="") as fh:
            csv.writer(fh).writerows(rows[:1] + [r for k, r in enumerate(rows[1:]) if keep(k, r)])

    atomic_write(path, write)


def _truncate_episode_log(path: Path, n_episodes: int) -> None:
    """Keep the first ``n_episodes`` episodes (those the checkpoint had seen)."""
    _keep_rows(path, lambda k, row: k < n_episodes)


def _truncate_eval_log(path: Path, timesteps: int) -> None:
    """Keep the evaluations made up to the checkpoint."""
    _keep_rows(path, lambda k, row: int(row[0]) <= timesteps)
