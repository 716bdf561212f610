"""DQN with action masks: Stable-Baselines3's ``DQN`` with masked Q-values.

SB3's DQN takes no masks, and its replay buffer stores none. In the assembly MDP the
observation fixes the mask (:mod:`hrc_asp.policies.masking`), so :class:`MaskedQNetwork`
computes it from the observation and gives invalid actions the Q-value
:data:`~hrc_asp.policies.masking.INVALID_Q`. That masks, without touching SB3's training code,

- greedy action selection (``QNetwork._predict`` takes the argmax of the masked values),
- the TD target's max over next actions (the target network is the same class), and a terminal
  next state, which has no valid action, gets the finite ``INVALID_Q`` times ``1 - done = 0``;

and :class:`MaskedDQN` draws its exploratory actions (epsilon-greedy and the random warm-up
before ``learning_starts``) uniformly among the valid actions.

The per-step behaviour policy (``predict`` while learning) evaluates the Q-network in NumPy on
views of its weights (:mod:`hrc_asp.policies.fast_path`; PyTorch's per-call overhead is most
of the cost for a single observation); the greedy policy of a trained model
(``deterministic=True``) and every gradient step run in PyTorch.

1-step DQN learns little on this MDP, with any settings tried: the reward is a function of the
total time, paid at the end, and the observation does not say how much time the history so far
took (nor which task came last, which "adjacent" preferences look at), so the 1-step target
credits an action with the next state's value averaged over all the buffer's histories.
:class:`DQN`'s defaults have the search and the details.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import DQN as StableBaselinesDQN
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.vec_env import DummyVecEnv
from stable_baselines3.dqn.policies import DQNPolicy, QNetwork

from hrc_asp.policies.base import Policy, Progress, TrainResult, logged_env
from hrc_asp.policies.callbacks import EpisodeBudgetCallback
from hrc_asp.policies.fast_path import NumpyMirror, OneHotMultiDiscrete, run_chain
from hrc_asp.policies.masking import (
    ObservationMask,
    mask_q_values,
    prerequisite_matrix,
    sample_valid_actions,
    valid_action_mask,
)
from hrc_asp.policies.sb3_policy import (
    ACTIVATIONS,
    SB3Policy,
    check_activation,
    register_policy_class,
)
from hrc_asp.policies.single_agent import SingleAgentLearner
from hrc_asp.policies.telemetry import Telemetry


class MaskedQNetwork(QNetwork):
    """SB3's ``QNetwork`` whose output gives invalid actions :data:`~masking.INVALID_Q`.

    ``prerequisites`` is :func:`~hrc_asp.policies.masking.prerequisite_matrix` of the problem
    (nested lists, so that saved models carry it). The one-hot encoding of the observation is
    SB3's, computed with one ``scatter``
    (:class:`~hrc_asp.policies.fast_path.OneHotMultiDiscrete`).
    """

    def __init__(self, observation_space: spaces.Space, action_space: spaces.Discrete,
                 *args: Any, prerequisites: list[list[float]], **kwargs: Any) -> None:
        super().__init__(observation_space, action_space, *args, **kwargs)
        self.prerequisites = prerequisites
        self.valid_mask = ObservationMask(prerequisites)
        self._one_hot = OneHotMultiDiscrete(observation_space)

    def extract_features(self, obs: Any, features_extractor: Any) -> th.Tensor:  # type: ignore[override]
        if not self._one_hot.usable:
            return super().extract_features(obs, features_extractor)
        return features_extractor(self._one_hot.tensor(obs))

    def forward(self, obs: th.Tensor) -> th.Tensor:
        q_values = self.q_net(self.extract_features(obs, self.features_extractor))
        return mask_q_values(q_values, self.valid_mask(obs))

    def _get_constructor_parameters(self) -> dict[str, Any]:
        return {**super()._get_constructor_parameters(), "prerequisites": self.prerequisites}


class MaskedDQNPolicy(DQNPolicy):
    """``DQNPolicy`` built of :class:`MaskedQNetwork` (online and target network)."""

    q_net: MaskedQNetwork
    q_net_target: MaskedQNetwork

    def __init__(self, observation_space: spaces.Space, action_space: spaces.Discrete,
                 *args: Any, prerequisites: list[list[float]], **kwargs: Any) -> None:
        self.prerequisites = [[float(x) for x in row] for row in prerequisites]
        super().__init__(observation_space, action_space, *args, **kwargs)
        self._numpy_q = NumpyMirror.of_chain(self.q_net.features_extractor, self.q_net.q_net)
        self._prerequisites_np: np.ndarray | None = None

    def make_q_net(self) -> MaskedQNetwork:
        net_args = self._update_features_extractor(self.net_args, features_extractor=None)
        return MaskedQNetwork(**net_args, prerequisites=self.prerequisites).to(self.device)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        return {**super()._get_constructor_parameters(), "prerequisites": self.prerequisites}

    def set_training_mode(self, mode: bool) -> None:
        if mode != self.training:  # SB3 calls this every rollout; walking the modules costs
            super().set_training_mode(mode)

    def valid_actions(self, observation: np.ndarray) -> np.ndarray:
        """Boolean masks (batch, actions) of a batch of raw observations: the open-task rule
        (:func:`~hrc_asp.policies.masking.valid_action_mask`)."""
        if self._prerequisites_np is None:
            self._prerequisites_np = np.asarray(self.prerequisites, dtype=np.float32)
        return valid_action_mask(observation, self._prerequisites_np)

    def greedy_numpy(self, observation: np.ndarray, mask: np.ndarray) -> np.ndarray | None:
        """Masked greedy actions computed in NumPy (None where that path does not apply)."""
        q_net = self.q_net
        layers = self._numpy_q.get() if q_net._one_hot.usable else None
        if layers is None:
            return None
        q_values = run_chain(layers, q_net._one_hot.hot(observation))
        return np.where(mask, q_values, -np.inf).argmax(axis=1)


register_policy_class("MaskedDQNPolicy", MaskedDQNPolicy)


class MaskedDQN(StableBaselinesDQN):
    """SB3 ``DQN`` whose exploration draws uniformly among the valid actions.

    Build it with policy ``"MlpPolicy"`` (:class:`MaskedDQNPolicy`) and
    ``policy_kwargs={"prerequisites": prerequisite_matrix(problem).tolist()}``.
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {"MlpPolicy": MaskedDQNPolicy}
    policy: MaskedDQNPolicy

    def _random_valid_actions(self, observation: np.ndarray) -> np.ndarray:
        # NumPy's global generator (its random() is all sample_valid_actions uses), which SB3
        # seeds and draws its own epsilon test from.
        return sample_valid_actions(self.policy.valid_actions(observation),
                                    np.random)  # type: ignore[arg-type]

    def predict(self, observation: np.ndarray | dict[str, np.ndarray],
                state: tuple[np.ndarray, ...] | None = None,
                episode_start: np.ndarray | None = None,
                deterministic: bool = False) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """Epsilon-greedy over the valid actions (greedy when ``deterministic``)."""
        if deterministic or isinstance(observation, dict):
            return super().predict(observation, state, episode_start, deterministic)
        obs = np.asarray(observation)
        vectorized = self.policy.is_vectorized_observation(obs)
        batch = obs.reshape((-1, *self.observation_space.shape))
        if np.random.rand() < self.exploration_rate:
            actions = self._random_valid_actions(batch)
        else:
            actions = self.policy.greedy_numpy(batch, self.policy.valid_actions(batch))
            if actions is None:
                return self.policy.predict(observation, state, episode_start, deterministic)
        return (actions if vectorized else actions[0]), state

    def _sample_action(self, learning_starts: int, action_noise: Any = None,
                       n_envs: int = 1) -> tuple[np.ndarray, np.ndarray]:
        if self.num_timesteps < learning_starts:  # warm-up: uniformly random *valid* actions
            actions = self._random_valid_actions(self._last_obs)  # type: ignore[arg-type]
            return actions, actions
        return super()._sample_action(learning_starts, action_noise, n_envs)


class DQN(SingleAgentLearner):
    """SB3 DQN with masked greedy selection, exploration and target max (``telemetry``: SB3's
    scalars and the episode metrics, see :mod:`hrc_asp.policies.telemetry`)."""

    name: ClassVar[str] = "dqn"
    policy_class: ClassVar[type[Policy]] = SB3Policy
    version: ClassVar[int] = 2
    # 1-step targets (plain DQN, as in the paper; multi-step returns belong to Rainbow).
    #
    # How these were chosen: airplane, deterministic setting, 10 000 episodes, one CPU thread;
    # metric = mean over seeds of the last 100 episodes' deterministic time (optimum 67.0) and
    # cumulative unwanted sequences. They were chosen by hand that way (70.25 +- 0.74 t.u. on
    # seeds 0-2, 783 unwanted a seed). The search is now an Optuna study over the [search]
    # table of hyperparameters/dqn.toml, which reproduces with
    #   hrc-asp tune dqn --episodes 10000 --seeds 0-2 --trials 16 --out docs/tuning/dqn
    # Its record is docs/tuning/dqn/ (study.log, trials.csv, best.toml, README.md). Its 16
    # trials end at 69.8-71.8 t.u.; the best (learning_rate 9.5e-4, buffer 1157, batch 32,
    # target update every 270 steps, exploration over 32 %, gamma 0.957, [128, 128]) gives
    # 69.88 on held-out seeds 3-7, where these values give 70.88 (about 900 unwanted a seed
    # either way). They are kept because the study results in docs/ were made with them.
    # Outside the search space: n_steps = 8 (an episode; not plain DQN) gave 67.69 +- 0.46 with
    # 182 unwanted.
    #
    # 1-step DQN does not get far here, whatever the settings: its last episodes hover around
    # 70 t.u. (random play: 72.2) with a policy that keeps changing. The reason is the MDP, not
    # the code: the reward (eq. 16) is a function of the *total* time, paid at the end, while
    # the observation (done tasks + tool) says nothing about the time already spent
    # (corrections and tool changes make it depend on the order) nor about the last task (which
    # the "adjacent" preferences look at). A 1-step target r + gamma * max Q(s', .) credits an
    # action with the value of the next state averaged over every history in the replay buffer
    # that reached it, not with what this history spent, so actions get ranked by how cheaply
    # the next state is reached on average. A small buffer (recent, more on-policy data) helps
    # a little, and train_freq 8 is as good as 4 at 60 % of the time. Monte Carlo targets do
    # not have the bias: with n_steps = 8 (an episode) DQN learns like A2C without exploration
    # bonus (settles on 68.0 or 67.0), which is why it is given above, but it is Rainbow's
    # multi-step part, not DQN. (Stable-Baselines3's own defaults, where these differ:
    # learning_rate 1e-4, buffer_size 1 000 000, learning_starts 100, batch_size 32,
    # train_freq 4, target_update_interval 10 000, exploration_fraction 0.1,
    # exploration_final_eps 0.05.)
    defaults: ClassVar[dict[str, Any]] = {
        "learning_rate": 1e-3,
        "buffer_size": 2000,  # transitions
        "learning_starts": 1000,  # steps of uniformly random valid actions first
        "batch_size": 64,
        "tau": 1.0,  # hard target updates
        "gamma": 0.99,
        "train_freq": 8,  # environment steps between gradient steps
        "gradient_steps": 1,
        "n_steps": 1,  # 1-step TD targets (plain DQN); >1: SB3's n-step returns (a Rainbow part)
        "target_update_interval": 500,  # environment steps
        "exploration_fraction": 0.2,  # of the run, linear decay of epsilon
        "exploration_initial_eps": 1.0,
        "exploration_final_eps": 0.01,
        "max_grad_norm": 10.0,
        "net_arch": [64, 64],
        "activation_fn": "relu",
    }

    @classmethod
    def check_hyperparameters(cls, hyperparameters: Mapping[str, Any]) -> None:
        check_activation(cls.name, hyperparameters["activation_fn"])

    def _learn(self, budget: int, progress: Progress | None,
               telemetry: Telemetry | None) -> TrainResult:
        episodes, hp, seeds = budget, self.hyperparameters, self.seeds
        env = logged_env(self.env_factory, episodes)
        problem = env.unwrapped.problem
        policy_kwargs = {
            "net_arch": list(hp["net_arch"]),
            "activation_fn": ACTIVATIONS[hp["activation_fn"]],
            "prerequisites": prerequisite_matrix(problem).tolist(),
        }
        vec_env = DummyVecEnv([lambda: env])  # our VecEnv: SB3 adds no Monitor
        model = MaskedDQN(
            "MlpPolicy", vec_env,
            learning_rate=float(hp["learning_rate"]), buffer_size=int(hp["buffer_size"]),
            learning_starts=int(hp["learning_starts"]), batch_size=int(hp["batch_size"]),
            tau=float(hp["tau"]), gamma=float(hp["gamma"]), train_freq=int(hp["train_freq"]),
            gradient_steps=int(hp["gradient_steps"]), n_steps=int(hp["n_steps"]),
            target_update_interval=int(hp["target_update_interval"]),
            exploration_fraction=float(hp["exploration_fraction"]),
            exploration_initial_eps=float(hp["exploration_initial_eps"]),
            exploration_final_eps=float(hp["exploration_final_eps"]),
            max_grad_norm=float(hp["max_grad_norm"]), policy_kwargs=policy_kwargs,
            seed=seeds.learner, device="cpu", verbose=0)
        vec_env.seed(seeds.env)  # SB3 seeded the env with its own seed; give it its own stream
        if telemetry is not None:
            model.set_logger(telemetry.logger)
        # Masked learners take exactly n_tasks steps an episode; a little more than the budget
        # lets the episode budget, not the step limit, end training (the schedules hardly
        # notice).
        model.learn(total_timesteps=episodes * problem.n_tasks + int(hp["train_freq"]),
                    callback=EpisodeBudgetCallback(env, progress, telemetry))
        if len(env.records) != episodes:
            raise RuntimeError(f"dqn: {len(env.records)} episodes logged, expected {episodes}")
        return TrainResult("dqn", SB3Policy(model, "dqn"), env.records, hp)
