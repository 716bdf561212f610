"""Saved policies of Stable-Baselines3 (and sb3-contrib) models."""

from __future__ import annotations

import importlib
import inspect
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm

from hrc_asp.policies.base import Policy


class SB3Policy(Policy):
    """A trained Stable-Baselines3 model as a :class:`Policy` (greedy actions).

    Models whose ``predict`` takes ``action_masks`` (sb3-contrib's maskable algorithms) get the
    mask passed in; the others (DQN variants here) compute it from the observation themselves.
    """

    algorithm = "sb3"  # replaced per instance by the registry name

    def __init__(self, model: BaseAlgorithm, algorithm: str) -> None:
        self.model = model
        self.algorithm = algorithm  # type: ignore[misc]
        self._takes_masks = "action_masks" in inspect.signature(model.predict).parameters

    def act(self, observation: Any, action_mask: np.ndarray) -> int:
        if self._takes_masks:
            action, _ = self.model.predict(observation, deterministic=True,
                                           action_masks=action_mask)
        else:
            action, _ = self.model.predict(observation, deterministic=True)
        return int(action)

    def _save_model(self, folder: Path) -> dict[str, Any]:
        self.model.save(folder / "model.zip")
        cls = type(self.model)
        return {"model": "model.zip", "model_class": f"{cls.__module__}:{cls.__qualname__}"}

    @classmethod
    def _load_model(cls, folder: Path, meta: dict[str, Any]) -> Policy:
        module, _, name = meta["model_class"].partition(":")
        model_class = getattr(importlib.import_module(module), name)
        return cls(model_class.load(folder / meta["model"], device="cpu"), meta["algorithm"])
