"""Stable-Baselines3 callbacks shared by the trainers (kept apart so the registry stays light)."""

from __future__ import annotations

from typing import Any

from stable_baselines3.common.callbacks import BaseCallback

from hrc_asp.policies.episode_log import EpisodeLogger


class EpisodeBudgetCallback(BaseCallback):
    """Stops Stable-Baselines3 training when the logger's episode budget is used up."""

    def __init__(self, logger: EpisodeLogger, progress: Any = None) -> None:
        super().__init__()
        self.episode_logger = logger
        self.progress = progress  # anything with update(n), e.g. a tqdm bar
        self._seen = 0

    def _on_step(self) -> bool:
        done = len(self.episode_logger.records)
        if self.progress is not None and done > self._seen:
            self.progress.update(done - self._seen)
        self._seen = done
        return not self.episode_logger.exhausted
