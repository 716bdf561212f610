"""Studies: resumable trial runs, their records, reports and figures.

One package per study, each split the same way: ``config.py`` (what to run: a frozen
configuration on :class:`~hrc_asp.experiments.config.StudyConfigBase`, which checks the seeds
and budgets), ``trial.py`` (one unit of work the runner can skip, produce and record),
``run.py`` (the study run into a folder, then its record) and ``report.py`` (what is read back
from the folder). The scaling study runs the paper's trials, so its ``references.py`` makes
what they stand on instead (each size's problem and reference); a tuning study's trial is an
Optuna trial::

    paper/       hrc-asp reproduce, plot: the paper's learners x settings x seeds (metrics, figures)
    scaling/     hrc-asp scale: the paper's trials over generated problems of growing size
    teams/       hrc-asp hrc-study, hrc-compare: five teams beside a simulated human, the optimum
    cross_play/  hrc-asp cross-play: robots trained beside one human, evaluated beside every other
    tuning/      hrc-asp tune: a resumable Optuna search of one learner's hyperparameters

Beside the studies, two modules use their code on one policy or one person:
:mod:`~hrc_asp.experiments.evaluation` (``hrc-asp evaluate``: a saved policy with the studies'
numbers) and :mod:`~hrc_asp.experiments.play` (a person playing the human: the session any
front end shows).

The machinery they share sits here: :mod:`~hrc_asp.experiments.config` (the configuration
bases), :mod:`~hrc_asp.experiments.runner` (signatures, atomic trial files, resuming),
:mod:`~hrc_asp.experiments.parallel` and :mod:`~hrc_asp.experiments.ray_backend` (where the
trials run).
"""
