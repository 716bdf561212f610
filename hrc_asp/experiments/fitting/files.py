"""The fitted file: the ``[model]`` parameters that ``fitted:PATH`` loads, and a ``[fit]`` table
saying where they come from and how well they predict."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import tomli_w

from hrc_asp.experiments.fitting.compare import LAPSE, ModelScore
from hrc_asp.experiments.fitting.fit import FitResult
from hrc_asp.humans.fitted import FIT_FORMAT, FIT_VERSION
from hrc_asp.output import write_atomically


def fitted_document(result: FitResult, recordings: Sequence[str | Path],
                    comparison: Sequence[ModelScore] = ()) -> dict[str, Any]:
    """The fitted file's content as TOML data (None values left out: TOML has none)."""
    fit: dict[str, Any] = {
        "format": FIT_FORMAT, "version": FIT_VERSION,
        "recordings": [str(p) for p in recordings],
        "participants": sorted({t.participant for t in (*result.train, *result.heldout)}),
        "episodes": len(result.train), "heldout_episodes": len(result.heldout),
        "decisions": result.n_decisions, "holdout": result.holdout, "seed": result.seed,
        "log_likelihood": result.log_likelihood,
        "choice_log_likelihood": result.choice_log_likelihood,
        "duration_sigma": result.duration_sigma,
        "standard_errors": {k: v for k, v in result.standard_errors.items() if v is not None},
        "notes": dict(result.notes),
    }
    if result.heldout_log_likelihood is not None:
        fit["heldout_log_likelihood_per_decision"] = result.heldout_log_likelihood
        fit["heldout_choice_accuracy"] = result.heldout_accuracy
    if comparison:
        fit["comparison_lapse"] = LAPSE
        fit["comparison"] = [score.as_dict() for score in comparison]
    return {"model": dict(result.parameters), "fit": fit}


def write_fitted(path: Path, result: FitResult, recordings: Sequence[str | Path],
                 comparison: Sequence[ModelScore] = ()) -> Path:
    """Write the fitted file to ``path`` (atomically)."""
    write_atomically(Path(path), tomli_w.dumps(fitted_document(result, recordings, comparison)))
    return Path(path)
