"""Running (or resuming) a tuning study in a folder: its journal ``study.log`` opened or made,
trials until the study has enough, and the results written after each."""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import optuna
from optuna.trial import FrozenTrial, TrialState

from hrc_asp.errors import ConfigurationError, HrcAspError
from hrc_asp.experiments.paper.metrics import reference_optimum, reference_solution
from hrc_asp.experiments.runner import signature_of
from hrc_asp.experiments.tuning.config import FACTS_ATTR, STUDY_FILE, TuneConfig
from hrc_asp.experiments.tuning.journal import open_journal
from hrc_asp.experiments.tuning.report import complete_trials, trial_rows, write_results
from hrc_asp.experiments.tuning.trial import SeededTPESampler, evaluate, suggest
from hrc_asp.policies.registry import get_learner
from hrc_asp.policies.search_space import Dimension, search_space
from hrc_asp.problem.io import load_problem, problem_to_dict


@dataclass(frozen=True)
class TuneResult:
    """What a run of :func:`run_tune` left: the complete trials and the best one."""

    study_name: str
    complete: int  # complete trials in the study now
    ran: int  # trials completed by this run
    best: dict[str, Any] | None  # the best row of trials.csv (None: no trial complete)
    optimum: float
    wall_time_s: float


def _dimension_facts(dimension: Dimension) -> dict[str, Any]:
    facts = asdict(dimension)
    facts["choices"] = list(facts["choices"])
    return facts


def study_facts(config: TuneConfig, space: Sequence[Dimension], base: dict[str, Any]
                ) -> dict[str, Any]:
    """Everything that decides a study's trials (a resumed study must have made them so).

    The number of trials and the timeout are left out: a rerun may ask for more.
    """
    problem = problem_to_dict(load_problem(config.problem).without_team_data())
    facts = {"algorithm": config.algorithm, "version": get_learner(config.algorithm).version,
             "setting": config.setting, "episodes": config.episodes,
             "seeds": list(config.seeds), "sampler_seed": config.seed,
             "problem": signature_of(problem), "params": base,
             "search": [_dimension_facts(d) for d in space]}
    return json.loads(json.dumps(facts, default=str))


def _open_study(config: TuneConfig, out: Path, facts: dict[str, Any]) -> optuna.Study:
    """The study in ``out/study.log`` (created, or resumed if it was made the same way)."""
    out.mkdir(parents=True, exist_ok=True)
    storage = open_journal(out / STUDY_FILE)
    others = sorted(set(optuna.get_all_study_names(storage)) - {config.study_name})
    if others:  # trials.csv and best.toml are one study's: two would overwrite each other
        raise ConfigurationError(f"{out / STUDY_FILE} holds another study ({', '.join(others)});"
                                 " use another --out")
    study = optuna.create_study(storage=storage, study_name=config.study_name,
                                direction="minimize", sampler=SeededTPESampler(config.seed),
                                load_if_exists=True)
    recorded = study.user_attrs.get(FACTS_ATTR)
    if recorded is None:
        if study.trials:
            raise ConfigurationError(f"{out / STUDY_FILE}: study {config.study_name!r} was not "
                                     "made by hrc-asp tune; use another --out")
        study.set_user_attr(FACTS_ATTR, facts)
    elif recorded != facts:
        differ = sorted(k for k in {*facts, *recorded} if facts.get(k) != recorded.get(k))
        raise ConfigurationError(
            f"{out / STUDY_FILE}: study {config.study_name!r} was made with other "
            f"{', '.join(differ)}; give the same options (and search space) to resume it, or "
            "another --out")
    for trial in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,
                                                          TrialState.WAITING)):
        # One process runs a study at a time, so a trial still running is an interrupted one.
        storage.set_trial_state_values(trial._trial_id, TrialState.FAIL)
    return study


def tunable_space(algorithm: str) -> tuple[Dimension, ...]:
    """The learner's search space; a learner without one raises
    :class:`~hrc_asp.errors.ConfigurationError`."""
    space = search_space(algorithm)
    if not space:
        raise ConfigurationError(f"{algorithm} has no search space (no [search] table in its "
                                 "hyperparameter file): nothing to tune")
    return space


def run_tune(config: TuneConfig, out: Path,
             on_trial: Callable[[dict[str, Any]], None] | None = None) -> TuneResult:
    """Run (or resume) the study of ``config`` in ``out`` until it has ``config.trials``
    complete trials or ``config.timeout`` has passed.

    ``on_trial(row)`` is called after each trial this run completes (``row`` as in
    ``trials.csv``).
    """
    start = time.perf_counter()
    space = tunable_space(config.algorithm)
    base = get_learner(config.algorithm).merged_hyperparameters()
    optimum = reference_optimum(reference_solution(config.problem))
    study = _open_study(config, out, study_facts(config, space, base))
    before = len(complete_trials(study))

    def objective(trial: optuna.Trial) -> float:
        values = {dimension.name: suggest(trial, dimension) for dimension in space}
        try:
            result = evaluate(config, {**base, **values}, optimum)
        except HrcAspError:
            raise  # a value the learner refuses: the [search] table needs changing
        except Exception as exc:  # e.g. a loss that diverged to NaN
            # Scored as the worst trial, not failed: a failed trial is drawn again (the
            # sampler's stream depends on the complete trials), so it would fail forever.
            trial.set_user_attr("error", f"{type(exc).__name__}: {exc}"[:500])
            return math.inf
        for key in ("final_time", "unwanted", "final_times", "unwanted_per_seed",
                    "wall_time_s"):
            trial.set_user_attr(key, result[key])
        return result["value"]

    def done(study: optuna.Study, trial: FrozenTrial) -> None:
        if trial.state != TrialState.COMPLETE:
            return
        write_results(config, out, study, space, base, optimum)
        if on_trial is not None:
            trials = complete_trials(study)
            on_trial(trial_rows(trials, space)[-1])

    remaining = config.trials - before
    if remaining > 0:
        study.optimize(objective, n_trials=remaining, timeout=config.timeout, n_jobs=1,
                       callbacks=[done], gc_after_trial=False, show_progress_bar=False)
    best = write_results(config, out, study, space, base, optimum)
    complete = len(complete_trials(study))
    return TuneResult(config.study_name, complete, complete - before, best, optimum,
                      time.perf_counter() - start)
