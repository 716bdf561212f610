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

from collections.abc import Mapping
from typing import Any, ClassVar

import torch as th

from hrc_asp.policies.actor_critic import MaskedActorCritic, learn_masked_actor_critic
from hrc_asp.policies.base import Progress, TrainResult
from hrc_asp.policies.sb3_policy import SB3Policy
from hrc_asp.policies.telemetry import Telemetry


def a2c_model_kwargs(hp: Mapping[str, Any]) -> dict[str, Any]:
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


class A2C(MaskedActorCritic):
    """A2C with action masks: ``MaskablePPO`` configured to perform the A2C update."""

    name: ClassVar[str] = "a2c"
    version: ClassVar[int] = 2
    # How these were chosen: airplane, deterministic setting, 10 000 episodes, one CPU thread;
    # metric = mean over seeds of the last 100 episodes' deterministic time (exact optimum
    # 67.0), and cumulative unwanted sequences. They were chosen by hand that way (0.1 -> 0 over
    # 80 % of the run: 67.008 on seeds 0-8, 256 unwanted a seed); the search is now an Optuna
    # study over the [search] table of hyperparameters/a2c.toml, which reproduces with
    #   hrc-asp tune a2c --episodes 10000 --seeds 0-2 --trials 20 --out docs/tuning/a2c
    # Its record is docs/tuning/a2c/ (study.log, trials.csv, best.toml, README.md). Its best
    # trial (learning_rate 1.7e-3, n_steps 16, ent_coef 0.073 over 86 %) ends on 67.0 on seeds
    # 0-2 and 67.002 on held-out seeds 3-7 with 178 unwanted a seed, where these values give
    # 67.012 and 255; they are kept because the study results in docs/ were made with them.
    #
    # Without an entropy bonus every seed settles on 68.0 t.u. within ~1000 episodes, on
    # 8 1 2 4 5 3 6 7 and its neighbours: the four wanted optima start 7 1, but from the start
    # state a near-uniform policy that does 7 first follows it with 8 half the time, which the
    # default preferences call unwanted (-1), so the policy gradient leaves "7 first" early and
    # never comes back (a lower learning rate does not help: the initial gradient points that
    # way). An entropy bonus that keeps exploring and then decays to 0 (so the last episodes
    # are greedy-like) finds 7 1 {4 8|8 4} 5 2 {3 6|6 3} on every seed tried; the study agrees
    # (a bonus of 0.05 or more, decaying over 72-86 % of the run, with n_steps 16) and finds
    # that small bonuses (0.016-0.03) settle on 68.0 or 67.67 as no bonus does. n_steps = 32 is
    # four whole episodes, so rollouts end with an episode (plain Monte Carlo returns with
    # gae_lambda = 1). The rest are SB3's A2C defaults (which have n_steps 5 and no entropy
    # bonus).
    defaults: ClassVar[dict[str, Any]] = {
        "learning_rate": 7e-4,
        "n_steps": 32,  # rollout length: one update per rollout
        "gamma": 0.99,
        "gae_lambda": 1.0,  # A2C: plain n-step returns bootstrapped from the critic
        "ent_coef": 0.1,  # entropy bonus at the start ...
        "ent_coef_final": 0.0,  # ... decaying linearly to this (None: constant ent_coef) ...
        "ent_decay_fraction": 0.8,  # ... over this fraction of the episodes
        "vf_coef": 0.5,
        "max_grad_norm": 0.5,
        "rms_prop_alpha": 0.99,
        "rms_prop_eps": 1e-5,
        "net_arch": [64, 64],  # hidden layers, separate for actor and critic
        "activation_fn": "tanh",
        "ortho_init": True,
    }

    def _learn(self, budget: int, progress: Progress | None,
               telemetry: Telemetry | None) -> TrainResult:
        hp = self.hyperparameters
        model, records = learn_masked_actor_critic("a2c", a2c_model_kwargs(hp), hp,
                                                   self.env_factory, self.seed, budget,
                                                   progress, telemetry)
        return TrainResult("a2c", SB3Policy(model, "a2c"), records, hp)
