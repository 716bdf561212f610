"""Reading and writing assembly problems as TOML (the schema of the README's "Problem files").

The reader is strict: unknown keys, missing fields, wrong types and anything
:func:`~hrc_asp.problem.validation.check_problem` rejects raise :class:`~hrc_asp.ProblemError`
naming the file and the field. It never lets a parser exception or a traceback through.
"""

from __future__ import annotations

import dataclasses
import re
import sys
import tomllib
import warnings
from collections.abc import Callable
from importlib import resources
from pathlib import Path
from typing import Any

import tomli_w

from hrc_asp.checks import is_integer, show_value
from hrc_asp.errors import ProblemError, ProblemWarning
from hrc_asp.problem.analysis import WANTED_SEARCH_WORK, has_wanted_sequence
from hrc_asp.problem.model import AssemblyProblem
from hrc_asp.problem.parts import (
    RULE_TYPES,
    TOOL_SETUP,
    Correction,
    PreferenceRule,
    RobotSpec,
    Setup,
    Task,
)
from hrc_asp.problem.validation import MAX_ID

#: A problem file is a few kB; a 380-node TSPLIB SOP with its matrix is about 1 MB.
MAX_FILE_BYTES = 8 << 20

_TOP_KEYS = {"problem", "setups", "tasks", "corrections", "preferences", "robot", "human"}
_PROBLEM_KEYS = {"name": True, "description": False, "tool_change_time": True,
                 "first_pickup_is_change": False}
_TASK_KEYS = {"id": True, "name": False, "base_time": True, "tool": True, "after": False,
              "robot_time": False, "ergonomic_load": False, "setup": False}
_SETUP_KEYS = {"name": True, "change_time": False, "values": False, "matrix": False}
_ROBOT_KEYS = {"speed_factor": False, "tool_change_time": False, "cannot_do": False}
_CORRECTION_KEYS = {"done": True, "task": True, "delta": True}
#: Each rule kind's keys (all required): ``kind`` and its class's fields.
_RULE_KEYS: dict[str, dict[str, bool]] = {
    kind: dict.fromkeys(["kind", *(f.name for f in dataclasses.fields(rule))], True)
    for kind, rule in RULE_TYPES.items()}


#: Resolvers of problem names that are neither built-ins nor files: each takes the name and
#: gives its problem, None when the name is not its own, or raises for a name it owns but does
#: not know. :mod:`hrc_asp.problem.suite` registers the benchmark suite's names.
_NAMED_PROBLEMS: list[Callable[[str], AssemblyProblem | None]] = []


def register_named_problems(resolve: Callable[[str], AssemblyProblem | None]) -> None:
    """Let :func:`load_problem` take the names ``resolve`` knows (tried after the built-ins)."""
    if resolve not in _NAMED_PROBLEMS:
        _NAMED_PROBLEMS.append(resolve)


#: Readers of a document with a top-level ``base`` key (an overlay on another problem, see
#: :mod:`hrc_asp.problem.hrc_overlay`, which registers the one reader): it takes the document
#: and its source and gives the problem.
_OVERLAY_READERS: list[Callable[[dict[str, Any], str], AssemblyProblem]] = []


def register_overlay_reader(read: Callable[[dict[str, Any], str], AssemblyProblem]) -> None:
    """Let :func:`parse_problem` read overlay documents (those with a top-level ``base``)."""
    if read not in _OVERLAY_READERS:
        _OVERLAY_READERS.append(read)


def builtin_problems() -> list[str]:
    """Names of the problems shipped with the package."""
    folder = resources.files("hrc_asp") / "data"
    return sorted(p.name.removesuffix(".toml") for p in folder.iterdir()
                  if p.name.endswith(".toml"))


def load_problem(name_or_path: str | Path | AssemblyProblem) -> AssemblyProblem:
    """Load a problem from a built-in name (``"airplane"``), a benchmark suite entry's name
    (``"salbp/tonge70"``, see :mod:`hrc_asp.problem.suite`) or a TOML file path.

    A string that is exactly a built-in or entry name always means that problem, whatever the
    working folder holds; ``"./airplane"`` or ``Path("airplane")`` names a file. An
    :class:`AssemblyProblem` passes through unchanged, so APIs can take any of the three.
    """
    if isinstance(name_or_path, AssemblyProblem):
        return name_or_path
    if not isinstance(name_or_path, str | Path):
        raise TypeError(f"expected a problem name, path or AssemblyProblem, got {name_or_path!r}")
    if isinstance(name_or_path, str) and name_or_path in builtin_problems():
        resource = resources.files("hrc_asp") / "data" / f"{name_or_path}.toml"
        return _warn_if_all_unwanted(
            parse_problem(resource.read_bytes(), source=f"{name_or_path}.toml"))
    if isinstance(name_or_path, str):
        for resolve in _NAMED_PROBLEMS:
            named = resolve(name_or_path)
            if named is not None:
                return _warn_if_all_unwanted(named)
    path = Path(name_or_path)
    shown = str(name_or_path) or str(path)  # as the caller spelled it ("./airplane" stays)
    try:  # exists() and is_file() raise for e.g. a name too long or a folder we may not enter
        exists = path.exists()
        is_file = exists and path.is_file()
    except OSError as exc:
        raise ProblemError(f"{shown}: cannot read: {exc.strerror or exc}") from None
    if not exists:
        raise ProblemError(f"{shown}: no such file, and not a built-in problem "
                           f"(built-ins: {', '.join(builtin_problems())})")
    if not is_file:
        raise ProblemError(f"{shown}: not a regular file")
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise ProblemError(f"{shown}: file is {size} bytes; problem files are limited to "
                               f"{MAX_FILE_BYTES} bytes")
        data = path.read_bytes()
    except OSError as exc:
        raise ProblemError(f"{shown}: cannot read: {exc.strerror or exc}") from None
    return _warn_if_all_unwanted(parse_problem(data, source=shown))


def _warn_if_all_unwanted(problem: AssemblyProblem) -> AssemblyProblem:
    """Warn when the preferences leave no wanted sequence (allowed, but probably a mistake).

    The check is bounded (a hostile file must not make ``validate`` run for hours); when it
    cannot decide, that is said in a warning too.
    """
    if not problem.preferences:
        return problem
    found = has_wanted_sequence(problem, max_work=WANTED_SEARCH_WORK)
    if found is False:
        warnings.warn(f"{problem.source}: preferences: every feasible sequence is unwanted, so "
                      "every finished episode is rewarded -1", ProblemWarning, stacklevel=3)
    elif found is None:
        warnings.warn(f"{problem.source}: preferences: could not check within "
                      f"{WANTED_SEARCH_WORK} steps whether any feasible sequence is wanted",
                      ProblemWarning, stacklevel=3)
    return problem


def parse_problem(data: bytes | str, source: str = "<string>") -> AssemblyProblem:
    """Parse and validate the TOML text of a problem file."""
    if isinstance(data, bytes):
        if len(data) > MAX_FILE_BYTES:
            raise ProblemError(f"{source}: {len(data)} bytes; problem files are limited to "
                               f"{MAX_FILE_BYTES} bytes")
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise ProblemError(f"{source}: not UTF-8 text (byte 0x{data[exc.start]:02x} at "
                               f"offset {exc.start})") from None
    else:
        text = data
        if len(text) > MAX_FILE_BYTES:
            raise ProblemError(f"{source}: {len(text)} characters; problem files are limited to "
                               f"{MAX_FILE_BYTES} bytes")
    text = text.removeprefix("\ufeff")  # a byte order mark, as some editors write
    if not text.strip():
        raise ProblemError(f"{source}: file is empty")
    try:
        document = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ProblemError(f"{source}: not valid TOML: {exc}") from None
    except RecursionError:
        raise ProblemError(f"{source}: not valid TOML: nested too deeply") from None
    except ValueError as exc:
        # tomllib lets int()'s digit limit through (a decimal literal over 4300 digits).
        raise ProblemError(f"{source}: {_too_long_integer(text, exc)}") from None
    if "base" in document and _OVERLAY_READERS:
        return _OVERLAY_READERS[0](document, source)
    return problem_from_dict(document, source=source)


def _too_long_integer(text: str, exc: ValueError) -> str:
    """Where the decimal literal too long for ``int()`` is, as precisely as can be told."""
    limit = sys.get_int_max_str_digits()
    found = re.search(rf"[0-9][0-9_]{{{limit},}}", text)
    if found is None:
        return f"not valid TOML: {' '.join(str(exc).split())[:200]}"
    start = text.rfind("\n", 0, found.start()) + 1
    line = text.count("\n", 0, start) + 1
    key = text[start:found.start()].split("=")[0].strip()
    field = f" ({key[:40]})" if key and "=" in text[start:found.start()] else ""
    return f"line {line}{field}: an integer has more than {limit} digits"


def _key(key: str) -> str:
    text = repr(key)
    return text if len(text) <= 60 else text[:57] + "..."


def _table(value: Any, source: str, where: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise ProblemError(f"{source}: {where}: must be a table, got {type(value).__name__}")
    return value


def _array_of_tables(document: dict[str, Any], key: str, source: str) -> list[dict[str, Any]]:
    value = document.get(key, [])
    if not isinstance(value, list):
        raise ProblemError(f"{source}: {key}: must be an array of tables ([[{key}]]), "
                           f"got {type(value).__name__}")
    return [_table(item, source, f"{key}[{n}]") for n, item in enumerate(value)]


def _check_keys(table: dict[str, Any], spec: dict[str, bool], source: str, where: str) -> None:
    unknown = sorted(set(table) - set(spec))
    if unknown:
        raise ProblemError(f"{source}: {where}: unknown key {_key(unknown[0])} "
                           f"(allowed: {', '.join(spec)})")
    missing = [k for k, required in spec.items() if required and k not in table]
    if missing:
        raise ProblemError(f"{source}: {where}: missing required key {missing[0]!r}")


def problem_from_dict(document: dict[str, Any], source: str = "<dict>") -> AssemblyProblem:
    """Build and validate a problem from the parsed TOML document (a nested dict)."""
    document = _table(document, source, "document")
    unknown = sorted(set(document) - _TOP_KEYS)
    if unknown:
        raise ProblemError(f"{source}: unknown top-level key {_key(unknown[0])} "
                           f"(allowed: {', '.join(sorted(_TOP_KEYS))})")
    if "problem" not in document:
        raise ProblemError(f"{source}: missing the [problem] table")
    header = _table(document["problem"], source, "problem")
    _check_keys(header, _PROBLEM_KEYS, source, "problem")
    if "tasks" not in document:
        raise ProblemError(f"{source}: tasks: there must be at least one [[tasks]] table")

    setups = _setups_from_dict(document, source)
    tasks = []
    for n, raw in enumerate(_array_of_tables(document, "tasks", source)):
        _check_keys(raw, _TASK_KEYS, source, f"tasks[{n}]")
        after = raw.get("after", [])
        tid = raw["id"]
        # The default name only for a plausible id: str() of a huge one raises ValueError,
        # and check_problem rejects the id anyway.
        plausible = is_integer(tid) and 0 < tid <= MAX_ID
        tasks.append(Task(
            id=tid,
            name=raw.get("name", f"task {tid}" if plausible else "task"),
            base_time=raw["base_time"],
            tool=raw["tool"],
            after=tuple(after) if isinstance(after, list) else after,
            robot_time=raw.get("robot_time"),
            ergonomic_load=raw.get("ergonomic_load", 0.0),
            setup=_table(raw.get("setup", {}), source, f"tasks[{n}].setup"),
        ))
    corrections = []
    for n, raw in enumerate(_array_of_tables(document, "corrections", source)):
        _check_keys(raw, _CORRECTION_KEYS, source, f"corrections[{n}]")
        corrections.append(Correction(done=raw["done"], task=raw["task"], delta=raw["delta"]))
    preferences: list[PreferenceRule] = []
    for n, raw in enumerate(_array_of_tables(document, "preferences", source)):
        if "kind" not in raw:
            raise ProblemError(f"{source}: preferences[{n}]: missing required key 'kind' "
                               f"(one of {', '.join(map(repr, _RULE_KEYS))})")
        kind = raw["kind"]
        if not isinstance(kind, str) or kind not in _RULE_KEYS:  # a list kind is unhashable
            raise ProblemError(f"{source}: preferences[{n}].kind: must be one of "
                               f"{', '.join(map(repr, _RULE_KEYS))}, got {show_value(kind)}")
        _check_keys(raw, _RULE_KEYS[kind], source, f"preferences[{n}] ({kind})")
        fields = {k: v for k, v in raw.items() if k != "kind"}
        preferences.append(RULE_TYPES[kind](**fields))
    robot_table = _table(document.get("robot", {}), source, "robot")
    _check_keys(robot_table, _ROBOT_KEYS, source, "robot")
    cannot = robot_table.get("cannot_do", [])
    robot = RobotSpec(speed_factor=robot_table.get("speed_factor", 1.0),
                      tool_change_time=robot_table.get("tool_change_time"),
                      cannot_do=tuple(cannot) if isinstance(cannot, list) else cannot)
    human = _table(document.get("human", {}), source, "human")

    return AssemblyProblem(
        name=header["name"],
        description=header.get("description", ""),
        tool_change_time=header["tool_change_time"],
        first_pickup_is_change=header.get("first_pickup_is_change", False),
        tasks=tuple(tasks),
        corrections=tuple(corrections),
        preferences=tuple(preferences),
        robot=robot,
        human=tuple(sorted(human.items())),
        setups=setups,
        source=source,
    )


def _setups_from_dict(document: dict[str, Any], source: str) -> tuple[Setup, ...]:
    """The ``[[setups]]`` tables (validation of the values is the model's)."""
    setups = []
    for n, raw in enumerate(_array_of_tables(document, "setups", source)):
        _check_keys(raw, _SETUP_KEYS, source, f"setups[{n}]")
        name = raw["name"]
        if name == TOOL_SETUP and "change_time" in raw:
            raise ProblemError(f"{source}: setups[{n}] (tool).change_time: the tool's change "
                               "time is problem.tool_change_time; a 'tool' entry gives only "
                               "values and a matrix")
        if name != TOOL_SETUP and "change_time" not in raw and "matrix" not in raw:
            raise ProblemError(f"{source}: setups[{n}]: give change_time (or values and a "
                               "matrix): what a change of this attribute costs")
        values, matrix = raw.get("values", []), raw.get("matrix")
        setups.append(Setup(name=name, change_time=raw.get("change_time", 0.0),
                            values=tuple(values) if isinstance(values, list) else values,
                            matrix=matrix))
    return tuple(setups)


def problem_to_dict(problem: AssemblyProblem) -> dict[str, Any]:
    """The TOML document (as a dict) that :func:`problem_from_dict` reads back to ``problem``."""
    header: dict[str, Any] = {"name": problem.name}
    if problem.description:
        header["description"] = problem.description
    header["tool_change_time"] = float(problem.tool_change_time)
    if problem.first_pickup_is_change:
        header["first_pickup_is_change"] = True
    document: dict[str, Any] = {"problem": header}
    if problem.setups:
        document["setups"] = [_setup_to_dict(spec) for spec in problem.setups]
    document["tasks"] = [_task_to_dict(t) for t in problem.tasks]
    if problem.corrections:
        document["corrections"] = [{"done": c.done, "task": c.task, "delta": float(c.delta)}
                                   for c in problem.corrections]
    if problem.preferences:
        document["preferences"] = [{"kind": r.kind, **dataclasses.asdict(r)}
                                   for r in problem.preferences]
    robot = problem.robot
    if robot != RobotSpec():
        table: dict[str, Any] = {"speed_factor": float(robot.speed_factor)}
        if robot.tool_change_time is not None:
            table["tool_change_time"] = float(robot.tool_change_time)
        if robot.cannot_do:
            table["cannot_do"] = list(robot.cannot_do)
        document["robot"] = table
    if problem.human:
        document["human"] = dict(problem.human)
    return document


def _task_to_dict(task: Task) -> dict[str, Any]:
    row: dict[str, Any] = {"id": task.id, "name": task.name, "base_time": float(task.base_time),
                           "tool": task.tool, "after": list(task.after)}
    if task.robot_time is not None:
        row["robot_time"] = float(task.robot_time)
    if task.ergonomic_load:
        row["ergonomic_load"] = float(task.ergonomic_load)
    if task.setup:
        row["setup"] = dict(task.setup)
    return row


def _setup_to_dict(spec: Setup) -> dict[str, Any]:
    row: dict[str, Any] = {"name": spec.name}
    if not spec.is_tool:
        row["change_time"] = float(spec.change_time)
    if spec.values:
        row["values"] = list(spec.values)
    if spec.matrix is not None:
        row["matrix"] = [[v if isinstance(v, int) else float(v) for v in r] for r in spec.matrix]
    return row


def problem_to_toml(problem: AssemblyProblem) -> str:
    """Serialize a problem as TOML text, in the schema :func:`parse_problem` reads."""
    return tomli_w.dumps(problem_to_dict(problem))


def validate_file(path: str | Path) -> tuple[AssemblyProblem, list[str]]:
    """Load a problem file for ``hrc-asp validate``: the problem and the warnings it raised."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        problem = load_problem(path)
    return problem, [str(w.message) for w in caught]
