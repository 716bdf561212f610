"""The paper's study (``hrc-asp reproduce``): algorithms x settings x seeds x episodes.

:mod:`~.config` says what to run (:class:`StudyConfig`, :data:`QUICK`), :mod:`~.trial` is one
training run (:class:`Trial`) and reads trial logs back, :mod:`~.run` runs a study into a
folder (:func:`run_study`), and :mod:`~.report` writes its report from the folder, with
:mod:`~.metrics` and :mod:`~.figures` (the report and the figures import matplotlib: import
them from their modules).
"""

from hrc_asp.experiments.paper.config import QUICK, StudyConfig, check_trial_episodes
from hrc_asp.experiments.paper.metrics import TrialLog, reference_solution, summarize
from hrc_asp.experiments.paper.run import check_telemetry_backend, run_study
from hrc_asp.experiments.paper.trial import (
    Trial,
    read_trial,
    read_trials,
    recorded_trials,
    run_trial,
)

__all__ = [
    "QUICK",
    "StudyConfig",
    "Trial",
    "TrialLog",
    "check_telemetry_backend",
    "check_trial_episodes",
    "read_trial",
    "read_trials",
    "recorded_trials",
    "reference_solution",
    "run_study",
    "run_trial",
    "summarize",
]
