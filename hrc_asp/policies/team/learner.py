"""What every team learner shares: a step budget, the ``"raise"`` rule, and the setting's task
times as the team's :class:`~hrc_asp.mdp.rules.TeamRules`."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, ClassVar

from hrc_asp.errors import ConfigurationError
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.policies.learner import Learner


class TeamLearner(Learner):
    """A learner of a team environment (robot alone or robot and human), trained in steps."""

    invalid_action: ClassVar[str] = "raise"
    budget_unit: ClassVar[str] = "steps"

    @classmethod
    def setting_env_kwargs(cls, stochastic: bool,
                           env_kwargs: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """``env_kwargs`` whose ``rules`` (default :class:`TeamRules`) have the setting's task
        times; rules with stochastic times under the deterministic setting raise."""
        options = dict(env_kwargs or {})
        rules = options.get("rules") or TeamRules()
        if not isinstance(rules, TeamRules):
            raise ConfigurationError(f"rules must be a TeamRules, got {rules!r}")
        if rules.stochastic and not stochastic:
            raise ConfigurationError("rules with stochastic task times need "
                                     "setting='stochastic'")
        options["rules"] = dataclasses.replace(rules, stochastic=bool(stochastic))
        return options


__all__ = ["TeamLearner"]
