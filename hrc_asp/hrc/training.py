"""Training the robot, or robot and human together, with masked PPO.

How the action masks reach each learner:

- **Robot alone** (``hrc_asp/RobotAssist-v0``): the environment has an ``action_masks()``
  method, which sb3-contrib's ``MaskablePPO`` calls (through ``DummyVecEnv.env_method``)
  before every action; the observation is the plain vector.
- **Both agents, one shared policy** (PettingZoo's SuperSuit tutorial: ``pettingzoo_env_to_vec_
  env_v1`` then ``concat_vec_envs_v1``, each agent one slot of the vector environment): the
  PettingZoo environment puts the mask in each observation (``{"observation",
  "action_mask"}``); SuperSuit stacks the dicts, and :class:`VecActionMaskFromObservation`
  splits them, handing the vectors to the learner and answering sb3-contrib's
  ``env_method("action_masks")`` with the masks of the latest observations. The observation
  says which agent it is (a 1 for the human), so one network plays both roles.

Both environments run with ``invalid_action="raise"``: a masked learner that ever picked an
invalid action would stop training with an error.

Seeding: the trial seed is split (:func:`hrc_asp.seeding.trial_seeds`) into the environment's
seed and MaskablePPO's own ``seed=`` (torch, NumPy, action space). SB3 re-seeds the vector
environment with its own seed when it builds the model, so the trainers seed the environment
again afterwards; each copy of the pair's environment gets a seed of its own, derived from the
environment seed, so no two seeds (or copies) share a stream.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from sb3_contrib import MaskablePPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecEnvWrapper

from hrc_asp.envs.hrc_assembly_v0 import parallel_env
from hrc_asp.envs.robot_assist import RobotAssistEnv
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.policies.base import merge_hyperparameters
from hrc_asp.policies.telemetry import Telemetry
from hrc_asp.problem.model import AssemblyProblem
from hrc_asp.seeding import spawn_seeds, trial_seeds

#: sb3-contrib's MaskablePPO defaults, except shorter rollouts (an episode is about 10 steps),
#: an undiscounted episodic return and a small entropy bonus; not tuned further.
PPO_DEFAULTS: dict[str, Any] = {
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


#: Copies of the team environment in the pair's vector environment (2 agent slots each).
PAIR_COPIES = 4


class VecActionMaskFromObservation(VecEnvWrapper):
    """Splits ``{"observation", "action_mask"}`` observations for sb3-contrib's MaskablePPO.

    The learner sees the observation vectors; ``env_method("action_masks")`` returns the masks
    that came with the latest observations (SuperSuit's vector environments have no
    ``env_method`` of their own, so sb3-contrib's usual route does not reach them).
    """

    def __init__(self, venv: VecEnv) -> None:
        from supersuit.vector.concat_vec_env import ConcatVecEnv
        from supersuit.vector.sb3_vector_wrapper import SB3VecEnvWrapper

        # reset() below relies on this layout: one vector env (the agents' slots) per copy
        if not isinstance(venv, SB3VecEnvWrapper) or not isinstance(venv.venv, ConcatVecEnv):
            inner = type(getattr(venv, "venv", None)).__name__
            raise TypeError("expected SuperSuit's SB3VecEnvWrapper around a "
                            f"ConcatVecEnv, got {type(venv).__name__} around {inner}")
        space = venv.observation_space
        if not isinstance(space, spaces.Dict) or set(space.spaces) != {"observation",
                                                                        "action_mask"}:
            raise ValueError("expected Dict observations with 'observation' and "
                             f"'action_mask', got {space}")
        super().__init__(venv, observation_space=space["observation"])
        self._masks = np.ones((venv.num_envs, venv.action_space.n), dtype=bool)
        self._copies = venv.venv.vec_envs
        self._seeds: tuple[int, ...] | None = None

    def _split(self, observations: dict[str, np.ndarray]) -> np.ndarray:
        self._masks = np.asarray(observations["action_mask"], dtype=bool)
        return np.asarray(observations["observation"])

    def seed(self, seed: int | None = None) -> list[int | None]:
        """Seed the next reset (SB3's convention; SuperSuit's SB3 wrapper cannot seed).

        Copy ``i`` gets the ``i``-th seed spawned from ``seed`` (not ``seed + i``, which
        would give seeds ``s`` and ``s + 1`` common copies); returns each slot's seed.
        """
        self._seeds = None if seed is None else spawn_seeds(seed, len(self._copies), bits=63)
        if self._seeds is None:
            return [None] * self.num_envs
        return [s for s, copy in zip(self._seeds, self._copies, strict=True)
                for _ in range(copy.num_envs)]

    def reset(self) -> np.ndarray:
        if self._seeds is None:
            return self._split(self.venv.reset())
        # SuperSuit's SB3VecEnvWrapper.reset(seed) calls a seed() its vector env lacks, and
        # ConcatVecEnv.reset(seed) gives copy i seed + i: reset each copy with its own seed.
        results = [copy.reset(seed=s) for copy, s in zip(self._copies, self._seeds, strict=True)]
        self.venv.reset_infos = [info for _, infos in results for info in infos]
        self._seeds = None
        return self._split(self.venv.venv.concat_obs([obs for obs, _ in results]))

    def step_wait(self):
        observations, rewards, dones, infos = self.venv.step_wait()
        return self._split(observations), rewards, dones, infos

    def env_method(self, method_name: str, *args: Any, indices=None, **kwargs: Any) -> list[Any]:
        if method_name == "action_masks":
            rows = range(self.num_envs) if indices is None else np.atleast_1d(indices)
            return [self._masks[i] for i in rows]
        return self.venv.env_method(method_name, *args, indices=indices, **kwargs)

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        if attr_name == "render_mode":  # SuperSuit keeps one for the whole vector
            return [getattr(self.venv, "render_mode", None)] * self.num_envs
        return self.venv.get_attr(attr_name, indices)

    def has_attr(self, attr_name: str) -> bool:
        return attr_name == "action_masks" or self.venv.has_attr(attr_name)


class _Progress(BaseCallback):
    """Advances a tqdm-like bar by the environment steps taken."""

    def __init__(self, bar: Any) -> None:
        super().__init__()
        self.bar = bar

    def _on_step(self) -> bool:
        self.bar.update(self.training_env.num_envs)
        return True


#: The final-info keys of the human-robot environments recorded per episode, when present.
TEAM_METRICS = ("makespan", "peak_fatigue", "unwanted", "conflicts", "finished",
                "invalid_actions")


class VecEpisodeTelemetry(BaseCallback):
    """Records each finished episode of an SB3 vector environment without an
    :class:`EpisodeLogger` (the human-robot trainers): its return and the final info's
    :data:`TEAM_METRICS`, averaged over the slots that finished at the same step, then dumps.
    """

    def __init__(self, telemetry: Telemetry) -> None:
        super().__init__()
        self.telemetry = telemetry
        self._returns: np.ndarray | None = None

    def _on_step(self) -> bool:
        rewards = np.asarray(self.locals["rewards"], dtype=float).reshape(-1)
        if self._returns is None:
            self._returns = np.zeros_like(rewards)
        self._returns += rewards
        dones = np.asarray(self.locals["dones"], dtype=bool).reshape(-1)
        if dones.any():
            finished = np.flatnonzero(dones)
            infos = self.locals["infos"]
            self.telemetry.record("episode/reward", float(self._returns[finished].mean()))
            for key in TEAM_METRICS:
                values = [_number(infos[i].get(key)) for i in finished]
                present = [v for v in values if v is not None]
                if present:
                    self.telemetry.record(f"episode/{key}", float(np.mean(present)))
            self._returns[finished] = 0.0
            self.telemetry.dump(self.num_timesteps)
        return True


def _number(value: Any) -> float | None:
    """A final-info value as a number (a dict of counts: their sum; None: not a number)."""
    if isinstance(value, dict):
        parts = [_number(v) for v in value.values()]
        return None if any(p is None for p in parts) else float(sum(parts))  # type: ignore[arg-type]
    if isinstance(value, bool | int | float | np.number | np.bool_):
        return float(value)
    return None


def _env_kwargs(human_model: Any, human_options: dict[str, Any] | None,
                rules: TeamRules | None) -> dict[str, Any]:
    return {"human_model": human_model, "human_options": human_options, "rules": rules,
            "invalid_action": "raise"}


def robot_vec_env(problem: AssemblyProblem | str, human_model: Any = None,
                  human_options: dict[str, Any] | None = None, rules: TeamRules | None = None,
                  seed: int = 0) -> VecEnv:
    """``RobotAssist-v0`` under the team's ``rules`` as a one-environment SB3 vector
    environment, seeded with the environment's seed of trial seed ``seed``."""
    venv = DummyVecEnv([lambda: RobotAssistEnv(problem, **_env_kwargs(
        human_model, human_options, rules))])
    venv.seed(trial_seeds(seed).env)
    return venv


def joint_vec_env(problem: AssemblyProblem | str, human_model: Any = None,
                  human_options: dict[str, Any] | None = None, rules: TeamRules | None = None,
                  copies: int = PAIR_COPIES, seed: int = 0) -> VecEnv:
    """The PettingZoo team environment as ``2 x copies`` SB3 slots (SuperSuit), masks split;
    each copy seeded from the environment's seed of trial seed ``seed``."""
    import supersuit as ss

    team = parallel_env(problem=problem, **_env_kwargs(human_model, human_options, rules))
    venv = ss.pettingzoo_env_to_vec_env_v1(team)
    venv = ss.concat_vec_envs_v1(venv, copies, num_cpus=0, base_class="stable_baselines3")
    masked = VecActionMaskFromObservation(venv)
    masked.seed(trial_seeds(seed).env)
    return masked


def _ppo(venv: VecEnv, seed: int, hyperparameters: dict[str, Any] | None) -> MaskablePPO:
    """MaskablePPO on ``venv`` with the learner's seed of trial seed ``seed``; ``venv`` keeps
    the environment's seed."""
    hp = merge_hyperparameters("PPO", PPO_DEFAULTS, hyperparameters)
    arch = list(hp.pop("net_arch"))
    seeds = trial_seeds(seed)
    model = MaskablePPO("MlpPolicy", venv, seed=seeds.learner, device="cpu", verbose=0,
                        policy_kwargs={"net_arch": arch}, **hp)
    venv.seed(seeds.env)  # SB3 re-seeded the environment with its own seed
    return model


def _learn(model: MaskablePPO, timesteps: int, progress: Any,
           telemetry: Telemetry | None) -> MaskablePPO:
    """``model.learn``, advancing ``progress``; with ``telemetry``, SB3's scalars and each
    episode's return and final-info metrics go there."""
    callbacks: list[BaseCallback] = [] if progress is None else [_Progress(progress)]
    if telemetry is not None:
        model.set_logger(telemetry.logger)
        callbacks.append(VecEpisodeTelemetry(telemetry))
    model.learn(timesteps, callback=callbacks or None)
    return model


def train_robot(problem: AssemblyProblem | str, timesteps: int, seed: int = 0,
                human_model: Any = None, human_options: dict[str, Any] | None = None,
                rules: TeamRules | None = None, hyperparameters: dict[str, Any] | None = None,
                progress: Any = None, telemetry: Telemetry | None = None) -> MaskablePPO:
    """Train the robot on ``RobotAssist-v0`` (the human played by its model) under the
    team's ``rules``."""
    venv = robot_vec_env(problem, human_model, human_options, rules, seed)
    model = _ppo(venv, seed, hyperparameters)
    return _learn(model, timesteps, progress, telemetry)


def train_joint(problem: AssemblyProblem | str, timesteps: int, seed: int = 0,
                human_model: Any = None, human_options: dict[str, Any] | None = None,
                rules: TeamRules | None = None, hyperparameters: dict[str, Any] | None = None,
                copies: int = PAIR_COPIES, progress: Any = None,
                telemetry: Telemetry | None = None) -> MaskablePPO:
    """Train one shared policy for robot and human on the PettingZoo environment (SuperSuit)
    under the team's ``rules``."""
    venv = joint_vec_env(problem, human_model, human_options, rules, copies, seed)
    model = _ppo(venv, seed, hyperparameters)
    return _learn(model, timesteps, progress, telemetry)


def masked_action(model: MaskablePPO, observation: np.ndarray,
                  mask: Sequence[bool] | np.ndarray) -> int:
    """The trained policy's greedy action for one observation vector and its mask."""
    action, _ = model.predict(np.asarray(observation), action_masks=np.asarray(mask, dtype=bool),
                              deterministic=True)
    return int(action)
