"""A human whose parameters are drawn anew for each assembly: a population of one model.

``randomized`` wraps an inner model (option ``inner``, a registered model; ``fatigued`` by
default) and takes that model's options. Each option is either a fixed value or a
distribution, drawn at every :meth:`~HumanModel.reset` from the generator given to it, so the
same seed gives the same humans:

- ``"uniform(LOW, HIGH)"``: uniform on ``[LOW, HIGH]`` (``LOW + (HIGH - LOW) * u``);
- ``"choice(A, B, ...)"``: one of the values, each with the same probability;
- from Python, also ``{"low": LOW, "high": HIGH}`` and a list or tuple of choices.

In a problem file::

    [human]
    model = "randomized"
    inner = "fatigued"
    fatigue_rate = "uniform(0.01, 0.04)"
    recovery_rate = "choice(0.025, 0.05, 0.1)"

or on the command line ``--human-model randomized --human-option
"fatigue_rate=uniform(0.01,0.04)"``. The options are drawn in the order of their names, then
the inner model is built with the drawn values and everything (durations, fatigue, judging,
choice) is delegated to it. Every bound and choice is checked at construction by building the
inner model with it, so a draw never gives a value the inner model refuses.

This module registers ``randomized`` when it is imported (:mod:`hrc_asp.humans` imports it);
it looks up its inner model in :mod:`hrc_asp.humans.registry`, which therefore cannot import
it.
"""

from __future__ import annotations

import math
import re
from typing import Any, ClassVar

import numpy as np

from hrc_asp.checks import is_number
from hrc_asp.errors import ConfigurationError
from hrc_asp.humans.base import Decision, FinishedAssembly, HumanModel
from hrc_asp.humans.registry import _register_builtin, get_human_model
from hrc_asp.problem.model import AssemblyProblem

_DISTRIBUTION = re.compile(r"^\s*(uniform|choice)\s*\((.*)\)\s*$", re.IGNORECASE | re.DOTALL)


class Distribution:
    """One option's distribution: uniform on ``[low, high]``, or a choice among values."""

    def __init__(self, kind: str, values: tuple[float, ...]) -> None:
        self.kind = kind
        self.values = values

    def draw(self, rng: np.random.Generator) -> float:
        """One value, from one draw of ``rng``."""
        if self.kind == "uniform":
            low, high = self.values
            return low + (high - low) * float(rng.random())
        return self.values[int(rng.integers(len(self.values)))]

    def __repr__(self) -> str:
        return f"{self.kind}({', '.join(f'{v:g}' for v in self.values)})"


def parse_distribution(key: str, value: Any) -> Distribution | None:
    """The distribution an option's value gives (``None``: a fixed value)."""
    if isinstance(value, str):
        found = _DISTRIBUTION.match(value)
        if found is None:
            return None
        kind = found.group(1).lower()
        items = [item.strip() for item in found.group(2).split(",")]
        try:
            numbers = tuple(float(item) for item in items)
        except ValueError:
            raise ConfigurationError(f"human model 'randomized': option {key!r}: {value!r} "
                                     "takes numbers") from None
        return _checked(key, kind, numbers)
    if isinstance(value, dict):
        if set(value) != {"low", "high"}:
            raise ConfigurationError(f"human model 'randomized': option {key!r}: a uniform "
                                     f"distribution is {{'low': ..., 'high': ...}}, got {value!r}")
        return _checked(key, "uniform", (_distribution_value(key, value["low"]),
                                           _distribution_value(key, value["high"])))
    if isinstance(value, list | tuple):
        return _checked(key, "choice", tuple(_distribution_value(key, v) for v in value))
    return None


def _distribution_value(key: str, value: Any) -> float:
    """One value of a distribution, as a float."""
    if not is_number(value):
        raise ConfigurationError(f"human model 'randomized': option {key!r}: a distribution "
                                 f"takes numbers, got {value!r}")
    return float(value)


def _checked(key: str, kind: str, values: tuple[float, ...]) -> Distribution:
    where = f"human model 'randomized': option {key!r}"
    if not all(math.isfinite(v) for v in values):
        raise ConfigurationError(f"{where}: the values must be finite, got {values}")
    if kind == "uniform":
        if len(values) != 2 or values[0] > values[1]:
            raise ConfigurationError(f"{where}: uniform takes LOW, HIGH with LOW <= HIGH, "
                                     f"got {values}")
    elif not values:
        raise ConfigurationError(f"{where}: choice takes at least one value")
    return Distribution(kind, values)


class RandomizedHuman(HumanModel):
    """An inner human model whose options are drawn from distributions at every reset.

    See :mod:`hrc_asp.humans.randomized`. Options: ``inner`` (the model's name) and the inner
    model's options, each a fixed value or a distribution. :attr:`drawn` holds the values of
    the current assembly.
    """

    name: ClassVar[str] = "randomized"
    defaults: ClassVar[dict[str, Any]] = {"inner": "fatigued"}

    def __init__(self, problem: AssemblyProblem, **options: Any) -> None:
        table = problem.human_options
        from_file = table.get("model") == self.name and "inner" not in options
        inner = options.get("inner", table.get("inner") if from_file else None)
        inner = self.defaults["inner"] if inner is None else inner
        if not isinstance(inner, str | type):
            raise ConfigurationError(f"human model 'randomized': 'inner' must be the name of a "
                                     f"human model, got {inner!r}")
        if isinstance(inner, str):  # a file may name registered models only
            named_in = f"{problem.source}: [human] inner" if from_file else None
            self.inner_model = get_human_model(inner, named_in=named_in)
        else:
            self.inner_model = get_human_model(inner)
        if issubclass(self.inner_model, RandomizedHuman):
            raise ConfigurationError("human model 'randomized': the inner model cannot be "
                                     "randomized itself")
        # This instance accepts the inner model's options too.
        self.defaults = {"inner": inner, **self.inner_model.defaults}
        super().__init__(problem, **options)
        fixed: dict[str, Any] = {}
        self.distributions: dict[str, Distribution] = {}
        for key in sorted(self.inner_model.defaults):
            distribution = parse_distribution(key, self.options[key])
            if distribution is None:
                fixed[key] = self.options[key]
            else:
                self.distributions[key] = distribution
        self._fixed = fixed
        first = {key: d.values[0] for key, d in self.distributions.items()}
        for key, distribution in self.distributions.items():  # every bound and choice
            for value in distribution.values:
                self._build({**first, key: value})
        self.drawn: dict[str, float] = first
        self.inner = self._build(first)

    def _build(self, drawn: dict[str, float]) -> HumanModel:
        return self.inner_model(self.problem, **self._fixed, **drawn)

    def reset(self, rng: np.random.Generator) -> None:
        super().reset(rng)
        self.drawn = {key: d.draw(rng) for key, d in self.distributions.items()}
        self.inner = self._build(self.drawn)
        self.inner.reset(rng)

    @property
    def fatigue(self) -> float:
        return self.inner.fatigue

    def duration(self, action: int, nominal: float) -> float:
        return self.inner.duration(action, nominal)

    def work(self, action: int, dt: float) -> None:
        self.inner.work(action, dt)

    def rest(self, dt: float) -> None:
        self.inner.rest(dt)

    @property
    def fatigue_limit(self) -> float | None:
        return self.inner.fatigue_limit

    def fatigue_after_task(self, action: int, nominal: float, fatigue: float) -> float:
        return self.inner.fatigue_after_task(action, nominal, fatigue)

    def fatigue_after_idle(self, fatigue: float, dt: float) -> float:
        return self.inner.fatigue_after_idle(fatigue, dt)

    def judge(self, assembly: FinishedAssembly) -> bool:
        return self.inner.judge(assembly)

    def choose(self, decision: Decision) -> int:
        return self.inner.choose(decision)

    def choice_probabilities(self, decision: Decision) -> np.ndarray | None:
        """The inner model's, with this assembly's drawn options."""
        return self.inner.choice_probabilities(decision)


_register_builtin(RandomizedHuman)
