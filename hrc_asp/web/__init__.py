"""The web app of ``hrc-asp serve``: participants play the human beside a robot in the
browser, every decision recorded (:mod:`hrc_asp.experiments.recordings`).

:mod:`~hrc_asp.web.study` (the study file), :mod:`~hrc_asp.web.engine` (recordings and play
sessions), :mod:`~hrc_asp.web.participants` (who plays what, one lock each),
:mod:`~hrc_asp.web.security` (secrets, CSRF tokens, limits, headers), :mod:`~hrc_asp.web.app`
(the pages), :mod:`~hrc_asp.web.admin` (the experimenter's pages).
"""
