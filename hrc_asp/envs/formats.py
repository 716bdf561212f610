"""The observation formats of the environments, one per RL library convention.

Every environment builds a plain observation vector and a boolean mask of its valid actions;
``observation_format`` says how the two are handed out:

* ``"flat"``: the vector alone; the mask is in ``info["action_mask"]`` (Stable-Baselines3 and
  sb3-contrib's ``MaskablePPO``, unmasked Tianshou; for the team environments, whose vector
  is a ``Box``, also SuperSuit's wrappers and RLlib's default model);
* ``"box"``: the vector as a float32 ``Box``: a ``MultiDiscrete`` vector (the single-agent
  environment's) one-hot encoded, one 0/1 per digit value, as SB3 encodes it for its
  networks; a ``Box`` vector unchanged (SuperSuit's ``Box``-only wrappers, RLlib's default
  encoders, which have none for ``MultiDiscrete``);
* ``"dict"``: ``{"observation": vector, "action_mask": 0/1 int8}`` (PettingZoo's convention,
  which Tianshou's ``PettingZooEnv`` reads);
* ``"tianshou"``: ``{"obs": vector, "mask": bool}`` (Tianshou's single-agent masking: its DQN
  family fills the Q-values where ``mask == 0``, its random policy indexes with ``~mask``,
  which needs booleans);
* ``"rllib"``: ``{"observations": box vector, "action_mask": 0/1 int8}`` (the keys of RLlib's
  action-masking RLModule, around the ``"box"`` vector, which its encoders take; its ``log``
  of the mask gives 0 and -inf, and Gymnasium's ``Discrete.sample(mask=...)``, which
  PettingZoo's test helpers call, takes only int8).

In every format the mask is also in ``info["action_mask"]``: bool in the Gymnasium
environments (sb3-contrib's convention, and NumPy boolean indexing), int8 in the PettingZoo
one (its convention, and Gymnasium's ``sample(mask=...)``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded

from hrc_asp.errors import ConfigurationError, InvalidActionError

#: The values ``observation_format`` may take.
OBSERVATION_FORMATS = ("flat", "box", "dict", "tianshou", "rllib")

#: The formats whose vector is a ``Box`` (a ``MultiDiscrete`` one is one-hot encoded).
BOX_FORMATS = frozenset({"box", "rllib"})

# Format -> (vector key, mask key, mask dtype) of the Dict formats.
_DICT_KEYS: dict[str, tuple[str, str, type]] = {
    "dict": ("observation", "action_mask", np.int8),
    "tianshou": ("obs", "mask", np.bool_),
    "rllib": ("observations", "action_mask", np.int8),
}


class EpisodeNotStartedError(ResetNeeded, InvalidActionError):
    """``step()`` or ``action_masks()`` before the first ``reset()``.

    Gymnasium's :class:`~gymnasium.error.ResetNeeded`, and an
    :class:`~hrc_asp.InvalidActionError` like every other refused step.
    """


def not_started(call: str) -> EpisodeNotStartedError:
    """The error for ``call`` (``"step()"``, ``"action_masks()"``) before the first reset."""
    return EpisodeNotStartedError(f"call reset() before {call}")


def check_observation_format(observation_format: object, dict_observation: object,
                             default: str) -> str:
    """The format to use, from ``observation_format`` and the older ``dict_observation`` flag.

    ``dict_observation=True`` means ``"dict"`` and ``False`` means ``"flat"``; given together
    with an ``observation_format`` that says otherwise, it is refused. Neither given:
    ``default``.
    """
    implied = None if dict_observation is None else ("dict" if dict_observation else "flat")
    if observation_format is None:
        return default if implied is None else implied
    if observation_format not in OBSERVATION_FORMATS:
        raise ConfigurationError(f"observation_format must be one of {list(OBSERVATION_FORMATS)}"
                                 f", got {observation_format!r}")
    if implied is not None and implied != observation_format:
        raise ConfigurationError(f"dict_observation={dict_observation!r} and observation_format="
                                 f"{observation_format!r} disagree; give observation_format only")
    return str(observation_format)


def observation_space_for(observation_format: str, vector: spaces.Space, n_actions: int,
                          dict_mask: spaces.Space | None = None) -> spaces.Space:
    """The observation space of ``observation_format`` around the ``vector`` space.

    :param dict_mask: the mask space of the ``"dict"`` format (default: ``Box(0, 1, int8)``).
    """
    keys = _DICT_KEYS.get(observation_format)
    if keys is None:
        return vector
    vector_key, mask_key, dtype = keys
    if observation_format == "dict" and dict_mask is not None:
        mask: spaces.Space = dict_mask
    else:
        mask = spaces.Box(0, 1, (n_actions,), dtype=dtype)
    return spaces.Dict({vector_key: vector, mask_key: mask})


class OneHot:
    """A ``MultiDiscrete`` vector as one float32 0/1 per digit value (the ``"box"`` vector).

    Gymnasium's ``flatten`` does the same but allocates per digit; this is one indexed store.
    """

    __slots__ = ("_offsets", "space")

    def __init__(self, nvec: np.ndarray | list[int]) -> None:
        sizes = np.asarray(nvec, dtype=np.int64)
        self._offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        self.space = spaces.Box(0.0, 1.0, (int(sizes.sum()),), dtype=np.float32)

    def __call__(self, digits: np.ndarray) -> np.ndarray:
        vector = np.zeros(self.space.shape, dtype=np.float32)
        vector[self._offsets + digits] = 1.0
        return vector


class ObservationPacker:
    """Turns (vector, bool mask) into the observation of one format; fresh arrays each call.

    :param encode: what turns the environment's vector into the format's (the ``"box"``
        formats of a ``MultiDiscrete`` vector: :class:`OneHot`); None keeps it.
    """

    __slots__ = ("_encode", "_keys")

    def __init__(self, observation_format: str, encode: OneHot | None = None) -> None:
        self._keys = _DICT_KEYS.get(observation_format)
        self._encode = encode

    @property
    def is_flat(self) -> bool:
        """Whether the observation is the environment's vector itself."""
        return self._keys is None and self._encode is None

    def __call__(self, vector: np.ndarray, mask: np.ndarray) -> Any:
        """The observation (``vector`` is the caller's fresh array, ``mask`` is copied)."""
        if self._encode is not None:
            vector = self._encode(vector)
        keys = self._keys
        if keys is None:
            return vector
        return {keys[0]: vector, keys[1]: mask.astype(keys[2])}


__all__ = [
    "BOX_FORMATS",
    "OBSERVATION_FORMATS",
    "EpisodeNotStartedError",
    "ObservationPacker",
    "OneHot",
    "check_observation_format",
    "not_started",
    "observation_space_for",
]
