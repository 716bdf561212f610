"""Running a cross-play study into a folder: every trial not yet complete, then its record
(``cross_play.json``) with the robot's best response beside each evaluated human."""

from __future__ import annotations

import contextlib
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hrc_asp.experiments import runner
from hrc_asp.experiments.cross_play.config import RECORD, CrossPlayConfig
from hrc_asp.experiments.cross_play.trial import CrossPlayTrial
from hrc_asp.experiments.runner import signature_of
from hrc_asp.experiments.teams.run import REFERENCE_SAMPLES, best_response
from hrc_asp.problem.io import load_problem, problem_to_dict


def run_cross_play(config: CrossPlayConfig, out: Path, jobs: int | None = None,
                   on_done: Callable[[CrossPlayTrial, dict[str, Any] | None], None] | None = None,
                   backend: runner.Backend = "local", address: str | None = None,
                   ) -> dict[str, Any]:
    """Run every trial not yet complete in ``out`` (over ``jobs`` processes); write
    ``cross_play.json`` (the configuration and what this pass did) and return it.

    ``on_done(trial, record)`` is called after each trial (``record`` None: already
    complete); ``backend`` and ``address``: as for
    :func:`~hrc_asp.experiments.runner.run_trials`.
    """
    trials = config.trials()
    ran = runner.run_trials(trials, out, jobs, on_done, backend=backend, address=address)
    facts = {"config": config.as_dict(), "trials": [t.name for t in trials], "ran": ran.ran,
             "jobs": ran.jobs, "wall_time_s": ran.wall_time_s,
             "best_responses": best_responses(config, out / RECORD),
             "best_responses_key": best_responses_key(config)}
    runner.write_json(out / RECORD, facts)
    return facts


def best_responses_key(config: CrossPlayConfig) -> str:
    """Hash of what decides the best responses (problem, humans, rules, sample size)."""
    return signature_of({"problem": problem_to_dict(load_problem(config.problem)),
                         "humans": [s.as_dict() for s in config.evaluated],
                         "samples": REFERENCE_SAMPLES,
                         **config.rules.deterministic().as_dict()})


def best_responses(config: CrossPlayConfig, previous: Path | None = None,
                   ) -> dict[str, dict[str, Any]]:
    """Per evaluated human's label: ``{"best_response", "note"}``, the robot's best response
    beside it (:func:`~hrc_asp.experiments.teams.run.best_response`), or those of
    ``previous`` (the study's record) when it was made for the same humans and dynamics."""
    if previous is not None and previous.is_file():
        with contextlib.suppress(ValueError, OSError):
            facts = json.loads(previous.read_text(encoding="utf-8"))
            if isinstance(facts, dict) and \
                    facts.get("best_responses_key") == best_responses_key(config):
                return facts["best_responses"]
    problem = load_problem(config.problem)
    found = {}
    for spec in config.evaluated:
        response, note = best_response(problem, spec.model, spec.kwargs, config.rules)
        found[spec.label] = {"best_response": response, "note": note}
    return found
