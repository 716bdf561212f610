"""Environments built on the assembly MDP; ``register_envs`` makes them known to Gymnasium."""

import gymnasium as gym

from hrc_asp.envs.assembly_sequence import AssemblySequenceEnv

ASSEMBLY_SEQUENCE_ID = "hrc_asp/AssemblySequence-v0"


def register_envs() -> None:
    """Register ``hrc_asp/AssemblySequence-v0`` with Gymnasium (idempotent)."""
    if ASSEMBLY_SEQUENCE_ID not in gym.registry:
        gym.register(
            id=ASSEMBLY_SEQUENCE_ID,
            entry_point="hrc_asp.envs.assembly_sequence:AssemblySequenceEnv",
        )


__all__ = ["ASSEMBLY_SEQUENCE_ID", "AssemblySequenceEnv", "register_envs"]
