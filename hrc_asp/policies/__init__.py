"""Learning algorithms behind one trainer interface (see :mod:`hrc_asp.policies.base`).

``ALGORITHMS`` maps a name to an :class:`Algorithm`: its trainer, how the environment treats
invalid actions for it (masked learners run under ``"raise"``, so a single invalid action
would stop the run), and its saved-policy class. Trainers are imported on first use, so
``import hrc_asp`` stays light.
"""

from __future__ import annotations

import importlib
import json
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from hrc_asp.policies.base import POLICY_FILE, Policy, TrainResult, rollout
from hrc_asp.policies.episode_log import EpisodeLogger, EpisodeRecord


@dataclass(frozen=True)
class Algorithm:
    """One trainable algorithm: where its trainer and policy class live, how it meets masks."""

    name: str
    module: str
    trainer: str
    policy_class: str
    invalid_action: str  # the environment's invalid_action mode for this learner
    description: str

    def load_trainer(self) -> Any:
        return getattr(importlib.import_module(self.module), self.trainer)

    def load_policy_class(self) -> type[Policy]:
        return getattr(importlib.import_module(self.module), self.policy_class)

    def hyperparameters(self) -> dict[str, Any]:
        """The study's hyperparameters (``hyperparameters/<name>.toml``, table ``[params]``)."""
        path = resources.files("hrc_asp.policies") / "hyperparameters" / f"{self.name}.toml"
        if not path.is_file():
            return {}
        return dict(tomllib.loads(path.read_text(encoding="utf-8")).get("params", {}))


_P = "hrc_asp.policies."
ALGORITHMS: dict[str, Algorithm] = {a.name: a for a in (
    Algorithm("qlearning", _P + "qlearning", "train_qlearning", "QTablePolicy", "raise",
              "tabular Q-Learning (eq. 5), masked"),
    Algorithm("dqn", _P + "dqn", "train_dqn", "SB3Policy", "raise",
              "Stable-Baselines3 DQN, masked selection, exploration and target max"),
    Algorithm("a2c", _P + "a2c", "train_a2c", "SB3Policy", "raise",
              "A2C with action masks (sb3-contrib MaskablePPO configured as A2C)"),
    Algorithm("ppo", _P + "a2c", "train_ppo", "SB3Policy", "raise",
              "sb3-contrib MaskablePPO"),
    Algorithm("rainbow", _P + "rainbow", "train_rainbow", "SB3Policy", "penalize",
              "Rainbow (all six parts), unmasked, invalid actions penalized, as in the paper"),
    Algorithm("rainbow-masked", _P + "rainbow", "train_rainbow_masked", "SB3Policy", "raise",
              "Rainbow with action masks"),
    Algorithm("random", _P + "baselines", "train_random", "RandomPolicy", "raise",
              "uniformly random valid action"),
    Algorithm("greedy", _P + "baselines", "train_greedy", "GreedyPolicy", "raise",
              "quickest valid task next"),
)}

PAPER_ALGORITHMS = ("qlearning", "dqn", "a2c", "rainbow")


def get_algorithm(name: str) -> Algorithm:
    """The algorithm called ``name``; a clear error naming the known ones otherwise."""
    try:
        return ALGORITHMS[name]
    except KeyError:
        raise ValueError(f"unknown algorithm {name!r} (known: {', '.join(ALGORITHMS)})") from None


def load_policy(folder: str | Path) -> Policy:
    """Load a policy saved with :meth:`Policy.save`."""
    folder = Path(folder)
    meta_path = folder / POLICY_FILE
    if not meta_path.is_file():
        raise ValueError(f"{folder}: not a saved policy (no {POLICY_FILE})")
    meta = json.loads(meta_path.read_text())
    algorithm = get_algorithm(meta.get("algorithm", "?"))
    return algorithm.load_policy_class()._load_model(folder, meta)


__all__ = [
    "ALGORITHMS",
    "PAPER_ALGORITHMS",
    "Algorithm",
    "EpisodeLogger",
    "EpisodeRecord",
    "Policy",
    "TrainResult",
    "get_algorithm",
    "load_policy",
    "rollout",
]
