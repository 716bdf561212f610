"""One environment wrapper that records every episode, whatever algorithm is training.

All algorithms are measured by :class:`EpisodeLogger`, never by themselves, so their numbers
are comparable: it sits directly on the assembly environment and writes one
:class:`EpisodeRecord` per finished or cut-off episode. It also counts the episode budget:
``exhausted`` turns true after the last budgeted episode, and
:class:`~hrc_asp.policies.callbacks.EpisodeBudgetCallback` stops a Stable-Baselines3 learner
there.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import asdict, dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from hrc_asp.errors import ConfigurationError


@dataclass(frozen=True)
class EpisodeRecord:
    """What one training episode did (deterministic_time: same sequence, eq. 17 deterministic)."""

    episode: int
    sequence: tuple[int, ...]
    assembly_time: float
    deterministic_time: float
    unwanted: bool
    finished: bool
    steps: int
    invalid_actions: int
    reward: float

    def as_row(self) -> dict[str, Any]:
        row = asdict(self)
        row["sequence"] = " ".join(map(str, self.sequence))
        return row


#: The columns of an episode log file (a study's trial log, ``hrc-asp train``'s
#: ``episodes.csv``): who trained, then an :class:`EpisodeRecord` per row.
LOG_COLUMNS = ("algorithm", "setting", "seed", "episode", "sequence", "assembly_time",
               "deterministic_time", "unwanted", "finished", "steps", "invalid_actions",
               "reward")


def log_rows(records: Iterable[EpisodeRecord], algorithm: str, setting: str,
             seed: int) -> list[dict[str, Any]]:
    """The rows of an episode log (:data:`LOG_COLUMNS`) of one run's ``records``."""
    return [{"algorithm": algorithm, "setting": setting, "seed": seed, **record.as_row()}
            for record in records]


class EpisodeLogger(gym.Wrapper):
    """Records each episode of the wrapped assembly environment; counts an episode budget.

    Invalid actions are counted from the mask the step was taken under, so the count is right
    for unmasked agents in ``"penalize"`` mode too.
    """

    def __init__(self, env: gym.Env, budget: int | None = None) -> None:
        super().__init__(env)
        if budget is not None and budget < 1:
            raise ConfigurationError(f"budget must be a positive number of episodes, got {budget}")
        self.budget = budget
        self.records: list[EpisodeRecord] = []
        self._mask: np.ndarray | None = None
        self._steps = 0
        self._invalid = 0
        self._return = 0.0

    @property
    def exhausted(self) -> bool:
        """Whether the episode budget is used up."""
        return self.budget is not None and len(self.records) >= self.budget

    def action_masks(self) -> np.ndarray:
        """Forwarded from the environment (sb3-contrib looks for it on the outermost env)."""
        return self.env.unwrapped.action_masks()

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        observation, info = self.env.reset(**kwargs)
        self._mask = info["action_mask"]
        self._steps = self._invalid = 0
        self._return = 0.0
        return observation, info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        if self._mask is not None and not self._mask[int(action)]:
            self._invalid += 1
        observation, reward, terminated, truncated, info = self.env.step(action)
        self._mask = info["action_mask"]
        self._steps += 1
        self._return += float(reward)
        if terminated or truncated:
            self.records.append(EpisodeRecord(
                episode=len(self.records), sequence=tuple(self.env.unwrapped.sequence()),
                assembly_time=float(info["assembly_time"]),
                deterministic_time=float(info["deterministic_time"]),
                unwanted=bool(info["unwanted"]), finished=bool(info["finished"]),
                steps=self._steps, invalid_actions=self._invalid, reward=self._return))
        return observation, reward, terminated, truncated, info


def find_logger(env: gym.Env | Any) -> EpisodeLogger:
    """The :class:`EpisodeLogger` inside a (possibly wrapped) environment."""
    current = env
    while current is not None:
        if isinstance(current, EpisodeLogger):
            return current
        current = getattr(current, "env", None)
    raise ValueError("the environment has no EpisodeLogger wrapper")  # a learner's bug
