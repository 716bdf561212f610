"""``hrc-asp tune``: a reproducible, resumable Optuna search over one learner's hyperparameters.

The searched space is the ``[search]`` table of the learner's hyperparameter TOML
(:mod:`hrc_asp.policies.search_space`); every trial trains with its values merged over the
learner's defaults, through the same :class:`~hrc_asp.experiments.paper.trial.Trial` that
``reproduce`` runs, once per seed, and scores the mean over the seeds of the last
:data:`~hrc_asp.experiments.paper.metrics.WINDOW` finished episodes' deterministic time minus
the exact optimum (the best wanted time of
:func:`~hrc_asp.experiments.paper.metrics.reference_solution`), in time units; lower is
better. The mean cumulative number of unwanted sequences is recorded beside it.

The study lives in ``study.log`` (Optuna's journal file) in the run folder, so a rerun resumes
it: trials already complete are kept, a trial left running by an interrupted process is marked
failed and run again, and ``trials`` is the total of complete trials wanted. Reproducible: one
process, one trial at a time, and the sampler of each trial is a TPE sampler seeded from the
study's seed and the number of trials complete before it (``SeedSequence`` children, as
everywhere else), so an interrupted and resumed study samples what an uninterrupted one does.
The run folder also gets ``trials.csv`` (the complete trials) and ``best.toml`` (the best
trial's hyperparameters as a ``[params]`` table), both rewritten atomically after every trial.

:mod:`~.config` says what to search (:class:`TuneConfig`), :mod:`~.trial` is one Optuna trial
(:func:`evaluate`, :class:`SeededTPESampler`), :mod:`~.run` runs or resumes the study
(:func:`run_tune`), :mod:`~.journal` checks ``study.log`` before Optuna reads it (a record cut
by a kill is dropped, other damage refused) and :mod:`~.report` writes ``trials.csv`` and
``best.toml``. Every module
imports Optuna.
"""

from hrc_asp.experiments.tuning.config import (
    BEST_FILE,
    STUDY_FILE,
    TRIALS_FILE,
    TuneConfig,
    command_of,
)
from hrc_asp.experiments.tuning.run import TuneResult, run_tune, study_facts, tunable_space
from hrc_asp.experiments.tuning.trial import SeededTPESampler, evaluate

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
    "study_facts",
    "tunable_space",
]
