"""A2C and PPO with action masks, both on sb3-contrib's ``MaskablePPO``.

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

Both trainers accept a linearly decaying entropy coefficient (``ent_coef`` to
``ent_coef_final`` over ``ent_decay_fraction`` of the episodes, :class:`EntropySchedule`),
which the study's A2C uses (``hyperparameters/a2c.toml`` says why).

:class:`MaskedActorCriticPolicy` is sb3-contrib's ``MaskableActorCriticPolicy`` computing the
same function with less overhead per environment step (a trial is 80 000 single steps, so
per-step overhead dominates): the ``MultiDiscrete`` one-hot encoding in one ``scatter``, and
the rollout-time forward pass in NumPy on views of the weights. Gradient steps run in PyTorch.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from sb3_contrib import MaskablePPO
from sb3_contrib.common.maskable.policies import MaskableActorCriticPolicy
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.torch_layers import FlattenExtractor
from stable_baselines3.common.vec_env import DummyVecEnv
from torch import nn

from hrc_asp.policies.base import (
    EnvFactory,
    Progress,
    TrainResult,
    logged_env,
    merge_hyperparameters,
)
from hrc_asp.policies.callbacks import EpisodeBudgetCallback
from hrc_asp.policies.episode_log import EpisodeLogger
from hrc_asp.policies.sb3_policy import ACTIVATIONS, SB3Policy, register_policy_class
from hrc_asp.seeding import trial_seeds

_HUGE_NEG = -1e8  # sb3-contrib's MaskableCategorical logit for a masked action


# Defaults (SB3's A2C and sb3-contrib's MaskablePPO), overridden by hyperparameters/<name>.toml
# (the study's choice) and then by the caller's dict.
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
    "ent_coef_final": None,
    "ent_decay_fraction": 1.0,
    "vf_coef": 0.5,
    "max_grad_norm": 0.5,
    "target_kl": None,
    "net_arch": [64, 64],
    "activation_fn": "tanh",
    "ortho_init": True,
}


def numpy_chain(*modules: nn.Module) -> list[tuple[str, Any, Any]] | None:
    """NumPy views of a chain of Linear/Tanh/ReLU modules, or None if it holds anything else.

    The views share memory with the parameters (no copy) and so follow the optimizer's in-place
    updates; rebuild them if a parameter tensor is replaced.
    """
    layers: list[tuple[str, Any, Any]] = []
    for module in modules:
        for layer in module.modules():
            if isinstance(layer, nn.Linear):
                if layer.bias is None:
                    return None
                layers.append(("linear", layer.weight.detach().numpy().T,
                               layer.bias.detach().numpy()))
            elif isinstance(layer, nn.Tanh | nn.ReLU):
                layers.append((type(layer).__name__, None, None))
            elif not isinstance(layer, nn.Sequential | nn.Identity | nn.Flatten | FlattenExtractor):
                return None
    return layers if layers and layers[0][0] == "linear" else None


class NumpyMirror:
    """:func:`numpy_chain` of some modules, rebuilt when their parameters' storage changes.

    ``load_state_dict`` and optimizer steps write in place, so the views stay valid; a move to
    another device changes the storage (and turns the mirror off: ``layers()`` is None).
    """

    def __init__(self, *modules: nn.Module) -> None:
        self.modules = modules
        self.parameters = [p for module in modules for p in module.parameters()]
        self._key: tuple[int, ...] | None = None
        self._layers: list[tuple[str, Any, Any]] | None = None

    def layers(self) -> list[tuple[str, Any, Any]] | None:
        key = tuple(p.data_ptr() for p in self.parameters)
        if key != self._key:
            cpu = all(p.device.type == "cpu" for p in self.parameters)
            self._layers, self._key = (numpy_chain(*self.modules) if cpu else None), key
        return self._layers


def run_chain(layers: list[tuple[str, Any, Any]], hot: np.ndarray) -> np.ndarray:
    """The chain on one-hot features given by their hot columns ``hot`` (batch, digits)."""
    _, weight, bias = layers[0]  # one-hot @ W is the sum of W's rows at the hot columns
    x = weight[hot].sum(axis=1) + bias
    for kind, weight, bias in layers[1:]:
        if kind == "linear":
            x = x @ weight + bias
        elif kind == "Tanh":
            x = np.tanh(x)
        else:
            x = np.maximum(x, 0.0)
    return x


class OneHotMultiDiscrete:
    """SB3's ``preprocess_obs`` one-hot encoding of a 1-D ``MultiDiscrete`` observation, fast.

    Digit ``j`` with value ``v`` sets column ``offsets[j] + v``: one ``scatter`` in PyTorch, or
    the hot columns for :func:`run_chain` in NumPy.
    """

    def __init__(self, space: spaces.Space) -> None:
        self.usable = isinstance(space, spaces.MultiDiscrete) and space.nvec.ndim == 1
        if self.usable:
            nvec = space.nvec.astype(np.int64)
            self.offsets = np.concatenate([[0], np.cumsum(nvec)[:-1]])[None, :]
            self.offsets_tensor = th.as_tensor(self.offsets)
            self.width = int(nvec.sum())

    def tensor(self, obs: th.Tensor) -> th.Tensor:
        index = obs.long().reshape(obs.shape[0], -1) + self.offsets_tensor.to(obs.device)
        out = th.zeros(obs.shape[0], self.width, device=obs.device)
        return out.scatter_(1, index, 1.0)

    def hot(self, obs: np.ndarray) -> np.ndarray:
        return np.asarray(obs).astype(np.int64).reshape(len(obs), -1) + self.offsets


class MaskedActorCriticPolicy(MaskableActorCriticPolicy):
    """``MaskableActorCriticPolicy`` with a cheaper per-step path; the same function.

    The observation's one-hot encoding is SB3's ``preprocess_obs`` for ``MultiDiscrete``, done
    by :class:`OneHotMultiDiscrete`. :meth:`forward` (one call per environment step while
    collecting a rollout) evaluates the same networks in NumPy, masks the logits with -1e8 as
    ``MaskableCategorical`` does and samples from the masked softmax; values and
    log-probabilities agree with the parent's to float32 rounding
    (``tests/test_dqn_a2c.py``). Anything else (other spaces, layers, devices, or gradients
    enabled) takes the parent's path.
    """

    def __init__(self, observation_space: spaces.Space, *args: Any, **kwargs: Any) -> None:
        super().__init__(observation_space, *args, **kwargs)
        self._one_hot = OneHotMultiDiscrete(observation_space)
        self._numpy_pi = NumpyMirror(self.features_extractor, self.mlp_extractor.policy_net,
                                     self.action_net)
        self._numpy_vf = NumpyMirror(self.features_extractor, self.mlp_extractor.value_net,
                                     self.value_net)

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
        pi_net, vf_net = self._numpy_pi.layers(), self._numpy_vf.layers()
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
            raise ValueError(f"ent_decay_fraction must be in (0, 1], got {fraction}")
        self.episode_logger, self.start, self.end, self.fraction = logger, start, end, fraction

    def coefficient(self) -> float:
        budget = self.episode_logger.budget or 1
        done = min(1.0, len(self.episode_logger.records) / (self.fraction * budget))
        return self.start + (self.end - self.start) * done

    def _on_rollout_start(self) -> None:
        self.model.ent_coef = self.coefficient()  # type: ignore[attr-defined]

    def _on_step(self) -> bool:
        return True


def _merge(name: str, defaults: dict[str, Any], hyperparameters: dict[str, Any] | None
           ) -> dict[str, Any]:
    hp = merge_hyperparameters(name, defaults, hyperparameters)
    if hp["activation_fn"] not in ACTIVATIONS:
        raise ValueError(f"{name} activation_fn must be one of {', '.join(ACTIVATIONS)}, got "
                         f"{hp['activation_fn']!r}")
    return hp


def _learn(name: str, model_kwargs: dict[str, Any], hp: dict[str, Any], env_factory: EnvFactory,
           seed: int, episodes: int, progress: Progress | None) -> TrainResult:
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
    # Masked learners take exactly n_tasks steps an episode; one rollout more than the budget
    # lets the episode budget, not the step limit, end training.
    n_tasks = env.unwrapped.problem.n_tasks
    callbacks: list[BaseCallback] = [EpisodeBudgetCallback(env, progress)]
    if hp["ent_coef_final"] is not None:
        callbacks.append(EntropySchedule(env, float(hp["ent_coef"]), float(hp["ent_coef_final"]),
                                         float(hp["ent_decay_fraction"])))
    model.learn(total_timesteps=episodes * n_tasks + model.n_steps,
                callback=CallbackList(callbacks))
    if len(env.records) != episodes:
        raise RuntimeError(f"{name}: {len(env.records)} episodes logged, expected {episodes}")
    return TrainResult(name, SB3Policy(model, name), env.records, hp)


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
              progress: Progress | None = None) -> TrainResult:
    """A2C with action masks: ``MaskablePPO`` configured to perform the A2C update."""
    hp = _merge("A2C", A2C_DEFAULTS, hyperparameters)
    return _learn("a2c", a2c_model_kwargs(hp), hp, env_factory, seed, episodes, progress)


def train_ppo(env_factory: EnvFactory, seed: int, episodes: int,
              hyperparameters: dict[str, Any] | None = None,
              progress: Progress | None = None) -> TrainResult:
    """sb3-contrib ``MaskablePPO`` (clipped PPO with action masks), a modern reference."""
    hp = _merge("PPO", PPO_DEFAULTS, hyperparameters)
    kwargs = {key: hp[key] for key in ("learning_rate", "n_steps", "batch_size", "n_epochs",
                                       "gamma", "gae_lambda", "clip_range",
                                       "normalize_advantage", "ent_coef", "vf_coef",
                                       "max_grad_norm", "target_kl")}
    return _learn("ppo", kwargs, hp, env_factory, seed, episodes, progress)
