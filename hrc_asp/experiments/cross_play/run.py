"""Running a cross-play study into a folder: every trial not yet complete, then its record
(``cross_play.json``)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from hrc_asp.experiments import runner
from hrc_asp.experiments.cross_play.config import RECORD, CrossPlayConfig
from hrc_asp.experiments.cross_play.trial import CrossPlayTrial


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
             "jobs": ran.jobs, "wall_time_s": ran.wall_time_s}
    runner.write_json(out / RECORD, facts)
    return facts
