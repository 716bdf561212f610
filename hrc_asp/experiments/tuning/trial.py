"""One trial of a tuning study: the values Optuna suggests, trained once per seed and scored.

:class:`SeededTPESampler` makes what a trial samples depend only on the study's seed and the
trials complete before it; :func:`evaluate` trains through the paper study's
:class:`~hrc_asp.experiments.paper.trial.Trial` and scores the result.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import optuna
from optuna.samplers import BaseSampler, TPESampler
from optuna.trial import FrozenTrial, TrialState

from hrc_asp.experiments.paper.metrics import TrialLog, trial_metrics
from hrc_asp.experiments.paper.trial import Trial
from hrc_asp.experiments.tuning.config import TuneConfig
from hrc_asp.policies.search_space import Dimension
from hrc_asp.seeding import spawn_seeds


def encoded(dimension: Dimension) -> bool:
    """Whether Optuna sees ``dimension``'s choices as JSON text (they are not all scalars)."""
    return dimension.kind == "choices" and not all(
        isinstance(c, int | float | str) for c in dimension.choices)  # a bool is an int


def suggest(trial: optuna.Trial, dimension: Dimension) -> Any:
    """The trial's value of one dimension (choices that are not plain scalars, such as network
    layer lists, are offered to Optuna as their JSON text and read back)."""
    if dimension.kind == "choices":
        if not encoded(dimension):
            return trial.suggest_categorical(dimension.name, list(dimension.choices))
        texts = [json.dumps(c) for c in dimension.choices]
        return json.loads(trial.suggest_categorical(dimension.name, texts))
    if dimension.kind == "int":
        return trial.suggest_int(dimension.name, int(dimension.low), int(dimension.high),
                                 step=int(dimension.step or 1), log=dimension.log)
    return trial.suggest_float(dimension.name, float(dimension.low), float(dimension.high),
                               step=dimension.step, log=dimension.log)


class SeededTPESampler(BaseSampler):
    """A TPE sampler whose trial ``k`` (the ``k``-th to complete, from 0) is sampled by
    ``TPESampler(seed=s_k)``, ``s_k`` the ``k``-th ``SeedSequence`` child of the study's seed:
    what a trial samples depends only on the seed and the trials complete before it, not on
    how many processes the study took or which of their trials failed."""

    def __init__(self, seed: int) -> None:
        self._seed = seed
        self._inner = TPESampler(seed=seed)

    def before_trial(self, study: optuna.Study, trial: FrozenTrial) -> None:
        done = len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)))
        self._inner = TPESampler(seed=spawn_seeds(self._seed, done + 1)[done])
        self._inner.before_trial(study, trial)

    def infer_relative_search_space(self, study: optuna.Study, trial: FrozenTrial
                                    ) -> dict[str, Any]:
        return self._inner.infer_relative_search_space(study, trial)

    def sample_relative(self, study: optuna.Study, trial: FrozenTrial,
                        search_space: dict[str, Any]) -> dict[str, Any]:
        return self._inner.sample_relative(study, trial, search_space)

    def sample_independent(self, study: optuna.Study, trial: FrozenTrial, param_name: str,
                           param_distribution: Any) -> Any:
        return self._inner.sample_independent(study, trial, param_name, param_distribution)

    def after_trial(self, study: optuna.Study, trial: FrozenTrial, state: TrialState,
                    values: Sequence[float] | None) -> None:
        self._inner.after_trial(study, trial, state, values)


def _log_of(rows: list[dict[str, Any]], algorithm: str, setting: str, seed: int) -> TrialLog:
    def column(name: str, kind: type) -> np.ndarray:
        return np.array([kind(row[name]) for row in rows])

    return TrialLog(algorithm, setting, seed, column("assembly_time", float),
                    column("deterministic_time", float), column("unwanted", bool),
                    column("finished", bool), column("invalid_actions", int))


def evaluate(config: TuneConfig, hyperparameters: dict[str, Any], optimum: float
             ) -> dict[str, Any]:
    """Train with ``hyperparameters`` once per seed of ``config``; the objective and its parts.

    ``value`` is the mean over seeds of the last :data:`WINDOW` finished episodes'
    deterministic time minus ``optimum`` (infinite if a seed finished no episode).
    """
    finals, unwanted, walls = [], [], []
    for seed in config.seeds:
        trial = Trial(config.algorithm, config.setting, seed, config.episodes, config.problem,
                      hyperparameters)
        output = trial.produce()
        metrics = trial_metrics(_log_of(output.rows, config.algorithm, config.setting, seed),
                                optimum)
        finals.append(metrics.final_time)
        unwanted.append(metrics.unwanted)
        walls.append(float(output.before["wall_time_s"]))
    final = float(np.mean(finals)) if not any(math.isnan(f) for f in finals) else math.inf
    return {"value": final - optimum, "final_time": final,
            "unwanted": float(np.mean(unwanted)), "final_times": finals,
            "unwanted_per_seed": unwanted, "wall_time_s": sum(walls)}
