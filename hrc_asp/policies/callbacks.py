"""Stable-Baselines3 callbacks shared by the learners."""

from __future__ import annotations

from typing import Any

from stable_baselines3.common.callbacks import BaseCallback

from hrc_asp.policies.episode_log import EpisodeLogger
from hrc_asp.policies.telemetry import Telemetry


class EpisodeBudgetCallback(BaseCallback):
    """Stops Stable-Baselines3 training when the logger's episode budget is used up.

    With ``telemetry``, each finished episode's metrics are recorded and the model's logger
    (the telemetry's, with the learner's own scalars) dumped, once per episode.
    """

    def __init__(self, logger: EpisodeLogger, progress: Any = None,
                 telemetry: Telemetry | None = None) -> None:
        super().__init__()
        self.episode_logger = logger
        self.progress = progress  # anything with update(n), e.g. a tqdm bar
        self.telemetry = telemetry
        self._seen = 0

    def _on_step(self) -> bool:
        done = len(self.episode_logger.records)
        if done > self._seen:
            if self.progress is not None:
                self.progress.update(done - self._seen)
            if self.telemetry is not None:
                self.telemetry.episodes(self.episode_logger.records)
        self._seen = done
        return not self.episode_logger.exhausted
