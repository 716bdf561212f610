"""What one team episode did, as every team learner's episode log records it."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any

from hrc_asp.mdp.verdict import verdict as episode_verdict


@dataclass(frozen=True)
class TeamEpisodeRecord:
    """One training episode of a team (robot beside a simulated human, or a pair), finished
    or cut off by the step limit.

    ``invalid_actions`` counts both agents' (always 0 under ``invalid_action="raise"``);
    ``reward`` is the robot's return (the team reward); ``steps`` the team steps taken.
    ``unwanted`` is the human's judgement, which only a ``finished`` assembly gets (False for
    an episode cut off unfinished): :attr:`verdict` reads both.
    """

    episode: int
    makespan: float
    unwanted: bool
    finished: bool
    peak_fatigue: float
    conflicts: int
    invalid_actions: int
    steps: int
    reward: float

    @property
    def verdict(self) -> str:
        """``"wanted"``, ``"unwanted"`` or ``"cut off"`` (unfinished: neither)."""
        return episode_verdict(self.finished, self.unwanted)

    def as_row(self) -> dict[str, Any]:
        """The record as one row of a CSV file."""
        return asdict(self)


#: The columns of a team learner's episode log (``train-hrc``'s ``OUT/episodes.csv``).
TEAM_LOG_COLUMNS: tuple[str, ...] = tuple(f.name for f in fields(TeamEpisodeRecord))


def team_record(episode: int, info: Mapping[str, Any], steps: int,
                reward: float) -> TeamEpisodeRecord:
    """The record of an episode from the robot's final info (of either team environment)."""
    invalid = info.get("invalid_actions", 0)
    return TeamEpisodeRecord(
        episode=episode, makespan=float(info["makespan"]), unwanted=bool(info["unwanted"]),
        finished=bool(info["finished"]), peak_fatigue=float(info["peak_fatigue"]),
        conflicts=int(info["conflicts"]),
        invalid_actions=int(sum(invalid.values()) if isinstance(invalid, Mapping) else invalid),
        steps=int(steps), reward=float(reward))


__all__ = ["TEAM_LOG_COLUMNS", "TeamEpisodeRecord", "team_record"]
