"""A human model with the parameters fitted to recordings of a person (``hrc-asp fit-human``).

The fitted human is the fatigued human (:class:`~hrc_asp.humans.builtin.FatiguedHuman`:
fatigue, recovery, slowdown, fatigue limit and verdict) with three changes:

- a ``speed``: its time for a task started at fatigue ``F`` is
  ``nominal * (1 + slowdown * F) / speed``;
- a Boltzmann task choice (:mod:`hrc_asp.humans.boltzmann`): a valid task ``a`` with
  probability proportional to ``exp(-beta * c(a))``, ``c(a)`` its time plus ``rule_penalty``
  if doing it next breaks a preference rule;
- a soft rule for resting: while the robot is busy and WAIT is valid, the human rests with
  probability ``logistic(rest_sharpness * (F - rest_threshold))`` (a large sharpness is the
  fatigued human's hard threshold), and otherwise draws its task.

:func:`choice_log_probabilities` is that rule on arrays of decisions, shared by the model's
:meth:`FittedHuman.choice_probabilities` and the likelihood that fits it
(:mod:`hrc_asp.experiments.fitting`). A fitted file (TOML: a ``[model]`` table of these
parameters and a ``[fit]`` table of where they come from) is named ``fitted:PATH`` wherever a
human model is taken; :func:`load_fitted` makes it a subclass with the file's parameters as
its defaults.
"""

from __future__ import annotations

import hashlib
import tomllib
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from hrc_asp.checks import check_number
from hrc_asp.errors import ConfigurationError
from hrc_asp.humans.base import Decision, Pruning, one_hot
from hrc_asp.humans.boltzmann import CHOICE_DEFAULTS, rule_breaks, valid_tasks
from hrc_asp.humans.builtin import FatiguedHuman
from hrc_asp.humans.fatigue import fatigue_after_work, slowed_duration
from hrc_asp.problem.io import MAX_FILE_BYTES
from hrc_asp.problem.model import AssemblyProblem

#: How a human-model spec names a fitted file: ``fitted:PATH``.
SPEC_PREFIX = "fitted:"
#: The ``format`` of a fitted file's ``[fit]`` table, and its version.
FIT_FORMAT = "hrc-asp-fitted-human"
FIT_VERSION = 1


def fitted_duration(nominal: Any, fatigue: Any, slowdown: float, speed: float) -> Any:
    """The fitted human's time for a task of eq. 18 time ``nominal`` started at ``fatigue``
    (numbers or arrays)."""
    return slowed_duration(nominal, fatigue, slowdown) / speed


def choice_log_probabilities(durations: np.ndarray, breaks: np.ndarray, valid: np.ndarray,
                             can_rest: np.ndarray, fatigue: np.ndarray, *, beta: float,
                             rule_penalty: float, rest_threshold: float,
                             rest_sharpness: float) -> np.ndarray:
    """The log-probability of each action at each of ``D`` decisions, shape ``(D, n + 1)``
    (WAIT last; ``-inf``: never taken).

    ``durations``, ``breaks`` and ``valid`` are ``(D, n)``: the human's time for each task,
    whether doing it next breaks a preference rule, whether it may start it; ``can_rest`` and
    ``fatigue`` are ``(D,)``: whether the robot is busy and WAIT valid, the fatigue now.
    """
    cost = np.where(valid, durations + rule_penalty * breaks, 0.0)
    logits = np.where(valid, -beta * cost, -np.inf)
    any_task = valid.any(axis=1)
    top = np.where(any_task, logits.max(axis=1), 0.0)
    with np.errstate(divide="ignore"):  # a decision without a task: log 0, not used
        norm = top + np.log(np.exp(logits - top[:, None]).sum(axis=1))
    z = rest_sharpness * (fatigue - rest_threshold)
    log_rest = np.where(can_rest, -np.logaddexp(0.0, -z), -np.inf)  # log logistic(z)
    log_go = np.where(can_rest, -np.logaddexp(0.0, z), 0.0)
    tasks = np.where(any_task[:, None], logits - norm[:, None] + log_go[:, None], -np.inf)
    wait = np.where(any_task, log_rest, 0.0)  # no task to start: WAIT
    return np.concatenate([tasks, wait[:, None]], axis=1)


FITTED_DEFAULTS: dict[str, float] = {**FatiguedHuman.defaults, "speed": 1.0, **CHOICE_DEFAULTS,
                                     "rest_sharpness": 50.0}


class FittedHuman(FatiguedHuman):
    """The fatigued human with a speed, a Boltzmann task choice and a soft rule for resting.

    See :mod:`hrc_asp.humans.fitted`. Options: the fatigued human's (``fatigue_rate``,
    ``recovery_rate``, ``slowdown``, ``fatigue_limit``, ``rest_threshold``), ``speed`` (> 0),
    ``beta`` and ``rule_penalty`` (as :class:`~hrc_asp.humans.boltzmann.BoltzmannHuman`'s) and
    ``rest_sharpness`` (per unit of fatigue).
    """

    name: ClassVar[str] = "fitted"
    defaults: ClassVar[dict[str, Any]] = dict(FITTED_DEFAULTS)
    #: A speed above 1 makes this human quicker than eq. 18; its state is the fatigue and its
    #: verdict the preference rules and the fatigue limit.
    pruning: ClassVar[Pruning] = Pruning(never_quicker=False, dominance=True,
                                         fatigue_verdict=True)

    def __init__(self, problem: AssemblyProblem, **options: Any) -> None:
        super().__init__(problem, **options)
        if self.options["speed"] <= 0:
            raise ConfigurationError(f"human model {self.name!r}: option 'speed' must be "
                                     f"positive, got {self.options['speed']!r}")

    def duration(self, action: int, nominal: float) -> float:
        return fitted_duration(nominal, self._fatigue, self.options["slowdown"],
                               self.options["speed"])

    def fatigue_after_task(self, action: int, nominal: float, fatigue: float) -> float:
        options = self.options
        duration = fitted_duration(nominal, fatigue, options["slowdown"], options["speed"])
        return fatigue_after_work(fatigue, self._loads[action], options["fatigue_rate"],
                                  duration)

    def choice_probabilities(self, decision: Decision) -> np.ndarray:
        tasks = valid_tasks(decision)
        if not tasks:
            return one_hot(decision, decision.wait)
        n = decision.wait
        valid = np.zeros((1, n), dtype=bool)
        valid[0, tasks] = True
        durations = np.zeros((1, n))
        durations[0, tasks] = [decision.durations[a] for a in tasks]
        breaks = np.zeros((1, n), dtype=bool)
        breaks[0, tasks] = rule_breaks(self.problem, decision, tasks)
        can_rest = np.array([decision.robot_busy and bool(decision.action_mask[n])])
        options = self.options
        log_p = choice_log_probabilities(
            durations, breaks, valid, can_rest, np.array([self._fatigue]),
            beta=options["beta"], rule_penalty=options["rule_penalty"],
            rest_threshold=options["rest_threshold"], rest_sharpness=options["rest_sharpness"])
        probabilities = np.exp(log_p[0])
        return probabilities / probabilities.sum()

    def choose(self, decision: Decision) -> int:
        """One uniform draw ``u`` picks the first action whose cumulative probability exceeds
        it (actions in index order, WAIT last)."""
        probabilities = self.choice_probabilities(decision)
        u = self.rng.random()
        index = int(np.searchsorted(np.cumsum(probabilities), u, side="right"))
        if index >= len(probabilities) or probabilities[index] == 0.0:  # u rounds to 1
            index = int(np.flatnonzero(probabilities)[-1])
        return index


# ------------------------------------------------------------------ fitted files
_LOADED: dict[tuple[str, str], type[FittedHuman]] = {}


def is_fitted_spec(spec: object) -> bool:
    """Whether a human-model spec names a fitted file (``fitted:PATH``)."""
    return isinstance(spec, str) and spec.startswith(SPEC_PREFIX)


def fitted_parameters(path: Path, text: str) -> dict[str, float]:
    """The ``[model]`` table of a fitted file's ``text``, checked; a ConfigurationError naming
    the file and the key otherwise."""
    try:
        document = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigurationError(f"{path}: not a TOML file ({exc})") from None
    table = document.get("model")
    if not isinstance(table, dict):
        raise ConfigurationError(f"{path}: no [model] table (a fitted human file, as "
                                 "hrc-asp fit-human writes it, has one)")
    fit = document.get("fit", {})
    if not isinstance(fit, dict):
        raise ConfigurationError(f"{path}: [fit] must be a table")
    if fit.get("format", FIT_FORMAT) != FIT_FORMAT:
        raise ConfigurationError(f"{path}: [fit] format: expected {FIT_FORMAT!r}, got "
                                 f"{fit['format']!r}")
    if fit.get("version", FIT_VERSION) != FIT_VERSION:
        raise ConfigurationError(f"{path}: [fit] version: this version reads version "
                                 f"{FIT_VERSION}, got {fit['version']!r}")
    parameters: dict[str, float] = {}
    for key, value in table.items():
        if key not in FITTED_DEFAULTS:
            raise ConfigurationError(f"{path}: [model] {key}: unknown parameter (known: "
                                     f"{', '.join(FITTED_DEFAULTS)})")
        high = 1.0 if key in ("fatigue_limit", "rest_threshold") else None
        parameters[key] = check_number(value, f"{path}: [model] {key}", 0, high)
    if parameters.get("speed", 1.0) <= 0:
        raise ConfigurationError(f"{path}: [model] speed must be positive, got "
                                 f"{parameters['speed']!r}")
    return parameters


def load_fitted(spec: str) -> type[FittedHuman]:
    """The model ``fitted:PATH`` names: a :class:`FittedHuman` subclass whose defaults are the
    file's ``[model]`` parameters (the same class while the file's text stays the same)."""
    path = Path(spec.removeprefix(SPEC_PREFIX))
    if not str(path).strip() or spec == SPEC_PREFIX:
        raise ConfigurationError(f"human model {spec!r}: expected fitted:PATH, the file that "
                                 "hrc-asp fit-human wrote")
    try:
        if path.stat().st_size > MAX_FILE_BYTES:
            raise ConfigurationError(f"{path}: a fitted human file is at most {MAX_FILE_BYTES} "
                                     "bytes")
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigurationError(f"human model {spec!r}: no such file {str(path)!r}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigurationError(f"human model {spec!r}: cannot read {str(path)!r} "
                                 f"({exc})") from None
    key = (str(path.resolve()), hashlib.sha256(text.encode()).hexdigest())
    model = _LOADED.get(key)
    if model is None:
        parameters = fitted_parameters(path, text)
        model = type("FittedFileHuman", (FittedHuman,), {
            "name": spec, "defaults": {**FITTED_DEFAULTS, **parameters},
            "source": str(path),
            "__doc__": f"The fitted human of {path}.", "__module__": __name__})
        _LOADED[key] = model
    return model
