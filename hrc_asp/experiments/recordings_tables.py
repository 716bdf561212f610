"""Recordings of people playing as tables: one row per decision, per episode or per team step,
a summary per participant or per condition, and the tables written as CSV or Parquet.

The tables are read from :class:`~hrc_asp.experiments.recordings.Recording` objects (what
:func:`~hrc_asp.experiments.recordings.read_recordings` returns). Every column has a kind
(:class:`Column`): ``int``, ``float``, ``str``, ``bool``, ``ints`` and ``floats`` (lists), or
``json`` (any JSON value). A move (the human's choice, the robot's move) is a ``str``: the task
id, or ``"wait"``. CSV writes lists and ``json`` values as JSON text, booleans as
``true``/``false`` and a missing value as an empty cell; Parquet (through PyArrow, the
``parquet`` extra) keeps lists as list columns and writes ``json`` values as JSON text.

A *rest* is a decision where the participant chose to wait although a task was open; a
*resume* is a session rebuilt from the file after an interruption (a ``resume`` event).
"""

from __future__ import annotations

import json
import statistics
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hrc_asp.errors import ConfigurationError
from hrc_asp.experiments.recordings import RecordedEpisode, Recording
from hrc_asp.output import csv_text, write_atomically

#: The tables :func:`table_rows` builds.
TABLES = ("decisions", "episodes", "steps")
#: What :func:`summarize` groups by.
GROUPS = ("participant", "condition")
#: The file formats :func:`write_table` writes, by file suffix.
FORMATS = {".csv": "csv", ".parquet": "parquet"}
#: What to install for Parquet.
PARQUET_HINT = "pip install 'hrc-asp[parquet]'"

_KINDS = ("int", "float", "str", "bool", "ints", "floats", "json")


@dataclass(frozen=True)
class Column:
    """A column of a table: its name, kind (one of ``int``, ``float``, ``str``, ``bool``,
    ``ints``, ``floats``, ``json``) and what it holds."""

    name: str
    kind: str
    doc: str

    def __post_init__(self) -> None:
        if self.kind not in _KINDS:
            raise ValueError(f"column {self.name}: unknown kind {self.kind!r}")


def _columns(*spec: tuple[str, str, str]) -> tuple[Column, ...]:
    return tuple(Column(*entry) for entry in spec)


_EPISODE_KEY = (
    ("participant", "str", "the participant's anonymous id"),
    ("episode", "int", "the episode's number in the participant's plan (from 0)"),
    ("condition", "str", "the study condition the episode belongs to"),
    ("problem", "str", "the problem's name"),
)

DECISION_COLUMNS = _columns(
    *_EPISODE_KEY,
    ("robot", "str", "the robot's spec (greedy, random, model-based, a policy folder)"),
    ("step", "int", "the team step within the episode (from 0)"),
    ("clock", "float", "simulated time when the participant was asked"),
    ("fatigue", "float", "the human's fatigue when asked"),
    ("wall_s", "float", "seconds since the episode started (wall clock)"),
    ("decision_s", "float", "seconds the choice took"),
    ("done", "ints", "tasks finished before the decision (ids)"),
    ("started", "ints", "tasks started before the decision (ids, in start order)"),
    ("robot_running", "str", "the task the robot was doing (its id), empty if none"),
    ("robot_running_start", "float", "when the robot started it"),
    ("robot_running_end", "float", "when the robot will end it"),
    ("robot_plan", "str", "the robot's move at this step, shown before the choice (id, wait)"),
    ("options", "ints", "the tasks the participant could start (ids)"),
    ("options_nominal", "floats", "each option's nominal time (eq. 18)"),
    ("options_expected", "floats", "each option's expected time for the human if started now"),
    ("can_wait", "bool", "whether waiting was allowed"),
    ("choice", "str", "what the participant chose (task id, or wait)"),
    ("choice_expected", "float", "the chosen task's expected time (empty for wait)"),
    ("robot_move", "str", "the robot's move at this step (task id, or wait)"),
    ("clock_after", "float", "simulated time after the step"),
)

EPISODE_COLUMNS = _columns(
    *_EPISODE_KEY,
    ("robot", "str", "the robot's spec"),
    ("seed", "int", "the episode's seed"),
    ("human_model", "json", "the human's body model (durations, fatigue, verdict)"),
    ("human_options", "json", "the body model's options"),
    ("rules", "json", "the team rules"),
    ("finished", "bool", "whether the assembly was finished"),
    ("stopped", "bool", "whether the participant left the episode unfinished"),
    ("verdict", "str", "wanted, unwanted or not finished"),
    ("reasons", "json", "why it is unwanted (list of text)"),
    ("makespan", "float", "the makespan (the clock at the end, if unfinished)"),
    ("peak_fatigue", "float", "the human's peak fatigue"),
    ("fatigue_limit", "float", "the human's fatigue limit"),
    ("optimum", "float", "the exact team optimum's makespan, if known"),
    ("steps", "int", "team steps recorded"),
    ("decisions", "int", "steps where the participant chose"),
    ("rests", "int", "decisions where the participant chose to wait"),
    ("resumes", "int", "times the session was rebuilt after an interruption"),
    ("decision_s_total", "float", "seconds spent choosing, all decisions together"),
    ("decision_s_mean", "float", "mean seconds per decision"),
    ("sequence", "ints", "the start order (task ids)"),
    ("schedule", "json", "the schedule: {human: [[id, start, end], ...], robot: [...]}"),
)

STEP_COLUMNS = _columns(
    *_EPISODE_KEY,
    ("step", "int", "the team step within the episode (from 0)"),
    ("clock", "float", "simulated time before the step"),
    ("fatigue", "float", "the human's fatigue before the step"),
    ("asked", "bool", "whether the participant chose (false: played through)"),
    ("human_move", "str", "the human's move (task id, or wait)"),
    ("robot_move", "str", "the robot's move (task id, or wait)"),
    ("clock_after", "float", "simulated time after the step"),
    ("finished", "json", "tasks finished during the step: [{agent, task, start, end}, ...]"),
)

_TABLE_COLUMNS = {"decisions": DECISION_COLUMNS, "episodes": EPISODE_COLUMNS,
                  "steps": STEP_COLUMNS}

SUMMARY_COLUMNS = _columns(
    ("group", "str", "the participant or the condition"),
    ("episodes", "int", "episodes started"),
    ("finished", "int", "episodes finished"),
    ("wanted", "int", "finished episodes judged wanted"),
    ("unwanted", "int", "finished episodes judged unwanted"),
    ("mean_makespan", "float", "mean makespan of the finished episodes"),
    ("decisions", "int", "decisions recorded"),
    ("mean_decision_s", "float", "mean seconds per decision"),
    ("rests", "int", "decisions where the participant chose to wait"),
    ("resumes", "int", "sessions rebuilt after an interruption"),
)


def table_columns(table: str) -> tuple[Column, ...]:
    """The columns of ``table`` (one of :data:`TABLES`)."""
    try:
        return _TABLE_COLUMNS[table]
    except KeyError:
        raise ConfigurationError(f"unknown table {table!r}: choose one of "
                                 f"{', '.join(TABLES)}") from None


def _move(value: Any) -> str | None:
    """A move as a table holds it: the task id as text, ``"wait"``, or None."""
    return None if value is None else str(value)


def _key(episode: RecordedEpisode) -> dict[str, Any]:
    return {"participant": episode.participant, "episode": episode.episode,
            "condition": episode.condition, "problem": episode.problem}


def _episodes(recordings: Iterable[Recording]) -> list[RecordedEpisode]:
    return [episode for recording in recordings for episode in recording.episodes]


def _count(episode: RecordedEpisode, kind: str) -> int:
    """How many events of ``kind`` (``resume``, ``stop``) the episode has."""
    return sum(event["event"] == kind for event in episode.events)


def _is_rest(step: dict[str, Any]) -> bool:
    return step.get("human") == "wait"


def decision_row(episode: RecordedEpisode, step: dict[str, Any]) -> dict[str, Any]:
    """One row of the ``decisions`` table: an asked ``step`` of ``episode``."""
    decision = step["decision"]
    running = decision["running"].get("robot") or {}
    options = decision["options"]
    expected = {str(option["task"]): option["expected"] for option in options}
    choice = _move(step["human"])
    return {**_key(episode), "robot": str(episode.robot), "step": step["step"],
            "clock": step["clock"], "fatigue": step["fatigue"],
            "wall_s": decision["wall_s"], "decision_s": decision["decision_s"],
            "done": list(decision["done"]), "started": list(decision["started"]),
            "robot_running": _move(running.get("task")),
            "robot_running_start": running.get("start"), "robot_running_end": running.get("end"),
            "robot_plan": _move(decision["robot_plan"]),
            "options": [option["task"] for option in options],
            "options_nominal": [option["nominal"] for option in options],
            "options_expected": [option["expected"] for option in options],
            "can_wait": decision["can_wait"], "choice": choice,
            "choice_expected": expected.get(choice), "robot_move": _move(step["robot"]),
            "clock_after": step["clock_after"]}


def episode_row(episode: RecordedEpisode) -> dict[str, Any]:
    """One row of the ``episodes`` table (an episode without its ``episode_end`` yet: not
    finished, its end's columns empty)."""
    end = episode.end or {}
    decisions = episode.decisions
    seconds = [step["decision"]["decision_s"] for step in decisions]
    return {**_key(episode), "robot": str(episode.robot), "seed": episode.seed,
            "human_model": episode.human_model, "human_options": episode.human_options,
            "rules": episode.rules, "finished": episode.finished,
            "stopped": _count(episode, "stop") > 0,
            "verdict": end.get("verdict", "not finished"), "reasons": end.get("reasons", []),
            "makespan": end.get("makespan"), "peak_fatigue": end.get("peak_fatigue"),
            "fatigue_limit": end.get("fatigue_limit"), "optimum": end.get("optimum"),
            "steps": len(episode.steps), "decisions": len(decisions),
            "rests": sum(map(_is_rest, decisions)),
            "resumes": _count(episode, "resume"),
            "decision_s_total": sum(seconds),
            "decision_s_mean": statistics.fmean(seconds) if seconds else None,
            "sequence": list(end.get("sequence", [])), "schedule": end.get("schedule")}


def step_row(episode: RecordedEpisode, step: dict[str, Any]) -> dict[str, Any]:
    """One row of the ``steps`` table."""
    return {**_key(episode), "step": step["step"], "clock": step["clock"],
            "fatigue": step["fatigue"], "asked": step["asked"],
            "human_move": _move(step["human"]), "robot_move": _move(step["robot"]),
            "clock_after": step["clock_after"], "finished": step["finished"]}


def table_rows(recordings: Iterable[Recording], table: str) -> list[dict[str, Any]]:
    """The rows of ``table`` (one of :data:`TABLES`) over ``recordings``, in file order."""
    table_columns(table)  # an unknown table is refused
    rows: list[dict[str, Any]] = []
    for episode in _episodes(recordings):
        if table == "episodes":
            rows.append(episode_row(episode))
        elif table == "decisions":
            rows.extend(decision_row(episode, step) for step in episode.decisions)
        else:
            rows.extend(step_row(episode, step) for step in episode.steps)
    return rows


def summarize(recordings: Iterable[Recording], by: str) -> list[dict[str, Any]]:
    """Per participant or per condition (``by``, one of :data:`GROUPS`), in order of first
    appearance: episodes started and finished, wanted and unwanted, the finished episodes'
    mean makespan, decisions and their mean seconds, rests and resumes
    (:data:`SUMMARY_COLUMNS`)."""
    if by not in GROUPS:
        raise ConfigurationError(f"unknown grouping {by!r}: choose one of {', '.join(GROUPS)}")
    groups: dict[str, list[dict[str, Any]]] = {}
    seconds: dict[str, list[float]] = {}
    for episode in _episodes(recordings):
        row = episode_row(episode)
        groups.setdefault(str(row[by]), []).append(row)
        seconds.setdefault(str(row[by]), []).extend(
            step["decision"]["decision_s"] for step in episode.decisions)
    summary = []
    for group, rows in groups.items():
        finished = [row for row in rows if row["finished"]]
        summary.append({
            "group": group, "episodes": len(rows), "finished": len(finished),
            "wanted": sum(row["verdict"] == "wanted" for row in finished),
            "unwanted": sum(row["verdict"] == "unwanted" for row in finished),
            "mean_makespan": (statistics.fmean(row["makespan"] for row in finished)
                              if finished else None),
            "decisions": len(seconds[group]),
            "mean_decision_s": statistics.fmean(seconds[group]) if seconds[group] else None,
            "rests": sum(row["rests"] for row in rows),
            "resumes": sum(row["resumes"] for row in rows)})
    return summary


# ----------------------------------------------------------------------------- writing


def _csv_cell(value: Any, kind: str) -> Any:
    if value is None:
        return ""
    if kind in ("ints", "floats", "json"):
        return json.dumps(value)
    if kind == "bool":
        return "true" if value else "false"
    return value


def table_csv(columns: Sequence[Column], rows: Iterable[dict[str, Any]]) -> str:
    """``rows`` as CSV text (see the module docstring for how each kind is written)."""
    return csv_text([column.name for column in columns],
                    ([_csv_cell(row.get(column.name), column.kind) for column in columns]
                     for row in rows))


def _pyarrow() -> tuple[Any, Any]:
    """PyArrow and its Parquet module, or a one-line error naming the extra to install."""
    try:
        import pyarrow
        import pyarrow.parquet
    except ImportError:
        raise ConfigurationError(f"writing Parquet needs PyArrow: {PARQUET_HINT}") from None
    return pyarrow, pyarrow.parquet


def table_parquet(columns: Sequence[Column], rows: Iterable[dict[str, Any]]) -> bytes:
    """``rows`` as a Parquet file's bytes (needs PyArrow: the ``parquet`` extra)."""
    pa, pq = _pyarrow()
    types = {"int": pa.int64(), "float": pa.float64(), "str": pa.string(), "bool": pa.bool_(),
             "ints": pa.list_(pa.int64()), "floats": pa.list_(pa.float64()),
             "json": pa.string()}
    schema = pa.schema([pa.field(column.name, types[column.kind]) for column in columns])
    rows = list(rows)
    data = {column.name: [_parquet_cell(row.get(column.name), column.kind) for row in rows]
            for column in columns}
    sink = pa.BufferOutputStream()
    pq.write_table(pa.Table.from_pydict(data, schema=schema), sink)
    return sink.getvalue().to_pybytes()


def _parquet_cell(value: Any, kind: str) -> Any:
    if value is None:
        return None
    if kind == "json":
        return json.dumps(value)
    if kind == "float":
        return float(value)
    if kind == "floats":
        return [float(item) for item in value]
    return value


def table_format(out: Path) -> str:
    """The format of the file ``out`` names by its suffix (``csv`` or ``parquet``)."""
    try:
        return FORMATS[out.suffix.lower()]
    except KeyError:
        raise ConfigurationError(f"{out}: the file must end in .csv or .parquet") from None


def write_table(out: Path, columns: Sequence[Column], rows: Iterable[dict[str, Any]]) -> None:
    """Write ``rows`` to ``out`` (CSV or Parquet, by its suffix) atomically."""
    fmt = table_format(out)
    data = table_csv(columns, rows) if fmt == "csv" else table_parquet(columns, rows)
    write_atomically(out, data)


__all__ = ["DECISION_COLUMNS", "EPISODE_COLUMNS", "FORMATS", "GROUPS", "PARQUET_HINT",
           "STEP_COLUMNS", "SUMMARY_COLUMNS", "TABLES", "Column", "decision_row", "episode_row",
           "step_row", "summarize", "table_columns", "table_csv", "table_format",
           "table_parquet", "table_rows", "write_table"]
