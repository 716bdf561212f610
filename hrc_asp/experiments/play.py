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

When the person is asked, the robot's move at that step is computed first (the robot acts
first, as in ``RobotAssist-v0``, exactly the move it makes at the step) and shown
(:attr:`PlaySession.robot_plan`). A robot that learns its partner
(:class:`~hrc_asp.experiments.session_robots.SessionRobot`) is told what each step did and the
verdict at the end.

The record is the episode's events in the recording format
(:mod:`hrc_asp.experiments.recordings.format`): ``episode_start``, one ``step`` per team step
(with what the person saw and how long the choice took, when asked), ``refused`` (a typed
move that was not legal, and why), ``stop`` and ``episode_end`` (the verdict, its reasons,
makespan, peak fatigue, the schedule and the optimum). With a
:class:`~hrc_asp.experiments.recordings.RecordingWriter` each is written as it happens; a
session interrupted there is rebuilt from the file by :meth:`PlaySession.resume`.
"""

from __future__ import annotations

import json
import time
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hrc_asp.errors import InvalidActionError, RecordingError
from hrc_asp.experiments.recordings.format import participant_header, problem_sha256
from hrc_asp.experiments.recordings.reader import RecordedEpisode
from hrc_asp.experiments.recordings.replay import episode_env, move_index
from hrc_asp.experiments.recordings.writer import RecordingWriter, utc_now
from hrc_asp.experiments.session_robots import SessionRobot, as_session_robot
from hrc_asp.humans.fatigue import over_limit
from hrc_asp.mdp.team import HUMAN, ROBOT
from hrc_asp.output import write_atomically
from hrc_asp.policies.base import Policy
from hrc_asp.policies.team.model_based_sim import TeamView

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


def _work(problem: Any, work: Any) -> dict[str, Any]:
    return {"task": problem.task_ids[work.action], "start": work.start, "end": work.end}


class PlaySession:
    """One episode with a person as the human beside ``robot`` (see the module docstring).

    :param env: a ``hrc_assembly_v0.parallel_env`` with ``invalid_action="raise"`` (and the
        default ``"dict"`` observations).
    :param robot: a robot policy (acting on its observation and mask) or a
        :class:`~hrc_asp.experiments.session_robots.SessionRobot`.
    :param seed: the episode's seed (``env.reset(seed=...)``).
    :param optimum: the exact team optimum (the JSON of ``hrc-asp solve --team --json``) to
        compare with, or None and ``optimum_note`` saying why there is none.
    :param setting: what ``episode_start`` records of the setting: ``problem`` (as
        ``load_problem`` takes it; default the problem's name), ``human_model`` and
        ``human_options`` (default: the environment's human's), ``robot`` (its spec), and any
        other field to add.
    :param clock: seconds of a monotonic wall clock (for the record's times).
    :param writer: where each event is written as it happens (None: only kept in
        :attr:`events`).
    :param episode: the episode's index in the participant's recording.
    :param condition: the study's condition it belongs to.
    :param show: what the page shows the person (a dict of booleans).
    """

    def __init__(self, env: Any, robot: Policy | SessionRobot, *, seed: int | None = None,
                 optimum: dict[str, Any] | None = None, optimum_note: str | None = None,
                 setting: dict[str, Any] | None = None,
                 clock: Callable[[], float] = time.monotonic,
                 writer: RecordingWriter | None = None, episode: int = 0,
                 condition: str | None = None, show: dict[str, bool] | None = None) -> None:
        self._setup(env, robot, seed, optimum, optimum_note, clock, writer, episode,
                    condition, show)
        problem, human = env.problem, env.team.human
        setting = dict(setting or {})
        start = {"event": "episode_start", "episode": episode, "condition": self.condition,
                 "problem": setting.pop("problem", problem.name),
                 "problem_sha256": problem_sha256(problem),
                 "human_model": setting.pop("human_model", human.name),
                 "human_options": dict(setting.pop("human_options", human.options)),
                 "rules": env.rules.as_dict(),
                 "robot": setting.pop("robot", self._robot_spec()), "seed": seed,
                 "show": dict(self.show), **setting}
        self._emit(start)
        self.start = self.events[-1]
        self._advance()

    def _setup(self, env: Any, robot: Policy | SessionRobot, seed: int | None,
               optimum: dict[str, Any] | None, optimum_note: str | None,
               clock: Callable[[], float], writer: RecordingWriter | None, episode: int,
               condition: str | None, show: dict[str, bool] | None) -> None:
        self.env, self.robot = env, as_session_robot(robot)
        self.seed, self.episode = seed, episode
        self.condition = "default" if condition is None else condition
        self.show = dict(show or {})
        self.optimum, self.optimum_note = optimum, optimum_note
        self.writer = writer
        self._clock = clock
        self.stopped = False
        self.events: list[dict[str, Any]] = []
        #: The robot's move at this step, computed when the human is asked (None: not asked).
        self.robot_plan: int | None = None
        self.steps = 0  # team steps taken
        self._recorded: deque[dict[str, Any]] | None = None  # steps to replay (resume)
        self._resume_pending = False
        self._quiet = False  # replaying an ended episode: nothing is recorded
        self._observations, _ = env.reset(seed=seed)
        self._start = self._asked_at = clock()

    def _robot_spec(self) -> str:
        """The robot's spec, where the setting does not give it."""
        return str(getattr(self.robot, "spec", None) or type(self.robot).__name__)

    @classmethod
    def resume(cls, env: Any, robot: Policy | SessionRobot, episode: RecordedEpisode,
               writer: RecordingWriter | None = None, *,
               optimum: dict[str, Any] | None = None, optimum_note: str | None = None,
               clock: Callable[[], float] = time.monotonic) -> PlaySession:
        """The session of a recorded ``episode`` rebuilt by replaying its steps in ``env``
        (built as it was: problem, human, rules); ``robot`` is asked at each step as it was
        then, and must make the recorded move, else a :class:`RecordingError`. A ``resume``
        event is recorded (and written to ``writer``) and the episode goes on.

        An episode the person left (``stop``) only gets its missing ``episode_end``. An ended
        episode is only replayed (nothing is recorded; ``writer`` must be None): a learning
        robot, replayed through a participant's earlier episodes in order, is where it was
        after them."""
        where = f"participant {episode.participant}, episode {episode.episode}"
        if episode.ended and writer is not None:
            raise RecordingError(f"{where}: the episode has ended; there is nothing to resume")
        if problem_sha256(env.problem) != episode.start["problem_sha256"] \
                or env.rules.as_dict() != episode.rules:
            raise RecordingError(f"{where}: the environment is not the one it was played in "
                                 "(its problem or rules differ; build it with episode_env)")
        session = cls.__new__(cls)
        session._setup(env, robot, episode.seed, optimum, optimum_note, clock, writer,
                       episode.episode, episode.condition, episode.start["show"])
        session._quiet = episode.ended
        session.start = episode.start
        session.events = list(episode.events)
        walls = [step["decision"]["wall_s"] for step in episode.decisions]
        session._start -= walls[-1] if walls else 0.0
        session._recorded = deque(episode.steps)
        session._resume_pending = not episode.ended
        try:
            session._advance()
            while session._recorded:
                step = session._recorded[0]
                if not step["asked"]:
                    raise RecordingError(f"{where}, step {step['step']}: recorded as played "
                                         "through, but the human has a choice here")
                session.choose(move_index(env.problem, step["human"],
                                          f"{where}, step {step['step']}"))
        except InvalidActionError as error:
            raise RecordingError(f"{where}: the recorded moves do not replay: {error}") \
                from None
        session._recorded = None
        if episode.ended:
            session.stopped = not env.team.finished
        elif session.over:  # its last step was recorded, its end (written now) was not
            pass
        elif any(event["event"] == "stop" for event in episode.events):
            session._resume_pending = False  # left, but its end was not written: write it
            session.stopped = True
            session.robot_plan = None
            session._end()
        elif session._resume_pending:
            session._resume_pending = False
            session._emit({"event": "resume", "episode": episode.episode})
        return session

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
        self._emit({"event": "refused", "episode": self.episode, "step": self.steps,
                    "typed": typed, "reason": reason})

    def choose(self, action: int) -> None:
        """The human's move (a task index or WAIT), with the robot's (:attr:`robot_plan`), in
        one team step; then the steps where the human has no choice. An illegal move raises
        :class:`~hrc_asp.errors.InvalidActionError` saying why, changing nothing."""
        reason = self.why_not(action)
        if reason is not None:
            raise InvalidActionError(reason)
        self._step(action, asked=True)
        self._advance()

    def stop(self) -> None:
        """The person stops before the assembly is finished (``stop``, then ``episode_end``
        saying it is not finished)."""
        if not self.over:
            self.stopped = True
            self.robot_plan = None
            self._emit({"event": "stop", "episode": self.episode})
            self._end()

    def _emit(self, event: dict[str, Any]) -> None:
        """Record ``event`` (written when there is a writer; nothing while replaying)."""
        if self._quiet:
            return
        if self._resume_pending and event["event"] != "resume":
            self._resume_pending = False
            self._emit({"event": "resume", "episode": self.episode})
        written = self.writer.write(event) if self.writer is not None else dict(event)
        self.events.append(written)

    def _robot_move(self) -> int:
        view = self._observations[ROBOT]
        return int(self.robot.act(self.team, view["observation"],
                                  view["action_mask"].astype(bool)))

    def _advance(self) -> None:
        """Play through the steps where the human is busy or has no task to start; then,
        if the human has a choice, the robot's move at that step (:attr:`robot_plan`)."""
        while self.env.agents and not self._mask[:-1].any():
            self._step(self.team.wait, asked=False)
        self.robot_plan = self._robot_move() if self.env.agents else None
        self._asked_at = self._clock()

    def _decision(self, robot: int) -> dict[str, Any]:
        """What the human saw when asked, and how long it took to choose."""
        team, problem, now = self.team, self.problem, self._clock()
        running = team.running.get(ROBOT)
        return {"wall_s": round(now - self._start, 3),
                "decision_s": round(now - self._asked_at, 3),
                "done": [problem.task_ids[a] for a in range(problem.n_tasks)
                         if team.done_mask >> a & 1],
                "started": self.env.sequence(),
                "running": {} if running is None else {"robot": _work(problem, running)},
                "robot_plan": _move_text(problem, robot),
                "options": [{"task": problem.task_ids[a],
                             "nominal": team.nominal_time(HUMAN, int(a)),
                             "expected": team.expected_time(HUMAN, int(a))}
                            for a in np.flatnonzero(self._mask[:-1])],
                "can_wait": bool(self._mask[-1])}

    def _step(self, human: int, asked: bool) -> None:
        team, problem = self.team, self.problem
        robot = self.robot_plan if asked and self.robot_plan is not None \
            else self._robot_move()
        self.robot_plan = None
        replayed = bool(self._recorded)  # a recorded step: checked, not recorded again
        if replayed:
            self._check_recorded(self._recorded.popleft(), human, robot, asked)
        decision = self._decision(robot) if asked else None
        clock, fatigue, done = team.clock, team.human.fatigue, team.done_mask
        before = TeamView.of(team)
        self._observations, _, _, _, _ = self.env.step({HUMAN: human, ROBOT: robot})
        finished = [{"agent": w.agent, **_work(problem, w)} for w in team.works
                    if team.done_mask >> w.action & 1 and not done >> w.action & 1]
        event = {"event": "step", "episode": self.episode, "step": self.steps, "clock": clock,
                 "fatigue": fatigue, "human": _move_text(problem, human),
                 "robot": _move_text(problem, robot), "asked": asked,
                 "clock_after": team.clock, "finished": finished}
        if decision is not None:
            event["decision"] = decision
        self.steps += 1
        if not replayed:
            self._emit(event)
        after = TeamView.of(team)
        self.robot.observe(before, robot, after)
        if not self.env.agents:
            if team.finished:
                self.robot.judge(after, bool(team.unwanted))
            self._end()

    def _check_recorded(self, step: dict[str, Any], human: int, robot: int,
                        asked: bool) -> None:
        """A replayed step must be the recorded one: the same robot move, the same question."""
        where = f"episode {self.episode}, step {step['step']}"
        problem = self.problem
        if step["asked"] != asked:
            raise RecordingError(f"{where}: recorded {'asked' if step['asked'] else 'not asked'}"
                                 f", but the replay {'asks' if asked else 'does not ask'} the "
                                 "human")
        if step["robot"] != _move_text(problem, robot):
            raise RecordingError(f"{where}: the robot moves {_move_text(problem, robot)!r}, "
                                 f"but the recording says {step['robot']!r}")
        if step["human"] != _move_text(problem, human):
            raise RecordingError(f"{where}: the human's move is {step['human']!r} in the "
                                 f"recording, {_move_text(problem, human)!r} in the replay")

    def _end(self) -> None:
        self._emit({"event": "episode_end", "episode": self.episode,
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

    def plan_entry(self) -> dict[str, Any]:
        """This episode as a header's ``plan`` lists it."""
        start = self.start
        return {"episode": self.episode, "condition": self.condition,
                "problem": start["problem"], "robot": start["robot"], "seed": self.seed}

    def record_lines(self, participant: str = "play", study: str = "play") -> str:
        """The record as a recording's JSON lines: a ``participant`` header, then the
        episode's events (an unfinished session ends with ``stop`` and ``episode_end``)."""
        events = [participant_header(participant, study, [self.plan_entry()])]
        events += [e for e in self.events if e["event"] != "participant"]
        if events[-1]["event"] != "episode_end":
            events += [{"event": "stop", "episode": self.episode},
                       {"event": "episode_end", "episode": self.episode,
                        **self.verdict().as_dict(), "sequence": self.env.sequence(),
                        "schedule": self.env.schedule()}]
        utc = utc_now()
        return "".join(json.dumps({"event": e["event"], "seq": seq, "utc": e.get("utc", utc),
                                   **{k: v for k, v in e.items()
                                      if k not in ("event", "seq", "utc")}}) + "\n"
                       for seq, e in enumerate(events))

    def write_record(self, path: Path, participant: str = "play") -> Path:
        """Write :meth:`record_lines` to ``path`` (atomically)."""
        write_atomically(Path(path), self.record_lines(participant))
        return Path(path)


def replay_robot(robot: SessionRobot, episodes: Iterable[RecordedEpisode]) -> None:
    """Bring a learning ``robot`` to where it was after a participant's ended ``episodes``
    (in the order played): each is replayed beside it in its own environment, the robot
    checked to make the recorded moves (else a :class:`RecordingError`)."""
    for episode in episodes:
        if not episode.ended:
            raise RecordingError(f"participant {episode.participant}, episode "
                                 f"{episode.episode}: unfinished; resume it instead")
        PlaySession.resume(episode_env(episode), robot, episode)


__all__ = ["QUIT", "Move", "PlaySession", "Verdict", "preference_lines", "replay_robot",
           "unwanted_reasons"]
