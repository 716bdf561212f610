"""Gymnasium wrappers that hand a masked environment's observation to each RL library.

The environments of :mod:`hrc_asp.envs` hand out their plain observation and put the mask of
the valid actions in ``info["action_mask"]``. Each library wants the two in its own shape;
these wrappers give it, and ``observation_format=`` names their compositions:

=============  =====================================================================
format         wrappers (innermost first)
=============  =====================================================================
``"flat"``     none: the vector alone (Stable-Baselines3, sb3-contrib's MaskablePPO)
``"box"``      :class:`OneHotObservation` of a ``MultiDiscrete`` vector (a float32
               ``Box``, as SB3 encodes it: SuperSuit's ``Box``-only wrappers, RLlib's
               default encoders); a ``Box`` vector stays as it is
``"dict"``     :class:`MaskInObservation` ``("observation", "action_mask", int8)``
               (PettingZoo's convention, which Tianshou's ``PettingZooEnv`` reads)
``"tianshou"`` :class:`MaskInObservation` ``("obs", "mask", bool)`` (Tianshou's masked
               DQN family fills the Q-values where ``mask == 0``; its random policy
               indexes with ``~mask``, which needs booleans)
``"rllib"``    the ``"box"`` vector, then :class:`MaskInObservation`
               ``("observations", "action_mask", int8)`` (the keys of RLlib's
               action-masking RLModule, whose ``log`` of the mask gives 0 and -inf)
=============  =====================================================================

:func:`with_observation_format` applies them. Gymnasium's own ``FlattenObservation`` one-hot
encodes a ``MultiDiscrete`` too, but in its dtype (int64) and with its offsets recomputed per
call; :class:`OneHotObservation` gives SB3's float32 encoding in one indexed store.

The building blocks, :class:`OneHot` (the encoder of one space) and :class:`MaskKeys` (the key
names and mask dtype of one format, its space and its packing), take one agent's space and
arrays, so a PettingZoo parallel wrapper applies them per agent: its
``observation_space(agent)`` is ``keys.space(env.observation_space(agent),
env.action_space(agent).n)`` and its observations ``keys.pack(observations[agent],
infos[agent]["action_mask"])``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import RecordConstructorArgs

from hrc_asp.checks import choices_text
from hrc_asp.errors import ConfigurationError

#: The mask spaces :class:`MaskInObservation` can declare.
MASK_SPACES = ("box", "multibinary")


class OneHot:
    """A ``MultiDiscrete`` vector as one float32 0/1 per digit value (SB3's encoding).

    Gymnasium's ``flatten`` does the same but allocates per digit; this is one indexed store.
    """

    __slots__ = ("_offsets", "space")

    def __init__(self, nvec: np.ndarray | Sequence[int]) -> None:
        sizes = np.asarray(nvec, dtype=np.int64)
        self._offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        #: The encoded vector's space: ``Box(0, 1, (sum(nvec),), float32)``.
        self.space = spaces.Box(0.0, 1.0, (int(sizes.sum()),), dtype=np.float32)

    def __call__(self, digits: np.ndarray) -> np.ndarray:
        vector = np.zeros(self.space.shape, dtype=np.float32)
        vector[self._offsets + digits] = 1.0
        return vector


@dataclass(frozen=True)
class MaskKeys:
    """Where a Dict observation holds the vector and the action mask, and the mask's dtype."""

    observation: str
    mask: str
    dtype: type = np.int8

    def space(self, vector: spaces.Space, n_actions: int, *,
              multibinary: bool = False) -> spaces.Dict:
        """The Dict space around ``vector``: the mask is ``Box(0, 1, (n_actions,), dtype)``
        (``MultiBinary(n_actions)`` with ``multibinary``, int8 only)."""
        if multibinary:
            mask: spaces.Space = spaces.MultiBinary(n_actions)
        else:
            mask = spaces.Box(0, 1, (n_actions,), dtype=self.dtype)
        return spaces.Dict({self.observation: vector, self.mask: mask})

    def pack(self, vector: Any, mask: np.ndarray) -> dict[str, Any]:
        """The Dict observation of ``vector`` and a copy of ``mask`` in the format's dtype."""
        return {self.observation: vector, self.mask: mask.astype(self.dtype)}


@dataclass(frozen=True)
class ObservationFormat:
    """One value of ``observation_format``: whether the vector is a ``Box`` (a
    ``MultiDiscrete`` one one-hot encoded), and where a Dict holds it beside the mask."""

    box: bool
    keys: MaskKeys | None = None


#: The values of ``observation_format``.
FORMATS: dict[str, ObservationFormat] = {
    "flat": ObservationFormat(box=False),
    "box": ObservationFormat(box=True),
    "dict": ObservationFormat(box=False, keys=MaskKeys("observation", "action_mask", np.int8)),
    "tianshou": ObservationFormat(box=False, keys=MaskKeys("obs", "mask", np.bool_)),
    "rllib": ObservationFormat(box=True, keys=MaskKeys("observations", "action_mask", np.int8)),
}


def check_observation_format(observation_format: object, default: str = "flat") -> str:
    """``observation_format`` if it is one of :data:`FORMATS` (None: ``default``)."""
    if observation_format is None:
        return default
    if observation_format not in FORMATS:
        raise ConfigurationError(f"observation_format must be one of {list(FORMATS)}, got "
                                 f"{observation_format!r}")
    return str(observation_format)


class OneHotObservation(gym.ObservationWrapper, RecordConstructorArgs):
    """A ``MultiDiscrete`` observation one-hot encoded: ``Box(0, 1, (sum(nvec),), float32)``,
    one 0/1 per digit value, as Stable-Baselines3 encodes it for its networks."""

    def __init__(self, env: gym.Env) -> None:
        RecordConstructorArgs.__init__(self)
        gym.ObservationWrapper.__init__(self, env)
        space = env.observation_space
        if not isinstance(space, spaces.MultiDiscrete) or space.nvec.ndim != 1:
            raise ConfigurationError(f"OneHotObservation encodes a one-dimensional "
                                     f"MultiDiscrete observation, not {space}")
        self._encode = OneHot(space.nvec)
        self.observation_space = self._encode.space

    def observation(self, observation: np.ndarray) -> np.ndarray:
        return self._encode(observation)


class MaskInObservation(gym.ObservationWrapper, RecordConstructorArgs):
    """The observation and the action mask of ``info["action_mask"]`` in one Dict.

    :param observation_key: the key of the wrapped observation.
    :param mask_key: the key of the mask (a copy, in ``mask_dtype``); the info keeps its own.
    :param mask_dtype: ``"int8"`` (0/1) or ``"bool"``.
    :param mask_space: ``"box"`` (``Box(0, 1, (n,), mask_dtype)``) or ``"multibinary"``
        (``MultiBinary(n)``, int8).
    """

    def __init__(self, env: gym.Env, observation_key: str = "observation",
                 mask_key: str = "action_mask", mask_dtype: str = "int8",
                 mask_space: str = "box") -> None:
        RecordConstructorArgs.__init__(self, observation_key=observation_key, mask_key=mask_key,
                                       mask_dtype=mask_dtype, mask_space=mask_space)
        gym.ObservationWrapper.__init__(self, env)
        if mask_dtype not in ("int8", "bool"):
            raise ConfigurationError(f"mask_dtype must be 'int8' or 'bool', got {mask_dtype!r}")
        if mask_space not in MASK_SPACES:
            raise ConfigurationError(f"mask_space must be {choices_text(MASK_SPACES)}, got "
                                     f"{mask_space!r}")
        if mask_space == "multibinary" and mask_dtype != "int8":
            raise ConfigurationError("a MultiBinary mask is int8")
        if not (isinstance(observation_key, str) and isinstance(mask_key, str)) or \
                observation_key == mask_key:
            raise ConfigurationError(f"the observation and mask keys must be two different "
                                     f"strings, got {observation_key!r} and {mask_key!r}")
        if not isinstance(env.action_space, spaces.Discrete):
            raise ConfigurationError(f"MaskInObservation needs a Discrete action space, not "
                                     f"{env.action_space}")
        self.keys = MaskKeys(observation_key, mask_key, np.dtype(mask_dtype).type)
        self.observation_space = self.keys.space(env.observation_space,
                                                 int(env.action_space.n),
                                                 multibinary=mask_space == "multibinary")
        self._mask: np.ndarray | None = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[dict[str, Any], dict[str, Any]]:
        observation, info = self.env.reset(seed=seed, options=options)
        self._mask = info["action_mask"]
        return self.observation(observation), info

    def step(self, action: Any) -> tuple[dict[str, Any], SupportsFloat, bool, bool,
                                         dict[str, Any]]:
        observation, reward, terminated, truncated, info = self.env.step(action)
        self._mask = info["action_mask"]
        return self.observation(observation), reward, terminated, truncated, info

    def observation(self, observation: Any) -> dict[str, Any]:
        """The Dict of ``observation`` and the mask of the last reset or step."""
        return self.keys.pack(observation, self._mask)


class RaggedInfo(gym.Wrapper, RecordConstructorArgs):
    """The last info of an episode also holds the ragged results: for each of ``keys``,
    ``env.unwrapped.<key>()`` (the task ids done, ``sequence``, by default).

    Replay buffers that store infos need the same keys and shapes at every step, which is why
    the environments keep these in methods.
    """

    def __init__(self, env: gym.Env, keys: Sequence[str] = ("sequence",)) -> None:
        RecordConstructorArgs.__init__(self, keys=tuple(keys))
        gym.Wrapper.__init__(self, env)
        for key in keys:
            if not callable(getattr(env.unwrapped, key, None)):
                raise ConfigurationError(f"the environment has no {key}() to put in its info")
        self.keys = tuple(keys)

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        observation, reward, terminated, truncated, info = self.env.step(action)
        if terminated or truncated:
            for key in self.keys:
                info[key] = getattr(self.env.unwrapped, key)()
        return observation, reward, terminated, truncated, info


def with_observation_format(env: gym.Env, observation_format: str | None, *,
                            mask_space: str = "box") -> gym.Env:
    """``env`` in ``observation_format`` (see the module doc): ``env`` itself for ``"flat"``.

    :param mask_space: the Dict formats' mask space (see :class:`MaskInObservation`).
    """
    form = FORMATS[check_observation_format(observation_format)]
    if form.box and isinstance(env.observation_space, spaces.MultiDiscrete):
        env = OneHotObservation(env)
    if form.keys is not None:
        env = MaskInObservation(env, form.keys.observation, form.keys.mask,
                                np.dtype(form.keys.dtype).name, mask_space)
    return env


__all__ = [
    "FORMATS",
    "MASK_SPACES",
    "MaskInObservation",
    "MaskKeys",
    "ObservationFormat",
    "OneHot",
    "OneHotObservation",
    "RaggedInfo",
    "check_observation_format",
    "with_observation_format",
]
