"""Rainbow (Hessel et al. 2018) on Stable-Baselines3, without masks (the paper's) and with masks.

No Stable-Baselines3 (or sb3-contrib) Rainbow exists, and the paper's own (RLlib) is a different
stack. Rainbow is built here *on* SB3's DQN instead of taken from another library, so that it
shares one training stack with the other algorithms: the same vec-env wrapping, seeding,
callbacks (:class:`~hrc_asp.policies.episode_log.EpisodeBudgetCallback`), episode logger,
save/load (:class:`~hrc_asp.policies.sb3_policy.SB3Policy`) and SB3's storage and n-step returns.
What SB3 lacks is added in small pieces, each switchable for ablation:

=================  ===============================  =========================================
part               hyperparameter                   where
=================  ===============================  =========================================
double Q           ``double``                       :meth:`RainbowDQN._losses`: the online net
                                                    picks the next action, the target net
                                                    values it
prioritized replay ``prioritized``, ``alpha``,      :mod:`~hrc_asp.policies.rainbow.replay`
                   ``beta0`` (annealed to 1 over    (sum-tree, written by hand: SB3 has none)
                   the run), ``priority_epsilon``
dueling            ``dueling``                      :func:`dueling_aggregate`
multi-step         ``n_steps``                      SB3's ``NStepReplayBuffer`` (the
                                                    prioritized buffer subclasses it)
distributional     ``distributional``, ``atoms``,   :func:`categorical_projection` (C51) and
                   ``v_min``, ``v_max``             a cross-entropy loss
noisy nets         ``noisy``, ``sigma0``,           :mod:`~hrc_asp.policies.rainbow.noisy`; noise is
                   ``noise_resample``               resampled at every acting step (or once
                                                    per episode) and every gradient step
                                                    (online and target nets); epsilon-greedy
                                                    is off while noisy
=================  ===============================  =========================================

Turning a part off gives the plain DQN piece (one-step targets, uniform replay, a single stream,
a scalar Q with the Huber loss, epsilon-greedy exploration with a linear decay over
``epsilon_decay_episodes``).

**Masking.** ``train_rainbow`` is the paper's agent: unmasked, the environment penalizes an
invalid action (-1, state unchanged). ``train_rainbow_masked`` (the paper's future work) differs
only in passing the problem's prerequisite matrix to the network, which then computes the valid
actions from each observation (:class:`~hrc_asp.policies.masking.ObservationMask`) and gives
invalid ones :data:`~hrc_asp.policies.masking.INVALID_Q`: greedy and noisy selection, the
epsilon-greedy and warm-up random actions, and the target's argmax over next actions (of the
expected Q for C51) all see only valid actions.

Training length is counted in episodes, as everywhere in the study: epsilon decays and the
prioritized-replay beta anneals over episodes, not over SB3's ``total_timesteps`` (which the
trainers set to an upper bound only).

**Speed.** The study trains 10 000 episodes x 20 seeds x 2 settings, so one trial must take well
under a minute on one core. At this network size torch's per-call dispatch, not arithmetic,
dominates, so: acting (one observation per step) runs the same network in NumPy
(:class:`NumpyActor`, on views of the live weights); a gradient step makes one online forward
pass over ``[obs; next_obs]``; Adam is torch's fused kernel; C51 takes ``softmax``, never
``log_softmax().exp()`` (torch's ``exp`` drops off its vector path below about -87, which C51's
log-probabilities reach, and becomes ~50x slower); MultiDiscrete observations are one-hot
encoded with one scatter.
"""

from __future__ import annotations

import itertools
from typing import Any, ClassVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import DQN
from stable_baselines3.common.buffers import NStepReplayBuffer
from stable_baselines3.common.preprocessing import preprocess_obs
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, FlattenExtractor
from stable_baselines3.common.type_aliases import PyTorchObs, ReplayBufferSamples, Schedule
from stable_baselines3.common.utils import polyak_update
from stable_baselines3.dqn.policies import DQNPolicy
from torch import nn
from torch.nn import functional as F

from hrc_asp.policies.base import (
    EnvFactory,
    Progress,
    TrainResult,
    logged_env,
    merge_hyperparameters,
)
from hrc_asp.policies.callbacks import EpisodeBudgetCallback
from hrc_asp.policies.masking import (
    INVALID_Q,
    ObservationMask,
    mask_q_values,
    prerequisite_matrix,
    sample_valid_actions,
)
from hrc_asp.policies.rainbow.noisy import NoisyLinear, scaled_noise
from hrc_asp.policies.rainbow.replay import PrioritizedReplayBuffer
from hrc_asp.policies.sb3_policy import SB3Policy, register_policy_class
from hrc_asp.seeding import spawn_seeds, trial_seeds

# ---------------------------------------------------------------------------- building blocks


def categorical_projection(next_probs: th.Tensor, rewards: th.Tensor, discounts: th.Tensor,
                           support: th.Tensor) -> th.Tensor:
    """C51's target: the distribution of ``r + discount * Z'`` projected onto ``support``.

    ``next_probs`` ``(B, K)`` are the probabilities of the next state's chosen action over the
    ``K`` atoms of ``support`` (evenly spaced from ``v_min`` to ``v_max``); ``rewards`` and
    ``discounts`` are ``(B,)`` (``discounts`` = ``gamma^n (1 - done)``). Each shifted atom
    ``Tz = clip(r + d z, v_min, v_max)`` sits at fractional index ``b = (Tz - v_min) / dz`` and
    splits its probability between its neighbours ``floor(b)`` and ``ceil(b)`` in proportion to
    closeness (all of it to ``b`` when ``b`` is an integer).
    """
    n_atoms = support.shape[0]
    v_min, v_max = float(support[0]), float(support[-1])
    delta = (v_max - v_min) / (n_atoms - 1)
    shifted = (rewards.reshape(-1, 1) + discounts.reshape(-1, 1) * support.reshape(1, -1))
    position = (shifted.clamp(v_min, v_max) - v_min) / delta
    lower = position.floor().clamp(0, n_atoms - 1)
    upper = position.ceil().clamp(0, n_atoms - 1)
    to_lower = next_probs * (upper - position + (lower == upper).to(position.dtype))
    to_upper = next_probs * (position - lower)
    projected = th.zeros_like(next_probs)
    projected.scatter_add_(1, lower.long(), to_lower)
    projected.scatter_add_(1, upper.long(), to_upper)
    return projected


def dueling_aggregate(value: th.Tensor, advantage: th.Tensor) -> th.Tensor:
    """``Q = V + A - mean_a A`` (Wang et al. 2016); ``value (B, 1, K)``, ``advantage (B, A, K)``.

    For C51 (``K`` atoms) it combines the logits atom by atom, as in Rainbow.
    """
    return value + advantage - advantage.mean(dim=1, keepdim=True)


class _Stack(nn.Module):
    """Layers with an activation between them, run without per-module call overhead (this
    network's forward runs once per environment step, where that overhead dominates)."""

    def __init__(self, sizes: list[int], out: int | None, activation: nn.Module,
                 layer: Any) -> None:
        super().__init__()
        dims = [*sizes, out] if out is not None else list(sizes)
        self.layers = nn.ModuleList(layer(a, b) for a, b in itertools.pairwise(dims))
        self.activation = activation
        self._activated = [i < len(self.layers) - 1 or out is None
                           for i in range(len(self.layers))]

    def forward(self, x: th.Tensor) -> th.Tensor:
        for module, activated in zip(self.layers, self._activated, strict=True):
            x = module.forward(x)
            if activated:
                x = self.activation.forward(x)
        return x


class RainbowQNetwork(nn.Module):
    """The Q-network: a plain trunk, then one stream (or value and advantage streams, dueling)
    of noisy (or plain) layers giving ``K`` logits per action (C51) or one Q-value.

    With ``prerequisites`` (the problem's prerequisite matrix) the Q-values of invalid actions
    are :data:`~hrc_asp.policies.masking.INVALID_Q`, the mask read from the observation.
    """

    def __init__(self, observation_space: spaces.Space, action_space: spaces.Discrete,
                 features_extractor: BaseFeaturesExtractor, features_dim: int,
                 net_arch: list[int] | None = None, activation_fn: type[nn.Module] = nn.ReLU,
                 normalize_images: bool = True, head_arch: list[int] | None = None,
                 dueling: bool = True, noisy: bool = True, sigma0: float = 0.5,
                 distributional: bool = True, n_atoms: int = 51, v_min: float = -2.0,
                 v_max: float = 2.0, prerequisites: list[list[float]] | None = None) -> None:
        super().__init__()
        self.observation_space = observation_space
        self.action_space = action_space
        self.features_extractor = features_extractor
        self.normalize_images = normalize_images
        self.net_arch = list(net_arch if net_arch is not None else [64])
        self.head_arch = list(head_arch if head_arch is not None else [64])
        self.dueling, self.noisy, self.distributional = bool(dueling), bool(noisy), \
            bool(distributional)
        self.n_actions = int(action_space.n)
        self.n_atoms = int(n_atoms) if self.distributional else 1
        if self.distributional and (self.n_atoms < 2 or not v_min < v_max):
            raise ValueError(f"C51 needs atoms >= 2 and v_min < v_max, got {n_atoms}, "
                             f"[{v_min}, {v_max}]")

        activation = activation_fn()
        self.trunk = _Stack([features_dim, *self.net_arch], None, activation, nn.Linear)
        if self.noisy:
            def layer(a: int, b: int) -> nn.Module:
                return NoisyLinear(a, b, sigma0)
        else:
            layer = nn.Linear
        head = [([features_dim, *self.net_arch])[-1], *self.head_arch]
        self.advantage = _Stack(head, self.n_actions * self.n_atoms, activation, layer)
        self.value = _Stack(head, self.n_atoms, activation, layer) if self.dueling else None
        self._noisy_layers = [m for m in self.modules() if isinstance(m, NoisyLinear)]
        self._noise_size = sum(m.in_features + m.out_features for m in self._noisy_layers)
        self.register_buffer("support", th.linspace(v_min, v_max, self.n_atoms), persistent=False)
        self.observation_mask = (ObservationMask(prerequisites) if prerequisites is not None
                                 else None)
        # One-hot encoding of MultiDiscrete observations in one scatter (SB3's preprocess_obs
        # gives the same features, one one_hot call per digit).
        self._one_hot: th.Tensor | None
        if isinstance(observation_space, spaces.MultiDiscrete) and observation_space.nvec.ndim == 1:
            offsets = np.concatenate([[0], np.cumsum(observation_space.nvec)[:-1]])
            self.register_buffer("_one_hot", th.as_tensor(offsets, dtype=th.long),
                                 persistent=False)
            self._one_hot_size = int(observation_space.nvec.sum())
        else:
            self._one_hot = None

    @property
    def masked(self) -> bool:
        return self.observation_mask is not None

    @th.no_grad()
    def reset_noise(self, generator: th.Generator | None = None) -> None:
        """New noise for every noisy layer (one draw, sliced among the layers)."""
        if not self._noisy_layers:
            return
        noise = scaled_noise(self._noise_size, generator, self.support)
        start = 0
        for layer in self._noisy_layers:
            stop = start + layer.in_features + layer.out_features
            layer.set_noise(noise[start:stop])
            start = stop

    def set_noise(self, on: bool) -> None:
        """Switch the noisy layers' noise on or off (their training flag) and nothing else."""
        for layer in self._noisy_layers:
            layer.__dict__["training"] = on  # skips nn.Module.__setattr__ (once per step)

    def features(self, obs: th.Tensor) -> th.Tensor:
        if self._one_hot is not None:
            index = obs.long().reshape(obs.shape[0], -1) + self._one_hot
            out = th.zeros(obs.shape[0], self._one_hot_size, device=obs.device)
            return out.scatter_(1, index, 1.0)
        return self.features_extractor(preprocess_obs(obs, self.observation_space,
                                                      normalize_images=self.normalize_images))

    def valid_mask(self, obs: th.Tensor) -> th.Tensor | None:
        """Valid actions ``(B, A)`` computed from the observations (None when unmasked)."""
        return None if self.observation_mask is None else self.observation_mask(obs)

    def logits(self, obs: th.Tensor) -> th.Tensor:
        """``(B, A, K)``: C51 logits, or the Q-values when ``K = 1`` (not distributional)."""
        hidden = self.trunk(self.features(obs))
        advantage = self.advantage(hidden).reshape(-1, self.n_actions, self.n_atoms)
        if self.value is None:
            return advantage
        return dueling_aggregate(self.value(hidden).reshape(-1, 1, self.n_atoms), advantage)

    def q_values(self, obs: th.Tensor, logits: th.Tensor | None = None) -> th.Tensor:
        """Q-values ``(B, A)`` (C51: expected values), invalid actions at ``INVALID_Q`` when
        masked; pass ``logits`` if they are at hand."""
        if logits is None:
            logits = self.logits(obs)
        # C51: softmax, not log_softmax().exp(): torch's exp leaves its vector path for inputs
        # below ~-87, which C51's log-probabilities reach, and gets ~50x slower.
        q = (th.softmax(logits, dim=2) @ self.support if self.distributional
             else logits[..., 0])
        mask = self.valid_mask(obs)
        return q if mask is None else mask_q_values(q, mask)

    def forward(self, obs: PyTorchObs) -> th.Tensor:
        """Q-values ``(B, A)``, invalid actions at ``INVALID_Q`` when masked."""
        return self.q_values(obs)  # type: ignore[arg-type]

    def _predict(self, observation: PyTorchObs, deterministic: bool = True) -> th.Tensor:
        return self(observation).argmax(dim=1).reshape(-1)

    def set_training_mode(self, mode: bool) -> None:
        self.train(mode)


class NumpyActor:
    """The Q-network's forward pass in NumPy, for acting.

    Acting evaluates the network on one observation per environment step; at that size each
    torch call costs microseconds of dispatch, NumPy's a fraction of that, which makes this about
    3x faster per step. It reads the network's parameters through NumPy views of the same
    memory, so it always acts with the current weights, and it computes exactly what
    :meth:`RainbowQNetwork.forward` does (the tests compare the two), with the noise given as
    one vector of ``f(eps)`` values laid out like :meth:`RainbowQNetwork.reset_noise`'s.
    Only ReLU networks on MultiDiscrete observations qualify (:meth:`supports`).
    """

    def __init__(self, net: RainbowQNetwork) -> None:
        self.net = net
        self._pointers: tuple[int, ...] = ()

    @staticmethod
    def supports(net: RainbowQNetwork) -> bool:
        return (net._one_hot is not None and isinstance(net.trunk.activation, nn.ReLU)
                and net.support.device.type == "cpu")

    def _views(self) -> None:
        net = self.net
        pointers = tuple(p.data_ptr() for p in net.parameters())
        if pointers == self._pointers:
            return
        self._pointers = pointers

        def array(t: th.Tensor) -> np.ndarray:
            return t.detach().numpy()

        self.trunk = [(array(m.weight), array(m.bias)) for m in net.trunk.layers]
        offsets = {}
        start = 0
        for layer in net._noisy_layers:
            offsets[id(layer)] = start
            start += layer.in_features + layer.out_features

        def stream(stack: _Stack | None) -> list[tuple[Any, ...]] | None:
            if stack is None:
                return None
            out: list[tuple[Any, ...]] = []
            for m in stack.layers:
                if isinstance(m, NoisyLinear):
                    i = offsets[id(m)]
                    out.append((array(m.weight_mu), array(m.bias_mu), array(m.weight_sigma),
                                array(m.bias_sigma), i, i + m.in_features,
                                i + m.in_features + m.out_features))
                else:
                    out.append((array(m.weight), array(m.bias)))
            return out

        self.advantage = stream(net.advantage)
        self.value = stream(net.value)
        self.offsets = array(net._one_hot)  # type: ignore[arg-type]
        self.support = array(net.support)
        mask = net.observation_mask
        self.prerequisites = None if mask is None else array(mask.prerequisites)

    @staticmethod
    def _stream(layers: list[tuple[Any, ...]], x: np.ndarray,
                noise: np.ndarray | None) -> np.ndarray:
        last = len(layers) - 1
        for k, layer in enumerate(layers):
            weight, bias = layer[0], layer[1]
            if len(layer) > 2 and noise is not None:
                _, _, weight_sigma, bias_sigma, a, b, c = layer
                eps_in, eps_out = noise[a:b], noise[b:c]
                weight = weight + weight_sigma * np.outer(eps_out, eps_in)
                bias = bias + bias_sigma * eps_out
            x = x @ weight.T + bias
            if k < last:
                x = np.maximum(x, 0.0)
        return x

    def q_values(self, obs: np.ndarray, noise: np.ndarray | None = None) -> np.ndarray:
        """Q-values ``(B, A)`` of observations ``(B, D)``, masked like the network's."""
        self._views()
        net = self.net
        n = obs.shape[0]
        x = np.zeros((n, net._one_hot_size), dtype=np.float32)
        x[np.arange(n)[:, None], obs.astype(np.int64) + self.offsets] = 1.0
        for weight, bias in self.trunk:
            x = np.maximum(x @ weight.T + bias, 0.0)
        logits = self._stream(self.advantage, x, noise).reshape(n, net.n_actions, net.n_atoms)
        if self.value is not None:
            value = self._stream(self.value, x, noise).reshape(n, 1, net.n_atoms)
            logits = value + logits - logits.mean(axis=1, keepdims=True)
        if net.distributional:
            e = np.exp(logits - logits.max(axis=2, keepdims=True))
            q = (e @ self.support) / e.sum(axis=2)
        else:
            q = logits[..., 0]
        if self.prerequisites is not None:
            done = obs[:, : net.n_actions].astype(np.float32)
            missing = (1.0 - done) @ self.prerequisites.T
            q = np.where((done < 0.5) & (missing < 0.5), q, INVALID_Q)
        return q

    def valid_mask(self, obs: np.ndarray) -> np.ndarray:
        self._views()
        assert self.prerequisites is not None
        done = obs[:, : self.net.n_actions].astype(np.float32)
        return (done < 0.5) & ((1.0 - done) @ self.prerequisites.T < 0.5)


class RainbowPolicy(DQNPolicy):
    """SB3's DQN policy (online and target :class:`RainbowQNetwork`, optimizer) with Rainbow's
    network options."""

    def __init__(self, observation_space: spaces.Space, action_space: spaces.Discrete,
                 lr_schedule: Schedule, net_arch: list[int] | None = None,
                 activation_fn: type[nn.Module] = nn.ReLU,
                 features_extractor_class: type[BaseFeaturesExtractor] = FlattenExtractor,
                 features_extractor_kwargs: dict[str, Any] | None = None,
                 normalize_images: bool = True,
                 optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
                 optimizer_kwargs: dict[str, Any] | None = None,
                 head_arch: list[int] | None = None, dueling: bool = True, noisy: bool = True,
                 sigma0: float = 0.5, distributional: bool = True, n_atoms: int = 51,
                 v_min: float = -2.0, v_max: float = 2.0,
                 prerequisites: list[list[float]] | None = None) -> None:
        # Set before DQNPolicy.__init__, which builds the networks (plain attribute, no tensors).
        object.__setattr__(self, "rainbow_args", dict(
            head_arch=head_arch, dueling=dueling, noisy=noisy, sigma0=sigma0,
            distributional=distributional, n_atoms=n_atoms, v_min=v_min, v_max=v_max,
            prerequisites=prerequisites))
        super().__init__(observation_space, action_space, lr_schedule,
                         net_arch=net_arch if net_arch is not None else [64],
                         activation_fn=activation_fn,
                         features_extractor_class=features_extractor_class,
                         features_extractor_kwargs=features_extractor_kwargs,
                         normalize_images=normalize_images, optimizer_class=optimizer_class,
                         optimizer_kwargs=optimizer_kwargs)

    def make_q_net(self) -> RainbowQNetwork:  # type: ignore[override]
        net_args = self._update_features_extractor(self.net_args, features_extractor=None)
        return RainbowQNetwork(**net_args, **self.rainbow_args).to(self.device)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        return {**super()._get_constructor_parameters(), **self.rainbow_args}


register_policy_class("RainbowPolicy", RainbowPolicy)


# ---------------------------------------------------------------------------- the algorithm


class RainbowDQN(DQN):
    """SB3's DQN with Rainbow's six parts (see the module docstring); every part switchable.

    New arguments beyond DQN's: ``n_steps`` (multi-step, with SB3's n-step buffer),
    ``prioritized``, ``prioritized_alpha``, ``prioritized_beta0``, ``prioritized_epsilon``,
    ``double``, ``annealing_episodes`` (beta reaches 1 after this many episodes; None: over
    ``total_timesteps``), ``exploration_episodes`` (epsilon's linear decay, used only without
    noisy nets; None: DQN's ``exploration_fraction``) and ``noise_resample`` (``"step"``: new
    acting noise at every step, as in Rainbow; ``"episode"``: one noisy network per episode).
    Network options go in ``policy_kwargs`` (:class:`RainbowPolicy`).
    """

    policy_aliases: ClassVar[dict[str, type[DQNPolicy]]] = {"RainbowPolicy": RainbowPolicy}
    q_net: RainbowQNetwork  # type: ignore[assignment]
    q_net_target: RainbowQNetwork  # type: ignore[assignment]

    def __init__(self, policy: str | type[DQNPolicy], env: Any, *, gamma: float = 0.99,
                 n_steps: int = 1, prioritized: bool = False, prioritized_alpha: float = 0.5,
                 prioritized_beta0: float = 0.4, prioritized_epsilon: float = 1e-6,
                 double: bool = True, annealing_episodes: int | None = None,
                 exploration_episodes: int | None = None, noise_resample: str = "step",
                 **kwargs: Any) -> None:
        if n_steps < 1:
            raise ValueError(f"n_steps must be >= 1, got {n_steps}")
        if noise_resample not in ("step", "episode"):
            raise ValueError(f"noise_resample must be 'step' or 'episode', got {noise_resample!r}")
        self.noise_resample = noise_resample
        self._noise_episode = -1
        buffer_kwargs = dict(kwargs.pop("replay_buffer_kwargs", None) or {})
        buffer_kwargs.update(n_steps=int(n_steps), gamma=float(gamma))
        if prioritized:
            buffer_class: type = PrioritizedReplayBuffer
            buffer_kwargs.update(alpha=float(prioritized_alpha),
                                 epsilon=float(prioritized_epsilon))
        else:
            buffer_class = NStepReplayBuffer  # with n_steps=1 it is the one-step buffer
        self.multi_step = int(n_steps)
        self.double = bool(double)
        self.prioritized_beta0 = float(prioritized_beta0)
        self.annealing_episodes = annealing_episodes
        self.exploration_episodes = exploration_episodes
        # SB3's own n_steps stays 1: the buffer class above does the multi-step returns.
        super().__init__(policy, env, gamma=gamma, replay_buffer_class=buffer_class,
                         replay_buffer_kwargs=buffer_kwargs, n_steps=1, **kwargs)

    def _setup_model(self) -> None:
        super()._setup_model()
        # Its own stream: SB3 seeds the action space (Gymnasium's np_random, the generator
        # default_rng gives) with self.seed itself.
        self._rng = np.random.default_rng(None if self.seed is None
                                          else spawn_seeds(self.seed, 1)[0])
        self._parameters = list(self.q_net.parameters())  # the trained ones (not the target's)
        self._actor = NumpyActor(self.q_net) if NumpyActor.supports(self.q_net) else None
        self._noise: np.ndarray | None = None

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_rng", "_parameters", "_actor", "_noise"]

    # ------------------------------------------------------------------ schedules
    def _progress(self, episodes: int | None) -> float:
        if episodes:
            return min(1.0, self._episode_num / episodes)
        return min(1.0, 1.0 - self._current_progress_remaining)

    def prioritized_beta(self) -> float:
        """Importance-sampling exponent, annealed linearly from ``beta0`` to 1."""
        return self.prioritized_beta0 + (1.0 - self.prioritized_beta0) * self._progress(
            self.annealing_episodes)

    def _epsilon(self) -> float:
        if self.q_net.noisy:
            return 0.0  # noisy nets explore
        if self.exploration_episodes is None:
            return self.exploration_schedule(self._current_progress_remaining)
        fraction = self._progress(self.exploration_episodes)
        return self.exploration_initial_eps + fraction * (
            self.exploration_final_eps - self.exploration_initial_eps)

    def _on_step(self) -> None:
        self._n_calls += 1
        if self._n_calls % max(self.target_update_interval // self.n_envs, 1) == 0:
            polyak_update(self.q_net.parameters(), self.q_net_target.parameters(), self.tau)
            polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)
        self.exploration_rate = self._epsilon()

    # ------------------------------------------------------------------ acting
    def _random_actions(self, obs: np.ndarray) -> np.ndarray:
        """Uniform actions, only valid ones when masked."""
        if self.q_net.masked:
            if self._actor is not None:
                mask = self._actor.valid_mask(obs)
            else:
                with th.no_grad():
                    mask = self.q_net.valid_mask(  # type: ignore[union-attr]
                        th.as_tensor(obs, device=self.device)).cpu().numpy()
            return sample_valid_actions(mask, self._rng)
        return self._rng.integers(self.q_net.n_actions, size=obs.shape[0])

    def _sample_action(self, learning_starts: int, action_noise: Any = None,
                       n_envs: int = 1) -> tuple[np.ndarray, np.ndarray]:
        if self.num_timesteps < learning_starts:
            action = self._random_actions(np.asarray(self._last_obs))
        else:
            action, _ = self.predict(self._last_obs, deterministic=False)  # type: ignore[arg-type]
        return action, action

    def _acting_noise(self) -> bool:
        """Draw new acting noise when due (every step, or once per episode)."""
        due = self.noise_resample == "step" or self._noise_episode != self._episode_num
        if due:
            self._noise_episode = self._episode_num
        return due

    def q_values(self, observations: np.ndarray, noisy: bool = False) -> np.ndarray:
        """Q-values ``(B, A)`` of a batch of observations (masked when masked); ``noisy``: with
        the acting noise (drawn anew when due)."""
        q_net = self.q_net
        noisy = noisy and q_net.noisy
        if self._actor is not None:
            if noisy and (self._acting_noise() or self._noise is None):
                draws = self._rng.standard_normal(q_net._noise_size).astype(np.float32)
                self._noise = np.sign(draws) * np.sqrt(np.abs(draws))
            return self._actor.q_values(observations, self._noise if noisy else None)
        q_net.set_noise(noisy)
        if noisy and self._acting_noise():
            q_net.reset_noise()
        try:
            with th.no_grad():
                return q_net(th.as_tensor(observations, device=self.device)).cpu().numpy()
        finally:
            q_net.set_noise(q_net.training)

    def predict(self, observation: np.ndarray | dict[str, np.ndarray],
                state: tuple[np.ndarray, ...] | None = None,
                episode_start: np.ndarray | None = None,
                deterministic: bool = False) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """Greedy actions of the mean network when ``deterministic``; otherwise with the acting
        noise (noisy nets) or epsilon-greedy. Masked models only ever return valid actions."""
        if isinstance(observation, dict):
            raise ValueError("RainbowDQN takes array observations (dict_observation=False)")
        obs = np.asarray(observation)
        shape = self.observation_space.shape
        vectorized = obs.ndim > len(shape)
        batch = obs.reshape((-1, *shape))
        explore = not deterministic
        actions = self.q_values(batch, noisy=explore).argmax(axis=1)
        if explore and self.exploration_rate > 0.0:
            random_rows = self._rng.random(actions.shape[0]) < self.exploration_rate
            if random_rows.any():
                actions = np.where(random_rows, self._random_actions(batch), actions)
        return (actions if vectorized else actions[0]), state

    # ------------------------------------------------------------------ learning
    def _losses(self, data: ReplayBufferSamples) -> tuple[th.Tensor, th.Tensor]:
        """Per-sample losses (with gradient) and new priorities (without)."""
        q_net, target_net = self.q_net, self.q_net_target
        n = data.observations.shape[0]
        rows = th.arange(n, device=self.device)
        actions = data.actions.long().reshape(-1)
        rewards = data.rewards.reshape(-1)
        discounts = (data.discounts.reshape(-1) if data.discounts is not None
                     else th.full_like(rewards, self.gamma))
        discounts = discounts * (1.0 - data.dones.reshape(-1))
        next_obs = data.next_observations
        # One online forward for both halves: this step's estimates and, for double Q, the
        # choice of the next action (with the same noise sample).
        logits = q_net.logits(th.cat([data.observations, next_obs]))
        with th.no_grad():
            target_logits = target_net.logits(next_obs)
            if self.double:  # the online net chooses, the target net values
                next_q = q_net.q_values(next_obs, logits[n:].detach())
            else:
                next_q = target_net.q_values(next_obs, target_logits)
            next_actions = next_q.argmax(dim=1)  # over valid actions only, when masked
            next_values = target_logits[rows, next_actions]
        chosen = logits[:n][rows, actions]
        if not q_net.distributional:
            q, next_v = chosen[:, 0], next_values[:, 0]
            target = rewards + discounts * next_v
            losses = F.smooth_l1_loss(q, target, reduction="none")
            return losses, (q - target).abs().detach()
        with th.no_grad():
            target = categorical_projection(th.softmax(next_values, dim=1), rewards, discounts,
                                            q_net.support)
        losses = -(target * F.log_softmax(chosen, dim=1)).sum(dim=1)  # cross-entropy
        with th.no_grad():  # KL(target || online) = cross-entropy - entropy: Rainbow's priority
            priorities = losses + (target * target.clamp_min(1e-12).log()).sum(dim=1)
        return losses, priorities.clamp_min(0.0)

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        self.policy.set_training_mode(True)  # noise on in both nets
        self._update_learning_rate(self.policy.optimizer)
        buffer = self.replay_buffer
        prioritized = isinstance(buffer, PrioritizedReplayBuffer)
        beta = self.prioritized_beta()
        for _ in range(gradient_steps):
            if prioritized:
                batch = buffer.sample_prioritized(batch_size, beta, env=self._vec_normalize_env)
                data, weights = batch.samples, batch.weights
            else:
                data = buffer.sample(batch_size, env=self._vec_normalize_env)  # type: ignore[union-attr]
                weights = None
            if self.q_net.noisy:
                self.q_net.reset_noise()
                self.q_net_target.reset_noise()
            losses, priorities = self._losses(data)
            loss = (losses * weights).mean() if weights is not None else losses.mean()
            self.policy.optimizer.zero_grad()
            loss.backward()
            th.nn.utils.clip_grad_norm_(self._parameters, self.max_grad_norm, foreach=True)
            self.policy.optimizer.step()
            if prioritized:
                buffer.update_priorities(batch.indices, priorities.cpu().numpy())
        self._n_updates += gradient_steps


# ---------------------------------------------------------------------------- trainers

#: The trainers' hyperparameters (``hyperparameters/rainbow*.toml`` override them).
DEFAULTS: dict[str, Any] = {
    # the six parts
    "double": True,
    "prioritized": True,
    "dueling": True,
    "n_steps": 8,  # = one masked episode: returns reach the terminal reward (see the TOMLs)
    "distributional": True,
    "noisy": True,
    # prioritized replay (Rainbow's values)
    "alpha": 0.5,
    "beta0": 0.4,  # annealed linearly to 1 over the run's episodes
    "priority_epsilon": 1e-6,
    # C51: wide enough for the unmasked agent's n-step returns (n_step_return_bounds: 8
    # invalid actions in a window give -7.73; rainbow.toml says why 21 atoms); the masked
    # agent's lie in [-1, 1]
    "atoms": 21,
    "v_min": -8.0,
    "v_max": 2.0,
    # noisy nets
    "sigma0": 0.5,
    "noise_resample": "step",  # acting noise: new at every step, or once per episode
    # epsilon-greedy, only when noisy = false
    "epsilon_start": 1.0,
    "epsilon_end": 0.01,
    "epsilon_decay_episodes": 2000,
    # network and optimizer
    "net_arch": [64],  # plain trunk
    "head_arch": [32],  # hidden layers of each stream (noisy when noisy)
    "learning_rate": 1e-3,
    "adam_eps": 1.5e-4,
    "max_grad_norm": 10.0,
    # learner
    "gamma": 0.99,
    "batch_size": 64,
    "buffer_size": 10_000,
    "learning_starts": 500,
    "train_freq": 8,
    "gradient_steps": 1,
    "target_update_interval": 500,
    "tau": 1.0,
}


def n_step_return_bounds(n_steps: int, gamma: float,
                         invalid_penalty: float | None = None) -> tuple[float, float]:
    """The usual range of the ``n_steps``-step returns of the assembly MDP, for sizing C51's
    support.

    The assembly's own reward (eq. 16) comes once, when it ends, and lies in [-1, 1] except
    while the normalizer's range is still growing: a new record time scores above 1 and a new
    worst below 0, by a margin eq. 16 does not bound, so those rare returns are clipped.
    With ``invalid_penalty`` (an unmasked agent, invalid actions penalized
    and the episode going on) every step of the window can be an invalid action, so the
    return reaches ``min(invalid_penalty, -1) * sum_{k<n} gamma^k``.
    """
    if invalid_penalty is None:
        return -1.0, 1.0
    horizon = sum(gamma**k for k in range(n_steps))
    return min(invalid_penalty, -1.0) * horizon, max(invalid_penalty, 0.0) * horizon + 1.0


def check_support(name: str, hp: dict[str, Any], invalid_penalty: float | None,
                  n_steps: int) -> None:
    """Refuse a C51 support that cannot hold the n-step returns: C51 clips every target to it,
    and returns below ``v_min`` would all look alike."""
    low, high = n_step_return_bounds(n_steps, float(hp["gamma"]), invalid_penalty)
    v_min, v_max = float(hp["v_min"]), float(hp["v_max"])
    if v_min > low or v_max < high:
        penalty = "" if invalid_penalty is None else f", invalid_penalty {invalid_penalty:g}"
        raise ValueError(f"{name}: the C51 support v_min = {v_min!r}, v_max = {v_max!r} cannot "
                         f"hold the n-step returns, which reach {low:.4g} .. {high:.4g} "
                         f"(n_steps {n_steps}, gamma {float(hp['gamma']):g}{penalty}); set "
                         f"v_min <= {low:.4g} and v_max >= {high:.4g}")


def rainbow_hyperparameters(hyperparameters: dict[str, Any] | None = None) -> dict[str, Any]:
    """:data:`DEFAULTS` with ``hyperparameters`` merged over them; unknown keys raise."""
    return merge_hyperparameters("Rainbow", DEFAULTS, hyperparameters)


def build_rainbow(env: Any, hp: dict[str, Any], seed: int | None,
                  prerequisites: list[list[float]] | None = None,
                  episodes: int | None = None) -> RainbowDQN:
    """The :class:`RainbowDQN` of merged hyperparameters ``hp`` (masked with ``prerequisites``)."""
    policy_kwargs = dict(
        net_arch=list(hp["net_arch"]), head_arch=list(hp["head_arch"]),
        dueling=bool(hp["dueling"]), noisy=bool(hp["noisy"]), sigma0=float(hp["sigma0"]),
        distributional=bool(hp["distributional"]), n_atoms=int(hp["atoms"]),
        v_min=float(hp["v_min"]), v_max=float(hp["v_max"]), prerequisites=prerequisites,
        optimizer_kwargs={"eps": float(hp["adam_eps"]), "fused": True})
    return RainbowDQN(
        RainbowPolicy, env, gamma=float(hp["gamma"]), n_steps=int(hp["n_steps"]),
        prioritized=bool(hp["prioritized"]), prioritized_alpha=float(hp["alpha"]),
        prioritized_beta0=float(hp["beta0"]), prioritized_epsilon=float(hp["priority_epsilon"]),
        double=bool(hp["double"]), annealing_episodes=episodes,
        exploration_episodes=int(hp["epsilon_decay_episodes"]),
        noise_resample=str(hp["noise_resample"]),
        exploration_initial_eps=float(hp["epsilon_start"]),
        exploration_final_eps=float(hp["epsilon_end"]),
        learning_rate=float(hp["learning_rate"]), buffer_size=int(hp["buffer_size"]),
        learning_starts=int(hp["learning_starts"]), batch_size=int(hp["batch_size"]),
        tau=float(hp["tau"]), train_freq=int(hp["train_freq"]),
        gradient_steps=int(hp["gradient_steps"]),
        target_update_interval=int(hp["target_update_interval"]),
        max_grad_norm=float(hp["max_grad_norm"]), policy_kwargs=policy_kwargs, seed=seed,
        device="cpu", verbose=0)


def _train(name: str, masked: bool, env_factory: EnvFactory, seed: int, episodes: int,
           hyperparameters: dict[str, Any] | None, progress: Progress | None) -> TrainResult:
    hp = rainbow_hyperparameters(hyperparameters)
    env = logged_env(env_factory, episodes)
    base = env.unwrapped
    if isinstance(env.observation_space, spaces.Dict):
        raise ValueError(f"{name} needs array observations (dict_observation=False)")
    if not masked and getattr(base, "invalid_action", None) == "raise":
        raise ValueError(f"{name} is unmasked: build its environment with "
                         "invalid_action='penalize' (or 'terminate'), not 'raise'")
    if hp["distributional"]:
        # "terminate" ends the episode at an invalid action: a window holds one reward at most.
        mode = getattr(base, "invalid_action", "penalize")
        penalty = None if masked else float(getattr(base, "invalid_penalty", -1.0))
        check_support(name, hp, penalty, int(hp["n_steps"]) if mode == "penalize" else 1)
    prerequisites = prerequisite_matrix(base.problem).tolist() if masked else None
    seeds = trial_seeds(seed)
    model = build_rainbow(env, hp, seeds.learner, prerequisites, episodes)
    model.get_env().seed(seeds.env)  # SB3 seeded the env with its own seed: give it its own
    # An upper bound on the steps; the callback stops training after exactly `episodes`.
    max_steps = int(getattr(base, "max_steps", 10 * base.problem.n_tasks))
    model.learn(total_timesteps=(episodes + 1) * max_steps,
                callback=EpisodeBudgetCallback(env, progress), log_interval=None)
    assert len(env.records) == episodes, (len(env.records), episodes)
    return TrainResult(name, SB3Policy(model, name), env.records, hp)


def train_rainbow(env_factory: EnvFactory, seed: int, episodes: int,
                  hyperparameters: dict[str, Any] | None = None,
                  progress: Progress | None = None) -> TrainResult:
    """Rainbow without action masks, as in the paper (run the env with
    ``invalid_action="penalize"``: an invalid action costs -1 and changes nothing)."""
    return _train("rainbow", False, env_factory, seed, episodes, hyperparameters, progress)


def train_rainbow_masked(env_factory: EnvFactory, seed: int, episodes: int,
                         hyperparameters: dict[str, Any] | None = None,
                         progress: Progress | None = None) -> TrainResult:
    """Rainbow with action masks in selection, exploration and the target's next-action argmax."""
    return _train("rainbow-masked", True, env_factory, seed, episodes, hyperparameters, progress)
