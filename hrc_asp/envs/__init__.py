"""Environments built on the assembly MDP; ``register_envs`` makes them known to Gymnasium.

``hrc_asp/AssemblySequence-v0`` is the paper's single-agent MDP (built by
:func:`make_assembly_sequence`, which applies the observation format's wrappers);
``hrc_asp/RobotAssist-v0`` the robot's view of the human-robot team. Both truncate their
episodes themselves (their ``spec.max_episode_steps`` says when), so no ``TimeLimit`` wrapper
is registered.
The PettingZoo team environment is :mod:`hrc_asp.envs.hrc_assembly_v0` (imported on demand:
it needs PettingZoo).
"""

import gymnasium as gym

from hrc_asp.envs.assembly_sequence import AssemblySequenceEnv, make_assembly_sequence

ASSEMBLY_SEQUENCE_ID = "hrc_asp/AssemblySequence-v0"
ROBOT_ASSIST_ID = "hrc_asp/RobotAssist-v0"


def register_envs() -> None:
    """Register the Gymnasium environments (idempotent)."""
    if ASSEMBLY_SEQUENCE_ID not in gym.registry:
        gym.register(
            id=ASSEMBLY_SEQUENCE_ID,
            entry_point="hrc_asp.envs.assembly_sequence:make_assembly_sequence",
        )
    if ROBOT_ASSIST_ID not in gym.registry:
        gym.register(id=ROBOT_ASSIST_ID, entry_point="hrc_asp.envs.robot_assist:RobotAssistEnv")


__all__ = [
    "ASSEMBLY_SEQUENCE_ID",
    "ROBOT_ASSIST_ID",
    "AssemblySequenceEnv",
    "make_assembly_sequence",
    "register_envs",
]
