"""PPO with action masks: sb3-contrib's ``MaskablePPO`` (clipped PPO), a modern reference.

It shares the policy network, the entropy schedule and the learn loop with A2C
(:mod:`hrc_asp.policies.actor_critic`); only its arguments differ.
"""

from __future__ import annotations

from typing import Any, ClassVar

from hrc_asp.policies.actor_critic import MaskedActorCritic, learn_masked_actor_critic
from hrc_asp.policies.base import Progress, TrainResult
from hrc_asp.policies.sb3_policy import SB3Policy
from hrc_asp.policies.telemetry import Telemetry

#: The hyperparameters passed to ``MaskablePPO`` as they are.
_MODEL_KEYS = ("learning_rate", "n_steps", "batch_size", "n_epochs", "gamma", "gae_lambda",
               "clip_range", "normalize_advantage", "ent_coef", "vf_coef", "max_grad_norm",
               "target_kl")


class PPO(MaskedActorCritic):
    """sb3-contrib ``MaskablePPO`` (clipped PPO with action masks), a modern reference."""

    name: ClassVar[str] = "ppo"
    version: ClassVar[int] = 2
    # A modern reference beside the paper's algorithms, so it keeps sb3-contrib MaskablePPO's
    # defaults; nothing was tuned. Checked on the airplane, deterministic setting, 10 000
    # episodes, seeds 0-2, one CPU thread:
    #   last-100 deterministic time 67.890 +- 0.678 (68.000, 68.660, 67.010; optimum 67.0),
    #   cumulative unwanted 177 +- 18, about 38 s a trial.
    # Like A2C without an entropy bonus it mostly settles near 68.0 (8 1 2 4 5 ... 7); it
    # accepts the same entropy schedule as A2C (ent_coef, ent_coef_final, ent_decay_fraction)
    # for anyone who wants to give it the same exploration. The [search] table of
    # hyperparameters/ppo.toml is what `hrc-asp tune ppo` searches; no study has been run yet.
    defaults: ClassVar[dict[str, Any]] = {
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

    def _learn(self, budget: int, progress: Progress | None,
               telemetry: Telemetry | None) -> TrainResult:
        hp = self.hyperparameters
        kwargs = {key: hp[key] for key in _MODEL_KEYS}
        model, records = learn_masked_actor_critic("ppo", kwargs, hp, self.env_factory,
                                                   self.seed, budget, progress, telemetry)
        return TrainResult("ppo", SB3Policy(model, "ppo"), records, hp)
