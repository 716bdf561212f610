"""What a tuning study leaves beside its journal: ``trials.csv`` (the complete trials) and
``best.toml`` (the best trial's hyperparameters), both rewritten atomically after every trial."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import optuna
import tomli_w
from optuna.trial import FrozenTrial, TrialState

from hrc_asp.experiments.paper.metrics import WINDOW
from hrc_asp.experiments.tuning.config import (
    BEST_FILE,
    STUDY_FILE,
    TRIALS_FILE,
    TuneConfig,
    command_of,
)
from hrc_asp.experiments.tuning.trial import encoded
from hrc_asp.output import write_atomically, write_csv
from hrc_asp.policies.search_space import Dimension
from hrc_asp.seeding import seeds_text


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
        values[dimension.name] = json.loads(value) if encoded(dimension) else value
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
