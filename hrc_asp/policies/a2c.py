"""A2C with action masks, on sb3-contrib's ``MaskablePPO``.

No maintained library ships a *maskable* A2C: Stable-Baselines3's ``A2C`` takes no masks and
sb3-contrib masks only PPO. The A2C update, though, is PPO's update with one full-batch
gradient step per rollout: with ``n_epochs=1`` and ``batch_size = n_steps`` the rollout is one
batch, the new policy *is* the old one when the loss is evaluated, so the probability ratio is
1 (to float rounding), clipping never acts and the gradient of ``min(r A, clip(r) A)`` is
``A grad log pi``, A2C's policy gradient. With A2C's other settings (no advantage
normalization, RMSprop with ``alpha=0.99, eps=1e-5``, ``gae_lambda=1``: plain n-step returns,
no value clipping, no ``target_kl``) ``MaskablePPO`` performs SB3's A2C update, with masks;
``tests/test_dqn_a2c.py`` checks gradients and parameters after one update against SB3's
``A2C`` from the same weights and data (the critic's agree bit for bit, the actor's to 3e-8).

The policy network, the entropy schedule and the learn loop are PPO's too
(:mod:`hrc_asp.policies.actor_critic`).
"""

from __future__ import annotations

from typing import Any

import torch as th

from hrc_asp.policies.actor_critic import (
    actor_critic_hyperparameters,
    learn_masked_actor_critic,
)
from hrc_asp.policies.base import EnvFactory, Progress, TrainResult
from hrc_asp.policies.sb3_policy import SB3Policy
from hrc_asp.policies.telemetry import Telemetry

# Defaults (SB3's A2C), overridden by hyperparameters/a2c.toml (the study's choice) and then by
# the caller's dict.
A2C_DEFAULTS: dict[str, Any] = {
    "learning_rate": 7e-4,
    "n_steps": 5,  # rollout length: one update per rollout
    "gamma": 0.99,
    "gae_lambda": 1.0,  # A2C: plain n-step returns bootstrapped from the critic
    "ent_coef": 0.0,  # entropy bonus at the start ...
    "ent_coef_final": None,  # ... decaying linearly to this (None: constant ent_coef) ...
    "ent_decay_fraction": 1.0,  # ... over this fraction of the episodes
    "vf_coef": 0.5,
    "max_grad_norm": 0.5,
    "rms_prop_alpha": 0.99,
    "rms_prop_eps": 1e-5,
    "net_arch": [64, 64],  # hidden layers, separate for actor and critic
    "activation_fn": "tanh",
    "ortho_init": True,
}


def a2c_model_kwargs(hp: dict[str, Any]) -> dict[str, Any]:
    """``MaskablePPO`` arguments that make it A2C (see the module docstring)."""
    n_steps = int(hp["n_steps"])
    return {
        "learning_rate": float(hp["learning_rate"]),
        "n_steps": n_steps,
        "batch_size": n_steps,  # one environment: the whole rollout is one batch
        "n_epochs": 1,
        "gamma": float(hp["gamma"]),
        "gae_lambda": float(hp["gae_lambda"]),
        "clip_range": 0.2,  # never acts: the ratio is 1 at the only gradient step
        "clip_range_vf": None,
        "normalize_advantage": False,
        "ent_coef": float(hp["ent_coef"]),
        "vf_coef": float(hp["vf_coef"]),
        "max_grad_norm": float(hp["max_grad_norm"]),
        "target_kl": None,
        "policy_kwargs": {
            "optimizer_class": th.optim.RMSprop,
            "optimizer_kwargs": {"alpha": float(hp["rms_prop_alpha"]),
                                 "eps": float(hp["rms_prop_eps"]), "weight_decay": 0},
        },
    }


def train_a2c(env_factory: EnvFactory, seed: int, episodes: int,
              hyperparameters: dict[str, Any] | None = None,
              progress: Progress | None = None, *,
              telemetry: Telemetry | None = None) -> TrainResult:
    """A2C with action masks: ``MaskablePPO`` configured to perform the A2C update."""
    hp = actor_critic_hyperparameters("A2C", A2C_DEFAULTS, hyperparameters)
    model, records = learn_masked_actor_critic("a2c", a2c_model_kwargs(hp), hp, env_factory,
                                               seed, episodes, progress, telemetry)
    return TrainResult("a2c", SB3Policy(model, "a2c"), records, hp)
