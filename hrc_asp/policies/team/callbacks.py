"""Stable-Baselines3 callbacks of the team learners: the episode log, progress, telemetry.

They read the vector environment's rewards, dones and infos after each step and draw no random
number, so a run's numbers are the same with or without them.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from hrc_asp.checks import is_flag, is_number
from hrc_asp.policies.team.records import TeamEpisodeRecord, team_record
from hrc_asp.policies.team.vec_env import FINAL_INFO
from hrc_asp.policies.telemetry import Telemetry

#: The final-info keys of the team environments recorded per episode, when present.
TEAM_METRICS = ("makespan", "peak_fatigue", "unwanted", "conflicts", "finished",
                "invalid_actions")


def _final(info: dict[str, Any]) -> dict[str, Any]:
    """A slot's info of the step that ended its episode (see
    :class:`~hrc_asp.policies.team.vec_env.KeepFinalInfo`)."""
    return info.get(FINAL_INFO, info)


class TeamEpisodeLog(BaseCallback):
    """Records one :class:`TeamEpisodeRecord` per finished team episode, in the order they
    finish (slots that finish at one step in slot order).

    :param robot_slots: the vector environment's slots that hold a team's robot (the pair's
        vector environment has a human slot beside each).
    """

    def __init__(self, robot_slots: Sequence[int]) -> None:
        super().__init__()
        self.robot_slots = tuple(robot_slots)
        self.records: list[TeamEpisodeRecord] = []
        self._returns: np.ndarray | None = None
        self._steps: np.ndarray | None = None

    def _on_step(self) -> bool:
        rewards = np.asarray(self.locals["rewards"], dtype=float).reshape(-1)
        if self._returns is None or self._steps is None:
            self._returns = np.zeros_like(rewards)
            self._steps = np.zeros(rewards.shape, dtype=int)
        self._returns += rewards
        self._steps += 1
        dones = np.asarray(self.locals["dones"], dtype=bool).reshape(-1)
        infos = self.locals["infos"]
        for slot in self.robot_slots:
            if dones[slot]:
                self.records.append(team_record(len(self.records), _final(infos[slot]),
                                                int(self._steps[slot]),
                                                float(self._returns[slot])))
        self._returns[dones] = 0.0
        self._steps[dones] = 0
        return True


class ProgressCallback(BaseCallback):
    """Advances a tqdm-like bar by the environment steps taken."""

    def __init__(self, bar: Any) -> None:
        super().__init__()
        self.bar = bar

    def _on_step(self) -> bool:
        self.bar.update(self.training_env.num_envs)
        return True


class VecEpisodeTelemetry(BaseCallback):
    """Records each finished episode of an SB3 vector environment without an
    :class:`~hrc_asp.policies.episode_log.EpisodeLogger` (the team learners): its return and
    the final info's :data:`TEAM_METRICS`, averaged over the slots that finished at the same
    step, then dumps.
    """

    def __init__(self, telemetry: Telemetry) -> None:
        super().__init__()
        self.telemetry = telemetry
        self._returns: np.ndarray | None = None

    def _on_step(self) -> bool:
        rewards = np.asarray(self.locals["rewards"], dtype=float).reshape(-1)
        if self._returns is None:
            self._returns = np.zeros_like(rewards)
        self._returns += rewards
        dones = np.asarray(self.locals["dones"], dtype=bool).reshape(-1)
        if dones.any():
            finished = np.flatnonzero(dones)
            infos = self.locals["infos"]
            self.telemetry.record("episode/reward", float(self._returns[finished].mean()))
            for key in TEAM_METRICS:
                values = [_number(_final(infos[i]).get(key)) for i in finished]
                present = [v for v in values if v is not None]
                if present:
                    self.telemetry.record(f"episode/{key}", float(np.mean(present)))
            self._returns[finished] = 0.0
            self.telemetry.dump(self.num_timesteps)
        return True


def _number(value: Any) -> float | None:
    """A final-info value as a number (a dict of counts: their sum; None: not a number)."""
    if isinstance(value, dict):
        parts = [_number(v) for v in value.values()]
        return None if any(p is None for p in parts) else float(sum(parts))  # type: ignore[arg-type]
    if is_number(value, numpy=True) or is_flag(value, numpy=True):
        return float(value)
    return None


__all__ = ["TEAM_METRICS", "ProgressCallback", "TeamEpisodeLog", "VecEpisodeTelemetry"]
