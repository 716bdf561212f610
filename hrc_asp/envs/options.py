"""The checks of the environments' constructor options, shared by every environment.

Each function takes one option as the caller gave it and returns it in the form the
environment keeps (``max_steps`` as an int, ``invalid_penalty`` as a float, a human model
ready for this problem, a team's dynamics), or raises
:class:`~hrc_asp.errors.ConfigurationError` with a message naming the option. The dynamics
check their own options (``std_fraction``, the team's :class:`~hrc_asp.mdp.rules.TeamRules`,
the reward normalizer's settings) in :mod:`hrc_asp.mdp`.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Sequence
from typing import Any

from hrc_asp.checks import check_integer, check_number, choices_text
from hrc_asp.errors import ConfigurationError
from hrc_asp.humans import HumanModel, make_human
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.mdp.team import TeamAssembly
from hrc_asp.problem.io import load_problem
from hrc_asp.problem.model import AssemblyProblem

#: The render modes of every environment: text, text printed, picture.
RENDER_MODES = ["ansi", "human", "rgb_array"]
#: What a team environment's ``invalid_action`` may be: take the action as WAIT and penalize
#: it, or raise.
TEAM_INVALID_ACTIONS = ("penalize", "raise")


def check_render_mode(render_mode: str | None, render_modes: list[str]) -> str | None:
    """``render_mode`` if it is one of ``render_modes`` (the class's metadata) or ``None``."""
    if render_mode is not None and render_mode not in render_modes:
        raise ConfigurationError(f"render_mode must be one of {render_modes} or None, got "
                                 f"{render_mode!r}")
    return render_mode


def check_invalid_action(invalid_action: str, modes: Sequence[str]) -> str:
    """``invalid_action`` if it is one of the environment's ``modes``."""
    if invalid_action not in modes:
        raise ConfigurationError(f"invalid_action must be {choices_text(modes)}, got "
                                 f"{invalid_action!r}")
    return invalid_action


def check_invalid_penalty(invalid_penalty: object) -> float:
    """``invalid_penalty`` as a float, if it is a finite number."""
    return check_number(invalid_penalty, "invalid_penalty", numpy=True)


def check_max_steps(max_steps: object, n_tasks: int) -> int:
    """``max_steps`` as an int of at least ``n_tasks`` (an episode must be able to finish);
    ``None`` means ``10 * n_tasks``."""
    if max_steps is None:
        max_steps = 10 * n_tasks
    return check_integer(max_steps, "max_steps", n_tasks, numpy=True,
                         what=f"an integer >= the number of tasks ({n_tasks})")


def check_team_step_limit(value: object, n_tasks: int, name: str) -> int:
    """A team environment's step limit (``max_cycles`` in PettingZoo's, ``max_steps`` in
    Gymnasium's) as an int >= 1 (below ``n_tasks`` an episode is cut off before it can
    finish); ``None`` means ``10 * n_tasks``."""
    if value is None:
        return 10 * n_tasks
    return check_integer(value, name, 1, numpy=True, what="an integer >= 1")


class OwnStepLimit:
    """Mixin of a Gymnasium environment that truncates its episodes itself after
    ``max_steps`` steps: its ``spec.max_episode_steps`` says so.

    ``gymnasium.make`` sets the spec after building the environment; the limit is filled in
    then, so the registration needs no ``max_episode_steps`` (which would add a ``TimeLimit``
    wrapper, with one limit for every problem size). ``gymnasium.make(env.spec)`` re-makes
    the environment with a ``TimeLimit`` at that same limit, which changes nothing; pass other
    ``kwargs`` (another problem) to ``gymnasium.make`` with the id, not with the spec.
    """

    max_steps: int
    _spec: Any = None

    @property
    def spec(self) -> Any:
        return self._spec

    @spec.setter
    def spec(self, value: Any) -> None:
        if value is not None and value.max_episode_steps is None:
            value = dataclasses.replace(value, max_episode_steps=self.max_steps)
        self._spec = value


def check_robot_has_tasks(problem: AssemblyProblem) -> None:
    """Refuse a problem whose robot can do none of the tasks (the robot has nothing to decide)."""
    if not any(problem.robot_can_do):
        raise ConfigurationError(f"{problem.name}: the robot can do none of the tasks "
                                 "([robot] cannot_do lists them all): it has nothing to decide")


def team_for(problem: AssemblyProblem | str,
             human_model: str | type[HumanModel] | HumanModel | None,
             human_options: dict[str, Any] | None, rules: TeamRules | None) -> TeamAssembly:
    """A team environment's own dynamics: the problem loaded, its human model
    (:func:`human_for`) and ``rules`` (default :class:`~hrc_asp.mdp.rules.TeamRules`)."""
    problem = load_problem(problem)
    return TeamAssembly(problem, human_for(problem, human_model, human_options), rules)


def human_for(problem: AssemblyProblem, human_model: str | type[HumanModel] | HumanModel | None,
              human_options: dict[str, Any] | None) -> HumanModel:
    """The environment's own human model, from the ``human_model`` and ``human_options`` given.

    :param human_model: a registered name, an entry-point name, ``module:Class``, a class, or
        an instance built for ``problem`` (copied, so each environment tires its own human);
        ``None`` takes the problem's ``[human] model``.
    :param human_options: the model's parameters (not with an instance).
    """
    if isinstance(human_model, HumanModel):
        if human_options:
            raise ConfigurationError("human_options cannot be given with a human model instance")
        if human_model.problem != problem:
            raise ConfigurationError("the human model instance was built for another problem "
                                     f"({human_model.problem.name!r}, not {problem.name!r})")
        return copy.deepcopy(human_model)
    return make_human(human_model, problem, **(human_options or {}))
