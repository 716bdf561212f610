"""``hrc_asp.train``: train any registered learner by name, as ``hrc-asp train`` does.

::

    result = hrc_asp.train("qlearning", "airplane", episodes=1_000, seed=3)
    result.records[-1].deterministic_time       # the episode log, one record per episode
    result.policy.save("policies/q")

The same seed gives the same episode log here, in ``hrc-asp train`` (its ``episodes.csv``) and
in a study's trial; the learner's defaults are the study's.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hrc_asp.errors import ConfigurationError
from hrc_asp.policies.registry import get_learner

if TYPE_CHECKING:
    from hrc_asp.policies.base import Progress, TrainResult
    from hrc_asp.policies.telemetry import Telemetry
    from hrc_asp.problem.model import AssemblyProblem

#: The settings of the paper: deterministic task times, or stochastic ones (eq. 17).
SETTINGS = ("deterministic", "stochastic")


def check_setting(setting: str) -> bool:
    """Whether ``setting`` is the stochastic one; an unknown setting raises
    :class:`~hrc_asp.errors.ConfigurationError` naming the known ones."""
    if setting not in SETTINGS:
        raise ConfigurationError(f"unknown setting {setting!r} (known: {', '.join(SETTINGS)})")
    return setting == "stochastic"


def train(algorithm: str, problem: str | Path | AssemblyProblem, *,
          episodes: int | None = None, steps: int | None = None, seed: int = 0,
          setting: str = "deterministic", env_kwargs: Mapping[str, Any] | None = None,
          progress: Progress | None = None, telemetry: Telemetry | None = None,
          **hyperparameters: Any) -> TrainResult:
    """Train the learner ``algorithm`` on ``problem`` for ``episodes`` episodes (or ``steps``
    environment steps, for a learner that counts those) and return its
    :class:`~hrc_asp.policies.base.TrainResult`: the policy, the episode log and the
    hyperparameters it trained with.

    :param problem: a built-in name, a TOML path or an
        :class:`~hrc_asp.problem.model.AssemblyProblem`.
    :param seed: the trial seed (the environment's and the learner's streams come from it).
    :param setting: ``"deterministic"`` or ``"stochastic"`` task times.
    :param env_kwargs: the environment's other options (e.g. ``observe_history=True``; a team
        learner's ``human_model``, ``human_options`` and ``rules``).
    :param progress: a tqdm-like bar, advanced per unit of the budget.
    :param telemetry: where TensorBoard scalars go (the numbers are the same without).
    :param hyperparameters: over the learner's defaults; unknown keys and wrong types raise.
    """
    cls = get_learner(algorithm)
    options = cls.setting_env_kwargs(check_setting(setting), env_kwargs)
    learner = cls(problem, seed, env_kwargs=options, **hyperparameters)
    return learner.learn(episodes, steps=steps, progress=progress, telemetry=telemetry)


__all__ = ["SETTINGS", "check_setting", "train"]
