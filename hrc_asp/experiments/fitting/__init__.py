"""Fitting a human model to recordings of people (``hrc-asp fit-human``).

:mod:`~.recordings` reads the recorded episodes, :mod:`~.timeline` turns each into the
human's decisions and work on one timeline, :mod:`~.likelihood` scores the fitted human's
parameters on them, :mod:`~.fit` finds the best (:func:`fit_human`), :mod:`~.compare` scores
the fitted model beside every preset on the held-out episodes and :mod:`~.files` writes the
fitted file that ``--human-model fitted:PATH`` loads.
"""

from hrc_asp.experiments.fitting.fit import FitResult, fit_human, fit_timelines
from hrc_asp.experiments.fitting.timeline import (
    EpisodeTimeline,
    RecordedDecision,
    recorded_timelines,
    replay_fatigue,
)

__all__ = ["EpisodeTimeline", "FitResult", "RecordedDecision", "fit_human", "fit_timelines",
           "recorded_timelines", "replay_fatigue"]
