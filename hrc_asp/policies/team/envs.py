"""The two team environments a team learner builds from a problem, under its invalid-action
rule; every other option of the environment passes through untouched."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hrc_asp.errors import ConfigurationError
from hrc_asp.problem.model import AssemblyProblem

Problem = str | Path | AssemblyProblem


def _options(name: str, invalid_action: str, env_kwargs: dict[str, Any]) -> dict[str, Any]:
    if "invalid_action" in env_kwargs:
        raise ConfigurationError(f"{name} sets the environment's invalid_action itself "
                                 f"({invalid_action!r}); leave it out of env_kwargs")
    return {"invalid_action": invalid_action, **env_kwargs}


def robot_env(name: str, problem: Problem, invalid_action: str, /, **env_kwargs: Any) -> Any:
    """``RobotAssist-v0`` for ``problem`` (the human played by its model), for learner
    ``name``."""
    from hrc_asp.envs.robot_assist import RobotAssistEnv

    return RobotAssistEnv(problem, **_options(name, invalid_action, env_kwargs))


def pair_env(name: str, problem: Problem, invalid_action: str, /, **env_kwargs: Any) -> Any:
    """The PettingZoo team environment for ``problem`` (both agents), for learner ``name``."""
    from hrc_asp.envs.hrc_assembly_v0 import parallel_env

    return parallel_env(problem=problem, **_options(name, invalid_action, env_kwargs))


__all__ = ["pair_env", "robot_env"]
