"""A person plays the human beside a robot, choosing tasks by key at the terminal.

The session itself (state, legal moves, the step, the verdict and its reasons, the record) is
:class:`~hrc_asp.experiments.play.PlaySession`; this module only shows it and reads the keys.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hrc_asp.envs.gantt import gantt_text
from hrc_asp.errors import ConfigurationError
from hrc_asp.experiments.play import QUIT, PlaySession, Verdict, preference_lines
from hrc_asp.experiments.recordings import RecordingWriter, participant_header
from hrc_asp.experiments.teams.report import start_order
from hrc_asp.output import terminal_safe
from hrc_asp.policies.base import Policy
from hrc_asp.problem.summary import setup_lines

#: The study and condition a terminal session records.
PLAY_CONDITION = "play"


def _screen(text: str) -> str:
    """Text with every line made terminal-safe (its line breaks kept)."""
    return "\n".join(terminal_safe(line) for line in text.split("\n"))


def introduction(session: PlaySession) -> str:
    """What the person needs before the first move: the tasks, the preference rules, the
    fatigue limit and the rules of the team."""
    problem, team = session.problem, session.team
    human, rules = team.human, team.rules
    lines = [f"{problem.name}: you are the {human.name} human beside the robot", "tasks:"]
    for task, can in zip(problem.tasks, problem.robot_can_do, strict=True):
        after = ", ".join(map(str, task.after)) or "-"
        setup = "".join(f", {name} {task.setup_value(name)}" for name in problem.setup_names)
        lines.append(f"  {task.id:>3}  {task.name}  ({task.base_time:g} t.u., tool {task.tool}"
                     f"{setup}, load {task.ergonomic_load:g}, after {after}"
                     + ("" if can else "; only you can do it") + ")")
    if problem.setups:
        lines.append("setups (each of you holds its own; a change costs its time):")
        lines += [f"  {line}" for line in setup_lines(problem)]
    rules_text = preference_lines(problem)
    lines.append("preference rules (judged on the order in which either of you starts the "
                 "tasks, you first at a common start):" if rules_text else
                 "preference rules: none")
    lines += [f"  {line}" for line in rules_text]
    limit = human.fatigue_limit
    if limit is None:
        lines.append("fatigue limit: none")
    elif rules.fatigue_constraint:
        lines.append(f"fatigue limit: {limit:g}, a hard constraint (you may not start a task "
                     "that would end above it; you rest instead)")
    else:
        lines.append(f"fatigue limit: {limit:g} (passing it makes the assembly unwanted)")
    if session.optimum is not None:
        lines.append(f"the best the team can do: {session.optimum['makespan']:.2f} t.u. "
                     "(shown with its schedule at the end)")
    return _screen("\n".join(lines))


def screen(session: PlaySession) -> str:
    """The state now: the clock, tasks finished, fatigue, and the Gantt chart marked ``now``."""
    team, problem = session.team, session.problem
    ids = problem.task_ids
    running = {agent: ids[w.action] for agent, w in team.running.items()}
    limit = team.human.fatigue_limit
    head = (f"{problem.name}: clock {team.clock:.1f} t.u., "
            f"{team.done_mask.bit_count()}/{problem.n_tasks} tasks finished, human fatigue "
            f"{team.human.fatigue:.2f}" + ("" if limit is None else f" (limit {limit:g})"))
    return _screen(head + "\n" + gantt_text(team.schedule(), team.clock, running=running,
                                            now=True))


def prompt(session: PlaySession) -> str:
    """The question of a move: each task the human may start, by id, with its name and time."""
    choices = [f"{m.task} ({m.name}, {m.time:.1f} t.u.)" for m in session.moves()]
    extra = ", w = wait" if session.can_wait else ""
    return terminal_safe(f"your task: {', '.join(choices)}{extra}, q = quit > ")


def verdict_lines(verdict: Verdict) -> list[str]:
    """The end of a session: the makespan, the verdict with its reasons, the optimum."""
    limit = "" if verdict.fatigue_limit is None else f" (limit {verdict.fatigue_limit:g})"
    lines = [f"finished in {verdict.makespan:.1f} t.u.; peak fatigue "
             f"{verdict.peak_fatigue:.2f}{limit}; the assembly is {verdict.label}"
             + (": " + "; ".join(verdict.reasons) if verdict.reasons else "")]
    optimum = verdict.optimum
    if optimum is None:
        if verdict.optimum_note:
            lines.append(f"exact team optimum: {verdict.optimum_note}")
        return lines
    proof = "" if optimum["optimal"] else " (not proven optimal)"
    gap = verdict.gap
    if gap is None:
        compared = ""
    else:
        share = f" ({100 * abs(gap) / optimum['makespan']:.1f} %)" \
            if optimum["makespan"] > 0 else ""
        compared = f"; yours took {gap:.2f} t.u.{share} more" if gap >= 0 else (
            f"; yours was {-gap:.2f} t.u.{share} quicker"
            + (", but unwanted (the optimum is the best wanted assembly)"
               if verdict.unwanted else ""))
    lines.append(f"exact team optimum: {optimum['makespan']:.2f} t.u.{proof}, start order "
                 f"{start_order(optimum['schedule'])} (h: human, r: robot){compared}")
    return lines


def record_participant(path: Path) -> str:
    """The participant id a terminal session records under: the record file's name (its
    letters, digits, ``_`` and ``-``)."""
    name = re.sub(r"[^A-Za-z0-9_-]+", "-", Path(path).stem).strip("-")
    return name[:64] or "play"


def play(env: Any, robot: Policy, seed: int | None = None,
         read: Callable[[str], str] | None = None, write: Callable[[str], Any] = print, *,
         record: Path | None = None, optimum: dict[str, Any] | None = None,
         optimum_note: str | None = None, setting: dict[str, Any] | None = None,
         ) -> dict[str, Any] | None:
    """Run one episode with the person as the human; the final summary, or None if they quit.

    ``env`` is a ``hrc_assembly_v0.parallel_env(invalid_action="raise")``; steps where the
    human is busy or has nothing to start play through without asking; ``robot`` acts on the
    robot's observation vector and mask. ``read`` defaults to :func:`input`. With ``record``
    (a new file), the session is recorded there as it happens, in the recording format
    (:mod:`hrc_asp.experiments.recordings.format`; a session the person quits or interrupts
    ends with ``stop``). ``optimum``, ``optimum_note`` and ``setting``: as for
    :class:`~hrc_asp.experiments.play.PlaySession`.
    """
    read = read if read is not None else input
    writer = None
    if record is not None:
        record = Path(record)
        if record.exists() and record.stat().st_size:
            raise ConfigurationError(f"{record}: exists already; record to a new file")
        setting = dict(setting or {})
        entry = {"episode": 0, "condition": PLAY_CONDITION,
                 "problem": setting.get("problem", env.problem.name),
                 "robot": setting.get("robot", robot.algorithm), "seed": seed}
        writer = RecordingWriter(record, participant_header(record_participant(record),
                                                            PLAY_CONDITION, [entry]))
    try:
        session = PlaySession(env, robot, seed=seed, optimum=optimum,
                              optimum_note=optimum_note, setting=setting, writer=writer,
                              condition=PLAY_CONDITION, show={"fatigue": True})
        try:
            write(introduction(session))
            return _run(session, read, write)
        finally:
            session.stop()  # a session interrupted is recorded as left
    finally:
        if writer is not None:
            writer.close()
            write(f"record: {terminal_safe(record)}")


def _run(session: PlaySession, read: Callable[[str], str],
         write: Callable[[str], Any]) -> dict[str, Any] | None:
    while not session.over:
        write(screen(session))
        try:
            typed = read(prompt(session))
        except EOFError:
            typed = "q"
        choice = session.parse(typed)
        if choice == QUIT:
            session.stop()
            write("stopped; the assembly is not finished")
            return None
        if isinstance(choice, str):
            session.refuse(typed, choice)
            write(terminal_safe(choice))
            continue
        session.choose(choice)
    env = session.env
    summary = {**env.team.summary(), "schedule": env.schedule(), "sequence": env.sequence()}
    write(screen(session))
    for line in verdict_lines(session.verdict()):
        write(_screen(line))
    return summary
