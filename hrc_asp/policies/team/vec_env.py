"""The team environments as Stable-Baselines3 vector environments, masks reaching the learner.

- **Robot alone** (``hrc_asp/RobotAssist-v0``): one environment in a ``DummyVecEnv``; its
  ``action_masks()`` method is what sb3-contrib's ``MaskablePPO`` calls (through
  ``env_method``) before every action; the observation is the plain vector.
- **Both agents, one shared policy** (PettingZoo's SuperSuit tutorial: ``pettingzoo_env_to_vec_
  env_v1`` then ``concat_vec_envs_v1``, each agent one slot of the vector environment): the
  PettingZoo environment puts the mask in each observation (``{"observation",
  "action_mask"}``); SuperSuit stacks the dicts, and :class:`VecActionMaskFromObservation`
  splits them, handing the vectors to the learner and answering sb3-contrib's
  ``env_method("action_masks")`` with the masks of the latest observations. The observation
  says which agent it is (a 1 for the human), so one network plays both roles.

Each copy of the pair's environment gets a seed of its own, derived from the environment's
seed, so no two seeds (or copies) share a stream.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo.utils import BaseParallelWrapper
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecEnvWrapper

from hrc_asp.seeding import spawn_seeds

#: Copies of the team environment in the pair's vector environment (2 agent slots each).
PAIR_COPIES = 4
#: The info key under which :class:`KeepFinalInfo` keeps an episode's last info.
FINAL_INFO = "final_info"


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


class KeepFinalInfo(BaseParallelWrapper):
    """Keeps each agent's last info of an episode under ``info["final_info"]``.

    SuperSuit's vector environment resets a finished copy at once and merges the reset's
    infos over the last step's, so the team's final makespan would be lost; a copy of it
    under a key the reset does not write survives. Nothing else changes.
    """

    def step(self, actions: dict[str, Any]):
        observations, rewards, terminations, truncations, infos = self.env.step(actions)
        if not self.env.agents:  # the episode ended
            infos = {agent: {**info, FINAL_INFO: dict(info)} for agent, info in infos.items()}
        return observations, rewards, terminations, truncations, infos


def robot_vec_env(env_factory: Callable[[], Any], env_seed: int | None = None) -> VecEnv:
    """The robot's environment as a one-environment SB3 vector environment, seeded with
    ``env_seed`` at its next reset (None: not seeded)."""
    venv = DummyVecEnv([env_factory])
    if env_seed is not None:  # SB3's seed(None) would draw a seed from NumPy's global stream
        venv.seed(env_seed)
    return venv


def pair_vec_env(team: Any, copies: int = PAIR_COPIES,
                 env_seed: int | None = None) -> VecActionMaskFromObservation:
    """The PettingZoo team environment ``team`` as ``2 x copies`` SB3 slots (SuperSuit, the
    robot's slot first in each copy), masks split; each copy seeded from ``env_seed``."""
    import supersuit as ss

    venv = ss.pettingzoo_env_to_vec_env_v1(KeepFinalInfo(team))
    venv = ss.concat_vec_envs_v1(venv, copies, num_cpus=0, base_class="stable_baselines3")
    masked = VecActionMaskFromObservation(venv)
    masked.seed(env_seed)
    return masked


__all__ = ["FINAL_INFO", "PAIR_COPIES", "KeepFinalInfo", "VecActionMaskFromObservation",
           "pair_vec_env", "robot_vec_env"]
