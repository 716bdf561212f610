"""Cross-play (``hrc-asp cross-play``): robots trained beside one human, evaluated beside others.

A robot that learned to work beside one simulated human may fail beside another (the
human-AI coordination question of Overcooked-AI). For each seed and each training human, a
robot is trained on ``RobotAssist-v0`` beside that human (MaskablePPO, as in
:mod:`hrc_asp.experiments.teams`) and then evaluated beside every human of the study: the
training humans and held-out humans that no robot trained beside. The greedy robot (critical
path first, :class:`~hrc_asp.policies.team.baselines.GreedyRobotPolicy`) is evaluated beside
every human too, as the untrained reference. Every robot sees the same evaluation episodes
(episode seed ``10000 * seed + episode``), so the cells of one column differ only by the
robot.

Each (seed, training human) pair, and the greedy robot of each seed, is one trial of
:mod:`hrc_asp.experiments.runner`: an interrupted study resumes, the work spreads over worker
processes, and a trial whose signature changed is rerun. :func:`write_cross_play_report`
writes ``matrix.csv`` (one row per robot and evaluation human) and ``report.md`` (matrices of
makespan, unwanted rate and peak fatigue, and the own-partner vs other-partner summary).

A human is given as a :class:`HumanSpec`, written ``MODEL`` or ``MODEL:KEY=VALUE,KEY=VALUE``
(values read as numbers or true/false when they look like one; commas inside parentheses
belong to the value, so ``randomized:fatigue_rate=uniform(0.01, 0.04)`` is one option).

:mod:`~.humans` holds the specs and the default humans, :mod:`~.config` what to run
(:class:`CrossPlayConfig`), :mod:`~.trial` one robot (:class:`CrossPlayTrial`), :mod:`~.run`
runs the study (:func:`run_cross_play`) and :mod:`~.report` writes its report.
"""

from hrc_asp.experiments.cross_play.config import CrossPlayConfig, read_config
from hrc_asp.experiments.cross_play.humans import (
    DEFAULT_TRAIN_HUMANS,
    POPULATION,
    HumanSpec,
    default_heldout_humans,
)
from hrc_asp.experiments.cross_play.report import (
    MATRIX_COLUMNS,
    cross_play_matrix,
    own_partner_summary,
    write_cross_play_report,
)
from hrc_asp.experiments.cross_play.run import run_cross_play
from hrc_asp.experiments.cross_play.trial import COLUMNS, GREEDY, CrossPlayTrial

__all__ = [
    "COLUMNS",
    "DEFAULT_TRAIN_HUMANS",
    "GREEDY",
    "MATRIX_COLUMNS",
    "POPULATION",
    "CrossPlayConfig",
    "CrossPlayTrial",
    "HumanSpec",
    "cross_play_matrix",
    "default_heldout_humans",
    "own_partner_summary",
    "read_config",
    "run_cross_play",
    "write_cross_play_report",
]
