"""Measured HRC data for a product kept elsewhere: a small TOML overlay on a named problem.

A lab that measured its robot and its people beside a suite product needs not copy the
product's file: an overlay names the problem it sits on and gives only what was measured::

    base = "salbp/gunther"        # any problem name load_problem takes, or a path
    description = "our cell, 2026-03 measurements"   # optional, added to the base's

    [robot]                       # optional; each key replaces the base's
    speed_factor = 1.4            # robot time of tasks without their own robot_time
    tool_change_time = 1.0

    [[tasks]]                     # one row per task whose numbers were measured
    id = 3
    robot_time = 12.0             # > 0
    ergonomic_load = 0.4          # in [0, 1]
    robot = false                 # the robot cannot do task 3 (true: it can)

What a row leaves out stays the base's, so ``base = "salbp/gunther+hrc"`` starts from the
derived HRC data (:mod:`hrc_asp.problem.hrc_data`) and replaces some of it, and ``base =
"salbp/gunther"`` from none (speed factor 1, no loads, the robot can do everything). A path
in ``base`` is taken relative to the overlay's folder; the base may not be an overlay itself.
Every error names the overlay file and its field: unknown keys, a task id the base lacks, a
task given twice, a load outside [0, 1], a time that is not positive, ``robot = false`` beside
a ``robot_time``, and a robot left without a task.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from hrc_asp.checks import is_integer, show_value
from hrc_asp.errors import ProblemError
from hrc_asp.problem.io import load_problem, register_overlay_reader
from hrc_asp.problem.model import AssemblyProblem

#: The overlay's keys: top level, ``[robot]`` and each ``[[tasks]]`` row (True: required).
_TOP_KEYS = {"base": True, "description": False, "robot": False, "tasks": False}
_ROBOT_KEYS = {"speed_factor": False, "tool_change_time": False}
_ROW_KEYS = {"id": True, "robot_time": False, "ergonomic_load": False, "robot": False}

_reading: list[str] = []  # the overlay being read, to refuse an overlay as a base


def _fail(source: str, where: str, message: str) -> ProblemError:
    return ProblemError(f"{source}: {where}: {message}")


def _check_keys(table: Any, spec: dict[str, bool], source: str, where: str) -> dict[str, Any]:
    if not isinstance(table, dict):
        raise _fail(source, where, f"must be a table, got {type(table).__name__}")
    for key in table:
        if key not in spec:
            raise _fail(source, where, f"unknown key {key!r} (allowed: {', '.join(spec)})")
    for key, required in spec.items():
        if required and key not in table:
            raise _fail(source, where, f"missing required key {key!r}")
    return table


def _number(value: Any, source: str, where: str, *, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or value != value \
            or abs(value) > 1e15:
        raise _fail(source, where, f"must be a finite number, got {show_value(value)}")
    if positive and not value > 0:
        raise _fail(source, where, f"must be > 0, got {value:g}")
    if not positive and value < 0:
        raise _fail(source, where, f"must be >= 0, got {value:g}")
    return float(value)


def _base_problem(base: Any, source: str) -> AssemblyProblem:
    """The problem ``base`` names (a path relative to the overlay's folder where one is)."""
    if not isinstance(base, str) or not base:
        raise _fail(source, "base", f"must be a problem name or path, got {show_value(base)}")
    name, suffix = (base[:-4], base[-4:]) if base.endswith("+hrc") else (base, "")
    beside = Path(source).parent / name
    if not Path(name).is_absolute() and beside.is_file():
        base = f"{beside}{suffix}"
    if _reading:
        raise _fail(source, "base", f"{_reading[-1]} is an overlay itself; an overlay's base "
                    "must be a problem")
    _reading.append(source)
    try:
        return load_problem(base)
    except ProblemError as exc:
        raise _fail(source, "base", str(exc)) from None
    finally:
        _reading.pop()


def read_overlay(document: dict[str, Any], source: str) -> AssemblyProblem:
    """The problem of an overlay document (see the module's description)."""
    _check_keys(document, _TOP_KEYS, source, "overlay")
    problem = _base_problem(document["base"], source)
    robot_table = _check_keys(document.get("robot", {}), _ROBOT_KEYS, source, "robot")
    robot = problem.robot
    if "speed_factor" in robot_table:
        robot = dataclasses.replace(robot, speed_factor=_number(
            robot_table["speed_factor"], source, "robot.speed_factor", positive=True))
    if "tool_change_time" in robot_table:
        robot = dataclasses.replace(robot, tool_change_time=_number(
            robot_table["tool_change_time"], source, "robot.tool_change_time"))
    rows = document.get("tasks", [])
    if not isinstance(rows, list):
        raise _fail(source, "tasks", "must be an array of tables ([[tasks]])")
    index = problem.index_of
    tasks = list(problem.tasks)
    cannot = set(robot.cannot_do)
    seen: dict[int, int] = {}
    for k, row in enumerate(rows):
        where = f"tasks[{k}]"
        _check_keys(row, _ROW_KEYS, source, where)
        tid = row["id"]
        if not is_integer(tid) or tid not in index:
            raise _fail(source, f"{where}.id", f"no task {show_value(tid)} in "
                        f"{problem.source}")
        if tid in seen:
            raise _fail(source, f"{where}.id", f"task {tid} is given twice (also "
                        f"tasks[{seen[tid]}])")
        seen[tid] = k
        changes: dict[str, Any] = {}
        if "robot_time" in row:
            changes["robot_time"] = _number(row["robot_time"], source, f"{where}.robot_time",
                                            positive=True)
        if "ergonomic_load" in row:
            load = _number(row["ergonomic_load"], source, f"{where}.ergonomic_load")
            if load > 1:
                raise _fail(source, f"{where}.ergonomic_load", f"must be between 0 and 1 (a "
                            f"share of the human's capacity), got {load:g}")
            changes["ergonomic_load"] = load
        if "robot" in row:
            if not isinstance(row["robot"], bool):
                raise _fail(source, f"{where}.robot", f"must be true or false, got "
                            f"{show_value(row['robot'])}")
            if not row["robot"] and "robot_time" in row:
                raise _fail(source, where, "robot = false (the robot cannot do it) beside a "
                            "robot_time")
            (cannot.add if not row["robot"] else cannot.discard)(tid)
        tasks[index[tid]] = dataclasses.replace(tasks[index[tid]], **changes)
    if len(cannot) == problem.n_tasks:
        raise _fail(source, "tasks", "robot = false for every task left: the robot can do "
                    "none of them")
    robot = dataclasses.replace(robot, cannot_do=tuple(t.id for t in tasks if t.id in cannot))
    description = document.get("description", "")
    if not isinstance(description, str):
        raise _fail(source, "description", f"must be text, got {show_value(description)}")
    described = " ".join(part for part in (problem.description, description) if part)
    try:
        return problem.replace(tasks=tuple(tasks), robot=robot, description=described,
                               source=source)
    except ProblemError as exc:  # what only the whole problem can tell (e.g. times >= 0)
        raise _fail(source, "overlay", str(exc)) from None


register_overlay_reader(read_overlay)
