"""What A2C and PPO share: the masked actor-critic policy, the entropy schedule, the learn loop.

Both learners are sb3-contrib's ``MaskablePPO`` (:mod:`hrc_asp.policies.a2c` says how it
performs the A2C update); they differ only in the arguments they give it.

:class:`MaskedActorCriticPolicy` is sb3-contrib's ``MaskableActorCriticPolicy`` computing the
same function with less overhead per environment step (a trial is 80 000 single steps, so
per-step overhead dominates): the ``MultiDiscrete`` one-hot encoding in one ``scatter``, and
the rollout-time forward pass in NumPy on views of the weights
(:mod:`hrc_asp.policies.fast_path`). Gradient steps run in PyTorch.

Both learners accept a linearly decaying entropy coefficient (``ent_coef`` to
``ent_coef_final`` over ``ent_decay_fraction`` of the episodes, :class:`EntropySchedule`),
which A2C's defaults use (:class:`~hrc_asp.policies.a2c.A2C` says why).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
import torch as th
from gymnasium import spaces
from sb3_contrib import MaskablePPO
from sb3_contrib.common.maskable.policies import MaskableActorCriticPolicy
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.vec_env import DummyVecEnv

from hrc_asp.errors import ConfigurationError
from hrc_asp.policies.base import EnvFactory, Policy, Progress, logged_env
from hrc_asp.policies.callbacks import EpisodeBudgetCallback
from hrc_asp.policies.episode_log import EpisodeLogger, EpisodeRecord
from hrc_asp.policies.fast_path import NumpyMirror, OneHotMultiDiscrete, run_chain
from hrc_asp.policies.sb3_policy import (
    ACTIVATIONS,
    SB3Policy,
    check_activation,
    register_policy_class,
)
from hrc_asp.policies.single_agent import SingleAgentLearner
from hrc_asp.policies.telemetry import Telemetry
from hrc_asp.seeding import trial_seeds

_HUGE_NEG = -1e8  # sb3-contrib's MaskableCategorical logit for a masked action


class MaskedActorCriticPolicy(MaskableActorCriticPolicy):
    """``MaskableActorCriticPolicy`` with a cheaper per-step path; the same function.

    The observation's one-hot encoding is SB3's ``preprocess_obs`` for ``MultiDiscrete``, done
    by :class:`~hrc_asp.policies.fast_path.OneHotMultiDiscrete`. :meth:`forward` (one call per
    environment step while collecting a rollout) evaluates the same networks in NumPy, masks
    the logits with -1e8 as ``MaskableCategorical`` does and samples from the masked softmax;
    values and log-probabilities agree with the parent's to float32 rounding
    (``tests/test_dqn_a2c.py``). Anything else (other spaces, layers, devices, or gradients
    enabled) takes the parent's path.
    """

    def __init__(self, observation_space: spaces.Space, *args: Any, **kwargs: Any) -> None:
        super().__init__(observation_space, *args, **kwargs)
        self._one_hot = OneHotMultiDiscrete(observation_space)
        self._numpy_pi = NumpyMirror.of_chain(self.features_extractor,
                                              self.mlp_extractor.policy_net, self.action_net)
        self._numpy_vf = NumpyMirror.of_chain(self.features_extractor,
                                              self.mlp_extractor.value_net, self.value_net)

    def _fast(self) -> bool:
        return self._one_hot.usable and self.share_features_extractor

    def extract_features(self, obs: Any, features_extractor: Any = None) -> Any:  # type: ignore[override]
        if not self._fast():
            return super().extract_features(obs, features_extractor)
        return (features_extractor or self.features_extractor)(self._one_hot.tensor(obs))

    def get_distribution(self, obs: Any, action_masks: np.ndarray | None = None) -> Any:
        if not self._fast():
            return super().get_distribution(obs, action_masks)
        latent_pi = self.mlp_extractor.forward_actor(self.extract_features(obs))
        distribution = self._get_action_dist_from_latent(latent_pi)
        if action_masks is not None:
            distribution.apply_masking(action_masks)
        return distribution

    def predict_values(self, obs: Any) -> th.Tensor:
        if not self._fast():
            return super().predict_values(obs)
        return self.value_net(self.mlp_extractor.forward_critic(self.extract_features(obs)))

    def set_training_mode(self, mode: bool) -> None:
        if mode != self.training:  # SB3 calls this every rollout; walking the modules costs
            super().set_training_mode(mode)

    def forward(self, obs: th.Tensor, deterministic: bool = False,
                action_masks: np.ndarray | None = None) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """Rollout step: SB3's MaskableActorCriticPolicy.forward, evaluated in NumPy.

        Collecting a rollout runs this once per environment step on a single observation,
        without gradients, where PyTorch's per-call overhead is most of the cost; the weights
        are read through NumPy views (no copy; they follow the optimizer's in-place updates).
        The gradient step (``evaluate_actions``) runs in PyTorch as usual.
        """
        if (th.is_grad_enabled() or not self._fast() or obs.device.type != "cpu"
                or not isinstance(self.action_space, spaces.Discrete)):
            return super().forward(obs, deterministic, action_masks)
        pi_net, vf_net = self._numpy_pi.get(), self._numpy_vf.get()
        if pi_net is None or vf_net is None:
            return super().forward(obs, deterministic, action_masks)
        hot = self._one_hot.hot(obs.numpy())
        values = run_chain(vf_net, hot)
        logits = run_chain(pi_net, hot)
        if action_masks is not None:
            logits = np.where(np.asarray(action_masks, dtype=bool).reshape(logits.shape), logits,
                              np.float32(_HUGE_NEG))
        logits = logits - logits.max(axis=1, keepdims=True)
        weights = np.exp(logits)
        totals = weights.sum(axis=1)
        rows = np.arange(logits.shape[0])
        if deterministic:
            actions = logits.argmax(axis=1)
        else:
            # Inverse-CDF sampling with NumPy's global generator (seeded by SB3's seed); u lies
            # in (0, total], so the pick always has a positive probability (a valid action).
            cdf = np.cumsum(weights, axis=1)
            u = (1.0 - np.random.random(logits.shape[0])) * cdf[:, -1]
            actions = (cdf < u[:, None]).sum(axis=1)
        log_prob = logits[rows, actions] - np.log(totals)
        return th.from_numpy(actions), th.from_numpy(values), th.from_numpy(log_prob)


register_policy_class("MaskedActorCriticPolicy", MaskedActorCriticPolicy)


class EntropySchedule(BaseCallback):
    """Sets the entropy coefficient before each rollout: linear from ``start`` to ``end`` over
    the first ``fraction`` of the episode budget, then ``end`` (like RLlib's
    ``entropy_coeff_schedule``; SB3 takes only a constant)."""

    def __init__(self, logger: EpisodeLogger, start: float, end: float, fraction: float) -> None:
        super().__init__()
        if not 0.0 < fraction <= 1.0:
            raise ConfigurationError(f"ent_decay_fraction must be in (0, 1], got {fraction}")
        self.episode_logger, self.start, self.end, self.fraction = logger, start, end, fraction

    def coefficient(self) -> float:
        budget = self.episode_logger.budget or 1
        done = min(1.0, len(self.episode_logger.records) / (self.fraction * budget))
        return self.start + (self.end - self.start) * done

    def _on_rollout_start(self) -> None:
        self.model.ent_coef = self.coefficient()  # type: ignore[attr-defined]
        self.logger.record("train/ent_coef", self.model.ent_coef)  # type: ignore[attr-defined]

    def _on_step(self) -> bool:
        return True


class MaskedActorCritic(SingleAgentLearner):
    """What the A2C and PPO learners share: an activation function by name, the policy class."""

    policy_class: ClassVar[type[Policy]] = SB3Policy

    @classmethod
    def check_hyperparameters(cls, hyperparameters: Mapping[str, Any]) -> None:
        check_activation(cls.name, hyperparameters["activation_fn"])


def learn_masked_actor_critic(name: str, model_kwargs: dict[str, Any], hp: dict[str, Any],
                              env_factory: EnvFactory, seed: int, episodes: int,
                              progress: Progress | None, telemetry: Telemetry | None = None
                              ) -> tuple[MaskablePPO, list[EpisodeRecord]]:
    """Train ``MaskablePPO`` with :class:`MaskedActorCriticPolicy` for exactly ``episodes``.

    :param name: the algorithm's name (for messages)
    :param model_kwargs: ``MaskablePPO``'s arguments (``policy_kwargs`` merged over the
        network's: ``net_arch``, ``activation_fn`` and ``ortho_init`` of ``hp``)
    :param hp: the merged hyperparameters (:meth:`MaskedActorCritic.merged_hyperparameters`)
    :param telemetry: where SB3's scalars and the episode metrics go (None: nowhere)
    :return: the trained model and the episode records
    """
    env = logged_env(env_factory, episodes)
    # A VecEnv of our own: SB3 then adds no Monitor (the EpisodeLogger does the recording).
    vec_env = DummyVecEnv([lambda: env])
    policy_kwargs = {
        "net_arch": list(hp["net_arch"]),
        "activation_fn": ACTIVATIONS[hp["activation_fn"]],
        "ortho_init": bool(hp["ortho_init"]),
        **model_kwargs.pop("policy_kwargs", {}),
    }
    seeds = trial_seeds(seed)
    model = MaskablePPO(MaskedActorCriticPolicy, vec_env, policy_kwargs=policy_kwargs,
                        seed=seeds.learner, device="cpu", verbose=0, **model_kwargs)
    vec_env.seed(seeds.env)  # SB3 seeded the env with its own seed; give it its own stream
    if telemetry is not None:
        model.set_logger(telemetry.logger)
    # Masked learners take exactly n_tasks steps an episode; one rollout more than the budget
    # lets the episode budget, not the step limit, end training.
    n_tasks = env.unwrapped.problem.n_tasks
    callbacks: list[BaseCallback] = [EpisodeBudgetCallback(env, progress, telemetry)]
    if hp["ent_coef_final"] is not None:
        callbacks.append(EntropySchedule(env, float(hp["ent_coef"]), float(hp["ent_coef_final"]),
                                         float(hp["ent_decay_fraction"])))
    model.learn(total_timesteps=episodes * n_tasks + model.n_steps,
                callback=CallbackList(callbacks))
    if len(env.records) != episodes:
        raise RuntimeError(f"{name}: {len(env.records)} episodes logged, expected {episodes}")
    return model, env.records
