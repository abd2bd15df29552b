"""The training progress bar: environment steps of the whole run, with rate and ETA.

One callback for every agent (SB3's and vinepaper's recurrent ones). It uses ``tqdm.auto``: a widget in
JupyterLab (ipywidgets, in the lock), text in a terminal. It counts the run's steps, not the call's, so a
resumed run or a second ``learn()`` call shows where the run stands (SB3's own bar counts each call from zero
and, given an absolute target, shows ``300/-500``).
"""

from __future__ import annotations

from stable_baselines3.common.callbacks import BaseCallback


class ProgressBar(BaseCallback):
    """``tqdm`` over ``[model.num_timesteps at the start, the call's target]`` environment steps.

    :param desc: the bar's label (e.g. ``"sac seed 0"``).
    """

    def __init__(self, desc: str | None = None):
        super().__init__()
        self.desc = desc
        self.bar = None
        #: ``(steps, total)`` the bar showed when the last ``learn()`` call ended
        self.last: tuple[int, int] | None = None

    def _on_training_start(self) -> None:
        from tqdm.auto import tqdm

        start = int(self.model.num_timesteps)
        target = int(self.locals.get("end") or self.locals["total_timesteps"])  # SB3: the absolute target
        self.bar = tqdm(total=max(target, start), initial=start, desc=self.desc, unit="step", unit_scale=True,
                        dynamic_ncols=True, smoothing=0.05)

    def _advance(self) -> None:
        now = int(self.model.num_timesteps)
        if now > self.bar.total:  # the last vector step (or rollout) overshoots the target by under one batch
            self.bar.total = now
        self.bar.update(now - self.bar.n)

    def _on_step(self) -> bool:
        self._advance()
        return True

    def _on_training_end(self) -> None:
        if self.bar is not None:
            self._advance()
            self.last = (int(self.bar.n), int(self.bar.total))
            self.bar.close()
            self.bar = None
