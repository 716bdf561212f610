"""The rules of the team dynamics, as one frozen value.

:class:`TeamRules` is what :class:`~hrc_asp.mdp.team.TeamAssembly`, both team environments,
the team optimum (:func:`~hrc_asp.solver.team.solve_team`) and the HRC studies take, so an
option of the team's dynamics is defined, checked and recorded here once and travels as one
value through every layer. The command line builds it in one place
(:func:`hrc_asp.cli.common.team_rules`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from hrc_asp.checks import check_flag, check_number, is_flag
from hrc_asp.errors import ConfigurationError

#: What happens to the robot after it lost a pick: decide again now, or wait for a completion.
CONFLICT_RULES = ("redecide", "wait")


@dataclass(frozen=True, kw_only=True)
class TeamRules:
    """How the robot-and-human team works (see :mod:`hrc_asp.mdp.team` for the dynamics).

    :param stochastic: draw each task's time from ``N(t, (std_fraction * t)^2)``
        (:func:`~hrc_asp.mdp.times.draw_task_time`).
    :param std_fraction: the standard deviation of a stochastic task time, relative to ``t``.
    :param conflict_rule: ``"redecide"`` (default): after both picked the same task (the human
        gets it), the robot decides again at the same instant; ``"wait"``: it waits for the next
        completion.
    :param fatigue_constraint: the human's fatigue limit as a hard constraint (it may not start
        a task that would end above it, and rests instead) rather than a verdict (passing it
        makes the assembly unwanted).

    Every value is checked once, here: a wrong one raises
    :class:`~hrc_asp.errors.ConfigurationError` naming the field.
    """

    stochastic: bool = False
    std_fraction: float = 0.1
    conflict_rule: str = "redecide"
    fatigue_constraint: bool = False

    def __post_init__(self) -> None:
        if self.conflict_rule not in CONFLICT_RULES:
            raise ConfigurationError(f"conflict_rule must be one of {', '.join(CONFLICT_RULES)}"
                                     f", got {self.conflict_rule!r}")
        for field in dataclasses.fields(self):  # the flags: the fields that default to a bool
            if is_flag(field.default):
                object.__setattr__(self, field.name, check_flag(getattr(self, field.name),
                                                                field.name, numpy=True))
        object.__setattr__(self, "conflict_rule", str(self.conflict_rule))
        object.__setattr__(self, "std_fraction",
                           check_number(self.std_fraction, "std_fraction", 0.0, numpy=True))

    @property
    def redecide(self) -> bool:
        """Whether the robot that lost a pick decides again at the same instant."""
        return self.conflict_rule == "redecide"

    def deterministic(self) -> TeamRules:
        """These rules with deterministic (expected) task times."""
        return dataclasses.replace(self, stochastic=False)

    def as_dict(self) -> dict[str, Any]:
        """The rules as JSON-ready fields (what :meth:`from_dict` reads back); the studies keep
        them beside their other settings in their records and signatures."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> TeamRules:
        """The rules of the fields of ``data`` named after :class:`TeamRules`' fields (other
        keys are ignored, a missing field takes its default)."""
        names = [field.name for field in dataclasses.fields(cls)]
        return cls(**{name: data[name] for name in names if name in data})

    def command_arguments(self) -> list[str]:
        """The ``hrc-asp`` options that give these rules (none for the defaults): each field
        is the option of its name (``--stochastic``, ``--conflict-rule wait``)."""
        arguments: list[str] = []
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if value != field.default:
                option = "--" + field.name.replace("_", "-")
                arguments += [option] if value is True else [option, str(value)]
        return arguments

    def label(self) -> str:
        """The rules in a few words, for a report's list of studies."""
        limit = "constraint" if self.fatigue_constraint else "verdict (penalty)"
        return f"conflict rule `{self.conflict_rule}`, fatigue limit as {limit}"

    def description(self) -> str:
        """The rules in two sentences, for a report's introduction."""
        robot = "decides again at once" if self.redecide else "waits for the next completion"
        limit = ("a hard **constraint** (the human may not start a task that would end above "
                 "it; it rests instead)." if self.fatigue_constraint else
                 "a **verdict** (passing it makes the assembly unwanted: a penalty).")
        return (f"Conflict rule: `{self.conflict_rule}` (the robot {robot} after losing a "
                f"pick). Fatigue limit: {limit}")


__all__ = ["CONFLICT_RULES", "TeamRules"]
