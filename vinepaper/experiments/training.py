"""Training one agent for one seed under a profile: the single function behind ``vinepaper train`` and
notebook 04. The run's settings are resolved once (:mod:`.runspec`), the loop's callbacks are in
:mod:`.callbacks`, and the run directory's files in :mod:`.rundir`.

An interrupted run resumes from its last checkpoint exactly: the episode log is cut back to the episodes the
checkpoint had seen and the run goes on as if it had never stopped, so nothing is lost, written twice or
changed.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import asdict
from pathlib import Path

from vinepaper.agents.factory import agent_env, make_agent
from vinepaper.config import CheckpointError
from vinepaper.experiments import rundir
from vinepaper.experiments.callbacks import TrainingInterrupted, callbacks, first_ctrl_c
from vinepaper.experiments.rundir import POLICY_FILE, export_policy, model_file, save_atomic
from vinepaper.experiments.runspec import TrainArgs, field_help, resolve, resume_command, run_dir
from vinepaper.io import write_json
from vinepaper.sim.tasks import general_eval_task

__all__ = ["POLICY_FILE", "TrainArgs", "TrainingInterrupted", "available_cores", "export_policy", "field_help",
           "general_eval_task", "model_file", "resume_command", "run_dir", "set_threads", "train",
           "train_or_install"]


def _after_checkpoint(run: Path, state: dict) -> None:
    """Called after every checkpoint (a seam for tests that simulate a crash there)."""


def available_cores() -> int:
    """The CPU cores this process may run on (its affinity mask, else the machine's count)."""
    from vinepaper.limits import cores

    return cores()


def set_threads(n: int | None) -> int:
    """Use ``n`` CPU threads in this process: torch's intra-op pool and numba's (the BLAS and OpenMP pools of child
    processes follow ``OMP_NUM_THREADS``/``MKL_NUM_THREADS``, set here too). Default: ``$OMP_NUM_THREADS`` when
    set, else :func:`available_cores`. Returns the number used.

    ``$NUMBA_NUM_THREADS`` is set only while numba is not yet imported: numba sizes its pool from it once, and
    re-reads it at every compilation, refusing a value that differs from the pool it launched; numba's threads of
    this process are set by ``numba.set_num_threads`` instead."""
    import sys

    import torch

    from vinepaper import limits

    if n is None:  # the environment's setting, at most every core (more only oversubscribes them)
        env = os.environ.get("OMP_NUM_THREADS", "")
        n = min(int(env), limits.max_threads()) if env.isdigit() and int(env) > 0 else available_cores()
    n = int(n)
    if n < 1:
        raise ValueError(f"threads must be >= 1, got {n}")
    limits.check_at_most("threads", n, limits.max_threads(), "the cores this process may use")
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS") if "numba" in sys.modules else \
            ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
        os.environ[var] = str(n)
    try:  # numba first: starting its threading layer may reset the OpenMP pool torch uses
        import numba

        numba.set_num_threads(min(n, numba.config.NUMBA_NUM_THREADS))
    except (ImportError, ValueError):
        pass
    torch.set_num_threads(n)
    return n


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
    from vinepaper.agents.registry import agent_spec, path_settings
    from vinepaper.agents.vecenv import VineyardVecEnv
    from vinepaper.experiments import checkpoint as ckpt
    from vinepaper.experiments.evaluation import evaluate_on_routes
    from vinepaper.sim.env import make_task

    args = args or TrainArgs()
    if not isinstance(args, TrainArgs):
        raise TypeError(f"train() takes a TrainArgs (or keyword overrides), got {type(args).__name__}: "
                        "train(TrainArgs(profile='smoke')) or train(profile='smoke')")
    if overrides:
        from vinepaper.config import from_dict

        args = from_dict(TrainArgs, {**asdict(args), **overrides})
    rs = resolve(args)  # every setting checked before anything is written
    hyper, n_envs, total, max_episodes, run = rs.hyper, rs.n_envs, rs.total_timesteps, rs.total_episodes, rs.run
    ck, state_file = run / "checkpoints", run / "checkpoints" / "state.json"
    if not args.resume and run.exists() and any(run.iterdir()):  # start over, keeping what was there
        kept = run.with_name(f"{run.name}.previous-{time.strftime('%Y%m%d-%H%M%S')}")
        run.rename(kept)
        print(f"--no-resume: the previous run in {run} was moved to {kept}")
    state = rundir.read_state(state_file) if args.resume and state_file.exists() else {}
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
            rundir.check_logs(run, state, total)
        else:
            raise CheckpointError(f"{state_file} is from an older vinepaper (no 'checkpoint' entry), whose checkpoints "
                               "cannot resume exactly: finish the run with that version, or delete "
                               f"{ck} and the run's episodes.csv and eval.csv to start it over")
    finished = (run / "summary.json").exists() and (run / model_file(args.algo, "model")).exists()
    threads = set_threads(args.threads)
    params = rs.params
    task = make_task(args.map_source, kind=rs.profile.task)  # a missing map is named before the run directory exists
    run.mkdir(parents=True, exist_ok=True)
    eval_task = task if rs.profile.task == "paper" else general_eval_task(task)
    config = rs.config(task.name, threads)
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

    env = VecMonitor(agent_env(args.algo, VineyardVecEnv(n_envs, task, params=params, seed=args.seed), hyper))
    how = path_settings(args.algo, hyper)  # a path-conditioned agent: weighted A*'s path in its observation
    if state:  # everything a resume needs is read and checked in memory first: a refused resume writes nothing
        try:
            model = ckpt.load_agent(args.algo, ck_dir / ckpt.MODEL, env=env, device=args.device)
            if needs_buffer:
                ckpt.load_buffer(model, ck_dir / ckpt.BUFFER)
            extra, _ = savefile.load(ck_dir / "callbacks.safetensors")
            resumed_ret, resumed_len = rundir.episode_counters(extra, n_envs, ck_dir)
        except (ValueError, KeyError, TypeError, OSError) as exc:
            env.close()
            raise CheckpointError(f"the checkpoint {ck_dir} cannot be resumed ({exc}); nothing was changed: restore "
                                  f"it, or delete {ck} and the run's episodes.csv and eval.csv to start over") from None
    write_json(run / "config.json", config)
    write_json(run / "versions.json", rundir.versions())
    if state:
        rundir.truncate_episode_log(run / "episodes.csv", state["episodes"])
        rundir.truncate_eval_log(run / "eval.csv", state["timesteps"])
    else:
        for stale in ("episodes.csv", "eval.csv"):
            (run / stale).unlink(missing_ok=True)
        model = make_agent(args.algo, env, hyper, seed=args.seed, device=args.device)
    model.set_logger(configure(str(run / "tb"), ["tensorboard", "csv"]))

    EpisodeLog, Periodic = callbacks()
    episodes = EpisodeLog(run / "episodes.csv", state.get("episodes", 0), max_episodes)

    def evaluate(m):
        if how is not None:
            from vinepaper.agents.pathfollow import PathPolicy

            m = PathPolicy(m, how[0], how[1])
        return evaluate_on_routes(m, eval_task, params, episodes_per_route=rs.profile.eval_episodes_per_route)

    periodic = Periodic(rs.eval_every, rs.profile.checkpoint_every, run, evaluate, episodes, state, env, hyper,
                        after_checkpoint=lambda run, state: _after_checkpoint(run, state))
    if state:
        episodes.ret, episodes.len = resumed_ret, resumed_len
        ckpt.restore(model, env, savefile.load(ck_dir / ckpt.RUNTIME)[0])
    budget = (total - model.num_timesteps) if total else 10**12
    t0 = time.perf_counter()
    trained = budget > 0 and (max_episodes is None or episodes.n_episodes < max_episodes)
    if trained:
        with first_ctrl_c(periodic):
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
    save_atomic(model, run / model_file(model, "model"), hyper)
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
