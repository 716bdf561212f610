"""PPO with action masks: sb3-contrib's ``MaskablePPO`` (clipped PPO), a modern reference.

It shares the policy network, the entropy schedule and the learn loop with A2C
(:mod:`hrc_asp.policies.actor_critic`); only its arguments differ.
"""

from __future__ import annotations

from typing import Any

from hrc_asp.policies.actor_critic import (
    actor_critic_hyperparameters,
    learn_masked_actor_critic,
)
from hrc_asp.policies.base import EnvFactory, Progress, TrainResult
from hrc_asp.policies.sb3_policy import SB3Policy
from hrc_asp.policies.telemetry import Telemetry

# Defaults (sb3-contrib's MaskablePPO), overridden by hyperparameters/ppo.toml (the study's
# choice) and then by the caller's dict.
PPO_DEFAULTS: dict[str, Any] = {
    "learning_rate": 3e-4,
    "n_steps": 2048,
    "batch_size": 64,
    "n_epochs": 10,
    "gamma": 0.99,
    "gae_lambda": 0.95,
    "clip_range": 0.2,
    "normalize_advantage": True,
    "ent_coef": 0.0,
    "ent_coef_final": None,  # entropy coefficient decaying linearly to this (None: constant)
    "ent_decay_fraction": 1.0,  # ... over this fraction of the episodes
    "vf_coef": 0.5,
    "max_grad_norm": 0.5,
    "target_kl": None,
    "net_arch": [64, 64],
    "activation_fn": "tanh",
    "ortho_init": True,
}

#: The hyperparameters passed to ``MaskablePPO`` as they are.
_MODEL_KEYS = ("learning_rate", "n_steps", "batch_size", "n_epochs", "gamma", "gae_lambda",
               "clip_range", "normalize_advantage", "ent_coef", "vf_coef", "max_grad_norm",
               "target_kl")


def train_ppo(env_factory: EnvFactory, seed: int, episodes: int,
              hyperparameters: dict[str, Any] | None = None,
              progress: Progress | None = None, *,
              telemetry: Telemetry | None = None) -> TrainResult:
    """sb3-contrib ``MaskablePPO`` (clipped PPO with action masks), a modern reference."""
    hp = actor_critic_hyperparameters("PPO", PPO_DEFAULTS, hyperparameters)
    kwargs = {key: hp[key] for key in _MODEL_KEYS}
    model, records = learn_masked_actor_critic("ppo", kwargs, hp, env_factory, seed, episodes,
                                               progress, telemetry)
    return TrainResult("ppo", SB3Policy(model, "ppo"), records, hp)
