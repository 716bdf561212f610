"""Reading and writing assembly problems as TOML (the schema of SPEC §2).

The reader is strict: unknown keys, missing fields, wrong types and anything
:func:`~hrc_asp.validation.check_problem` rejects raise :class:`~hrc_asp.ProblemError` naming the
file and the field. It never lets a parser exception or a traceback through.
"""

from __future__ import annotations

import tomllib
import warnings
from importlib import resources
from pathlib import Path
from typing import Any

import tomli_w

from hrc_asp.problem import (
    AdjacentRule,
    AssemblyProblem,
    BeforeRule,
    Correction,
    PositionRule,
    PreferenceRule,
    ProblemError,
    ProblemWarning,
    Task,
)

MAX_FILE_BYTES = 1 << 20  # a problem file is a few kB; anything near this is not one

_TOP_KEYS = {"problem", "tasks", "corrections", "preferences"}
_PROBLEM_KEYS = {"name": True, "description": False, "tool_change_time": True,
                 "first_pickup_is_change": False}
_TASK_KEYS = {"id": True, "name": False, "base_time": True, "tool": True, "after": False}
_CORRECTION_KEYS = {"done": True, "task": True, "delta": True}
_RULE_KEYS: dict[str, dict[str, bool]] = {
    "adjacent": {"kind": True, "first": True, "then": True},
    "before": {"kind": True, "first": True, "then": True},
    "position": {"kind": True, "task": True, "position": True},
}
_RULE_TYPES: dict[str, type] = {"adjacent": AdjacentRule, "before": BeforeRule,
                                "position": PositionRule}


def builtin_problems() -> list[str]:
    """Names of the problems shipped with the package."""
    folder = resources.files("hrc_asp") / "data"
    return sorted(p.name.removesuffix(".toml") for p in folder.iterdir()
                  if p.name.endswith(".toml"))


def load_problem(name_or_path: str | Path | AssemblyProblem) -> AssemblyProblem:
    """Load a problem from a built-in name (``"airplane"``) or a TOML file path.

    An :class:`AssemblyProblem` passes through unchanged, so APIs can take any of the three.
    """
    if isinstance(name_or_path, AssemblyProblem):
        return name_or_path
    if not isinstance(name_or_path, str | Path):
        raise TypeError(f"expected a problem name, path or AssemblyProblem, got {name_or_path!r}")
    path = Path(name_or_path)
    if isinstance(name_or_path, str) and name_or_path in builtin_problems() and not path.exists():
        resource = resources.files("hrc_asp") / "data" / f"{name_or_path}.toml"
        return _warn_if_all_unwanted(
            parse_problem(resource.read_bytes(), source=f"{name_or_path}.toml"))
    if not path.exists():
        raise ProblemError(f"{path}: no such file, and not a built-in problem "
                           f"(built-ins: {', '.join(builtin_problems())})")
    if not path.is_file():
        raise ProblemError(f"{path}: not a regular file")
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise ProblemError(f"{path}: file is {size} bytes; problem files are limited to "
                               f"{MAX_FILE_BYTES} bytes")
        data = path.read_bytes()
    except OSError as exc:
        raise ProblemError(f"{path}: cannot read: {exc.strerror or exc}") from None
    return _warn_if_all_unwanted(parse_problem(data, source=str(path)))


def _warn_if_all_unwanted(problem: AssemblyProblem) -> AssemblyProblem:
    """Warn (SPEC §2: allowed, but warned about) when the preferences leave no wanted sequence."""
    from hrc_asp.solver import has_wanted_sequence

    if problem.preferences and not has_wanted_sequence(problem):
        warnings.warn(f"{problem.source}: preferences: every feasible sequence is unwanted, so "
                      "every finished episode is rewarded -1", ProblemWarning, stacklevel=3)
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
    if not text.strip():
        raise ProblemError(f"{source}: file is empty")
    try:
        document = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ProblemError(f"{source}: not valid TOML: {exc}") from None
    except RecursionError:
        raise ProblemError(f"{source}: not valid TOML: nested too deeply") from None
    return problem_from_dict(document, source=source)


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
        raise ProblemError(f"{source}: {where}: unknown key {unknown[0]!r} "
                           f"(allowed: {', '.join(spec)})")
    missing = [k for k, required in spec.items() if required and k not in table]
    if missing:
        raise ProblemError(f"{source}: {where}: missing required key {missing[0]!r}")


def problem_from_dict(document: dict[str, Any], source: str = "<dict>") -> AssemblyProblem:
    """Build and validate a problem from the parsed TOML document (a nested dict)."""
    document = _table(document, source, "document")
    unknown = sorted(set(document) - _TOP_KEYS)
    if unknown:
        raise ProblemError(f"{source}: unknown top-level key {unknown[0]!r} "
                           f"(allowed: {', '.join(sorted(_TOP_KEYS))})")
    if "problem" not in document:
        raise ProblemError(f"{source}: missing the [problem] table")
    header = _table(document["problem"], source, "problem")
    _check_keys(header, _PROBLEM_KEYS, source, "problem")
    if "tasks" not in document:
        raise ProblemError(f"{source}: tasks: there must be at least one [[tasks]] table")

    tasks = []
    for n, raw in enumerate(_array_of_tables(document, "tasks", source)):
        _check_keys(raw, _TASK_KEYS, source, f"tasks[{n}]")
        after = raw.get("after", [])
        tasks.append(Task(
            id=raw["id"],
            name=raw.get("name", f"task {raw['id']}"),
            base_time=raw["base_time"],
            tool=raw["tool"],
            after=tuple(after) if isinstance(after, list) else after,
        ))
    corrections = []
    for n, raw in enumerate(_array_of_tables(document, "corrections", source)):
        _check_keys(raw, _CORRECTION_KEYS, source, f"corrections[{n}]")
        corrections.append(Correction(done=raw["done"], task=raw["task"], delta=raw["delta"]))
    preferences: list[PreferenceRule] = []
    for n, raw in enumerate(_array_of_tables(document, "preferences", source)):
        kind = raw.get("kind")
        if kind not in _RULE_KEYS:
            raise ProblemError(f"{source}: preferences[{n}].kind: must be one of "
                               f"{', '.join(map(repr, _RULE_KEYS))}, got {kind!r}"[:300])
        _check_keys(raw, _RULE_KEYS[kind], source, f"preferences[{n}] ({kind})")
        fields = {k: v for k, v in raw.items() if k != "kind"}
        preferences.append(_RULE_TYPES[kind](**fields))

    return AssemblyProblem(
        name=header["name"],
        description=header.get("description", ""),
        tool_change_time=header["tool_change_time"],
        first_pickup_is_change=header.get("first_pickup_is_change", False),
        tasks=tuple(tasks),
        corrections=tuple(corrections),
        preferences=tuple(preferences),
        source=source,
    )


def problem_to_dict(problem: AssemblyProblem) -> dict[str, Any]:
    """The TOML document (as a dict) that :func:`problem_from_dict` reads back to ``problem``."""
    header: dict[str, Any] = {"name": problem.name}
    if problem.description:
        header["description"] = problem.description
    header["tool_change_time"] = float(problem.tool_change_time)
    if problem.first_pickup_is_change:
        header["first_pickup_is_change"] = True
    document: dict[str, Any] = {
        "problem": header,
        "tasks": [{"id": t.id, "name": t.name, "base_time": float(t.base_time), "tool": t.tool,
                   "after": list(t.after)} for t in problem.tasks],
    }
    if problem.corrections:
        document["corrections"] = [{"done": c.done, "task": c.task, "delta": float(c.delta)}
                                   for c in problem.corrections]
    if problem.preferences:
        document["preferences"] = [
            {"kind": r.kind, "task": r.task, "position": r.position} if isinstance(r, PositionRule)
            else {"kind": r.kind, "first": r.first, "then": r.then}
            for r in problem.preferences
        ]
    return document


def problem_to_toml(problem: AssemblyProblem) -> str:
    """Serialize a problem as TOML text in the schema of SPEC §2."""
    return tomli_w.dumps(problem_to_dict(problem))


def validate_file(path: str | Path) -> tuple[AssemblyProblem, list[str]]:
    """Load a problem file for ``hrc-asp validate``: the problem and the warnings it raised."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        problem = load_problem(path)
    return problem, [str(w.message) for w in caught]
