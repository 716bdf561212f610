"""The one interface every algorithm trains through, and saved policies.

A trainer is ``train(env_factory, seed, episodes, hyperparameters, progress=None)``: it builds
the environment with ``env_factory()``, wraps it in the shared
:class:`~hrc_asp.policies.episode_log.EpisodeLogger`, trains for exactly ``episodes``
episodes and returns a :class:`TrainResult` (the policy and the logger's records).
"""

from __future__ import annotations

import json
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Protocol

import gymnasium as gym
import numpy as np

from hrc_asp.policies.episode_log import EpisodeLogger, EpisodeRecord

EnvFactory = Callable[[], gym.Env]
POLICY_FILE = "policy.json"


class Progress(Protocol):
    def update(self, n: int = 1) -> Any: ...


class Policy(ABC):
    """A trained (or fixed) policy: picks an action for an observation and its action mask."""

    algorithm: ClassVar[str]  # the registry name (SB3Policy sets it per instance)

    @abstractmethod
    def act(self, observation: Any, action_mask: np.ndarray) -> int:
        """The action to take (greedy: no exploration)."""

    def save(self, folder: str | Path) -> Path:
        """Write the policy to ``folder`` (created); return the folder."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        meta = {"algorithm": self.algorithm, **self._save_model(folder)}
        (folder / POLICY_FILE).write_text(json.dumps(meta, indent=2) + "\n")
        return folder

    def _save_model(self, folder: Path) -> dict[str, Any]:
        """Write model files; return what :meth:`_load_model` needs back (JSON-serializable)."""
        return {}

    @classmethod
    def _load_model(cls, folder: Path, meta: dict[str, Any]) -> Policy:
        raise NotImplementedError


@dataclass
class TrainResult:
    """What a trainer returns: the policy, the episode log and the settings used."""

    algorithm: str
    policy: Policy
    records: list[EpisodeRecord]
    hyperparameters: dict[str, Any] = field(default_factory=dict)


Trainer = Callable[..., TrainResult]


def merge_hyperparameters(name: str, defaults: dict[str, Any],
                          given: dict[str, Any] | None) -> dict[str, Any]:
    """``defaults`` with ``given`` merged over them; an unknown key raises, naming it."""
    merged = {**defaults, **(given or {})}
    unknown = sorted(set(merged) - set(defaults))
    if unknown:
        raise ValueError(f"unknown {name} hyperparameter {unknown[0]!r} "
                         f"(known: {', '.join(defaults)})")
    return merged


def logged_env(env_factory: EnvFactory, episodes: int) -> EpisodeLogger:
    """The environment every trainer uses: the factory's, inside the shared logger."""
    if not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be a positive integer, got {episodes!r}")
    return EpisodeLogger(env_factory(), budget=episodes)


def rollout(policy: Policy, env: gym.Env, seed: int | None = None) -> dict[str, Any]:
    """Run one greedy episode; return the final info (sequence, times, unwanted)."""
    observation, info = env.reset(seed=seed)
    while True:
        action = policy.act(observation, info["action_mask"])
        observation, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            return info
