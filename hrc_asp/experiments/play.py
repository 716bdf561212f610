"""A person plays the human beside a robot: one session's state, legal moves, steps, verdict
and record, for any front end (the terminal's ``hrc-asp play``; a browser app).

A :class:`PlaySession` wraps a PettingZoo team environment
(:class:`~hrc_asp.envs.hrc_assembly_v0.parallel_env`, ``invalid_action="raise"``) and a robot
policy. It stops only where the person has a choice: steps where the human is busy or has no
task to start (resting under the fatigue constraint) play through with WAIT. The person's
move goes with the robot's (the robot acts on its own observation and mask) into one team
step. The verdict is the human model's, with its reasons: the preference rules the start
order broke (the order in which either agent started its tasks, the human first at a common
start), the fatigue limit the peak passed; beside it the exact team optimum when one is given.

The record is a list of events (JSON objects), written as JSON lines (:meth:`write_record`):
``start`` (the setting), one ``step`` per team step (the clock, the seconds since the start,
the seconds the person took to decide when asked, the human's and the robot's move as task
ids or ``"wait"``), ``refused`` (a typed move that was not legal, and why) and ``end`` (the
verdict, its reasons, makespan, peak fatigue, the schedule and the gap to the optimum).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from hrc_asp.errors import InvalidActionError
from hrc_asp.humans.fatigue import over_limit
from hrc_asp.mdp.team import HUMAN, ROBOT
from hrc_asp.output import write_atomically
from hrc_asp.policies.base import Policy

#: What :meth:`PlaySession.parse` returns for a request to stop.
QUIT = "quit"


@dataclass(frozen=True)
class Move:
    """A move the human may make now: a task (its index, id, name and the human's expected
    time if started now)."""

    action: int
    task: int
    name: str
    time: float


@dataclass(frozen=True)
class Verdict:
    """How the session ended: finished or not, the human model's verdict and its reasons, and
    the exact team optimum when known."""

    finished: bool
    unwanted: bool
    reasons: tuple[str, ...]
    makespan: float
    peak_fatigue: float
    fatigue_limit: float | None
    optimum: dict[str, Any] | None = None
    optimum_note: str | None = None

    @property
    def label(self) -> str:
        """``wanted``, ``UNWANTED`` or ``not finished``."""
        if not self.finished:
            return "not finished"
        return "UNWANTED" if self.unwanted else "wanted"

    @property
    def gap(self) -> float | None:
        """The makespan minus the optimum's (None when unfinished or without an optimum)."""
        if not self.finished or self.optimum is None:
            return None
        return self.makespan - float(self.optimum["makespan"])

    def as_dict(self) -> dict[str, Any]:
        """The verdict as JSON data."""
        return {"finished": self.finished, "verdict": self.label.lower(),
                "reasons": list(self.reasons), "makespan": self.makespan,
                "peak_fatigue": self.peak_fatigue, "fatigue_limit": self.fatigue_limit,
                "optimum": None if self.optimum is None else self.optimum["makespan"],
                "optimum_proven": None if self.optimum is None else self.optimum["optimal"],
                "optimum_note": self.optimum_note, "gap": self.gap}


def preference_lines(problem: Any) -> list[str]:
    """The problem's preference rules, numbered from 1 as the verdict's reasons name them."""
    return [f"rule {number} ({rule.kind}): unwanted if {rule.describe()}"
            for number, rule in enumerate(problem.preferences, 1)]


def unwanted_reasons(problem: Any, sequence: list[int], peak_fatigue: float,
                     fatigue_limit: float | None) -> list[str]:
    """Why an assembly of this start order (task ids) and peak fatigue is unwanted: each
    preference rule it breaks, and the fatigue limit if the peak passed it."""
    reasons = [f"preference rule {number} broken: {rule.describe()}"
               for number, rule in enumerate(problem.preferences, 1)
               if rule.is_broken_by(sequence)]
    if over_limit(peak_fatigue, fatigue_limit):
        reasons.append(f"peak fatigue {peak_fatigue:.3f} passed the limit {fatigue_limit:g}")
    return reasons


def _move_text(problem: Any, action: int) -> int | str:
    """A move as the record writes it: the task id, or ``"wait"``."""
    return "wait" if action == problem.n_tasks else problem.task_ids[action]


class PlaySession:
    """One episode with a person as the human beside ``robot`` (see the module docstring).

    :param env: a ``hrc_assembly_v0.parallel_env`` with ``invalid_action="raise"`` (and the
        default ``"dict"`` observations).
    :param seed: the episode's seed (``env.reset(seed=...)``).
    :param optimum: the exact team optimum (the JSON of ``hrc-asp solve --team --json``) to
        compare with, or None and ``optimum_note`` saying why there is none.
    :param setting: what the ``start`` event records besides the problem and the rules (the
        human model, the robot, ...).
    :param clock: seconds of a monotonic wall clock (for the record's times).
    """

    def __init__(self, env: Any, robot: Policy, *, seed: int | None = None,
                 optimum: dict[str, Any] | None = None, optimum_note: str | None = None,
                 setting: dict[str, Any] | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.env, self.robot = env, robot
        self.optimum, self.optimum_note = optimum, optimum_note
        self._clock = clock
        self.stopped = False
        self.events: list[dict[str, Any]] = []
        self._observations, _ = env.reset(seed=seed)
        self._start = self._asked_at = clock()
        problem, human = env.problem, env.team.human
        self.events.append({
            "event": "start", "utc": datetime.now(UTC).isoformat(timespec="seconds"),
            "problem": problem.name, "seed": seed, **(setting or {}),
            "human": human.name, "rules": env.rules.as_dict(),
            "fatigue_limit": human.fatigue_limit, "preferences": preference_lines(problem),
            "optimum": None if optimum is None else optimum["makespan"]})
        self._advance()

    # ------------------------------------------------------------------ state
    @property
    def problem(self) -> Any:
        return self.env.problem

    @property
    def team(self) -> Any:
        """The team dynamics (:class:`~hrc_asp.mdp.team.TeamAssembly`): clock, schedule,
        fatigue."""
        return self.env.team

    @property
    def over(self) -> bool:
        """Whether the episode ended (finished, cut off) or the person stopped."""
        return self.stopped or not self.env.agents

    @property
    def _mask(self) -> np.ndarray:
        return self._observations[HUMAN]["action_mask"].astype(bool)

    def moves(self) -> list[Move]:
        """The tasks the human may start now (none once the session is over)."""
        if self.over:
            return []
        team, problem = self.team, self.problem
        return [Move(int(a), problem.task_ids[a], problem.tasks[a].name,
                     team.expected_time(HUMAN, int(a))) for a in np.flatnonzero(self._mask[:-1])]

    @property
    def can_wait(self) -> bool:
        """Whether the human may wait now (a task is in progress)."""
        return not self.over and bool(self._mask[-1])

    def why_not(self, action: int) -> str | None:
        """Why the human may not make ``action`` (a task index, or WAIT) now; None if it may."""
        if self.over:
            return "the session is over"
        if action == self.team.wait:
            return None if self.can_wait else "you cannot wait now: nothing is in progress"
        if not 0 <= action < self.team.wait:
            return f"there is no task with index {action}"
        if self._mask[action]:
            return None
        return self.team.why_invalid(HUMAN, action).removeprefix("human: ")

    def parse(self, text: str) -> int | str:
        """The action the typed ``text`` means (a task id, ``w`` for wait), :data:`QUIT`
        (``q``), or why it is not a legal move now (a ``str``)."""
        text = text.strip().lower()
        if text in ("q", "quit"):
            return QUIT
        if text in ("w", "wait"):
            reason = self.why_not(self.team.wait)
            return self.team.wait if reason is None else reason
        try:
            tid = int(text)
        except ValueError:
            return f"type a task id, w or q (got {text!r})"
        index = self.problem.index_of.get(tid)
        if index is None:
            return f"there is no task {tid}"
        reason = self.why_not(index)
        return index if reason is None else reason

    # ------------------------------------------------------------------ moves
    def refuse(self, typed: str, reason: str) -> None:
        """Record a typed move that was refused, and why."""
        self.events.append({"event": "refused", "clock": self.team.clock,
                            "elapsed_s": self._elapsed(), "typed": typed, "reason": reason})

    def choose(self, action: int) -> None:
        """The human's move (a task index or WAIT), with the robot's, in one team step; then
        the steps where the human has no choice. An illegal move raises
        :class:`~hrc_asp.errors.InvalidActionError` saying why, changing nothing."""
        reason = self.why_not(action)
        if reason is not None:
            raise InvalidActionError(reason)
        self._step(action, asked=True)
        self._advance()
        self._asked_at = self._clock()

    def stop(self) -> None:
        """The person stops before the assembly is finished."""
        if not self.over:
            self.stopped = True
            self.events.append({"event": "stop", "clock": self.team.clock,
                                "elapsed_s": self._elapsed()})

    def _elapsed(self) -> float:
        return round(self._clock() - self._start, 3)

    def _advance(self) -> None:
        """Play through the steps where the human is busy or has no task to start."""
        while self.env.agents and not self._mask[:-1].any():
            self._step(self.team.wait, asked=False)

    def _step(self, human: int, asked: bool) -> None:
        team, robot_view = self.team, self._observations[ROBOT]
        robot = int(self.robot.act(robot_view["observation"],
                                   robot_view["action_mask"].astype(bool)))
        event = {"event": "step", "clock": team.clock, "elapsed_s": self._elapsed(),
                 "asked": asked, "human": _move_text(self.problem, human),
                 "robot": _move_text(self.problem, robot), "fatigue": team.human.fatigue}
        if asked:
            event["decision_s"] = round(self._clock() - self._asked_at, 3)
        self.events.append(event)
        self._observations, _, _, _, _ = self.env.step({HUMAN: human, ROBOT: robot})
        if not self.env.agents:
            self.events.append({"event": "end", "elapsed_s": self._elapsed(),
                                **self.verdict().as_dict(), "sequence": self.env.sequence(),
                                "schedule": self.env.schedule()})

    # ------------------------------------------------------------------ results
    def verdict(self) -> Verdict:
        """The verdict now (``not finished`` before the end)."""
        team = self.team
        limit = team.human.fatigue_limit
        reasons: tuple[str, ...] = ()
        if team.finished and team.unwanted:
            reasons = tuple(unwanted_reasons(self.problem, self.env.sequence(),
                                             team.peak_fatigue, limit)) or (
                f"the {team.human.name} human judged it unwanted",)
        return Verdict(finished=team.finished, unwanted=team.finished and team.unwanted,
                       reasons=reasons, makespan=team.clock, peak_fatigue=team.peak_fatigue,
                       fatigue_limit=limit, optimum=self.optimum,
                       optimum_note=self.optimum_note)

    def record_lines(self) -> str:
        """The record as JSON lines (a stopped session ends with its ``stop`` event and an
        ``end`` event saying it is not finished)."""
        events = list(self.events)
        if events[-1]["event"] != "end":
            events.append({"event": "end", "elapsed_s": self._elapsed(),
                           **self.verdict().as_dict(), "sequence": self.env.sequence(),
                           "schedule": self.env.schedule()})
        return "".join(json.dumps(event) + "\n" for event in events)

    def write_record(self, path: Path) -> Path:
        """Write :meth:`record_lines` to ``path`` (atomically)."""
        write_atomically(Path(path), self.record_lines())
        return Path(path)


__all__ = ["QUIT", "Move", "PlaySession", "Verdict", "preference_lines", "unwanted_reasons"]
