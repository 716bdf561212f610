"""The check of the actions the dynamics and environments are given.

Shared by :mod:`hrc_asp.mdp` and :mod:`hrc_asp.envs`, so that every entry point refuses the
same values with the same message. Options (numbers, counts) are checked by
:mod:`hrc_asp.checks`.
"""

from __future__ import annotations

import operator

from hrc_asp.errors import InvalidActionError


def action_index(action: object, n_actions: int | None = None, agent: str = "") -> int:
    """``action`` as a Python int, if it is an integer; else :class:`InvalidActionError`.

    The one rule of every environment: a Python or NumPy integer, or a 0-d integer array
    (what :func:`operator.index` takes), but not a bool; floats, strings, ``None`` and
    sequences are never rounded or converted. The range is the caller's to check.

    :param action: the value given as an action.
    :param n_actions: the size of the action space (only completes the message).
    :param agent: the agent that gave it (only completes the message).
    """
    if type(action) is not bool:  # bool has no subclasses
        try:
            return operator.index(action)  # NumPy bools, floats and arrays of them refuse
        except TypeError:
            pass
    among = "" if n_actions is None else f" in 0..{n_actions - 1}"
    raise InvalidActionError(f"{agent + ': ' if agent else ''}action must be an integer{among}, "
                             f"got {action!r}")


def action_in_range(action: object, n_actions: int, agent: str = "") -> int:
    """``action`` as a Python int in ``0..n_actions - 1`` (:func:`action_index`'s integers);
    else :class:`InvalidActionError` naming ``agent`` and the space."""
    index = action_index(action, n_actions, agent)
    if not 0 <= index < n_actions:
        raise InvalidActionError(f"{agent + ': ' if agent else ''}action {index} is outside "
                                 f"Discrete({n_actions})")
    return index

