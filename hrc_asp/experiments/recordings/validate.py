"""Validating a recording: its structure (the reader's checks), its plan and problems, and a
replay of every episode that must give what was recorded."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from hrc_asp.errors import HrcAspError, RecordingError
from hrc_asp.experiments.recordings.format import problem_sha256
from hrc_asp.experiments.recordings.reader import RecordedEpisode, read_recording
from hrc_asp.experiments.recordings.replay import replay_episode
from hrc_asp.problem.io import load_problem


def _close(a: Any, b: Any) -> bool:
    """Equal numbers (within rounding), or equal other values (lists item by item)."""
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        return len(a) == len(b) and all(_close(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, int | float) and isinstance(b, int | float) \
            and not isinstance(a, bool) and not isinstance(b, bool):
        return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-9)
    return a == b


def _field(event: dict[str, Any], name: str) -> Any:
    """A field of ``event``, ``decision.x`` inside its decision."""
    for part in name.split("."):
        event = event[part]
    return event


def _plan_problems(where: str, episode: RecordedEpisode, plan: list[dict[str, Any]]) -> list[str]:
    entry = next((e for e in plan if e.get("episode") == episode.episode), None)
    if entry is None:
        return [f"{where}: not in the header's plan"]
    return [f"{where}: field {name!r} is {episode.start[name]!r}, the plan says {entry[name]!r}"
            for name in ("condition", "problem", "robot", "seed")
            if episode.start[name] != entry[name]]


def episode_problems(episode: RecordedEpisode, where: str) -> list[str]:
    """What is wrong with one episode: its problem (found, the same sha256) and its replay
    (the recorded clocks; for an ended episode its schedule, makespan, peak fatigue, sequence
    and verdict)."""
    try:
        problem = load_problem(episode.problem)
    except HrcAspError as error:
        return [f"{where}: field 'problem': cannot load {episode.problem!r}: {error}"]
    if problem_sha256(problem) != episode.start["problem_sha256"]:
        return [f"{where}: field 'problem_sha256': {episode.problem!r} is not the problem it "
                "was played on (its sha256 differs)"]
    try:
        replay = replay_episode(episode, problem)
    except RecordingError as error:
        return [str(error)]
    found = []
    for step, replayed in zip(episode.steps, replay["steps"], strict=True):
        unlike = [name for name in ("clock", "clock_after", "fatigue", "asked")
                  if not _close(step[name], replayed[name])]
        if step["asked"] and step["decision"]["robot_plan"] != step["robot"]:
            unlike.append("decision.robot_plan")
        if unlike:
            found.append(f"{where}, step {step['step']}: field {unlike[0]!r} is "
                         f"{_field(step, unlike[0])!r}, the replay's "
                         f"{replayed.get(unlike[0], step['robot'])!r}")
            break
    end = episode.end
    if end is None:
        return found
    if end["finished"] != replay["finished"]:
        found.append(f"{where}: episode_end says finished {end['finished']}, the replay "
                     f"{replay['finished']}")
        return found
    schedule = {agent: [list(work) for work in works]
                for agent, works in replay["schedule"].items()}
    checks = [("makespan", end["makespan"], replay["makespan"]),
              ("schedule", end["schedule"], schedule),
              ("peak_fatigue", end["peak_fatigue"], replay["peak_fatigue"]),
              ("sequence", end["sequence"], replay["sequence"])]
    if end["finished"]:
        verdict = "unwanted" if replay["unwanted"] else "wanted"
        checks.append(("verdict", end["verdict"], verdict))
    for name, recorded, replayed in checks:
        if not _close(recorded, replayed):
            found.append(f"{where}: episode_end field {name!r} is {recorded!r}, the replay's "
                         f"{replayed!r}")
    return found


def validate_recording(path: str | Path, *, notes: list[str] | None = None) -> list[str]:
    """What is wrong with the recording in ``path`` (empty: it is valid): a malformed line
    (the reader's error), an episode not in the header's plan or unlike it, a problem that is
    not the one played, a replay unlike the record. ``notes`` receives what is not wrong but
    worth saying: a torn last line (ignored), an unfinished episode."""
    try:
        recording = read_recording(path)
    except RecordingError as error:
        return [str(error)]
    notes = [] if notes is None else notes
    found: list[str] = []
    if recording.torn_tail:
        notes.append(f"{path}:{len(recording.events) + 1}: a torn last line (an interrupted "
                     "write), ignored")
    plan = recording.header["plan"]
    for episode in recording.episodes:
        where = f"{path}: episode {episode.episode}"
        found += _plan_problems(where, episode, plan)
        found += episode_problems(episode, where)
        if not episode.ended:
            notes.append(f"{where}: unfinished (no episode_end); it can be resumed")
    return found


__all__ = ["episode_problems", "validate_recording"]
