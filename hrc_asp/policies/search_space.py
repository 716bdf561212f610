"""The hyperparameter search space of a learner: the ``[search]`` table of its TOML file.

A learner's defaults live on its class; its shipped file ``hyperparameters/<name>.toml`` holds
what ``hrc-asp tune`` searches: one entry per hyperparameter, each either a range or a list of
choices::

    [search]
    learning_rate = { low = 1e-4, high = 1e-2, log = true }   # a float range, log-uniform
    batch_size = { low = 32, high = 256, step = 32 }           # an integer range, on a grid
    net_arch = { choices = [[64, 64], [128, 128]] }            # any values of the key's type

A key must be a hyperparameter of that learner, and its bounds or choices of the type of the
learner's default (an integer range for an integer, a float range for a float, choices for
anything). Training ignores the table; ``hrc-asp tune`` searches it
(:mod:`hrc_asp.experiments.tuning`).
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path
from typing import Any

from hrc_asp.checks import is_flag, is_number
from hrc_asp.errors import ConfigurationError
from hrc_asp.policies.base import check_hyperparameter_type
from hrc_asp.policies.registry import get_learner, learner_entry, learner_names

_RANGE_FIELDS = frozenset({"low", "high", "log", "step"})


@dataclass(frozen=True)
class Dimension:
    """One searched hyperparameter: a range (``low``..``high``) or a list of ``choices``."""

    name: str
    kind: str  # "float", "int" or "choices"
    low: float | int | None = None
    high: float | int | None = None
    log: bool = False
    step: float | int | None = None
    choices: tuple[Any, ...] = ()


def search_file(name: str) -> Traversable:
    """The shipped hyperparameter file of learner ``name`` (it may not exist)."""
    learner_entry(name)  # an unknown name raises
    return resources.files("hrc_asp.policies") / "hyperparameters" / f"{name}.toml"


def has_search_space(name: str) -> bool:
    """Whether learner ``name``'s shipped file has a ``[search]`` table (read, not checked:
    that needs the learner's defaults, see :func:`search_space`)."""
    path = search_file(name)
    return path.is_file() and "search" in tomllib.loads(path.read_text(encoding="utf-8"))


def tunable_names() -> tuple[str, ...]:
    """The registered learners with a ``[search]`` table, in registry order."""
    return tuple(name for name in learner_names() if has_search_space(name))


def search_space(name: str, file: str | Path | None = None) -> tuple[Dimension, ...]:
    """What ``hrc-asp tune`` searches for learner ``name``: the ``[search]`` table of ``file``
    (default: its shipped ``hyperparameters/<name>.toml``), checked against the learner's
    defaults; empty when there is none. A malformed one raises
    :class:`~hrc_asp.errors.ConfigurationError`, naming the file and the key."""
    if file is None:
        path: Any = search_file(name)
        where = f"hyperparameters/{name}.toml"
        if not path.is_file():
            return ()
    else:
        path, where = Path(file), str(file)
    try:
        document = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ConfigurationError(f"{where}: not valid TOML ({exc})") from None
    table = document.get("search")
    if table is None:
        return ()
    return parse_search_space(where, name, table, get_learner(name).merged_hyperparameters())


def parse_search_space(where: str, learner: str, table: object,
                       defaults: Mapping[str, Any]) -> tuple[Dimension, ...]:
    """The dimensions of a ``[search]`` table, checked against the learner's ``defaults``.

    :param where: the file, for messages (every error names it and the key)
    :param learner: the learner's name, for messages
    :raises ConfigurationError: an unknown key, a malformed entry, or values not of the type
        of the key's default
    """
    if not isinstance(table, dict):
        raise ConfigurationError(f"{where}: [search] must be a table, got {type(table).__name__}")
    dimensions = []
    for key, spec in table.items():
        def fail(why: str, key: str = key) -> ConfigurationError:
            return ConfigurationError(f"{where}: [search] {key}: {why}")

        if key not in defaults:
            raise fail(f"not a {learner} hyperparameter (known: {', '.join(defaults)})")
        if not isinstance(spec, dict):
            raise fail("must be a table such as { low = 1e-4, high = 1e-2, log = true } or "
                       "{ choices = [...] }")
        default = defaults[key]
        if "choices" in spec:
            dimensions.append(_choice_dimension(key, spec, learner, default, fail))
        else:
            dimensions.append(_range_dimension(key, spec, default, fail))
    return tuple(dimensions)


def _choice_dimension(key: str, spec: dict[str, Any], learner: str, default: object,
                      fail: Any) -> Dimension:
    extra = sorted(set(spec) - {"choices"})
    if extra:
        raise fail(f"a list of choices takes no {extra[0]!r}")
    choices = spec["choices"]
    if not isinstance(choices, list) or not choices:
        raise fail("choices must be a non-empty list")
    for value in choices:
        try:
            check_hyperparameter_type(learner, key, value, default)
        except ConfigurationError as exc:
            raise fail(f"choice {value!r}: {exc}") from None
    if len({repr(value) for value in choices}) != len(choices):
        raise fail("choices repeat")
    return Dimension(key, "choices", choices=tuple(choices))


def _range_dimension(key: str, spec: dict[str, Any], default: object, fail: Any) -> Dimension:
    extra = sorted(set(spec) - _RANGE_FIELDS)
    if extra:
        raise fail(f"unknown field {extra[0]!r} (a range has low, high, log, step; a list "
                   "has choices)")
    if "low" not in spec or "high" not in spec:
        raise fail("a range needs low and high (or give choices)")
    low, high, log, step = spec["low"], spec["high"], spec.get("log", False), spec.get("step")
    if not is_number(default):
        raise fail(f"its default {default!r} is not a number: give choices instead of a range")
    if not is_flag(log):
        raise fail(f"log must be true or false, got {log!r}")
    integer = isinstance(default, int)  # a float's range is a float range, 0 and 2 too
    for name, value in (("low", low), ("high", high), ("step", step)):
        if value is None:
            continue
        if not is_number(value) or not math.isfinite(value):
            raise fail(f"{name} must be a finite number, got {value!r}")
        if isinstance(default, int) and not isinstance(value, int):
            raise fail(f"{name} must be an integer like the default {default!r}, got {value!r}")
    if not low < high:
        raise fail(f"low must be below high, got {low!r} and {high!r}")
    if log and low <= 0:
        raise fail(f"a log range needs low > 0, got {low!r}")
    if step is not None and step <= 0:
        raise fail(f"step must be positive, got {step!r}")
    if log and step is not None:
        raise fail("a range takes log or step, not both")
    if integer:
        return Dimension(key, "int", int(low), int(high), log, None if step is None else
                         int(step))
    return Dimension(key, "float", float(low), float(high), log,
                     None if step is None else float(step))


__all__ = [
    "Dimension",
    "has_search_space",
    "parse_search_space",
    "search_file",
    "search_space",
    "tunable_names",
]
