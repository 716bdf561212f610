"""Learning algorithms behind one trainer interface (see :mod:`hrc_asp.policies.base`).

``ALGORITHMS`` maps a name to an :class:`Algorithm`: its trainer, how the environment treats
invalid actions for it (masked learners run under ``"raise"``, so a single invalid action
would stop the run), and its saved-policy class. Trainers are imported on first use, so
``import hrc_asp`` stays light.
"""

from __future__ import annotations

import importlib
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from hrc_asp.errors import ConfigurationError, PolicyFileError
from hrc_asp.policies.base import Policy, TrainResult, merge_hyperparameters, rollout
from hrc_asp.policies.episode_log import EpisodeLogger, EpisodeRecord
from hrc_asp.policies.saved import POLICY_FILE, TRAINED_ON, one_line, read_policy_json
from hrc_asp.policies.search_space import Dimension, parse_search_space


@dataclass(frozen=True)
class Algorithm:
    """One trainable algorithm: where its trainer and policy class live, how it meets masks."""

    name: str
    module: str
    trainer: str
    policy_class: str
    invalid_action: str  # the environment's invalid_action mode for this learner
    description: str
    #: The trainer's code version, part of every trial signature: bump when a change alters the
    #: trainer's numbers, so that results made before it are rerun.
    version: int
    defaults: str | None = None  # the trainer module's dict of default hyperparameters

    def load_trainer(self) -> Any:
        return getattr(importlib.import_module(self.module), self.trainer)

    def load_policy_class(self) -> type[Policy]:
        return getattr(importlib.import_module(self.module), self.policy_class)

    def hyperparameters(self) -> dict[str, Any]:
        """The study's hyperparameters (``hyperparameters/<name>.toml``, table ``[params]``;
        its ``[search]`` table is for ``hrc-asp tune`` only, see :meth:`search_space`)."""
        path = resources.files("hrc_asp.policies") / "hyperparameters" / f"{self.name}.toml"
        if not path.is_file():
            return {}
        return dict(tomllib.loads(path.read_text(encoding="utf-8")).get("params", {}))

    def has_search_space(self) -> bool:
        """Whether the shipped hyperparameter file has a ``[search]`` table (read, not
        checked: that needs the trainer, see :meth:`search_space`)."""
        path = resources.files("hrc_asp.policies") / "hyperparameters" / f"{self.name}.toml"
        return path.is_file() and "search" in tomllib.loads(path.read_text(encoding="utf-8"))

    def search_space(self, file: str | Path | None = None) -> tuple[Dimension, ...]:
        """The hyperparameters ``hrc-asp tune`` searches: the ``[search]`` table of ``file``
        (default: the shipped ``hyperparameters/<name>.toml``), checked against the trainer's
        defaults; empty when there is none. A malformed one raises
        :class:`~hrc_asp.errors.ConfigurationError`, naming the file and the key."""
        if file is None:
            path: Any = resources.files("hrc_asp.policies") / "hyperparameters" / \
                f"{self.name}.toml"
            where = f"hyperparameters/{self.name}.toml"
            if not path.is_file():
                return ()
        else:
            path, where = Path(file), str(file)
        try:
            document = tomllib.loads(path.read_text(encoding="utf-8"))
        except tomllib.TOMLDecodeError as exc:
            raise ConfigurationError(f"{where}: not valid TOML ({exc})") from None
        table = document.get("search")
        if table is None:
            return ()
        return parse_search_space(where, self.name, table, self.merged_hyperparameters())

    def merged_hyperparameters(self, given: dict[str, Any] | None = None) -> dict[str, Any]:
        """What the trainer runs with: its defaults, ``given`` over them (unknown keys raise)."""
        if self.defaults is None:  # a trainer without hyperparameters
            return dict(given or {})
        defaults = getattr(importlib.import_module(self.module), self.defaults)
        return merge_hyperparameters(self.name, defaults, given)


_P = "hrc_asp.policies."
ALGORITHMS: dict[str, Algorithm] = {a.name: a for a in (
    Algorithm("qlearning", _P + "qlearning", "train_qlearning", "QTablePolicy", "raise",
              "tabular Q-Learning (eq. 5), masked", version=2, defaults="DEFAULTS"),
    Algorithm("dqn", _P + "dqn", "train_dqn", "SB3Policy", "raise",
              "Stable-Baselines3 DQN, masked selection, exploration and target max",
              version=2, defaults="DEFAULTS"),
    Algorithm("a2c", _P + "a2c", "train_a2c", "SB3Policy", "raise",
              "A2C with action masks (sb3-contrib MaskablePPO configured as A2C)",
              version=2, defaults="A2C_DEFAULTS"),
    Algorithm("ppo", _P + "ppo", "train_ppo", "SB3Policy", "raise",
              "sb3-contrib MaskablePPO", version=2, defaults="PPO_DEFAULTS"),
    Algorithm("rainbow", _P + "rainbow.training", "train_rainbow", "SB3Policy", "penalize",
              "Rainbow (all six parts), unmasked, invalid actions penalized, as in the paper",
              version=2, defaults="DEFAULTS"),
    Algorithm("rainbow-masked", _P + "rainbow.training", "train_rainbow_masked", "SB3Policy",
              "raise", "Rainbow with action masks", version=2, defaults="DEFAULTS"),
    Algorithm("model-based", _P + "model_based", "train_model_based", "ModelBasedPolicy",
              "raise", "Thompson sampling on a learned time model and preference belief, "
              "planned by DP", version=1, defaults="DEFAULTS"),
    Algorithm("random", _P + "baselines", "train_random", "RandomPolicy", "raise",
              "uniformly random valid action", version=2),
    Algorithm("greedy", _P + "baselines", "train_greedy", "GreedyPolicy", "raise",
              "quickest valid task next", version=2),
)}

PAPER_ALGORITHMS = ("qlearning", "dqn", "a2c", "rainbow")

#: Saved-policy classes of team learners whose policies no single-agent algorithm reads, by
#: the name their ``policy.json`` records (``module:Class``, imported on first use).
TEAM_POLICY_CLASSES = {"robot-greedy": _P + "team.baselines:GreedyRobotPolicy"}


def _policy_class(name: str) -> type[Policy]:
    """The saved-policy class of the algorithm called ``name`` (a clear error if unknown)."""
    target = TEAM_POLICY_CLASSES.get(name)
    if target is None:
        return get_algorithm(name).load_policy_class()
    module, _, cls = target.partition(":")
    return getattr(importlib.import_module(module), cls)


def get_algorithm(name: str) -> Algorithm:
    """The algorithm called ``name``; a clear error naming the known ones otherwise."""
    try:
        return ALGORITHMS[name]
    except KeyError:
        raise ConfigurationError(f"unknown algorithm {name!r} (known: {', '.join(ALGORITHMS)})"
                                 ) from None


def load_policy(folder: str | Path, *, observation_space: Any = None,
                action_space: Any = None) -> Policy:
    """Load a policy saved with :meth:`Policy.save` (single-agent or human-robot; see
    :mod:`hrc_asp.policies.saved`); with spaces given, check it can act there. What it was
    trained on, if recorded, is its ``trained_on``.

    A policy folder is data: only JSON, tensors (``weights_only``) and NumPy arrays are read,
    and only registered classes are built. A broken or foreign folder, or one made for other
    spaces, raises :class:`~hrc_asp.errors.PolicyFileError` (a ``ValueError``) naming it.
    """
    folder = Path(folder)
    meta_path = folder / POLICY_FILE
    meta = read_policy_json(folder)
    name = meta["algorithm"]
    try:
        policy_class = _policy_class(name)
    except ConfigurationError as exc:
        raise PolicyFileError(f"{meta_path}: {exc}") from None
    try:
        policy = policy_class._load_model(folder, meta)
    except PolicyFileError:
        raise
    except Exception as exc:  # a policy class's reader meeting a malformed file
        raise PolicyFileError(f"{folder}: cannot load the {name} policy "
                              f"({type(exc).__name__}: {one_line(exc)})") from None
    policy.source = folder
    policy.trained_on = meta.get(TRAINED_ON)
    policy.check_spaces(observation_space, action_space)
    return policy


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
