"""The one shape every learner has, single-agent or team, after Stable-Baselines3's algorithms.

A learner is built on what it learns on and a seed, with its hyperparameters as keywords, and
trained by :meth:`Learner.learn`::

    learner = QLearning("airplane", seed=3, learning_rate=0.2)
    result = learner.learn(episodes=1_000)      # a TrainResult: policy, episode log, settings
    result.policy.save("policies/q")

What it learns on is a problem (a built-in name, a TOML path or an
:class:`~hrc_asp.problem.model.AssemblyProblem`), from which the learner builds its own
environment with ``env_kwargs`` and *its own* invalid-action rule (a masked learner runs under
``"raise"``, so one invalid action stops the run; the paper's unmasked Rainbow under
``"penalize"``), or an environment factory (a callable) or an environment, whose rule must be
the learner's. Nobody copies the rule by hand.

Defaults live on the class (:attr:`Learner.defaults`) and nowhere else: a direct call and the
command line train with the same values. Keywords go over them; an unknown key, or a value of
another type than its default's, raises :class:`~hrc_asp.errors.ConfigurationError` before any
training. The seed is one trial seed, split by :func:`hrc_asp.seeding.trial_seeds` into the
environment's stream and the learner's.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, ClassVar

from hrc_asp.checks import check_integer
from hrc_asp.errors import ConfigurationError
from hrc_asp.policies.base import Policy, Progress, TrainResult, merge_hyperparameters
from hrc_asp.policies.telemetry import Telemetry
from hrc_asp.problem.model import AssemblyProblem
from hrc_asp.seeding import TrialSeeds, check_seeds, trial_seeds

#: What a learner learns on: a problem (name, path or model), an environment factory or an
#: environment.
EnvSource = str | Path | AssemblyProblem | Callable[[], Any] | Any

#: What :meth:`Learner.learn` counts: finished episodes, or environment steps.
BUDGET_UNITS = ("episodes", "steps")


class Learner(ABC):
    """A learning algorithm (or a baseline that learns nothing) behind one interface.

    :param env: the problem, environment factory or environment to learn on (module docstring).
    :param seed: the trial seed, split into the environment's and the learner's streams.
    :param env_kwargs: options of the environment the learner builds from a problem (for
        example ``stochastic=True``); not with a factory or an environment.
    :param hyperparameters: over :attr:`defaults`; unknown keys and wrong types raise.
    """

    #: The registry name.
    name: ClassVar[str]
    #: Every hyperparameter with its default: the one place the defaults live.
    defaults: ClassVar[Mapping[str, Any]] = {}
    #: The environment's ``invalid_action`` rule this learner needs.
    invalid_action: ClassVar[str] = "raise"
    #: What :meth:`learn`'s budget counts by default (``"episodes"`` or ``"steps"``).
    budget_unit: ClassVar[str] = "episodes"
    #: The policy class its saved policies load with.
    policy_class: ClassVar[type[Policy]]
    #: The code version, part of every trial signature: bump when a change alters the
    #: learner's numbers, so that results made before it are rerun.
    version: ClassVar[int] = 1

    def __init__(self, env: EnvSource, seed: int = 0, *,
                 env_kwargs: Mapping[str, Any] | None = None, **hyperparameters: Any) -> None:
        check_seeds([seed])
        self.seed = int(seed)
        self.seeds: TrialSeeds = trial_seeds(self.seed)
        self.hyperparameters: dict[str, Any] = self.merged_hyperparameters(hyperparameters)
        self.env_kwargs = dict(env_kwargs or {})
        self.env_factory: Callable[[], Any] = self._factory(env)

    @classmethod
    def merged_hyperparameters(cls, given: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """What this learner trains with: :attr:`defaults` with ``given`` over them.

        The one place hyperparameters are merged (a learner, a study's signature and its
        checks all call it). An unknown key, a value of another type than its default's, a
        value :meth:`check_hyperparameters` refuses, or any key for a learner without
        hyperparameters raises :class:`~hrc_asp.errors.ConfigurationError` naming it.
        """
        if given and not cls.defaults:
            raise ConfigurationError(f"{cls.name} takes no hyperparameters, got "
                                     f"{', '.join(map(repr, given))}")
        merged = merge_hyperparameters(cls.name, dict(cls.defaults), dict(given or {}))
        cls.check_hyperparameters(merged)
        return merged

    @classmethod
    def check_hyperparameters(cls, hyperparameters: Mapping[str, Any]) -> None:
        """Refuse merged hyperparameters that have the right types but no meaning here (a
        learner's own rule, e.g. an activation function it does not know); none by default."""
        return

    @classmethod
    def setting_env_kwargs(cls, stochastic: bool,
                           env_kwargs: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """``env_kwargs`` with the setting's task times as this learner's environment takes
        them (here its ``stochastic`` option); a ``stochastic`` of their own raises
        :class:`~hrc_asp.errors.ConfigurationError`: the setting says it."""
        options = dict(env_kwargs or {})
        if "stochastic" in options:
            raise ConfigurationError("give the setting ('deterministic' or 'stochastic'), not "
                                     "stochastic in env_kwargs")
        options["stochastic"] = bool(stochastic)
        return options

    @classmethod
    def make_env(cls, problem: str | Path | AssemblyProblem, **env_kwargs: Any) -> Any:
        """The environment this learner trains on for ``problem``, under its invalid-action
        rule (``env_kwargs``: the environment's other options)."""
        raise NotImplementedError(f"{cls.__name__} builds no environment from a problem")

    def _factory(self, env: EnvSource) -> Callable[[], Any]:
        """A factory of the training environment for ``env`` (see the module docstring)."""
        if isinstance(env, str | Path | AssemblyProblem):
            options = self.env_kwargs
            return lambda: self.make_env(env, **options)
        if self.env_kwargs:
            raise ConfigurationError(f"{self.name}: env_kwargs are for an environment the "
                                     "learner builds from a problem, not for a given one")
        if callable(env) and not hasattr(env, "step"):
            return lambda: self._checked(env())
        self._checked(env)
        return lambda: env

    def _checked(self, env: Any) -> Any:
        """``env``, if its invalid-action rule is this learner's; a clear error otherwise."""
        rule = getattr(getattr(env, "unwrapped", env), "invalid_action", None)
        if rule is not None and rule != self.invalid_action:
            raise ConfigurationError(
                f"{self.name} needs an environment with invalid_action="
                f"{self.invalid_action!r}, got {rule!r} (pass the problem instead and the "
                "learner builds its environment)")
        return env

    def learn(self, episodes: int | None = None, *, steps: int | None = None,
              progress: Progress | None = None,
              telemetry: Telemetry | None = None) -> TrainResult:
        """Train for ``episodes`` episodes or ``steps`` environment steps (exactly one; what
        the learner cannot count by raises) and return the policy with the episode log.

        :param progress: a tqdm-like bar, advanced per unit of the budget.
        :param telemetry: TensorBoard scalars go there (the numbers are the same without).
        """
        if (episodes is None) == (steps is None):
            raise ConfigurationError(f"{self.name}: give exactly one budget, episodes= or "
                                     "steps=")
        unit, budget = ("episodes", episodes) if steps is None else ("steps", steps)
        budget = check_integer(budget, unit, 1)
        if unit != self.budget_unit:
            raise ConfigurationError(f"{self.name} counts its budget in {self.budget_unit}, "
                                     f"not {unit}")
        return self._learn(budget, progress, telemetry)

    @abstractmethod
    def _learn(self, budget: int, progress: Progress | None,
               telemetry: Telemetry | None) -> TrainResult:
        """Train for ``budget`` units of :attr:`budget_unit`; the log comes from the shared
        :class:`~hrc_asp.policies.episode_log.EpisodeLogger`."""


__all__ = ["BUDGET_UNITS", "EnvSource", "Learner"]
