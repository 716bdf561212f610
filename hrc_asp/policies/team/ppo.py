"""Masked PPO for the team: the robot beside its simulated human, or one policy for both.

- :class:`RobotPPO` (``robot-ppo``): sb3-contrib's ``MaskablePPO`` on ``RobotAssist-v0``, the
  human played by its model.
- :class:`PairPPO` (``pair-ppo``): one ``MaskablePPO`` policy shared by robot and human on the
  PettingZoo environment, through SuperSuit (:mod:`hrc_asp.policies.team.vec_env`).

Both environments run with ``invalid_action="raise"``: a masked learner that ever picked an
invalid action would stop training with an error. The budget is environment steps::

    result = RobotPPO("airplane", seed=3, env_kwargs={"human_model": "fatigued"}).learn(
        steps=50_000)
    result.policy.save("policies/robot", trained_on={"problem": "airplane"})

Seeding: the trial seed is split (:func:`hrc_asp.seeding.trial_seeds`) into the environment's
seed and MaskablePPO's own ``seed=`` (torch, NumPy, action space). SB3 re-seeds the vector
environment with its own seed when it builds the model, so the learner seeds the environment
again afterwards.
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Mapping
from typing import Any, ClassVar

from sb3_contrib import MaskablePPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv

from hrc_asp.policies.base import Progress, TrainResult
from hrc_asp.policies.saved import HRC_ALGORITHM
from hrc_asp.policies.sb3_policy import SB3Policy
from hrc_asp.policies.team.callbacks import ProgressCallback, TeamEpisodeLog, VecEpisodeTelemetry
from hrc_asp.policies.team.envs import Problem, pair_env, robot_env
from hrc_asp.policies.team.learner import TeamLearner
from hrc_asp.policies.team.vec_env import PAIR_COPIES, pair_vec_env, robot_vec_env
from hrc_asp.policies.telemetry import Telemetry


class TeamPPO(TeamLearner):
    """MaskablePPO on a team environment (the shared machinery of :class:`RobotPPO` and
    :class:`PairPPO`)."""

    #: sb3-contrib's MaskablePPO defaults, except shorter rollouts (an episode is about 10
    #: steps), an undiscounted episodic return and a small entropy bonus; not tuned further.
    defaults: ClassVar[Mapping[str, Any]] = {
        "learning_rate": 3e-4,
        "n_steps": 512,
        "batch_size": 64,
        "n_epochs": 10,
        "gamma": 1.0,
        "gae_lambda": 0.95,
        "clip_range": 0.2,
        "ent_coef": 0.01,
        "vf_coef": 0.5,
        "net_arch": [64, 64],
    }
    policy_class: ClassVar[type[SB3Policy]] = SB3Policy
    #: What the saved policy's ``trained_on["mode"]`` says it was trained as.
    mode: ClassVar[str]

    @abstractmethod
    def vec_env(self) -> VecEnv:
        """The vector environment to train on, seeded with the environment's seed."""

    @abstractmethod
    def robot_slots(self, venv: VecEnv) -> range:
        """The slots of ``venv`` that hold a team's robot (one episode record each)."""

    def _learn(self, budget: int, progress: Progress | None,
               telemetry: Telemetry | None) -> TrainResult:
        venv = self.vec_env()
        hp = dict(self.hyperparameters)
        arch = list(hp.pop("net_arch"))
        model = MaskablePPO("MlpPolicy", venv, seed=self.seeds.learner, device="cpu", verbose=0,
                            policy_kwargs={"net_arch": arch}, **hp)
        venv.seed(self.seeds.env)  # SB3 re-seeded the environment with its own seed
        log = TeamEpisodeLog(self.robot_slots(venv))
        callbacks: list[BaseCallback] = [log]
        if progress is not None:
            callbacks.append(ProgressCallback(progress))
        if telemetry is not None:
            model.set_logger(telemetry.logger)
            callbacks.append(VecEpisodeTelemetry(telemetry))
        model.learn(budget, callback=callbacks)
        # saved as the single-agent PPO's network is: the same policy class reads it
        policy = SB3Policy(model, HRC_ALGORITHM)
        policy.trained_on = {"mode": self.mode, "timesteps": budget, "seed": self.seed,
                             "hyperparameters": dict(self.hyperparameters),
                             "observation_shape": list(model.observation_space.shape)}
        return TrainResult(self.name, policy, log.records, dict(self.hyperparameters))


class RobotPPO(TeamPPO):
    """The robot's MaskablePPO on ``RobotAssist-v0`` (the human played by its model).

    :param env: a problem (``env_kwargs``: ``RobotAssistEnv``'s options, e.g. ``human_model``),
        or a ``RobotAssist-v0`` environment or factory under ``invalid_action="raise"``.
    """

    name: ClassVar[str] = "robot-ppo"
    mode: ClassVar[str] = "robot"

    @classmethod
    def make_env(cls, problem: Problem, **env_kwargs: Any) -> Any:
        return robot_env(cls.name, problem, cls.invalid_action, **env_kwargs)

    def vec_env(self) -> VecEnv:
        return robot_vec_env(self.env_factory, self.seeds.env)

    def robot_slots(self, venv: VecEnv) -> range:
        return range(venv.num_envs)


class PairPPO(TeamPPO):
    """One MaskablePPO policy for robot and human on the PettingZoo environment (SuperSuit,
    :data:`copies` copies of the team, each agent a slot).

    :param env: a problem (``env_kwargs``: the PettingZoo environment's options), or a
        ``hrc_assembly_v0.parallel_env`` (or factory) under ``invalid_action="raise"``.
    """

    name: ClassVar[str] = "pair-ppo"
    mode: ClassVar[str] = "pair"
    #: Copies of the team environment in the vector environment.
    copies: ClassVar[int] = PAIR_COPIES

    @classmethod
    def make_env(cls, problem: Problem, **env_kwargs: Any) -> Any:
        return pair_env(cls.name, problem, cls.invalid_action, **env_kwargs)

    def vec_env(self) -> VecEnv:
        return pair_vec_env(self.env_factory(), self.copies, self.seeds.env)

    def robot_slots(self, venv: VecEnv) -> range:
        return range(0, venv.num_envs, 2)  # (robot, human) per copy


__all__ = ["PairPPO", "RobotPPO", "TeamPPO"]
