"""The team study (``hrc-asp hrc-study``): who should do what, a fatigued human beside a robot.

For each seed: train the robot on ``RobotAssist-v0`` and a shared robot-human policy on the
PettingZoo environment, then run evaluation episodes of five teams: the human alone (the
single-agent best wanted sequence), a random robot, a greedy robot (critical path first) and
the trained robot, each beside the simulated human, and the jointly trained pair. Each seed
is one trial of :mod:`hrc_asp.experiments.runner` (CSV of episodes plus a JSON record), so an
interrupted study resumes; the report gives makespan, unwanted rate and the human's peak
fatigue, mean ± std over seeds, and Gantt charts of the trained teams with the human's fatigue
under them.

The team dynamics' rules are part of the study (:class:`~hrc_asp.mdp.rules.TeamRules`: what
the robot does after both picked the same task, the human's fatigue limit as a verdict or a
hard constraint, stochastic task times). Once per study, :func:`run_hrc_study` also computes
the exact team optimum under those rules (:func:`~hrc_asp.solver.team.solve_team`,
deterministic times) and keeps it in ``hrc_study.json``; the report gives every team's gap to
it.

:mod:`~.config` says what to run (:class:`HRCStudyConfig`), :mod:`~.trial` is one seed
(:class:`HRCTrial`), :mod:`~.run` runs the study and its optimum (:func:`run_hrc_study`),
:mod:`~.report` writes its report (:func:`write_hrc_report`) and :mod:`~.compare` sets
studies side by side (``hrc-asp hrc-compare``).
"""

from hrc_asp.experiments.teams.compare import compare_hrc_studies, write_hrc_comparison
from hrc_asp.experiments.teams.config import OPTIMUM_TIME_LIMIT, HRCStudyConfig
from hrc_asp.experiments.teams.report import summarize_hrc, write_hrc_report
from hrc_asp.experiments.teams.run import is_complete, run_hrc_study, run_seed, study_optimum
from hrc_asp.experiments.teams.trial import (
    COLUMNS,
    METHODS,
    HRCTrial,
    read_results,
    recorded_results,
)

__all__ = [
    "COLUMNS",
    "METHODS",
    "OPTIMUM_TIME_LIMIT",
    "HRCStudyConfig",
    "HRCTrial",
    "compare_hrc_studies",
    "is_complete",
    "read_results",
    "recorded_results",
    "run_hrc_study",
    "run_seed",
    "study_optimum",
    "summarize_hrc",
    "write_hrc_comparison",
    "write_hrc_report",
]
