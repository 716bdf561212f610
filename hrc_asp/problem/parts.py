"""The parts of an assembly problem: tasks, time corrections, the robot, preference rules.

Plain frozen dataclasses; :class:`~hrc_asp.problem.model.AssemblyProblem` puts them together
and :mod:`hrc_asp.problem.validation` checks them.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar


@dataclass(frozen=True)
class Task:
    """One assembly task: its id and name, mean base time, tool and prerequisite task ids.

    For human-robot collaboration, ``base_time`` is the human's time; ``robot_time`` is the
    robot's (``None``: the robot's speed factor times ``base_time``), and ``ergonomic_load``
    (0-1, the share of the human's capacity the task demands) drives the human's fatigue.
    """

    id: int
    name: str
    base_time: float
    tool: int
    after: tuple[int, ...] = ()
    robot_time: float | None = None
    ergonomic_load: float = 0.0

    def __post_init__(self) -> None:
        if isinstance(self.after, list):  # accept the natural spelling, store it immutably
            object.__setattr__(self, "after", tuple(self.after))


@dataclass(frozen=True)
class Correction:
    """Time correction ``t_c[done][task]``: added to ``task``'s time once ``done`` is done."""

    done: int
    task: int
    delta: float


@dataclass(frozen=True)
class RobotSpec:
    """What the robot of a human-robot team can do and how fast (the ``[robot]`` table).

    ``speed_factor`` scales the human's base time for tasks without their own ``robot_time``;
    ``tool_change_time`` is the robot's (``None``: the problem's); ``cannot_do`` lists the task
    ids the robot cannot perform.
    """

    speed_factor: float = 1.0
    tool_change_time: float | None = None
    cannot_do: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        if isinstance(self.cannot_do, list):
            object.__setattr__(self, "cannot_do", tuple(self.cannot_do))


@dataclass(frozen=True)
class AdjacentRule:
    """Unwanted: task ``then`` directly follows task ``first``."""

    first: int
    then: int
    kind: ClassVar[str] = "adjacent"

    def is_broken_by(self, ids: Sequence[int]) -> bool:
        """Whether the sequence of task ids matches this rule."""
        return any(a == self.first and b == self.then for a, b in itertools.pairwise(ids))

    def describe(self) -> str:
        return f"task {self.then} directly after task {self.first}"


@dataclass(frozen=True)
class BeforeRule:
    """Unwanted: task ``first`` is done (anywhere) before task ``then``."""

    first: int
    then: int
    kind: ClassVar[str] = "before"

    def is_broken_by(self, ids: Sequence[int]) -> bool:
        """Whether the sequence of task ids matches this rule."""
        seq = list(ids)
        return (
            self.first in seq and self.then in seq and seq.index(self.first) < seq.index(self.then)
        )

    def describe(self) -> str:
        return f"task {self.first} before task {self.then}"


@dataclass(frozen=True)
class PositionRule:
    """Unwanted: task ``task`` is done at the 1-based ``position`` of the sequence."""

    task: int
    position: int
    kind: ClassVar[str] = "position"

    def is_broken_by(self, ids: Sequence[int]) -> bool:
        """Whether the sequence of task ids matches this rule."""
        return len(ids) >= self.position and ids[self.position - 1] == self.task

    def describe(self) -> str:
        return f"task {self.task} at position {self.position}"


PreferenceRule = AdjacentRule | BeforeRule | PositionRule
#: The rule classes by their ``kind`` (the ``kind`` key of a problem file's ``[[preferences]]``).
RULE_TYPES: dict[str, type[PreferenceRule]] = {
    rule.kind: rule for rule in (AdjacentRule, BeforeRule, PositionRule)}
