"""The errors of an environment used before its first reset, and the observation formats of
the team environments, which pack them themselves.

The formats are those of :mod:`hrc_asp.wrappers` (its table :data:`~hrc_asp.wrappers.FORMATS`,
its :class:`~hrc_asp.wrappers.OneHot` and :class:`~hrc_asp.wrappers.MaskKeys`): the
single-agent environment gets them as wrappers; :func:`observation_space_for` gives the same
spaces to an environment that builds them inside (the team environments' observations are
packed by :meth:`~hrc_asp.envs.team_observation.TeamObservation.output`). In every format the
mask is also in ``info["action_mask"]``: bool in the Gymnasium environments (sb3-contrib's
convention, and NumPy boolean indexing), int8 in the PettingZoo one (its convention, and
Gymnasium's ``sample(mask=...)``).
"""

from __future__ import annotations

from gymnasium import spaces
from gymnasium.error import ResetNeeded

from hrc_asp.errors import InvalidActionError
from hrc_asp.wrappers import FORMATS, OneHot

#: The values ``observation_format`` may take.
OBSERVATION_FORMATS = tuple(FORMATS)

#: The formats whose vector is a ``Box`` (a ``MultiDiscrete`` one is one-hot encoded).
BOX_FORMATS = frozenset(name for name, form in FORMATS.items() if form.box)


class EpisodeNotStartedError(ResetNeeded, InvalidActionError):
    """``step()`` or ``action_masks()`` before the first ``reset()``.

    Gymnasium's :class:`~gymnasium.error.ResetNeeded`, and an
    :class:`~hrc_asp.InvalidActionError` like every other refused step.
    """


def not_started(call: str) -> EpisodeNotStartedError:
    """The error for ``call`` (``"step()"``, ``"action_masks()"``) before the first reset."""
    return EpisodeNotStartedError(f"call reset() before {call}")


def observation_space_for(observation_format: str, vector: spaces.Space, n_actions: int,
                          dict_mask: spaces.Space | None = None) -> spaces.Space:
    """The observation space of ``observation_format`` around the ``vector`` space.

    :param dict_mask: the mask space of the ``"dict"`` format (default: ``Box(0, 1, int8)``).
    """
    keys = FORMATS[observation_format].keys
    if keys is None:
        return vector
    space = keys.space(vector, n_actions)
    if observation_format == "dict" and dict_mask is not None:
        space = spaces.Dict({keys.observation: vector, keys.mask: dict_mask})
    return space


__all__ = [
    "BOX_FORMATS",
    "OBSERVATION_FORMATS",
    "EpisodeNotStartedError",
    "OneHot",
    "not_started",
    "observation_space_for",
]
