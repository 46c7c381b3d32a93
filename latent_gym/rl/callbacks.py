"""A stable-baselines3 callback for the success rate of a task's episodes."""

from __future__ import annotations

from collections import deque

from stable_baselines3.common.callbacks import BaseCallback


class SuccessRateCallback(BaseCallback):
    """Log the success rate of finished episodes (``info["is_success"]`` at their last step).

    ``curve`` holds ``(timesteps, success rate over the last `window` episodes)`` after every
    finished episode; the same value goes to SB3's logger as ``rollout/success_rate``.
    """

    def __init__(self, window: int = 20, verbose: int = 0):
        super().__init__(verbose)
        self.recent: deque[float] = deque(maxlen=window)
        self.curve: list[tuple[int, float]] = []

    def _on_step(self) -> bool:
        for info, done in zip(self.locals["infos"], self.locals["dones"]):
            if done:
                self.recent.append(float(bool(info.get("is_success", False))))
                self.curve.append((self.num_timesteps, sum(self.recent) / len(self.recent)))
        if self.recent:
            self.logger.record("rollout/success_rate", self.curve[-1][1])
        return True
