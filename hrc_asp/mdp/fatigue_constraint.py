"""The human's fatigue limit as a hard constraint of the team dynamics.

Under :class:`~hrc_asp.mdp.rules.TeamRules`' fatigue constraint the human may not start a task
that would end above its fatigue limit (:attr:`HumanModel.fatigue_limit`), predicted by
:meth:`HumanModel.fatigue_after_task` with the expected time. A task that would still end
above the limit after the longest rest (:data:`LONGEST_REST`, predicted by
:meth:`HumanModel.fatigue_after_idle`) cannot be helped by resting and stays allowed. When
nothing is in progress, the robot can start nothing and the human may start no task only
because of its fatigue, the human rests: the clock moves on by the shortest rest after which
one of its open tasks is allowed (:func:`rest_needed`).

The functions read a :class:`~hrc_asp.mdp.team.TeamAssembly`'s state (:class:`TeamState`) and
change nothing; the team calls them where its masks and its step need them.
"""

from __future__ import annotations

import math
from typing import Protocol

from hrc_asp.humans.base import HumanModel
from hrc_asp.mdp.agents import HUMAN, ROBOT
from hrc_asp.problem.model import AssemblyProblem


class TeamState(Protocol):
    """What the constraint reads of a :class:`~hrc_asp.mdp.team.TeamAssembly`."""

    problem: AssemblyProblem
    human: HumanModel
    running: dict
    done_mask: int

    def nominal_time(self, agent: str, action: int) -> float: ...

    def task_mask(self, agent: str) -> int: ...

    def capable(self, agent: str) -> int: ...

#: The longest rest the fatigue constraint considers (time units): a task that would still end
#: above the human's limit after it is beyond the limit whatever the rest, and stays allowed.
LONGEST_REST = 1e6
#: The relative (and absolute, in time units) margin added to the least rest found.
REST_MARGIN = 1e-9


def fatigue_at_end(team: TeamState, action: int, fatigue: float) -> float:
    """The human's fatigue at the end of ``action`` if started now at ``fatigue``."""
    return team.human.fatigue_after_task(action, team.nominal_time(HUMAN, action), fatigue)


def within_limit(team: TeamState, tasks: int) -> int:
    """The tasks of the bit set ``tasks`` the human may start under the fatigue constraint."""
    human = team.human
    limit = human.fatigue_limit
    if limit is None:
        return tasks
    fatigue, allowed = human.fatigue, 0
    while tasks:
        low = tasks & -tasks
        a = low.bit_length() - 1
        tasks ^= low
        if fatigue_at_end(team, a, fatigue) <= limit or not fits_after(
                team, a, fatigue, LONGEST_REST, limit):
            allowed |= low  # within the limit, or beyond it whatever the rest
    return allowed


def fits_after(team: TeamState, a: int, fatigue: float, rest: float, limit: float) -> bool:
    """Whether task ``a``, started after resting ``rest`` from ``fatigue``, ends within
    ``limit``."""
    return fatigue_at_end(team, a, team.human.fatigue_after_idle(fatigue, rest)) <= limit


def rest_needed(team: TeamState) -> float:
    """The shortest idle time after which the human may start one of its open tasks, while
    nothing is in progress and its fatigue holds it back from all of them (``inf`` in any
    other case)."""
    limit = team.human.fatigue_limit
    if limit is None or team.running or team.task_mask(HUMAN) or team.task_mask(ROBOT):
        return math.inf
    tasks = team.problem.open_tasks(team.done_mask) & team.capable(HUMAN)
    best = math.inf
    while tasks:  # each one ends above the limit now and within it after some rest
        low = tasks & -tasks
        tasks ^= low
        best = min(best, rest_before(team, low.bit_length() - 1, limit))
    return best


def rest_before(team: TeamState, a: int, limit: float) -> float:
    """The shortest rest after which task ``a`` (ending above ``limit`` if started now,
    within it after :data:`LONGEST_REST`) ends within the limit."""
    fatigue = team.human.fatigue

    def fits(rest: float) -> bool:
        return fits_after(team, a, fatigue, rest, limit)

    # Bisection on the rest (fatigue falls with rest, and the end fatigue with it); a
    # hand-written search because the rest has no closed form once the fatigue also slows
    # the task down. The upper end always fits (it reaches LONGEST_REST at the latest).
    low_rest, high_rest = 0.0, min(1.0, LONGEST_REST)
    while not fits(high_rest):
        low_rest, high_rest = high_rest, min(2.0 * high_rest, LONGEST_REST)
    for _ in range(60):
        middle = 0.5 * (low_rest + high_rest)
        if fits(middle):
            high_rest = middle
        else:
            low_rest = middle
    # A little longer than the least rest: the task then ends a hair below the limit,
    # not within a rounding error of it (the fatigue is updated in several steps).
    return high_rest * (1.0 + REST_MARGIN) + REST_MARGIN


__all__ = ["LONGEST_REST", "REST_MARGIN", "rest_before", "rest_needed", "within_limit"]
