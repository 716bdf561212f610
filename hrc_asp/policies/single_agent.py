"""The learners of the single-agent assembly environment: one way to build their environment.

Every single-agent learner (:mod:`hrc_asp.policies.registry`, ``agents="single"``) learns on
:class:`~hrc_asp.envs.AssemblySequenceEnv` under its own invalid-action rule, with the
environment's other options (``stochastic``, ``observe_history``, ...) as ``env_kwargs``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hrc_asp.envs import AssemblySequenceEnv
from hrc_asp.errors import ConfigurationError
from hrc_asp.policies.learner import Learner
from hrc_asp.problem.model import AssemblyProblem


class SingleAgentLearner(Learner):
    """A learner of :class:`~hrc_asp.envs.AssemblySequenceEnv`, built under its own rule."""

    @classmethod
    def make_env(cls, problem: str | Path | AssemblyProblem,
                 **env_kwargs: Any) -> AssemblySequenceEnv:
        """``AssemblySequenceEnv(problem, invalid_action=cls.invalid_action, **env_kwargs)``."""
        if "invalid_action" in env_kwargs:
            raise ConfigurationError(f"{cls.name} sets the environment's invalid_action itself "
                                     f"({cls.invalid_action!r}); leave it out of env_kwargs")
        return AssemblySequenceEnv(problem, invalid_action=cls.invalid_action, **env_kwargs)


__all__ = ["SingleAgentLearner"]
