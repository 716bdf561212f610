"""Property tests of the problem loader: whatever the file or object, a problem or ProblemError.

Mutated copies of the airplane file (flipped bytes, deleted or repeated lines, random values,
control characters, a byte order mark) go through :func:`hrc_asp.load_problem` and
:func:`hrc_asp.problem.io.validate_file` from disk; random Python objects go into
:class:`hrc_asp.AssemblyProblem`. Either succeeds or raises :class:`hrc_asp.ProblemError` naming
the source, quickly; no other exception and no hang.
"""

from __future__ import annotations

import math
import tempfile
import unicodedata
import warnings
from importlib import resources
from pathlib import Path
from typing import Any

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import hrc_asp
from hrc_asp import (
    AdjacentRule,
    AssemblyProblem,
    BeforeRule,
    Correction,
    PositionRule,
    RobotSpec,
    Task,
)
from hrc_asp.errors import ProblemError, ProblemWarning
from hrc_asp.problem.io import validate_file

AIRPLANE = (resources.files("hrc_asp") / "data" / "airplane.toml").read_bytes()

FUZZ = settings(max_examples=60, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

CONTROL = st.sampled_from(["\x00", "\x07", "\x08", "\t", "\n", "\r", "\x0b", "\x1b", "\x1b[2J",
                           "\x7f", "\x85", "\x9b", "\u2028", "\u202e", "\ufeff"])
VALUES = st.one_of(
    st.sampled_from(["0", "-1", "1.5", "1e400", "nan", "-inf", "true", '""', "[]", "[1, 1]",
                     "[[1]]", "{}", "{a = 1}", "1979-05-27", "0x" + "f" * 4000, "9" * 5000,
                     '"x"', "'a\\u001bb'", '"\\u001b[31m"', '"a\\nb"', '"""a\nb"""', "[", "=",
                     '"', "\\"]),
    st.integers().map(str),
    st.floats().map(lambda x: repr(x) if math.isfinite(x) else "inf"),
    st.text(max_size=8),
    CONTROL.map(lambda c: '"' + c.encode("unicode_escape").decode("ascii")
                .replace("\\x", "\\u00") + '"'),
)


@st.composite
def mutated_airplane(draw: st.DrawFn) -> bytes:
    """The airplane file after one to five random edits."""
    data = AIRPLANE
    for _ in range(draw(st.integers(1, 5))):
        lines = data.split(b"\n")
        op = draw(st.sampled_from(["flip", "delete", "repeat", "value", "control", "bom"]))
        if op == "flip":
            at = draw(st.integers(0, len(data) - 1))
            data = data[:at] + bytes([draw(st.integers(0, 255))]) + data[at + 1:]
        elif op in ("delete", "repeat"):
            n = draw(st.integers(0, len(lines) - 1))
            lines[n:n + 1] = [] if op == "delete" else [lines[n], lines[n]]
            data = b"\n".join(lines)
        elif op == "value":
            assignments = [i for i, line in enumerate(lines) if b" = " in line]
            n = draw(st.sampled_from(assignments)) if assignments else 0
            key = lines[n].split(b" = ")[0] if assignments else b"x"
            lines[n] = key + b" = " + draw(VALUES).encode("utf-8", "surrogatepass")
            data = b"\n".join(lines)
        elif op == "control":
            at = draw(st.integers(0, len(data)))
            data = data[:at] + draw(CONTROL).encode("utf-8") + data[at:]
        else:
            data = b"\xef\xbb\xbf" + data
    return data


def loads_or_problem_error(data: bytes) -> AssemblyProblem | None:
    """Load ``data`` from a file both ways; check the outcome is a problem or a ProblemError."""
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "fuzz.toml"
        path.write_bytes(data)
        outcomes = []
        for load in (hrc_asp.load_problem, lambda p: validate_file(p)[0]):
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", ProblemWarning)
                    outcomes.append(load(path))
            except ProblemError as exc:
                assert str(exc).startswith(f"{path}: "), str(exc)[:300]
                outcomes.append(None)
    assert outcomes[0] == outcomes[1]  # validate reads what load reads
    problem = outcomes[0]
    if problem is not None:
        assert isinstance(problem, AssemblyProblem)
        texts = [problem.name, *(t.name for t in problem.tasks)]
        assert not any(unicodedata.category(c) in ("Cc", "Cs") for c in "".join(texts))
        assert hrc_asp.parse_problem(hrc_asp.problem_to_toml(problem)) == problem
    return problem


@FUZZ
@given(mutated_airplane())
def test_mutated_airplane_file_loads_or_raises_problem_error(data: bytes) -> None:
    loads_or_problem_error(data)


def test_the_mutations_reach_both_outcomes() -> None:
    """The strategy is not all-garbage or all-harmless: both outcomes happen often."""
    outcomes = {"problem": 0, "error": 0}

    @settings(max_examples=60, deadline=None, derandomize=True, database=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
    @given(mutated_airplane())
    def count(data: bytes) -> None:
        outcomes["problem" if loads_or_problem_error(data) is not None else "error"] += 1

    count()
    assert outcomes["problem"] >= 5 and outcomes["error"] >= 5, outcomes


# ----------------------------------------------------------------------------- Python objects

JUNK = st.recursive(
    st.one_of(st.none(), st.booleans(), st.integers(), st.floats(), st.text(max_size=5),
              st.binary(max_size=5),
              st.sampled_from([10**400, -(10**400), object(), type, len, Path("x"), 1j,
                               "\x1b[31m", "a\nb"])),
    lambda inner: st.one_of(st.lists(inner, max_size=3), st.lists(inner, max_size=3).map(tuple),
                            st.dictionaries(st.text(max_size=3), inner, max_size=3),
                            st.sets(st.integers(), max_size=3)),
    max_leaves=6,
)
IDS = st.one_of(st.integers(0, 4), JUNK)
NUMBERS = st.one_of(st.floats(-3, 20), st.integers(-3, 20), JUNK)


def maybe(valid: st.SearchStrategy[Any], junk: st.SearchStrategy[Any] = JUNK,
          ) -> st.SearchStrategy[Any]:
    """Mostly plausible values, sometimes junk: deep checks are reached, not only the first."""
    return st.one_of(valid, valid, valid, junk)


TASKS = st.builds(Task, id=maybe(st.integers(1, 4)), name=maybe(st.text(max_size=4)),
                  base_time=maybe(st.floats(0.5, 20)), tool=maybe(st.integers(1, 3)),
                  after=maybe(st.lists(st.integers(1, 4), max_size=3).map(tuple)),
                  robot_time=maybe(st.none() | st.floats(0.5, 20)),
                  ergonomic_load=maybe(st.floats(0, 1)))
CORRECTIONS = st.builds(Correction, done=maybe(st.integers(1, 4)), task=maybe(st.integers(1, 4)),
                        delta=maybe(st.floats(-2, 2)))
RULES = st.one_of(st.builds(AdjacentRule, maybe(st.integers(1, 4)), maybe(st.integers(1, 4))),
                  st.builds(BeforeRule, maybe(st.integers(1, 4)), maybe(st.integers(1, 4))),
                  st.builds(PositionRule, maybe(st.integers(1, 4)), maybe(st.integers(1, 4))))
ROBOTS = st.builds(RobotSpec, speed_factor=maybe(st.floats(0.1, 3)),
                   tool_change_time=maybe(st.none() | st.floats(0, 3)),
                   cannot_do=maybe(st.lists(st.integers(1, 4), max_size=2).map(tuple)))
HASHABLE = st.one_of(st.none(), st.integers(), st.floats(), st.text(max_size=3), st.just(1j))
HUMANS = st.one_of(st.dictionaries(maybe(st.sampled_from(["model", "rate", ""]), HASHABLE),
                                   maybe(st.floats(0, 1) | st.text(max_size=3)), max_size=3),
                   st.lists(st.tuples(JUNK, JUNK), max_size=2).map(tuple))


def collection(items: st.SearchStrategy[Any]) -> st.SearchStrategy[Any]:
    return maybe(st.lists(items, max_size=4).map(tuple) | st.lists(items, max_size=4))


FIELDS = st.fixed_dictionaries({
    "name": maybe(st.text(max_size=8)),
    "tasks": maybe(st.lists(TASKS, min_size=1, max_size=4).map(tuple)),
    "tool_change_time": maybe(st.floats(0, 3)),
}, optional={
    "corrections": collection(CORRECTIONS),
    "preferences": collection(RULES),
    "description": maybe(st.text(max_size=8)),
    "first_pickup_is_change": maybe(st.booleans()),
    "robot": maybe(ROBOTS),
    "human": maybe(HUMANS),
})


@settings(max_examples=300, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(FIELDS)
def test_random_objects_build_a_problem_or_raise_problem_error(fields: dict[str, Any]) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ProblemWarning)
        try:
            problem = AssemblyProblem(**fields)
        except ProblemError as exc:
            assert str(exc).startswith("<memory>: ")
        else:
            assert hrc_asp.parse_problem(hrc_asp.problem_to_toml(problem)) == problem
