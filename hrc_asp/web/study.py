"""A study of the web app: what the experimenter configures in one TOML file.

A study names its problems and robots; each pair is a *condition* (or the file lists them
explicitly as ``[[conditions]]``). Every participant plays ``episodes`` episodes of each
condition, all of one condition in a row. With ``order = "counterbalanced"`` the order of the
conditions is row ``p`` of a balanced Latin square (Williams' design: each condition comes
first equally often, and each follows each other equally often) for participant number ``p``
(0, 1, 2, ... in the order participants start): ``k`` conditions give ``k`` rows when ``k`` is
even, ``2 k`` rows when it is odd (the square and its mirror), used in turn. With ``order =
"fixed"`` everyone plays them as listed. The seed of a participant's ``j``-th episode of a
condition is child ``j`` of ``SeedSequence(seed, spawn_key=(p,))``, the same for every
condition (common random numbers: the conditions differ only by what the study varies).

Example (``hrc_asp/data/studies/example.toml`` is a commented one)::

    name = "airplane-robots"
    problems = ["airplane"]
    robots = ["greedy", "model-based"]
    order = "counterbalanced"
    episodes = 2
    seed = 0
    human_model = "fatigued"     # the body model (default: the problem's own; a registered
                                 # model or fitted:PATH, relative to this file)
    instructions = "..."
    consent = "..."
    [human_options]              # the body model's parameters
    [rules]                      # the team's rules (TeamRules fields)
    [show]                       # fatigue, robot_plan, gantt, optimum (booleans)
"""

from __future__ import annotations

import hashlib
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hrc_asp.errors import ConfigurationError, HrcAspError
from hrc_asp.humans import make_human
from hrc_asp.humans.fitted import SPEC_PREFIX, is_fitted_spec
from hrc_asp.humans.registry import get_human_model
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.problem.io import load_problem
from hrc_asp.seeding import MAX_SEED

#: The robots a study may name besides a saved team-policy folder.
ROBOTS = ("greedy", "random", "model-based")
#: What a page may show, and the default of each.
SHOW = {"fatigue": True, "robot_plan": True, "gantt": True, "optimum": True}
ORDERS = ("counterbalanced", "fixed")
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")
_KEYS = {"name", "problem", "problems", "robot", "robots", "conditions", "order", "episodes",
         "seed", "human_model", "human_options", "rules", "instructions", "consent", "show"}

DEFAULT_INSTRUCTIONS = (
    "You play the human beside a robot assembling a product together. At each step choose "
    "the task you start next (the robot has already chosen its own move, shown above your "
    "choices), or wait while a task is in progress. Try to finish the assembly quickly without "
    "breaking the preference rules or passing your fatigue limit.")
DEFAULT_CONSENT = (
    "Your choices and their times are recorded under an anonymous id, for research only. "
    "You may stop at any time.")


@dataclass(frozen=True)
class Condition:
    """One condition of a study: a problem played beside a robot."""

    name: str
    problem: str
    robot: str


@dataclass(frozen=True)
class Study:
    """A study (see the module docstring); :func:`load_study` reads one from TOML."""

    name: str
    conditions: tuple[Condition, ...]
    order: str = "counterbalanced"
    episodes: int = 1
    seed: int = 0
    human_model: str | None = None
    human_options: dict[str, Any] = field(default_factory=dict)
    rules: TeamRules = field(default_factory=TeamRules)
    instructions: str = DEFAULT_INSTRUCTIONS
    consent: str = DEFAULT_CONSENT
    show: dict[str, bool] = field(default_factory=lambda: dict(SHOW))
    sha256: str | None = None  #: of the TOML text (None for a study built in code)

    def condition_order(self, number: int) -> list[Condition]:
        """The conditions in the order participant ``number`` plays them."""
        if self.order == "fixed":
            return list(self.conditions)
        rows = latin_square(len(self.conditions))
        return [self.conditions[c] for c in rows[number % len(rows)]]

    def episode_seeds(self, number: int) -> tuple[int, ...]:
        """The seeds of participant ``number``'s episodes of a condition, in order."""
        children = np.random.SeedSequence(self.seed, spawn_key=(number,)).spawn(self.episodes)
        return tuple(int(c.generate_state(1, np.uint32)[0]) for c in children)

    def plan(self, number: int) -> list[dict[str, Any]]:
        """Participant ``number``'s episodes as the recording's header lists them."""
        seeds = self.episode_seeds(number)
        return [{"episode": len(seeds) * k + j, "condition": c.name, "problem": c.problem,
                 "robot": c.robot, "seed": seed}
                for k, c in enumerate(self.condition_order(number))
                for j, seed in enumerate(seeds)]


def latin_square(n: int) -> list[list[int]]:
    """The rows of a balanced Latin square of ``n`` conditions (Williams' design): ``n`` rows
    for even ``n``, ``2 n`` (each row and its mirror) for odd ``n``."""
    first, low, high = [0], 1, n - 1
    while len(first) < n:
        first.append(low)
        low += 1
        if len(first) < n:
            first.append(high)
            high -= 1
    rows = [[(c + r) % n for c in first] for r in range(n)]
    return rows if n % 2 == 0 else rows + [row[::-1] for row in rows]


def default_study() -> Study:
    """The study ``hrc-asp serve`` runs without ``--study``: one airplane episode beside the
    greedy robot, the problem's own human model."""
    return Study(name="default", conditions=(Condition("airplane-greedy", "airplane",
                                                       "greedy"),))


def load_study(path: Path | str) -> Study:
    """Read and check a study TOML file; a :class:`ConfigurationError` names the file and
    the key of anything wrong."""
    path = Path(path)
    try:
        raw = path.read_bytes()
        data = tomllib.loads(raw.decode("utf-8"))
    except OSError as exc:
        raise ConfigurationError(f"{path}: cannot read the study: {exc.strerror}") from None
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ConfigurationError(f"{path}: not a TOML file: {exc}") from None
    return _StudyReader(path, data).study(hashlib.sha256(raw).hexdigest())


class _StudyReader:
    """Reads one study table, every message prefixed with the file and the key."""

    def __init__(self, path: Path, data: dict[str, Any]) -> None:
        self.path, self.data = path, data

    def fail(self, key: str, message: str) -> ConfigurationError:
        return ConfigurationError(f"{self.path}: {key}: {message}")

    def get(self, key: str, kind: type | tuple[type, ...], default: Any) -> Any:
        value = self.data.get(key, default)
        if value is not default and (not isinstance(value, kind) or (isinstance(value, bool)
                                     and kind is not bool)):
            names = kind.__name__ if isinstance(kind, type) else " or ".join(
                k.__name__ for k in kind)
            raise self.fail(key, f"must be a {names}, got {value!r}")
        return value

    def names(self, one: str, many: str) -> list[str] | None:
        """A key given as one string or a list of strings (``problem``/``problems``)."""
        if one in self.data and many in self.data:
            raise self.fail(many, f"give {one} or {many}, not both")
        if one in self.data:
            return [self.get(one, str, None)]
        values = self.get(many, list, None)
        if values is None:
            return None
        if not values or not all(isinstance(v, str) for v in values):
            raise self.fail(many, f"must be a non-empty list of strings, got {values!r}")
        return values

    def study(self, sha256: str) -> Study:
        unknown = sorted(set(self.data) - _KEYS)
        if unknown:
            raise self.fail(unknown[0], f"unknown key (keys: {', '.join(sorted(_KEYS))})")
        name = self.get("name", str, None)
        if name is None:
            raise self.fail("name", "missing (the study's name)")
        if not _NAME.fullmatch(name):
            raise self.fail("name", f"must be 1-64 letters, digits, '_', '-' or '.', got "
                                    f"{name!r}")
        order = self.get("order", str, "counterbalanced")
        if order not in ORDERS:
            raise self.fail("order", f"must be one of {', '.join(ORDERS)}, got {order!r}")
        episodes = self.get("episodes", int, 1)
        if not 1 <= episodes <= 1000:
            raise self.fail("episodes", f"must be from 1 to 1000, got {episodes}")
        seed = self.get("seed", int, 0)
        if not 0 <= seed <= MAX_SEED:
            raise self.fail("seed", f"must be from 0 to {MAX_SEED}, got {seed}")
        human_model = self.human_model()
        human_options = self.get("human_options", dict, {})
        try:
            rules = TeamRules(**self.get("rules", dict, {}))
        except (TypeError, HrcAspError) as exc:
            raise self.fail("rules", str(exc)) from None
        show = dict(SHOW)
        for key, value in self.get("show", dict, {}).items():
            if key not in SHOW or not isinstance(value, bool):
                raise self.fail(f"show.{key}", f"must be one of {', '.join(SHOW)} = true or "
                                               f"false, got {value!r}")
            show[key] = value
        conditions = self.conditions()
        for problem in {c.problem for c in conditions}:  # the body model builds for each
            for key, options in (("human_model", {}), ("human_options", human_options)):
                try:
                    make_human(human_model, load_problem(problem), **options)
                except HrcAspError as exc:
                    raise self.fail(key, str(exc)) from None
        return Study(name=name, conditions=tuple(conditions), order=order, episodes=episodes,
                     seed=seed, human_model=human_model, human_options=human_options,
                     rules=rules, instructions=self.text("instructions", DEFAULT_INSTRUCTIONS),
                     consent=self.text("consent", DEFAULT_CONSENT), show=show, sha256=sha256)

    def human_model(self) -> str | None:
        """The body model: a registered name, or ``fitted:PATH`` (relative to the study file),
        resolved; never ``module:Class``, which would import and run a module a data file
        names."""
        spec = self.get("human_model", str, None)
        if spec is None:
            return None
        if is_fitted_spec(spec):
            path = Path(spec.removeprefix(SPEC_PREFIX).strip())
            if not path.is_absolute():
                path = self.path.parent / path
            return f"{SPEC_PREFIX}{path.resolve()}"
        if ":" in spec:
            raise self.fail("human_model", f"{spec!r} names a module to import and run; a study "
                                           "file may name only a registered human model or "
                                           f"{SPEC_PREFIX}PATH")
        get_human_model(spec, named_in=f"{self.path}: human_model")  # an unknown name
        return spec

    def text(self, key: str, default: str) -> str:
        value = self.get(key, str, default).strip()
        if not value:
            raise self.fail(key, "must not be empty")
        return value

    def conditions(self) -> list[Condition]:
        """The listed ``[[conditions]]``, or every problem beside every robot."""
        listed = self.get("conditions", list, None)
        problems = self.names("problem", "problems")
        robots = self.names("robot", "robots")
        if listed is not None:
            if problems is not None or robots is not None:
                raise self.fail("conditions", "give conditions, or problems and robots, "
                                              "not both")
            if not listed:
                raise self.fail("conditions", "must list at least one condition")
            found = [self.condition(n, entry) for n, entry in enumerate(listed)]
        else:
            if problems is None:
                raise self.fail("problems", "missing (or list [[conditions]])")
            robots = robots or ["greedy"]
            problems = [self.check_problem(p, f"problems[{n}]") for n, p in enumerate(problems)]
            found = [Condition(f"{_short(p)}-{_short(r)}", p, self.robot(r, f"robots[{n}]"))
                     for p in problems for n, r in enumerate(robots)]
        names = [c.name for c in found]
        for n, name in enumerate(names):
            if names.index(name) != n:
                raise self.fail(f"conditions[{n}].name", f"{name!r} is given twice")
        return found

    def condition(self, n: int, entry: object) -> Condition:
        where = f"conditions[{n}]"
        if not isinstance(entry, dict):
            raise self.fail(where, f"must be a table, got {entry!r}")
        unknown = sorted(set(entry) - {"name", "problem", "robot"})
        if unknown:
            raise self.fail(f"{where}.{unknown[0]}", "unknown key (keys: name, problem, robot)")
        values = {}
        for key in ("problem", "robot", "name"):
            value = entry.get(key)
            if value is None and key == "name":
                value = f"{_short(values['problem'])}-{_short(entry['robot'])}"
            if not isinstance(value, str):
                raise self.fail(f"{where}.{key}", f"must be a string, got {value!r}")
            values[key] = value
        if not _NAME.fullmatch(values["name"]):
            raise self.fail(f"{where}.name", f"must be 1-64 letters, digits, '_', '-' or '.', "
                                             f"got {values['name']!r}")
        return Condition(values["name"], self.check_problem(values["problem"],
                                                            f"{where}.problem"),
                         self.robot(values["robot"], f"{where}.robot"))

    def check_problem(self, problem: str, key: str) -> str:
        """A problem as ``load_problem`` takes it: a name, or a ``.toml`` file (relative to
        the study file), resolved; checked by loading it."""
        if problem.endswith(".toml") and not Path(problem).is_absolute():
            problem = str((self.path.parent / problem).resolve())
        try:
            load_problem(problem)
        except (HrcAspError, OSError) as exc:
            raise self.fail(key, str(exc)) from None
        return problem

    def robot(self, robot: str, key: str) -> str:
        """A robot spec: a built-in robot, or a saved team-policy folder (relative to the
        study file), resolved."""
        if robot in ROBOTS:
            return robot
        folder = Path(robot) if Path(robot).is_absolute() else self.path.parent / robot
        if not folder.is_dir():
            raise self.fail(key, f"must be one of {', '.join(ROBOTS)} or a saved team-policy "
                                 f"folder, got {robot!r} (no folder {folder})")
        return str(folder.resolve())


def _short(spec: str) -> str:
    """A short name of a problem or robot spec for a condition's name."""
    return re.sub(r"[^A-Za-z0-9_.-]", "_", Path(spec).name.removesuffix(".toml"))[:30] or "x"


__all__ = ["ORDERS", "ROBOTS", "SHOW", "Condition", "Study", "default_study", "latin_square",
           "load_study"]
