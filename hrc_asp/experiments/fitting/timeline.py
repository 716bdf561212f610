"""What a fit reads from a recorded episode: the human's decisions and work, on one timeline.

For every decision the human was asked (``step`` events with ``"asked": true``): the clock,
the tasks it could start with their eq. 18 times, whether it could wait, whether the robot was
busy, the robot's plan, the tasks done and started, and what it chose. Beside them the human's
work intervals (from the steps' ``finished`` lists); every other instant it was idle. The
fatigue is not read from the recording (a lab does not observe it): a model's fatigue is
replayed over this timeline by its own equations (:func:`replay_fatigue`).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from hrc_asp.errors import ConfigurationError
from hrc_asp.experiments.recordings import RecordedEpisode, problem_sha256, read_recordings
from hrc_asp.humans.base import Decision, HumanModel
from hrc_asp.problem.io import load_problem
from hrc_asp.problem.model import AssemblyProblem


@dataclass(frozen=True)
class RecordedDecision:
    """One decision the human was asked: what it could do and what it did (task indices;
    WAIT is ``n_tasks``)."""

    clock: float
    tasks: tuple[int, ...]  # the tasks it could start, in index order
    nominal: tuple[float, ...]  # their eq. 18 times
    can_wait: bool
    robot_busy: bool
    robot_plan: int | None
    done_mask: int
    started: tuple[int, ...]
    chosen: int

    def decision(self, n_tasks: int, durations: Sequence[float] | None = None) -> Decision:
        """The :class:`~hrc_asp.humans.base.Decision` a model sees here; ``durations`` are its
        times for :attr:`tasks` (default: the eq. 18 times)."""
        mask = np.zeros(n_tasks + 1, dtype=bool)
        mask[list(self.tasks)] = True
        mask[n_tasks] = self.can_wait
        times = [float("inf")] * n_tasks
        for a, t in zip(self.tasks, self.nominal if durations is None else durations,
                        strict=True):
            times[a] = float(t)
        return Decision(mask, tuple(times), self.done_mask, self.started, self.robot_busy,
                        self.clock, self.robot_plan)


@dataclass(frozen=True)
class EpisodeTimeline:
    """One recorded episode as a fit reads it."""

    participant: str
    episode: int
    problem: AssemblyProblem
    decisions: tuple[RecordedDecision, ...]
    #: The human's work: ``(task index, start, end)``, in start order.
    work: tuple[tuple[int, float, float], ...]
    #: The observed durations: ``(decision index, nominal time, duration)`` of each task the
    #: human chose and finished.
    durations: tuple[tuple[int, float, float], ...]

    @property
    def label(self) -> str:
        return f"{self.participant} episode {self.episode}"


_NO_DRAWS = np.random.default_rng(0)  # what a replay resets a model with (it draws nothing)


def fatigue_steps(timeline: EpisodeTimeline) -> list[tuple[int, float, bool]]:
    """The human's timeline as steps ``(task, dt, at_decision)`` from the start: working on
    ``task`` for ``dt`` (task -1: idle for ``dt``), then, if ``at_decision``, the next decision
    (in order)."""
    steps: list[tuple[int, float, bool]] = []
    work, clock, w, n_work = timeline.work, 0.0, 0, len(timeline.work)
    for decision in timeline.decisions:
        at = decision.clock
        while w < n_work and work[w][2] <= at:
            action, start, end = work[w]
            if start > clock:
                steps.append((-1, start - clock, False))
            steps.append((action, end - start, False))
            clock, w = end, w + 1
        steps.append((-1, max(at - clock, 0.0), True))
        clock = max(at, clock)
    return steps


def replayed(model: HumanModel, timeline: EpisodeTimeline) -> Iterator[RecordedDecision]:
    """Each decision of ``timeline`` in order, with ``model`` in its state there: reset, then
    working (:meth:`~HumanModel.work`) over each recorded work interval and resting
    (:meth:`~HumanModel.rest`) over the time between (:func:`fatigue_steps`)."""
    model.reset(_NO_DRAWS)
    decisions = iter(timeline.decisions)
    for action, dt, at_decision in fatigue_steps(timeline):
        if action < 0:
            if dt > 0:
                model.rest(dt)
        else:
            model.work(action, dt)
        if at_decision:
            yield next(decisions)


def replay_fatigue(model: HumanModel, timeline: EpisodeTimeline) -> list[float]:
    """``model``'s fatigue at each decision of ``timeline`` (:func:`replayed`)."""
    return [model.fatigue for _ in replayed(model, timeline)]


@cache
def _problem(name: str) -> tuple[AssemblyProblem, str]:
    problem = load_problem(name)
    return problem, problem_sha256(problem)


def _field(step: dict[str, Any], key: str, where: str) -> Any:
    if key not in step:
        raise ConfigurationError(f"{where}: missing {key!r}")
    return step[key]


def _index(problem: AssemblyProblem, move: Any, where: str) -> int:
    if move == "wait":
        return problem.n_tasks
    index = problem.index_of.get(move) if isinstance(move, int) else None
    if index is None:
        raise ConfigurationError(f"{where}: {move!r} is not a task of {problem.name} or "
                                 "'wait'")
    return index


def episode_timeline(episode: RecordedEpisode) -> EpisodeTimeline:
    """The timeline of one recorded episode; a ConfigurationError naming the episode and step
    if a field is missing or names no task."""
    where = f"{episode.participant} episode {episode.episode}"
    problem, digest = _problem(episode.problem)
    recorded = episode.start.get("problem_sha256")
    if recorded is not None and recorded != digest:
        raise ConfigurationError(f"{where}: problem {episode.problem!r} is not the one "
                                 "recorded (its problem_sha256 differs)")
    decisions: list[RecordedDecision] = []
    work: list[tuple[int, float, float]] = []
    chosen_at: dict[int, tuple[int, float]] = {}  # task -> (decision index, nominal)
    for step in episode.steps:
        at = f"{where} step {step.get('step', '?')}"
        if step.get("asked"):
            seen = _field(step, "decision", at)
            options = sorted((_index(problem, _field(o, "task", at), at), float(o["nominal"]))
                             for o in _field(seen, "options", at))
            chosen = _index(problem, _field(step, "human", at), at)
            plan = seen.get("robot_plan")
            done = 0
            for tid in _field(seen, "done", at):
                done |= 1 << _index(problem, tid, at)
            decisions.append(RecordedDecision(
                clock=float(_field(step, "clock", at)), tasks=tuple(a for a, _ in options),
                nominal=tuple(t for _, t in options), can_wait=bool(seen.get("can_wait")),
                robot_busy="robot" in seen.get("running", {}),
                robot_plan=None if plan is None else _index(problem, plan, at),
                done_mask=done,
                started=tuple(_index(problem, tid, at) for tid in _field(seen, "started", at)),
                chosen=chosen))
            if chosen != problem.n_tasks:
                chosen_at[chosen] = (len(decisions) - 1, dict(options)[chosen])
        for item in step.get("finished", ()):
            if item.get("agent") == "human":
                work.append((_index(problem, item["task"], at), float(item["start"]),
                             float(item["end"])))
    work.sort(key=lambda w: w[1])
    durations = tuple((chosen_at[a][0], chosen_at[a][1], end - start)
                      for a, start, end in work if a in chosen_at)
    return EpisodeTimeline(episode.participant, int(episode.episode), problem,
                           tuple(decisions), tuple(work), durations)


def recorded_timelines(recordings: Iterable[str | Path]) -> list[EpisodeTimeline]:
    """The timelines of every episode in the recordings (files or folders of ``*.jsonl``)
    with at least one decision; a ConfigurationError if a path is missing or there are none."""
    paths = [Path(p) for p in recordings]
    if not paths:
        raise ConfigurationError("no recordings given")
    for path in paths:
        if not path.exists():
            raise ConfigurationError(f"{path}: no such recording file or folder")
        if path.is_dir() and not any(path.glob("*.jsonl")):
            raise ConfigurationError(f"{path}: no recording (*.jsonl) in this folder")
    timelines = [episode_timeline(e) for r in read_recordings(paths) for e in r.episodes]
    timelines = [t for t in timelines if t.decisions]
    if not timelines:
        raise ConfigurationError(f"no decision of the human in the recordings "
                                 f"({', '.join(map(str, paths))})")
    return timelines
