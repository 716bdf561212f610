"""``hrc-asp tune``: a reproducible, resumable Optuna search over one learner's hyperparameters.

The searched space is the ``[search]`` table of the learner's hyperparameter TOML
(:mod:`hrc_asp.policies.search_space`); every trial trains with its values merged over the
learner's defaults, through the same :class:`~hrc_asp.experiments.study.Trial` that
``reproduce`` runs, once per seed, and scores the mean over the seeds of the last
:data:`~hrc_asp.experiments.metrics.WINDOW` finished episodes' deterministic time minus the exact
optimum (the best wanted time of :func:`~hrc_asp.experiments.metrics.reference_solution`), in
time units; lower is better. The mean cumulative number of unwanted sequences is recorded beside
it.

The study lives in ``study.log`` (Optuna's journal file) in the run folder, so a rerun resumes
it: trials already complete are kept, a trial left running by an interrupted process is marked
failed and run again, and ``trials`` is the total of complete trials wanted. Reproducible: one
process, one trial at a time, and the sampler of each trial is a TPE sampler seeded from the
study's seed and the number of trials complete before it (``SeedSequence`` children, as
everywhere else), so an interrupted and resumed study samples what an uninterrupted one does.
The run folder also gets ``trials.csv`` (the complete trials) and ``best.toml`` (the best
trial's hyperparameters as a ``[params]`` table), both rewritten atomically after every trial.
"""

from __future__ import annotations

import json
import math
import shlex
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import optuna
import tomli_w
from optuna.samplers import BaseSampler, TPESampler
from optuna.storages import JournalStorage
from optuna.storages.journal import JournalFileBackend
from optuna.trial import FrozenTrial, TrialState

from hrc_asp.checks import check_integer
from hrc_asp.errors import ConfigurationError, HrcAspError
from hrc_asp.experiments.metrics import (
    WINDOW,
    TrialLog,
    reference_optimum,
    reference_solution,
    trial_metrics,
)
from hrc_asp.experiments.runner import signature_of
from hrc_asp.experiments.study import Trial
from hrc_asp.output import write_atomically, write_csv
from hrc_asp.policies.registry import get_learner, learner_entry
from hrc_asp.policies.search_space import Dimension, search_space
from hrc_asp.policies.training import SETTINGS
from hrc_asp.problem.io import load_problem, problem_to_dict
from hrc_asp.seeding import check_seeds, seeds_text, spawn_seeds

STUDY_FILE = "study.log"
TRIALS_FILE = "trials.csv"
BEST_FILE = "best.toml"
#: The study's user attribute holding what it was made with (a resumed run must match it).
FACTS_ATTR = "hrc_asp_tune"


@dataclass(frozen=True)
class TuneConfig:
    """One search: a learner, a problem and setting, the training budget of a trial."""

    algorithm: str
    problem: str = "airplane"
    stochastic: bool = False
    episodes: int = 10_000
    seeds: tuple[int, ...] = (0, 1, 2)
    trials: int = 20  # complete trials wanted in all (a resumed study counts its earlier ones)
    seed: int = 0  # the sampler's
    timeout: float | None = None  # seconds for this run: no new trial starts after it

    def __post_init__(self) -> None:
        learner_entry(self.algorithm)  # an unknown name raises
        if not self.seeds:
            raise ConfigurationError("at least one seed is needed")
        check_seeds(self.seeds)
        check_seeds((self.seed,))
        check_integer(self.episodes, "episodes", 1)
        check_integer(self.trials, "trials", 1)
        if self.timeout is not None and not self.timeout > 0:
            raise ConfigurationError(f"timeout must be a positive number of seconds, got "
                                     f"{self.timeout!r}")

    @property
    def setting(self) -> str:
        return SETTINGS[1] if self.stochastic else SETTINGS[0]

    @property
    def study_name(self) -> str:
        return f"{self.algorithm}-{self.setting}"


@dataclass(frozen=True)
class TuneResult:
    """What a run of :func:`run_tune` left: the complete trials and the best one."""

    study_name: str
    complete: int  # complete trials in the study now
    ran: int  # trials completed by this run
    best: dict[str, Any] | None  # the best row of trials.csv (None: no trial complete)
    optimum: float
    wall_time_s: float


def command_of(config: TuneConfig, out: Path) -> str:
    """The ``hrc-asp tune`` command line that runs ``config`` into ``out``."""
    words = ["hrc-asp", "tune", config.algorithm, "--problem", config.problem]
    if config.stochastic:
        words.append("--stochastic")
    words += ["--episodes", str(config.episodes), "--seeds", seeds_text(config.seeds),
              "--trials", str(config.trials), "--seed", str(config.seed), "--out", str(out)]
    return shlex.join(words)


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


def _encoded(dimension: Dimension) -> bool:
    """Whether Optuna sees ``dimension``'s choices as JSON text (they are not all scalars)."""
    return dimension.kind == "choices" and not all(
        isinstance(c, int | float | str) for c in dimension.choices)  # a bool is an int


def suggest(trial: optuna.Trial, dimension: Dimension) -> Any:
    """The trial's value of one dimension (choices that are not plain scalars, such as network
    layer lists, are offered to Optuna as their JSON text and read back)."""
    if dimension.kind == "choices":
        if not _encoded(dimension):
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


def _open_study(config: TuneConfig, out: Path, facts: dict[str, Any]) -> optuna.Study:
    """The study in ``out/study.log`` (created, or resumed if it was made the same way)."""
    out.mkdir(parents=True, exist_ok=True)
    storage = JournalStorage(JournalFileBackend(str(out / STUDY_FILE)))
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


def complete_trials(study: optuna.Study) -> list[FrozenTrial]:
    """The study's complete trials, in the order they completed."""
    return sorted(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)),
                  key=lambda t: t.number)


def trial_rows(trials: Sequence[FrozenTrial], space: Sequence[Dimension]
               ) -> list[dict[str, Any]]:
    """One ``trials.csv`` row per complete trial (``trial``: its place among them, from 1)."""
    rows = []
    for index, trial in enumerate(trials):
        row: dict[str, Any] = {"trial": index + 1, "value": trial.value,
                               "final_time": trial.user_attrs.get("final_time"),
                               "unwanted": trial.user_attrs.get("unwanted")}
        for dimension in space:
            row[dimension.name] = trial.params.get(dimension.name)
        row["error"] = trial.user_attrs.get("error", "")  # a trial whose training broke
        rows.append(row)
    return rows


def _write_trials_csv(path: Path, rows: list[dict[str, Any]], space: Sequence[Dimension]) -> None:
    """``trials.csv``: one row per trial, floats written in full (``repr``)."""
    columns = ["trial", "value", "final_time", "unwanted", *(d.name for d in space), "error"]
    write_csv(path, columns, ({k: repr(v) if isinstance(v, float) else v for k, v in row.items()}
                              for row in rows))


def trial_hyperparameters(trial: FrozenTrial, space: Sequence[Dimension],
                          base: dict[str, Any]) -> dict[str, Any]:
    """What ``trial`` trained with: ``base`` with its values over it."""
    values = dict(base)
    for dimension in space:
        value = trial.params[dimension.name]
        values[dimension.name] = json.loads(value) if _encoded(dimension) else value
    return values


def best_toml(config: TuneConfig, out: Path, trial: FrozenTrial, index: int, complete: int,
              space: Sequence[Dimension], base: dict[str, Any], optimum: float) -> str:
    """``best.toml``: the best trial's hyperparameters, with a header saying where from."""
    header = [
        f"# The best trial of the hrc-asp tune study {config.study_name!r} "
        f"({out / STUDY_FILE}): trial {index + 1} of {complete} complete.",
        f"# Command: {command_of(config, out)}",
        f"# Objective: mean over seeds {seeds_text(config.seeds)} of the last {WINDOW} "
        f"finished episodes' deterministic time minus the optimum {optimum:g} on "
        f"{config.problem} ({config.setting}, {config.episodes} episodes a trial): "
        f"{trial.value:.4f} t.u. (final time {trial.user_attrs.get('final_time', math.nan):.4f}"
        f", cumulative unwanted {trial.user_attrs.get('unwanted', math.nan):.1f} a seed).",
        f"# Searched: {', '.join(d.name for d in space)}; the rest are {config.algorithm}'s "
        "defaults.",
    ]
    params = trial_hyperparameters(trial, space, base)
    return "\n".join(header) + "\n" + tomli_w.dumps({"params": params})


def write_results(config: TuneConfig, out: Path, study: optuna.Study,
                  space: Sequence[Dimension], base: dict[str, Any], optimum: float
                  ) -> dict[str, Any] | None:
    """Write ``trials.csv`` and ``best.toml`` (atomically); return the best row, if any."""
    trials = complete_trials(study)
    rows = trial_rows(trials, space)
    _write_trials_csv(out / TRIALS_FILE, rows, space)
    if not trials:
        return None
    index = min(range(len(trials)), key=lambda n: (trials[n].value, n))
    write_atomically(out / BEST_FILE, best_toml(config, out, trials[index], index, len(trials),
                                                space, base, optimum))
    return rows[index]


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


__all__ = [
    "BEST_FILE",
    "STUDY_FILE",
    "TRIALS_FILE",
    "SeededTPESampler",
    "TuneConfig",
    "TuneResult",
    "command_of",
    "evaluate",
    "run_tune",
    "seeds_text",
    "study_facts",
    "tunable_space",
]
