"""The training loop's callbacks: the episode log, the periodic evaluation and checkpoint, and Ctrl-C (the first
one saves a checkpoint at the next safe point and stops the run with :class:`TrainingInterrupted`)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from vinepaper.experiments.rundir import EPISODE_FIELDS, model_file, save_atomic
from vinepaper.io import write_json


def callbacks():
    """The two callbacks of a training run, ``(EpisodeLog, Periodic)`` (built on first use: importing this module
    does not import SB3)."""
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

        An agent of SB3's loop (PPO; SB3's SAC and TD3, the path-conditioned agents among them) checkpoints at the
        start of its next rollout, where nothing of a half-collected rollout is lost and an off-policy agent has
        made the updates of the last one (a resume starts a rollout); vinepaper's recurrent agents, whose loop
        keeps its place, at once. After a first Ctrl-C (:attr:`interrupted`) the run checkpoints at the next such
        point and stops.
        """

        def __init__(self, every_eval, every_ckpt, run: Path, evaluate, episodes: EpisodeLog, state: dict,
                     env, hyper: dict, after_checkpoint=None):
            super().__init__()
            self.after_checkpoint = after_checkpoint or (lambda run, state: None)
            self.every_eval, self.every_ckpt, self.run, self.evaluate = every_eval, every_ckpt, run, evaluate
            self.episodes, self.state, self.env, self.hyper = episodes, state, env, hyper
            self.next_eval = state.get("next_eval", every_eval)
            self.next_ckpt = state.get("next_ckpt", every_ckpt)
            self.pending = False  # a checkpoint of SB3's loop waits for the next rollout's start
            self.interrupted = False
            self.stop = False

        def _at_rollout_start(self) -> bool:
            return not hasattr(self.model, "get_runtime")  # SB3's loop (vinepaper's recurrent agents have their own)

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
                if self._at_rollout_start():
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
                save_atomic(self.model, self.run / model_file(self.model, "best_model"), self.hyper)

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
            self.after_checkpoint(self.run, self.state)

    return EpisodeLog, Periodic


class TrainingInterrupted(KeyboardInterrupt):
    """Ctrl-C stopped a training run after it saved a checkpoint; :attr:`command` resumes it."""

    def __init__(self, run: Path, timesteps: int, command: str) -> None:
        super().__init__(f"interrupted at {timesteps:,} timesteps; checkpoint saved in {run / 'checkpoints'}. "
                         f"Resume with: {command}")
        self.run, self.timesteps, self.command = run, timesteps, command


class first_ctrl_c:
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
