"""Running the paper's study into a folder: every trial not yet complete, then ``study.json``."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

from hrc_asp.errors import ConfigurationError
from hrc_asp.experiments.paper.config import StudyConfig
from hrc_asp.experiments.paper.metrics import reference_solution
from hrc_asp.experiments.paper.trial import Trial, run_trial
from hrc_asp.experiments.runner import Backend, run_trials, write_json
from hrc_asp.policies.telemetry import require_tensorboard
from hrc_asp.solver.dp import Solution


def check_telemetry_backend(backend: Backend, address: str | None) -> None:
    """Refuse telemetry on a Ray cluster: events are written where a trial runs and are not
    sent back with its files."""
    if backend == "ray" and address is not None:
        raise ConfigurationError("--tensorboard writes each trial's events on the machine "
                                 "that runs it: not with --address (a Ray cluster); use a "
                                 "local Ray (no --address) or the local pool")


def run_study(config: StudyConfig, out: Path, jobs: int | None = None,
              on_done: Callable[[Trial, dict[str, Any] | None], None] | None = None,
              backend: Backend = "local", address: str | None = None,
              tensorboard: str | Path | None = None,
              reference: Solution | None = None) -> dict[str, Any]:
    """Run every trial of ``config`` not already complete in ``out``; return timing facts.

    ``on_done(trial, summary)`` is called after each trial (``summary`` is None for a trial
    that was already complete), e.g. to advance a progress bar. ``backend`` and ``address``:
    as for :func:`~hrc_asp.experiments.runner.run_trials`. ``tensorboard``: a folder for each
    trial run's TensorBoard events (:meth:`Trial.telemetry_folder`; the logs are the same
    without). ``reference``: the problem's :func:`reference_solution` if the caller has it
    already (to pass on to the report); None computes it here.
    """
    # The report measures against the exact optimum: a problem the solver refuses fails here,
    # in one line, before any training.
    if reference is None:
        reference_solution(config.problem)
    trials = config.trials()
    if tensorboard is not None:
        require_tensorboard()
        check_telemetry_backend(backend, address)
        root = str(Path(tensorboard).resolve())  # an absolute path for the worker processes
        trials = [replace(trial, tensorboard=root) for trial in trials]
    ran = run_trials(trials, out, jobs, on_done, run=run_trial, backend=backend,
                     address=address)
    facts = {"config": asdict(config), "trials": len(trials), "ran": ran.ran, "jobs": ran.jobs,
             "wall_time_s": ran.wall_time_s}
    write_json(out / "study.json", facts)
    return facts
