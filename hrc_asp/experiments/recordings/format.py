"""The recording format, version 1: what a play session leaves behind, one file per participant.

A recording is a JSON-lines file (UTF-8, one JSON object per line, each line ending with
``\\n``), usually named ``<participant>.jsonl``. It is append-only: each event is written as
one line as it happens, then flushed and ``fsync``'ed, so a closed tab or a killed process loses
at most the event being written. A torn (incomplete) last line, left by a process killed while
writing it, is ignored by the reader (:attr:`Recording.torn_tail`; validation reports it) and cut
off by a writer that reopens the file to continue it.

## Every event
- ``"event"``: its kind (below);
- ``"seq"``: 0, 1, 2, ... consecutive in the file (a gap or a repeat is an error);
- ``"utc"``: when it was written, ISO 8601 to the second (``2026-12-24T09:42:06+00:00``).

Fields not listed here may be present (a reader ignores them); every listed field must be.
Task moves are task ids (the problem file's ``id``) or ``"wait"``. Times ``clock``, ``start``,
``end`` and ``makespan`` are simulated time units of the team environment; ``wall_s`` and
``decision_s`` are wall-clock seconds (0 in a simulated recording).

## Kinds
``participant`` (always ``seq`` 0, exactly once):
  ``"format": "hrc-asp-recording"``, ``"version": 1``, ``"participant"`` (the anonymous id,
  ``[A-Za-z0-9_-]{1,64}``), ``"study"`` (its name), ``"study_sha256"`` (sha256 hex of the
  study's TOML text, or null), ``"secret_sha256"`` (sha256 hex of the participant's resume
  secret, or null, as in a simulated recording), ``"plan"``: the episodes to play, in order,
  each ``{"episode": i, "condition": name, "problem": name, "robot": spec, "seed": int}``.

``consent`` (optional): the participant agreed to the consent text (optional field
``"text_sha256"``, the sha256 hex of that text).

``episode_start``:
  ``"episode"`` (its index, from 0), ``"condition"``, ``"problem"`` (the name or path as
  ``hrc_asp.load_problem`` takes it), ``"problem_sha256"`` (sha256 hex of
  ``problem_to_toml(problem)``), ``"human_model"`` and ``"human_options"`` (the human's body
  model, as ``make_human`` takes them: its task times, fatigue and verdict; a person makes the
  choices), ``"rules"`` (``TeamRules.as_dict()``), ``"robot"`` (its spec: ``greedy``,
  ``random``, ``model-based`` or a saved policy's folder), ``"seed"`` (of
  ``env.reset(seed=...)``, or null), ``"show"`` (what the page shows, a dict of booleans, e.g.
  ``{"fatigue": true}``).

``step``: one per team step of the PettingZoo environment ``hrc_assembly_v0``, in order:
  ``"episode"``, ``"step"`` (0, 1, ... within the episode), ``"clock"`` (before the step),
  ``"fatigue"`` (the human's, before the step), ``"human"`` and ``"robot"`` (the moves),
  ``"asked"`` (whether the human chose: false for the steps played through because the human
  was busy or had no task to start), ``"clock_after"``, ``"finished"``: the tasks finished
  during this step's advance, each ``{"agent": "human"|"robot", "task": id, "start": s, "end":
  e}``. When ``asked``, also ``"decision"``, what the human saw and how long it took:

  - ``"wall_s"``: seconds since the episode started, when the choice was made;
  - ``"decision_s"``: seconds the choice took (since the human was asked);
  - ``"done"``: the finished task ids (in task order); ``"started"``: the ids started so far, in
    start order;
  - ``"running"``: ``{"robot": {"task": id, "start": s, "end": e}}`` while the robot works, else
    ``{}``;
  - ``"robot_plan"``: the robot's move at this step (an id or ``"wait"``), shown to the human
    before it chose (the robot acts first, as in ``RobotAssist-v0``); equal to ``"robot"``;
  - ``"options"``: the tasks the human could start, each ``{"task": id, "nominal": eq. 18
    time, "expected": the human's time if started now}``;
  - ``"can_wait"``: whether it could wait.

``refused`` (optional): a move the human asked for that was not legal, and changed nothing:
  ``"episode"``, ``"step"`` (the step it was asked at), ``"typed"`` (what was asked for, as
  text), ``"reason"``.

``stop``: ``"episode"``: the participant left the episode unfinished (an ``episode_end`` with
  ``"finished": false`` follows).

``resume``: ``"episode"``: the session was rebuilt from this file after an interruption (its
  steps replayed); the episode's next steps follow.

``episode_end``:
  ``"episode"``, ``"finished"`` (bool), ``"verdict"`` (``"wanted"``, ``"unwanted"`` or ``"not
  finished"``), ``"reasons"`` (why unwanted: each preference rule broken, the fatigue limit
  passed), ``"makespan"``, ``"peak_fatigue"``, ``"fatigue_limit"`` (or null), ``"schedule"``
  (``{"human": [[id, start, end], ...], "robot": [...]}``), ``"sequence"`` (the ids in start
  order, the human's first at a common start), ``"optimum"`` (the exact team optimum's
  makespan, or null). Optional: ``"optimum_proven"``, ``"optimum_note"``, ``"gap"``.

## Order
``participant`` first; an episode is ``episode_start``, its ``step`` events (``refused``
between them), then, if it was left, ``stop``, then ``episode_end``; ``resume`` may come
between its steps. Episodes follow each other (``consent`` before the first); an episode's
events never interleave with another's. An episode without ``episode_end`` is unfinished (a
participant may resume it).

## Replay
The environment of an episode is ``hrc_assembly_v0.parallel_env(problem,
human_model=human_model, human_options=human_options, rules=TeamRules(**rules),
invalid_action="raise")``, reset with ``seed``; stepping it with the recorded moves
(``{"human": h, "robot": r}``) gives the recorded clocks, and for a finished episode the
recorded ``schedule`` and ``makespan`` (:func:`~hrc_asp.experiments.recordings.replay_episode`).

## Python
``hrc_asp.experiments.recordings``: ``RecordingWriter(path, header)`` appends (a new file starts
with ``participant_header(...)``; an existing one is continued), ``read_recording(path)`` and
``read_recordings(paths)`` read (``Recording``, its ``RecordedEpisode``s), ``replay_episode``
replays, ``validate_recording(path)`` lists what is wrong, ``simulate_recordings(...)`` records a
simulated human. A play session (``hrc_asp.experiments.play.PlaySession``, ``writer=``) writes
the events of an episode as they happen; ``PlaySession.resume`` rebuilds it from its recording.

## Versions
``version`` is 1. A later version that changes or removes a field gets a new number; a reader
refuses a version it does not know.
"""

from __future__ import annotations

import hashlib
import re
from typing import Any

from hrc_asp.errors import RecordingError
from hrc_asp.problem.io import problem_to_toml

#: The ``format`` field of a recording's header.
FORMAT = "hrc-asp-recording"
#: The format's version this library writes and reads.
VERSION = 1
#: A participant's anonymous id.
PARTICIPANT_ID = re.compile(r"[A-Za-z0-9_-]{1,64}")
#: What a move is when the agent waits.
WAIT_MOVE = "wait"

#: Each event kind's fields (beyond ``event``, ``seq`` and ``utc``).
FIELDS: dict[str, tuple[str, ...]] = {
    "participant": ("format", "version", "participant", "study", "study_sha256",
                    "secret_sha256", "plan"),
    "consent": (),
    "episode_start": ("episode", "condition", "problem", "problem_sha256", "human_model",
                      "human_options", "rules", "robot", "seed", "show"),
    "step": ("episode", "step", "clock", "fatigue", "human", "robot", "asked", "clock_after",
             "finished"),
    "refused": ("episode", "step", "typed", "reason"),
    "stop": ("episode",),
    "resume": ("episode",),
    "episode_end": ("episode", "finished", "verdict", "reasons", "makespan", "peak_fatigue",
                    "fatigue_limit", "schedule", "sequence", "optimum"),
}
#: The fields of a step's ``decision``.
DECISION_FIELDS = ("wall_s", "decision_s", "done", "started", "running", "robot_plan",
                   "options", "can_wait")
#: The fields of each entry of the header's ``plan``.
PLAN_FIELDS = ("episode", "condition", "problem", "robot", "seed")
#: The verdicts of ``episode_end``.
VERDICTS = ("wanted", "unwanted", "not finished")


def sha256_text(text: str) -> str:
    """The sha256 hex digest of ``text`` (UTF-8)."""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def problem_sha256(problem: Any) -> str:
    """The sha256 of a problem's TOML text (``problem_to_toml``), as ``episode_start`` holds it."""
    return sha256_text(problem_to_toml(problem))


def check_participant_id(participant: Any, where: str = "participant") -> str:
    """``participant`` if it is a valid anonymous id, else a :class:`RecordingError`."""
    if not isinstance(participant, str) or not PARTICIPANT_ID.fullmatch(participant):
        raise RecordingError(f"{where}: a participant id is 1 to 64 letters, digits, '_' or "
                             f"'-', got {participant!r}")
    return participant


def participant_header(participant: str, study: str, plan: list[dict[str, Any]], *,
                       study_sha256: str | None = None,
                       secret_sha256: str | None = None) -> dict[str, Any]:
    """The ``participant`` event of a new recording (``seq`` and ``utc`` are the writer's)."""
    check_participant_id(participant)
    return {"event": "participant", "format": FORMAT, "version": VERSION,
            "participant": participant, "study": study, "study_sha256": study_sha256,
            "secret_sha256": secret_sha256, "plan": [dict(entry) for entry in plan]}


def missing_field(event: dict[str, Any]) -> str | None:
    """The first listed field ``event`` lacks (its ``decision``'s too, for an asked step), or
    None; an unknown kind is ``"event"``."""
    kind = event.get("event")
    if kind not in FIELDS:
        return "event"
    for name in FIELDS[kind]:
        if name not in event:
            return name
    if kind == "step" and event.get("asked") is True:
        decision = event.get("decision")
        if not isinstance(decision, dict):
            return "decision"
        for name in DECISION_FIELDS:
            if name not in decision:
                return f"decision.{name}"
    return None


__all__ = ["DECISION_FIELDS", "FIELDS", "FORMAT", "PARTICIPANT_ID", "PLAN_FIELDS", "VERDICTS",
           "VERSION", "WAIT_MOVE", "check_participant_id", "missing_field", "participant_header",
           "problem_sha256", "sha256_text"]
