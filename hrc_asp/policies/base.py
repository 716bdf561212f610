"""What every learner shares: the policy interface, the training result, hyperparameter checks.

A learner (:class:`~hrc_asp.policies.learner.Learner`) builds its environment, wraps it in the
shared :class:`~hrc_asp.policies.episode_log.EpisodeLogger` (:func:`logged_env`), trains for
exactly its budget and returns a :class:`TrainResult` (the policy and the logger's records).
With a :class:`~hrc_asp.policies.telemetry.Telemetry` it also writes TensorBoard scalars (the
results are the same without).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Protocol

import gymnasium as gym
import numpy as np

from hrc_asp.checks import check_integer, is_flag, is_integer, is_number
from hrc_asp.errors import ConfigurationError, PolicyFileError
from hrc_asp.policies.episode_log import EpisodeLogger, EpisodeRecord
from hrc_asp.policies.saved import write_policy_json

EnvFactory = Callable[[], gym.Env]


def describe_space(space: gym.Space | None) -> str:
    """A short name of a space for messages: ``Discrete(9)``, ``Box of shape (47,)``."""
    if isinstance(space, gym.spaces.Discrete):
        return f"Discrete({int(space.n)})"
    if space is None or space.shape is None:
        return type(space).__name__
    return f"{type(space).__name__} of shape {tuple(space.shape)}"


def space_mismatch(expected: gym.Space | None, given: gym.Space | None, what: str
                   ) -> str | None:
    """Why a policy made for ``expected`` cannot take ``given`` (None: it can, or unknown)."""
    if expected is None or given is None or expected == given:
        return None
    detail = "" if describe_space(expected) != describe_space(given) else \
        " (same shape, other values)"
    return (f"made for {what}s {describe_space(expected)}, the environment has "
            f"{describe_space(given)}{detail}")


def check_fit(where: str, mismatch: str | None) -> None:
    """Raise :class:`PolicyFileError` for a :func:`space_mismatch` (nothing for None)."""
    if mismatch:
        raise PolicyFileError(f"{where}: the policy does not fit this environment ({mismatch}; "
                              "a policy for another problem or other environment options?)")


class Progress(Protocol):
    def update(self, n: int = 1) -> Any: ...


class Policy(ABC):
    """A trained (or fixed) policy: picks an action for an observation and its action mask."""

    algorithm: ClassVar[str]  # the registry name (SB3Policy sets it per instance)
    #: The folder it was loaded from (set by ``load_policy``), for messages.
    source: Path | None = None
    #: What it was trained on, as ``policy.json`` records it (None: not recorded).
    trained_on: dict[str, Any] | None = None

    @abstractmethod
    def act(self, observation: Any, action_mask: np.ndarray) -> int:
        """The action to take (greedy: no exploration)."""

    def expected_spaces(self) -> tuple[gym.Space | None, gym.Space | None]:
        """The observation and action spaces the policy was made for (None: not known)."""
        return None, None

    def check_spaces(self, observation_space: gym.Space | None,
                     action_space: gym.Space | None) -> None:
        """Raise :class:`PolicyFileError` if the policy cannot act in spaces like these."""
        observation, action = self.expected_spaces()
        where = str(self.source) if self.source is not None else f"{self.algorithm} policy"
        check_fit(where, space_mismatch(observation, observation_space, "observation")
                  or space_mismatch(action, action_space, "action"))

    def save(self, folder: str | Path, *, trained_on: dict[str, Any] | None = None) -> Path:
        """Write the policy to ``folder`` (created) in the layout of
        :mod:`hrc_asp.policies.saved`; return the folder.

        :param trained_on: what the policy was trained on (JSON data), recorded in
            ``policy.json``; by default what it was loaded with, if anything.
        """
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        fields = self._save_model(folder)
        return write_policy_json(folder, self.algorithm, fields,
                                 self.trained_on if trained_on is None else trained_on)

    def _save_model(self, folder: Path) -> dict[str, Any]:
        """Write model files; return what :meth:`_load_model` needs back (JSON-serializable)."""
        return {}

    @classmethod
    def _load_model(cls, folder: Path, meta: dict[str, Any]) -> Policy:
        """The policy saved in ``folder``; ``meta`` is its ``policy.json``, untrusted: read
        only data from the folder (no pickles, no imports named in a file)."""
        raise NotImplementedError


@dataclass
class TrainResult:
    """What a learner returns: the policy, the episode log and the settings used."""

    algorithm: str
    policy: Policy
    records: list[EpisodeRecord]
    hyperparameters: dict[str, Any] = field(default_factory=dict)
    #: What the learner came to believe of the problem, where it can say (the model-based
    #: learner: the preference rules it holds, see ``_Belief.report``); empty otherwise.
    belief: dict[str, Any] = field(default_factory=dict)


def merge_hyperparameters(name: str, defaults: dict[str, Any],
                          given: dict[str, Any] | None) -> dict[str, Any]:
    """``defaults`` with ``given`` merged over them; an unknown key, or a value whose type is
    not its default's, raises, naming it."""
    merged = {**defaults, **(given or {})}
    unknown = sorted(set(merged) - set(defaults))
    if unknown:
        raise ConfigurationError(f"unknown {name} hyperparameter {unknown[0]!r} "
                                 f"(known: {', '.join(defaults)})")
    for key, value in (given or {}).items():
        check_hyperparameter_type(name, key, value, defaults[key])
    return merged


def check_hyperparameter_type(name: str, key: str, value: object, default: object) -> None:
    """Refuse a hyperparameter whose type is not its default's (an integer may stand for a
    float; a default of None takes anything), so a typo fails before any training."""
    if default is None:
        return
    if is_flag(default) or is_flag(value):
        ok = is_flag(value) and is_flag(default)
    elif isinstance(default, int):
        ok = is_integer(value)
    elif isinstance(default, float):
        ok = is_number(value)
    elif isinstance(default, list | tuple):
        ok = isinstance(value, list | tuple)
    else:
        ok = isinstance(value, type(default))
    if not ok:
        raise ConfigurationError(f"{name} hyperparameter {key!r} must be of the type of its "
                                 f"default {default!r} ({type(default).__name__}), got {value!r} "
                                 f"({type(value).__name__})")


def logged_env(env_factory: EnvFactory, episodes: int) -> EpisodeLogger:
    """The environment every learner uses: the factory's, inside the shared logger."""
    return EpisodeLogger(env_factory(), budget=check_integer(episodes, "episodes", 1))


def rollout(policy: Policy, env: gym.Env, seed: int | None = None) -> dict[str, Any]:
    """Run one greedy episode; return the final info (times, unwanted) with the episode's
    ``sequence`` of task ids."""
    observation, info = env.reset(seed=seed)
    while True:
        action = policy.act(observation, info["action_mask"])
        observation, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            return {**info, "sequence": env.unwrapped.sequence()}


__all__ = [
    "EnvFactory",
    "Policy",
    "Progress",
    "TrainResult",
    "check_fit",
    "describe_space",
    "logged_env",
    "merge_hyperparameters",
    "rollout",
    "space_mismatch",
]
