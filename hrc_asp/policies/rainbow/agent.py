"""Rainbow's agent: SB3's DQN with Rainbow's six parts, and its policy of two Q-networks.

:class:`RainbowDQN` acts through :class:`~hrc_asp.policies.rainbow.actor.NumpyActor` where it
can (one observation per step), draws its own exploration from a stream of its own, and makes
one online forward pass per gradient step over ``[obs; next_obs]`` (:meth:`RainbowDQN._losses`).
The table of parts and where each lives is in :mod:`hrc_asp.policies.rainbow`.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import DQN
from stable_baselines3.common.buffers import NStepReplayBuffer
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, FlattenExtractor
from stable_baselines3.common.type_aliases import ReplayBufferSamples, Schedule
from stable_baselines3.common.utils import polyak_update
from stable_baselines3.dqn.policies import DQNPolicy
from torch import nn
from torch.nn import functional as F

from hrc_asp.errors import ConfigurationError
from hrc_asp.policies.masking import sample_valid_actions, valid_action_mask
from hrc_asp.policies.rainbow.actor import NumpyActor
from hrc_asp.policies.rainbow.distributional import categorical_projection
from hrc_asp.policies.rainbow.network import RainbowQNetwork
from hrc_asp.policies.rainbow.replay import PrioritizedReplayBuffer
from hrc_asp.policies.sb3_policy import register_policy_class
from hrc_asp.seeding import spawn_seeds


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


class RainbowDQN(DQN):
    """SB3's DQN with Rainbow's six parts (see :mod:`hrc_asp.policies.rainbow`); every part
    switchable.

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
            raise ConfigurationError(f"n_steps must be >= 1, got {n_steps}")
        if noise_resample not in ("step", "episode"):
            raise ConfigurationError(f"noise_resample must be 'step' or 'episode', got "
                                     f"{noise_resample!r}")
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
        self._recording = False  # whether the logger writes anywhere (set when learning starts)

    def _setup_learn(self, *args: Any, **kwargs: Any) -> Any:
        result = super()._setup_learn(*args, **kwargs)
        # SB3's DQN records at every step and gradient step; here only when the logger has an
        # output (TensorBoard, stdout, ...), so that training without one pays nothing.
        self._recording = bool(self.logger.output_formats)
        return result

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_rng", "_parameters", "_actor", "_noise",
                "_recording"]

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
        if self._recording:
            self.logger.record("rollout/exploration_rate", self.exploration_rate)

    # ------------------------------------------------------------------ acting
    def _random_actions(self, obs: np.ndarray) -> np.ndarray:
        """Uniform actions, only valid ones when masked."""
        observation_mask = self.q_net.observation_mask
        if observation_mask is not None:
            prerequisites = observation_mask.prerequisites.detach().cpu().numpy()
            return sample_valid_actions(valid_action_mask(obs, prerequisites), self._rng)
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
        views = self._actor.views() if self._actor is not None else None
        if views is not None:
            if noisy and (self._acting_noise() or self._noise is None):
                draws = self._rng.standard_normal(q_net._noise_size).astype(np.float32)
                self._noise = np.sign(draws) * np.sqrt(np.abs(draws))
            return self._actor.q_values(observations,  # type: ignore[union-attr]
                                        self._noise if noisy else None, views)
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
            raise ConfigurationError("RainbowDQN takes array observations "
                                     "(observation_format='flat')")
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
        losses_seen: list[th.Tensor] = []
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
            if self._recording:
                losses_seen.append(loss.detach())
        self._n_updates += gradient_steps
        if self._recording:  # SB3 DQN's scalars (learning_rate: _update_learning_rate)
            self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
            self.logger.record("train/loss", float(th.stack(losses_seen).mean()))
            if prioritized:
                self.logger.record("train/prioritized_beta", beta)

